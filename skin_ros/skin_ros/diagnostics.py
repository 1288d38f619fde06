"""
The diagnostics builder: typed key/values on /diagnostics, readiness included.

Every node reports one DiagnosticStatus per subject (device, segment) once a second. Values are
typed on the way in and formatted one way on the way out (booleans ``true``/``false``, floats to
six significant digits), so readers compare values instead of parsing sentences. Readiness (can
this node do its job now, and if not, why) travels as the keys ``ready`` and ``not_ready``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
import enum
import math
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from skin_ros.names import DIAGNOSTICS, status_name
from skin_ros.qos import DIAGNOSTICS_QOS

READY_KEY = 'ready'
NOT_READY_KEY = 'not_ready'
#: Longest text a value or message carries: a device or a peer cannot flood the log.
MAX_TEXT = 256
#: A refused input stays on /diagnostics this long (s), so a reader of 1 Hz reports sees it.
REFUSAL_HOLD = 5.0
#: Refusals of one input are logged at most this often (s); the first one at once.
REFUSAL_LOG_PERIOD = 1.0
#: The diagnostics key counting every input a node refused.
REFUSED_KEY = 'inputs_refused'

Value = str | int | float | bool | None


class Level(enum.IntEnum):
    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


def printable(text: str, limit: int = MAX_TEXT) -> str:
    """
    Return ``text`` with control and non-ASCII characters escaped, cut at ``limit`` characters.

    Anything a device or another process says passes through here before it reaches a log line or
    /diagnostics, so it cannot forge lines (newlines, carriage returns) or terminal escapes.
    """
    out = []
    for char in text:
        if ' ' <= char <= '~':
            out.append(char)
        else:
            out.append(char.encode('unicode_escape').decode('ascii') if ord(char) < 256
                       else f'\\u{ord(char):04x}')
    result = ''.join(out)
    return result if len(result) <= limit else result[: limit - 3] + '...'


def format_value(value: Value) -> str:
    """Format a typed value the one way every reader expects."""
    if value is None:
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return 'nan' if math.isnan(value) else f'{value:.6g}'
    return printable(value)


def parse_bool(text: str) -> bool:
    """Read back a boolean value written by ``format_value``."""
    if text not in ('true', 'false'):
        raise ValueError(f"expected 'true' or 'false', got {text!r}")
    return text == 'true'


@dataclass(frozen=True)
class Readiness:
    """Whether a node could do its job now (accept a goal, enable), and why not."""

    ready: bool
    reason: str = ''

    @classmethod
    def now(cls) -> Readiness:
        return cls(True)

    @classmethod
    def blocked(cls, reason: str) -> Readiness:
        return cls(False, reason)


@dataclass
class Status:
    """One subject's status, built up during a report; the worst level given wins."""

    name: str
    hardware_id: str = ''
    level: Level = Level.OK
    message: str = 'ok'
    values: dict[str, Value] = field(default_factory=dict)

    def report(self, level: Level, message: str) -> None:
        """Add a finding: the worst level wins and its message leads; the others follow it."""
        if self.level == Level.OK and self.message == 'ok':
            self.level, self.message = level, message
        elif level > self.level:
            self.level, self.message = level, f'{message}; {self.message}'
        else:
            self.message = f'{self.message}; {message}'

    def set(self, **values: Value) -> None:
        self.values.update(values)

    def readiness(self, readiness: Readiness) -> None:
        self.values[READY_KEY] = readiness.ready
        self.values[NOT_READY_KEY] = readiness.reason

    def to_msg(self) -> DiagnosticStatus:
        return DiagnosticStatus(
            level=bytes([int(self.level)]),
            name=printable(self.name),
            message=printable(self.message),
            hardware_id=printable(self.hardware_id),
            values=[KeyValue(key=k, value=format_value(v)) for k, v in self.values.items()],
        )


def status_values(status: DiagnosticStatus) -> dict[str, str]:
    """Return the key/values of a received status as a dict."""
    return {kv.key: kv.value for kv in status.values}


def level_of(status: DiagnosticStatus) -> Level:
    """Return the level of a received status (a bytes field in rclpy)."""
    raw = status.level
    return Level(raw[0] if isinstance(raw, bytes | bytearray) else int(raw))


@dataclass
class _Refused:
    reason: str
    at: float  # monotonic s of the latest refusal
    logged_at: float = -math.inf
    unlogged: int = 0  # refusals since the last log line
    count: int = 0  # refusals of this input in all


class Refusals:
    """
    The inputs a node refused: each one named in the log and on /diagnostics, none unseen.

    ``refuse(source, reason)`` takes the input's name (a topic, service, goal or parameter) and
    why; the log line is ``<source> refused: <reason>``, at once for the first refusal of that
    input and then at most once per REFUSAL_LOG_PERIOD s with the count in between, so a flood of
    bad messages neither floods the log nor hides another input's refusal behind a shared
    throttle. Every SkinNode has one (``node.refusals``); its DiagnosticsPublisher adds the
    refusals of the last REFUSAL_HOLD s to the node's first status: WARN with the newest in the
    message, each input's latest reason as the value ``refused <source>``, and the total as
    ``inputs_refused``. Thread-safe.
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self._lock = threading.Lock()
        self._by_source: dict[str, _Refused] = {}
        self.total = 0
        #: The latest refusal as logged, ``<source> refused: <reason>`` ('' = none yet).
        self.last = ''

    def refuse(self, source: str, reason: str) -> None:
        """Record that ``source`` was refused for ``reason`` (which names field and unit)."""
        source, reason = printable(source, 80), printable(reason)
        now = time.monotonic()
        with self._lock:
            entry = self._by_source.setdefault(source, _Refused(reason, now))
            entry.reason, entry.at = reason, now
            entry.count += 1
            self.total += 1
            self.last = f'{source} refused: {reason}'
            if now - entry.logged_at < REFUSAL_LOG_PERIOD:
                entry.unlogged += 1
                return
            more = f' ({entry.unlogged} more since the last report)' if entry.unlogged else ''
            entry.logged_at, entry.unlogged = now, 0
        self._node.get_logger().warning(f'{source} refused: {reason}{more}')

    def count(self, source: str) -> int:
        """Return how many times ``source`` (as given to refuse) was refused (0: never)."""
        with self._lock:
            entry = self._by_source.get(printable(source, 80))
            return entry.count if entry is not None else 0

    def report(self, status: Status) -> None:
        """Add the refusals of the last REFUSAL_HOLD s to ``status`` (WARN), and the total."""
        now = time.monotonic()
        with self._lock:
            recent = sorted(((e.at, s, e.reason) for s, e in self._by_source.items()
                             if now - e.at <= REFUSAL_HOLD), reverse=True)
            total = self.total
        if recent:
            # The message is cut at MAX_TEXT: the newest leads, every input has its own value.
            _, source, reason = recent[0]
            others = f' (and {len(recent) - 1} other inputs)' if len(recent) > 1 else ''
            status.report(Level.WARN, f'{source} refused{others}: {reason}')
        status.set(**{REFUSED_KEY: total},
                   **{f'refused {source}': reason for _, source, reason in recent})


class Unmatched:
    """
    Publishers that a node's subscriptions cannot match, said as refused inputs.

    A publisher of the topic that a subscription has not matched on two checks in a row (one
    check is discovery still matching it) has an incompatible QoS or message type: what rclpy's
    default QoS-event handlers would log, which SkinNode leaves out for their cost (why:
    docs/decisions.md#subscription-event-handlers). The graph's counts cost two calls into rcl
    per subscription and check.
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self._before: dict[int, int] = {}  # id(subscription) -> publishers unmatched last time

    def check(self, refusals: Refusals) -> None:
        before, self._before = self._before, {}
        for subscription in list(self._node.subscriptions):
            topic = subscription.topic_name
            try:
                unmatched = self._node.count_publishers(topic) - subscription.get_publisher_count()
            except Exception:  # destroyed since the list was taken
                continue
            if unmatched <= 0:
                continue
            self._before[id(subscription)] = unmatched
            if before.get(id(subscription), 0) > 0:
                qos = subscription.qos_profile
                refusals.refuse(topic, (
                    f'{unmatched} publisher(s) not matched: an incompatible QoS or message type '
                    f'(this subscription takes {getattr(subscription.msg_type, "__name__", "?")}, '
                    f'{qos.reliability.name.lower()}, {qos.durability.name.lower()})'))


class DiagnosticsPublisher:
    """
    Publish ``collect()`` on /diagnostics every ``period`` s of wall time.

    Wall time, because a node on ``use_sim_time`` whose clock has stopped (a paused bag) must still
    say so; the array is stamped with the node's ROS clock. The node's ``refusals`` (a SkinNode's
    Refusals) are reported on the first status.
    """

    def __init__(
        self, node: Node, collect: Callable[[], Iterable[Status]], period: float = 1.0
    ) -> None:
        self._node = node
        self._collect = collect
        self._publisher = node.create_publisher(
            DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS
        )
        self._timer = node.create_timer(
            period, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self._unmatched = Unmatched(node)

    def publish(self) -> None:
        array = DiagnosticArray()
        refresh = getattr(self._node, 'refresh_clock', None)
        if refresh is not None:
            refresh()  # an idle node's ROS clock, to the newest /clock (SkinNode.idle_gate)
        array.header.stamp = self._node.get_clock().now().to_msg()
        refusals = getattr(self._node, 'refusals', None)
        if isinstance(refusals, Refusals):
            self._unmatched.check(refusals)
        statuses = list(self._collect())
        if statuses and isinstance(refusals, Refusals):
            refusals.report(statuses[0])
        array.status = [status.to_msg() for status in statuses]
        self._publisher.publish(array)


def subject_name(node: Node, subject: str) -> str:
    """Name a status by the convention ``<node name>: <subject>``."""
    return status_name(node.get_name(), subject)

