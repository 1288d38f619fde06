"""The player node's parameters: which bag, how fast, which topics under which names."""

from __future__ import annotations

from dataclasses import dataclass

from skin_ros.names import check_topic_name
from skin_ros.parameter_spec import compile_pattern, parameter


@dataclass(frozen=True)
class PlayerParameters:
    bag: str = parameter('', 'the bag to play: a rosbag2 directory or an .mcap/.db3 file',
                         read_only=True)
    rate: float = parameter(1.0, 'playback speed factor (2 = twice as fast)', unit='unitless',
                            low=0.01, high=1000.0, read_only=True)
    loop: bool = parameter(False, 'play the bag again and again until stopped', read_only=True)
    start_offset: float = parameter(0.0, 'start this far into the bag', unit='s', low=0.0,
                                    high=1e9, read_only=True)
    topics: tuple[str, ...] = parameter(('',), "topics to play; [''] = every topic",
                                        read_only=True)
    exclude: str = parameter('', 'do not play topics matching this regular expression',
                             read_only=True)
    remap: tuple[str, ...] = parameter(('',), "rename topics, entries 'from:=to'",
                                       read_only=True)
    clock: bool = parameter(False, 'publish /clock from the bag timeline (for use_sim_time)',
                            read_only=True)
    clock_rate: float = parameter(100.0, 'rate of /clock with clock:=true', unit='Hz',
                                  low=1.0, high=10000.0, read_only=True)
    delay: float = parameter(0.0, 'wait this long before playing', unit='s', low=0.0,
                             high=3600.0, read_only=True)
    wait_for_subscribers: bool = parameter(
        False, 'before playing, wait (up to wait_timeout) until every played topic has a '
        'subscriber', read_only=True)
    wait_timeout: float = parameter(10.0, 'longest wait for subscribers', unit='s', low=0.0,
                                    high=3600.0, read_only=True)

    def __post_init__(self) -> None:
        if not self.bag:
            raise ValueError('bag: give the bag to play (a rosbag2 directory or .mcap file)')
        compile_pattern('exclude', self.exclude)
        for entry in self.remap:
            if entry:
                parse_remap(entry)

    @property
    def named_topics(self) -> tuple[str, ...]:
        return tuple(t for t in self.topics if t)

    @property
    def remaps(self) -> dict[str, str]:
        return dict(parse_remap(e) for e in self.remap if e)


def parse_remap(entry: str) -> tuple[str, str]:
    """Split 'from:=to' into its two absolute names; ValueError naming the entry otherwise."""
    source, sep, target = entry.partition(':=')
    if not sep:
        raise ValueError(f"remap: {entry!r} must be 'from:=to'")
    return check_topic_name('remap', source), check_topic_name('remap', target)
