"""Streams a node keeps while idle without being woken by each sample: taken when it needs them."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from rclpy.callback_groups import CallbackGroup
from rclpy.subscription import Subscription


class Gate(CallbackGroup):
    """
    A callback group whose entities the executor leaves out of its wait set while it is closed.

    A 100 Hz subscription in it costs an idle node nothing while closed (each wake-up of an rclpy
    executor costs more than the callback it runs): DDS keeps the newest samples, as deep as the
    subscription's QoS, and ``take_queued`` hands them over when the node needs them (for its
    readiness, or as a goal starts). Open, it is a plain group: every sample wakes the node.
    """

    def __init__(self, is_open: bool = False) -> None:
        super().__init__()
        self.is_open = is_open

    def can_execute(self, entity: Any) -> bool:
        return self.is_open

    def beginning_execution(self, entity: Any) -> bool:
        return self.is_open

    def ending_execution(self, entity: Any) -> None:
        pass


def take_queued(subscription: Subscription) -> Iterator[tuple[Any, dict[str, int]]]:
    """Yield (message, info) for every sample queued on ``subscription``, oldest first."""
    while True:
        # What the executor would hand the callback later, taken now: the same rclpy call.
        with subscription.handle:
            taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        if taken is None:
            return
        yield taken[0], taken[1]
