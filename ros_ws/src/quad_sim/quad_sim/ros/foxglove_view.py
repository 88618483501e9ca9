"""The live view: the twin in Foxglove's own schemas over the Foxglove WebSocket protocol.

A :class:`View` runs the ``foxglove-sdk`` server in-process (no ROS install needed, bound to
127.0.0.1 unless told otherwise) and is fed the twin's messages as they come, through a
:class:`Feed`, by the ``viewer_node`` (live, over DDS) or by ``replay --foxglove`` (from a
bag). It shows:

- ``/scene`` (SceneUpdate): the path (its QPMI, sampled every 0.5 m) and the spheres, in
  ``map``; sent again every second for a client that joins late;
- ``/tf`` (FrameTransforms): ``map -> base_link``, the true pose;
- ``/vehicle`` (SceneUpdate): the vehicle (its arms and rotors, in ``base_link``) and its
  trail (one point every 0.1 s of sim time, the last 3,000);
- ``/lidar`` (PointCloud): the scan's returns in ``base_link``, with their range (colour by
  it in the 3D panel);
- ``/metrics`` (JSON): the path errors and progress (the core's tracking of the true
  position), the speed, the action; the reward and its terms at an episode's end (a bag
  replayed: at every frame);
- ``/status`` (JSON): running, or how the episode ended.

It reads one message a step (the true state) and one a decision (the scan, the action): the
episode's status, built and sent every step for a subscriber, would cost the sim's loop more
than the view itself (its end comes on ``episode/end``). What it draws is decimated by wall
time (``rate`` Hz, 30 by default) and a state is decoded only when drawn, so a view costs
the lockstep loop little more than its callbacks. Message times are the twin's stamps (sim
time in lockstep).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable

import foxglove
import numpy as np
from foxglove import Channel
from foxglove.channels import FrameTransformsChannel
from foxglove.channels import PointCloudChannel
from foxglove.channels import SceneUpdateChannel
from foxglove.messages import Color
from foxglove.messages import CubePrimitive
from foxglove.messages import FrameTransform
from foxglove.messages import FrameTransforms
from foxglove.messages import LinePrimitive
from foxglove.messages import LinePrimitiveLineType
from foxglove.messages import PackedElementField
from foxglove.messages import PackedElementFieldNumericType
from foxglove.messages import Point3
from foxglove.messages import PointCloud
from foxglove.messages import Pose
from foxglove.messages import Quaternion
from foxglove.messages import SceneEntity
from foxglove.messages import SceneUpdate
from foxglove.messages import SpherePrimitive
from foxglove.messages import Timestamp
from foxglove.messages import Vector3
from rclpy.serialization import deserialize_message

from quad_sim.core import frames
from quad_sim.core.path import QPMI
from quad_sim.core.vehicle import guidance
from quad_sim.core.world import dynamics
from quad_sim.core.world.dynamics import QuadParams
from quad_sim.ros import conversions as conv
from quad_sim.ros import topics
from quad_sim.ros import wire
from quad_sim.ros.conversions import BODY_FRAME
from quad_sim.ros.conversions import WORLD_FRAME

TOPICS = ('/scene', '/tf', '/vehicle', '/lidar', '/metrics', '/status')
"""What a client can subscribe to."""
TRAIL_PERIOD_S = 0.1
TRAIL_POINTS = 3000
SCENE_PERIOD_S = 1.0
PATH_SPACING_M = 0.5
# One Gauss-Newton step of the tracking is good from a hint < 0.3 m behind; between two
# frames the vehicle may have flown metres (lockstep runs faster than real time): a few more.
TRACKING_ITERATIONS = 4


_NUMBER, _STRING = {'type': 'number'}, {'type': 'string'}
# The JSON channels' JSON Schemas: a client takes a message's fields from them (with none,
# Lichtblick's raw message panel shows nothing of the channel).
METRICS_SCHEMA = {
    'title': 'quad_twin.Metrics', 'type': 'object', 'additionalProperties': False,
    'properties': {'progress': _NUMBER, 'cross_track_error': _NUMBER,
                   'vertical_track_error': _NUMBER, 'speed': _NUMBER,
                   'action': {'type': 'array', 'items': _NUMBER}, 'reward': _NUMBER},
    'patternProperties': {'^reward_': _NUMBER}}
STATUS_SCHEMA = {  # an ended episode's status values are the sim's, as text
    'title': 'quad_twin.Status', 'type': 'object', 'additionalProperties': _STRING,
    'properties': {'running': {'type': 'boolean'}, **{k: _STRING for k in conv.STATUS_KEYS}}}


def _stamp(ns: int) -> Timestamp:
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _ns(sec: int, nanosec: int) -> int:
    return int(sec) * 1_000_000_000 + int(nanosec)


def _vector(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _point(v) -> Point3:
    return Point3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quaternion(wxyz) -> Quaternion:
    w, x, y, z = (float(v) for v in wxyz)
    return Quaternion(x=x, y=y, z=z, w=w)


def _pose(position=(0.0, 0.0, 0.0), quat_wxyz=(1.0, 0.0, 0.0, 0.0)) -> Pose:
    return Pose(position=_vector(position), orientation=_quaternion(quat_wxyz))


def _body(arm_length: float) -> tuple[list[CubePrimitive], list[SpherePrimitive]]:
    """The airframe in ``base_link`` (FLU): rotor 1 on +x, 2 on -y FRD (+y FLU), 3 on -x,
    4 on +y FRD (-y FLU), docs/model.md §2; arms through the centre."""
    black = Color(r=0.1, g=0.1, b=0.1, a=1.0)
    arms = [CubePrimitive(pose=_pose(quat_wxyz=(math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))),
                          size=Vector3(x=2 * arm_length, y=0.08, z=0.05), color=black)
            for a in (0.0, math.pi / 2)]
    rotors = [SpherePrimitive(pose=_pose((arm_length * math.cos(a), arm_length * math.sin(a),
                                          0.05)),
                              size=Vector3(x=0.3, y=0.3, z=0.04),
                              color=Color(r=0.2, g=0.4, b=0.9, a=0.9))
              for a in (0.0, math.pi / 2, math.pi, -math.pi / 2)]
    return arms, rotors


class View:
    """The Foxglove server and its channels; feed it with the ``on_*`` methods (a
    :class:`Feed` does, from the twin's messages).

    Args:
        host, port: where the server listens (port 0: any free one, then :attr:`port`).
        rate: frames a second of the transforms, the vehicle, the cloud and the metrics.
        arm_length: the vehicle's arm drawn, m.

    Raises:
        ValueError: a bad rate or port, or a server that cannot listen there.
    """

    def __init__(self, host: str = '127.0.0.1', port: int = topics.FOXGLOVE_PORT,
                 rate: float = 30.0, arm_length: float = QuadParams.arm_length) -> None:
        if not rate > 0:
            raise ValueError(f'rate must be > 0, got {rate}')
        if not 0 <= port <= 65535:
            raise ValueError(f'port must be in [0, 65535], got {port}')
        self.context = foxglove.Context()
        self.channels = {
            '/scene': SceneUpdateChannel('/scene', context=self.context),
            '/tf': FrameTransformsChannel('/tf', context=self.context),
            '/vehicle': SceneUpdateChannel('/vehicle', context=self.context),
            '/lidar': PointCloudChannel('/lidar', context=self.context),
            '/metrics': Channel('/metrics', schema=METRICS_SCHEMA, context=self.context),
            '/status': Channel('/status', schema=STATUS_SCHEMA, context=self.context),
        }
        try:
            self.server = foxglove.start_server(name='quad-twin', host=host, port=port,
                                                context=self.context)
        except RuntimeError as err:  # the port taken, an address not of this machine
            raise ValueError(f'cannot serve the Foxglove view on {host}:{port} ({err}); '
                             'choose another port (0: any free one)') from None
        self.port = self.server.port
        self.period = 1.0 / rate
        self._last: dict[str, float] = {}
        self._scene: SceneUpdate | None = None
        self._qpmi: QPMI | None = None
        self._spheres: tuple[np.ndarray, np.ndarray] | None = None
        self._tracking: guidance.Tracking | None = None
        self.trail: deque[Point3] = deque(maxlen=TRAIL_POINTS)
        self._trail_ns = -1
        self._arms, self._rotors = _body(arm_length)
        self.action: list[float] = []
        self.speed = 0.0
        self.ended = False  # the episode shown has ended (until the next one's path)

    def due(self, stream: str, period: float | None = None, mark: bool = True) -> bool:
        """Whether ``stream`` is due again (wall-clock decimation); marks it sent if so
        (unless ``mark`` is false: a peek)."""
        now = time.monotonic()
        if now - self._last.get(stream, -math.inf) < (period or self.period):
            return False
        if mark:
            self._last[stream] = now
        return True

    def _trail_due(self, stamp_ns: int) -> bool:
        return self._trail_ns < 0 or stamp_ns - self._trail_ns >= TRAIL_PERIOD_S * 1e9

    def wants_state(self, stamp_ns: int) -> bool:
        """Whether a true state of ``stamp_ns`` would be drawn (a trail point due by sim
        time, a frame or the scene by wall time): the feed decodes only those."""
        return (self._trail_due(stamp_ns) or self.due('frame', mark=False)
                or (self._scene is not None and self.due('scene', SCENE_PERIOD_S, mark=False)))

    # --- the layout ------------------------------------------------------------------

    def on_path(self, waypoints_ned: np.ndarray, stamp_ns: int) -> None:
        """A new episode's path: its waypoints (n, 3), NED, m."""
        self._qpmi = QPMI(np.asarray(waypoints_ned, dtype=float))
        self._tracking = None
        self.ended = False
        self.trail.clear()
        self._trail_ns = -1
        self._layout(stamp_ns)

    def on_obstacles(self, centers_ned: np.ndarray, radii: np.ndarray, stamp_ns: int) -> None:
        """The episode's spheres: centres (K, 3), NED, and radii (K,), m."""
        self._spheres = (np.asarray(centers_ned, dtype=float), np.asarray(radii, dtype=float))
        self._layout(stamp_ns)

    def _layout(self, stamp_ns: int) -> None:
        t, entities = _stamp(stamp_ns), []
        if self._qpmi is not None:
            length = float(self._qpmi.length[0])
            s = np.linspace(0.0, length, max(2, int(length / PATH_SPACING_M) + 1))
            points = frames.ned_to_enu(self._qpmi.position(s[None])[0])
            entities.append(SceneEntity(
                timestamp=t, frame_id=WORLD_FRAME, id='path',
                lines=[LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=0.3,
                                     scale_invariant=False, pose=_pose(),
                                     points=[_point(p) for p in points],
                                     color=Color(r=0.85, g=0.15, b=0.1, a=1.0))]))
        if self._spheres is not None:
            centers, radii = self._spheres
            spheres = [SpherePrimitive(pose=_pose(frames.ned_to_enu(c)),
                                       size=Vector3(x=2 * r, y=2 * r, z=2 * r),
                                       color=Color(r=0.55, g=0.55, b=0.6, a=0.8))
                       for c, r in zip(centers, radii) if r > 0]
            entities.append(SceneEntity(timestamp=t, frame_id=WORLD_FRAME, id='obstacles',
                                        spheres=spheres))
        self._scene = SceneUpdate(entities=entities)
        self.channels['/scene'].log(self._scene, log_time=stamp_ns)
        self._last['scene'] = time.monotonic()

    # --- the vehicle -----------------------------------------------------------------

    def on_truth(self, x: np.ndarray, stamp_ns: int) -> None:
        """A true state (NED/FRD, 13,): the trail, and when due the frame (transform,
        vehicle, metrics) and the scene again."""
        position = frames.ned_to_enu(x[0:3])
        if self._trail_due(stamp_ns):
            self.trail.append(_point(position))
            self._trail_ns = stamp_ns
        if self._scene is not None and self.due('scene', SCENE_PERIOD_S):
            self.channels['/scene'].log(self._scene, log_time=stamp_ns)
        if self.due('frame'):
            self.speed = float(np.linalg.norm(x[7:10]))
            quat = frames.quat_ned_frd_to_enu_flu(x[3:7])
            t = _stamp(stamp_ns)
            self.channels['/tf'].log(FrameTransforms(transforms=[FrameTransform(
                timestamp=t, parent_frame_id=WORLD_FRAME, child_frame_id=BODY_FRAME,
                translation=_vector(position), rotation=_quaternion(quat))]),
                log_time=stamp_ns)
            body = SceneEntity(timestamp=t, frame_id=BODY_FRAME, id='vehicle',
                               frame_locked=True, cubes=self._arms, spheres=self._rotors)
            trail = SceneEntity(timestamp=t, frame_id=WORLD_FRAME, id='trail', lines=[
                LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=2.0,
                              scale_invariant=True, pose=_pose(), points=list(self.trail),
                              color=Color(r=0.1, g=0.45, b=0.85, a=1.0))])
            self.channels['/vehicle'].log(SceneUpdate(entities=[body, trail]),
                                          log_time=stamp_ns)
            self._metrics(x, stamp_ns)

    def _metrics(self, x: np.ndarray, stamp_ns: int) -> None:
        metrics = {'speed': self.speed, 'action': self.action}
        if self._qpmi is not None:
            tr = self._tracking
            velocity = dynamics.QuadState(x[None]).velocity_ned
            for _ in range(TRACKING_ITERATIONS):
                tr = guidance.track(self._qpmi, x[None, 0:3], velocity,
                                    np.zeros(1) if tr is None else tr.s, previous=tr)
            self._tracking = tr
            metrics |= {'progress': float(tr.progress[0]),
                        'cross_track_error': float(tr.cross_track[0]),
                        'vertical_track_error': float(tr.vertical_track[0])}
        self.channels['/metrics'].log(metrics, log_time=stamp_ns)
        if not self.ended:
            self.channels['/status'].log({'running': True}, log_time=stamp_ns)

    # --- the sensor and the episode --------------------------------------------------

    def on_scan(self, points_enu: np.ndarray, ranges: np.ndarray, x: np.ndarray,
                stamp_ns: int) -> None:
        """A scan's points (N, 3) in ``map`` (NaN where a ray did not return) and ranges (N,),
        drawn in ``base_link`` by the true state ``x`` (NED/FRD, 13,) of its stamp."""
        hit = np.isfinite(ranges) & np.all(np.isfinite(points_enu), axis=1)
        to_body = frames.quat_conjugate(frames.quat_ned_frd_to_enu_flu(x[3:7]))
        offsets = points_enu[hit] - frames.ned_to_enu(x[0:3])
        data = np.empty((len(offsets), 4), dtype='<f4')
        data[:, :3] = frames.rotate(np.broadcast_to(to_body, (len(offsets), 4)), offsets)
        data[:, 3] = ranges[hit]
        f32 = PackedElementFieldNumericType.Float32
        self.channels['/lidar'].log(PointCloud(
            timestamp=_stamp(stamp_ns), frame_id=BODY_FRAME, pose=_pose(), point_stride=16,
            fields=[PackedElementField(name=n, offset=4 * i, type=f32)
                    for i, n in enumerate(('x', 'y', 'z', 'range'))],
            data=data.tobytes()), log_time=stamp_ns)

    def on_action(self, action: np.ndarray) -> None:
        """The action (4,) the vehicle side gave last."""
        self.action = [float(a) for a in action]

    def on_reward(self, values: dict[str, str], stamp_ns: int) -> None:
        """The reward and its terms of an episode's status
        (:func:`~quad_sim.ros.conversions.status_values`), on ``/metrics``."""
        rewards = {}
        for key, text in values.items():
            if key.startswith('reward'):
                try:
                    value = float(text)
                except ValueError:
                    continue
                if math.isfinite(value):  # JSON has no NaN
                    rewards[key] = value
        self.channels['/metrics'].log(rewards, log_time=stamp_ns)

    def on_end(self, values: dict[str, str], stamp_ns: int) -> None:
        """An episode's end: its reward and terms, and how it ended on ``/status``."""
        self.on_reward(values, stamp_ns)
        self.ended = True
        self.channels['/status'].log({**values, 'running': False}, log_time=stamp_ns)

    def close(self) -> None:
        self.server.stop()


class Feed:
    """Routes the twin's serialised messages, by topic (its name as the twin's nodes use it,
    e.g. ``episode/status``, under any namespace), to a :class:`View`, decimating a stream
    before it decodes it. ``viewer_node`` calls it from its subscriptions, ``replay
    --foxglove`` with a bag's messages. A message it cannot decode is dropped and counted
    (``dropped``, ``last_error``): nothing a peer sends stops the view."""

    def __init__(self, view: View) -> None:
        self.view = view
        self.dropped = 0
        self.last_error = ''
        self.states: dict[int, bytes] = {}  # the latest true states, serialised, by stamp
        self.now_ns = 0  # the latest true state's stamp: the episode's status has none
        self._routes = {
            topics.PATH: self._path, topics.OBSTACLES: self._obstacles,
            topics.GROUND_TRUTH: self._truth, topics.SCAN: self._scan,
            topics.ACTION: self._action, topics.EPISODE_END: self._end,
            topics.STATUS: self._status,
        }

    def route(self, topic: str) -> Callable[[bytes], None] | None:
        """The handler of ``topic``'s serialised messages; None for a topic the view does not
        show."""
        name = topic.lstrip('/')
        for short, handler in self._routes.items():
            if name == short or name.endswith('/' + short):
                return handler
        return None

    def __call__(self, topic: str, data: bytes) -> bool:
        """Route one message; False where it was dropped (bad bytes, bad values)."""
        handler = self.route(topic)
        if handler is None:
            return True
        try:
            handler(data)
        except Exception as err:  # noqa: BLE001 (rclpy's RMWError, MessageError, a bad value)
            self.dropped += 1
            self.last_error = f'{topic}: {err}'
            return False
        return True

    def _path(self, data: bytes) -> None:
        msg = deserialize_message(data, conv.Path)
        self.view.on_path(conv.path_to_waypoints(msg), _ns(*conv.layout_stamp(msg)))

    def _obstacles(self, data: bytes) -> None:
        msg = deserialize_message(data, conv.MarkerArray)
        centers, radii = conv.markers_to_spheres(msg)
        self.view.on_obstacles(centers, radii, _ns(*conv.layout_stamp(msg)))

    def _truth(self, data: bytes) -> None:
        # Every step: its stamp only (a few µs); decoded when drawn or a scan needs it.
        stamp = _ns(*wire.read_stamp(data))
        self.states[stamp] = data
        if len(self.states) > 64:
            del self.states[next(iter(self.states))]
        self.now_ns = stamp
        if self.view.wants_state(stamp):
            self.view.on_truth(wire.read_odometry(data)[1], stamp)

    def _scan(self, data: bytes) -> None:
        stamp = _ns(*wire.read_stamp(data))
        state = self.states.get(stamp)
        if state is None or not self.view.due('lidar'):
            return  # drawn by the pose of its own stamp, or not at all
        msg = deserialize_message(data, conv.PointCloud2)
        if ([f.name for f in msg.fields] != list(conv.SCAN_FIELDS) or msg.point_step != 16
                or msg.is_bigendian or len(msg.data) != 16 * msg.width * msg.height):
            raise conv.MessageError('not a scan cloud of the twin')
        cloud = np.frombuffer(bytes(msg.data), dtype='<f4').reshape(-1, 4).astype(float)
        self.view.on_scan(cloud[:, :3], cloud[:, 3], wire.read_odometry(state)[1], stamp)

    def _action(self, data: bytes) -> None:
        effort = np.asarray(deserialize_message(data, conv.JointState).effort, dtype=float)
        if effort.shape != (4,) or not np.isfinite(effort).all():
            raise conv.MessageError('an action is 4 finite values')
        self.view.on_action(effort)

    def _end(self, data: bytes) -> None:
        msg = deserialize_message(data, conv.DiagnosticStatus)
        self.view.on_end(conv.status_values(msg), self.now_ns)

    def _status(self, data: bytes) -> None:
        """A bag's status of every step (the live node does not subscribe to it): the reward
        and its terms, decimated."""
        if self.view.due('reward'):
            values = conv.status_values(deserialize_message(data, conv.DiagnosticStatus))
            self.view.on_reward(values, self.now_ns)
