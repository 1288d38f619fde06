"""Service calls that survive a lost response: an idempotent request resent until answered."""

from __future__ import annotations

from typing import Any

from rclpy.client import Client
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future

#: s between copies of an unanswered request: longer than any of our servers takes to answer a
#: request it received (a controller's enable awaits the driver's claim, at most 2 s).
RESEND_AFTER = 3.0


class ResentCall:
    """
    One idempotent request, sent again every ``resend_after`` s until a copy is answered.

    Fast DDS drops a response when the server has not yet matched the client's response reader,
    after a 100 ms wait ("failed to send response (timeout): client will not receive response"),
    and the client then waits forever. The client cannot see that match: ``service_is_ready``
    says only that the client has matched the server's endpoints, and discovery's two halves
    (each side learning the other's readers and writers) arrive separately, seconds apart on a
    loaded machine or a lossy link (why: docs/decisions.md#lost-service-responses). A copy sent
    later is answered once the match is made. Only for requests whose repetition changes
    nothing (enable, disable, a claim by the same claimant, estop): the first answer is kept,
    the copies still in flight are forgotten.

    ``future`` completes with that answer; it has no executor, so it completes in the client's
    callback (a coroutine awaiting it resumes on the executor's next pass). ``close`` stops the
    copies (done by itself on the answer); call it when giving up.
    """

    def __init__(self, node: Node, client: Client, request: Any,
                 resend_after: float = RESEND_AFTER) -> None:
        if not resend_after > 0.0:
            raise ValueError(f'resend_after: must be > 0 s, got {resend_after!r}')
        self._node = node
        self._client = client
        self._request = request
        self._copies: list[Future] = []
        self.future = Future()
        #: How many copies went out.
        self.sent = 0
        self._send()
        # Steady time: on sim time a stalled plant clock would stop the copies.
        self._timer: Any = node.create_timer(
            resend_after, self._send, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def done(self) -> bool:
        return bool(self.future.done())

    def result(self) -> Any:
        return self.future.result()

    def _send(self) -> None:
        if self.future.done():
            self.close()
            return
        copy = self._client.call_async(self._request)
        self._copies.append(copy)
        self.sent += 1
        copy.add_done_callback(self._answered)

    def _answered(self, copy: Future) -> None:
        if self.future.done() or copy.cancelled():
            return
        self.future.set_result(copy.result())
        self.close()

    def close(self) -> None:
        """Send no more copies; forget those unanswered (their late answers are dropped)."""
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None
        for copy in self._copies:
            if not copy.done():
                self._client.remove_pending_request(copy)
                copy.cancel()
        self._copies.clear()
