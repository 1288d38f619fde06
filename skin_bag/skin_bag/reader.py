"""
Reading rosbag2 bags (MCAP or sqlite3 storage, or a bare .mcap/.db3 file) with clear errors.

A bag directory is read through its metadata.yaml; its MCAP files through the ``mcap`` library,
which also gives each message's publish time, its sqlite3 files through rosbags. rosbags is
imported only where it is used (sqlite3, a typestore, QoS profiles asked for): an MCAP bag opens
and reads without it, which is most of what ``replay`` costs to start.
Whatever is wrong with a bag (missing, empty, truncated, corrupted, inconsistent with its
metadata) raises ``BagError`` naming the file and the reason, before any message is handed out
where it can be told, and while iterating where it cannot: never a partial result in silence.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field, replace
from functools import lru_cache
import io
from pathlib import Path
import struct
from typing import Any, NamedTuple, TYPE_CHECKING
import zlib

from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.stream_reader import CRCValidationError
from mcap.summary import Summary
import yaml
from zstandard import ZstdError

if TYPE_CHECKING:
    from rosbags.interfaces import Qos
    from rosbags.typesys.store import Typestore

    from skin_ros.definitions import TypeLibrary

#: Exceptions the mcap library raises for damaged files.
DAMAGE = (McapError, CRCValidationError, EOFError, ValueError, KeyError, IndexError, OSError,
          AssertionError, struct.error, ZstdError)
#: libyaml's loader where PyYAML has it: metadata.yaml in a millisecond, not tens of them.
_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


def _rosbags_damage() -> tuple[type[BaseException], ...]:
    """DAMAGE and rosbags' own reader error (imported with rosbags, where rosbags reads)."""
    from rosbags.rosbag2.errors import ReaderError

    return (*DAMAGE, ReaderError)


class BagError(Exception):
    """A bag that cannot be read: the message names the file and what is wrong with it."""


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag."""

    name: str
    msgtype: str
    count: int
    serialization_format: str = 'cdr'
    #: The offered QoS profiles: rosbag2's YAML text (parsed when ``profiles`` is asked for), or
    #: the profiles rosbags parsed.
    offered_qos: str | tuple[Qos, ...] = ''
    type_hash: str = ''
    definition: str = ''  # ros2msg text with dependencies; '' when the bag has none
    definition_encoding: str = ''  # 'ros2msg', 'ros2idl' or ''

    @property
    def profiles(self) -> tuple[Qos, ...]:
        """The publishers' QoS profiles as rosbags' Qos; () where the bag states none."""
        if isinstance(self.offered_qos, tuple):
            return self.offered_qos
        return _parse_profiles(self.offered_qos)


class BagMessage(NamedTuple):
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
                 stop: int | None = None, ordered: bool = True) -> Iterator[BagMessage]:
        """
        Yield the messages of ``topics`` (all when None) with start <= log time < stop.

        In log time order; ``ordered=False``: in the order the files hold them (for an MCAP file
        its chunks' order, without the merge across chunks), for a reader that sorts its own.
        """
        wanted = None if topics is None else {self.topic(t).name for t in topics}
        if self.storage == 'mcap':
            for path in self.files:
                yield from _mcap_messages(path, wanted, start, stop, ordered)
        else:
            yield from _rosbags_messages(self.path, wanted, start, stop)

    def typestore(self, library: TypeLibrary | None = None) -> Typestore:
        """
        Return a typestore for every topic type: the bag's own definitions, else the installed.

        A type with neither raises BagError naming it.
        """
        from skin_ros.definitions import DefinitionError, TypeLibrary, typestore_from_definitions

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


@lru_cache(maxsize=256)
def _parse_profiles(text: str) -> tuple[Qos, ...]:
    """rosbag2's offered_qos_profiles YAML as rosbags' Qos; () for none or unreadable ones."""
    if not text:
        return ()
    from rosbags.rosbag2.errors import ReaderError
    from rosbags.rosbag2.metadata import parse_qos

    try:
        return tuple(parse_qos(text))
    except (ReaderError, KeyError, TypeError):
        return ()


def _channel_profiles(metadata: dict[str, str]) -> tuple[Qos, ...]:
    return _parse_profiles(metadata.get('offered_qos_profiles', ''))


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
            dict(channel.metadata).get('offered_qos_profiles', ''),
            dict(channel.metadata).get('topic_type_hash', ''),
            schema.data.decode(errors='replace'), schema.encoding,
        )
    return topics


def _mcap_messages(path: Path, wanted: set[str] | None, start: int | None,
                   stop: int | None, ordered: bool = True) -> Iterator[BagMessage]:
    if not ordered:
        yield from _mcap_chunk_messages(path, wanted, start, stop)
        return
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


#: MCAP record framing (opcode, length) and a Message record's fixed fields (channel id,
#: sequence, log time, publish time): https://mcap.dev/spec.
_RECORD = struct.Struct('<BQ')
_MESSAGE_FIELDS = struct.Struct('<HIQQ')
_MESSAGE_OPCODE = 0x05


def _mcap_chunk_messages(path: Path, wanted: set[str] | None, start: int | None,
                         stop: int | None) -> Iterator[BagMessage]:
    """
    Yield the wanted messages chunk by chunk in file order, each chunk's CRC checked.

    The chunk index says which chunks hold a wanted channel and when; each of those is read
    with mcap, decompressed, and its records walked with ``struct`` at their offsets: a message of
    another channel costs one unpack, not a record object (mcap's reader parses every record of
    a chunk into one before it looks at the channel).
    """
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk

    _, stream, summary = _open_mcap(path)
    channels = {cid: c.topic for cid, c in summary.channels.items()
                if wanted is None or c.topic in wanted}
    try:
        indexes = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        for index in indexes:
            if not channels.keys() & index.message_index_offsets.keys() and \
                    index.message_index_offsets:
                continue
            if (start is not None and index.message_end_time < start) or \
                    (stop is not None and index.message_start_time >= stop):
                continue
            stream.seek(index.chunk_start_offset + 1 + 8)
            data = _chunk_data(Chunk.read(ReadDataStream(stream)))
            offset, end = 0, len(data)
            while offset < end:
                opcode, length = _RECORD.unpack_from(data, offset)
                body = offset + 9
                offset = body + length
                if opcode != _MESSAGE_OPCODE:
                    continue
                if offset > end:
                    raise McapError(f'a message record runs {offset - end} bytes past its chunk')
                channel, sequence, log_time, publish_time = _MESSAGE_FIELDS.unpack_from(data, body)
                topic = channels.get(channel)
                if topic is None or (start is not None and log_time < start) or \
                        (stop is not None and log_time >= stop):
                    continue
                yield BagMessage(topic, log_time, publish_time, data[body + 22:offset], sequence)
    except DAMAGE as error:
        raise _damaged(path, error) from None
    finally:
        stream.close()


def _chunk_data(chunk: Any) -> bytes:
    """Return an MCAP chunk's records decompressed; McapError when its CRC says otherwise."""
    if chunk.compression == 'zstd':
        from zstandard import ZstdDecompressor

        data = ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == 'lz4':
        import lz4.frame  # type: ignore[import-untyped]

        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == '':
        data = bytes(chunk.data)
    else:
        raise McapError(f'a chunk compressed with {chunk.compression!r}, which mcap does not read')
    if len(data) != chunk.uncompressed_size:
        raise McapError(f'a chunk of {len(data)} bytes where its header says '
                        f'{chunk.uncompressed_size}')
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise McapError('a chunk whose CRC does not match its records')
    return data


def _rosbags_messages(path: Path, wanted: set[str] | None, start: int | None,
                      stop: int | None) -> Iterator[BagMessage]:
    from rosbags.rosbag2 import Reader as RosbagsReader

    damage = _rosbags_damage()
    try:
        with RosbagsReader(path) as reader:
            connections = [c for c in reader.connections
                           if wanted is None or c.topic in wanted]
            if not connections:
                return
            for connection, timestamp, data in reader.messages(connections, start, stop):
                yield BagMessage(connection.topic, timestamp, timestamp, bytes(data))
    except damage as error:
        raise _damaged(path, error) from None


def _load_metadata(path: Path) -> dict[str, Any]:
    try:
        data = yaml.load(path.read_text(), Loader=_LOADER)
        info = data['rosbag2_bagfile_information']
        if not isinstance(info, dict):
            raise TypeError('rosbag2_bagfile_information is not a mapping')
        return info
    except (OSError, yaml.YAMLError, KeyError, TypeError) as error:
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
        return _mcap_directory_bag(directory, metadata_path, info)
    return _rosbags_directory_bag(directory, metadata_path, info)


def _mcap_directory_bag(directory: Path, metadata_path: Path, info: dict[str, Any]) -> Bag:
    """Open a directory of MCAP files: topics from their summaries, times from metadata.yaml."""
    try:
        files = [directory / Path(str(p)).name for p in info['relative_file_paths']]
        start = int(info['starting_time']['nanoseconds_since_epoch'])
        duration = int(info['duration']['nanoseconds'])
        stated_counts = {Path(str(f['path'])).name: f.get('message_count')
                         for f in info.get('files', []) or []}
        custom = {str(k): str(v) for k, v in (info.get('custom_data') or {}).items()}
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise BagError(f'{metadata_path}: not a rosbag2 metadata.yaml (missing or malformed '
                       f'{error})') from None
    if not files:
        raise BagError(f'{metadata_path}: lists no storage files')
    topics: dict[str, TopicInfo] = {}
    compression = str(info.get('compression_format', '') or '')
    count = 0
    for path in files:
        # Each file opened as a bare .mcap, so that a missing or damaged one is named.
        part = _mcap_file_bag(path)
        stated = stated_counts.get(path.name)
        if stated is not None and stated != part.count:
            raise BagError(f'{path}: holds {part.count} messages, metadata.yaml says {stated}')
        count += part.count
        for name, topic in part.topics.items():
            previous = topics.get(name)
            topics[name] = topic if previous is None else replace(
                previous, count=previous.count + topic.count)
        compression = compression or part.compression
    end = start + duration if count else 0
    return Bag(directory, 'mcap', files, topics, start if count else 0, end, custom,
               compression, metadata_path)


def _rosbags_directory_bag(directory: Path, metadata_path: Path, info: dict[str, Any]) -> Bag:
    from rosbags.rosbag2 import Reader as RosbagsReader

    damage = _rosbags_damage()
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
    except damage as error:
        raise BagError(f'{directory}: cannot be read ({error})') from None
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
        from rosbags.rosbag2 import Reader as RosbagsReader

        try:
            with RosbagsReader(path) as reader:
                topics = {c.topic: TopicInfo(c.topic, c.msgtype, c.msgcount)
                          for c in reader.connections}
                start = reader.start_time if reader.message_count else 0
                end = reader.end_time - 1 if reader.message_count else 0
        except _rosbags_damage() as error:
            raise BagError(f'{path}: cannot be read ({error})') from None
        return Bag(path, 'sqlite3', [path], topics, start, end)
    raise BagError(f'{path}: not a bag (a rosbag2 directory, .mcap or .db3 file)')
