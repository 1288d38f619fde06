"""
The serial protocol between the host and the Arduino bridge: framing, CRC and message codec.

Pure functions and value types, no I/O. ``docs/protocol.md`` is the normative description that
firmware is written to; this module is its reference implementation. A frame on the wire is::

    COBS( version | type | seq (u16) | body | crc16 (u16) ) 0x00

with every multi-byte field little-endian and the CRC (CRC-16/CCITT-FALSE) computed over all
bytes before it. The decoded frame is at most ``MAX_FRAME`` bytes, so an encoded frame never
exceeds ``MAX_ENCODED`` bytes plus its delimiter and a receiver needs a fixed 256-byte buffer.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import enum
import struct
from typing import Final, TypeAlias

#: Protocol version carried in every frame; a receiver drops frames of another version.
PROTOCOL_VERSION: Final = 1
#: Largest decoded frame (header, body and CRC) in bytes.
MAX_FRAME: Final = 254
#: Largest COBS-encoded frame without its delimiter: one code byte per 254 data bytes.
MAX_ENCODED: Final = MAX_FRAME + 1
DELIMITER: Final = 0x00
#: Segments one bridge may serve: the most whose READINGS still fit in MAX_FRAME.
MAX_SEGMENTS: Final = 8
SENSORS_PER_SEGMENT: Final = 6
ACTUATORS_PER_SEGMENT: Final = 4
#: Count reported for a sensor board that did not answer (a real count saturates at 0xFFFE).
COUNT_FAILED: Final = 0xFFFF
#: Longest ERROR text a device sends, in bytes, and longest a host shows, in characters.
MAX_ERROR_TEXT: Final = 64

_HEADER = struct.Struct('<BBH')  # version, type, seq
_CRC = struct.Struct('<H')
_HEADER_AND_CRC = _HEADER.size + _CRC.size
_SETPOINTS = struct.Struct('<4I')  # Pa, one segment
_READINGS_HEAD = struct.Struct('<IBB')  # device time ms, status, segment count
_SAMPLE = struct.Struct('<6H4i')  # counts, measured pressures in Pa
_PONG = struct.Struct('<BIH')  # segment count, max pressure Pa, host timeout ms
_ERROR_HEAD = struct.Struct('<BB')  # code, text length

_U16 = 0xFFFF
_U32 = 0xFFFFFFFF
_I32_MIN = -(2**31)
_I32_MAX = 2**31 - 1


class MessageType(enum.IntEnum):
    """Message types; host-to-device below 0x80, device-to-host from 0x80."""

    PING = 0x01
    SET_AND_POLL = 0x02
    VENT_ALL = 0x03
    PONG = 0x81
    READINGS = 0x82
    ERROR = 0xEE


class Status(enum.IntFlag):
    """READINGS status flags; the other bits are reserved and must be zero."""

    NONE = 0
    #: The host-silence watchdog vented every actuator since the previous READINGS.
    WATCHDOG_VENTED = 0x01
    #: This READINGS answers VENT_ALL: every actuator was commanded to 0 Pa.
    VENTED = 0x02
    #: A set point of the request exceeded the firmware limit and was lowered to it.
    CLAMPED = 0x04
    #: At least one sensor board did not answer (its count is COUNT_FAILED).
    SENSOR_FAULT = 0x08
    #: At least one regulator did not answer or reports a fault.
    REGULATOR_FAULT = 0x10


_STATUS_MASK = int(
    Status.WATCHDOG_VENTED
    | Status.VENTED
    | Status.CLAMPED
    | Status.SENSOR_FAULT
    | Status.REGULATOR_FAULT
)


class ErrorCode(enum.IntEnum):
    """ERROR codes a device reports."""

    #: The device received a message type it does not serve (e.g. a device-to-host type).
    UNEXPECTED_TYPE = 1
    #: SET_AND_POLL named a different number of segments than the device serves.
    SEGMENT_COUNT = 2
    #: The I2C bus to the sensor boards and regulators failed.
    BUS_FAULT = 3
    #: Anything else the firmware wants the host to log.
    INTERNAL = 4


class FrameError(ValueError):
    """A frame that is not a valid message (bad COBS, length, version, type or body)."""


class CrcError(FrameError):
    """A frame whose CRC does not match its contents."""


class VersionError(FrameError):
    """A frame with an intact CRC but another protocol version."""


# CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final XOR, check 0x29B1.
def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE: Final = _crc_table()


def crc16_ccitt_false(data: bytes | bytearray, crc: int = 0xFFFF) -> int:
    """Return the CRC-16/CCITT-FALSE of ``data`` (pass ``crc`` to continue a running CRC)."""
    table = _CRC_TABLE
    for byte in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ byte]
    return crc


def cobs_encode(data: bytes | bytearray) -> bytes:
    """Encode ``data`` with COBS (no zero bytes in the result, delimiter not appended)."""
    out = bytearray()
    blocks = bytes(data).split(b'\x00')
    last = len(blocks) - 1
    for index, block in enumerate(blocks):
        # A run of 254 non-zero bytes takes code 0xFF, which implies no zero after it.
        while len(block) >= 254:
            out.append(0xFF)
            out += block[:254]
            block = block[254:]
            if not block and index == last:
                # Canonical form: nothing follows a full run that ends the data.
                return bytes(out)
        out.append(len(block) + 1)
        out += block
    return bytes(out)


def cobs_decode(data: bytes | bytearray) -> bytes:
    """
    Decode one COBS block sequence (without delimiter); raise FrameError when malformed.

    Accepts both the canonical encoding and the one some Arduino libraries emit with a
    trailing 0x01 after a final 254-byte run; they decode to the same bytes.
    """
    size = len(data)
    if size == 0:
        raise FrameError('empty COBS frame')
    out = bytearray()
    index = 0
    while index < size:
        code = data[index]
        end = index + code
        if code == 0 or end > size:
            raise FrameError(f'COBS code {code} at offset {index} overruns the frame')
        block = data[index + 1 : end]
        if DELIMITER in block:
            raise FrameError('zero byte inside a COBS frame')
        out += block
        index = end
        if index < size and code != 0xFF:
            out.append(0)
    return bytes(out)


def _check_seq(seq: int) -> None:
    if not 0 <= seq <= _U16:
        raise ValueError(f'seq must lie in [0, 65535], got {seq}')


def _check_segment_count(count: int) -> None:
    if not 1 <= count <= MAX_SEGMENTS:
        raise ValueError(f'segment count must lie in [1, {MAX_SEGMENTS}], got {count}')


def _check_values(name: str, values: Sequence[int], size: int, low: int, high: int) -> None:
    if len(values) != size:
        raise ValueError(f'{name} needs {size} values, got {len(values)}')
    for value in values:
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise ValueError(f'{name} values must be integers in [{low}, {high}], got {value!r}')


@dataclass(frozen=True)
class Ping:
    """Host to device: are you there, what do you serve? Answered by PONG with the same seq."""

    seq: int

    def __post_init__(self) -> None:
        _check_seq(self.seq)


@dataclass(frozen=True)
class Pong:
    """Device to host: the answer to PING, describing the bridge."""

    seq: int
    segment_count: int
    #: The firmware's own set-point limit in Pa; higher set points are clamped to it.
    max_pressure: int
    #: Host silence (no SET_AND_POLL) after which the firmware vents every actuator, ms.
    host_timeout_ms: int

    def __post_init__(self) -> None:
        _check_seq(self.seq)
        _check_segment_count(self.segment_count)
        _check_values('max_pressure', (self.max_pressure,), 1, 0, _U32)
        _check_values('host_timeout_ms', (self.host_timeout_ms,), 1, 0, _U16)


@dataclass(frozen=True)
class SetAndPoll:
    """Host to device: four set points in Pa per segment; answered by READINGS."""

    seq: int
    #: One (p1, p2, p3, p4) per segment, gauge pressure in whole Pa.
    setpoints: tuple[tuple[int, ...], ...]

    def __post_init__(self) -> None:
        _check_seq(self.seq)
        _check_segment_count(len(self.setpoints))
        for values in self.setpoints:
            _check_values('setpoints', values, ACTUATORS_PER_SEGMENT, 0, _U32)


@dataclass(frozen=True)
class VentAll:
    """Host to device: command 0 Pa on every actuator now; answered by READINGS (VENTED)."""

    seq: int

    def __post_init__(self) -> None:
        _check_seq(self.seq)


@dataclass(frozen=True)
class SegmentSample:
    """One segment's part of READINGS."""

    #: Six instruction-cycle counts [v1, v2, v3, v4, h1, h2]; COUNT_FAILED for a failed board.
    counts: tuple[int, ...]
    #: Four measured gauge pressures in Pa (signed: a sensor offset can read below 0).
    pressures: tuple[int, ...]

    def __post_init__(self) -> None:
        _check_values('counts', self.counts, SENSORS_PER_SEGMENT, 0, _U16)
        _check_values('pressures', self.pressures, ACTUATORS_PER_SEGMENT, _I32_MIN, _I32_MAX)


@dataclass(frozen=True)
class Readings:
    """Device to host: the sample taken when answering SET_AND_POLL or VENT_ALL ``seq``."""

    seq: int
    #: Device clock in ms since its start, wrapping at 2**32.
    device_time_ms: int
    status: Status
    segments: tuple[SegmentSample, ...]

    def __post_init__(self) -> None:
        _check_seq(self.seq)
        _check_values('device_time_ms', (self.device_time_ms,), 1, 0, _U32)
        if int(self.status) & ~_STATUS_MASK:
            raise ValueError(f'reserved status bits set: {int(self.status):#04x}')
        _check_segment_count(len(self.segments))


def escape_text(data: bytes) -> str:
    r"""
    Return a device's text as printable ASCII: any other byte as ``\xNN``, cut at MAX_ERROR_TEXT.

    Device text ends up in log lines: escaped here, it cannot forge lines or terminal escapes.
    """
    text = ''.join(chr(byte) if 0x20 <= byte < 0x7F else f'\\x{byte:02x}' for byte in data)
    return text[:MAX_ERROR_TEXT]


@dataclass(frozen=True)
class ErrorReport:
    """Device to host: a request could not be served (seq echoes it) or a fault (seq 0)."""

    seq: int
    code: int
    #: For humans: printable ASCII, at most MAX_ERROR_TEXT characters (decoded through
    #: escape_text, so an ErrorReport's text is always safe to log).
    text: str = field(default='')

    def __post_init__(self) -> None:
        _check_seq(self.seq)
        _check_values('code', (self.code,), 1, 0, 0xFF)
        printable = self.text.isascii() and self.text.isprintable()
        if not printable or len(self.text) > MAX_ERROR_TEXT:
            raise ValueError(
                f'error text must be printable ASCII of at most {MAX_ERROR_TEXT} bytes'
            )


Message: TypeAlias = Ping | Pong | SetAndPoll | VentAll | Readings | ErrorReport


def _body(message: Message) -> tuple[MessageType, bytes]:
    if isinstance(message, Ping):
        return MessageType.PING, b''
    if isinstance(message, VentAll):
        return MessageType.VENT_ALL, b''
    if isinstance(message, Pong):
        body = _PONG.pack(message.segment_count, message.max_pressure, message.host_timeout_ms)
        return MessageType.PONG, body
    if isinstance(message, SetAndPoll):
        parts = [bytes((len(message.setpoints),))]
        parts += [_SETPOINTS.pack(*values) for values in message.setpoints]
        return MessageType.SET_AND_POLL, b''.join(parts)
    if isinstance(message, Readings):
        parts = [
            _READINGS_HEAD.pack(message.device_time_ms, int(message.status), len(message.segments))
        ]
        parts += [_SAMPLE.pack(*s.counts, *s.pressures) for s in message.segments]
        return MessageType.READINGS, b''.join(parts)
    text = message.text.encode('ascii')
    return MessageType.ERROR, _ERROR_HEAD.pack(message.code, len(text)) + text


def encode_payload(message: Message) -> bytes:
    """Return the decoded frame of ``message``: header, body and CRC (before COBS)."""
    kind, body = _body(message)
    frame = _HEADER.pack(PROTOCOL_VERSION, kind, message.seq) + body
    return frame + _CRC.pack(crc16_ccitt_false(frame))


def encode(message: Message) -> bytes:
    """Return the wire bytes of ``message``: the COBS-encoded frame and its 0x00 delimiter."""
    return cobs_encode(encode_payload(message)) + b'\x00'


def _expect_length(body: bytes, size: int, kind: MessageType) -> None:
    if len(body) != size:
        raise FrameError(f'{kind.name} body of {len(body)} bytes, expected {size}')


def _segments_in(body: bytes, head: int, per_segment: int, kind: MessageType) -> int:
    """Read the segment count at ``body[head - 1]`` and check the body length it implies."""
    if len(body) < head:
        raise FrameError(f'{kind.name} body of {len(body)} bytes is too short')
    count = body[head - 1]
    if not 1 <= count <= MAX_SEGMENTS:
        raise FrameError(f'{kind.name} names {count} segments')
    _expect_length(body, head + count * per_segment, kind)
    return count


def decode_payload(frame: bytes | bytearray) -> Message:
    """Decode a frame after COBS (header, body, CRC); raise FrameError if it is not valid."""
    if len(frame) < _HEADER_AND_CRC:
        raise FrameError(f'frame of {len(frame)} bytes is shorter than header and CRC')
    if len(frame) > MAX_FRAME:
        raise FrameError(f'frame of {len(frame)} bytes exceeds {MAX_FRAME}')
    (expected,) = _CRC.unpack_from(frame, len(frame) - _CRC.size)
    if crc16_ccitt_false(frame[: -_CRC.size]) != expected:
        raise CrcError('CRC mismatch')
    version, kind_value, seq = _HEADER.unpack_from(frame)
    if version != PROTOCOL_VERSION:
        raise VersionError(f'protocol version {version}, expected {PROTOCOL_VERSION}')
    try:
        kind = MessageType(kind_value)
    except ValueError:
        raise FrameError(f'unknown message type {kind_value:#04x}') from None
    body = bytes(frame[_HEADER.size : -_CRC.size])
    try:
        return _decode_body(kind, seq, body)
    except ValueError as error:
        # A field the value types refuse (reserved status bits).
        if isinstance(error, FrameError):
            raise
        raise FrameError(f'{kind.name}: {error}') from None


def _decode_body(kind: MessageType, seq: int, body: bytes) -> Message:
    if kind is MessageType.PING:
        _expect_length(body, 0, kind)
        return Ping(seq)
    if kind is MessageType.VENT_ALL:
        _expect_length(body, 0, kind)
        return VentAll(seq)
    if kind is MessageType.PONG:
        _expect_length(body, _PONG.size, kind)
        segment_count, max_pressure, host_timeout_ms = _PONG.unpack(body)
        return Pong(seq, segment_count, max_pressure, host_timeout_ms)
    if kind is MessageType.SET_AND_POLL:
        count = _segments_in(body, 1, _SETPOINTS.size, kind)
        setpoints = tuple(
            tuple(_SETPOINTS.unpack_from(body, 1 + i * _SETPOINTS.size)) for i in range(count)
        )
        return SetAndPoll(seq, setpoints)
    if kind is MessageType.READINGS:
        count = _segments_in(body, _READINGS_HEAD.size, _SAMPLE.size, kind)
        device_time_ms, status, _ = _READINGS_HEAD.unpack_from(body)
        samples = []
        for i in range(count):
            values = _SAMPLE.unpack_from(body, _READINGS_HEAD.size + i * _SAMPLE.size)
            samples.append(SegmentSample(tuple(values[:6]), tuple(values[6:])))
        return Readings(seq, device_time_ms, Status(status), tuple(samples))
    if len(body) < _ERROR_HEAD.size:
        raise FrameError(f'ERROR body of {len(body)} bytes is too short')
    code, length = _ERROR_HEAD.unpack_from(body)
    _expect_length(body, _ERROR_HEAD.size + length, kind)
    # Whatever its text holds, an intact ERROR is a fault report and is never dropped for it.
    return ErrorReport(seq, code, escape_text(body[_ERROR_HEAD.size :]))


@dataclass
class DecoderCounters:
    """What a FrameDecoder has seen since it was made (reset() keeps these)."""

    #: Frames decoded into messages.
    frames: int = 0
    #: Frames whose CRC did not match (noise, truncation, garbage).
    crc_errors: int = 0
    #: Frames longer than MAX_ENCODED, discarded up to the next delimiter.
    oversize: int = 0
    #: Frames with an intact CRC but another protocol version.
    version_errors: int = 0
    #: Frames with invalid COBS, too short, an unknown type or a body of the wrong length.
    malformed: int = 0

    @property
    def dropped(self) -> int:
        """Frames received but not decoded, for any reason."""
        return self.crc_errors + self.oversize + self.version_errors + self.malformed


class FrameDecoder:
    """
    Split a byte stream at 0x00 delimiters and decode each frame; never raises on bad input.

    Bytes after the last delimiter are kept until the next call. A frame that grows past
    MAX_ENCODED is discarded up to the next delimiter, so the decoder always resynchronises at
    the first delimiter after any garbage. Empty frames (consecutive delimiters) are idle fill
    a sender may use to flush a receiver; they are neither decoded nor counted.
    """

    def __init__(self) -> None:
        self.counters = DecoderCounters()
        self._buffer = bytearray()
        self._discarding = False

    @property
    def pending(self) -> int:
        """Bytes of an unfinished frame held since the last delimiter."""
        return len(self._buffer)

    def reset(self) -> None:
        """Forget any unfinished frame (after reopening a port); counters are kept."""
        self._buffer.clear()
        self._discarding = False

    def feed(self, data: bytes | bytearray) -> list[Message]:
        """Consume ``data`` and return the messages of every frame it completes, in order."""
        messages: list[Message] = []
        chunk = bytes(data)
        start = 0
        while True:
            end = chunk.find(b'\x00', start)
            if end < 0:
                self._append(chunk, start, len(chunk))
                return messages
            self._append(chunk, start, end)
            self._finish_frame(messages)
            start = end + 1

    def _append(self, chunk: bytes, start: int, end: int) -> None:
        if self._discarding or start == end:
            return
        if len(self._buffer) + end - start > MAX_ENCODED:
            self.counters.oversize += 1
            self._buffer.clear()
            self._discarding = True
            return
        self._buffer += chunk[start:end]

    def _finish_frame(self, messages: list[Message]) -> None:
        if self._discarding:
            self._discarding = False
            return
        if not self._buffer:
            return
        encoded = bytes(self._buffer)
        self._buffer.clear()
        try:
            message = decode_payload(cobs_decode(encoded))
        except CrcError:
            self.counters.crc_errors += 1
        except VersionError:
            self.counters.version_errors += 1
        except FrameError:
            self.counters.malformed += 1
        else:
            self.counters.frames += 1
            messages.append(message)
