"""SerialBackend through real ptys: to the device twin (a process) and to in-process devices."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
import math
import os
from pathlib import Path
import select
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import numpy.typing as npt
import pytest

from skin_driver import protocol
from skin_driver.backend import DeviceError
from skin_driver.device import Bridge, Firmware, Plant, PseudoTerminal, serve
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

# --------------------------------------------------------------------------------------------
# Harness

REPO = Path(__file__).resolve().parents[2]
#: The twin runs from the sources under test, not from install/ (which may predate them).
SOURCES = [REPO / 'skin_driver', REPO / 'skin_model', REPO / 'skin_sim']


class TwinProcess:
    """``python -m skin_driver.device`` in a subprocess; its stdout's first line is the pty."""

    def __init__(self, log_dir: Path, link: Path, *args: str) -> None:
        env = dict(os.environ)
        env['PYTHONPATH'] = os.pathsep.join([*map(str, SOURCES), env.get('PYTHONPATH', '')])
        index = len(list(log_dir.glob('twin-*.stderr')))
        self.stderr_path = log_dir / f'twin-{index}.stderr'
        self._stderr = self.stderr_path.open('wb')
        self.link = link
        self.popen = subprocess.Popen(
            [sys.executable, '-m', 'skin_driver.device', '--link', str(link), *args],
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            stdin=subprocess.DEVNULL,
            env=env,
        )
        self.path = self._first_line(timeout=30.0)

    def _first_line(self, timeout: float) -> str:
        assert self.popen.stdout is not None
        fd = self.popen.stdout.fileno()
        deadline = time.monotonic() + timeout
        line = b''
        while not line.endswith(b'\n'):
            remaining = deadline - time.monotonic()
            ready, _, _ = select.select([fd], [], [], max(remaining, 0.0))
            if not ready:
                self.kill()
                raise AssertionError(f'twin printed no path in {timeout} s: {self.stderr()}')
            chunk = os.read(fd, 1)
            if not chunk:
                raise AssertionError(f'twin exited {self.popen.wait()}: {self.stderr()}')
            line += chunk
        return line.decode().strip()

    def stderr(self) -> str:
        self._stderr.flush()
        return self.stderr_path.read_text()

    def stop(self, signum: int = signal.SIGTERM, timeout: float = 10.0) -> int:
        """Signal the twin and return its exit code."""
        if self.popen.poll() is None:
            self.popen.send_signal(signum)
        return self.popen.wait(timeout)

    def kill(self) -> None:
        """Kill the twin without letting it clean up, as a pulled cable or a crash would."""
        if self.popen.poll() is None:
            self.popen.kill()
        self.popen.wait(10.0)

    def close(self) -> None:
        self.kill()
        if self.popen.stdout is not None:
            self.popen.stdout.close()
        self._stderr.close()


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


class ScriptedDevice:
    """A device whose every answer a test writes: ``handler(message) -> wire bytes``."""

    def __init__(self, handler: Callable[[Message], bytes]) -> None:
        self.handler = handler
        self.received: list[Message] = []
        self.raw = bytearray()
        self._arrived = threading.Condition()
        self.pty = PseudoTerminal()
        self.path = self.pty.path
        self._stop_read, self._stop_write = os.pipe()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        decoder = protocol.FrameDecoder()
        while True:
            ready, _, _ = select.select([self.pty.master, self._stop_read], [], [])
            if self._stop_read in ready:
                return
            try:
                data = os.read(self.pty.master, 4096)
            except BlockingIOError:
                continue
            # Recorded before answering, so a test that has the answer sees the request too.
            self.raw += data
            for message in decoder.feed(data):
                with self._arrived:
                    self.received.append(message)
                    self._arrived.notify_all()
                self.pty.write(self.handler(message))

    def wait_for(self, predicate: Callable[[list[Message]], bool], timeout: float) -> bool:
        """Wait until ``predicate(received)`` holds; False if it does not within ``timeout``."""
        with self._arrived:
            return self._arrived.wait_for(lambda: predicate(self.received), timeout)

    def close(self) -> None:
        os.write(self._stop_write, b'\x00')
        self._thread.join(10.0)
        self.pty.close()
        os.close(self._stop_read)
        os.close(self._stop_write)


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


@pytest.fixture
def twins(tmp_path: Path) -> Iterator[Callable[..., TwinProcess]]:
    """Start twins on ``tmp_path / 'bridge'`` (the stable link a host opens); kill leftovers."""
    started: list[TwinProcess] = []

    def start(*args: str) -> TwinProcess:
        twin = TwinProcess(tmp_path, tmp_path / 'bridge', *args)
        started.append(twin)
        return twin

    yield start
    for twin in started:
        twin.close()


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
    backend.open()
    assert backend.device == Pong(backend.device.seq, 1, 172369, 500)
    reading = backend.cycle([VENTED], 0.01)
    assert reading.stamp == pytest.approx(time.monotonic(), abs=1.0)
    (segment,) = reading.segments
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
    (segment,) = backend.cycle([P1], 0.01).segments
    assert segment.pressures[0] < 5000.0
    assert backend.counters()['device_watchdog_vents'] == 1
    (line,) = [x for x in twin.stderr().splitlines() if 'host silent' in x]
    silent = float(line.split('host silent for ')[1].split(' s')[0])
    assert 0.3 <= silent < 0.5
    # Commanded again, the actuator fills again.
    run_until(backend, [P1], lambda p: p[0] > 85e3, timeout=5.0)


def test_twin_clamps_set_points_to_its_own_limit(twins, backends):
    twin = twins('--max-pressure', '50000')
    backend = backends(twin.link)
    backend.open()
    assert backend.device is not None and backend.device.max_pressure == 50000
    # Let it settle well past the fill time, then the regulator holds the firmware limit.
    run_until(backend, [P1], lambda p: False, timeout=1.0)
    pressures = run_until(backend, [P1], lambda p: False, timeout=0.2)
    assert 35e3 < pressures[0] < 65e3
    assert backend.counters()['device_clamped'] > 10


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


def test_twin_refuses_bad_arguments(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(map(str, SOURCES)))
    command = [sys.executable, '-m', 'skin_driver.device']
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


def answer_pings(message: Message) -> bytes | None:
    if isinstance(message, Ping):
        return protocol.encode(Pong(message.seq, 1, 172369, 500))
    return None


@contextmanager
def scripted(handler: Callable[[Message], bytes]) -> Iterator[ScriptedDevice]:
    device = ScriptedDevice(lambda m: answer_pings(m) or handler(m))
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
