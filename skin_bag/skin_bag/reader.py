"""
Reading rosbag2 bags (MCAP or sqlite3 storage, or a bare .mcap/.db3 file) with clear errors.

A bag directory is read through its metadata.yaml (rosbags parses it); its MCAP files through the
``mcap`` library, which also gives each message's publish time, its sqlite3 files through rosbags.
Whatever is wrong with a bag (missing, empty, truncated, corrupted, inconsistent with its
metadata) raises ``BagError`` naming the file and the reason, before any message is handed out
where it can be told, and while iterating where it cannot: never a partial result in silence.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
import io
from pathlib import Path
import struct
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.stream_reader import CRCValidationError
from mcap.summary import Summary
from rosbags.interfaces import Qos
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys.store import Typestore
from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError
from zstandard import ZstdError

from skin_bag.definitions import DefinitionError, TypeLibrary, typestore_from_definitions

#: Exceptions the container libraries raise for damaged files.
DAMAGE = (McapError, CRCValidationError, ReaderError, EOFError, ValueError, KeyError,
          IndexError, OSError, AssertionError, struct.error, ZstdError)


class BagError(Exception):
    """A bag that cannot be read: the message names the file and what is wrong with it."""


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag."""

    name: str
    msgtype: str
    count: int
    serialization_format: str = 'cdr'
    profiles: tuple[Qos, ...] = ()
    type_hash: str = ''
    definition: str = ''  # ros2msg text with dependencies; '' when the bag has none
    definition_encoding: str = ''  # 'ros2msg', 'ros2idl' or ''


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: its topic, times (ns) and serialized data."""

    topic: str
    log_time: int  # when it was received (rosbag2's timestamp)
    publish_time: int  # when it was published (the log time where the storage has none)
    data: bytes
    sequence: int = 0


@dataclass
class Bag:
    """An opened bag: its topics, times and files; ``messages`` reads it in log time order."""

    path: Path
    storage: str  # 'mcap' or 'sqlite3'
    files: list[Path]
    topics: dict[str, TopicInfo]
    start: int  # ns, earliest log time (0 when empty)
    end: int  # ns, latest log time
    custom_data: dict[str, str] = field(default_factory=dict)
    compression: str = ''
    metadata_path: Path | None = None

    @property
    def count(self) -> int:
        return sum(t.count for t in self.topics.values())

    @property
    def duration(self) -> int:
        return max(0, self.end - self.start) if self.count else 0

    @property
    def size(self) -> int:
        """Bytes on disk of the bag's storage files."""
        return sum(p.stat().st_size for p in self.files)

    def topic(self, name: str) -> TopicInfo:
        try:
            return self.topics[name]
        except KeyError:
            known = ', '.join(sorted(self.topics)) or 'none'
            raise BagError(f'{self.path}: no topic {name!r} in the bag (topics: {known})') \
                from None

    def messages(self, topics: Iterable[str] | None = None, start: int | None = None,
                 stop: int | None = None) -> Iterator[BagMessage]:
        """Yield the messages of ``topics`` (all when None) with start <= log time < stop."""
        wanted = None if topics is None else {self.topic(t).name for t in topics}
        if self.storage == 'mcap':
            for path in self.files:
                yield from _mcap_messages(path, wanted, start, stop)
        else:
            yield from _rosbags_messages(self.path, wanted, start, stop)

    def typestore(self, library: TypeLibrary | None = None) -> Typestore:
        """
        Return a typestore for every topic type: the bag's own definitions, else the installed.

        A type with neither raises BagError naming it.
        """
        definitions = {t.msgtype: t.definition for t in self.topics.values()
                       if t.definition and t.definition_encoding == 'ros2msg'}
        try:
            store = typestore_from_definitions(definitions)
        except Exception as error:  # rosbags' parser raises its own exception types
            raise BagError(f'{self.path}: a message definition in the bag does not parse: '
                           f'{error}') from None
        missing = [t.msgtype for t in self.topics.values() if t.msgtype not in store.fielddefs]
        if missing:
            library = library or TypeLibrary()
            for msgtype in missing:
                try:
                    library.definition(msgtype)
                except DefinitionError as error:
                    raise BagError(f'{self.path}: {error}') from None
            store.register(dict(library.typestore.fielddefs))
        return store


def _damaged(path: Path, error: BaseException) -> BagError:
    text = str(error) or type(error).__name__
    return BagError(f'{path}: damaged or truncated ({text}); if its recorder was killed, '
                    f'`recover` rebuilds it')


def _open_mcap(path: Path) -> tuple[SeekingReader, io.BufferedReader, Summary]:
    """Open an MCAP file and read its summary; BagError naming the file otherwise."""
    try:
        size = path.stat().st_size
    except OSError as error:
        raise BagError(f'{path}: cannot read ({error.strerror})') from None
    if size == 0:
        raise BagError(f'{path}: empty file (0 bytes), not an MCAP bag')
    stream = path.open('rb')
    try:
        reader = SeekingReader(stream, validate_crcs=True)
        if reader.get_header().profile not in ('ros2', ''):
            raise BagError(f'{path}: MCAP profile {reader.get_header().profile!r}, not ros2')
        summary = reader.get_summary()
    except BagError:
        stream.close()
        raise
    except DAMAGE as error:
        stream.close()
        raise _damaged(path, error) from None
    if summary is None:
        stream.close()
        raise BagError(f'{path}: no summary section (not closed by its writer); `recover` '
                       f'rebuilds it')
    return reader, stream, summary


def _channel_profiles(metadata: dict[str, str]) -> tuple[Qos, ...]:
    text = metadata.get('offered_qos_profiles', '')
    try:
        return tuple(parse_qos(text)) if text else ()
    except (ReaderError, KeyError, TypeError):
        return ()


def _mcap_topics(path: Path, summary: Summary) -> dict[str, TopicInfo]:
    counts: dict[int, int] = {}
    if summary.statistics is not None:
        counts = dict(summary.statistics.channel_message_counts)
    topics: dict[str, TopicInfo] = {}
    for channel_id, channel in summary.channels.items():
        schema = summary.schemas.get(channel.schema_id)
        if schema is None:
            raise BagError(f'{path}: channel {channel.topic} has no schema')
        previous = topics.get(channel.topic)
        count = counts.get(channel_id, 0) + (previous.count if previous else 0)
        topics[channel.topic] = TopicInfo(
            channel.topic, schema.name, count, channel.message_encoding,
            _channel_profiles(dict(channel.metadata)),
            dict(channel.metadata).get('topic_type_hash', ''),
            schema.data.decode(errors='replace'), schema.encoding,
        )
    return topics


def _mcap_messages(path: Path, wanted: set[str] | None, start: int | None,
                   stop: int | None) -> Iterator[BagMessage]:
    reader, stream, _ = _open_mcap(path)
    try:
        for _, channel, message in reader.iter_messages(
                topics=wanted, start_time=start, end_time=stop, log_time_order=True):
            yield BagMessage(channel.topic, message.log_time, message.publish_time,
                             message.data, message.sequence)
    except DAMAGE as error:
        raise _damaged(path, error) from None
    finally:
        stream.close()


def _rosbags_messages(path: Path, wanted: set[str] | None, start: int | None,
                      stop: int | None) -> Iterator[BagMessage]:
    try:
        with RosbagsReader(path) as reader:
            connections = [c for c in reader.connections
                           if wanted is None or c.topic in wanted]
            if not connections:
                return
            for connection, timestamp, data in reader.messages(connections, start, stop):
                yield BagMessage(connection.topic, timestamp, timestamp, bytes(data))
    except DAMAGE as error:
        raise _damaged(path, error) from None


def _load_metadata(path: Path) -> dict[str, Any]:
    try:
        data = YAML(typ='safe').load(path.read_text())
        info = data['rosbag2_bagfile_information']
        if not isinstance(info, dict):
            raise TypeError('rosbag2_bagfile_information is not a mapping')
        return info
    except (OSError, YAMLError, KeyError, TypeError) as error:
        raise BagError(f'{path}: not a rosbag2 metadata.yaml ({error})') from None


def _directory_bag(directory: Path) -> Bag:
    metadata_path = directory / 'metadata.yaml'
    if not metadata_path.exists():
        storage = sorted(directory.glob('*.mcap')) + sorted(directory.glob('*.db3'))
        if storage:
            raise BagError(f'{directory}: no metadata.yaml beside {storage[0].name}: the bag '
                           'was not closed (its recorder killed?); `recover` rebuilds it')
        raise BagError(f'{directory}: not a rosbag2 bag (no metadata.yaml, no .mcap or .db3)')
    info = _load_metadata(metadata_path)
    if info.get('storage_identifier') == 'mcap':
        # Each file checked first, so that a damaged one is named (rosbags names the bag only).
        for name in info.get('relative_file_paths', []):
            _, stream, _ = _open_mcap(directory / Path(str(name)).name)
            stream.close()
    try:
        with RosbagsReader(directory) as reader:
            storage_id = str(info.get('storage_identifier', ''))
            files = [directory / Path(p).name for p in info.get('relative_file_paths', [])]
            topics = {
                c.topic: TopicInfo(
                    c.topic, c.msgtype, c.msgcount, c.ext.serialization_format,  # type: ignore
                    tuple(c.ext.offered_qos_profiles), c.digest,  # type: ignore[union-attr]
                    c.msgdef.data, {'MSG': 'ros2msg', 'IDL': 'ros2idl'}.get(
                        c.msgdef.format.name, ''))
                for c in reader.connections
            }
            start = reader.start_time if reader.message_count else 0
            end = reader.end_time - 1 if reader.message_count else 0
            custom = dict(reader.storage.metadata.custom or {})
            compression = info.get('compression_format', '') or ''
    except FileNotFoundError as error:
        raise BagError(f'{directory}: {error}') from None
    except DAMAGE as error:
        raise BagError(f'{directory}: cannot be read ({error})') from None
    if storage_id == 'mcap':
        for path in files:
            _, stream, summary = _open_mcap(path)
            stream.close()
            held = summary.statistics.message_count if summary.statistics else 0
            stated = next((f.get('message_count') for f in info.get('files', [])
                           if Path(f.get('path', '')).name == path.name), None)
            if stated is not None and stated != held:
                raise BagError(f'{path}: holds {held} messages, metadata.yaml says {stated}')
            for chunk in summary.chunk_indexes:
                compression = compression or chunk.compression
    return Bag(directory, storage_id, files, topics, start, end, custom, compression,
               metadata_path)


def _mcap_file_bag(path: Path) -> Bag:
    _, stream, summary = _open_mcap(path)
    stream.close()
    statistics = summary.statistics
    start = statistics.message_start_time if statistics and statistics.message_count else 0
    end = statistics.message_end_time if statistics and statistics.message_count else 0
    compression = next((c.compression for c in summary.chunk_indexes), '')
    return Bag(path, 'mcap', [path], _mcap_topics(path, summary), start, end, {}, compression)


def open_bag(path: Path | str) -> Bag:
    """Open a bag directory or a bare .mcap or .db3 file; BagError says what is wrong."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag (neither a bag directory nor a file)')
    if path.is_dir():
        return _directory_bag(path)
    if path.suffix == '.mcap':
        return _mcap_file_bag(path)
    if path.suffix == '.db3':
        try:
            with RosbagsReader(path) as reader:
                topics = {c.topic: TopicInfo(c.topic, c.msgtype, c.msgcount)
                          for c in reader.connections}
                start = reader.start_time if reader.message_count else 0
                end = reader.end_time - 1 if reader.message_count else 0
        except DAMAGE as error:
            raise BagError(f'{path}: cannot be read ({error})') from None
        return Bag(path, 'sqlite3', [path], topics, start, end)
    raise BagError(f'{path}: not a bag (a rosbag2 directory, .mcap or .db3 file)')
