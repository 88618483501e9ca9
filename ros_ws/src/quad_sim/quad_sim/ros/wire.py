"""The loop's messages as serialised CDR bytes: ``odom``, ``scan``, ``cmd/rotor_forces`` and
``cmd/action``.

rclpy converts every message between its C and its Python form field by field; for the three
messages that go round the lockstep loop once a step that cost ~0.5 ms a step (a three-process
chain of them: ~1,300 loops/s as Python messages, ~4,200 as bytes, on this 2-core VM). The
nodes therefore publish these as bytes and subscribe to them with ``raw=True``; on the wire they
are the same nav_msgs/Odometry, sensor_msgs/PointCloud2 and sensor_msgs/JointState as ever
(tests compare the bytes with rclpy's serialisation, both ways).

Writing patches the numbers into a message rclpy serialised once (the frame names, field
layout and sizes never change); reading walks the CDR stream (XCDR1, little-endian, as
rmw_fastrtps writes it), so messages of any other publisher (other frame names, other field
sets) read as well. What the values mean, and what makes one unusable, is
:mod:`conversions`'s, shared with the Python-message functions there.
"""

from __future__ import annotations

import struct

import numpy as np
from rclpy.serialization import serialize_message

from quad_sim.core.vehicle.actions import ACTION_FIELDS
from quad_sim.ros import conversions as conv
from quad_sim.ros.conversions import MessageError

_HEADER = b'\x00\x01\x00\x00'  # CDR little-endian encapsulation, options 0


class Reader:
    """Sequential reads of a little-endian CDR buffer; running past its end or meeting
    another encoding is a :class:`MessageError`."""

    def __init__(self, data: bytes, what: str) -> None:
        self.data, self.what = memoryview(data), what
        if bytes(self.data[:4]) != _HEADER:
            raise MessageError(f'{what}: not a little-endian CDR message')
        self.pos = 4

    def align(self, size: int) -> int:
        """Move to the next multiple of ``size`` (counted from after the header); returns
        the position."""
        self.pos += -(self.pos - 4) % size
        return self.pos

    def _take(self, size: int, align: int) -> int:
        start = self.align(align)
        self.pos = start + size
        if self.pos > len(self.data):
            raise MessageError(f'{self.what}: message ends early ({len(self.data)} bytes)')
        return start

    def u8(self) -> int:
        return self.data[self._take(1, 1)]

    def u32(self) -> int:
        return struct.unpack_from('<I', self.data, self._take(4, 4))[0]

    def i32(self) -> int:
        return struct.unpack_from('<i', self.data, self._take(4, 4))[0]

    def string(self) -> str:
        size = self.u32()
        start = self._take(size, 1)
        return bytes(self.data[start:start + max(size - 1, 0)]).decode('utf-8', 'replace')

    def f64(self, count: int) -> np.ndarray:
        """``count`` doubles, as a read-only view (none: no alignment, as Fast CDR writes an
        empty sequence)."""
        if count == 0:
            return np.zeros(0)
        return np.frombuffer(self.data, '<f8', count, self._take(8 * count, 8))

    def f64_sequence(self) -> np.ndarray:
        return self.f64(self.u32())

    def octets(self) -> memoryview:
        size = self.u32()
        start = self._take(size, 1)
        return self.data[start:start + size]

    def stamp(self) -> tuple[int, int]:
        """A std_msgs/Header's stamp as (sec, nanosec), its frame_id skipped."""
        stamp = self.i32(), self.u32()
        self.string()
        return stamp


# --- odom ---------------------------------------------------------------------------------

def _odometry_layout(r: Reader) -> tuple[tuple[int, int], int, int]:
    """The stamp of an Odometry and where its pose and its twist begin (each followed by its
    36 covariances)."""
    stamp = r.stamp()
    r.string()  # child_frame_id
    pose = r.align(8)
    r.f64(7 + 36)
    twist = r.align(8)
    r.f64(6 + 36)
    return stamp, pose, twist


# geometry_msgs/Quaternion is (x, y, z, w); the packed state's quaternion is (w, x, y, z).
_MESSAGE_ORDER = np.r_[0:3, 4, 5, 6, 3, 7:13]
_STATE_ORDER = np.argsort(_MESSAGE_ORDER)
_ODOMETRY = serialize_message(conv.state_to_odometry(np.r_[np.zeros(3), 1.0, np.zeros(9)],
                                                     conv.to_time(0.0)))
_, _ODOM_POSE, _ODOM_TWIST = _odometry_layout(Reader(_ODOMETRY, 'odometry'))


def odometry(x: np.ndarray, stamp: tuple[int, int]) -> bytes:
    """Serialised nav_msgs/Odometry of a packed NED/FRD state (13,), stamped (sec, nanosec)."""
    y = conv.enu_state(x)[_MESSAGE_ORDER]
    buf = bytearray(_ODOMETRY)
    struct.pack_into('<iI', buf, 4, *stamp)
    buf[_ODOM_POSE:_ODOM_POSE + 56] = y[:7].astype('<f8').tobytes()
    buf[_ODOM_TWIST:_ODOM_TWIST + 48] = y[7:].astype('<f8').tobytes()
    return bytes(buf)


def read_stamp(data: bytes) -> tuple[int, int]:
    """The header stamp (sec, nanosec) of any serialised message that starts with a
    std_msgs/Header (Odometry, JointState, PointCloud2), the rest unread."""
    r = Reader(data, 'message')
    return r.i32(), r.u32()


def read_odometry(data: bytes) -> tuple[tuple[int, int], np.ndarray]:
    """Stamp (sec, nanosec) and packed NED/FRD state (13,) of a serialised Odometry."""
    stamp, pose, twist = _odometry_layout(Reader(data, 'odometry'))
    values = np.concatenate((np.frombuffer(data, '<f8', 7, pose),
                             np.frombuffer(data, '<f8', 6, twist)))
    return stamp, conv.state_of_enu(values[_STATE_ORDER])


# --- cmd/rotor_forces and cmd/action ------------------------------------------------------

def _to_effort(r: Reader) -> tuple[tuple[int, int], list[str]]:
    """Reads a JointState up to its effort sequence; returns the stamp and the names."""
    stamp = r.stamp()
    names = [r.string() for _ in range(r.u32())]
    r.f64_sequence()  # position
    r.f64_sequence()  # velocity
    return stamp, names


class _Joints:
    """A JointState of four efforts serialised once (its names never change), into which
    :meth:`pack` writes a stamp and the efforts."""

    def __init__(self, template: conv.JointState) -> None:
        self.template = serialize_message(template)
        r = Reader(self.template, 'command')
        _to_effort(r)
        r.u32()  # their count
        self.effort = r.align(8)

    def pack(self, values: np.ndarray, stamp: tuple[int, int]) -> bytes:
        buf = bytearray(self.template)
        struct.pack_into('<iI', buf, 4, *stamp)
        buf[self.effort:self.effort + 32] = np.asarray(values, dtype='<f8').reshape(4).tobytes()
        return bytes(buf)


_COMMAND = _Joints(conv.forces_to_command(np.zeros(4), conv.to_time(0.0)))
_ACTIONS = {space: _Joints(conv.action_to_message(np.zeros(4), space, conv.to_time(0.0)))
            for space in ACTION_FIELDS}


def command(forces: np.ndarray, stamp: tuple[int, int]) -> bytes:
    """Serialised sensor_msgs/JointState carrying rotor forces (4,), stamped (sec, nanosec)."""
    return _COMMAND.pack(forces, stamp)


def read_command(data: bytes) -> tuple[tuple[int, int], np.ndarray]:
    """Stamp and rotor forces (4,) of a serialised command; MessageError as
    :func:`conversions.command_to_forces`."""
    r = Reader(data, 'command')
    stamp, _ = _to_effort(r)
    return stamp, conv.forces_of_effort(r.f64_sequence())


def action(values: np.ndarray, space: str, stamp: tuple[int, int]) -> bytes:
    """Serialised ``cmd/action`` (sensor_msgs/JointState) of an action (4,) of ``space``."""
    return _ACTIONS[space].pack(values, stamp)


def read_action(data: bytes, space: str) -> tuple[tuple[int, int], np.ndarray]:
    """Stamp and action (4,) of a serialised ``cmd/action`` for a node that flies ``space``;
    MessageError as :func:`conversions.action_of_joints`."""
    r = Reader(data, 'action')
    stamp, names = _to_effort(r)
    return stamp, conv.action_of_joints(names, r.f64_sequence(), space)


# --- scan ---------------------------------------------------------------------------------

def _read_cloud_layout(r: Reader) -> tuple[int, int, list, bool, int, int]:
    height, width = r.u32(), r.u32()
    fields = []
    for _ in range(r.u32()):
        name = r.string()
        offset, datatype = r.u32(), r.u8()
        r.u32()  # count
        fields.append((name, offset, datatype))
    return height, width, fields, bool(r.u8()), r.u32(), r.u32()


class CloudCodec:
    """Serialised scan clouds of one grid shape: written into one template (the data size fixes
    the layout), read back through it when the layout bytes match the template's (the twin's
    own clouds), else by walking the stream (any other publisher's)."""

    def __init__(self, shape: tuple[int, int]) -> None:
        h, w = shape
        self.shape = shape
        prototype = conv.scan_to_cloud(np.zeros(shape, np.float32), np.zeros((h * w, 3)),
                                       np.zeros(3), 1.0, conv.to_time(0.0))
        self.template = serialize_message(prototype)
        r = Reader(self.template, 'scan')
        r.stamp()
        start = r.align(4)
        _read_cloud_layout(r)
        self.size = len(r.octets())
        self.data, self.dense = r.pos - self.size, r.pos  # is_dense follows the data
        self.layout = self.template[start:self.data]  # height ... the data's length

    def cloud(self, ranges: np.ndarray, directions_ned: np.ndarray, origin_ned: np.ndarray,
              max_range: float, stamp: tuple[int, int]) -> bytes:
        """As :func:`conversions.scan_to_cloud`, serialised."""
        points, dense = conv.cloud_points(ranges, directions_ned, origin_ned, max_range)
        buf = bytearray(self.template)
        struct.pack_into('<iI', buf, 4, *stamp)
        buf[self.data:self.data + self.size] = points.tobytes()
        buf[self.dense] = dense
        return bytes(buf)

    def ranges(self, data: bytes, max_range: float) -> tuple[tuple[int, int], np.ndarray]:
        """Stamp and ranges (H, W) of a serialised scan cloud; MessageError as
        :func:`conversions.cloud_to_ranges`."""
        r = Reader(data, 'scan')
        stamp = r.stamp()
        start = r.align(4)
        end = start + len(self.layout)
        if data[start:end] == self.layout and len(data) == end + self.size + 1:
            points = np.frombuffer(data, '<f4', self.size // 4, end).reshape(-1, 4)
            return stamp, conv.checked_ranges(points[:, 3].reshape(self.shape), max_range)
        layout = _read_cloud_layout(r)
        return stamp, conv.ranges_of_cloud(*layout, r.octets(), self.shape, max_range)


# --- /tf and /tf_static --------------------------------------------------------------------

def tf_message(transforms: list[tuple[tuple[int, int], str, str, np.ndarray, np.ndarray]]
               ) -> bytes:
    """Serialised tf2_msgs/TFMessage of transforms (stamp (sec, nanosec), parent frame, child
    frame, translation (3,), quaternion (x, y, z, w)): written here, as tf2_msgs is not among
    the pip wheels (a real install has it; the bytes are the same)."""
    out = bytearray(_HEADER)

    def align(size: int) -> None:
        out.extend(b'\x00' * (-(len(out) - 4) % size))

    def string(text: str) -> None:
        data = text.encode() + b'\x00'
        align(4)
        out.extend(struct.pack('<I', len(data)) + data)

    out.extend(struct.pack('<I', len(transforms)))
    for stamp, parent, child, translation, rotation in transforms:
        align(4)
        out.extend(struct.pack('<iI', *stamp))
        string(parent)
        string(child)
        align(8)
        out.extend(np.concatenate((translation, rotation)).astype('<f8').tobytes())
    return bytes(out)


def transforms(stamp: tuple[int, int], truth: np.ndarray, estimate: np.ndarray) -> bytes:
    """/tf of one step: ``map -> odom -> base_link`` (:func:`conversions.tf_chain`)."""
    to_odom, to_body = conv.tf_chain(truth, estimate)
    return tf_message([(stamp, conv.WORLD_FRAME, conv.ODOM_FRAME, *to_odom),
                       (stamp, conv.ODOM_FRAME, conv.BODY_FRAME, *to_body)])


def lidar_mount(stamp: tuple[int, int]) -> bytes:
    """/tf_static: the rangefinder at the vehicle's centre, along its axes."""
    return tf_message([(stamp, conv.BODY_FRAME, conv.LIDAR_FRAME, np.zeros(3),
                        np.array([0.0, 0.0, 0.0, 1.0]))])
