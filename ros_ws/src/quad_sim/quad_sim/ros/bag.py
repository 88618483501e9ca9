"""rosbag2-compatible MCAP bags, written with the ``mcap`` package and read back.

A bag is a folder holding ``<name>_0.mcap`` (and ``<name>_1.mcap``... where it is split) and
``metadata.yaml`` (rosbag2 version 9), as ``ros2 bag record -s mcap`` writes it:

- MCAP profile ``ros2``; one channel per topic, message encoding ``cdr`` (rclpy's serialised
  bytes), schema ``pkg/msg/Type`` of encoding ``ros2msg`` holding the full definition (the
  type's ``.msg``, then each nested type after a line of 80 ``=`` and ``MSG: pkg/Type``), and
  channel metadata ``offered_qos_profiles`` (YAML) and ``topic_type_hash`` (RIHS01);
- log time is the recorder's clock (sim time in lockstep); chunked (768 KiB, the chunk size
  of the MCAP library rosbag2 writes with; zstd), with statistics and summary sections
  written on close. After a SIGKILL every complete chunk is
  still readable, and ``metadata.yaml`` (rewritten every few seconds) lags at most that long;
- split, as ``ros2 bag record --max-bag-duration/--max-bag-size`` splits, into files that
  each open on their own (each with its schemas, channels and summary; message sequence
  numbers count from 0 in each file). The writer keeps a file's chunk index in memory until
  the file closes, so a long recording that is not split grows its recorder (~0.7 kB a chunk,
  about 1 MB an hour of the twin).

A bag cut short (its recorder killed, the disk full) has a last file with no summary:
:func:`read` streams it and says so (``Contents.complete``), and :func:`reindex` (the
``reindex`` command) rewrites that file with a summary and ``metadata.yaml`` with what the bag
holds, after which every reader (rosbags, the ``mcap`` seeking reader, rosbag2) opens it.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import re
import sys
import time
import zlib
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Channel
from mcap.records import DataEnd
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


@dataclasses.dataclass
class _Topic:
    name: str
    channel: int
    type_name: str
    type_hash: str
    qos: list[dict[str, Any]]
    count: int = 0


@dataclasses.dataclass
class _File:
    """One MCAP file of a bag: its name, and the log times and count of its messages."""

    name: str
    first_ns: int | None = None
    last_ns: int = 0
    count: int = 0

    def add(self, log_time_ns: int) -> None:
        self.first_ns = log_time_ns if self.first_ns is None else min(self.first_ns,
                                                                        log_time_ns)
        self.last_ns = max(self.last_ns, log_time_ns)
        self.count += 1


def _metadata(topics: dict[str, _Topic], files: list[_File]) -> dict:
    """``rosbag2_bagfile_information`` (version 9) of a bag of ``files`` holding ``topics``
    (name: channel, type, hash, QoS and message count)."""
    def span(first: int | None, last: int) -> dict:
        return {'starting_time': {'nanoseconds_since_epoch': first or 0},
                'duration': {'nanoseconds': max(0, last - (first or 0))}}

    firsts = [f.first_ns for f in files if f.first_ns is not None]
    whole = span(min(firsts, default=None), max((f.last_ns for f in files), default=0))
    return {
        'version': 9,
        'storage_identifier': 'mcap',
        'duration': whole['duration'],
        'starting_time': whole['starting_time'],
        'message_count': sum(t.count for t in topics.values()),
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
        'relative_file_paths': [f.name for f in files],
        'files': [{'path': f.name, **span(f.first_ns, f.last_ns), 'message_count': f.count}
                  for f in files],
        'custom_data': {},
        'ros_distro': 'jazzy',
    }


def write_metadata(folder: Path, topics: dict[str, _Topic], files: list[_File]) -> None:
    """``metadata.yaml`` of the bag ``folder`` (see :func:`_metadata`); written atomically,
    never half a file."""
    text = yaml.safe_dump({'rosbag2_bagfile_information': _metadata(topics, files)},
                          sort_keys=False)
    tmp = folder / 'metadata.yaml.tmp'
    tmp.write_text(text)
    tmp.replace(folder / 'metadata.yaml')


@dataclasses.dataclass
class BagWriter:
    """Write one bag folder, split into a new file once the current one spans
    ``max_duration_ns`` of log time or holds ``max_size`` bytes (0: never; the size is checked
    as chunks reach the disk, so a file ends up to a chunk over it); ``close()`` finalises it
    (call it from signal handling too)."""

    folder: Path
    max_duration_ns: int = 0
    max_size: int = 0
    topics: dict[str, _Topic] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        self.folder = Path(self.folder)
        if self.max_duration_ns < 0 or self.max_size < 0:
            raise ValueError(f'a bag split needs max_duration_ns and max_size >= 0 (0: none), '
                             f'not {self.max_duration_ns} and {self.max_size}')
        if self.folder.exists() and any(self.folder.iterdir()):
            raise FileExistsError(f'bag folder {self.folder} exists and is not empty')
        self.folder.mkdir(parents=True, exist_ok=True)
        self.files: list[_File] = []
        self._definitions: dict[str, tuple[str, str]] = {}
        self._metadata_wall = 0.0
        self.closed = False
        self._open()

    @property
    def file(self) -> Path:
        """The MCAP file being written."""
        return self.folder / self.files[-1].name

    def _open(self) -> None:
        self.files.append(_File(f'{self.folder.name}_{len(self.files)}.mcap'))
        self._stream = open(self.file, 'wb')
        self._writer = Writer(self._stream, chunk_size=CHUNK_SIZE,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        for topic in self.topics.values():
            self._register(topic)
        self._stream.flush()  # the header on disk: a file cut from here on opens
        self.write_metadata()

    def _register(self, topic: _Topic) -> None:
        """``topic``'s schema and channel in the current file."""
        if topic.type_name not in self._schemas:
            self._schemas[topic.type_name] = self._writer.register_schema(
                topic.type_name, 'ros2msg', self._definitions[topic.type_name][0].encode())
        topic.channel = self._writer.register_channel(
            topic.name, 'cdr', self._schemas[topic.type_name],
            {'offered_qos_profiles': yaml.safe_dump(topic.qos, sort_keys=False),
             'topic_type_hash': topic.type_hash},
        )
        self._sequence[topic.name] = 0

    def add_topic(self, topic: str, type_name: str, qos: list[QoSProfile]) -> None:
        if topic in self.topics:
            return
        if type_name not in self._definitions:
            self._definitions[type_name] = message_definition(type_name)
        self.topics[topic] = _Topic(topic, -1, type_name, self._definitions[type_name][1],
                                    [qos_to_dict(q) for q in qos])
        self._register(self.topics[topic])

    def write(self, topic: str, data: bytes, log_time_ns: int) -> None:
        current = self.files[-1]
        if current.count and (
                (self.max_duration_ns and log_time_ns - current.first_ns >= self.max_duration_ns)
                or (self.max_size and self._stream.tell() >= self.max_size)):
            self._finish()
            self._open()
            current = self.files[-1]
        t = self.topics[topic]
        self._writer.add_message(t.channel, log_time_ns, data, log_time_ns,
                                 self._sequence[topic])
        self._sequence[topic] += 1
        t.count += 1
        current.add(log_time_ns)
        if time.monotonic() - self._metadata_wall > METADATA_PERIOD_S:
            self.write_metadata()

    def write_metadata(self) -> None:
        self._metadata_wall = time.monotonic()
        write_metadata(self.folder, self.topics, self.files)

    def _finish(self) -> None:
        self._writer.finish()
        self._stream.close()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self._finish()
        self.write_metadata()


@dataclasses.dataclass(frozen=True)
class Record:
    topic: str
    type_name: str
    log_time_ns: int
    data: bytes

    def message(self) -> Any:
        return deserialize_message(self.data, message_class(self.type_name))


def mcap_files(bag: str | Path) -> list[Path]:
    """The MCAP files of a bag folder in the order they were written (``<name>_0.mcap``,
    ``<name>_1.mcap``...), or the file itself; a clear error if there is none."""
    bag = Path(bag)
    if bag.is_file():
        return [bag]
    files = list(bag.glob('*.mcap')) if bag.is_dir() else []
    if not files:
        raise FileNotFoundError(f'no bag (an .mcap file or a folder holding one) at {bag}')

    def index(file: Path) -> tuple[int, str]:
        number = re.search(r'_(\d+)\.mcap$', file.name)
        return (int(number.group(1)) if number else -1, file.name)

    return sorted(files, key=index)


@dataclasses.dataclass(frozen=True)
class Contents:
    """What a bag holds."""

    records: list[Record]
    """Its messages in log-time order."""
    channels: dict[str, dict[str, str]]
    """Each topic's channel metadata (``offered_qos_profiles``, ``topic_type_hash``)."""
    types: dict[str, str]
    """Each topic's type, ``pkg/msg/Type``."""
    complete: bool
    """Every file has its summary: the recorder closed it. False: it was cut short, and only
    the messages of its complete chunks are here."""


def _stream(file: Path) -> list[McapRecord]:
    """The records of an MCAP file's data section up to where it is cut, chunks opened and
    their CRCs checked, and, in the recorder's bags (:data:`LIBRARY`), up to the first gap in
    a channel's message sequence: a chunk lost to a corrupt record type (another writer may
    number its messages otherwise). Then its footer, if it has a summary whose CRC matches:
    the summary's own copies of schemas and channels are not read (a corrupt one would rename
    what the data section holds), and a file whose summary does not match reads as cut.

    Raises:
        ValueError: a chunk whose CRC does not match (corrupt, not cut).
    """
    records: list[McapRecord] = []
    expected: dict[int, int] = {}
    ours = data_ended = False
    footer = None
    with open(file, 'rb') as f:
        try:
            for record in StreamReader(f, record_size_limit=1 << 30,
                                       validate_crcs=True).records:
                if isinstance(record, Footer):
                    footer = record
                if data_ended:
                    continue
                data_ended = isinstance(record, DataEnd)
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
        if data_ended and footer is not None and _summary_intact(f, footer):
            records.append(footer)
    return records


def _summary_intact(f, footer: Footer) -> bool:
    """Whether the summary a footer points at is there and matches its CRC (MCAP: the bytes
    from the summary's start through the footer's ``summary_offset_start``)."""
    end = f.seek(0, os.SEEK_END) - len(b'\x89MCAP0\r\n') - 4  # the closing magic, the CRC
    if not 0 < footer.summary_start <= end:
        return False
    if footer.summary_crc == 0:  # a writer that computes none
        return True
    f.seek(footer.summary_start)
    return zlib.crc32(f.read(end - footer.summary_start)) == footer.summary_crc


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


def _contents(records: list[McapRecord], topics: set[str] | None = None) -> Contents:
    schemas = {r.id: r.name for r in records if isinstance(r, Schema)}
    channels = {r.id: r for r in records if isinstance(r, Channel)}
    out = []
    for r in records:
        c = channels.get(r.channel_id) if isinstance(r, Message) else None
        if c is not None and (topics is None or c.topic in topics):
            out.append(Record(c.topic, schemas.get(c.schema_id, ''), r.log_time, r.data))
    return Contents(out, {c.topic: dict(c.metadata) for c in channels.values()},
                    {c.topic: schemas.get(c.schema_id, '') for c in channels.values()},
                    _has_summary(records))


def _begun(files: list[Path], k: int, records: list[McapRecord]) -> bool:
    """Whether the ``k``-th file is one the recorder had only begun when it was cut: the last
    of a split bag, cut before its first message reached the disk (at most its header and
    channels: it holds nothing)."""
    return (0 < k == len(files) - 1 and not _has_summary(records)
            and not any(isinstance(r, Message) for r in records))


def _read_files(bag: str | Path, doing: str, topics: set[str] | None = None
                ) -> list[tuple[Path, list[McapRecord], Contents | None]]:
    """Each file of a bag: its path, records and contents (None: a file only begun, which
    holds nothing)."""
    files = mcap_files(bag)
    out = []
    for k, file in enumerate(files):
        records = _stream(file)
        if _begun(files, k, records):
            out.append((file, records, None))
            continue
        _header(file, records, doing)
        out.append((file, records, _contents(records, topics)))
    return out


def _merge(parts: list[Contents]) -> Contents:
    records = sorted((r for p in parts for r in p.records), key=lambda r: r.log_time_ns)
    return Contents(records, {k: v for p in parts for k, v in p.channels.items()},
                    {k: v for p in parts for k, v in p.types.items()},
                    all(p.complete for p in parts))


def read(bag: str | Path, topics: set[str] | None = None) -> Contents:
    """Every message of a bag, all its files (optionally only ``topics``), complete or cut
    short (then the messages of its complete chunks).

    Raises:
        FileNotFoundError: no bag there.
        ValueError: a file that is not an MCAP bag (says why).
    """
    read = _read_files(bag, 'read', topics)
    contents = _merge([part for _, _, part in read if part is not None])
    # A last file only begun holds nothing, but says the bag was cut.
    return contents if read[-1][2] is not None else dataclasses.replace(contents, complete=False)


def _set_aside(file: Path) -> Path:
    """Where a cut ``file`` is kept: ``<file>.cut``, which must not be there yet."""
    cut = file.with_name(file.name + '.cut')
    if cut.exists():
        raise ValueError(f'cannot reindex {file}: {cut.name} is there already (an earlier '
                         'reindex that did not finish?): move it away first')
    return cut


def _rewrite(file: Path, records: list[McapRecord]) -> Path:
    """Rewrite the cut ``file`` with every schema, channel and message of its complete chunks
    and a summary; the cut file is kept beside it (returned), replaced only once the new one
    is whole."""
    cut = _set_aside(file)
    header = _header(file, records, 'reindex')
    new = file.with_name(file.name + '.new')
    channels: dict[int, int] = {}
    schemas: dict[int, int] = {}
    with open(new, 'wb') as out:
        writer = Writer(out, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        writer.start(profile=header.profile, library=header.library)
        for r in records:
            if isinstance(r, Schema):
                schemas[r.id] = writer.register_schema(r.name, r.encoding, r.data)
            elif isinstance(r, Channel) and r.schema_id in schemas:
                channels[r.id] = writer.register_channel(
                    r.topic, r.message_encoding, schemas[r.schema_id], dict(r.metadata))
            elif isinstance(r, Message) and r.channel_id in channels:
                writer.add_message(channels[r.channel_id], r.log_time, r.data, r.publish_time,
                                   r.sequence)
        writer.finish()
    file.replace(cut)
    new.replace(file)
    return cut


def _described(files: list[Path], parts: list[Contents]) -> tuple[dict[str, _Topic],
                                                                   list[_File]]:
    """The topics and files of a bag as ``metadata.yaml`` lists them, from what its files
    hold."""
    topics: dict[str, _Topic] = {}
    described = []
    for file, part in zip(files, parts, strict=True):
        for name, metadata in part.channels.items():
            if name not in topics:
                qos = yaml.safe_load(metadata.get('offered_qos_profiles', '')) or []
                topics[name] = _Topic(name, -1, part.types[name],
                                      metadata.get('topic_type_hash', ''), qos)
        described.append(_File(file.name))
        for r in part.records:
            topics[r.topic].count += 1
            described[-1].add(r.log_time_ns)
    return topics, described


def reindex(bag: str | Path) -> tuple[Contents, list[Path]]:
    """Make a bag cut short open in every reader: each of its files that has no summary is
    rewritten with every schema, channel and message of its complete chunks and a summary
    (the cut file kept beside it as ``<file>.cut``, so nothing is lost; a last file that was
    only begun, cut before its first message, is set aside as such whole), and
    ``metadata.yaml`` lists what the files hold. A complete bag whose ``metadata.yaml`` says
    so is left as it is.

    Returns:
        the bag's contents and the kept cut files (none: nothing needed rewriting).
    """
    read = _read_files(bag, 'reindex')
    cuts, files, parts = [], [], []
    for file, records, contents in read:
        if contents is None:  # only begun, it holds nothing: set aside, whole
            cuts.append(_set_aside(file))
            file.replace(cuts[-1])
            continue
        if not contents.complete:
            cuts.append(_rewrite(file, records))
            contents = dataclasses.replace(contents, complete=True)
        files.append(file)
        parts.append(contents)
    folder = read[0][0].parent
    topics, described = _described(files, parts)
    metadata = folder / 'metadata.yaml'
    try:
        listed = yaml.safe_load(metadata.read_text())['rosbag2_bagfile_information']
    except (OSError, yaml.YAMLError, TypeError, KeyError):
        listed = None
    if cuts or listed != _metadata(topics, described):
        write_metadata(folder, topics, described)
    return _merge(parts), cuts
