"""Messages <-> NumPy for the twin: every node's parsing and building lives here.

Frames: topics are in ENU ``map`` with the body FLU ``base_link`` (REP 103/105); the core works
in NED/FRD, and :mod:`quad_sim.core.frames` is the only place that converts.

- ``odom``, nav_msgs/Odometry: pose in ``map`` (ENU), twist in ``base_link`` (FLU).
- ``cmd/rotor_forces``, sensor_msgs/JointState: ``effort`` = [F1..F4] in N with the model's
  sign (a rotor force acts along +z FRD, so *lift is negative*, hover -1.226 N), stamped with
  the stamp of the state it answers.
- ``cmd/action``, sensor_msgs/JointState: the policy's action, ``name`` =
  ``<action space>/<field>`` (:data:`~quad_sim.core.vehicle.actions.ACTION_FIELDS`),
  ``effort`` = the four values in [-1, 1], stamped with the stamp of the decision's state;
  the sim node flies it through the action space's inner loops (its own config's) until the
  next decision.
- ``scan``, sensor_msgs/PointCloud2: organised 15 x 15 (rows elevation -90° to 90°, columns
  azimuth -168° to 168°), fields x, y, z (ENU ``map``) and range (m); no return: range +inf
  and x, y, z NaN (REP 117).
- ``path``, nav_msgs/Path: the waypoints in ``map`` (the QPMI is rebuilt from them exactly).
- ``obstacles``, visualization_msgs/MarkerArray: a DELETEALL, then one SPHERE per obstacle
  (scale = diameter).
- ``start_pose``, geometry_msgs/PoseStamped: where the next episode starts.
- ``episode/status``, diagnostic_msgs/DiagnosticStatus: episode, step, progress, e, h,
  collision, reward, end reason, failsafe steps, wall seconds since the episode's first step
  (every step; ``episode/end`` carries the last one of each episode).

Parsers raise :class:`MessageError` with what is wrong; nodes log it (throttled) and go on.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path
from sensor_msgs.msg import JointState
from sensor_msgs.msg import PointCloud2
from sensor_msgs.msg import PointField
from visualization_msgs.msg import Marker
from visualization_msgs.msg import MarkerArray

from quad_sim.core import frames
from quad_sim.core.path import checked_waypoints
from quad_sim.core.vehicle.actions import ACTION_FIELDS
from quad_sim.core.world import dynamics

WORLD_FRAME = 'map'
BODY_FRAME = 'base_link'
ODOM_FRAME = 'odom'
LIDAR_FRAME = 'lidar_link'
"""The rangefinder's frame: at the vehicle's centre, along the body's axes (REP 103)."""
ROTOR_NAMES = ('rotor_1', 'rotor_2', 'rotor_3', 'rotor_4')
SCAN_FIELDS = ('x', 'y', 'z', 'range')


class MessageError(ValueError):
    """A message that cannot be used: wrong size, NaN, inconsistent fields."""


def to_time(seconds: float) -> Time:
    sec = math.floor(seconds)
    return Time(sec=int(sec), nanosec=int(round((seconds - sec) * 1e9)) % 1_000_000_000)


def from_time(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_key(stamp: Time) -> tuple[int, int]:
    """An exact, hashable form of a stamp (floats would round)."""
    return (stamp.sec, stamp.nanosec)


MAX_COORDINATE = 1e6
"""The largest coordinate or length a layout message may carry, m: a world of 1000 km, far
beyond any flight, and far below where path lengths and progress overflow."""


def _finite(values: np.ndarray, what: str) -> np.ndarray:
    if not np.all(np.isfinite(values)):
        raise MessageError(f'{what} contains NaN or inf')
    return values


def _in_world(values: np.ndarray, what: str) -> np.ndarray:
    """Finite values no larger than :data:`MAX_COORDINATE` in magnitude."""
    _finite(values, what)
    if values.size and np.abs(values).max() > MAX_COORDINATE:
        raise MessageError(f'{what} has a coordinate beyond {MAX_COORDINATE:g} m '
                           f'({np.abs(values).max():g})')
    return values


def _unit_quaternion(q: np.ndarray, what: str) -> np.ndarray:
    """``q`` (w, x, y, z) renormalised; MessageError unless finite and unit within 1e-3."""
    _finite(q, what)
    norm = math.sqrt(float(q @ q))
    if abs(norm - 1.0) > 1e-3:
        raise MessageError(f'{what} orientation is not a unit quaternion (norm {norm:.4g})')
    return q / norm


# --- state -------------------------------------------------------------------------------

def state_to_odometry(x: np.ndarray, stamp: Time) -> Odometry:
    """Odometry of one packed NED/FRD state ``x`` (13,)."""
    y = enu_state(x).tolist()
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = BODY_FRAME
    pose, twist = msg.pose.pose, msg.twist.twist
    pose.position.x, pose.position.y, pose.position.z = y[0:3]
    pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = y[3:7]
    twist.linear.x, twist.linear.y, twist.linear.z = y[7:10]
    twist.angular.x, twist.angular.y, twist.angular.z = y[10:13]
    return msg


def odometry_to_state(msg: Odometry) -> np.ndarray:
    """The packed NED/FRD state (13,) of an Odometry; raises MessageError if unusable."""
    pose, twist = msg.pose.pose, msg.twist.twist
    p, q, v, w = pose.position, pose.orientation, twist.linear, twist.angular
    return state_of_enu(np.array([p.x, p.y, p.z, q.w, q.x, q.y, q.z, v.x, v.y, v.z,
                                  w.x, w.y, w.z]))


def tf_chain(truth: np.ndarray, estimate: np.ndarray
             ) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``map -> odom`` and ``odom -> base_link`` (REP 105) of a true and an estimated packed
    state (NED/FRD, 13,), each as (translation ENU (3,), quaternion (x, y, z, w)):
    ``odom -> base_link`` is the estimate, ``map -> odom`` what carries it onto the truth
    (the identity where they agree)."""
    p_true, q_true = frames.ned_to_enu(truth[0:3]), frames.quat_ned_frd_to_enu_flu(truth[3:7])
    p_est = frames.ned_to_enu(estimate[0:3])
    q_est = frames.quat_ned_frd_to_enu_flu(estimate[3:7])
    q_map = frames.quat_multiply(q_true, frames.quat_conjugate(q_est))
    p_map = p_true - frames.quat_to_matrix(q_map) @ p_est
    xyzw = np.r_[1:4, 0]
    return (p_map, q_map[xyzw]), (p_est, q_est[xyzw])


def enu_state(x: np.ndarray) -> np.ndarray:
    """The odometry values (13,) of a packed NED/FRD state: ENU position, the FLU-to-ENU
    quaternion (w, x, y, z), FLU linear and angular velocity."""
    return frames.state_ned_frd_to_enu_flu(np.reshape(x, dynamics.STATE_SIZE))


def state_of_enu(y: np.ndarray) -> np.ndarray:
    """Inverse of :func:`enu_state`, for values from a message: raises MessageError on NaN,
    inf or a quaternion that is not a unit one (within 1e-3; it is renormalised)."""
    y = _finite(np.asarray(y, dtype=float), 'odometry')
    y[dynamics.QUATERNION] = _unit_quaternion(y[dynamics.QUATERNION], 'odometry')
    return frames.state_enu_flu_to_ned_frd(y)


# --- command -----------------------------------------------------------------------------

def forces_to_command(forces: np.ndarray, stamp: Time) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(ROTOR_NAMES)
    msg.effort = [float(f) for f in np.asarray(forces).reshape(4)]
    return msg


def command_to_forces(msg: JointState) -> np.ndarray:
    """Rotor forces (4,), N; raises MessageError on a wrong length or NaN/inf."""
    return forces_of_effort(msg.effort)


def forces_of_effort(effort) -> np.ndarray:
    """Rotor forces (4,) of a command's ``effort``; raises MessageError on a wrong length or
    NaN/inf."""
    effort = np.asarray(effort, dtype=float)
    if effort.shape != (4,):
        raise MessageError(f'command must carry 4 rotor forces in effort, got {effort.size}')
    return _finite(effort, 'command')


def action_names(space: str) -> list[str]:
    """The joint names of an action of ``space`` (one of ``ACTION_FIELDS``)."""
    return [f'{space}/{field}' for field in ACTION_FIELDS[space]]


def action_to_message(action: np.ndarray, space: str, stamp: Time) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = action_names(space)
    msg.effort = [float(a) for a in np.asarray(action).reshape(4)]
    return msg


def message_to_action(msg: JointState, space: str) -> np.ndarray:
    """The action (4,) of a ``cmd/action`` message for a node that flies ``space``."""
    return action_of_joints(list(msg.name), msg.effort, space)


def action_of_joints(names: list[str], effort, space: str) -> np.ndarray:
    """The action (4,) of a ``cmd/action`` message's names and efforts; raises MessageError
    on another action space's names (the sender flies another config), a wrong length or
    NaN/inf."""
    expected = action_names(space)
    if names != expected:
        raise MessageError(
            f'action names {names} are not those of {space} {expected}: the policy flies '
            'another action space than this node (give every node the same config)')
    effort = np.asarray(effort, dtype=float)
    if effort.shape != (4,):
        raise MessageError(f'action must carry 4 values in effort, got {effort.size}')
    return _finite(effort, 'action')


# --- LIDAR -------------------------------------------------------------------------------

def scan_to_cloud(
    ranges: np.ndarray, directions_ned: np.ndarray, origin_ned: np.ndarray,
    max_range: float, stamp: Time,
) -> PointCloud2:
    """Organised PointCloud2 of ranges (H, W) along world NED directions (H*W, 3) from
    ``origin_ned`` (3,); rays at ``max_range`` are no return (REP 117: +inf, NaN points)."""
    h, w = ranges.shape
    cloud, dense = cloud_points(ranges, directions_ned, origin_ned, max_range)
    msg = PointCloud2()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.height, msg.width = h, w
    msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                  for i, n in enumerate(SCAN_FIELDS)]
    msg.is_bigendian = False
    msg.point_step = 16
    msg.row_step = 16 * w
    msg.is_dense = dense
    msg.data = cloud.tobytes()
    return msg


def cloud_points(
    ranges: np.ndarray, directions_ned: np.ndarray, origin_ned: np.ndarray, max_range: float
) -> tuple[np.ndarray, bool]:
    """The points (H*W, 4) float32 (x, y, z ENU, range) of a scan cloud, and whether every ray
    returned (``is_dense``)."""
    r = ranges.reshape(-1).astype(np.float32)
    hits = r < max_range
    points = frames.ned_to_enu(origin_ned + directions_ned * r[:, None].astype(float))
    cloud = np.empty((r.size, 4), dtype=np.float32)
    cloud[:, :3] = np.where(hits[:, None], points, np.nan)
    cloud[:, 3] = np.where(hits, r, np.inf)
    return cloud, bool(hits.all())


def cloud_to_ranges(msg: PointCloud2, shape: tuple[int, int], max_range: float) -> np.ndarray:
    """Ranges (H, W) float32 of a scan cloud, no-return rays at ``max_range``."""
    return ranges_of_cloud(msg.height, msg.width,
                           [(f.name, f.offset, f.datatype) for f in msg.fields],
                           msg.is_bigendian, msg.point_step, msg.row_step, msg.data, shape,
                           max_range)


def ranges_of_cloud(
    height: int, width: int, fields: list[tuple[str, int, int]], is_bigendian: bool,
    point_step: int, row_step: int, data, shape: tuple[int, int], max_range: float,
) -> np.ndarray:
    """:func:`cloud_to_ranges` of a cloud's layout, its fields as (name, offset, datatype)
    and its data (bytes-like)."""
    names = [name for name, _, _ in fields]
    if (height, width) != shape:
        raise MessageError(f'scan must be organised {shape}, got {(height, width)}')
    if 'range' not in names:
        raise MessageError(f'scan has no range field (fields {names})')
    _, offset, datatype = fields[names.index('range')]
    if datatype != PointField.FLOAT32 or is_bigendian:
        raise MessageError('scan range field must be little-endian float32')
    if point_step < offset + 4 or len(data) != point_step * height * width \
            or row_step != point_step * width:
        raise MessageError(f'scan data size {len(data)} does not match its layout')
    raw = np.frombuffer(data, dtype=np.uint8).reshape(-1, point_step)
    return checked_ranges(raw[:, offset:offset + 4].copy().view('<f4').reshape(shape),
                          max_range)


def checked_ranges(r: np.ndarray, max_range: float) -> np.ndarray:
    """A cloud's ranges (H, W) float32, no-return rays (+inf) at ``max_range``; raises
    MessageError on NaN or a negative range."""
    if np.any(np.isnan(r)) or np.any(r < 0):
        raise MessageError('scan ranges must be >= 0 (or +inf for no return)')
    return np.minimum(r, np.float32(max_range))


# --- scenario ----------------------------------------------------------------------------

def waypoints_to_path(waypoints_ned: np.ndarray, stamp: Time) -> Path:
    msg = Path()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    for p in frames.ned_to_enu(np.asarray(waypoints_ned, dtype=float)):
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(c) for c in p)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def path_to_waypoints(msg: Path) -> np.ndarray:
    """NED waypoints (n, 3); raises MessageError for fewer than 3 or non-finite ones."""
    p = np.array([[s.pose.position.x, s.pose.position.y, s.pose.position.z]
                  for s in msg.poses], dtype=float).reshape(-1, 3)
    if len(p) < 3:
        raise MessageError(f'path needs at least 3 waypoints, got {len(p)}')
    _in_world(p, 'path')  # first: the differences of larger coordinates overflow
    try:  # the QPMI's own rule: a path the parser passes, the core takes
        checked_waypoints(p)
    except ValueError as err:
        raise MessageError(str(err)) from None
    return frames.enu_to_ned(p)


def spheres_to_markers(centers_ned: np.ndarray, radii: np.ndarray, stamp: Time) -> MarkerArray:
    clear = Marker(action=Marker.DELETEALL)  # first, so it also carries the array's stamp
    clear.header.frame_id = WORLD_FRAME
    clear.header.stamp = stamp
    out = MarkerArray(markers=[clear])
    for i, (c, r) in enumerate(zip(frames.ned_to_enu(np.asarray(centers_ned)), radii)):
        m = Marker(ns='obstacles', id=i, type=Marker.SPHERE, action=Marker.ADD)
        m.header.stamp = stamp
        m.header.frame_id = WORLD_FRAME
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in c)
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 2.0 * float(r)
        m.color.r, m.color.g, m.color.b, m.color.a = 0.6, 0.6, 0.6, 0.6
        out.markers.append(m)
    return out


def markers_to_spheres(msg: MarkerArray) -> tuple[np.ndarray, np.ndarray]:
    """NED centres (K, 3) and radii (K,) of the SPHERE markers (after the last DELETEALL)."""
    centers, radii = [], []
    for m in msg.markers:
        if m.action == Marker.DELETEALL:
            centers, radii = [], []
        elif m.action == Marker.ADD and m.type == Marker.SPHERE:
            radius = m.scale.x / 2.0  # (0 for the smallest positive diameter)
            if not (m.scale.x == m.scale.y == m.scale.z) or not radius > 0:
                raise MessageError(f'obstacle {m.id} is not a sphere of positive size')
            centers.append([m.pose.position.x, m.pose.position.y, m.pose.position.z])
            radii.append(radius)
    c = _in_world(np.array(centers, dtype=float).reshape(-1, 3), 'obstacles')
    return frames.enu_to_ned(c), _in_world(np.array(radii, dtype=float), 'obstacle radii')


def layout_stamp(msg: Path | MarkerArray | PoseStamped) -> tuple[int, int]:
    """The stamp of a layout message (a MarkerArray's is its first marker's)."""
    if isinstance(msg, MarkerArray):
        if not msg.markers:
            raise MessageError('obstacles: an empty MarkerArray (expected a DELETEALL first)')
        return stamp_key(msg.markers[0].header.stamp)
    return stamp_key(msg.header.stamp)


def start_to_pose(position_ned: np.ndarray, yaw: float, stamp: Time) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    p = frames.ned_to_enu(np.asarray(position_ned, dtype=float))
    q = frames.quat_ned_frd_to_enu_flu(frames.euler_to_quat(np.array([0.0, 0.0, yaw])))
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(c) for c in p)
    o = msg.pose.orientation
    o.w, o.x, o.y, o.z = (float(c) for c in q)
    return msg


def pose_to_start(msg: PoseStamped) -> tuple[np.ndarray, float]:
    """NED start position (3,) and yaw (rad) of a start pose (level attitude assumed)."""
    p = np.array([msg.pose.position.x, msg.pose.position.y, msg.pose.position.z])
    o = msg.pose.orientation
    q = _unit_quaternion(np.array([o.w, o.x, o.y, o.z]), 'start pose')
    euler = frames.quat_to_euler(frames.quat_enu_flu_to_ned_frd(q))
    return frames.enu_to_ned(_in_world(p, 'start pose')), float(euler[2])


# --- episode status ----------------------------------------------------------------------

STATUS_KEYS = ('episode', 'step', 'progress', 'cross_track_error', 'vertical_track_error',
               'collision', 'reward', 'end_reason', 'missed_commands', 'wall_time_s')


def status_message(values: dict[str, object]) -> DiagnosticStatus:
    end = values.get('end_reason') or ''
    return DiagnosticStatus(
        level=DiagnosticStatus.OK if end in ('', 'reached_end') else DiagnosticStatus.WARN,
        name='quad_sim/episode',
        message=end or 'running',
        hardware_id='quad_sim',
        # Every status has the keys in order; an episode's last ones add what they carry
        # (realtime: its latency figures).
        values=[KeyValue(key=k, value=str(values.get(k, ''))) for k in STATUS_KEYS]
        + [KeyValue(key=k, value=str(v)) for k, v in values.items() if k not in STATUS_KEYS],
    )


def status_values(msg: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.values}
