"""
The actuation client: the single way a node commands a segment's actuators.

docs/design.md §3: exactly one node commands a segment at a time, and the driver arbitrates. A node
claims the segment through the driver's ``actuation/claim`` service, commands it on
``pressure/command`` only while the driver has granted it, keeps the driver's watchdog fed by
re-sending its last command, vents, and releases. The driver is the only writer of the latched
``actuation/owner`` topic; once this client has seen its own name there, any other name (or '')
means the claim was taken back (the driver restarted, or judged this node gone), and the client
stops commanding and says so through ``on_lost``. So does a lost lease on that topic
(``OWNER_QOS``): the driver that granted the claim died, and a driver started after it knows
nothing of the claim and would take the commands of a node that still believed it held it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math
import time

from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import QoSLivelinessChangedInfo, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray, String

from skin_interfaces.srv import ClaimActuation
from skin_model.pressures import clamp_pressures, Pressures, VENTED
from skin_ros.arrays import ACTUATOR_LABEL, array_message
from skin_ros.calls import ResentCall
from skin_ros.diagnostics import printable
from skin_ros.names import CLAIM, OWNER, PRESSURE_COMMAND
from skin_ros.qos import COMMAND_PUBLISHER_QOS, OWNER_LEASE, OWNER_QOS
from skin_ros.segment import SegmentContext
from skin_ros.timing import bounded, yield_to_readers

#: Re-send the last command when nothing was sent for this long, s: well inside the driver's
#: default 0.5 s command_timeout, on wall time like the driver's watchdog.
DEFAULT_FEED_PERIOD = 0.1
#: Longest wait for the driver to answer a claim, s.
DEFAULT_CLAIM_TIMEOUT = 2.0
#: How many copies of an unanswered claim go out within its timeout (skin_ros.calls).
CLAIM_COPIES = 4


class ActuationError(RuntimeError):
    """A command from a node that does not hold the segment's actuators."""


@dataclass(frozen=True)
class ClaimResult:
    granted: bool
    message: str
    owner: str = ''


class ActuationClient:
    """Claim, command, feed the watchdog, vent and release one segment's actuators."""

    def __init__(
        self,
        node: Node,
        segment: SegmentContext,
        *,
        on_lost: Callable[[str], None] | None = None,
        feed_period: float = DEFAULT_FEED_PERIOD,
        callback_group: CallbackGroup | None = None,
    ) -> None:
        if not (math.isfinite(feed_period) and feed_period > 0.0):
            raise ValueError(f'feed_period must be > 0 s, got {feed_period}')
        self._node = node
        self.segment = segment
        self.me = node.get_fully_qualified_name()
        self.max_pressure = segment.max_pressure
        self._on_lost = on_lost
        self._feed_period = feed_period
        self._publisher = node.create_publisher(
            Float64MultiArray, segment.topic(PRESSURE_COMMAND), COMMAND_PUBLISHER_QOS
        )
        self._claim_client = node.create_client(
            ClaimActuation, segment.topic(CLAIM), callback_group=callback_group
        )
        self.claim_service = node.resolve_service_name(segment.topic(CLAIM))
        node.create_subscription(
            String, segment.topic(OWNER), self._on_owner, OWNER_QOS,
            callback_group=callback_group,
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_liveliness),
        )
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Runs only while holding: an idle node is not woken 20 times a second for nothing.
        self._feed_timer = node.create_timer(feed_period / 2.0, self._feed, clock=self._steady,
                                             autostart=False)
        #: The owner the driver last published ('' = nobody).
        self.owner = ''
        self._holding = False
        self._confirmed = False  # the driver's owner topic has shown this node since the grant
        self._command: Pressures | None = None
        self._sent_at = -math.inf  # monotonic s of the last publish
        self.commands_sent = 0
        self.commands_clamped = 0

    @property
    def holding(self) -> bool:
        """The driver granted this node the actuators and has not taken them back."""
        return self._holding

    @property
    def last_command(self) -> Pressures | None:
        """What this node commands now (None when it does not hold the segment)."""
        return self._command

    def driver_serves(self) -> bool:
        """Say whether this node has found the driver's claim service (discovery takes time)."""
        return bool(self._claim_client.service_is_ready())

    def missing_driver(self) -> str:
        """
        Why a claim cannot be sent yet ('' once the claim service is found), as a readiness.

        A node asked to claim the moment it starts has not discovered the driver yet.
        """
        if self.driver_serves():
            return ''
        return f'no driver serves {self.claim_service} yet: is the driver running?'

    def held_by_other(self) -> bool:
        return self.owner not in ('', self.me)

    # --- claim and release ----------------------------------------------------------------
    async def claim(self, timeout: float = DEFAULT_CLAIM_TIMEOUT) -> ClaimResult:
        """Ask the driver for the actuators; await this from a coroutine callback."""
        if self._holding:
            return ClaimResult(True, 'already held', self.me)
        if not self.driver_serves():
            return ClaimResult(
                False, f'no driver serves {self.claim_service}: is the driver running?',
                self.owner,
            )
        # A claim by the same claimant is granted again ('already held'): safe to resend, as a
        # driver that has not yet matched this client's response reader drops the answer.
        call = ResentCall(self._node, self._claim_client,
                          ClaimActuation.Request(claimant=self.me, claim=True),
                          resend_after=timeout / CLAIM_COPIES)
        try:
            response = await bounded(self._node, call.future, timeout)
        finally:
            call.close()
        if not isinstance(response, ClaimActuation.Response):
            # The grant may still come after we gave up: give it straight back.
            self._send_release()
            return ClaimResult(
                False, f'the driver did not answer {self.claim_service} within {timeout:g} s',
                self.owner,
            )
        if response.success:
            self._hold(True)
            self._confirmed = self.owner == self.me
            self._command = None
        self.owner = response.owner
        return ClaimResult(bool(response.success), str(response.message), str(response.owner))

    def release(self) -> None:
        """Vent and give the actuators back (the driver vents the segment again on release)."""
        if not self._holding:
            return
        self._publish(VENTED)
        self._hold(False)
        self._confirmed = False
        self._command = None
        self._send_release()

    async def release_confirmed(self, timeout: float = DEFAULT_CLAIM_TIMEOUT) -> bool:
        """
        Vent, give the actuators back and wait until the driver says so (True) or ``timeout``.

        For a node that hands the segment on (the learner at the end of a goal): whoever it tells
        next can claim at once, instead of racing the release to the driver.
        """
        if not self._holding:
            return True
        self._publish(VENTED)
        self._hold(False)
        self._confirmed = False
        self._command = None
        future = self._send_release()
        if future is None:
            return False
        response = await bounded(self._node, future, timeout)
        return isinstance(response, ClaimActuation.Response) and bool(response.success)

    def _send_release(self) -> Future | None:
        if not self._claim_client.service_is_ready():
            return None
        # Not awaited here: the lease lapses anyway when this node stops commanding.
        future: Future = self._claim_client.call_async(
            ClaimActuation.Request(claimant=self.me, claim=False))
        return future

    # --- commands -------------------------------------------------------------------------
    def command(self, pressures: Sequence[float]) -> Pressures:
        """
        Send ``pressures`` (Pa), bounded to [0, max_pressure] (NaN vents); return what was sent.

        Raises ActuationError when this node does not hold the segment: nothing is sent then.
        """
        if not self._holding:
            owner = self.owner or 'nobody'
            raise ActuationError(
                f'{self.me} does not hold the actuators of {self.segment.label} (owner: {owner});'
                ' claim them first'
            )
        bounded = clamp_pressures(pressures, self.max_pressure)
        if any(b != p for b, p in zip(bounded, pressures, strict=True)):
            self.commands_clamped += 1
        self._command = bounded
        self._publish(bounded)
        return bounded

    def vent(self) -> None:
        """Command 0 Pa on all four actuators now (and keep doing so until released)."""
        if self._holding:
            self.command(VENTED)

    def _publish(self, pressures: Pressures) -> None:
        self._publisher.publish(array_message(pressures, ACTUATOR_LABEL))
        # The driver applies it at once: it runs before the rest of the caller's period.
        yield_to_readers()
        self._sent_at = time.monotonic()
        self.commands_sent += 1

    def _hold(self, holding: bool) -> None:
        self._holding = holding
        if holding:
            self._feed_timer.reset()
        else:
            self._feed_timer.cancel()

    def _feed(self) -> None:
        """Keep the driver's watchdog fed with the last command while holding the segment."""
        if self._holding and self._command is not None:
            if time.monotonic() - self._sent_at >= self._feed_period:
                self._publish(self._command)

    # --- ownership as the driver publishes it -----------------------------------------------
    def _on_owner(self, msg: String) -> None:
        self.owner = msg.data
        if not self._holding:
            return
        if msg.data == self.me:
            self._confirmed = True
            return
        if not self._confirmed:
            return  # a sample from before our grant, overtaken by the service's answer
        # Whoever wrote the topic, its text reaches log lines: escaped and bounded.
        self._lose(f'the driver gave the actuators of {self.segment.label} to '
                   f'{printable(msg.data, 80)}' if msg.data
                   else f'the driver took back the actuators of {self.segment.label}')

    def _on_liveliness(self, info: QoSLivelinessChangedInfo) -> None:
        # A writer of actuation/owner (only the driver writes it) went away or lost its lease.
        if info.alive_count_change >= 0 and info.not_alive_count_change <= 0:
            return
        self.owner = ''
        if self._holding:
            self._lose(f'the driver that granted the actuators of {self.segment.label} is gone '
                       f'(no sign of life on {OWNER} for {OWNER_LEASE:g} s)')

    def _lose(self, reason: str) -> None:
        self._hold(False)
        self._confirmed = False
        self._command = None
        if self._on_lost is not None:
            self._on_lost(reason)

    def shutdown(self, wait: float = 0.5) -> None:
        """On the way out: vent, release, and give the vent a moment to be delivered."""
        if self._holding:
            self.release()
            self._publisher.wait_for_all_acked(Duration(seconds=wait))
