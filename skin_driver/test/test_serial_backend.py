"""SerialBackend through real ptys: to the device twin (a process) and to in-process devices."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
import inspect
import math
import os
from pathlib import Path
import re
import select
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import numpy.typing as npt
import pytest
from test_protocol import error_frame

from skin_driver import protocol
from skin_driver.backend import Condition, DeviceError, DeviceLimits
from skin_driver.device import Bridge, Firmware, Plant, PseudoTerminal, serve
from skin_driver.i2c_backend import adc_to_pa, SENSOR_SPAN
from skin_driver.protocol import (
    ErrorCode,
    ErrorReport,
    Message,
    Ping,
    Pong,
    Readings,
    SegmentSample,
    SetAndPoll,
    Status,
)
from skin_driver.serial_backend import SerialBackend
from skin_testing.devices import PtyDevice
from skin_testing.firmware import DeviceProcess, FIRMWARE_BUILD, firmware_missing, MODULES, SOURCES
from skin_testing.workspace import REPO

# --------------------------------------------------------------------------------------------
# Harness



@contextmanager
def running_bridge(plant: Plant, firmware: Firmware | None = None) -> Iterator[tuple[str, Bridge]]:
    """Serve a Bridge on a fresh pty in a thread; yield the slave path and the bridge."""
    pty = PseudoTerminal()
    stop_read, stop_write = os.pipe()
    bridge = Bridge(plant, firmware or Firmware(), time.monotonic())
    thread = threading.Thread(target=serve, args=(bridge, pty, stop_read), daemon=True)
    thread.start()
    try:
        yield pty.path, bridge
    finally:
        os.write(stop_write, b'\x00')
        thread.join(10.0)
        pty.close()
        os.close(stop_read)
        os.close(stop_write)
        assert not thread.is_alive()


class ScriptedDevice(PtyDevice):
    """A device whose every answer a test writes: ``handler(message) -> wire bytes``."""

    def __init__(self, handler: Callable[[Message], bytes]) -> None:
        super().__init__(self._answer)
        self.handler = handler
        self.received: list[Message] = []
        self._arrived = threading.Condition()
        self._thread = threading.Thread(target=self.serve, daemon=True)
        self._thread.start()

    def _answer(self, message: Message) -> bytes:
        with self._arrived:
            self.received.append(message)
            self._arrived.notify_all()
        return self.handler(message)

    def wait_for(self, predicate: Callable[[list[Message]], bool], timeout: float) -> bool:
        """Wait until ``predicate(received)`` holds; False if it does not within ``timeout``."""
        with self._arrived:
            return self._arrived.wait_for(lambda: predicate(self.received), timeout)

    def close(self) -> None:
        self.stop()
        self._thread.join(10.0)
        super().close()


class FakePlant:
    """A plant whose counts and pressures a test sets; remembers the set points it got."""

    def __init__(self, segment_count: int = 1) -> None:
        self.segment_count = segment_count
        self.responsive = True
        self.setpoints = [[0.0] * 4 for _ in range(segment_count)]
        self.counts = [[21000.0 + i for i in range(6)] for _ in range(segment_count)]
        self.pressures = [[0.0] * 4 for _ in range(segment_count)]

    def set_setpoints(self, segment: int, pressures: Sequence[float]) -> None:
        self.setpoints[segment] = list(pressures)

    def step(self, duration: float) -> None:
        pass  # nothing moves unless a test says so

    def sensor_counts(self, segment: int) -> npt.NDArray[np.float64]:
        return np.array(self.counts[segment])

    def measured_pressures(self, segment: int) -> npt.NDArray[np.float64]:
        return np.array(self.pressures[segment])

    def vent_all(self) -> None:
        self.setpoints = [[0.0] * 4 for _ in range(self.segment_count)]


@pytest.fixture(params=['twin', 'firmware'])
def twins(request, tmp_path: Path) -> Iterator[Callable[..., DeviceProcess]]:
    """
    Start devices on ``tmp_path / 'bridge'`` (the stable link a host opens); kill leftovers.

    Every test through a device process runs twice: against the Python twin and against the
    bridge firmware in simavr on the same plant (skin_firmware, issue 24).
    """
    kind = request.param
    if kind == 'firmware' and (reason := firmware_missing()):
        pytest.skip(reason)
    started: list[DeviceProcess] = []

    def start(*args: str) -> DeviceProcess:
        device = DeviceProcess(kind, tmp_path, tmp_path / 'bridge', *args)
        started.append(device)
        return device

    yield start
    for device in started:
        device.close()


def watchdog_silence(device: DeviceProcess) -> float:
    """How long the host had been silent when the device's watchdog vented, s (its log)."""
    if device.kind == 'twin':
        line = device.wait_for_log('host silent', timeout=5.0)
        return float(line.split('host silent for ')[1].split(' s')[0])
    # The firmware cannot log: its bus does, timing the vent from the last set point it wrote.
    line = device.wait_for_log('vented', timeout=5.0)
    return float(line.split('vented ')[1].split(' s')[0])


@pytest.fixture
def backends() -> Iterator[Callable[..., SerialBackend]]:
    made: list[SerialBackend] = []

    def make(port: str | Path, segment_count: int = 1, **kwargs: float) -> SerialBackend:
        backend = SerialBackend(str(port), segment_count, **kwargs)
        made.append(backend)
        return backend

    yield make
    for backend in made:
        backend.close()


def run_until(
    backend: SerialBackend,
    setpoints: Sequence[tuple[float, float, float, float]],
    done: Callable[[tuple[float, ...]], bool],
    timeout: float,
) -> tuple[float, ...]:
    """Cycle back to back until ``done(pressures of segment 0)`` or ``timeout`` s; return them."""
    deadline = time.monotonic() + timeout
    while True:
        pressures = backend.cycle(setpoints, 0.01).segments[0].pressures
        if done(pressures) or time.monotonic() > deadline:
            return pressures


# --------------------------------------------------------------------------------------------
# Through the twin process (the real skin_sim plant)

VENTED = (0.0, 0.0, 0.0, 0.0)
P1 = (100000.0, 0.0, 0.0, 0.0)


def test_twin_readings_have_plausible_values_and_units(twins, backends):
    twin = twins()
    assert os.readlink(twin.link) == twin.path and twin.path.startswith('/dev/pts/')
    backend = backends(twin.link)
    # Before a PONG: the regulators' 0-30 psi span, no watchdog known; then the firmware's own.
    assert backend.limits() == DeviceLimits(max_pressure=SENSOR_SPAN, watchdog_timeout=None)
    backend.open()
    assert backend.device == Pong(backend.device.seq, 1, 172369, 500)
    assert backend.limits() == DeviceLimits(max_pressure=172369.0, watchdog_timeout=0.5)
    reading = backend.cycle([VENTED], 0.01)
    assert reading.stamp == pytest.approx(time.monotonic(), abs=1.0)
    assert reading.conditions == frozenset()
    (segment,) = reading.segments
    assert segment.applied == VENTED
    assert segment.true_curvature is None  # a serial device cannot know it
    # Instruction cycles of the default skin at rest (2018 Table I offsets and the pre-strain).
    assert len(segment.counts) == 6
    assert all(20000.0 < c < 30000.0 and c == int(c) for c in segment.counts)
    # Gauge pressures in Pa: vented regulators read within a 10-bit step or two of 0.
    assert all(abs(p) < 1000.0 for p in segment.pressures)
    # Set points reach the plant: 100 kPa on actuator 1 is measured as about 100 kPa there.
    pressures = run_until(backend, [P1], lambda p: abs(p[0] - 1e5) < 15e3, timeout=5.0)
    assert abs(pressures[0] - 1e5) < 15e3
    assert all(abs(p) < 1000.0 for p in pressures[1:])
    counters = backend.counters()
    assert counters['frames_ok'] > 2 and counters['dropped'] == 0 and counters['timeouts'] == 0


def test_twin_watchdog_vents_when_the_host_falls_silent(twins, backends):
    twin = twins('--host-timeout', '0.3')
    backend = backends(twin.link)
    backend.open()
    run_until(backend, [P1], lambda p: p[0] > 85e3, timeout=5.0)
    # Negative control: a host that keeps commanding for longer than the timeout is not vented.
    run_until(backend, [P1], lambda p: False, timeout=0.6)
    assert backend.counters()['device_watchdog_vents'] == 0
    # The host's silence is the stimulus under test (not a wait standing in for an event):
    # 0.3 s until the watchdog, then seven vent time constants of the simulated regulators.
    time.sleep(1.0)
    # The same 100 kPa command as before: what comes back was sampled before it took effect.
    reading = backend.cycle([P1], 0.01)
    (segment,) = reading.segments
    assert segment.pressures[0] < 5000.0
    assert backend.counters()['device_watchdog_vents'] == 1
    assert reading.conditions == {Condition.WATCHDOG_VENTED}
    assert backend.cycle([P1], 0.01).conditions == frozenset()  # reported once
    silent = watchdog_silence(twin)
    # The firmware's clock ticks in whole ms and its bus peer stamps in 0.5 ms steps: a vent on
    # time can read 1.5 ms short (as test_a_host_that_disappears_is_vented_by_the_bridge_alone).
    assert 0.3 - 0.0015 <= silent < 0.5
    # Commanded again, the actuator fills again.
    run_until(backend, [P1], lambda p: p[0] > 85e3, timeout=5.0)


def test_twin_clamps_set_points_to_its_own_limit(twins, backends):
    twin = twins('--max-pressure', '50000')
    backend = backends(twin.link)
    backend.open()
    assert backend.device is not None and backend.device.max_pressure == 50000
    assert backend.limits().max_pressure == 50000.0
    # Let it settle well past the fill time, then the regulator holds the firmware limit.
    run_until(backend, [P1], lambda p: False, timeout=1.0)
    pressures = run_until(backend, [P1], lambda p: False, timeout=0.2)
    assert 35e3 < pressures[0] < 65e3
    assert backend.counters()['device_clamped'] > 10
    reading = backend.cycle([P1], 0.01)
    assert reading.conditions == {Condition.CLAMPED}
    assert reading.segments[0].applied == (50000.0, 0.0, 0.0, 0.0)


def test_killed_twin_raises_device_error_and_a_replugged_one_works(twins, backends):
    first = twins()
    # Long reply timeouts, so that a port error cannot pass for the missed-reply path.
    backend = backends(first.link, reply_timeout=1.0, max_missed=3)
    backend.open()
    backend.cycle([P1], 0.01)
    first.kill()
    started = time.monotonic()
    with pytest.raises(DeviceError, match='read failed|write failed'):
        backend.cycle([P1], 0.01)
    # The vanished port is noticed at once, not after the missed-reply timeouts.
    assert time.monotonic() - started < 0.5
    assert backend.counters()['timeouts'] == 0
    backend.vent()  # best effort on a dead port: must not raise
    backend.close()
    # A killed twin leaves its link dangling: nothing to open until a device comes back.
    with pytest.raises(DeviceError, match='cannot open'):
        backend.open()
    second = twins()
    # (the kernel may hand the new pty the old number: the link is what stays stable)
    assert os.readlink(second.link) == second.path
    backend.open()
    reading = backend.cycle([VENTED], 0.01)
    assert len(reading.segments[0].counts) == 6
    assert backend.counters()['reconnects'] == 1


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT], ids=['SIGTERM', 'SIGINT'])
def test_twin_stops_cleanly_on_a_signal(twins, backends, signum):
    twin = twins()
    backend = backends(twin.link)
    backend.open()
    run_until(backend, [P1], lambda p: p[0] > 50e3, timeout=5.0)
    assert twin.stop(signum) == 0
    stderr = twin.stderr()
    assert 'Traceback' not in stderr and 'stopped after' in stderr
    assert not twin.link.exists() and not twin.link.is_symlink()
    with pytest.raises(DeviceError):
        backend.cycle([P1], 0.01)


@pytest.mark.parametrize('kind', ['twin', 'firmware'])
def test_twin_refuses_bad_arguments(tmp_path, kind):
    if kind == 'firmware' and (reason := firmware_missing()):
        pytest.skip(reason)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(map(str, SOURCES)))
    command = [sys.executable, '-m', MODULES[kind]]
    if kind == 'firmware':
        command += ['--firmware-dir', str(FIRMWARE_BUILD)]
    missing = subprocess.run(
        [*command, '--config', str(tmp_path / 'nope.yaml')], env=env, capture_output=True
    )
    assert missing.returncode == 2 and b'nope.yaml' in missing.stderr
    assert b'Traceback' not in missing.stderr
    limit = subprocess.run([*command, '--max-pressure', '0'], env=env, capture_output=True)
    assert limit.returncode == 2 and b'max_pressure' in limit.stderr
    regular = tmp_path / 'a_file'
    regular.write_text('not a link')
    taken = subprocess.run([*command, '--link', str(regular)], env=env, capture_output=True)
    assert taken.returncode == 1 and regular.read_text() == 'not a link'


def test_open_refuses_a_device_serving_other_segments(twins, backends):
    twin = twins()
    with pytest.raises(DeviceError, match='serves 1 segments, the experiment has 2'):
        backends(twin.link, 2).open()
    # The refused open released the port (it is opened exclusively).
    backend = backends(twin.link, 1)
    backend.open()
    backend.cycle([VENTED], 0.01)


# --------------------------------------------------------------------------------------------
# In-process devices: the twin's Bridge on a fake plant, and scripted devices


def test_open_fails_without_a_device(tmp_path, backends):
    with pytest.raises(DeviceError, match='cannot open'):
        backends(tmp_path / 'no_such_port').open()
    silent = PseudoTerminal()  # a port on which nothing answers
    try:
        backend = backends(silent.path, open_timeout=0.2, reply_timeout=0.05)
        started = time.monotonic()
        with pytest.raises(DeviceError, match='no PONG'):
            backend.open()
        assert 0.2 <= time.monotonic() - started < 1.0
    finally:
        silent.close()
    with pytest.raises(DeviceError, match='not open'):
        backend.cycle([VENTED], 0.01)


def test_missed_replies_raise_after_the_configured_count(backends):
    plant = FakePlant()
    with running_bridge(plant) as (path, _):
        backend = backends(path, reply_timeout=0.05, max_missed=4)
        backend.open()
        backend.cycle([P1], 0.01)
        plant.responsive = False  # the firmware hangs (skin_sim's DeviceSilent fault)
        started = time.monotonic()
        with pytest.raises(DeviceError, match='no READINGS for 4 requests'):
            backend.cycle([P1], 0.01)
        assert 0.2 <= time.monotonic() - started < 1.0
        assert backend.counters()['timeouts'] == 4
        plant.responsive = True
        backend.close()
        backend.open()
        backend.cycle([VENTED], 0.01)
        assert backend.counters()['reconnects'] == 1


def test_sentinels_become_nan_and_values_keep_their_units(backends):
    plant = FakePlant(segment_count=2)
    plant.counts[1][3] = math.nan  # a board that did not answer
    plant.pressures[0] = [99950.0, -76.0, 0.0, 172369.0]
    with running_bridge(plant) as (path, bridge):
        backend = backends(path, 2)
        backend.open()
        reading = backend.cycle([P1, (1.0, 2.0, 3.0, 172368.9)], 0.01)
        assert plant.setpoints == [[100000.0, 0.0, 0.0, 0.0], [1.0, 2.0, 3.0, 172368.0]]
        assert bridge.setpoints == [(100000, 0, 0, 0), (1, 2, 3, 172368)]
    first, second = reading.segments
    assert first.counts == (21000.0, 21001.0, 21002.0, 21003.0, 21004.0, 21005.0)
    assert first.pressures == (99950.0, -76.0, 0.0, 172369.0)
    assert math.isnan(second.counts[3])
    assert [c for i, c in enumerate(second.counts) if i != 3] == [
        21000.0,
        21001,
        21002,
        21004,
        21005,
    ]
    assert all(isinstance(v, float) for v in (*first.counts, *first.pressures))


@pytest.mark.parametrize(
    'setpoints',
    [
        [(math.nan, 0.0, 0.0, 0.0)],
        [(0.0, math.inf, 0.0, 0.0)],
        [(0.0, 0.0, -math.inf, 0.0)],
        [(0.0, 0.0, 0.0, -0.001)],
        [(0.0, 0.0, 0.0, 172369.0)],  # above this backend's 25 psi = 172368.925 Pa
        [(0.0, 0.0, 0.0, 1e12)],
        [(0.0, 0.0, 0.0)],
        [(0.0, 0.0, 0.0, 0.0, 0.0)],
        [],
        [(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)],
        [(True, 0.0, 0.0, 0.0)],
        [('1', 0.0, 0.0, 0.0)],
    ],
)
def test_backend_refuses_set_points_outside_the_bounds(setpoints):
    # Checked before any I/O: the refusal does not depend on a device being there.
    backend = SerialBackend('/nonexistent', 1)
    with pytest.raises(ValueError):
        backend.cycle(setpoints, 0.01)


def test_bounds_are_inclusive_and_numpy_values_are_fine(backends):
    plant = FakePlant()
    with running_bridge(plant) as (path, _):
        backend = backends(path, max_pressure=150000.0)
        backend.open()
        backend.cycle([(0.0, 150000.0, np.float64(1234.9), 7)], 0.01)
        assert plant.setpoints == [[0.0, 150000.0, 1234.0, 7.0]]


def readings(seq: int, base: int) -> Readings:
    counts = tuple(base + i for i in range(6))
    return Readings(seq, 0, Status.NONE, (SegmentSample(counts, (0, 0, 0, 0)),))


@contextmanager
def scripted(
    handler: Callable[[Message], bytes], max_pressure: int = 172369, host_timeout_ms: int = 500
) -> Iterator[ScriptedDevice]:
    """A scripted device that answers PING with a PONG of these limits, the rest by ``handler``."""

    def answer(message: Message) -> bytes:
        if isinstance(message, Ping):
            return protocol.encode(Pong(message.seq, 1, max_pressure, host_timeout_ms))
        return handler(message)

    device = ScriptedDevice(answer)
    try:
        yield device
    finally:
        device.close()


def test_corrupt_and_stale_replies_are_counted_and_skipped(backends):
    def reply(message: Message) -> bytes:
        assert isinstance(message, SetAndPoll)
        # Noise on the line: one bit of the first count flipped (a CRC error, not bad COBS).
        payload = bytearray(protocol.encode_payload(readings(message.seq, 1000)))
        payload[10] ^= 0x10
        corrupt = protocol.cobs_encode(payload) + b'\x00'
        stale = protocol.encode(readings((message.seq - 1) & 0xFFFF, 2000))
        return corrupt + stale + protocol.encode(readings(message.seq, 3000))

    with scripted(reply) as device:
        backend = backends(device.path)
        backend.open()
        reading = backend.cycle([VENTED], 0.01)
    assert reading.segments[0].counts[0] == 3000.0
    counters = backend.counters()
    assert counters['crc_errors'] == 1 and counters['stale_replies'] == 1
    assert counters['dropped'] == 1 and counters['timeouts'] == 0


def test_a_late_reply_to_a_repeated_request_is_accepted(backends):
    requests: list[int] = []

    def reply(message: Message) -> bytes:
        assert isinstance(message, SetAndPoll)
        requests.append(message.seq)
        if len(requests) == 1:
            return b''  # first request unanswered: the backend repeats it
        # ...and the answer to the first one arrives now, late: its data is just as valid.
        return protocol.encode(readings(requests[0], 4000))

    with scripted(reply) as device:
        # Long enough that a loaded machine's pty latency cannot make the repeat time out too.
        backend = backends(device.path, reply_timeout=0.5)
        backend.open()
        reading = backend.cycle([VENTED], 0.01)
        # The repeat starts with an extra delimiter, ending any half frame the device may hold:
        # the first request's own delimiter, then that one.
        repeat = protocol.encode(SetAndPoll(requests[1], ((0,) * 4,)))
        assert b'\x00\x00' + repeat in device.raw
        assert (
            b'\x00\x00' + protocol.encode(SetAndPoll(requests[0], ((0,) * 4,))) not in device.raw
        )
    assert reading.segments[0].counts[0] == 4000.0
    assert len(requests) == 2 and backend.counters()['timeouts'] == 1


def test_an_error_report_is_a_device_error(backends):
    def reply(message: Message) -> bytes:
        return protocol.encode(ErrorReport(message.seq, ErrorCode.BUS_FAULT, 'I2C bus stuck low'))

    with scripted(reply) as device:
        backend = backends(device.path)
        backend.open()
        with pytest.raises(DeviceError, match='BUS_FAULT: I2C bus stuck low'):
            backend.cycle([VENTED], 0.01)
    assert backend.counters()['device_errors'] == 1


def test_vent_sends_vent_all_without_waiting(backends):
    with scripted(lambda m: b'') as device:
        backend = backends(device.path)
        backend.vent()  # not open: nothing to do, no error
        backend.open()
        started = time.monotonic()
        backend.vent()
        assert time.monotonic() - started < backend.reply_timeout
        assert device.wait_for(lambda r: any(isinstance(m, protocol.VentAll) for m in r), 5.0)


# --------------------------------------------------------------------------------------------
# What the backend tells the driver besides the readings: applied, conditions, limits


def test_applied_is_what_the_device_was_sent_in_whole_pa(backends):
    plant = FakePlant(segment_count=2)
    with running_bridge(plant) as (path, bridge):
        backend = backends(path, 2)
        backend.open()
        reading = backend.cycle([(1234.9, 0.5, 99999.999, 7), (0.0, 1.0, 2.5, 172368.9)], 0.01)
        assert bridge.setpoints == [(1234, 0, 99999, 7), (0, 1, 2, 172368)]
    first, second = reading.segments
    assert first.applied == (1234.0, 0.0, 99999.0, 7.0)
    assert second.applied == (0.0, 1.0, 2.0, 172368.0)
    assert all(isinstance(v, float) for v in (*first.applied, *second.applied))
    assert reading.conditions == frozenset()


def test_a_clamped_set_point_is_applied_at_the_device_limit(backends):
    plant = FakePlant()
    with running_bridge(plant, Firmware(max_pressure=50000)) as (path, bridge):
        backend = backends(path)
        backend.open()
        reading = backend.cycle([(100000.0, 20000.0, 50000.0, 0.0)], 0.01)
        assert bridge.setpoints == [(50000, 20000, 50000, 0)]
        assert reading.segments[0].applied == (50000.0, 20000.0, 50000.0, 0.0)
        assert reading.conditions == {Condition.CLAMPED}
        reading = backend.cycle([(40000.0, 0.0, 0.0, 0.0)], 0.01)
        assert reading.segments[0].applied == (40000.0, 0.0, 0.0, 0.0)
        assert reading.conditions == frozenset()
    assert backend.counters()['device_clamped'] == 1


@pytest.mark.parametrize(
    ('pong_limit', 'host_timeout_ms', 'limits'),
    [
        (172369, 500, DeviceLimits(172369.0, 0.5)),
        (50000, 250, DeviceLimits(50000.0, 0.25)),
        # A firmware limit above what the regulators' sensors span does not raise the limit.
        (300000, 65535, DeviceLimits(SENSOR_SPAN, 65.535)),
        (0xFFFFFFFF, 20, DeviceLimits(SENSOR_SPAN, 0.02)),
    ],
)
def test_limits_are_the_sensor_span_lowered_to_the_pong(
    backends, pong_limit, host_timeout_ms, limits
):
    with scripted(lambda m: b'', pong_limit, host_timeout_ms) as device:
        backend = backends(device.path)
        assert backend.limits() == DeviceLimits(SENSOR_SPAN, None)
        backend.open()
        assert backend.limits() == limits
        backend.close()
        # Closed, the device may be swapped for another: only the static limit is known.
        assert backend.limits() == DeviceLimits(SENSOR_SPAN, None)


def test_a_device_that_can_actuate_nothing_is_refused(backends):
    with scripted(lambda m: b'', max_pressure=0) as device:
        backend = backends(device.path)
        with pytest.raises(DeviceError, match='set-point limit of 0 Pa'):
            backend.open()
        assert backend.limits() == DeviceLimits(SENSOR_SPAN, None)
        with pytest.raises(DeviceError, match='not open'):
            backend.cycle([VENTED], 0.01)


#: A pressure at the lower rail of the regulator's 10-bit ADC (a disconnected sensor), Pa.
RAIL = math.floor(adc_to_pa(0.0))


@pytest.mark.parametrize(
    ('status', 'counts', 'pressures', 'conditions'),
    [
        (Status.NONE, (20000,) * 6, (0, 100000, -76, 206000), set()),
        (Status.SENSOR_FAULT, (20000,) * 5 + (0xFFFF,), (0,) * 4, {Condition.SENSOR_FAULT}),
        (Status.REGULATOR_FAULT, (20000,) * 6, (0,) * 4, {Condition.REGULATOR_FAULT}),
        (Status.CLAMPED, (20000,) * 6, (0,) * 4, {Condition.CLAMPED}),
        (Status.WATCHDOG_VENTED, (20000,) * 6, (0,) * 4, {Condition.WATCHDOG_VENTED}),
        # What the values say counts as much as the flags (a firmware that forgot the flag).
        (Status.NONE, (0xFFFF,) + (20000,) * 5, (0,) * 4, {Condition.SENSOR_FAULT}),
        (Status.NONE, (20000,) * 6, (0, RAIL, 0, 0), {Condition.REGULATOR_FAULT}),
        (Status.NONE, (20000,) * 6, (0, 0, 0, 2**31 - 1), {Condition.REGULATOR_FAULT}),
        (
            Status.SENSOR_FAULT | Status.REGULATOR_FAULT | Status.WATCHDOG_VENTED,
            (0xFFFF,) * 6,
            (0,) * 4,
            {Condition.SENSOR_FAULT, Condition.REGULATOR_FAULT, Condition.WATCHDOG_VENTED},
        ),
    ],
)
def test_status_bits_and_values_become_conditions(backends, status, counts, pressures, conditions):
    def reply(message: Message) -> bytes:
        sample = SegmentSample(counts, pressures)
        return protocol.encode(Readings(message.seq, 0, status, (sample,)))

    with scripted(reply) as device:
        backend = backends(device.path)
        backend.open()
        reading = backend.cycle([VENTED], 0.01)
    assert reading.conditions == conditions
    # The values themselves are passed on as reported: judging them is the driver's part.
    assert reading.segments[0].pressures == tuple(map(float, pressures))
    counters = backend.counters()
    assert counters['device_watchdog_vents'] == (Condition.WATCHDOG_VENTED in conditions)
    assert counters['device_clamped'] == (Condition.CLAMPED in conditions)


def test_an_error_after_the_answer_in_the_same_read_is_a_device_error(backends):
    def reply(message: Message) -> bytes:
        assert isinstance(message, SetAndPoll)
        # One write: the answer, then a fault the firmware found right after sampling.
        fault = ErrorReport(0, ErrorCode.BUS_FAULT, 'I2C bus stuck low')
        return protocol.encode(readings(message.seq, 1000)) + protocol.encode(fault)

    with scripted(reply) as device:
        backend = backends(device.path)
        backend.open()
        # Raised by the first cycle; at the latest (had the pty split the write) by the next one
        # before it commands the faulted device again.
        with pytest.raises(DeviceError, match='BUS_FAULT: I2C bus stuck low'):
            backend.cycle([P1], 0.01)
            backend.cycle([P1], 0.01)
        requests = [m for m in device.received if isinstance(m, SetAndPoll)]
    assert len(requests) == 1
    assert backend.counters()['device_errors'] == 1


def test_an_error_sent_between_cycles_is_raised_before_the_next_command(backends):
    with scripted(lambda m: protocol.encode(readings(m.seq, 1000))) as device:
        backend = backends(device.path)
        backend.open()
        backend.cycle([P1], 0.01)
        # Unprompted, seq 0: the firmware found a fault on its own and vented.
        device.pty.write(protocol.encode(ErrorReport(0, ErrorCode.INTERNAL, 'vented')))
        # Waited on at the port itself: the ERROR is there to be read when the cycle starts.
        assert backend._serial is not None
        assert select.select([backend._serial.fileno()], [], [], 5.0)[0]
        with pytest.raises(DeviceError, match='INTERNAL: vented'):
            backend.cycle([P1], 0.01)
        requests = [m for m in device.received if isinstance(m, SetAndPoll)]
    # The faulted device was not commanded again.
    assert len(requests) == 1
    assert backend.counters()['device_errors'] == 1


def test_frames_after_the_answer_are_kept_and_a_stale_watchdog_report_is_not_lost(backends):
    requests: list[int] = []

    def reply(message: Message) -> bytes:
        assert isinstance(message, SetAndPoll)
        requests.append(message.seq)
        answer = protocol.encode(readings(message.seq, 1000 * len(requests)))
        if len(requests) > 1:
            return answer
        # Behind the answer, in the same write, the late answer to a VENT_ALL the host did not
        # wait for: it carries the watchdog vent, which the device reports only once.
        vented = Readings(
            (message.seq - 1) & 0xFFFF,
            0,
            Status.VENTED | Status.WATCHDOG_VENTED,
            readings(0, 0).segments,
        )
        return answer + protocol.encode(vented)

    with scripted(reply) as device:
        backend = backends(device.path)
        backend.open()
        first = backend.cycle([VENTED], 0.01)
        second = backend.cycle([VENTED], 0.01)
    assert first.segments[0].counts[0] == 1000.0 and first.conditions == frozenset()
    assert second.segments[0].counts[0] == 2000.0
    assert second.conditions == {Condition.WATCHDOG_VENTED}
    counters = backend.counters()
    assert counters['stale_replies'] == 1 and counters['device_watchdog_vents'] == 1


def test_the_answer_to_a_vent_all_carries_its_watchdog_report_to_the_next_reading(backends):
    def reply(message: Message) -> bytes:
        if isinstance(message, protocol.VentAll):
            # The watchdog had fired before the host vented: its one report rides on this answer,
            # which the host does not wait for.
            status = Status.VENTED | Status.WATCHDOG_VENTED
            return protocol.encode(Readings(message.seq, 0, status, readings(0, 0).segments))
        return protocol.encode(readings(message.seq, 1000))

    with scripted(reply) as device:
        backend = backends(device.path)
        backend.open()
        backend.vent()
        reading = backend.cycle([VENTED], 0.01)
        assert backend.cycle([VENTED], 0.01).conditions == frozenset()
    assert reading.conditions == {Condition.WATCHDOG_VENTED}
    assert backend.counters()['device_watchdog_vents'] == 1
    assert backend.counters()['stale_replies'] == 1


@pytest.mark.parametrize(
    ('text', 'shown'),
    [
        (b'ok\r\n[FATAL] [driver]: forged\x1b[2J', r'ok\x0d\x0a[FATAL] [driver]: forged\x1b[2J'),
        (b'22.0 \xb5m', r'22.0 \xb5m'),  # not ASCII: still a fault, not a dropped frame
        (b'x' * 120, 'x' * protocol.MAX_ERROR_TEXT),
    ],
)
def test_an_error_text_reaches_the_message_escaped_and_bounded(backends, text, shown):
    with scripted(lambda m: error_frame(text, code=ErrorCode.INTERNAL)) as device:
        backend = backends(device.path)
        backend.open()
        with pytest.raises(DeviceError) as raised:
            backend.cycle([VENTED], 0.01)
    assert str(raised.value) == f'{device.path} reports INTERNAL: {shown}'
    assert str(raised.value).isprintable()
    assert backend.counters()['device_errors'] == 1


@pytest.mark.parametrize('max_missed', [1, 3])
def test_max_missed_counts_requests_in_total(backends, max_missed):
    with scripted(lambda m: b'') as device:
        backend = backends(device.path, reply_timeout=0.05, max_missed=max_missed)
        backend.open()
        with pytest.raises(DeviceError, match=f'no READINGS for {max_missed} requests in a row'):
            backend.cycle([VENTED], 0.01)
        requests = [m for m in device.received if isinstance(m, SetAndPoll)]
    assert len(requests) == max_missed == backend.counters()['timeouts']


def test_the_protocol_document_states_the_timing_parameters_as_the_code_uses_them():
    section = (REPO / 'docs' / 'protocol.md').read_text().split('## 6. Timing')[1]
    section = ' '.join(section.split('## 7.')[0].split())
    defaults = inspect.signature(SerialBackend).parameters
    timeout = re.search(r'`reply_timeout` \(a driver parameter, default ([0-9.]+) s\)', section)
    assert timeout and float(timeout[1]) == defaults['reply_timeout'].default
    missed = re.search(
        r'`max_missed` \(a driver parameter, default ([0-9]+)\) counts requests in total', section
    )
    assert missed and int(missed[1]) == defaults['max_missed'].default
    assert 'repeats up to' not in section


@pytest.mark.parametrize('max_missed', [0, -1, 2.5, True, '3'])
def test_max_missed_must_be_a_whole_number_of_requests(max_missed):
    with pytest.raises(ValueError, match='max_missed'):
        SerialBackend('/nonexistent', 1, max_missed=max_missed)
