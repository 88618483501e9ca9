"""rosbag2-compatible MCAP bags, written with the ``mcap`` package and read back.

A bag is a folder holding ``<name>_0.mcap`` and ``metadata.yaml`` (rosbag2 version 9), as
``ros2 bag record -s mcap`` writes it:

- MCAP profile ``ros2``; one channel per topic, message encoding ``cdr`` (rclpy's serialised
  bytes), schema ``pkg/msg/Type`` of encoding ``ros2msg`` holding the full definition (the
  type's ``.msg``, then each nested type after a line of 80 ``=`` and ``MSG: pkg/Type``), and
  channel metadata ``offered_qos_profiles`` (YAML) and ``topic_type_hash`` (RIHS01);
- log time is the recorder's clock (sim time in lockstep); chunked (768 KiB, the chunk size
  of the MCAP library rosbag2 writes with; zstd), with statistics and summary sections
  written on close. After a SIGKILL every complete chunk is
  still readable, and ``metadata.yaml`` (rewritten every few seconds) lags at most that long.

A bag cut short (its recorder killed, the disk full) has no summary: :func:`read` streams it
and says so (``Contents.complete``), and :func:`reindex` (the ``reindex`` command) rewrites it
with a summary and a ``metadata.yaml`` of what it holds, after which every reader (rosbags,
the ``mcap`` seeking reader, rosbag2) opens it.
"""

from __future__ import annotations

import importlib
import json
import os
import sys
import time
from dataclasses import dataclass
from dataclasses import field
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Channel
from mcap.records import Footer
from mcap.records import Header
from mcap.records import McapRecord
from mcap.records import Message
from mcap.records import Schema
from mcap.stream_reader import CRCValidationError
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType
from mcap.writer import Writer
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message

CHUNK_SIZE = 768 * 1024
# The writer keeps an index of every chunk for the summary (~0.7 kB of memory each): at 256 KiB
# the twin's bag grew its recorder 2.7 MB an hour (3,900 chunks); a killed recorder loses at
# most a chunk, about 3 s of the twin's topics at this size.
LIBRARY = 'quad_sim recorder'
"""The MCAP header's library of the recorder's bags, which number each channel's messages from
0 without a gap."""
METADATA_PERIOD_S = 2.0


def message_class(type_name: str) -> type:
    """The Python class of ``pkg/msg/Type``."""
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def _interface_file(type_name: str, suffix: str) -> Path:
    """``share/<pkg>/<kind>/<Type><suffix>`` under the ament prefixes (the pip wheels set no
    AMENT_PREFIX_PATH: then this Python's prefix, which holds them)."""
    pkg, kind, name = type_name.split('/')
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in prefixes or [sys.prefix]:
        file = Path(prefix) / 'share' / pkg / kind / f'{name}{suffix}'
        if file.is_file():
            return file
    raise FileNotFoundError(f'no {kind} definition {name}{suffix} of {pkg} under {prefixes}')


TF_MESSAGE = 'tf2_msgs/msg/TFMessage'
"""/tf and /tf_static's type: tf2_msgs is not among the pip wheels, so its one message's
definition (as ros2/geometry2 has it) and type description are written here."""


def _type_description(type_name: str) -> dict:
    """The type description (``.json``'s ``type_description_msg``) of ``pkg/msg/Type``."""
    if type_name != TF_MESSAGE:
        return json.loads(_interface_file(type_name, '.json').read_text())[
            'type_description_msg']
    from rosidl_generator_type_description import FIELD_TYPE_NAME_TO_ID

    stamped = _type_description('geometry_msgs/msg/TransformStamped')
    field = {'name': 'transforms', 'default_value': '', 'type': {
        'type_id': FIELD_TYPE_NAME_TO_ID['FIELD_TYPE_NESTED_TYPE_UNBOUNDED_SEQUENCE'],
        'capacity': 0, 'string_capacity': 0,
        'nested_type_name': 'geometry_msgs/msg/TransformStamped'}}
    referenced = [stamped['type_description'], *stamped['referenced_type_descriptions']]
    return {'type_description': {'type_name': TF_MESSAGE, 'fields': [field]},
            'referenced_type_descriptions': sorted(referenced, key=lambda t: t['type_name'])}


def _msg_text(type_name: str) -> str:
    if type_name == TF_MESSAGE:
        return 'geometry_msgs/TransformStamped[] transforms\n'
    return _interface_file(type_name, '.msg').read_text()


def message_definition(type_name: str) -> tuple[str, str]:
    """The ``ros2msg`` definition text of ``pkg/msg/Type`` and its RIHS01 type hash, from the
    ``.msg`` and ``.json`` files the message package installs under ``share/<pkg>/msg``
    (:data:`TF_MESSAGE`'s from here, hashed by rosidl's own function)."""
    from rosidl_generator_type_description import calculate_type_hash

    description = _type_description(type_name)
    nested = [t['type_name'] for t in description['referenced_type_descriptions']]
    parts = [_msg_text(type_name)]
    for dep in nested:
        pkg, _, name = dep.split('/')
        parts.append(f'{"=" * 80}\nMSG: {pkg}/{name}\n{_msg_text(dep)}')
    return (''.join(p if p.endswith('\n') else p + '\n' for p in parts),
            calculate_type_hash(description))


def qos_to_dict(qos: QoSProfile) -> dict[str, Any]:
    """A QoS profile as rosbag2 (version 9) writes it in ``offered_qos_profiles``."""
    def duration(d) -> dict[str, int]:
        ns = d.nanoseconds
        return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}

    return {
        'history': qos.history.name.lower(),
        'depth': qos.depth,
        'reliability': qos.reliability.name.lower(),
        'durability': qos.durability.name.lower(),
        'deadline': duration(qos.deadline),
        'lifespan': duration(qos.lifespan),
        'liveliness': qos.liveliness.name.lower(),
        'liveliness_lease_duration': duration(qos.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': qos.avoid_ros_namespace_conventions,
    }


@dataclass
class _Topic:
    channel: int
    type_name: str
    type_hash: str
    qos: list[dict[str, Any]]
    count: int = 0


def write_metadata(file: Path, topics: dict[str, _Topic], first_ns: int, last_ns: int) -> None:
    """``metadata.yaml`` (rosbag2 version 9) beside the bag's MCAP ``file``, for ``topics``
    (name: channel, type, hash, QoS and message count) logged from ``first_ns`` to
    ``last_ns``; written atomically, never half a file."""
    duration = max(0, last_ns - first_ns)
    count = sum(t.count for t in topics.values())
    info = {
        'version': 9,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': first_ns},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': name, 'type': t.type_name,
                                'serialization_format': 'cdr',
                                'offered_qos_profiles': t.qos,
                                'type_description_hash': t.type_hash},
             'message_count': t.count}
            for name, t in topics.items()
        ],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file.name],
        'files': [{'path': file.name,
                   'starting_time': {'nanoseconds_since_epoch': first_ns},
                   'duration': {'nanoseconds': duration}, 'message_count': count}],
        'custom_data': {},
        'ros_distro': 'jazzy',
    }
    text = yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False)
    tmp = file.with_name('metadata.yaml.tmp')
    tmp.write_text(text)
    tmp.replace(file.with_name('metadata.yaml'))


@dataclass
class BagWriter:
    """Write one bag folder; ``close()`` finalises it (call it from signal handling too)."""

    folder: Path
    topics: dict[str, _Topic] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.folder = Path(self.folder)
        if self.folder.exists() and any(self.folder.iterdir()):
            raise FileExistsError(f'bag folder {self.folder} exists and is not empty')
        self.folder.mkdir(parents=True, exist_ok=True)
        self.file = self.folder / f'{self.folder.name}_0.mcap'
        self._stream = open(self.file, 'wb')
        self._writer = Writer(self._stream, chunk_size=CHUNK_SIZE,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self.first_ns: int | None = None
        self.last_ns = 0
        self._metadata_wall = 0.0
        self.closed = False
        self.write_metadata()

    def add_topic(self, topic: str, type_name: str, qos: list[QoSProfile]) -> None:
        if topic in self.topics:
            return
        definition, type_hash = message_definition(type_name)
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                type_name, 'ros2msg', definition.encode())
        profiles = [qos_to_dict(q) for q in qos]
        channel = self._writer.register_channel(
            topic, 'cdr', self._schemas[type_name],
            {'offered_qos_profiles': yaml.safe_dump(profiles, sort_keys=False),
             'topic_type_hash': type_hash},
        )
        self.topics[topic] = _Topic(channel, type_name, type_hash, profiles)

    def write(self, topic: str, data: bytes, log_time_ns: int) -> None:
        t = self.topics[topic]
        self._writer.add_message(t.channel, log_time_ns, data, log_time_ns, t.count)
        t.count += 1
        self.first_ns = log_time_ns if self.first_ns is None else min(self.first_ns, log_time_ns)
        self.last_ns = max(self.last_ns, log_time_ns)
        if time.monotonic() - self._metadata_wall > METADATA_PERIOD_S:
            self.write_metadata()

    def write_metadata(self) -> None:
        self._metadata_wall = time.monotonic()
        write_metadata(self.file, self.topics, self.first_ns or 0, self.last_ns)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self._writer.finish()
        self._stream.close()
        self.write_metadata()


@dataclass(frozen=True)
class Record:
    topic: str
    type_name: str
    log_time_ns: int
    data: bytes

    def message(self) -> Any:
        return deserialize_message(self.data, message_class(self.type_name))


def mcap_file(bag: str | Path) -> Path:
    """The MCAP file of a bag folder (or the file itself); a clear error if there is none."""
    bag = Path(bag)
    if bag.is_file():
        return bag
    files = sorted(bag.glob('*.mcap')) if bag.is_dir() else []
    if not files:
        raise FileNotFoundError(f'no bag (an .mcap file or a folder holding one) at {bag}')
    return files[0]



@dataclass(frozen=True)
class Contents:
    """What a bag holds."""

    records: list[Record]
    """Its messages in log-time order."""
    channels: dict[str, dict[str, str]]
    """Each topic's channel metadata (``offered_qos_profiles``, ``topic_type_hash``)."""
    complete: bool
    """The file has its summary: the recorder closed it. False: it was cut short, and only
    the messages of its complete chunks are here."""


def _stream(file: Path) -> list[McapRecord]:
    """The records of an MCAP file up to where it is cut, chunks opened and their CRCs
    checked, and, in the recorder's bags (:data:`LIBRARY`), up to the first gap in a
    channel's message sequence: a chunk lost to a corrupt record type (another writer may
    number its messages otherwise).

    Raises:
        ValueError: a chunk whose CRC does not match (corrupt, not cut).
    """
    records: list[McapRecord] = []
    expected: dict[int, int] = {}
    ours = False
    with open(file, 'rb') as f:
        try:
            for record in StreamReader(f, record_size_limit=1 << 30,
                                       validate_crcs=True).records:
                if isinstance(record, Header):
                    ours = record.library == LIBRARY
                if ours and isinstance(record, Message):
                    # (A bag that numbers nothing, all 0, never skips.)
                    if record.sequence > expected.get(record.channel_id, 0):
                        break
                    expected[record.channel_id] = max(expected.get(record.channel_id, 0),
                                                      record.sequence + 1)
                records.append(record)
        except CRCValidationError as err:
            raise ValueError(f'corrupt bag {file}: {err}') from None
        except Exception:  # noqa: BLE001 (the mcap reader raises many types at a cut)
            pass
    return records


def _has_summary(records: list[McapRecord]) -> bool:
    """Whether a file's records end with a footer that points at a summary (a closed
    recording; a cut one ends before)."""
    return bool(records) and isinstance(records[-1], Footer) and records[-1].summary_start > 0


def _header(file: Path, records: list[McapRecord], doing: str) -> Header:
    header = next((r for r in records if isinstance(r, Header)), None)
    if header is None:
        raise ValueError(f'cannot {doing} bag {file}: not an MCAP file '
                         f'({file.stat().st_size} bytes and no MCAP header)')
    return header


def read(bag: str | Path, topics: set[str] | None = None) -> Contents:
    """Every message of a bag (optionally only ``topics``), complete or cut short (then the
    messages of its complete chunks).

    Raises:
        FileNotFoundError: no bag there.
        ValueError: a file that is not an MCAP bag (says why).
    """
    file = mcap_file(bag)
    records = _stream(file)
    _header(file, records, 'read')
    schemas = {r.id: r.name for r in records if isinstance(r, Schema)}
    channels = {r.id: r for r in records if isinstance(r, Channel)}
    out = []
    for r in records:
        c = channels.get(r.channel_id) if isinstance(r, Message) else None
        if c is not None and (topics is None or c.topic in topics):
            out.append(Record(c.topic, schemas.get(c.schema_id, ''), r.log_time, r.data))
    out.sort(key=lambda r: r.log_time_ns)
    return Contents(out, {c.topic: dict(c.metadata) for c in channels.values()},
                    _has_summary(records))


def reindex(bag: str | Path) -> tuple[Contents, Path | None]:
    """Rewrite a bag cut short so that every reader opens it: its MCAP file anew with every
    schema, channel and message of its complete chunks and a summary, and ``metadata.yaml``
    of what it holds. The cut file is kept beside it as ``<file>.cut``, so nothing is lost. A
    complete bag is left as it is.

    Returns:
        the bag's contents and the kept cut file (None: the bag was complete).
    """
    file = mcap_file(bag)
    records = _stream(file)
    if _has_summary(records):
        return read(file), None
    cut = file.with_name(file.name + '.cut')
    if cut.exists():
        raise ValueError(f'cannot reindex {file}: {cut.name} is there already (an earlier '
                         'reindex that did not finish?): move it away first')
    header = _header(file, records, 'reindex')
    new = file.with_name(file.name + '.new')
    topics: dict[str, _Topic] = {}
    by_channel: dict[int, _Topic] = {}
    schemas: dict[int, tuple[int, str]] = {}
    first, last = None, 0
    with open(new, 'wb') as out:  # the cut file stays until the new one is whole
        writer = Writer(out, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        writer.start(profile=header.profile, library=header.library)
        for r in records:
            if isinstance(r, Schema):
                schemas[r.id] = (writer.register_schema(r.name, r.encoding, r.data), r.name)
            elif isinstance(r, Channel) and r.schema_id in schemas:
                schema, type_name = schemas[r.schema_id]
                channel = writer.register_channel(r.topic, r.message_encoding, schema,
                                                  dict(r.metadata))
                qos = yaml.safe_load(r.metadata.get('offered_qos_profiles', '')) or []
                topics[r.topic] = by_channel[r.id] = _Topic(
                    channel, type_name, r.metadata.get('topic_type_hash', ''), qos)
            elif isinstance(r, Message) and r.channel_id in by_channel:
                topic = by_channel[r.channel_id]
                writer.add_message(topic.channel, r.log_time, r.data, r.publish_time,
                                   r.sequence)
                topic.count += 1
                first = r.log_time if first is None else min(first, r.log_time)
                last = max(last, r.log_time)
        writer.finish()
    file.replace(cut)
    new.replace(file)
    write_metadata(file, topics, first or 0, last)
    return read(file), cut
