"""The twin's firmware logic (Bridge) on a fake plant, time passed in: no pty, no clock."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math

import numpy as np
import numpy.typing as npt
import pytest

from skin_driver import protocol
from skin_driver.device import Bridge, DEFAULT_MAX_PRESSURE, Firmware
from skin_driver.protocol import (
    ErrorCode,
    ErrorReport,
    Message,
    Ping,
    Pong,
    Readings,
    SetAndPoll,
    Status,
    VentAll,
)


@dataclass
class FakePlant:
    """Records what the twin does to it; counts and pressures are whatever a test sets."""

    segment_count: int = 1
    responsive: bool = True
    supply: float = 206843.0
    setpoints: list[list[float]] = field(default_factory=list)
    steps: list[float] = field(default_factory=list)
    vents: int = 0
    counts: list[list[float]] = field(default_factory=list)
    pressures: list[list[float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        n = self.segment_count
        self.setpoints = [[0.0] * 4 for _ in range(n)]
        self.counts = [[20000.0 + 100 * s + i for i in range(6)] for s in range(n)]
        self.pressures = [[0.0] * 4 for _ in range(n)]

    def set_setpoints(self, segment: int, pressures: Sequence[float]) -> None:
        if max(pressures) > self.supply:
            raise ValueError(f'pressures above the supply pressure ({self.supply:.0f} Pa)')
        self.setpoints[segment] = list(pressures)

    def step(self, duration: float) -> None:
        self.steps.append(duration)

    def sensor_counts(self, segment: int) -> npt.NDArray[np.float64]:
        return np.array(self.counts[segment])

    def measured_pressures(self, segment: int) -> npt.NDArray[np.float64]:
        return np.array(self.pressures[segment])

    def vent_all(self) -> None:
        self.vents += 1
        self.setpoints = [[0.0] * 4 for _ in range(self.segment_count)]


def exchange(bridge: Bridge, message: Message, now: float) -> list[Message]:
    decoder = protocol.FrameDecoder()
    replies = decoder.feed(bridge.receive(protocol.encode(message), now))
    assert decoder.counters.dropped == 0
    return replies


def test_ping_describes_the_firmware():
    bridge = Bridge(FakePlant(segment_count=2), Firmware(host_timeout=0.25), now=10.0)
    assert exchange(bridge, Ping(77), 10.0) == [Pong(77, 2, DEFAULT_MAX_PRESSURE, 250)]
    assert DEFAULT_MAX_PRESSURE == 172369  # 25 psi


def test_set_and_poll_writes_set_points_and_answers_with_the_sample():
    plant = FakePlant(segment_count=2)
    plant.counts[1][5] = 23456.4
    plant.pressures[0] = [99950.2, -76.0, 0.0, 1.0]
    bridge = Bridge(plant, Firmware(), now=0.0)
    (reply,) = exchange(bridge, SetAndPoll(5, ((100000, 0, 0, 0), (0, 1, 2, 3))), 1.25)
    assert plant.setpoints == [[100000.0, 0.0, 0.0, 0.0], [0.0, 1.0, 2.0, 3.0]]
    assert isinstance(reply, Readings)
    assert reply.seq == 5 and reply.status == Status.NONE
    assert reply.device_time_ms == 1250
    assert reply.segments[0].pressures == (99950, -76, 0, 1)
    assert reply.segments[1].counts == (20100, 20101, 20102, 20103, 20104, 23456)


def test_set_points_above_the_firmware_limit_are_clamped_and_flagged():
    plant = FakePlant()
    bridge = Bridge(plant, Firmware(max_pressure=50000), now=0.0)
    (reply,) = exchange(bridge, SetAndPoll(1, ((49999, 50000, 50001, 2**32 - 1),)), 0.0)
    assert plant.setpoints == [[49999.0, 50000.0, 50000.0, 50000.0]]
    assert isinstance(reply, Readings) and reply.status == Status.CLAMPED
    (reply,) = exchange(bridge, SetAndPoll(2, ((50000, 0, 0, 0),)), 0.0)
    assert isinstance(reply, Readings) and reply.status == Status.NONE
    assert bridge.counters.clamped == 1


def test_failed_boards_are_sentinels_and_counts_saturate():
    plant = FakePlant()
    plant.counts[0] = [math.nan, -3.0, 65534.4, 70000.0, math.inf, 20000.0]
    plant.pressures[0] = [math.nan, 0.0, 0.0, 0.0]
    bridge = Bridge(plant, Firmware(), now=0.0)
    (reply,) = exchange(bridge, SetAndPoll(1, ((0, 0, 0, 0),)), 0.0)
    assert isinstance(reply, Readings)
    failed = protocol.COUNT_FAILED
    assert reply.segments[0].counts == (failed, 0, 65534, 65534, failed, 20000)
    assert reply.status == Status.SENSOR_FAULT | Status.REGULATOR_FAULT


def test_wrong_segment_count_and_device_messages_are_errors():
    plant = FakePlant(segment_count=2)
    bridge = Bridge(plant, Firmware(), now=0.0)
    (reply,) = exchange(bridge, SetAndPoll(3, ((1, 1, 1, 1),)), 0.0)
    assert isinstance(reply, ErrorReport)
    assert (reply.seq, reply.code) == (3, ErrorCode.SEGMENT_COUNT)
    assert plant.setpoints == [[0.0] * 4, [0.0] * 4]
    (reply,) = exchange(bridge, Pong(4, 1, 1, 1), 0.0)
    assert isinstance(reply, ErrorReport) and reply.code == ErrorCode.UNEXPECTED_TYPE
    assert bridge.counters.errors_sent == 2


def test_a_set_point_the_regulator_refuses_vents_and_reports():
    plant = FakePlant(supply=100000.0)
    bridge = Bridge(plant, Firmware(), now=0.0)
    exchange(bridge, SetAndPoll(1, ((90000, 0, 0, 0),)), 0.0)
    (reply,) = exchange(bridge, SetAndPoll(2, ((150000, 0, 0, 0),)), 0.1)
    assert isinstance(reply, ErrorReport) and reply.code == ErrorCode.INTERNAL
    assert 'supply' in reply.text
    assert plant.vents == 1 and plant.setpoints == [[0.0] * 4]


def test_vent_all_vents_and_is_flagged():
    plant = FakePlant()
    bridge = Bridge(plant, Firmware(), now=0.0)
    exchange(bridge, SetAndPoll(1, ((120000, 120000, 0, 0),)), 0.0)
    (reply,) = exchange(bridge, VentAll(2), 0.1)
    assert plant.vents == 1 and plant.setpoints == [[0.0] * 4]
    assert isinstance(reply, Readings) and reply.seq == 2 and reply.status == Status.VENTED
    assert bridge.setpoints == [(0, 0, 0, 0)]


def test_watchdog_vents_after_host_silence_and_reports_it_once():
    plant = FakePlant()
    bridge = Bridge(plant, Firmware(host_timeout=0.5), now=0.0)
    exchange(bridge, SetAndPoll(1, ((100000, 0, 0, 0),)), 0.0)
    # PING does not feed the watchdog: only the command stream does.
    exchange(bridge, Ping(2), 0.3)
    assert bridge.next_wakeup(0.3) == pytest.approx(0.32)  # the 20 ms tick comes first
    assert bridge.next_wakeup(0.49) == pytest.approx(0.5)  # then the watchdog deadline
    bridge.tick(0.49)
    assert plant.vents == 0
    bridge.tick(0.5)
    assert plant.vents == 1 and plant.setpoints == [[0.0] * 4]
    bridge.tick(2.0)
    assert plant.vents == 1  # disarmed until the host commands again
    (reply,) = exchange(bridge, SetAndPoll(3, ((0, 0, 0, 0),)), 2.0)
    assert isinstance(reply, Readings) and reply.status == Status.WATCHDOG_VENTED
    (reply,) = exchange(bridge, SetAndPoll(4, ((0, 0, 0, 0),)), 2.01)
    assert isinstance(reply, Readings) and reply.status == Status.NONE
    assert bridge.counters.watchdog_vents == 1


def test_commands_keep_the_watchdog_quiet():
    plant = FakePlant()
    bridge = Bridge(plant, Firmware(host_timeout=0.1), now=0.0)
    for i in range(100):
        now = i * 0.05
        exchange(bridge, SetAndPoll(i, ((100000, 0, 0, 0),)), now)
        bridge.tick(now + 0.049)
    assert plant.vents == 0 and plant.setpoints == [[100000.0, 0.0, 0.0, 0.0]]


def test_plant_follows_wall_time_in_bounded_steps():
    plant = FakePlant()
    bridge = Bridge(plant, Firmware(max_step=0.05, max_catch_up=0.5), now=100.0)
    bridge.tick(100.12)
    assert plant.steps == pytest.approx([0.05, 0.05, 0.02])
    bridge.tick(100.12)  # no time passed: no step
    assert len(plant.steps) == 3
    plant.steps.clear()
    # After a stall of 10 s the plant makes up at most max_catch_up, then follows again.
    bridge.tick(110.12)
    assert sum(plant.steps) == pytest.approx(0.5) and max(plant.steps) <= 0.05 + 1e-12
    plant.steps.clear()
    bridge.tick(110.13)
    assert plant.steps == pytest.approx([0.01])


def test_an_unresponsive_plant_gets_no_answers_but_the_watchdog_still_runs():
    plant = FakePlant()
    bridge = Bridge(plant, Firmware(host_timeout=0.5), now=0.0)
    exchange(bridge, SetAndPoll(1, ((100000, 0, 0, 0),)), 0.0)
    plant.responsive = False
    assert bridge.receive(protocol.encode(Ping(2)), 0.1) == b''
    assert bridge.receive(protocol.encode(SetAndPoll(3, ((1, 1, 1, 1),))), 0.2) == b''
    assert plant.setpoints == [[100000.0, 0.0, 0.0, 0.0]]
    bridge.tick(0.6)
    assert plant.vents == 1
    assert bridge.counters.ignored == 2
    plant.responsive = True
    assert exchange(bridge, Ping(4), 0.7) == [Pong(4, 1, DEFAULT_MAX_PRESSURE, 500)]


def test_garbage_from_the_host_is_counted_and_skipped():
    plant = FakePlant()
    bridge = Bridge(plant, Firmware(), now=0.0)
    wire = bytearray(protocol.encode(SetAndPoll(1, ((5, 5, 5, 5),))))
    wire[4] ^= 0xFF
    reply = bridge.receive(b'\x13\x37' + bytes(wire) + protocol.encode(Ping(9)), 0.0)
    assert protocol.FrameDecoder().feed(reply) == [Pong(9, 1, DEFAULT_MAX_PRESSURE, 500)]
    assert bridge.decoder.counters.dropped == 1
    assert plant.setpoints == [[0.0] * 4]


@pytest.mark.parametrize(
    'kwargs',
    [
        {'max_pressure': 0},
        {'max_pressure': 2**32},
        {'host_timeout': 0.0},
        {'host_timeout': 70.0},
        {'max_step': 1.0, 'max_catch_up': 0.5},
    ],
)
def test_firmware_refuses_bad_constants(kwargs):
    with pytest.raises(ValueError):
        Firmware(**kwargs)
