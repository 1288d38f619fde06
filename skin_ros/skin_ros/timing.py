"""When work runs: a bounded wait, and a message's readers served before its publisher goes on."""

from __future__ import annotations

import os

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future

_sched_yield = getattr(os, 'sched_yield', None)


async def bounded(node: Node, future: Future, timeout: float) -> object:
    """
    Return ``future``'s result, awaited for at most ``timeout`` s of steady time, or None.

    On timeout the future is cancelled, so a late result is dropped, not delivered to nobody.
    """
    def expire() -> None:
        timer.cancel()
        future.cancel()

    timer = node.create_timer(timeout, expire, clock=Clock(clock_type=ClockType.STEADY_TIME))
    try:
        result: object = await future
        return result
    finally:
        node.destroy_timer(timer)


def yield_to_readers() -> None:
    """
    Give up the CPU for a moment, right after publishing a message another node waits on.

    On loopback the kernel wakes a message's readers on the core that sent it, and there they
    wait behind whatever the publisher does next, however idle the other core is (why:
    docs/decisions.md#yield-to-readers). A yield lets the readers run first; the publisher's own
    remaining work (records, diagnostics outputs) waits for them instead.
    """
    if _sched_yield is not None:
        _sched_yield()
