"""
The record node: subscribes to the robot's topics in raw mode and writes an MCAP rosbag2 bag.

Each selected topic (skin_bag.selection) gets a raw (serialized) subscription: the stack's own
topics (docs/design.md §3, for every segment of the experiment) from the start, with the profile
their publishers offer (skin_ros.qos), so that nothing published before the graph shows them is
lost; any other topic as soon as it has a publisher, with a profile every publisher serves
(rosbag2's rule: reliable when all are, transient local when all are, so latched topics arrive). A
topic enters the bag with its first message, and the publishers' offered profiles then. What
arrives is written as it is: CDR bytes, receive time as the log time, the publisher's source time
as the publish time, its sequence number. The chunk in progress is ended and handed to the
operating system every ``flush_period`` (at most 1 s), so a SIGKILL loses at most that much; SIGINT
or SIGTERM close a complete bag (summary, metadata.yaml). Drops are counted per topic: gaps in a
lone publisher's sequence numbers (a queue that overflowed anywhere on the way) and samples the
middleware reports lost; they go to /diagnostics, to metadata.yaml's custom_data and, while
recording, to a metadata record in the file (for ``recover``). The experiment file (``config``)
goes into the bag too (custom_data and a metadata record), so that the bag replays without it,
and so do the parameters of every node of the graph, asked of each node's parameter services
when it appears (/parameter_events records later changes; a node's declarations at start-up
usually go out before a recorder has matched it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import datetime
import json
import math
from pathlib import Path
import time
from typing import Any

from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import (
    QoSMessageLostInfo,
    QoSRequestedIncompatibleQoSInfo,
    SubscriptionEventCallbacks,
)
from rclpy.qos import qos_policy_name_from_kind, qos_profile_parameter_events, QoSProfile
from rclpy.subscription import Subscription
from rclpy.task import Future

from skin_bag.bag_qos import from_rclpy
from skin_bag.recording import (
    EXPERIMENT_KEY,
    EXPERIMENT_SOURCE_KEY,
    parameter_value,
    PARAMETERS_KEY,
)
from skin_bag.selection import known_topics, TopicSelection
from skin_bag.storage import BagWriteError, BagWriter, DROPS_RECORD
from skin_model.config import load_experiment
from skin_ros.declarations.recorder_parameters import RecorderParameters
from skin_ros.definitions import DefinitionError, message_class, TypeLibrary
from skin_ros.diagnostics import DiagnosticsPublisher, Level, Status, subject_name
from skin_ros.names import CLOCK, DIAGNOSTICS, robot_namespace
from skin_ros.parameter_spec import compile_pattern
from skin_ros.params import ParameterTable
from skin_ros.qos import (
    CLOCK_QOS,
    COMMAND_QOS,
    DIAGNOSTICS_QOS,
    LATCHED_QOS,
    serving_profile,
    STREAM_QOS,
)
from skin_ros.runner import run, SkinNode
from skin_ros.signals import STOP

#: Messages taken from one subscription's queue per executor wake-up (a flood cannot starve
#: the other topics).
DRAIN_LIMIT = 200
#: A node's parameters are asked for again after this long without an answer, up to the timeout.
PARAMETER_RETRY = 2.0  # s
PARAMETER_TIMEOUT = 30.0  # s
#: What the stack's publishers offer, per kind of topic (skin_bag.selection.known_topics).
OFFERED = {'stream': STREAM_QOS, 'command': COMMAND_QOS, 'latched': LATCHED_QOS,
           'clock': CLOCK_QOS, 'diagnostics': DIAGNOSTICS_QOS,
           'parameters': qos_profile_parameter_events}


def topic_drops(gaps: int, lost: int) -> int:
    """
    Messages one topic lost: the larger of its sequence gaps and the middleware's lost count.

    Not their sum: a sample the middleware reports lost is also a gap in a lone publisher's
    sequence. Gaps are the whole count for one publisher; with several (their numbers interleave,
    so gaps are not counted) the middleware's count is all there is.
    """
    return max(gaps, lost)


@dataclass
class _Topic:
    """One recorded topic: its channel in the bag, subscription and drop bookkeeping."""

    name: str
    msgtype: str
    definition: str
    offered: list[QoSProfile]  # what its publishers offer, as known when subscribing
    channel: int | None = None  # in the bag, from the first message on
    subscription: Subscription | None = None
    count: int = 0
    gaps: int = 0  # messages missing from a lone publisher's sequence
    lost: int = 0  # samples the middleware reported lost
    last_sequence: int | None = None
    single_publisher: bool = True

    @property
    def drops(self) -> int:
        return topic_drops(self.gaps, self.lost)


@dataclass
class _ParameterQuery:
    """The parameter service clients of one node, until it has answered."""

    lister: Any
    getter: Any
    created: float = field(default_factory=time.monotonic)
    asked: float = -math.inf


@dataclass
class DropCounts:
    """Drops of a recording per topic, as metadata.yaml's custom_data and recover keep them."""

    topics: dict[str, dict[str, int]] = field(default_factory=dict)

    @property
    def total(self) -> int:
        return sum(topic_drops(v.get('gaps', 0), v.get('lost', 0)) for v in self.topics.values())

    def custom_data(self) -> dict[str, str]:
        return {'skin_bag.drops': str(self.total),
                'skin_bag.drops_by_topic': json.dumps(self.topics, sort_keys=True)}

    @classmethod
    def from_custom_data(cls, data: Mapping[str, str]) -> DropCounts:
        text = data.get('skin_bag.drops_by_topic', '')
        try:
            topics = json.loads(text) if text else {}
        except ValueError:
            topics = {}
        return cls({str(k): {str(a): int(b) for a, b in v.items()} for k, v in topics.items()}
                   if isinstance(topics, dict) else {})


def default_output(now: datetime | None = None) -> Path:
    """rosbag2's default bag name: rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory."""
    return Path((now or datetime.now()).strftime('rosbag2_%Y_%m_%d-%H_%M_%S'))


class Recorder(SkinNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        self.settings = ParameterTable(self, RecorderParameters)
        params = self.settings.values
        experiment = load_experiment(params.config)
        #: The experiment travels with the bag: a replay needs its skins and segments.
        self.experiment_data = {
            EXPERIMENT_KEY: Path(params.config).read_text() if params.config else '',
            EXPERIMENT_SOURCE_KEY: str(Path(params.config).resolve()) if params.config else '',
        }
        robot = params.robot or experiment.robot
        self.selection = TopicSelection(
            robot,
            frozenset(params.named_topics),
            compile_pattern('regex', params.regex),
            compile_pattern('exclude', params.exclude),
            params.all_topics,
            params.include_hidden,
        )
        output = Path(params.output) if params.output else default_output()
        try:
            self.writer = BagWriter(output, compression=params.compression)
        except BagWriteError as error:
            raise ValueError(f'output: {error}') from None
        self.library: TypeLibrary = self.writer.library
        self.writer.note(EXPERIMENT_KEY, self.experiment_data)
        self.topics: dict[str, _Topic] = {}
        self.skipped: dict[str, str] = {}  # topic -> why it is not recorded
        #: Every node's parameters (fully qualified name -> name -> value), as it answered.
        self.parameters: dict[str, dict[str, Any]] = {}
        self._asking: dict[str, _ParameterQuery] = {}  # nodes asked that have not answered
        self._closed = False
        self._noted_drops = 0
        self._started = time.monotonic()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Wall time throughout: a recorder must not stall when /clock does.
        self.create_timer(params.discovery_period, self._discover, clock=steady)
        self.create_timer(params.flush_period, self._flush, clock=steady)
        self.diagnostics = DiagnosticsPublisher(self, self._diagnose)
        for name, (msgtype, kind) in known_topics(
                robot, [s.name for s in experiment.segments]).items():
            if self.selection.wants(name):
                self._subscribe(name, msgtype, [OFFERED[kind]])
        self._discover()
        default = f'{robot_namespace(robot)}/..., {DIAGNOSTICS}, {CLOCK}'
        what = ('every topic' if params.all_topics else
                ', '.join(params.named_topics) if params.named_topics else
                default if self.selection.default else f'topics matching {params.regex!r}')
        self.get_logger().info(f'recording {what} to {self.writer.directory}')

    # --- discovery ----------------------------------------------------------------------------
    def _discover(self) -> None:
        params = self.settings.values
        if params.duration and time.monotonic() - self._started >= params.duration:
            STOP.set()  # as a stop request: the runner closes the bag through shutdown()
            return
        self._ask_parameters()
        for name, types in self.get_topic_names_and_types():
            known = self.topics.get(name)
            if known is not None:
                single = self.count_publishers(name) <= 1
                if not single:
                    known.last_sequence = None  # numbers of several publishers interleave
                known.single_publisher = single
                continue
            if name in self.skipped or not self.selection.wants(name):
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue  # no publisher yet, so no QoS to match: look again next time
            if len(types) > 1:
                self.get_logger().warning(f'{name} is published with several types '
                                          f'({", ".join(types)}); recording {types[0]}')
            self._subscribe(name, types[0], [info.qos_profile for info in infos])

    def _subscribe(self, name: str, msgtype: str, offered: list[QoSProfile]) -> None:
        try:
            msg_class = message_class(msgtype)
            definition = self.library.definition(msgtype)
        except DefinitionError as error:
            self.skipped[name] = str(error)
            self.get_logger().warning(f'not recording {name}: {error}')
            return
        topic = _Topic(name, msgtype, definition, offered)
        def on_lost(info: QoSMessageLostInfo) -> None:
            self._on_lost(topic, info)

        def on_message(data: bytes, info: Mapping[str, Any]) -> None:
            self._on_message(topic, data, info)

        def on_incompatible(info: QoSRequestedIncompatibleQoSInfo) -> None:
            self.get_logger().warning(
                f'{name}: a publisher offers a QoS this recorder cannot match '
                f'({qos_policy_name_from_kind(info.last_policy_kind)}); it is not recorded')

        # Not rclpy's default event handlers (SkinNode leaves them out: each is a waitable the
        # executor walks in Python on every wake-up, and the recorder has dozens of
        # subscriptions), but these two: an incompatible QoS is said at once (above), and lost
        # messages are counted; several types on one topic are said where it subscribes.
        topic.subscription = self.create_subscription(
            msg_class, name, on_message,
            serving_profile(offered, self.settings.values.depth), raw=True,
            event_callbacks=SubscriptionEventCallbacks(
                message_lost=on_lost, incompatible_qos=on_incompatible,
                use_default_callbacks=False))
        self.topics[name] = topic

    # --- messages -----------------------------------------------------------------------------
    def _on_message(self, topic: _Topic, data: bytes, info: Mapping[str, Any]) -> None:
        self._write(topic, data, info)
        subscription = topic.subscription
        assert subscription is not None
        # Take what else is queued now, with the executor's own call: a burst costs one wake-up.
        for _ in range(DRAIN_LIMIT):
            with subscription.handle:
                taken = subscription.handle.take_message(subscription.msg_type, True)
            if taken is None:
                return
            self._write(topic, taken[0], taken[1])

    # --- the nodes' parameters ----------------------------------------------------------------
    def _ask_parameters(self) -> None:
        """Ask every node of the graph for its parameters once its services answer."""
        me = self.get_fully_qualified_name()
        for name, namespace in self.get_node_names_and_namespaces():
            node = f'{namespace.rstrip("/")}/{name}'
            if node != me and node not in self._asking and node not in self.parameters:
                self._asking[node] = _ParameterQuery(
                    self.create_client(ListParameters, f'{node}/list_parameters'),
                    self.create_client(GetParameters, f'{node}/get_parameters'))
        now = time.monotonic()
        for node, query in list(self._asking.items()):
            if node in self.parameters or now - query.created > PARAMETER_TIMEOUT:
                self.destroy_client(query.lister)
                self.destroy_client(query.getter)
                del self._asking[node]
            elif now - query.asked > PARAMETER_RETRY and query.lister.service_is_ready() \
                    and query.getter.service_is_ready():
                # Asked again until it answers: a request that crossed the services' discovery
                # can be lost.
                query.asked = now
                future = query.lister.call_async(ListParameters.Request())
                future.add_done_callback(
                    lambda f, n=node, q=query: self._on_parameter_names(n, q, f))

    def _on_parameter_names(self, node: str, query: _ParameterQuery, future: Future) -> None:
        response = future.result()
        if response is None or self._closed or node in self.parameters:
            return
        names = list(response.result.names)
        query.getter.call_async(GetParameters.Request(names=names)).add_done_callback(
            lambda f: self._on_parameter_values(node, names, f))

    def _on_parameter_values(self, node: str, names: list[str], future: Future) -> None:
        response = future.result()
        if response is None or self._closed or node in self.parameters:
            return
        values = {name: parameter_value(value) for name, value in
                  zip(names, response.values, strict=False)}
        self.parameters[node] = values
        self.writer.note(PARAMETERS_KEY, {node: json.dumps(values, sort_keys=True)})

    def _channel(self, topic: _Topic) -> int:
        """Enter the topic into the bag, with the profiles its publishers offer now."""
        infos = self.get_publishers_info_by_topic(topic.name)
        offered = [info.qos_profile for info in infos] or topic.offered
        topic.single_publisher = len(infos) <= 1
        topic.channel = self.writer.add_topic(topic.name, topic.msgtype,
                                              [from_rclpy(q) for q in offered],
                                              definition=topic.definition)
        self.get_logger().info(f'recording {topic.name} ({topic.msgtype})')
        return topic.channel

    def _write(self, topic: _Topic, data: bytes, info: Mapping[str, Any]) -> None:
        if self._closed:
            return
        channel = topic.channel if topic.channel is not None else self._channel(topic)
        received = int(info.get('received_timestamp') or 0) or time.time_ns()
        published = int(info.get('source_timestamp') or 0) or received
        sequence = info.get('publication_sequence_number')
        if sequence is not None and topic.single_publisher:
            last = topic.last_sequence
            if last is not None and sequence > last + 1:
                topic.gaps += sequence - last - 1
            topic.last_sequence = sequence
        self.writer.write(channel, data, received, published, int(sequence or 0))
        topic.count += 1

    def _on_lost(self, topic: _Topic, info: QoSMessageLostInfo) -> None:
        topic.lost += int(info.total_count_change)

    # --- flushing, drops, diagnostics ---------------------------------------------------------
    def drops(self) -> DropCounts:
        return DropCounts({t.name: {'gaps': t.gaps, 'lost': t.lost}
                           for t in self.topics.values() if t.drops})

    def _flush(self) -> None:
        if self._closed:
            return
        drops = self.drops()
        if drops.total != self._noted_drops:
            self._noted_drops = drops.total
            self.writer.note(DROPS_RECORD, drops.custom_data())
        self.writer.flush()

    def _diagnose(self) -> list[Status]:
        status = Status(subject_name(self, 'bag'), 'bag')
        drops = self.drops()
        if drops.total:
            worst = max(self.topics.values(), key=lambda t: t.drops)
            status.report(Level.WARN, f'{drops.total} messages dropped (most on {worst.name}: '
                                      f'{worst.gaps} sequence gaps, {worst.lost} lost)')
        missing = self.selection.missing(self.topics)
        if missing and time.monotonic() - self._started > 5.0:
            status.report(Level.WARN, f'no publisher yet on {", ".join(missing)}')
        if self.skipped:
            status.report(Level.WARN, f'not recorded: {"; ".join(self.skipped.values())}')
        status.set(
            bag=str(self.writer.directory),
            topics=len(self.topics),
            messages=sum(t.count for t in self.topics.values()),
            drops=drops.total,
            sequence_gaps=sum(t.gaps for t in self.topics.values()),
            lost=sum(t.lost for t in self.topics.values()),
        )
        return [status]

    def shutdown(self) -> None:
        """Close the bag: summary, rosbag2 metadata record and metadata.yaml."""
        if self._closed:
            return
        drops = self.drops()
        custom = {**drops.custom_data(), **self.experiment_data,
                  PARAMETERS_KEY: json.dumps(self.parameters, sort_keys=True)}
        if self.skipped:
            custom['skin_bag.skipped'] = json.dumps(self.skipped, sort_keys=True)
        self._closed = True
        summary = self.writer.close(custom)
        self.get_logger().info(
            f'closed {self.writer.directory}: {summary.count} messages on '
            f'{len(summary.topics)} topics, {drops.total} dropped')


def main() -> None:
    run(Recorder, 'recorder')


if __name__ == '__main__':
    main()
