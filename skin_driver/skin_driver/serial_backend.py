"""The serial backend: the Arduino bridge (or its twin, ``skin_driver device``) over pyserial."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping, Sequence
import math
import select
import threading
import time

import serial

from skin_driver import protocol
from skin_driver.backend import Condition, DeviceError, DeviceLimits, Reading, SegmentReading
from skin_driver.i2c_backend import pa_to_adc, sensor_railed, SENSOR_SPAN
from skin_driver.protocol import ErrorReport, Message, Ping, Pong, Readings, SetAndPoll, Status
from skin_model import defaults
from skin_model.pressures import clamp_pressures, Pressures

#: Everything pyserial and the OS raise when a port is missing, vanishes or is closed under us
#: (select() on a closed port's fd -1 raises ValueError).
_PORT_ERRORS = (serial.SerialException, OSError, ValueError)


class SerialBackend:
    """
    Talks the protocol of docs/protocol.md to a bridge on a serial port.

    One SET_AND_POLL per cycle, answered by READINGS with the same sequence number. A request
    that gets no answer within ``reply_timeout`` s is sent again with a new seq (a late answer to
    any request of the same cycle is accepted, the set points being the same). ``max_missed``
    counts requests in total, the first included: when that many in a row go unanswered, the
    device is lost. Then, and on an ERROR anywhere in what the device sent or any error of the
    port itself, the backend raises DeviceError and the driver closes and later reopens it.
    Every decoded frame is looked at: frames that arrive after the answer are kept and handled
    on the next read, never dropped. Nothing here sleeps: the only waits are select() on the
    port with those bounded timeouts.

    The bridge relays the regulators of docs/design.md §5 (ASDX 030PG, 0-30 psi on a 10-bit ADC):
    ``limits()`` is that span, lowered to the firmware's limit once a PONG has given it.
    """

    name = 'serial'

    def __init__(
        self,
        port: str,
        segment_count: int,
        max_pressure: float = defaults.MAX_PRESSURE,
        *,
        baudrate: int = 115200,
        reply_timeout: float = 0.1,
        max_missed: int = 3,
        open_timeout: float = 1.0,
        write_timeout: float = 0.1,
    ) -> None:
        if not 1 <= segment_count <= protocol.MAX_SEGMENTS:
            raise ValueError(
                f'segment_count must lie in [1, {protocol.MAX_SEGMENTS}], got {segment_count}'
            )
        if not (math.isfinite(max_pressure) and max_pressure > 0.0):
            raise ValueError(f'max_pressure must be a finite number > 0 Pa, got {max_pressure}')
        for label, value in (
            ('reply_timeout', reply_timeout),
            ('open_timeout', open_timeout),
            ('write_timeout', write_timeout),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{label} must be a finite number > 0 s, got {value}')
        if isinstance(max_missed, bool) or not isinstance(max_missed, int) or max_missed < 1:
            raise ValueError(f'max_missed must be an integer >= 1 (requests), got {max_missed!r}')
        self.port = port
        self.segment_count = segment_count
        self.max_pressure = max_pressure
        self.baudrate = baudrate
        self.reply_timeout = reply_timeout
        self.max_missed = max_missed
        self.open_timeout = open_timeout
        self.write_timeout = write_timeout
        #: What the open device said about itself in its PONG (None while not open).
        self.device: Pong | None = None
        self._serial: serial.Serial | None = None
        self._decoder = protocol.FrameDecoder()
        # Decoded frames not looked at yet (those after an answer in the same read): never
        # dropped, they are handled first on the next read, whichever connection it is on.
        self._pending: deque[Message] = deque()
        # A WATCHDOG_VENTED the device reported in a READINGS that answered nothing we wait
        # for: the flag is sent once, so it is held until a Reading can carry it.
        self._watchdog_unreported = False
        # vent() may come from another thread than cycle(): frames and seqs must not interleave.
        self._write_lock = threading.Lock()
        self._seq = 0
        self._flush = True
        self._opens = 0
        self._timeouts = 0
        self._stale = 0
        self._device_errors = 0
        self._watchdog_vents = 0
        self._clamped = 0

    # --- Backend --------------------------------------------------------------------------

    def open(self) -> None:
        """Open the port and check with PING that a bridge serving our segments answers."""
        self.close()
        try:
            # What the device sent before we looked is read and decoded like the rest, not
            # flushed unseen: stale answers are counted, and an ERROR is a fault.
            self._serial = serial.Serial(
                port=self.port,
                baudrate=self.baudrate,
                timeout=0,  # reads never block: _receive() waits in select() instead
                write_timeout=self.write_timeout,
                exclusive=True,
            )
        except _PORT_ERRORS as error:
            self.close()
            raise DeviceError(f'cannot open {self.port}: {error}') from error
        self._decoder.reset()
        self._flush = True
        try:
            pong = self._handshake()
        except DeviceError:
            self.close()
            raise
        if pong.segment_count != self.segment_count:
            self.close()
            raise DeviceError(
                f'{self.port} serves {pong.segment_count} segments, '
                f'the experiment has {self.segment_count}'
            )
        if pong.max_pressure == 0:
            self.close()
            raise DeviceError(
                f'{self.port} reports a set-point limit of 0 Pa: it can actuate nothing'
            )
        self.device = pong
        self._opens += 1

    def close(self) -> None:
        self.device = None
        port, self._serial = self._serial, None
        if port is not None:
            try:
                port.close()
            except _PORT_ERRORS:
                pass  # a vanished port cannot be closed more than it already is

    def cycle(self, setpoints: Sequence[Pressures], period: float) -> Reading:
        """Send the set points and return the matching READINGS; ``period`` is wall time here."""
        values = self._check(setpoints)
        if self._serial is None:
            raise DeviceError(f'{self.port} is not open')
        # An ERROR sent since the last cycle is a fault: raise before commanding the device again.
        self._receive(0.0)
        sent: set[int] = set()
        for _ in range(self.max_missed):
            seq = self._send(lambda seq: SetAndPoll(seq, values))
            sent.add(seq)
            reply = self._await(sent, Readings, time.monotonic() + self.reply_timeout)
            if isinstance(reply, Readings):
                return self._reading(reply, values)
            self._timeouts += 1
            self._flush = True  # the device may hold half a frame: start the next one clean
        raise DeviceError(
            f'{self.port}: no READINGS for {self.max_missed} requests in a row '
            f'({self.reply_timeout} s each)'
        )

    def vent(self) -> None:
        """Send VENT_ALL without waiting for its READINGS; never raises."""
        if self._serial is None:
            return
        try:
            self._flush = True
            self._send(protocol.VentAll)
        except (DeviceError, *_PORT_ERRORS):
            pass  # best effort: the device's own watchdog vents when we fall silent

    def limits(self) -> DeviceLimits:
        """Return the 0-30 psi sensor span; once open, lowered to PONG's, with its watchdog."""
        pong = self.device
        if pong is None:
            return DeviceLimits(max_pressure=SENSOR_SPAN)
        return DeviceLimits(
            max_pressure=min(SENSOR_SPAN, float(pong.max_pressure)),
            watchdog_timeout=pong.host_timeout_ms / 1000.0,
        )

    def counters(self) -> Mapping[str, int]:
        decoder = self._decoder.counters
        return {
            'frames_ok': decoder.frames,
            'crc_errors': decoder.crc_errors,
            'dropped': decoder.dropped,
            'oversize': decoder.oversize,
            'malformed': decoder.malformed,
            'version_errors': decoder.version_errors,
            'timeouts': self._timeouts,
            'reconnects': max(self._opens - 1, 0),
            'stale_replies': self._stale,
            'device_errors': self._device_errors,
            'device_watchdog_vents': self._watchdog_vents,
            'device_clamped': self._clamped,
        }

    # --- internals ------------------------------------------------------------------------

    def _check(self, setpoints: Sequence[Pressures]) -> tuple[tuple[int, ...], ...]:
        """Refuse what the driver should never send; return whole Pa, rounded down."""
        if len(setpoints) != self.segment_count:
            raise ValueError(
                f'expected set points for {self.segment_count} segments, got {len(setpoints)}'
            )
        out = []
        for segment, pressures in enumerate(setpoints):
            if len(pressures) != protocol.ACTUATORS_PER_SEGMENT:
                raise ValueError(f'segment {segment}: expected 4 set points, got {len(pressures)}')
            whole = []
            for value in pressures:
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise ValueError(f'segment {segment}: set point {value!r} is not a number')
                pa = float(value)
                if not (math.isfinite(pa) and 0.0 <= pa <= self.max_pressure):
                    raise ValueError(
                        f'segment {segment}: set point {pa} Pa outside [0, {self.max_pressure}]'
                    )
                # Rounding down keeps a bounded command bounded (at most 1 Pa lower).
                whole.append(math.floor(pa))
            out.append(tuple(whole))
        return tuple(out)

    def _send(self, build: Callable[[int], Message]) -> int:
        port = self._serial
        if port is None:
            raise DeviceError(f'{self.port} is not open')
        with self._write_lock:
            self._seq = seq = (self._seq + 1) & 0xFFFF
            frame = protocol.encode(build(seq))
            if self._flush:
                # An extra delimiter ends whatever partial frame the device may be holding.
                frame = b'\x00' + frame
                self._flush = False
            try:
                port.write(frame)
            except _PORT_ERRORS as error:
                raise DeviceError(f'{self.port}: write failed: {error}') from error
        return seq

    def _await(
        self, seqs: set[int], kind: type[Readings] | type[Pong], deadline: float
    ) -> Readings | Pong | None:
        """Read until a ``kind`` answering one of ``seqs`` arrives or ``deadline`` passes."""
        while True:
            while self._pending:
                message = self._pending.popleft()
                if isinstance(message, kind) and message.seq in seqs:
                    return message
                self._stale_frame(message)
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return None
            self._receive(remaining)

    def _receive(self, timeout: float) -> None:
        """
        Wait up to ``timeout`` s for bytes and queue every frame they complete.

        An ERROR anywhere among them raises DeviceError (after the others are queued): wherever
        it lies, before or after the answer, the device reports a fault.
        """
        port = self._serial
        if port is None:
            raise DeviceError(f'{self.port} is not open')
        try:
            ready, _, _ = select.select([port.fileno()], [], [], timeout)
            # pyserial raises when a readable port yields no data: the device is gone.
            data = port.read(max(port.in_waiting, 1)) if ready else b''
        except _PORT_ERRORS as error:
            raise DeviceError(f'{self.port}: read failed: {error}') from error
        messages = self._decoder.feed(data)
        errors = [m for m in messages if isinstance(m, ErrorReport)]
        self._pending.extend(m for m in messages if not isinstance(m, ErrorReport))
        if errors:
            self._device_errors += len(errors)
            first = errors[0]
            try:
                code = protocol.ErrorCode(first.code).name
            except ValueError:
                code = str(first.code)
            more = f' (and {len(errors) - 1} more ERROR frames)' if len(errors) > 1 else ''
            # The text is printable ASCII: protocol.escape_text made it so when decoding.
            raise DeviceError(f'{self.port} reports {code}: {first.text}{more}')

    def _stale_frame(self, message: Message) -> None:
        # An answer to a request we gave up on, or to a VENT_ALL we did not wait for.
        self._stale += 1
        if isinstance(message, Readings) and message.status & Status.WATCHDOG_VENTED:
            self._watchdog_vents += 1
            self._watchdog_unreported = True

    def _handshake(self) -> Pong:
        deadline = time.monotonic() + self.open_timeout
        sent: set[int] = set()
        while time.monotonic() < deadline:
            sent.add(self._send(Ping))
            attempt = min(deadline, time.monotonic() + self.reply_timeout)
            reply = self._await(sent, Pong, attempt)
            if isinstance(reply, Pong):
                return reply
            self._flush = True
        counters = self._decoder.counters
        hint = (
            f'; {counters.version_errors} frames of another protocol version'
            if counters.version_errors
            else ''
        )
        raise DeviceError(f'no PONG from {self.port} within {self.open_timeout} s{hint}')

    def _reading(self, readings: Readings, sent: tuple[tuple[int, ...], ...]) -> Reading:
        status = readings.status
        if status & Status.WATCHDOG_VENTED:
            # Taken before anything can refuse the frame: the device reports a vent only once.
            self._watchdog_vents += 1
            self._watchdog_unreported = True
        if len(readings.segments) != self.segment_count:
            raise DeviceError(
                f'{self.port} sent {len(readings.segments)} segments, '
                f'expected {self.segment_count}'
            )
        conditions: set[Condition] = set()
        if self._watchdog_unreported:
            conditions.add(Condition.WATCHDOG_VENTED)
            self._watchdog_unreported = False
        if status & Status.SENSOR_FAULT:
            conditions.add(Condition.SENSOR_FAULT)
        if status & Status.REGULATOR_FAULT:
            conditions.add(Condition.REGULATOR_FAULT)
        # What the device took: the whole Pa sent, lowered to its own limit where it says so.
        ceiling = self.max_pressure
        if status & Status.CLAMPED:
            self._clamped += 1
            conditions.add(Condition.CLAMPED)
            if self.device is not None:
                ceiling = min(ceiling, float(self.device.max_pressure))
        segments = []
        for sample, values in zip(readings.segments, sent, strict=True):
            if protocol.COUNT_FAILED in sample.counts:
                conditions.add(Condition.SENSOR_FAULT)
            # No pressure the rig can hold reads at a rail of the regulator's ADC: a sensor
            # that is disconnected or shorted does, and its regulator controls on nonsense.
            if any(sensor_railed(pa_to_adc(p)) for p in sample.pressures):
                conditions.add(Condition.REGULATOR_FAULT)
            segments.append(
                SegmentReading(
                    counts=tuple(
                        math.nan if c == protocol.COUNT_FAILED else float(c) for c in sample.counts
                    ),
                    pressures=tuple(float(p) for p in sample.pressures),
                    applied=clamp_pressures(values, ceiling),
                )
            )
        return Reading(
            stamp=time.monotonic(), segments=tuple(segments), conditions=frozenset(conditions)
        )
