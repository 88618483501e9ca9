"""Property-based tests of every decoder of outside input: the CDR readers, the message parsers,
the config and scenario loaders and the bag reader.

Whatever bytes or values come in, a decoder either gives a finite, in-range result or raises
its module's own clear error (MessageError for messages; ValueError or FileNotFoundError
naming the file for configs and bags), never an IndexError, struct.error, TypeError, a NaN
that slipped through, or a hang."""

import contextlib
import dataclasses
import io
import math
import signal
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck
from hypothesis import given
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from mcap.records import Footer
from mcap.stream_reader import StreamReader
from rclpy.serialization import deserialize_message
from rclpy.serialization import serialize_message
from std_msgs.msg import Header
from test_conversions import random_state

from quad_sim.core import frames
from quad_sim.core.config import SimConfig
from quad_sim.core.config import to_mapping
from quad_sim.core.path import QPMI
from quad_sim.core.vehicle.actions import ACTION_FIELDS
from quad_sim.core.world import lidar
from quad_sim.core.world.scenarios import BUILTIN
from quad_sim.core.world.scenarios import PathGenerator
from quad_sim.core.world.scenarios import ScenarioSpec
from quad_sim.core.world.scenarios import SphereGenerator
from quad_sim.core.world.scenarios import get_scenario
from quad_sim.core.world.scenarios import load_scenario
from quad_sim.ros import bag
from quad_sim.ros import conversions as conv
from quad_sim.ros import topics
from quad_sim.ros import wire
from quad_train.config import PRESET_DIR
from quad_train.config import Stage
from quad_train.config import TrainConfig

# Huge values overflow on their way to an error (a quaternion's norm, a path's differences):
# expected, and every result is checked for NaN and inf itself.
pytestmark = pytest.mark.filterwarnings('ignore::RuntimeWarning')

ROOT = Path(__file__).resolve().parents[1]
SHAPE = lidar.LidarConfig().shape
MAX_RANGE = 25.0
CODEC = wire.CloudCodec(SHAPE)
SPACES = tuple(ACTION_FIELDS)
ODOMETRY = 'nav_msgs/msg/Odometry'

# Sized for the whole file to run in well under a minute on a shared 2-core machine.
FAST = settings(max_examples=150, deadline=None)
SLOW = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


class Hang(BaseException):
    """Not an Exception: the bag reader swallows every Exception at a cut."""


@contextlib.contextmanager
def time_limit(seconds: float):
    def expired(signum, frame):
        raise Hang(f'still running after {seconds} s')

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


# --- values -------------------------------------------------------------------------------

EDGES = (0.0, -0.0, 1.0, -1.0, 1e-7, 5e-324, 1e6, -1e6, 1e6 + 1, 1e154, 1e300,
         1.7976931348623157e308, -1e308, math.inf, -math.inf, math.nan)
FLOATS = st.floats() | st.sampled_from(EDGES)
MODERATE = st.floats(-1e3, 1e3)
NUMBERS = FLOATS | MODERATE
# rclpy strings are UTF-8 without NUL (a C string in the middle of the conversion).
TEXT = st.text(st.characters(blacklist_categories=('Cs',), blacklist_characters='\x00'),
               max_size=12)
STAMPS = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))


def time_of(stamp: tuple[int, int]) -> conv.Time:
    return conv.Time(sec=stamp[0], nanosec=stamp[1])


@st.composite
def quaternions(draw) -> np.ndarray:
    """(w, x, y, z): unit ones mostly, then nearly unit ones and any four numbers."""
    kind = draw(st.sampled_from(['unit', 'unit', 'near', 'any']))
    if kind == 'any':
        return np.array(draw(st.lists(NUMBERS, min_size=4, max_size=4)))
    q = np.array(draw(st.lists(st.floats(-1, 1), min_size=4, max_size=4)))
    if not np.linalg.norm(q) > 1e-3:
        q = np.array([1.0, 0.0, 0.0, 0.0])
    q /= np.linalg.norm(q)
    return q * (1.0 + draw(st.floats(-2e-3, 2e-3))) if kind == 'near' else q


# --- checks of a decoded value ------------------------------------------------------------

def check_stamp(stamp) -> None:
    sec, nanosec = stamp
    assert type(sec) is int and type(nanosec) is int
    assert -2**31 <= sec < 2**31 and 0 <= nanosec < 2**32


def check_state(x: np.ndarray) -> None:
    assert x.shape == (13,) and x.dtype == float and np.all(np.isfinite(x))
    assert abs(np.linalg.norm(x[3:7]) - 1.0) < 1e-12


def check_four(v: np.ndarray) -> None:
    assert v.shape == (4,) and np.all(np.isfinite(v))


def check_ranges(r: np.ndarray) -> None:
    assert r.shape == SHAPE and r.dtype == np.float32
    assert np.all(r >= 0) and np.all(r <= MAX_RANGE)  # (NaN fails both)


def check_stamped(check):
    def checked(value) -> None:
        check_stamp(value[0])
        check(value[1])
    return checked


READERS = [('stamp', wire.read_stamp, check_stamp),
           ('odometry', wire.read_odometry, check_stamped(check_state)),
           ('command', wire.read_command, check_stamped(check_four)),
           ('scan', lambda d: CODEC.ranges(d, MAX_RANGE), check_stamped(check_ranges))]
READERS += [(f'action {s}', lambda d, s=s: wire.read_action(d, s), check_stamped(check_four))
            for s in SPACES]


def decode_all(data: bytes) -> dict[str, object]:
    """Every CDR reader of ``data``: its checked value, or None for a MessageError."""
    out = {}
    for name, read, check in READERS:
        try:
            value = read(data)
        except conv.MessageError:
            out[name] = None
            continue
        check(value)
        out[name] = value
    return out


def same_outcome(read, parse) -> None:
    """``read`` (of bytes) and ``parse`` (of rclpy's message) both raise MessageError, or
    both give the same stamp and values."""
    try:
        expected = parse()
    except conv.MessageError:
        with pytest.raises(conv.MessageError):
            read()
        return
    stamp, value = read()
    assert stamp == expected[0]
    assert np.array_equal(value, expected[1])


# --- 1. the CDR readers of wire ------------------------------------------------------------

@st.composite
def odometries(draw) -> conv.Odometry:
    msg = conv.state_to_odometry(random_state(draw(st.integers(0, 2**32 - 1))),
                                 time_of(draw(STAMPS)))
    msg.header.frame_id, msg.child_frame_id = draw(TEXT), draw(TEXT)
    pose, twist = msg.pose.pose, msg.twist.twist
    o = pose.orientation
    o.w, o.x, o.y, o.z = (float(c) for c in draw(quaternions()))
    for vector in (pose.position, twist.linear, twist.angular):
        for axis in 'xyz':
            if draw(st.booleans()):
                setattr(vector, axis, draw(NUMBERS))
    msg.pose.covariance[draw(st.integers(0, 35))] = draw(FLOATS)
    return msg


@st.composite
def joint_states(draw) -> conv.JointState:
    """A command, an action of some space, or any names and sequences."""
    names = draw(st.sampled_from([list(conv.ROTOR_NAMES)] + [conv.action_names(s)
                                                             for s in SPACES] + [None]))
    if names is None:
        names = draw(st.lists(TEXT, max_size=5))
    if draw(st.booleans()):
        effort = draw(st.lists(MODERATE, min_size=4, max_size=4))
    else:
        effort = draw(st.lists(NUMBERS, max_size=6))
    return conv.JointState(header=Header(stamp=time_of(draw(STAMPS)), frame_id=draw(TEXT)),
                           name=names, position=draw(st.lists(NUMBERS, max_size=3)),
                           velocity=draw(st.lists(NUMBERS, max_size=3)), effort=effort)


@st.composite
def clouds(draw) -> conv.PointCloud2:
    """Scan clouds of the twin's layout, mostly, with any ranges; or another layout."""
    h, w = draw(st.sampled_from([SHAPE] * 4 + [(1, SHAPE[0] * SHAPE[1]), (SHAPE[0], 14),
                                               (0, 0)]))
    fields = [conv.PointField(name=n, offset=4 * i, datatype=conv.PointField.FLOAT32, count=1)
              for i, n in enumerate(conv.SCAN_FIELDS)]
    step = 16
    if draw(st.integers(0, 3)) == 0:  # another publisher's fields
        fields = draw(st.lists(st.builds(
            conv.PointField, name=st.sampled_from(conv.SCAN_FIELDS + ('i',)) | TEXT,
            offset=st.integers(0, 24) | st.integers(0, 2**32 - 1),
            datatype=st.integers(0, 255) | st.just(conv.PointField.FLOAT32),
            count=st.integers(0, 2**32 - 1)), max_size=5))
        step = draw(st.integers(0, 40) | st.integers(0, 2**32 - 1))
    data = bytearray(step * h * w if step * h * w < 1 << 16 else draw(st.integers(0, 64)))
    names = [f.name for f in fields]
    if 'range' in names and step * h * w == len(data) and step:
        offset = fields[names.index('range')].offset
        if offset + 4 <= step:
            usable = st.floats(0, 2 * MAX_RANGE, width=32) | st.sampled_from([0.0, math.inf])
            ranges = draw(arrays(np.float32, h * w, elements=usable if draw(st.booleans())
                                 else st.floats(width=32) | usable))
            raw = np.frombuffer(data, np.uint8).reshape(-1, step)
            raw[:, offset:offset + 4] = ranges.astype('<f4').view(np.uint8).reshape(-1, 4)
    if draw(st.integers(0, 5)) == 0:
        data = bytearray(draw(st.binary(max_size=64)))
    return conv.PointCloud2(
        header=Header(stamp=time_of(draw(STAMPS)), frame_id=draw(TEXT)), height=h, width=w,
        fields=fields, is_bigendian=draw(st.integers(0, 7)) == 0, point_step=step,
        row_step=step * w if draw(st.integers(0, 7)) else draw(st.integers(0, 2**32 - 1)),
        data=bytes(data), is_dense=draw(st.booleans()))


@st.composite
def twin_clouds(draw) -> bytes:
    """The twin's own serialised clouds (read through the template's fast path)."""
    r = draw(arrays(np.float32, SHAPE, elements=st.floats(0, 2 * MAX_RANGE, width=32)))
    dirs = frames.euler_to_matrix(np.zeros(3))[0][None].repeat(r.size, 0)
    return CODEC.cloud(r, dirs, np.zeros(3), MAX_RANGE, draw(STAMPS))


MESSAGES = st.one_of(odometries().map(serialize_message), joint_states().map(serialize_message),
                     joint_states().map(serialize_message), clouds().map(serialize_message),
                     twin_clouds())


@st.composite
def mutated(draw) -> bytes:
    """A valid message with bytes flipped, cut off, inserted or appended."""
    data = bytearray(draw(MESSAGES))
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(['flip', 'flip', 'cut', 'insert', 'delete', 'append']))
        at = draw(st.integers(0, len(data)))
        if op == 'flip' and at < len(data):
            data[at] = draw(st.integers(0, 255))
        elif op == 'cut':
            del data[at:]
        elif op == 'insert':
            data[at:at] = draw(st.binary(min_size=1, max_size=8))
        elif op == 'delete':
            del data[at:at + draw(st.integers(1, 8))]
        else:
            data += draw(st.binary(min_size=1, max_size=16))
    return bytes(data)


@FAST
@given(st.binary(max_size=400) | st.binary(max_size=400).map(lambda b: b'\x00\x01\x00\x00' + b))
def test_cdr_readers_of_any_bytes(data):
    decode_all(data)


@FAST
@given(mutated())
def test_cdr_readers_of_mutated_messages(data):
    decode_all(data)


@FAST
@given(odometries())
def test_odometry_bytes_read_as_rclpy_and_the_parser_read_them(msg):
    data = serialize_message(msg)
    decode_all(data)
    back = deserialize_message(data, conv.Odometry)
    assert wire.read_stamp(data) == conv.stamp_key(back.header.stamp)
    same_outcome(lambda: wire.read_odometry(data),
                 lambda: (conv.stamp_key(back.header.stamp), conv.odometry_to_state(back)))


@FAST
@given(joint_states())
def test_command_and_action_bytes_read_as_rclpy_and_the_parser_read_them(msg):
    data = serialize_message(msg)
    decode_all(data)
    back = deserialize_message(data, conv.JointState)
    stamp = conv.stamp_key(back.header.stamp)
    assert wire.read_stamp(data) == stamp
    same_outcome(lambda: wire.read_command(data),
                 lambda: (stamp, conv.command_to_forces(back)))
    for space in SPACES:
        same_outcome(lambda s=space: wire.read_action(data, s),
                     lambda s=space: (stamp, conv.message_to_action(back, s)))


@FAST
@given(clouds().map(serialize_message) | twin_clouds())
def test_cloud_bytes_read_as_rclpy_and_the_parser_read_them(data):
    decode_all(data)
    back = deserialize_message(data, conv.PointCloud2)
    assert wire.read_stamp(data) == conv.stamp_key(back.header.stamp)
    same_outcome(lambda: CODEC.ranges(data, MAX_RANGE),
                 lambda: (conv.stamp_key(back.header.stamp),
                          conv.cloud_to_ranges(back, SHAPE, MAX_RANGE)))


# --- 2. the parsers of conversions ----------------------------------------------------------

@FAST
@given(odometries())
def test_odometry_parser(msg):
    try:
        check_state(conv.odometry_to_state(msg))
    except conv.MessageError:
        pass


@FAST
@given(joint_states())
def test_command_and_action_parsers(msg):
    for parse in [conv.command_to_forces] + [lambda m, s=s: conv.message_to_action(m, s)
                                             for s in SPACES]:
        try:
            check_four(parse(msg))
        except conv.MessageError:
            pass


@FAST
@given(clouds())
def test_cloud_parser(msg):
    try:
        check_ranges(conv.cloud_to_ranges(msg, SHAPE, MAX_RANGE))
    except conv.MessageError:
        pass


@st.composite
def points(draw, n_max: int = 7) -> list[tuple[float, float, float]]:
    """Points, each anywhere or a tiny step from the one before (a path the core refuses)."""
    out = [tuple(draw(st.lists(NUMBERS, min_size=3, max_size=3)))]
    for _ in range(draw(st.integers(0, n_max - 1))):
        step = draw(st.sampled_from(['any', 'near', 'same']))
        if step == 'any':
            out.append(tuple(draw(st.lists(NUMBERS, min_size=3, max_size=3))))
        else:
            d = draw(st.lists(st.floats(-2e-6, 2e-6), min_size=3, max_size=3))
            out.append(tuple(c + e * (step == 'near') for c, e in zip(out[-1], d)))
    return out


def pose(position, stamp=(0, 0)) -> conv.PoseStamped:
    msg = conv.PoseStamped(header=Header(stamp=time_of(stamp)))
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = position
    msg.pose.orientation.w = 1.0
    return msg


@FAST
@given(points(), STAMPS)
def test_path_parser(waypoints, stamp):
    msg = conv.Path(header=Header(stamp=time_of(stamp)),
                    poses=[pose(p, stamp) for p in waypoints])
    assert conv.layout_stamp(msg) == stamp
    try:
        w = conv.path_to_waypoints(msg)
    except conv.MessageError:
        return
    assert w.shape == (len(waypoints), 3) and np.all(np.isfinite(w))
    assert np.abs(w).max() <= conv.MAX_COORDINATE
    assert np.array_equal(w, frames.enu_to_ned(np.array(waypoints)))
    path = QPMI(w)  # the core takes every path the parser gives
    assert np.all(np.isfinite(path.length)) and np.all(np.isfinite(path.arrays[1]))


@st.composite
def markers(draw) -> conv.Marker:
    m = conv.Marker(
        header=Header(stamp=time_of(draw(STAMPS))), ns=draw(TEXT),
        id=draw(st.integers(-2**31, 2**31 - 1)),
        type=draw(st.sampled_from([conv.Marker.SPHERE] * 6 + [conv.Marker.CUBE])
                  | st.integers(-2**31, 2**31 - 1)),
        action=draw(st.sampled_from([conv.Marker.ADD] * 6 + [conv.Marker.DELETE,
                                                              conv.Marker.DELETEALL])
                    | st.integers(-2**31, 2**31 - 1)))
    m.pose.position.x, m.pose.position.y, m.pose.position.z = draw(
        st.lists(NUMBERS, min_size=3, max_size=3))
    size = draw(st.sampled_from(EDGES) | NUMBERS)
    m.scale.x, m.scale.y, m.scale.z = ((size,) * 3 if draw(st.integers(0, 4))
                                       else draw(st.lists(NUMBERS, min_size=3, max_size=3)))
    return m


@FAST
@given(st.lists(markers(), max_size=6))
def test_obstacle_parser(ms):
    msg = conv.MarkerArray(markers=ms)
    if ms:
        assert conv.layout_stamp(msg) == conv.stamp_key(ms[0].header.stamp)
    else:
        with pytest.raises(conv.MessageError, match='empty'):
            conv.layout_stamp(msg)
    try:
        centers, radii = conv.markers_to_spheres(msg)
    except conv.MessageError:
        return
    spheres = []
    for m in ms:
        if m.action == conv.Marker.DELETEALL:
            spheres = []
        elif m.action == conv.Marker.ADD and m.type == conv.Marker.SPHERE:
            spheres.append(m)
    assert centers.shape == (len(spheres), 3) and radii.shape == (len(spheres),)
    assert np.all(np.isfinite(centers)) and np.all(np.abs(centers) <= conv.MAX_COORDINATE)
    assert np.all(radii > 0) and np.all(radii <= conv.MAX_COORDINATE)
    for c, r, m in zip(centers, radii, spheres):
        p = m.pose.position
        assert np.array_equal(c, frames.enu_to_ned(np.array([p.x, p.y, p.z])))
        assert r == m.scale.x / 2


@FAST
@given(st.lists(NUMBERS, min_size=3, max_size=3), quaternions(), STAMPS)
def test_start_pose_parser(position, q, stamp):
    msg = pose(position, stamp)
    o = msg.pose.orientation
    o.w, o.x, o.y, o.z = (float(c) for c in q)
    assert conv.layout_stamp(msg) == stamp
    try:
        start, yaw = conv.pose_to_start(msg)
    except conv.MessageError:
        return
    assert start.shape == (3,) and np.all(np.abs(start) <= conv.MAX_COORDINATE)
    assert type(yaw) is float and -math.pi <= yaw <= math.pi


@FAST
@given(st.lists(st.tuples(st.sampled_from(conv.STATUS_KEYS) | TEXT, TEXT), max_size=12))
def test_status_parser(pairs):
    msg = conv.DiagnosticStatus(values=[conv.KeyValue(key=k, value=v) for k, v in pairs])
    assert conv.status_values(msg) == dict(pairs)


# --- 3. config and scenario loaders --------------------------------------------------------

def _field_names(*classes) -> list[str]:
    names = set()
    for cls in classes:
        for f in dataclasses.fields(cls):
            names.add(f.name)
            default = f.default if f.default is not dataclasses.MISSING else None
            if dataclasses.is_dataclass(default):
                names.update(_field_names(type(default)))
    return sorted(names)


FIELD_NAMES = _field_names(SimConfig, TrainConfig, Stage, ScenarioSpec, PathGenerator,
                           SphereGenerator) + ['spheres', 'center', 'radius']
KEYS = st.sampled_from(FIELD_NAMES) | TEXT | st.integers(-3, 3) | st.none() | st.booleans()
# Any size: a grid of rays, a path's waypoints and random spheres are bounded by the loaders.
INTS = st.integers(-10**4, 10**4) | st.integers(min_value=10**4) \
    | st.integers(max_value=-2**64) | st.just(10**400)
SCALARS = st.none() | st.booleans() | INTS | FLOATS | TEXT
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4)
                      | st.dictionaries(KEYS, inner, max_size=4), max_leaves=10)
DOCUMENTS = st.dictionaries(KEYS, VALUES, max_size=5) | VALUES

SCENARIO = {'name': 'fuzz', 'waypoints': [[0, 0, 0], [30, 10, -5], [60, 0, -10], [90, 0, 0]],
            'spheres': [{'center': [45, 5, -7], 'radius': 4}], 'start_offset_m': [0, 2]}
GENERATED = {'path': {'n_waypoints': 5, 'segment_length': 30.0, 'straight': False},
             'random_spheres': {'count': 2, 'radius': [2.0, 4.0], 'wall': [1, 3]}, 'seed': 1}
VALID = {
    'sim': yaml.safe_load((ROOT / 'policies/default/sim.yaml').read_text()),
    'train': yaml.safe_load((PRESET_DIR / 'fast.yaml').read_text()),
    'scenario': SCENARIO,
    'generated': GENERATED,
}


def _paths(value, at=()):
    """Every place in a nested document: the key paths of its mappings' and lists' items."""
    items = value.items() if isinstance(value, dict) else \
        enumerate(value) if isinstance(value, list) else ()
    for k, v in items:
        yield at + (k,)
        yield from _paths(v, at + (k,))


@st.composite
def mutations(draw, name: str) -> dict:
    """A valid file's document with a few items dropped or replaced by any value."""
    doc = yaml.safe_load(yaml.safe_dump(VALID[name]))  # a deep copy
    for _ in range(draw(st.integers(1, 3))):
        places = list(_paths(doc))
        if not places:
            break
        *parent, key = draw(st.sampled_from(places))
        container = doc
        for k in parent:
            container = container[k]
        if draw(st.booleans()):
            del container[key]
        else:
            container[key] = draw(VALUES)
    return doc


def load(loader, file: Path):
    """``loader(file)``: a checked config, or None for a clear error that names the file."""
    try:
        with time_limit(10):
            config = loader(file)
    except (ValueError, FileNotFoundError) as err:
        assert str(file) in str(err)
        return None
    check_config(config)
    return config


def _numbers(value):
    if isinstance(value, dict):
        for v in value.values():
            yield from _numbers(v)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _numbers(v)
    elif isinstance(value, float):  # (an int is finite, however large)
        yield value


def check_config(config) -> None:
    for x in _numbers(to_mapping(config)):
        assert math.isfinite(x)
    if isinstance(config, ScenarioSpec):  # what a loaded scenario draws is usable
        s = config.sample(np.random.default_rng(0))  # the draw the loader tried
        for a in (s.waypoints, s.centers, s.radii, s.start_position, [s.start_yaw]):
            assert np.all(np.isfinite(a))
        assert np.all(s.radii > 0) and np.isfinite(QPMI(s.waypoints).length).all()


LOADERS = {'sim': SimConfig.from_yaml, 'train': TrainConfig.load, 'scenario': load_scenario,
           'generated': get_scenario}


def write(tmp: Path, data: bytes | str) -> Path:
    file = Path(tempfile.mkdtemp(dir=tmp)) / 'config.yaml'
    file.write_bytes(data if isinstance(data, bytes) else data.encode())
    return file


@SLOW
@given(st.sampled_from(sorted(LOADERS)), DOCUMENTS)
def test_loaders_of_any_yaml(tmp_path, name, doc):
    load(LOADERS[name], write(tmp_path, yaml.safe_dump(doc, sort_keys=False)))


@SLOW
@given(st.data())
def test_loaders_of_mutated_valid_files(tmp_path, data):
    name = data.draw(st.sampled_from(sorted(LOADERS)))
    doc = data.draw(mutations(name))
    load(LOADERS[name], write(tmp_path, yaml.safe_dump(doc, sort_keys=False)))


@SLOW
@given(st.sampled_from(sorted(LOADERS)), st.binary(max_size=120)
       | st.builds(lambda a, b: a + b, st.sampled_from([b'a: ', b'- ', b'params: {', b'!!']),
                   st.binary(max_size=40)))
def test_loaders_of_any_bytes(tmp_path, name, data):
    load(LOADERS[name], write(tmp_path, data))


def test_valid_files_load(tmp_path):
    for name in VALID:
        assert load(LOADERS[name], write(tmp_path, yaml.safe_dump(VALID[name])))


@FAST
@given(TEXT)
def test_scenario_names(name):
    try:
        spec = get_scenario(name)
    except ValueError as err:
        assert 'unknown scenario' in str(err)
    except FileNotFoundError as err:  # a name that ends in .yaml is a file's
        assert name.endswith(('.yaml', '.yml')) and name in str(err)
    else:
        assert spec is BUILTIN[name]
    missing = f'/nonexistent/{name.replace("/", "")}.yaml'
    with pytest.raises(FileNotFoundError, match='not found') as err:
        get_scenario(missing)
    assert missing in str(err.value)


# --- 4. the bag reader ---------------------------------------------------------------------

class Written:
    """A bag file's bytes and the records written to it (short in a failure's report)."""

    def __init__(self, data: bytes, records: list) -> None:
        self.data, self.records = data, records

    def __repr__(self) -> str:
        return f'Written({len(self.data)} bytes, {len(self.records)} records)'


@pytest.fixture(scope='module')
def written(tmp_path_factory):
    """A small closed bag of Odometry messages, chunked small so that a cut keeps some of
    them."""
    folder = tmp_path_factory.mktemp('fuzz') / 'bag'
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(bag, 'CHUNK_SIZE', 2048)
        writer = bag.BagWriter(folder)
        writer.add_topic(topics.ODOM, ODOMETRY, [topics.STREAM])
        records = []
        for k in range(40):
            data = wire.odometry(random_state(k), (k, 0))
            writer.write(topics.ODOM, data, 10_000_000 * k)
            records.append(bag.Record(topics.ODOM, ODOMETRY, 10_000_000 * k, data))
        writer.close()
    assert bag.read(folder).records == records
    return Written(bag.mcap_files(folder)[0].read_bytes(), records)


def read_and_reindex(tmp: Path, data: bytes, written_records: list) -> None:
    """bag.read and bag.reindex of ``data`` give a prefix of what was written, or ValueError."""
    folder = Path(tempfile.mkdtemp(dir=tmp))
    (folder / f'{folder.name}_0.mcap').write_bytes(data)
    for run in (lambda: bag.read(folder), lambda: bag.reindex(folder)[0],
                lambda: bag.read(folder)):
        try:
            with time_limit(10):
                contents = run()
        except ValueError:
            continue
        got = contents.records
        wrong = [k for k, r in enumerate(got) if k >= len(written_records)
                 or r != written_records[k]]
        assert not wrong, f'{len(got)} records, not those written from {wrong[0]} on'


@SLOW
@given(st.binary(max_size=300) | st.binary(max_size=300).map(lambda b: b'\x89MCAP0\r\n' + b))
def test_bag_of_any_bytes(tmp_path, data):
    read_and_reindex(tmp_path, data, [])


@SLOW
@given(st.data())
def test_bag_cut_anywhere(tmp_path, written, data):
    cut = data.draw(st.integers(0, len(written.data)))
    read_and_reindex(tmp_path, written.data[:cut], written.records)


@SLOW
@given(st.data())
def test_bag_with_bytes_flipped(tmp_path, written, data):
    buf = bytearray(written.data)
    for _ in range(data.draw(st.integers(1, 3))):
        buf[data.draw(st.integers(0, len(buf) - 1))] = data.draw(st.integers(0, 255))
    read_and_reindex(tmp_path, bytes(buf), written.records)


# --- what the properties found, one plain test each ------------------------------------------

def test_a_path_the_core_refuses_as_too_close_is_a_bad_message():
    # Waypoints 1e-7 m apart differ, but the QPMI takes them for one (closer than 1e-6 m).
    msg = conv.waypoints_to_path(np.array([[0.0, 0, 0], [1e-7, 0, 0], [10.0, 0, 0]]),
                                 conv.to_time(0.0))
    with pytest.raises(conv.MessageError, match='coincide'):
        conv.path_to_waypoints(msg)


def test_a_sphere_of_the_smallest_diameter_is_a_bad_message():
    m = conv.Marker(type=conv.Marker.SPHERE, action=conv.Marker.ADD)
    m.scale.x = m.scale.y = m.scale.z = 5e-324  # its half rounds to 0
    with pytest.raises(conv.MessageError, match='positive size'):
        conv.markers_to_spheres(conv.MarkerArray(markers=[m]))


@pytest.mark.parametrize('text, message', [
    ('{1: 2, a: 3}\n', r"unknown key\(s\) \[1, 'a'\]"),  # keys of two types
    ('params: {mass: 1%s}\n' % ('0' * 400), 'params: mass: must be finite'),
    ('lookaheads: [1%s]\n' % ('0' * 400), r'lookaheads\[0\]: must be finite'),
    ('lidar: {n_azimuth: 1%s}\n' % ('0' * 400), 'lidar: LidarConfig needs n_azimuth in'),
    ('[' * 500 + ']' * 500 + '\n', 'nested too deeply'),
    ("reward: !!int 'x'\n", 'invalid YAML: invalid literal'),
    ("reward: !!timestamp '2020-13-01'\n", 'invalid YAML: month must be in 1..12'),
])
def test_sim_configs_the_loader_refused_with_another_error(tmp_path, text, message):
    file = tmp_path / 'sim.yaml'
    file.write_text(text)
    with pytest.raises(ValueError, match=message) as err:
        SimConfig.from_yaml(file)
    assert str(file) in str(err.value)


@pytest.mark.parametrize('text, message', [
    ('ppo: {batch_size: 0}\n', 'ppo sizes must be >= 1'),
    ('stages: [{scenarios: [3d], steps: 5, ppo: {1: 2, x: 3}}]\n', r"ppo \[1, 'x'\]"),
])
def test_train_configs_the_loader_refused_with_another_error(tmp_path, text, message):
    file = tmp_path / 'train.yaml'
    file.write_text(text)
    with pytest.raises(ValueError, match=message) as err:
        TrainConfig.load(file)
    assert str(file) in str(err.value)


@pytest.mark.parametrize('text, message', [
    ('waypoints: [[0, 0, 0], [1, 0, 0], [2, 0, 0]]\n'
     'spheres: [{center: [1%s, 0, 0], radius: 1}]\n' % ('0' * 400), 'spheres: int too large'),
    ('waypoints: [[0, 0, 0], [1e300, 0, 0], [2e300, 0, 0]]\n', 'path is too long'),
    ('path: {n_waypoints: 100000000000}\n', 'n_waypoints must be at most'),
    ('path: {}\nrandom_spheres: {count: 1, wall: [1, 100000000000]}\n', r'count \* wall'),
    ('path: {}\nrandom_spheres: {count: 1000, max_tries: 100000000000}\n', 'max_tries'),
])
def test_scenarios_the_loader_refused_with_another_error_or_never(tmp_path, text, message):
    file = tmp_path / 'scenario.yaml'
    file.write_text(text)
    with time_limit(10), pytest.raises(ValueError, match=message) as err:
        load_scenario(file)
    assert str(file) in str(err.value)


def test_a_bag_with_a_chunk_made_unknown_gives_no_records_past_it(tmp_path, written):
    data = bytearray(written.data)
    chunks = [r for r in _records(bytes(data)) if r[0] == 0x06]
    data[chunks[1][1]] = 0x16  # the second chunk's opcode: a record type no reader knows
    read_and_reindex(tmp_path, bytes(data), written.records)


def _records(data: bytes) -> list[tuple[int, int]]:
    """(opcode, offset) of the top-level records of an MCAP file."""
    out, at = [], 8  # after the magic
    while at + 9 <= len(data):
        opcode, length = data[at], int.from_bytes(data[at + 1:at + 9], 'little')
        out.append((opcode, at))
        at += 9 + length
    return out


def test_a_lidar_grid_of_absurd_size_is_a_clear_error():
    # Its rays were allocated first: gigabytes from 1e7, a MemoryError, no rays at 2**63.
    for field in ('n_azimuth', 'n_elevation'):
        with pytest.raises(ValueError, match=f'{field} in'):
            lidar.LidarConfig(**{field: 10**7})


def test_a_bag_whose_summary_is_corrupt_reads_from_its_data_and_reindexes(tmp_path, written):
    folder = tmp_path / 'bag'
    folder.mkdir()
    start = next(r for r in StreamReader(io.BytesIO(written.data)).records
                 if isinstance(r, Footer)).summary_start
    data = bytearray(written.data)
    name = data.index(b'nav_msgs/msg/Odometry', start)  # the summary's copy of the schema
    data[name] ^= 0x01
    (folder / 'bag_0.mcap').write_bytes(bytes(data))
    contents = bag.read(folder)
    assert not contents.complete and contents.records == written.records
    contents, (cut,) = bag.reindex(folder)
    assert contents.complete and contents.records == written.records
    assert cut.read_bytes() == bytes(data)


def test_reindex_keeps_the_cut_file_until_the_new_one_is_whole(tmp_path, written):
    folder = tmp_path / 'cut'
    folder.mkdir()
    file = folder / 'cut_0.mcap'
    file.write_bytes(written.data[: len(written.data) // 2])
    (folder / 'cut_0.mcap.cut').write_bytes(b'an earlier reindex')  # that did not finish
    with pytest.raises(ValueError, match='is there already'):
        bag.reindex(folder)
    assert file.read_bytes() == written.data[: len(written.data) // 2]  # left as it was
    (folder / 'cut_0.mcap.cut').unlink()
    contents, (cut,) = bag.reindex(folder)
    assert cut.read_bytes() == written.data[: len(written.data) // 2]
    assert contents.complete and contents.records == written.records[: len(contents.records)]
