"""The bridge firmware in simavr: protocol §8 on its wire, and the faults only hardware has."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
import re
import time

import pytest
import serial

from skin_driver import protocol
from skin_driver.backend import Condition, DeviceError
from skin_driver.protocol import ErrorCode, ErrorReport, Message, Readings, Status
from skin_driver.serial_backend import SerialBackend
from skin_testing.firmware import DeviceProcess, firmware_missing
from skin_testing.workspace import REPO

pytestmark = pytest.mark.skipif(bool(firmware_missing()), reason=firmware_missing() or '')

#: The example wires of docs/protocol.md §8 (seq 0x0102; VENT_ALL 0x0103), as the host sends
#: them or the firmware must answer them byte for byte.
PING = '07 01 01 02 01 07 b3 00'
PONG = '09 01 81 02 01 01 51 a1 02 05 f4 01 af 29 00'
SET_AND_POLL = '09 01 02 02 01 01 a0 86 01 01 01 01 01 01 01 01 01 04 51 a1 02 03 b9 9d 00'
VENT_ALL = '07 01 03 03 01 56 ee 00'
SEGMENT_COUNT_ERROR = ('22 01 ee 02 01 02 19 73 65 72 76 69 6e 67 20 31 20 73 65 67 6d 65 6e '
                       '74 73 2c 20 67 6f 74 20 32 2f 86 00')
P1 = (100000.0, 0.0, 0.0, 0.0)
VENTED = (0.0, 0.0, 0.0, 0.0)


def wire(text: str) -> bytes:
    return bytes.fromhex(text)


def test_the_example_wires_are_those_of_the_protocol_document():
    document = ' '.join((REPO / 'docs' / 'protocol.md').read_text().split())
    for example in (PING, PONG, SET_AND_POLL, VENT_ALL):
        assert example in document
    # The ERROR's wire spans two lines of the document.
    assert SEGMENT_COUNT_ERROR[:60] in document and SEGMENT_COUNT_ERROR[60:] in document


@pytest.fixture
def firmware(tmp_path: Path) -> Iterator[Callable[..., DeviceProcess]]:
    started: list[DeviceProcess] = []

    def start(*args: str) -> DeviceProcess:
        device = DeviceProcess('firmware', tmp_path, tmp_path / 'bridge', *args)
        started.append(device)
        return device

    yield start
    for device in started:
        device.close()


class Line:
    """The host's raw end of the firmware's serial line."""

    def __init__(self, path: Path) -> None:
        self.port = serial.Serial(str(path), 115200, timeout=0.05)
        self.decoder = protocol.FrameDecoder()
        self.raw = bytearray()

    def send(self, data: bytes) -> None:
        self.port.write(data)

    def frames(self, count: int, timeout: float = 2.0) -> list[bytes]:
        """The next ``count`` wire frames (delimiter included) the firmware sends."""
        deadline = time.monotonic() + timeout
        while self.raw.count(0) < count and time.monotonic() < deadline:
            self.raw += self.port.read(256)
        out = []
        for _ in range(min(count, self.raw.count(0))):
            end = self.raw.index(0) + 1
            out.append(bytes(self.raw[:end]))
            del self.raw[:end]
        return out

    def messages(self, count: int, timeout: float = 2.0) -> list[Message]:
        return [m for f in self.frames(count, timeout) for m in self.decoder.feed(f)]

    def silent_for(self, duration: float) -> bool:
        """True when nothing at all arrives for ``duration`` s (the stimulus: bad frames)."""
        self.port.timeout = duration
        data = self.port.read(1)
        self.port.timeout = 0.05
        self.raw += data
        return not data

    def close(self) -> None:
        self.port.close()


@pytest.fixture
def line(firmware) -> Iterator[Line]:
    device = firmware()
    opened = Line(device.link)
    yield opened
    opened.close()


def test_every_example_frame_is_produced_and_accepted_by_the_firmware(line):
    # PING answered with §8's PONG, byte for byte (1 segment, 172369 Pa, 500 ms).
    line.send(wire(PING))
    assert line.frames(1) == [wire(PONG)]
    # SET_AND_POLL of §8: 172369 Pa is the limit itself, so nothing is clamped.
    line.send(wire(SET_AND_POLL))
    (readings,) = line.messages(1)
    assert isinstance(readings, Readings) and readings.seq == 0x0102
    assert Status.CLAMPED not in readings.status and len(readings.segments) == 1
    assert all(20000 < count < 30000 for count in readings.segments[0].counts)
    # VENT_ALL of §8: the answer is a READINGS flagged VENTED with its seq.
    line.send(wire(VENT_ALL))
    (vented,) = line.messages(1)
    assert isinstance(vented, Readings) and vented.seq == 0x0103
    assert Status.VENTED in vented.status
    # The ERROR of §8: a SET_AND_POLL for 2 segments to a bridge serving 1.
    two = protocol.encode(protocol.SetAndPoll(0x0102, ((0, 0, 0, 0), (0, 0, 0, 0))))
    line.send(two)
    assert line.frames(1) == [wire(SEGMENT_COUNT_ERROR)]


def test_bad_frames_get_no_answer_and_the_next_good_one_does(line):
    ping = bytearray(wire(PING))
    flipped = bytes(ping[:5]) + bytes([ping[5] ^ 0x10]) + bytes(ping[6:])
    other_version = protocol.cobs_encode(b'\x02\x01\x02\x01' + (
        protocol.crc16_ccitt_false(b'\x02\x01\x02\x01').to_bytes(2, 'little'))) + b'\x00'
    unknown_type = protocol.cobs_encode(b'\x01\x7f\x02\x01' + (
        protocol.crc16_ccitt_false(b'\x01\x7f\x02\x01').to_bytes(2, 'little'))) + b'\x00'
    for bad in (flipped, other_version, unknown_type, b'\x55' * 300 + b'\x00', ping[:4] + b'\x00'):
        line.send(bytes(bad))
    assert line.silent_for(0.3), f'the firmware answered a bad frame: {bytes(line.raw).hex(" ")}'
    line.send(wire(PING))
    assert line.frames(1) == [wire(PONG)]
    # A valid frame of a type the bridge does not serve is answered, with its seq.
    line.send(wire(PONG))
    (error,) = line.messages(1)
    assert isinstance(error, ErrorReport) and error.seq == 0x0102
    assert error.code == ErrorCode.UNEXPECTED_TYPE and '0x81' in error.text


# --------------------------------------------------------------------------------------------
# Faults only hardware has, through the serial backend the driver runs


@pytest.fixture
def backend(firmware) -> Iterator[tuple[DeviceProcess, SerialBackend]]:
    device = firmware()
    host = SerialBackend(str(device.link), 1)
    host.open()
    yield device, host
    host.close()


def cycle_until(host: SerialBackend, setpoints, done, timeout: float):
    deadline = time.monotonic() + timeout
    while True:
        reading = host.cycle([setpoints], 0.01)
        if done(reading) or time.monotonic() > deadline:
            return reading


def pressurised(reading) -> bool:
    return reading.segments[0].pressures[0] > 85e3


def reconnect(host: SerialBackend, timeout: float = 5.0) -> list[str]:
    """Reopen as the driver does after a device fault; return the errors met on the way."""
    errors = []
    deadline = time.monotonic() + timeout
    while True:
        host.close()
        try:
            host.open()
            host.cycle([VENTED], 0.01)
            return errors
        except DeviceError as error:
            errors.append(str(error))
            if time.monotonic() > deadline:
                raise


def never_above_the_limit(device: DeviceProcess) -> None:
    """Stop the firmware's bus and check no set point above max_pressure ever reached it."""
    assert device.stop() == 0
    (line,) = [x for x in device.stderr().splitlines() if 'above max_pressure' in x
               and 'stopped after' in x]
    assert ', 0 above max_pressure' in line, line


def test_a_regulator_that_stops_acknowledging_is_an_internal_error(backend, reliability):
    device, host = backend
    cycle_until(host, P1, pressurised, 5.0)
    device.command('nack 0x21')
    device.wait_for_log('fault: nack 0x21', 2.0)
    started = time.monotonic()
    with pytest.raises(DeviceError, match=r'regulator 0x21 did not answer'):
        cycle_until(host, P1, lambda r: False, 2.0)
    noticed = time.monotonic() - started
    # The firmware vented what answers before it reported: a1 lets its air out.
    device.wait_for_log('regulator 0x20 vented', 2.0)
    device.command('ack 0x21')
    reconnect(host)
    reading = cycle_until(host, VENTED, lambda r: r.segments[0].pressures[0] < 5e3, 3.0)
    assert reading.segments[0].pressures[0] < 5e3
    never_above_the_limit(device)
    reliability.row('firmware', 'a regulator stops acknowledging (simavr bridge)',
                    'ERROR INTERNAL after venting the rest; host reconnects', noticed, 's', 1.0)


def test_a_stuck_bus_is_a_bus_fault_and_recovers_when_released(backend, reliability):
    device, host = backend
    cycle_until(host, P1, pressurised, 5.0)
    device.command('sda low')
    started = time.monotonic()
    with pytest.raises(DeviceError, match=r'i2c bus held low'):
        cycle_until(host, P1, lambda r: False, 2.0)
    noticed = time.monotonic() - started
    # While SDA is held, every cycle is refused again; nothing reaches the regulators.
    with pytest.raises(DeviceError, match=r'i2c bus held low'):
        reconnect(host, timeout=0.5)
    device.command('sda release')
    reconnect(host)
    host.vent()  # what the driver does after a device fault, now that the bus works
    reading = cycle_until(host, VENTED, lambda r: r.segments[0].pressures[0] < 5e3, 3.0)
    assert reading.segments[0].pressures[0] < 5e3
    never_above_the_limit(device)
    reliability.row('firmware', 'SDA held low by a device (simavr bridge)',
                    'ERROR BUS_FAULT each cycle; recovered and vented once released',
                    noticed, 's', 1.0)


def test_a_sensor_board_that_answers_garbage_reads_as_failed(backend, reliability):
    device, host = backend
    before = host.cycle([VENTED], 0.01)
    assert not any(c != c for c in before.segments[0].counts)
    device.command('garbage 0x12')
    device.wait_for_log('fault: garbage 0x12', 2.0)
    readings = [host.cycle([VENTED], 0.01) for _ in range(100)]
    # The bridge checks each board's CRC: v3 fails every time, the others never.
    assert all(r.segments[0].counts[2] != r.segments[0].counts[2] for r in readings)
    assert all(Condition.SENSOR_FAULT in r.conditions for r in readings)
    assert all(c == c for r in readings for i, c in enumerate(r.segments[0].counts) if i != 2)
    device.command('clean 0x12')
    device.wait_for_log('fault: clean 0x12', 2.0)
    after = cycle_until(host, VENTED, lambda r: r.segments[0].counts[2] == r.segments[0].counts[2],
                        1.0)
    assert 20000 < after.segments[0].counts[2] < 30000 and not after.conditions
    never_above_the_limit(device)
    reliability.row('firmware', 'a sensor board answers garbage (simavr bridge)',
                    'its count NaN with SENSOR_FAULT in each of 100 cycles, none leaked',
                    ok=True)


def test_a_brown_out_reset_vents_and_the_host_reconnects(backend, reliability):
    device, host = backend
    cycle_until(host, P1, pressurised, 5.0)
    device.command('brownout')
    with pytest.raises(DeviceError, match=r'restarted after a brown-out'):
        cycle_until(host, P1, lambda r: False, 2.0)
    errors = reconnect(host)
    # Nothing pressurised meanwhile: the firmware vents at power-up, before any command.
    reading = cycle_until(host, VENTED, lambda r: r.segments[0].pressures[0] < 5e3, 3.0)
    assert reading.segments[0].pressures[0] < 5e3, errors
    never_above_the_limit(device)
    reliability.row('firmware', 'the bridge browns out (simavr)',
                    'ERROR INTERNAL at boot; vented; host reconnects', ok=True)


def test_a_hung_firmware_is_reset_by_its_watchdog_and_the_host_reconnects(backend, reliability):
    device, host = backend
    cycle_until(host, P1, pressurised, 5.0)
    device.command('hang')
    hung = time.monotonic()
    with pytest.raises(DeviceError):
        cycle_until(host, P1, lambda r: False, 3.0)
    errors = reconnect(host, timeout=5.0)
    back = time.monotonic() - hung
    # The AVR watchdog (500 ms) restarted it, and it said so.
    assert any('restarted by the AVR watchdog' in e for e in errors), errors
    reading = cycle_until(host, VENTED, lambda r: r.segments[0].pressures[0] < 5e3, 3.0)
    assert reading.segments[0].pressures[0] < 5e3
    never_above_the_limit(device)
    reliability.row('firmware', 'the bridge firmware hangs (simavr)',
                    'its AVR watchdog resets it; vented; host reconnects', back, 's', 3.0)


def test_set_points_above_the_limit_never_reach_a_regulator(backend):
    device, host = backend
    # The host refuses above its limit; the firmware clamps what would get past a host.
    limit = host.max_pressure
    reading = cycle_until(host, (limit, limit, limit, limit),
                          lambda r: min(r.segments[0].pressures) > 150e3, 5.0)
    assert max(reading.segments[0].pressures) < 180e3
    never_above_the_limit(device)
    highest = re.search(r'highest set point (\d+) Pa', device.stderr())
    assert highest is not None and int(highest.group(1)) <= 172369


def test_a_host_that_disappears_is_vented_by_the_bridge_alone(backend, reliability):
    device, host = backend
    cycle_until(host, P1, pressurised, 5.0)
    # The host goes away mid-command (a pulled cable, a crashed laptop): no VENT_ALL is sent.
    host.close()
    line = device.wait_for_log('regulator 0x20 vented', 5.0)
    silent = float(line.split('vented ')[1].split(' s')[0])
    # Its own watchdog (host timeout 0.5 s) vents on simulated time. The firmware's clock ticks
    # in whole milliseconds and the bus peer stamps in 0.5 ms steps: 0.4985 s can be on time.
    assert 0.5 - 0.0015 <= silent <= 0.5 + 0.01, line
    never_above_the_limit(device)
    reliability.row('firmware', 'the host disappears while actuating (simavr bridge)',
                    'the bridge vents on its own watchdog (bound: host timeout + 10 ms; not '
                    "before it, less its 1 ms clock and the bus stamp's 0.5 ms)",
                    silent, 's', 0.51)
