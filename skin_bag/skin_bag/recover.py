"""
``recover``: make the bag of a killed recorder readable again, from what is on disk.

A recorder killed with SIGKILL leaves its MCAP file without a summary (no index, no statistics)
and the bag without metadata.yaml; its last chunk may be cut off. The file is read from the
start, record by record and chunk by chunk (CRC checked), up to the first record that is cut off
or damaged; every message of the complete chunks before it is copied into a new MCAP file with a
full summary, the damaged original is kept beside it as ``<file>.damaged``, and metadata.yaml is
written from what was kept, with the drop counts the recorder last noted in the file. A bag that
only lacks metadata.yaml (its file is complete) only gets the metadata.
"""

from __future__ import annotations

from dataclasses import dataclass
import json
from pathlib import Path
import shutil
from typing import Any

from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from skin_bag.reader import _channel_profiles, _open_mcap, BagError, DAMAGE
from skin_bag.recording import EXPERIMENT_KEY, PARAMETERS_KEY
from skin_bag.storage import (
    BagSummary,
    DROPS_RECORD,
    McapBagFile,
    TopicRecord,
    write_metadata,
)


@dataclass(frozen=True)
class Recovery:
    """What ``recover`` kept of a bag."""

    directory: Path
    file: Path
    kept: int  # messages
    topics: int
    rewritten: bool  # False when only metadata.yaml was missing
    problem: str  # what ended the readable part ('' when the file was complete)
    unreadable_bytes: int  # bytes after the last complete record (0 when complete)
    start: int = 0  # ns, log time of the first message kept
    end: int = 0  # ns, log time of the last

    def describe(self) -> str:
        what = (f'kept {self.kept} messages on {self.topics} topics'
                + (f', {(self.end - self.start) / 1e9:.3f} s' if self.kept else ''))
        if not self.rewritten:
            return f'{self.directory}: the file was complete; wrote metadata.yaml ({what})'
        return (f'{self.directory}: recovered {self.file.name}: {what}; the last '
                f'{self.unreadable_bytes} bytes were unreadable ({self.problem}); the damaged '
                f'original is kept as {self.file.name}.damaged')


def _storage_file(path: Path) -> tuple[Path, Path]:
    """Return (bag directory, its MCAP file) for a bag directory or a bare .mcap file."""
    if not path.exists():
        raise BagError(f'{path}: no such bag (neither a bag directory nor a file)')
    if path.is_dir():
        files = sorted(path.glob('*.mcap'))
        if not files:
            if any(path.glob('*.db3')):
                raise BagError(f'{path}: a sqlite3 bag; recover rebuilds MCAP bags only')
            raise BagError(f'{path}: no .mcap file to recover')
        if len(files) > 1:
            raise BagError(f'{path}: several .mcap files ({", ".join(f.name for f in files)}); '
                           'recover one bag file at a time')
        return path, files[0]
    if path.suffix != '.mcap':
        raise BagError(f'{path}: not an MCAP file')
    return path.parent, path


def _summary_of_complete(file: Path) -> BagSummary | None:
    """Return the summary of a complete file (one with its summary section), else None."""
    try:
        _, stream, summary = _open_mcap(file)
    except BagError:
        return None
    stream.close()
    counts = dict(summary.statistics.channel_message_counts) if summary.statistics else {}
    topics = []
    for channel_id, channel in summary.channels.items():
        schema = summary.schemas[channel.schema_id]
        topics.append(TopicRecord(channel.topic, schema.name,
                                  list(_channel_profiles(dict(channel.metadata))),
                                  dict(channel.metadata).get('topic_type_hash', ''),
                                  channel.message_encoding, counts.get(channel_id, 0)))
    statistics = summary.statistics
    start = statistics.message_start_time if statistics else 0
    end = statistics.message_end_time if statistics else 0
    custom: dict[str, str] = {}
    return BagSummary(file.name, topics, start, end, custom)


def recover(path: Path | str) -> Recovery:
    """Recover the bag at ``path``; BagError when there is nothing to recover there."""
    directory, file = _storage_file(Path(path))
    if file.stat().st_size == 0:
        raise BagError(f'{file}: empty file (0 bytes): the recorder wrote nothing to recover')
    complete = _summary_of_complete(file)
    if complete is not None:
        write_metadata(directory, complete)
        return Recovery(directory, file, complete.count, len(complete.topics), False, '', 0,
                        complete.start, complete.end)

    # Written under its own name (metadata.yaml and the file's rosbag2 record name it), in a
    # side directory until it is complete.
    side = directory / '.recovering'
    shutil.rmtree(side, ignore_errors=True)
    side.mkdir()
    target = side / file.name
    out = McapBagFile(target)
    schemas: dict[int, Schema] = {}
    channels: dict[int, int] = {}  # file channel id -> topic index in ``out``
    custom: dict[str, str] = {}
    parameters: dict[str, Any] = {}
    problem = ''
    good_offset = 0
    with file.open('rb') as stream:
        reader = StreamReader(stream, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    if record.id in channels:
                        continue
                    schema = schemas.get(record.schema_id)
                    if schema is None:
                        raise BagError(f'channel {record.topic} before its schema')
                    metadata = dict(record.metadata)
                    channels[record.id] = out.add_topic(
                        record.topic, schema.name, _channel_profiles(metadata),
                        schema.data.decode(errors='replace'),
                        metadata.get('topic_type_hash', ''), record.message_encoding)
                elif isinstance(record, Message):
                    topic = channels.get(record.channel_id)
                    if topic is None:
                        raise BagError(f'a message of unknown channel {record.channel_id}')
                    out.write(topic, record.data, record.log_time, record.publish_time,
                              record.sequence)
                elif isinstance(record, Metadata) and record.name in (DROPS_RECORD,
                                                                      EXPERIMENT_KEY):
                    custom.update(record.metadata)
                elif isinstance(record, Metadata) and record.name == PARAMETERS_KEY:
                    parameters.update({k: json.loads(v) for k, v in record.metadata.items()})
                good_offset = stream.tell()
        except (BagError, *DAMAGE) as error:
            problem = str(error) or type(error).__name__
        size = file.stat().st_size
    if not problem:
        problem = 'no summary section'
    if parameters:
        custom[PARAMETERS_KEY] = json.dumps(parameters, sort_keys=True)
    summary = out.close(custom)
    file.replace(file.with_name(file.name + '.damaged'))
    target.replace(file)
    side.rmdir()
    write_metadata(directory, summary)
    return Recovery(directory, file, summary.count, len(summary.topics), True, problem,
                    max(0, size - good_offset), summary.start if summary.count else 0,
                    summary.end if summary.count else 0)
