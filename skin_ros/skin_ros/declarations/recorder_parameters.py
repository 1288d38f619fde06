"""The recorder node's parameters: which topics it records, how, and for how long."""

from __future__ import annotations

from dataclasses import dataclass

from skin_ros.declarations.experiment_parameters import ExperimentParameters
from skin_ros.names import check_topic_name
from skin_ros.parameter_spec import compile_pattern, parameter

COMPRESSIONS = ('zstd', 'none')


@dataclass(frozen=True)
class RecorderParameters(ExperimentParameters):
    output: str = parameter(
        '', 'bag directory to create (never overwritten); empty = rosbag2_<date>-<time> in the '
        'working directory', read_only=True)
    topics: tuple[str, ...] = parameter(
        ('',), "topics to record, absolute names; [''] = the default set (every topic under "
        '/<robot>/, /diagnostics, /clock)', read_only=True)
    regex: str = parameter('', 'record the topics matching this regular expression instead of '
                           'the default set', read_only=True)
    exclude: str = parameter('', 'never record a topic matching this regular expression',
                             read_only=True)
    all_topics: bool = parameter(False, 'record every topic of the graph', read_only=True)
    include_hidden: bool = parameter(False, 'also record hidden topics (_action, ...)',
                                     read_only=True)
    robot: str = parameter('', "robot namespace of the default set; empty = the experiment's",
                           read_only=True)
    flush_period: float = parameter(
        0.5, 'end the chunk in progress and hand it to the operating system this often: a '
        'killed recorder loses at most this much', unit='s', low=0.02, high=1.0, read_only=True)
    discovery_period: float = parameter(
        0.1, 'how often the graph is searched for new topics', unit='s', low=0.01, high=10.0,
        read_only=True)
    depth: int = parameter(1000, 'queue depth of each subscription', unit='messages', low=1,
                           high=100000, read_only=True)
    compression: str = parameter('zstd', 'MCAP chunk compression', choices=COMPRESSIONS,
                                 read_only=True)
    duration: float = parameter(0.0, 'stop after this long (wall time); 0 = until stopped',
                                unit='s', low=0.0, high=1e7, read_only=True)

    def __post_init__(self) -> None:
        compile_pattern('regex', self.regex)
        compile_pattern('exclude', self.exclude)
        for name in self.named_topics:
            check_topic_name('topics', name)

    @property
    def named_topics(self) -> tuple[str, ...]:
        return tuple(t for t in self.topics if t)
