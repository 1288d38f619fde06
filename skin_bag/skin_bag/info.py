"""``info``: what ``ros2 bag info`` prints, for our bags and any rosbag2 MCAP or sqlite3 bag."""

from __future__ import annotations

from datetime import datetime, UTC

from skin_bag.reader import Bag
from skin_model.scheduling import NS_PER_S


def _size(size: int) -> str:
    value = float(size)
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if value < 1024.0 or unit == 'GiB':
            return f'{value:.1f} {unit}' if unit != 'B' else f'{size} B'
        value /= 1024.0
    return f'{size} B'


def _time(ns: int) -> str:
    stamp = datetime.fromtimestamp(ns / NS_PER_S, tz=UTC)
    return f'{stamp:%b %d %Y %H:%M:%S}.{ns % NS_PER_S:09d} ({ns // NS_PER_S}.{ns % NS_PER_S:09d})'


def describe(bag: Bag) -> str:
    """Return ``ros2 bag info``'s text for ``bag`` (times in UTC), drops when recorded."""
    label = 'Files:'
    lines = [f'{label:<19}{bag.files[0].name}']
    lines += [f'{"":<19}{f.name}' for f in bag.files[1:]]
    lines.append(f'{"Bag size:":<19}{_size(bag.size)}')
    lines.append(f'{"Storage id:":<19}{bag.storage}')
    if bag.compression:
        lines.append(f'{"Compression:":<19}{bag.compression} (storage chunks)')
    duration = bag.duration
    lines.append(f'{"Duration:":<19}{duration // NS_PER_S}.{duration % NS_PER_S:09d}s')
    if bag.count:
        lines.append(f'{"Start:":<19}{_time(bag.start)}')
        lines.append(f'{"End:":<19}{_time(bag.end)}')
    lines.append(f'{"Messages:":<19}{bag.count}')
    topics = sorted(bag.topics.values(), key=lambda t: t.name)
    width = max((len(t.name) for t in topics), default=0)
    for index, topic in enumerate(topics):
        head = 'Topic information: ' if index == 0 else ' ' * 19
        lines.append(f'{head}Topic: {topic.name:<{width}} | Type: {topic.msgtype} | '
                     f'Count: {topic.count} | Serialization Format: '
                     f'{topic.serialization_format}')
    if not topics:
        lines.append('Topic information: ')
    drops = bag.custom_data.get('skin_bag.drops')
    if drops is not None:
        lines.append(f'{"Drops:":<19}{drops} (recorder: sequence gaps and messages lost)')
    return '\n'.join(lines)
