"""
What a bag says of the session it recorded: its streams, sample times, experiment and parameters.

``Session.load`` reads a bag once and decodes what replay and report need: per segment the raw
sensor, pressure, reference, model, curvature and command streams, each message with its publish
and receive times; /clock; the nodes' parameters from /parameter_events (every node publishes its
declared parameters there at start-up, and every change); the experiment the recorder was given
(metadata.yaml's custom_data). Messages are decoded by decoders built once per type from the bag's
own definitions (skin_bag.cdr).

Sample times follow skin_ros.sample_time: on ``use_sim_time`` a sample's time is that of the last
/clock published before it (by publish time, which the recorder keeps); otherwise its receive
time.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Callable, Collection, Iterable, Iterator
from dataclasses import dataclass, field
import json
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from skin_bag.cdr import CdrError, compile_decoder
from skin_bag.reader import Bag, BagError, BagMessage, open_bag
from skin_model.config import ConfigError, ExperimentConfig, parse_experiment
from skin_ros.arrays import nanoseconds_of
from skin_ros.names import (
    CLOCK,
    CONTROLLER_ERROR,
    CONTROLLER_OUTPUTS,
    CONTROLLER_REFERENCE,
    DIAGNOSTICS,
    PARAMETER_EVENTS,
    SegmentNames,
)

EXPERIMENT_KEY = 'skin_bag.experiment'
EXPERIMENT_SOURCE_KEY = 'skin_bag.experiment_source'
#: The nodes' parameters as the recorder asked them of each node (JSON per node).
PARAMETERS_KEY = 'skin_bag.parameters'
#: ParameterValue type constants (rcl_interfaces/msg/ParameterType).
_VALUE_FIELDS = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value',
                 5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
                 8: 'double_array_value', 9: 'string_array_value'}


class Sample(NamedTuple):
    """
    One decoded message: when it was published and received (ns), and its values.

    A named tuple, not a dataclass: a session holds one per message, and a tuple is built in a
    third of the time.
    """

    publish_time: int
    log_time: int
    values: tuple[float, ...]
    stamp: int = 0  # ns, the header stamp of stamped messages (0 otherwise)


@dataclass
class SegmentStreams:
    """What the bag holds of one segment, each stream in publish time order."""

    name: str
    namespace: str
    raw: list[Sample] = field(default_factory=list)
    pressure: list[Sample] = field(default_factory=list)
    reference: list[Sample] = field(default_factory=list)  # curvature/reference (kx, ky)
    curvature: list[Sample] = field(default_factory=list)  # (kx, ky), stamp
    truth: list[Sample] = field(default_factory=list)  # ground_truth/curvature (kx, ky)
    lengths: list[Sample] = field(default_factory=list)  # sensors/length
    command: list[Sample] = field(default_factory=list)  # pressure/command
    applied: list[Sample] = field(default_factory=list)  # pressure/applied
    #: SegmentModel: (radius, length, K_b, K_b std, samples, source).
    model: list[Sample] = field(default_factory=list)
    geometry: list[Sample] = field(default_factory=list)  # (radius, length, *rest, offset)
    owner: list[tuple[int, str]] = field(default_factory=list)  # (publish time, owner)
    #: Controller outputs per controller node: 'error', 'reference', 'feedforward', 'feedback'.
    controllers: dict[str, dict[str, list[Sample]]] = field(default_factory=dict)


class SessionError(BagError):
    """A bag whose session cannot be replayed or reported; the message says why."""


def parameter_value(value: Any) -> Any:
    """Return the Python value of an rcl_interfaces/ParameterValue (rclpy's or decoded)."""
    name = _VALUE_FIELDS.get(int(value.type))
    if name is None:
        return None
    item = getattr(value, name)
    if hasattr(item, 'tolist'):
        return list(item.tolist())
    if isinstance(item, list | tuple):
        return list(item)
    if isinstance(item, bytes):
        return list(item)
    return item


@dataclass
class Session:
    """A bag read for replay and report (see the module docstring)."""

    bag: Bag
    robot: str
    experiment: ExperimentConfig
    segments: dict[str, SegmentStreams]
    clock: list[tuple[int, int]]  # (publish time, clock time) in publish time order, ns
    parameters: dict[str, dict[str, Any]]  # node (fully qualified) -> name -> value
    parameter_times: dict[str, int]  # node -> publish time of its first parameter event
    diagnostics: int = 0  # /diagnostics messages

    @property
    def sim_time(self) -> bool:
        return bool(self.clock)

    def time_of(self, publish_time: int, log_time: int) -> int | None:
        """
        Return the sample time (ns) of a message: the last /clock published before it.

        Without /clock in the bag, its receive time. None before the first /clock: the nodes did
        not use such a sample.
        """
        if not self.clock:
            return log_time
        index = bisect_right(self._clock_keys, publish_time) - 1
        return self.clock[index][1] if index >= 0 else None

    def times_of(self, samples: Iterable[Sample], lag: int = 0) -> list[int | None]:
        """
        Return ``time_of`` of each sample, in one pass over /clock for samples in publish order.

        A sample published before the one before it is looked up on its own. ``lag`` > 0: the
        /clock that many ticks before that one (a node may not have taken the last yet).
        """
        if not self.clock:
            return [sample.log_time for sample in samples]
        keys, times = self._clock_keys, self._clock_times
        count = len(keys)
        out: list[int | None] = []
        index = 0  # /clock messages published at or before the sample
        previous = -1
        for sample in samples:
            publish_time = sample.publish_time
            if publish_time < previous:
                index = bisect_right(keys, publish_time)
            else:
                while index < count and keys[index] <= publish_time:
                    index += 1
            previous = publish_time
            out.append(times[index - 1 - lag] if index > lag else None)
        return out

    def __post_init__(self) -> None:
        self._clock_keys = [c[0] for c in self.clock]
        self._clock_times = [c[1] for c in self.clock]

    def node_parameters(self, node: str) -> dict[str, Any]:
        """Return the parameters ``node`` had: its snapshot, then the changes recorded."""
        return dict(self.parameters.get(node, {}))

    @classmethod
    def load(cls, path: Path | str, progress: Callable[[int], None] | None = None,
             reference: bool = False, streams: Collection[str] | None = None) -> Session:
        bag = open_bag(path)
        return cls.from_bag(bag, progress, reference, streams)

    @classmethod
    def from_bag(cls, bag: Bag, progress: Callable[[int], None] | None = None,
                 reference: bool = False, streams: Collection[str] | None = None) -> Session:
        """
        Read the session's streams from ``bag``.

        Messages in the files' order, decoded by skin_bag.cdr's decoders built from the bag's
        own schemas (a type they do not take by rosbags). ``reference``: in log time order by
        mcap's own reader and every message through rosbags' typestore, the way sessions were
        read before, which the fast path is tested against. ``streams``: the SegmentStreams
        fields to read (None: all, and /diagnostics counted); the others stay empty and their
        topics are not read.
        """
        if streams is not None and (unknown := set(streams) - set(STREAMS)):
            raise ValueError(f'streams: no such stream {sorted(unknown)} (known: {STREAMS})')
        experiment = session_experiment(bag)
        robot = experiment.robot
        segments = {s.name: SegmentStreams(s.name, SegmentNames(robot, s.name).namespace)
                    for s in experiment.segments}
        decoders = Decoders(bag, compiled=not reference)
        handlers = _handlers(robot, segments, bag, STREAMS if streams is None else streams)
        clock: list[tuple[int, int]] = []
        events: list[tuple[int, int, Any]] = []  # (log time, publish time, ParameterEvent)
        diagnostics = 0
        session_topics = (CLOCK, PARAMETER_EVENTS) + ((DIAGNOSTICS,) if streams is None else ())
        wanted = [t for t in bag.topics if t in handlers or t in session_topics]
        # In the files' order: every stream is sorted below, the parameter events too.
        for index, message in enumerate(bag.messages(wanted, ordered=reference)):
            if progress is not None and index % 1000 == 0:
                progress(index)
            topic = message.topic
            if topic == DIAGNOSTICS:
                diagnostics += 1
                continue
            if topic == CLOCK:
                (stamp,) = decoders.decode(message, CLOCK_FIELDS)
                clock.append((message.publish_time, nanoseconds_of(stamp)))
            elif topic == PARAMETER_EVENTS:
                events.append((message.log_time, message.publish_time,
                               decoders.decode(message)))
            else:
                fields, handle = handlers[topic]
                handle(message, decoders.decode(message, fields))
        parameters: dict[str, dict[str, Any]] = {}
        parameter_times: dict[str, int] = {}
        events.sort(key=lambda e: e[0])
        for _, publish_time, msg in events:
            node = str(msg.node)
            values = parameters.setdefault(node, {})
            parameter_times.setdefault(node, publish_time)
            for item in [*msg.new_parameters, *msg.changed_parameters]:
                values[str(item.name)] = parameter_value(item.value)
        clock.sort()
        # The snapshot the recorder asked of each node, then the changes events recorded.
        snapshot = _recorded_parameters(bag)
        for node, values in parameters.items():
            snapshot.setdefault(node, {}).update(values)
        parameters = snapshot
        for segment in segments.values():
            for stream in (segment.raw, segment.pressure, segment.reference, segment.curvature,
                           segment.truth, segment.lengths, segment.command, segment.applied,
                           segment.model, segment.geometry):
                stream.sort(key=_publish_order)
            segment.owner.sort()
            for outputs in segment.controllers.values():
                for stream in outputs.values():
                    stream.sort(key=_publish_order)
        return cls(bag, robot, experiment, segments, clock, parameters, parameter_times,
                   diagnostics)


def _recorded_parameters(bag: Bag) -> dict[str, dict[str, Any]]:
    text = bag.custom_data.get(PARAMETERS_KEY, '')
    try:
        data = json.loads(text) if text else {}
    except ValueError:
        raise SessionError(f'{bag.path}: custom_data {PARAMETERS_KEY} is not JSON') from None
    if not isinstance(data, dict):
        raise SessionError(f'{bag.path}: custom_data {PARAMETERS_KEY} is not a mapping')
    return {str(node): dict(values) for node, values in data.items()
            if isinstance(values, dict)}


def session_experiment(bag: Bag) -> ExperimentConfig:
    """Return the experiment the recorder stored with the bag (the packaged default if none)."""
    text = bag.custom_data.get(EXPERIMENT_KEY)
    source = bag.custom_data.get(EXPERIMENT_SOURCE_KEY, '')
    if not text:
        return ExperimentConfig()
    try:
        data = yaml.safe_load(text)
        if not isinstance(data, dict):
            raise SessionError(f'{bag.path}: the recorded experiment is not a YAML mapping')
        base = Path(source).parent if source else Path('.')
        return parse_experiment(data, f'{bag.path} (experiment {source or "recorded"})', base)
    except (yaml.YAMLError, ConfigError) as error:
        raise SessionError(f'{bag.path}: the recorded experiment does not load: {error}') \
            from None


def _publish_order(sample: Sample) -> tuple[int, int]:
    # Ties in publish time keep their receive order, as a stable sort of a log-ordered read would.
    return sample.publish_time, sample.log_time


class Decoders:
    """
    A decoder per topic, built on its first message: skin_bag.cdr's from the bag's schema.

    rosbags' typestore (built once, when first needed) decodes a type whose schema cdr does not
    take or the bag lacks, and every type when ``compiled`` is False.
    """

    def __init__(self, bag: Bag, compiled: bool = True) -> None:
        self.bag = bag
        self.compiled = compiled
        self._decoders: dict[str, Callable[[bytes], Any]] = {}
        self._store: Any = None

    def _typestore(self, msgtype: str, fields: Fields) -> Callable[[bytes], Any]:
        if self._store is None:
            self._store = self.bag.typestore()
        store = self._store
        if fields is None:
            return lambda data: store.deserialize_cdr(data, msgtype)
        paths = [path.split('.') for path in fields]

        def select(data: bytes) -> tuple[Any, ...]:
            msg = store.deserialize_cdr(data, msgtype)
            return tuple(_field(msg, path) for path in paths)
        return select

    def _build(self, topic: str, fields: Fields) -> Callable[[bytes], Any]:
        info = self.bag.topics[topic]
        if self.compiled and info.definition and info.definition_encoding == 'ros2msg':
            try:
                return compile_decoder(info.msgtype, info.definition, fields)
            except CdrError:
                pass  # rosbags takes what this compiler does not
        return self._typestore(info.msgtype, fields)

    def decode(self, message: BagMessage, fields: Fields = None) -> Any:
        """
        Return the decoded message, or with ``fields`` (dotted names) a tuple of their values.

        A topic is decoded one way (its first call's fields). SessionError names the topic of
        a message that does not decode.
        """
        decoder = self._decoders.get(message.topic)
        if decoder is None:
            decoder = self._decoders[message.topic] = self._build(message.topic, fields)
        try:
            return decoder(message.data)
        except Exception as error:  # rosbags raises its own error types for malformed CDR
            msgtype = self.bag.topics[message.topic].msgtype
            raise SessionError(f'a {msgtype} message on {message.topic} does not decode: '
                               f'{error}') from None


Handler = Callable[[BagMessage, Any], None]
#: The fields a handler takes of its message (dotted names; their values come as a tuple), or
#: None for the whole message.
Fields = tuple[str, ...] | None
ARRAY_FIELDS = ('data',)
VECTOR_FIELDS = ('header.stamp', 'vector')
CLOCK_FIELDS = ('clock',)


def _field(msg: Any, path: list[str]) -> Any:
    for name in path:
        msg = getattr(msg, name)
    return msg


def _array(target: list[Sample]) -> tuple[Fields, Handler]:
    def handle(message: BagMessage, fields: tuple[Any, ...]) -> None:
        target.append(Sample(message.publish_time, message.log_time, tuple(map(float, fields[0]))))
    return ARRAY_FIELDS, handle


def _vector(target: list[Sample]) -> tuple[Fields, Handler]:
    def handle(message: BagMessage, fields: tuple[Any, ...]) -> None:
        stamp, vector = fields
        # curvature_of's two components, read off the vector alone.
        target.append(Sample(message.publish_time, message.log_time,
                             (float(vector.x), float(vector.y)), nanoseconds_of(stamp)))
    return VECTOR_FIELDS, handle


#: The streams of a segment Session reads (SegmentStreams' fields).
STREAMS = ('raw', 'pressure', 'reference', 'curvature', 'truth', 'lengths', 'command', 'applied',
           'model', 'geometry', 'owner', 'controllers')


def _handlers(robot: str, segments: dict[str, SegmentStreams], bag: Bag,
              streams: Collection[str]) -> dict[str, tuple[Fields, Handler]]:
    """Return the fields and handler of each topic of the wanted ``streams``."""
    handlers: dict[str, tuple[Fields, Handler]] = {}
    for segment in segments.values():
        names = SegmentNames(robot, segment.name)
        ns = names.namespace

        def model(message: BagMessage, msg: Any, s: SegmentStreams = segment) -> None:
            s.model.append(Sample(message.publish_time, message.log_time, (
                float(msg.radius), float(msg.length), float(msg.bending_stiffness),
                float(msg.bending_stiffness_std), float(msg.stiffness_samples),
                float(msg.stiffness_source)), nanoseconds_of(msg.header.stamp)))

        def geometry(message: BagMessage, msg: Any, s: SegmentStreams = segment) -> None:
            s.geometry.append(Sample(message.publish_time, message.log_time, (
                float(msg.radius), float(msg.length), *(float(x) for x in msg.rest_lengths),
                float(msg.curvature_offset)), nanoseconds_of(msg.header.stamp)))

        def owner(message: BagMessage, msg: Any, s: SegmentStreams = segment) -> None:
            s.owner.append((message.publish_time, str(msg.data)))

        topics: dict[str, tuple[str, tuple[Fields, Handler]]] = {
            names.sensors_raw: ('raw', _array(segment.raw)),
            names.sensors_length: ('lengths', _array(segment.lengths)),
            names.pressure_measured: ('pressure', _array(segment.pressure)),
            names.pressure_command: ('command', _array(segment.command)),
            names.pressure_applied: ('applied', _array(segment.applied)),
            names.curvature: ('curvature', _vector(segment.curvature)),
            names.curvature_reference: ('reference', _vector(segment.reference)),
            names.ground_truth_curvature: ('truth', _vector(segment.truth)),
            names.model: ('model', (None, model)),
            names.geometry: ('geometry', (None, geometry)),
            names.owner: ('owner', (None, owner)),
        }
        handlers.update({topic: handle for topic, (stream, handle) in topics.items()
                         if stream in streams})
        if 'controllers' not in streams:
            continue
        # Controller outputs: <ns>/<controller node>/{error,reference,feedforward,feedback}.
        for topic in bag.topics:
            head, _, tail = topic.rpartition('/')
            node, _, _ = head.rpartition('/')
            if node != ns or tail not in CONTROLLER_OUTPUTS:
                continue
            if head == names.curvature:
                continue  # curvature/reference is the controller's input
            outputs = segment.controllers.setdefault(head, {})
            stream = outputs.setdefault(tail, [])
            handlers[topic] = _vector(stream) if tail in (CONTROLLER_ERROR, CONTROLLER_REFERENCE) \
                else _array(stream)
    return handlers


def between(samples: Iterable[Sample], start: int, end: int) -> Iterator[Sample]:
    """Yield the samples published in [start, end] (ns)."""
    return (s for s in samples if start <= s.publish_time <= end)
