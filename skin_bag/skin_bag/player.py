"""
The play node: publishes a bag's messages with their recorded timing and QoS.

Messages go out serialized as they were recorded, in log time order, each at its recorded offset
from the first divided by ``rate``, on publishers with the recorded offered QoS (transient local
stays latched for late joiners). ``clock`` publishes /clock at ``clock_rate`` from the bag's
timeline, so nodes on ``use_sim_time`` follow the bag (a /clock recorded in the bag is then not
played: two clocks would fight). Topics can be chosen (``topics``, ``exclude``), renamed
(``remap``, ``from:=to``), started ``start_offset`` s into the bag and played in a ``loop``.
Types not installed here are skipped with a warning naming them. When the bag has been played
the player waits for every reliable subscriber to acknowledge what it was sent, logs its timing
error (actual minus scheduled publish time) and exits 0.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
import threading
import time
from typing import Any

from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock as ClockMsg

from skin_bag.bag_qos import play_profile
from skin_bag.reader import Bag, BagError, BagMessage, open_bag
from skin_model.scheduling import NS_PER_S
from skin_ros.declarations.player_parameters import PlayerParameters
from skin_ros.definitions import DefinitionError, message_class
from skin_ros.names import CLOCK
from skin_ros.parameter_spec import compile_pattern
from skin_ros.params import ParameterTable
from skin_ros.qos import CLOCK_QOS
from skin_ros.runner import run, SkinNode
from skin_ros.signals import STOP


@dataclass
class _Played:
    source: str  # the topic in the bag
    target: str  # the topic it is published on
    publisher: Publisher


@dataclass(frozen=True)
class PlayPlan:
    """What to play of a bag: which topics under which names, from when."""

    topics: dict[str, str]  # bag topic -> published topic
    skipped: dict[str, str]  # bag topic -> why it is not played
    start: int  # ns, log time of the first message played


def plan(bag: Bag, params: PlayerParameters) -> PlayPlan:
    """Choose what to play; ValueError names a topic or remap that the bag does not have."""
    for name in params.named_topics:
        if name not in bag.topics:
            known = ', '.join(sorted(bag.topics)) or 'none'
            raise ValueError(f'topics: {name!r} is not in {bag.path} (its topics: {known})')
    remaps = params.remaps
    for source in remaps:
        if source not in bag.topics:
            raise ValueError(f'remap: {source!r} is not in {bag.path}')
    exclude = compile_pattern('exclude', params.exclude)
    chosen = set(params.named_topics) or set(bag.topics)
    topics: dict[str, str] = {}
    skipped: dict[str, str] = {}
    for name in sorted(chosen):
        if exclude is not None and exclude.search(name):
            continue
        if params.clock and name == CLOCK:
            skipped[name] = "the bag's own /clock is not played with clock:=true"
            continue
        try:
            message_class(bag.topics[name].msgtype)
        except DefinitionError as error:
            skipped[name] = str(error)
            continue
        topics[name] = remaps.get(name, name)
    start = bag.start + round(params.start_offset * NS_PER_S)
    if params.start_offset and start > bag.end:
        raise ValueError(f'start_offset: {params.start_offset:g} s is past the end of '
                         f'{bag.path} ({bag.duration / NS_PER_S:.3f} s long)')
    return PlayPlan(topics, skipped, start)


class TimingErrors:
    """Actual minus scheduled publish times (ns), for the log and the benchmark."""

    def __init__(self) -> None:
        self.errors: list[int] = []

    def add(self, error: int) -> None:
        self.errors.append(error)

    def percentile(self, q: float) -> float:
        if not self.errors:
            return 0.0
        ordered = sorted(self.errors)
        return float(ordered[min(len(ordered) - 1, int(q * len(ordered)))])

    def summary(self) -> str:
        return (f'{len(self.errors)} messages, timing error p50 '
                f'{self.percentile(0.5) / 1e3:.0f} us, p99 {self.percentile(0.99) / 1e3:.0f} us, '
                f'max {self.percentile(1.0) / 1e3:.0f} us')


class Player(SkinNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('player', **kwargs)
        self.settings = ParameterTable(self, PlayerParameters)
        params = self.settings.values
        try:
            self.bag = open_bag(params.bag)
        except BagError as error:
            raise ValueError(f'bag: {error}') from None
        self.plan = plan(self.bag, params)
        for name, why in self.plan.skipped.items():
            self.get_logger().warning(f'not playing {name}: {why}')
        if not self.plan.topics:
            raise ValueError(f'topics: nothing to play in {self.bag.path}')
        self.played: dict[str, _Played] = {}
        for source, target in self.plan.topics.items():
            info = self.bag.topics[source]
            publisher = self.create_publisher(message_class(info.msgtype), target,
                                              play_profile(info.profiles))
            self.played[source] = _Played(source, target, publisher)
        self.clock_pub = (self.create_publisher(ClockMsg, CLOCK, CLOCK_QOS)
                          if params.clock else None)
        self.timing = TimingErrors()
        self.published = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play_thread, name='play', daemon=True)
        self._thread.start()
        self.get_logger().info(
            f'playing {self.bag.path} ({len(self.played)} topics, '
            f'{self.bag.duration / NS_PER_S:.2f} s) at rate {params.rate:g}'
            + (', looping' if params.loop else '') + (', publishing /clock' if params.clock
                                                      else ''))

    # --- the play loop (its own thread: the executor keeps serving discovery) -------------------
    def _play_thread(self) -> None:
        try:
            self._play()
        except BagError as error:
            self.fail(str(error))
        except BaseException as error:  # the thread must never end unseen (SystemExit too)
            self.fail(f'player thread ended: {type(error).__name__}: {error}')

    def _wait_for_subscribers(self) -> None:
        params = self.settings.values
        deadline = time.monotonic() + params.wait_timeout
        while not self._stop.is_set():
            waiting = [p.target for p in self.played.values()
                       if p.publisher.get_subscription_count() == 0]
            if self.clock_pub is not None and self.clock_pub.get_subscription_count() == 0:
                waiting.append(CLOCK)
            if not waiting:
                return
            if time.monotonic() >= deadline:
                self.get_logger().warning(f'playing without subscribers on {", ".join(waiting)}')
                return
            self._stop.wait(0.02)  # discovery has no event to wait on here

    def _play(self) -> None:
        params = self.settings.values
        if params.wait_for_subscribers:
            self._wait_for_subscribers()
        if params.delay:
            self._stop.wait(params.delay)
        while not self._stop.is_set():
            self._play_once(params)
            if not params.loop:
                break
        for played in self.played.values():
            played.publisher.wait_for_all_acked()
        self.get_logger().info(f'played {self.published} messages: {self.timing.summary()}')
        STOP.set()  # the bag is played: end the run as a stop request does

    def _messages(self) -> Iterator[BagMessage]:
        return self.bag.messages(self.played, start=self.plan.start)

    def _play_once(self, params: PlayerParameters) -> None:
        rate = params.rate
        clock_period = round(NS_PER_S / params.clock_rate)
        begin = time.monotonic_ns()
        origin = self.plan.start
        next_clock = begin
        for message in self._messages():
            scheduled = begin + round((message.log_time - origin) / rate)
            while True:
                if self._stop.is_set():
                    return
                now = time.monotonic_ns()
                if self.clock_pub is not None and next_clock <= min(now, scheduled):
                    bag_time = origin + round((next_clock - begin) * rate)
                    self._publish_clock(bag_time)
                    next_clock += clock_period
                    continue
                wake = scheduled if self.clock_pub is None else min(scheduled, next_clock)
                if now >= wake:
                    break
                time.sleep((wake - now) / NS_PER_S)
            self.played[message.topic].publisher.publish(message.data)
            self.timing.add(time.monotonic_ns() - scheduled)
            self.published += 1

    def _publish_clock(self, bag_time: int) -> None:
        assert self.clock_pub is not None
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(bag_time, NS_PER_S)
        self.clock_pub.publish(msg)

    def shutdown(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)


def main() -> None:
    run(Player, 'player')


if __name__ == '__main__':
    main()
