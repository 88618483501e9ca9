"""The live view: the twin in Foxglove's own schemas over the Foxglove WebSocket protocol.

A :class:`View` runs the ``foxglove-sdk`` server in-process (no ROS install needed, bound to
127.0.0.1 unless told otherwise) and is fed the twin's messages as they come, by the
``viewer_node`` (live, over DDS) or by ``replay --foxglove`` (from a bag). It shows:

- ``/scene`` (SceneUpdate): the path (its QPMI, sampled every 0.5 m) and the spheres, in
  ``map``; sent again every second for a client that joins late;
- ``/tf`` (FrameTransforms): ``map -> base_link``, the true pose;
- ``/vehicle`` (SceneUpdate): the vehicle (its arms and rotors, in ``base_link``) and its
  trail (one point every 0.1 s of sim time, the last 3,000);
- ``/lidar`` (PointCloud): the scan's returns in ``base_link``, with their range (colour by
  it in the 3D panel);
- ``/metrics`` (JSON): the path errors and progress (the core's tracking of the true
  position), the speed, the action; the reward and its terms at an episode's end (from a
  bag, at every frame);
  ``/status`` (JSON): running, or how the episode ended.

It reads one message a step (the true state) and one a decision (the scan, the action): the
episode's status, built and sent every step for a subscriber, would cost the sim's loop more
than the view itself (its end comes on ``episode/end``). What it draws is decimated by wall
time (``rate`` Hz, 30 by default), so a view costs the lockstep loop little more than its
callbacks that drop a message. Message times are the twin's stamps (sim time in lockstep).
"""

from __future__ import annotations

import math
import struct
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

from quad_sim.core import dynamics
from quad_sim.core import frames
from quad_sim.core import guidance
from quad_sim.core.path import QPMI
from quad_sim.ros import conversions as conv
from quad_sim.ros import topics
from quad_sim.ros import wire
from quad_sim.ros.conversions import BODY_FRAME
from quad_sim.ros.conversions import WORLD_FRAME

TOPICS = ('/scene', '/tf', '/vehicle', '/lidar', '/metrics', '/status')
"""What a client can subscribe to."""
PORT = topics.FOXGLOVE_PORT
TRAIL_PERIOD_S = 0.1
TRAIL_POINTS = 3000
SCENE_PERIOD_S = 1.0
PATH_SPACING_M = 0.5


def _stamp(ns: int) -> Timestamp:
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _vector(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quaternion(wxyz) -> Quaternion:
    w, x, y, z = (float(v) for v in wxyz)
    return Quaternion(x=x, y=y, z=z, w=w)


def _pose(position=(0.0, 0.0, 0.0), quat_wxyz=(1.0, 0.0, 0.0, 0.0)) -> Pose:
    return Pose(position=_vector(position), orientation=_quaternion(quat_wxyz))


def _rotate(quat_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``v`` (..., 3) turned by the unit quaternion (w, x, y, z)."""
    return frames.quat_to_matrix(np.asarray(quat_wxyz, dtype=float)[None])[0] @ v.T


def _conjugate(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


class View:
    """The Foxglove server and its channels; feed it with the ``on_*`` methods (each takes the
    twin's decoded data: NED/FRD states as the core packs them, ENU points as the scan has
    them, stamps in nanoseconds)."""

    def __init__(self, host: str = '127.0.0.1', port: int = PORT, rate: float = 30.0) -> None:
        if not rate > 0:
            raise ValueError(f'rate must be > 0, got {rate}')
        if not 0 <= port <= 65535:
            raise ValueError(f'port must be in [0, 65535], got {port}')
        self.context = foxglove.Context()
        self.scene = SceneUpdateChannel('/scene', context=self.context)
        self.tf = FrameTransformsChannel('/tf', context=self.context)
        self.vehicle = SceneUpdateChannel('/vehicle', context=self.context)
        self.lidar = PointCloudChannel('/lidar', context=self.context)
        self.metrics = Channel('/metrics', message_encoding='json', context=self.context)
        self.status = Channel('/status', message_encoding='json', context=self.context)
        self.server = foxglove.start_server(name='quad-twin', host=host, port=port,
                                            context=self.context)
        self.port = self.server.port
        self.period = 1.0 / rate
        self._last: dict[str, float] = {}
        self._scene: SceneUpdate | None = None
        self._path: np.ndarray | None = None  # NED waypoints of the layout being assembled
        self._spheres: tuple[np.ndarray, np.ndarray] | None = None
        self.trail: deque[np.ndarray] = deque(maxlen=TRAIL_POINTS)
        self._trail_ns = -1
        self._tracking = None  # the core's tracking of the true position, when a path is in
        self.ended = False  # the episode shown has ended (until the next one's path)
        self.action: list[float] = []
        self.speed = 0.0
        self.now_ns = 0  # the stamp of the latest true state: the episode's status has none

    def due(self, stream: str, period: float | None = None, mark: bool = True) -> bool:
        """Whether ``stream`` is due again (wall-clock decimation); marks it sent if so
        (unless ``mark`` is false: a peek)."""
        now = time.monotonic()
        if now - self._last.get(stream, -math.inf) < (period or self.period):
            return False
        if mark:
            self._last[stream] = now
        return True

    def wants_state(self, stamp_ns: int) -> bool:
        """Whether a true state of ``stamp_ns`` would be drawn (a trail point is due by sim
        time, or a frame by wall time): the feed decodes only those."""
        return (self._trail_ns < 0 or stamp_ns - self._trail_ns >= TRAIL_PERIOD_S * 1e9
                or self.due('tf', mark=False)
                or (self._scene is not None and self.due('scene', SCENE_PERIOD_S, mark=False)))

    # --- the layout ------------------------------------------------------------------

    def on_path(self, waypoints_ned: np.ndarray, stamp_ns: int) -> None:
        self._path = np.asarray(waypoints_ned, dtype=float)
        self._qpmi = QPMI(self._path)
        self._tracking = None
        self.ended = False
        self.trail.clear()
        self._trail_ns = -1
        self._layout(stamp_ns)

    def on_obstacles(self, centers_ned: np.ndarray, radii: np.ndarray, stamp_ns: int) -> None:
        self._spheres = (np.asarray(centers_ned, dtype=float), np.asarray(radii, dtype=float))
        self._layout(stamp_ns)

    def _layout(self, stamp_ns: int) -> None:
        entities = []
        if self._path is not None:
            path = self._qpmi
            s = np.linspace(0.0, float(path.length[0]),
                            max(2, int(path.length[0] / PATH_SPACING_M) + 1))
            points = frames.ned_to_enu(path.position(s[None])[0])
            entities.append(SceneEntity(
                timestamp=_stamp(stamp_ns), frame_id=WORLD_FRAME, id='path',
                lines=[LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=0.3,
                                     scale_invariant=False, pose=_pose(),
                                     points=[Point3(x=float(p[0]), y=float(p[1]),
                                                    z=float(p[2])) for p in points],
                                     color=Color(r=0.85, g=0.15, b=0.1, a=1.0))]))
        if self._spheres is not None:
            centers, radii = self._spheres
            spheres = [SpherePrimitive(pose=_pose(frames.ned_to_enu(c)),
                                       size=Vector3(x=2 * r, y=2 * r, z=2 * r),
                                       color=Color(r=0.55, g=0.55, b=0.6, a=0.8))
                       for c, r in zip(centers, radii) if r > 0]
            entities.append(SceneEntity(timestamp=_stamp(stamp_ns), frame_id=WORLD_FRAME,
                                        id='obstacles', spheres=spheres))
        self._scene = SceneUpdate(entities=entities)
        self.scene.log(self._scene, log_time=stamp_ns)
        self._last['scene'] = time.monotonic()

    # --- the vehicle -----------------------------------------------------------------

    def on_truth(self, x: np.ndarray, stamp_ns: int) -> None:
        """A true state (NED/FRD, 13,): the transforms, the trail and the vehicle."""
        position = frames.ned_to_enu(x[0:3])
        quat = frames.quat_ned_frd_to_enu_flu(x[3:7])
        self.speed = float(np.linalg.norm(x[7:10]))
        if self._trail_ns < 0 or stamp_ns - self._trail_ns >= TRAIL_PERIOD_S * 1e9:
            self.trail.append(position)
            self._trail_ns = stamp_ns
        if self._scene is not None and self.due('scene', SCENE_PERIOD_S):
            self.scene.log(self._scene, log_time=stamp_ns)
        if self.due('tf'):
            self._transforms(position, quat, stamp_ns)
            self._vehicle(stamp_ns)
            self._metrics(x, stamp_ns)

    def _metrics(self, x: np.ndarray, stamp_ns: int) -> None:
        metrics = {'speed': self.speed, 'action': self.action}
        if self._path is not None:
            previous = self._tracking
            hint = np.zeros(1) if previous is None else previous.s
            tr = guidance.track(self._qpmi, x[None, 0:3],
                                dynamics.QuadState(x[None]).velocity_ned, hint,
                                previous=previous)
            self._tracking = tr
            metrics |= {'progress': float(tr.progress[0]),
                        'cross_track_error': float(tr.cross_track[0]),
                        'vertical_track_error': float(tr.vertical_track[0])}
        self.metrics.log(metrics, log_time=stamp_ns)
        if not self.ended:
            self.status.log({'running': True}, log_time=stamp_ns)

    def _transforms(self, position: np.ndarray, quat: np.ndarray, stamp_ns: int) -> None:
        self.tf.log(FrameTransforms(transforms=[FrameTransform(
            timestamp=_stamp(stamp_ns), parent_frame_id=WORLD_FRAME, child_frame_id=BODY_FRAME,
            translation=_vector(position), rotation=_quaternion(quat))]), log_time=stamp_ns)

    def _vehicle(self, stamp_ns: int) -> None:
        t = _stamp(stamp_ns)
        arms = [CubePrimitive(pose=_pose(quat_wxyz=(math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))),
                              size=Vector3(x=1.0, y=0.08, z=0.05),
                              color=Color(r=0.1, g=0.1, b=0.1, a=1.0))
                for a in (math.pi / 4, -math.pi / 4)]
        rotors = [SpherePrimitive(pose=_pose((0.5 * math.cos(a), 0.5 * math.sin(a), 0.05)),
                                  size=Vector3(x=0.3, y=0.3, z=0.04),
                                  color=Color(r=0.2, g=0.4, b=0.9, a=0.9))
                  for a in (math.pi / 4, 3 * math.pi / 4, -3 * math.pi / 4, -math.pi / 4)]
        body = SceneEntity(timestamp=t, frame_id=BODY_FRAME, id='vehicle', frame_locked=True,
                           cubes=arms, spheres=rotors)
        trail = SceneEntity(timestamp=t, frame_id=WORLD_FRAME, id='trail', lines=[
            LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=2.0,
                          scale_invariant=True, pose=_pose(),
                          points=[Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                                  for p in self.trail],
                          color=Color(r=0.1, g=0.45, b=0.85, a=1.0))])
        self.vehicle.log(SceneUpdate(entities=[body, trail]), log_time=stamp_ns)

    # --- the sensor and the episode --------------------------------------------------

    def on_scan(self, points_enu: np.ndarray, ranges: np.ndarray, x: np.ndarray,
                stamp_ns: int) -> None:
        """A scan's points (N, 3) in ``map`` (NaN where a ray did not return) and ranges (N,),
        drawn in ``base_link`` by the true state ``x`` (NED/FRD, 13,) of its stamp."""
        hit = np.isfinite(ranges) & np.all(np.isfinite(points_enu), axis=1)
        position = frames.ned_to_enu(x[0:3])
        quat = frames.quat_ned_frd_to_enu_flu(x[3:7])
        body = _rotate(_conjugate(quat), points_enu[hit] - position).T
        data = np.empty((body.shape[0], 4), dtype='<f4')
        data[:, :3] = body
        data[:, 3] = ranges[hit]
        f32 = PackedElementFieldNumericType.Float32
        self.lidar.log(PointCloud(
            timestamp=_stamp(stamp_ns), frame_id=BODY_FRAME, pose=_pose(), point_stride=16,
            fields=[PackedElementField(name=n, offset=4 * i, type=f32)
                    for i, n in enumerate(('x', 'y', 'z', 'range'))],
            data=data.tobytes()), log_time=stamp_ns)

    def on_action(self, action: list[float]) -> None:
        self.action = [float(a) for a in action]

    def on_reward(self, values: dict[str, str], stamp_ns: int) -> None:
        """The reward and its terms of an episode's status
        (:func:`~quad_sim.ros.conversions.status_values`), on ``/metrics``."""
        rewards = {}
        for key, text in values.items():
            if key.startswith('reward'):
                try:
                    rewards[key] = float(text)
                except ValueError:
                    continue
        self.metrics.log(rewards, log_time=stamp_ns)

    def on_end(self, values: dict[str, str], stamp_ns: int) -> None:
        """An episode's end: its reward and terms, and how it ended on ``/status``."""
        self.on_reward(values, stamp_ns)
        self.ended = True
        self.status.log({**values, 'running': False}, log_time=stamp_ns)

    def close(self) -> None:
        self.server.stop()


class Feed:
    """Routes the twin's serialised messages, by topic (its name as the twin's nodes use it,
    e.g. ``episode/status``, under any namespace), to a :class:`View`, decimating a stream
    before it decodes it. ``viewer_node`` calls it from its subscriptions, ``replay
    --foxglove`` with a bag's messages. A message it cannot decode is dropped, counted."""

    def __init__(self, view: View) -> None:
        self.view = view
        self.dropped = 0
        self.states: dict[int, bytes] = {}  # the latest true states, serialised, by stamp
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

    def __call__(self, topic: str, data: bytes) -> None:
        handler = self.route(topic)
        if handler is None:
            return
        try:
            handler(data)
        except (conv.MessageError, ValueError, TypeError, IndexError, struct.error):
            self.dropped += 1

    def _path(self, data: bytes) -> None:
        msg = deserialize_message(data, conv.Path)
        self.view.on_path(conv.path_to_waypoints(msg), _ns(msg.header.stamp))

    def _obstacles(self, data: bytes) -> None:
        msg = deserialize_message(data, conv.MarkerArray)
        centers, radii = conv.markers_to_spheres(msg)
        stamp = msg.markers[0].header.stamp if msg.markers else None
        self.view.on_obstacles(centers, radii, 0 if stamp is None else _ns(stamp))

    def _truth(self, data: bytes) -> None:
        # Every step: its stamp only (a few µs); decoded when drawn or a scan needs it.
        sec, nanosec = wire.read_stamp(data)
        stamp = sec * 1_000_000_000 + nanosec
        self.states[stamp] = data
        if len(self.states) > 64:
            del self.states[next(iter(self.states))]
        self.view.now_ns = stamp
        if self.view.wants_state(stamp):
            self.view.on_truth(wire.read_odometry(data)[1], stamp)

    def _scan(self, data: bytes) -> None:
        sec, nanosec = wire.read_stamp(data)
        state = self.states.get(sec * 1_000_000_000 + nanosec)
        if state is None or not self.view.due('lidar'):
            return  # drawn by the pose of its own stamp, or not at all
        msg = deserialize_message(data, conv.PointCloud2)
        if ([f.name for f in msg.fields] != list(conv.SCAN_FIELDS) or msg.point_step != 16
                or msg.is_bigendian or len(msg.data) != 16 * msg.width * msg.height):
            raise conv.MessageError('not a scan cloud of the twin')
        cloud = np.frombuffer(bytes(msg.data), dtype='<f4').reshape(-1, 4).astype(float)
        self.view.on_scan(cloud[:, :3], cloud[:, 3], wire.read_odometry(state)[1],
                          _ns(msg.header.stamp))

    def _end(self, data: bytes) -> None:
        msg = deserialize_message(data, conv.DiagnosticStatus)
        self.view.on_end(conv.status_values(msg), self.view.now_ns)

    def _status(self, data: bytes) -> None:
        """A bag's status of every step (the live node does not subscribe to it): the reward
        and its terms, decimated."""
        if self.view.due('reward'):
            values = conv.status_values(deserialize_message(data, conv.DiagnosticStatus))
            self.view.on_reward(values, self.view.now_ns)

    def _action(self, data: bytes) -> None:
        self.view.on_action(deserialize_message(data, conv.JointState).effort)


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
