"""
Writing rosbag2 bags: a directory with one MCAP file (profile ros2) and a version 9 metadata.yaml.

The container is the ``mcap`` library's: zstd-compressed chunks, message indexes, a summary with
schemas, channels and statistics. Each channel carries what rosbag2's MCAP storage writes:
``offered_qos_profiles`` (YAML) and ``topic_type_hash``; each schema is the type's full ros2msg
definition with its dependencies. Each message keeps its receive time (log time) and its publish
time. ``flush`` ends the chunk in progress and hands it to the operating system, so a process
killed afterwards loses nothing written before (``recover`` makes such a file readable again).
``close`` writes the summary, a ``rosbag2`` metadata record and metadata.yaml.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from io import StringIO
from pathlib import Path
from typing import Any, BinaryIO

from mcap.writer import CompressionType, Writer
from rosbags.interfaces import Qos
from ruamel.yaml import YAML

from skin_bag.bag_qos import channel_profiles, metadata_profiles
from skin_ros.definitions import TypeLibrary

#: rosbag2's metadata.yaml version written here (Jazzy's).
ROSBAG2_VERSION = 9
ROS_DISTRO = 'jazzy'
PROFILE = 'ros2'
LIBRARY = 'skin_bag'
#: The MCAP metadata record a recorder writes when its drop counts change (read by recover).
DROPS_RECORD = 'skin_bag.drops'
COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'none': CompressionType.NONE}


class BagWriteError(RuntimeError):
    """A bag that cannot be written; the message names the path."""


@dataclass
class TopicRecord:
    """One topic of a bag: what metadata.yaml says of it."""

    name: str
    msgtype: str
    profiles: Sequence[Qos]
    type_hash: str
    serialization_format: str = 'cdr'
    count: int = 0


@dataclass
class BagSummary:
    """What a closed bag holds, as metadata.yaml states it."""

    file_name: str
    topics: list[TopicRecord]
    start: int = 0  # ns, earliest log time
    end: int = 0  # ns, latest log time
    custom_data: dict[str, str] = field(default_factory=dict)

    @property
    def count(self) -> int:
        return sum(t.count for t in self.topics)


def metadata_yaml(summary: BagSummary) -> str:
    """Return the text of a rosbag2 version 9 metadata.yaml for ``summary``."""
    start = summary.start if summary.count else 0
    duration = max(0, summary.end - summary.start) if summary.count else 0
    info: dict[str, Any] = {
        'version': ROSBAG2_VERSION,
        'storage_identifier': 'mcap',
        'relative_file_paths': [summary.file_name],
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': summary.count,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t.name,
                    'type': t.msgtype,
                    'serialization_format': t.serialization_format,
                    'offered_qos_profiles': metadata_profiles(t.profiles),
                    'type_description_hash': t.type_hash,
                },
                'message_count': t.count,
            }
            for t in summary.topics
        ],
        # Compression is per MCAP chunk (the storage's own), not rosbag2's file or message mode.
        'compression_format': '',
        'compression_mode': '',
        'files': [{
            'path': summary.file_name,
            'starting_time': {'nanoseconds_since_epoch': start},
            'duration': {'nanoseconds': duration},
            'message_count': summary.count,
        }],
        'custom_data': dict(summary.custom_data),
        'ros_distro': ROS_DISTRO,
    }
    stream = StringIO()
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    yaml.dump({'rosbag2_bagfile_information': info}, stream)
    return stream.getvalue()


def write_metadata(directory: Path, summary: BagSummary) -> Path:
    """Write metadata.yaml into ``directory`` atomically (a reader never sees half of it)."""
    path = directory / 'metadata.yaml'
    tmp = path.with_suffix('.yaml.tmp')
    tmp.write_text(metadata_yaml(summary))
    tmp.replace(path)
    return path


class McapBagFile:
    """One MCAP file of a rosbag2 bag, written with the ``mcap`` library (profile ros2)."""

    def __init__(self, path: Path, compression: str = 'zstd',
                 chunk_size: int = 4 * 1024 * 1024) -> None:
        if compression not in COMPRESSIONS:
            raise BagWriteError(f'compression must be one of {", ".join(COMPRESSIONS)}, '
                                f'got {compression!r}')
        self.path = path
        try:
            self._stream: BinaryIO = path.open('xb')
        except OSError as error:
            raise BagWriteError(f'{path}: cannot create ({error.strerror})') from None
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=COMPRESSIONS[compression])
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self.topics: list[TopicRecord] = []
        self._channels: list[int] = []
        self.start = 2**63 - 1
        self.end = 0
        self.closed = False

    def add_topic(self, name: str, msgtype: str, profiles: Sequence[Qos], definition: str,
                  type_hash: str, serialization_format: str = 'cdr') -> int:
        """Add a channel (and its type's schema once); return its index for ``write``."""
        schema = self._schemas.get(msgtype)
        if schema is None:
            schema = self._writer.register_schema(msgtype, 'ros2msg', definition.encode())
            self._schemas[msgtype] = schema
        metadata = {'offered_qos_profiles': channel_profiles(profiles),
                    'topic_type_hash': type_hash}
        channel = self._writer.register_channel(name, serialization_format, schema, metadata)
        self.topics.append(TopicRecord(name, msgtype, list(profiles), type_hash,
                                       serialization_format))
        self._channels.append(channel)
        return len(self._channels) - 1

    def write(self, topic: int, data: bytes, log_time: int, publish_time: int,
              sequence: int = 0) -> None:
        """Write one serialized message of topic ``topic`` (times in ns)."""
        self._writer.add_message(self._channels[topic], log_time, data, publish_time,
                                 sequence & 0xFFFFFFFF)
        self.topics[topic].count += 1
        if log_time < self.start:
            self.start = log_time
        if log_time > self.end:
            self.end = log_time

    def note(self, name: str, values: Mapping[str, str]) -> None:
        """Write an MCAP metadata record (string pairs) at this point of the file."""
        self._writer.add_metadata(name, dict(values))

    def flush(self) -> None:
        """End the chunk in progress and hand everything written to the operating system."""
        self._writer.flush()  # type: ignore[no-untyped-call]  # mcap leaves it unannotated

    def summary(self, custom_data: Mapping[str, str] | None = None) -> BagSummary:
        return BagSummary(self.path.name, self.topics, self.start, self.end,
                          dict(custom_data or {}))

    def close(self, custom_data: Mapping[str, str] | None = None) -> BagSummary:
        """Write the summary and the rosbag2 metadata record, close the file."""
        summary = self.summary(custom_data)
        self._writer.add_metadata('rosbag2', {
            'serialized_metadata': metadata_yaml(summary).split('\n', 1)[1],
            'ROS_DISTRO': ROS_DISTRO,
        })
        self._writer.finish()  # type: ignore[no-untyped-call]
        self._stream.close()
        self.closed = True
        return summary


class BagWriter:
    """
    A rosbag2 bag directory being written: ``<dir>/<dir name>_0.mcap``, then metadata.yaml.

    Topics are added with their type's definition from ``library`` (or one given, for a type
    copied from another bag). The directory must not exist yet: a bag is never overwritten.
    """

    def __init__(self, directory: Path | str, *, library: TypeLibrary | None = None,
                 compression: str = 'zstd', chunk_size: int = 4 * 1024 * 1024) -> None:
        self.directory = Path(directory)
        if self.directory.exists():
            raise BagWriteError(f'{self.directory} exists already; a bag is never overwritten')
        self.library = library if library is not None else TypeLibrary()
        try:
            self.directory.mkdir(parents=True)
        except OSError as error:
            raise BagWriteError(f'{self.directory}: cannot create ({error.strerror})') from None
        self.file = McapBagFile(self.directory / f'{self.directory.name}_0.mcap', compression,
                                chunk_size)

    def add_topic(self, name: str, msgtype: str, profiles: Sequence[Qos] = (), *,
                  definition: str | None = None, type_hash: str | None = None) -> int:
        definition = definition if definition is not None else self.library.definition(msgtype)
        type_hash = type_hash if type_hash is not None else self.library.type_hash(msgtype)
        return self.file.add_topic(name, msgtype, profiles, definition, type_hash)

    def write(self, topic: int, data: bytes, log_time: int, publish_time: int | None = None,
              sequence: int = 0) -> None:
        self.file.write(topic, data, log_time, log_time if publish_time is None else publish_time,
                        sequence)

    def flush(self) -> None:
        self.file.flush()

    def note(self, name: str, values: Mapping[str, str]) -> None:
        self.file.note(name, values)

    @property
    def topics(self) -> list[TopicRecord]:
        return self.file.topics

    def close(self, custom_data: Mapping[str, str] | None = None) -> BagSummary:
        """Close the MCAP file and write metadata.yaml; return what the bag holds."""
        summary = self.file.close(custom_data)
        write_metadata(self.directory, summary)
        return summary

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        if not self.file.closed:
            self.close()
