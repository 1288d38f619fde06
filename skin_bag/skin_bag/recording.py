"""
What a bag says of the session it recorded: its streams, sample times, experiment and parameters.

``Session.load`` reads a bag once and decodes what replay and report need: per segment the raw
sensor, pressure, reference, model, curvature and command streams, each message with its publish
and receive times; /clock; the nodes' parameters from /parameter_events (every node publishes its
declared parameters there at start-up, and every change); the experiment the recorder was given
(metadata.yaml's custom_data). Messages are decoded with a typestore built from the bag's own
definitions.

Sample times follow skin_ros.sample_time: on ``use_sim_time`` a sample's time is that of the last
/clock published before it (by publish time, which the recorder keeps); otherwise its receive
time.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
import json
from pathlib import Path
from typing import Any

import yaml

from skin_bag.reader import Bag, BagError, BagMessage, open_bag
from skin_model.config import ConfigError, ExperimentConfig, parse_experiment
from skin_ros.arrays import nanoseconds_of
from skin_ros.messages import curvature_of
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


@dataclass(frozen=True)
class Sample:
    """One decoded message: when it was published and received (ns), and its values."""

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
    def load(cls, path: Path | str, progress: Callable[[int], None] | None = None) -> Session:
        bag = open_bag(path)
        return cls.from_bag(bag, progress)

    @classmethod
    def from_bag(cls, bag: Bag, progress: Callable[[int], None] | None = None) -> Session:
        experiment = session_experiment(bag)
        robot = experiment.robot
        segments = {s.name: SegmentStreams(s.name, SegmentNames(robot, s.name).namespace)
                    for s in experiment.segments}
        store = bag.typestore()
        handlers = _handlers(robot, segments, bag)
        clock: list[tuple[int, int]] = []
        parameters: dict[str, dict[str, Any]] = {}
        parameter_times: dict[str, int] = {}
        diagnostics = 0
        wanted = [t for t in bag.topics if t in handlers or t in (CLOCK, PARAMETER_EVENTS,
                                                                  DIAGNOSTICS)]
        types = {t: bag.topics[t].msgtype for t in wanted}
        for index, message in enumerate(bag.messages(wanted)):
            if progress is not None and index % 1000 == 0:
                progress(index)
            topic = message.topic
            if topic == DIAGNOSTICS:
                diagnostics += 1
                continue
            msg = _decode(store, message, types[topic])
            if topic == CLOCK:
                clock.append((message.publish_time,
                              nanoseconds_of(msg.clock)))
            elif topic == PARAMETER_EVENTS:
                node = str(msg.node)
                values = parameters.setdefault(node, {})
                parameter_times.setdefault(node, message.publish_time)
                for item in [*msg.new_parameters, *msg.changed_parameters]:
                    values[str(item.name)] = parameter_value(item.value)
            else:
                handlers[topic](message, msg)
        clock.sort()
        # The snapshot the recorder asked of each node, then the changes events recorded.
        snapshot = _recorded_parameters(bag)
        for node, values in parameters.items():
            snapshot.setdefault(node, {}).update(values)
        parameters = snapshot
        for streams in segments.values():
            for stream in (streams.raw, streams.pressure, streams.reference, streams.curvature,
                           streams.truth, streams.lengths, streams.command, streams.applied,
                           streams.model, streams.geometry):
                stream.sort(key=lambda s: s.publish_time)
            streams.owner.sort()
            for outputs in streams.controllers.values():
                for stream in outputs.values():
                    stream.sort(key=lambda s: s.publish_time)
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


def _decode(store: Any, message: BagMessage, msgtype: str) -> Any:
    try:
        return store.deserialize_cdr(message.data, msgtype)
    except Exception as error:  # rosbags raises its own error types for malformed CDR
        raise SessionError(f'a {msgtype} message on {message.topic} does not decode: '
                           f'{error}') from None


Handler = Callable[[BagMessage, Any], None]


def _array(target: list[Sample]) -> Handler:
    def handle(message: BagMessage, msg: Any) -> None:
        target.append(Sample(message.publish_time, message.log_time,
                             tuple(float(v) for v in msg.data)))
    return handle


def _vector(target: list[Sample]) -> Handler:
    def handle(message: BagMessage, msg: Any) -> None:
        target.append(Sample(message.publish_time, message.log_time, curvature_of(msg),
                             nanoseconds_of(msg.header.stamp)))
    return handle


def _handlers(robot: str, segments: dict[str, SegmentStreams], bag: Bag) -> dict[str, Handler]:
    handlers: dict[str, Handler] = {}
    for streams in segments.values():
        names = SegmentNames(robot, streams.name)
        ns = names.namespace
        handlers[names.sensors_raw] = _array(streams.raw)
        handlers[names.sensors_length] = _array(streams.lengths)
        handlers[names.pressure_measured] = _array(streams.pressure)
        handlers[names.pressure_command] = _array(streams.command)
        handlers[names.pressure_applied] = _array(streams.applied)
        handlers[names.curvature] = _vector(streams.curvature)
        handlers[names.curvature_reference] = _vector(streams.reference)
        handlers[names.ground_truth_curvature] = _vector(streams.truth)

        def model(message: BagMessage, msg: Any, s: SegmentStreams = streams) -> None:
            s.model.append(Sample(message.publish_time, message.log_time, (
                float(msg.radius), float(msg.length), float(msg.bending_stiffness),
                float(msg.bending_stiffness_std), float(msg.stiffness_samples),
                float(msg.stiffness_source)), nanoseconds_of(msg.header.stamp)))

        def geometry(message: BagMessage, msg: Any, s: SegmentStreams = streams) -> None:
            s.geometry.append(Sample(message.publish_time, message.log_time, (
                float(msg.radius), float(msg.length), *(float(x) for x in msg.rest_lengths),
                float(msg.curvature_offset)), nanoseconds_of(msg.header.stamp)))

        def owner(message: BagMessage, msg: Any, s: SegmentStreams = streams) -> None:
            s.owner.append((message.publish_time, str(msg.data)))

        handlers[names.model] = model
        handlers[names.geometry] = geometry
        handlers[names.owner] = owner
        # Controller outputs: <ns>/<controller node>/{error,reference,feedforward,feedback}.
        for topic in bag.topics:
            head, _, tail = topic.rpartition('/')
            node, _, _ = head.rpartition('/')
            if node != ns or tail not in CONTROLLER_OUTPUTS:
                continue
            if head == names.curvature:
                continue  # curvature/reference is the controller's input
            outputs = streams.controllers.setdefault(head, {})
            stream = outputs.setdefault(tail, [])
            handlers[topic] = _vector(stream) if tail in (CONTROLLER_ERROR, CONTROLLER_REFERENCE) \
                else _array(stream)
    return handlers


def between(samples: Iterable[Sample], start: int, end: int) -> Iterator[Sample]:
    """Yield the samples published in [start, end] (ns)."""
    return (s for s in samples if start <= s.publish_time <= end)
