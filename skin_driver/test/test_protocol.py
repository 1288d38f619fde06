"""Serial protocol codec: CRC, COBS, message round trips, decoder robustness and fuzzing."""

from __future__ import annotations

import binascii
from dataclasses import dataclass
import random
import struct

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import pytest

from skin_driver import protocol
from skin_driver.protocol import (
    COUNT_FAILED,
    crc16_ccitt_false,
    ErrorReport,
    FrameDecoder,
    FrameError,
    MAX_ENCODED,
    MAX_ERROR_TEXT,
    MAX_SEGMENTS,
    Message,
    Ping,
    Pong,
    Readings,
    SegmentSample,
    SetAndPoll,
    Status,
    VentAll,
)

# --------------------------------------------------------------------------------------------
# CRC


def test_crc_check_value():
    # The catalogue check value of CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection).
    assert crc16_ccitt_false(b'123456789') == 0x29B1
    assert crc16_ccitt_false(b'') == 0xFFFF


def test_crc_matches_an_independent_implementation_and_chains():
    rng = random.Random(1)
    for _ in range(200):
        data = rng.randbytes(rng.randrange(0, 300))
        # binascii.crc_hqx is the same polynomial and no reflection; with init 0xFFFF it is
        # CRC-16/CCITT-FALSE, written independently of ours (C, in CPython).
        assert crc16_ccitt_false(data) == binascii.crc_hqx(data, 0xFFFF)
        cut = rng.randrange(0, len(data) + 1)
        assert crc16_ccitt_false(data[cut:], crc16_ccitt_false(data[:cut])) == (
            crc16_ccitt_false(data)
        )


# --------------------------------------------------------------------------------------------
# COBS

# The examples of the COBS article (Cheshire and Baker's encoding), without delimiter.
_RUN_254 = bytes(range(1, 255))
COBS_VECTORS = [
    (b'', b'\x01'),
    (b'\x00', b'\x01\x01'),
    (b'\x00\x00', b'\x01\x01\x01'),
    (b'\x00\x11\x00', b'\x01\x02\x11\x01'),
    (b'\x11\x22\x00\x33', b'\x03\x11\x22\x02\x33'),
    (b'\x11\x22\x33\x44', b'\x05\x11\x22\x33\x44'),
    (b'\x11\x00\x00\x00', b'\x02\x11\x01\x01\x01'),
    (_RUN_254, b'\xff' + _RUN_254),
    (b'\x00' + _RUN_254, b'\x01\xff' + _RUN_254),
    (bytes(range(1, 256)), b'\xff' + _RUN_254 + b'\x02\xff'),
    (bytes(range(2, 256)) + b'\x00', b'\xff' + bytes(range(2, 256)) + b'\x01\x01'),
    (bytes(range(3, 256)) + b'\x00\x01', b'\xfe' + bytes(range(3, 256)) + b'\x02\x01'),
]


@pytest.mark.parametrize(('data', 'encoded'), COBS_VECTORS)
def test_cobs_reference_vectors(data, encoded):
    assert protocol.cobs_encode(data) == encoded
    assert protocol.cobs_decode(encoded) == data


@pytest.mark.parametrize('size', [0, 1, 253, 254, 255, 256, 508, 509, 600])
@pytest.mark.parametrize('fill', [0x00, 0x01, 0xFF])
def test_cobs_runs_of_zeros_and_of_254_255_bytes(size, fill):
    data = bytes([fill]) * size
    encoded = protocol.cobs_encode(data)
    assert 0 not in encoded
    # Overhead: one code byte per started 254-byte run (zeros become code bytes themselves).
    assert len(encoded) <= size + 1 + size // 254
    assert protocol.cobs_decode(encoded) == data


def test_cobs_decodes_the_trailing_code_some_arduino_libraries_emit():
    # PacketSerial's encoder ends a final 254-byte run with an extra 0x01 code.
    assert protocol.cobs_decode(b'\xff' + _RUN_254 + b'\x01') == _RUN_254


@pytest.mark.parametrize(
    'bad',
    [b'', b'\x05\x11\x22', b'\x03\x11\x00', b'\x00', b'\x02\x11\x04\x01'],
    ids=['empty', 'overrun', 'zero-inside', 'zero-code', 'overrun-later'],
)
def test_cobs_rejects_malformed(bad):
    with pytest.raises(FrameError):
        protocol.cobs_decode(bad)


@given(st.binary(max_size=700))
def test_cobs_round_trip(data):
    encoded = protocol.cobs_encode(data)
    assert 0 not in encoded
    assert protocol.cobs_decode(encoded) == data


# --------------------------------------------------------------------------------------------
# Messages


def sample(base: int = 20000) -> SegmentSample:
    return SegmentSample(
        counts=(base, base + 1, base + 2, base + 3, base + 4, COUNT_FAILED),
        pressures=(0, 103421, 172369, -250),
    )


EVERY_MESSAGE: list[Message] = [
    Ping(0),
    Ping(0xFFFF),
    Pong(7, 1, 172369, 500),
    Pong(8, MAX_SEGMENTS, 0xFFFFFFFF, 0xFFFF),
    SetAndPoll(1, ((0, 1, 100000, 172369),)),
    SetAndPoll(2, tuple((i, 0, 0xFFFFFFFF, 0x00FF00FF) for i in range(MAX_SEGMENTS))),
    VentAll(3),
    Readings(4, 0, Status.NONE, (sample(),)),
    Readings(
        0xFFFF,
        0xFFFFFFFF,
        Status.WATCHDOG_VENTED | Status.SENSOR_FAULT,
        tuple(sample(i * 1000) for i in range(MAX_SEGMENTS)),
    ),
    Readings(5, 12, Status.VENTED | Status.CLAMPED | Status.REGULATOR_FAULT, (sample(),) * 2),
    ErrorReport(6, protocol.ErrorCode.SEGMENT_COUNT, 'expected 2 segments, got 1'),
    ErrorReport(0, protocol.ErrorCode.INTERNAL, ''),
    ErrorReport(9, 255, 'x' * MAX_ERROR_TEXT),
]


@pytest.mark.parametrize('message', EVERY_MESSAGE, ids=lambda m: type(m).__name__)
def test_every_message_round_trips(message):
    wire = protocol.encode(message)
    assert wire[-1] == 0 and 0 not in wire[:-1]
    assert len(wire) <= MAX_ENCODED + 1
    assert protocol.decode_payload(protocol.encode_payload(message)) == message
    decoder = FrameDecoder()
    assert decoder.feed(wire) == [message]
    assert decoder.counters.frames == 1 and decoder.counters.dropped == 0


def test_frame_sizes_are_those_documented():
    # docs/protocol.md: decoded sizes 6 (PING, VENT_ALL), 13 (PONG), 7 + 16 n (SET_AND_POLL),
    # 12 + 28 n (READINGS), 8 + text (ERROR); the largest READINGS still fits MAX_FRAME.
    assert len(protocol.encode_payload(Ping(1))) == 6
    assert len(protocol.encode_payload(VentAll(1))) == 6
    assert len(protocol.encode_payload(Pong(1, 1, 1, 1))) == 13
    for n in (1, 2, MAX_SEGMENTS):
        set_and_poll = SetAndPoll(1, ((1, 2, 3, 4),) * n)
        readings = Readings(1, 0, Status.NONE, (sample(),) * n)
        assert len(protocol.encode_payload(set_and_poll)) == 7 + 16 * n
        assert len(protocol.encode_payload(readings)) == 12 + 28 * n
    assert len(protocol.encode_payload(Readings(1, 0, Status.NONE, (sample(),) * 8))) == 236
    assert len(protocol.encode_payload(ErrorReport(1, 1, 'abc'))) == 11


def test_documented_example_frames():
    # The hex examples of docs/protocol.md: firmware authors check their encoder against them.
    set_and_poll = SetAndPoll(0x0102, ((100000, 0, 0, 172369),))
    assert protocol.encode_payload(set_and_poll).hex(' ') == (
        '01 02 02 01 01 a0 86 01 00 00 00 00 00 00 00 00 00 51 a1 02 00 b9 9d'
    )
    assert protocol.encode(set_and_poll).hex(' ') == (
        '09 01 02 02 01 01 a0 86 01 01 01 01 01 01 01 01 01 04 51 a1 02 03 b9 9d 00'
    )
    readings = Readings(
        0x0102,
        1000,
        Status.SENSOR_FAULT,
        (SegmentSample((20450, 20960, 21300, 21610, 30010, COUNT_FAILED), (99950, 0, 0, 0)),),
    )
    assert protocol.encode_payload(readings).hex(' ') == (
        '01 82 02 01 e8 03 00 00 08 01 e2 4f e0 51 34 53 6a 54 3a 75 ff ff 6e 86 01 00 '
        '00 00 00 00 00 00 00 00 00 00 00 00 0a e4'
    )
    assert protocol.encode(readings).hex(' ') == (
        '07 01 82 02 01 e8 03 01 12 08 01 e2 4f e0 51 34 53 6a 54 3a 75 ff ff 6e 86 01 01 '
        '01 01 01 01 01 01 01 01 01 01 01 03 0a e4 00'
    )
    assert protocol.encode(Ping(0x0102)).hex(' ') == '07 01 01 02 01 07 b3 00'
    assert protocol.encode(Pong(0x0102, 1, 172369, 500)).hex(' ') == (
        '09 01 81 02 01 01 51 a1 02 05 f4 01 af 29 00'
    )
    assert protocol.encode(VentAll(0x0103)).hex(' ') == '07 01 03 03 01 56 ee 00'
    error = ErrorReport(0x0102, protocol.ErrorCode.SEGMENT_COUNT, 'serving 1 segments, got 2')
    assert protocol.encode(error).hex(' ') == (
        '22 01 ee 02 01 02 19 73 65 72 76 69 6e 67 20 31 20 73 65 67 6d 65 6e 74 73 '
        '2c 20 67 6f 74 20 32 2f 86 00'
    )


@pytest.mark.parametrize(
    'build',
    [
        lambda: Ping(-1),
        lambda: Ping(0x10000),
        lambda: SetAndPoll(1, ()),
        lambda: SetAndPoll(1, ((0, 0, 0, 0),) * (MAX_SEGMENTS + 1)),
        lambda: SetAndPoll(1, ((0, 0, 0),)),
        lambda: SetAndPoll(1, ((0, 0, 0, -1),)),
        lambda: SetAndPoll(1, ((0, 0, 0, 2**32),)),
        lambda: SetAndPoll(1, ((0, 0, 0, 1.5),)),
        lambda: SetAndPoll(1, ((0, 0, 0, True),)),
        lambda: SegmentSample((0,) * 6, (0, 0, 0, 2**31)),
        lambda: SegmentSample((0,) * 5 + (0x10000,), (0,) * 4),
        lambda: Readings(1, 2**32, Status.NONE, (sample(),)),
        lambda: Readings(1, 0, Status(0x80), (sample(),)),
        lambda: Pong(1, 0, 0, 0),
        lambda: ErrorReport(1, 256, ''),
        lambda: ErrorReport(1, 1, 'x' * (MAX_ERROR_TEXT + 1)),
        lambda: ErrorReport(1, 1, 'kPa \N{GREEK SMALL LETTER MU}'),
        lambda: ErrorReport(1, 1, 'ok\n[ERROR] forged line'),
        lambda: ErrorReport(1, 1, '\x1b[2J'),
        lambda: ErrorReport(1, 1, 'del \x7f'),
    ],
)
def test_messages_refuse_values_the_wire_cannot_carry(build):
    with pytest.raises(ValueError):
        build()


def crc_valid_frame(body: bytes) -> bytes:
    """COBS-encode ``body`` with a correct CRC, without checking that it is a valid message."""
    return protocol.cobs_encode(body + struct.pack('<H', crc16_ccitt_false(body))) + b'\x00'


@pytest.mark.parametrize(
    ('body', 'counter'),
    [
        (b'\x02\x01\x00\x00', 'version_errors'),  # version 2
        (b'\x01\x7f\x00\x00', 'malformed'),  # unknown type
        (b'\x01\x01\x00\x00\x00', 'malformed'),  # PING with a body
        (b'\x01\x02\x00\x00\x01' + b'\x00' * 15, 'malformed'),  # one set point short
        (b'\x01\x02\x00\x00\x00', 'malformed'),  # zero segments
        (b'\x01\x02\x00\x00\x09' + b'\x00' * 144, 'malformed'),  # nine segments
        (b'\x01\x82\x00\x00' + b'\x00' * 4 + b'\x80\x01' + b'\x00' * 28, 'malformed'),  # status
        (b'\x01\xee\x00\x00\x01\x05abc', 'malformed'),  # text length beyond the frame
        (b'\x01\x81', 'malformed'),  # too short for header and CRC
    ],
)
def test_decoder_counts_frames_with_a_valid_crc_but_an_invalid_message(body, counter):
    decoder = FrameDecoder()
    assert decoder.feed(crc_valid_frame(body) + protocol.encode(Ping(5))) == [Ping(5)]
    assert getattr(decoder.counters, counter) == 1
    assert decoder.counters.dropped == 1 and decoder.counters.frames == 1


def error_frame(text: bytes, code: int = 4) -> bytes:
    """An ERROR frame with any text bytes: ones ErrorReport refuses to build, as a device may."""
    return crc_valid_frame(b'\x01\xee\x07\x00' + bytes((code, len(text))) + text)


@pytest.mark.parametrize(
    ('text', 'shown'),
    [
        (b'regulator 3 refused', 'regulator 3 refused'),
        # Line and terminal forgery: every byte outside printable ASCII comes out as \xNN.
        (
            b'ok\r\n[ERROR] [driver]: forged\x1b[2J\x07',
            'ok\\x0d\\x0a[ERROR] [driver]: forged\\x1b[2J\\x07',
        ),
        (b'\x00\x7f\x80\xb5\xff', '\\x00\\x7f\\x80\\xb5\\xff'),  # not ASCII: kept, escaped
        (b'\\x41 stays as sent', '\\x41 stays as sent'),
        (b'\n' * 64, '\\x0a' * 16),  # escapes count towards the bound
        (b'x' * 200, 'x' * MAX_ERROR_TEXT),  # longer than a device may send: cut, not dropped
    ],
)
def test_error_text_is_made_printable_and_bounded_where_it_is_decoded(text, shown):
    decoder = FrameDecoder()
    (report,) = decoder.feed(error_frame(text))
    assert report == ErrorReport(7, 4, shown)
    assert decoder.counters.dropped == 0
    assert report.text.isprintable() and report.text.isascii()
    assert len(report.text) <= MAX_ERROR_TEXT
    # What was decoded is a valid message that re-encodes to itself (the escape is idempotent).
    assert protocol.decode_payload(protocol.encode_payload(report)) == report


def test_decoder_drops_a_crc_error_and_keeps_the_next_frame():
    wire = bytearray(protocol.encode(Readings(1, 2, Status.NONE, (sample(),))))
    wire[10] ^= 0x04
    decoder = FrameDecoder()
    assert decoder.feed(bytes(wire) + protocol.encode(VentAll(2))) == [VentAll(2)]
    assert decoder.counters.crc_errors == 1


def test_decoder_discards_oversize_frames_up_to_the_next_delimiter():
    decoder = FrameDecoder()
    # One byte over the bound is oversize; exactly MAX_ENCODED is a frame (here a corrupt one).
    decoder.feed(b'\x7f' * (MAX_ENCODED + 1) + b'\x00')
    assert decoder.counters.oversize == 1 and decoder.counters.dropped == 1
    decoder.feed(b'\x7f' * MAX_ENCODED + b'\x00')
    assert decoder.counters.oversize == 1 and decoder.counters.malformed == 1
    # Fed in pieces, a long run is dropped as soon as it passes the bound, not kept in memory.
    assert decoder.feed(b'\x7f' * 200) == []
    assert decoder.pending == 200
    assert decoder.feed(b'\x7f' * 56) == []
    assert decoder.pending == 0 and decoder.counters.oversize == 2
    assert decoder.feed(b'\x01' * 5000) == []
    assert decoder.pending == 0
    assert decoder.feed(b'\x00' + protocol.encode(Ping(3))) == [Ping(3)]
    assert decoder.counters.oversize == 2 and decoder.counters.dropped == 3


def test_decoder_holds_a_partial_frame_across_feeds_and_ignores_idle_delimiters():
    wire = protocol.encode(Pong(1, 2, 172369, 500))
    decoder = FrameDecoder()
    for byte in wire[:-1]:
        assert decoder.feed(bytes([byte])) == []
    assert decoder.pending == len(wire) - 1
    assert decoder.feed(b'\x00\x00\x00') == [Pong(1, 2, 172369, 500)]
    assert decoder.counters.dropped == 0
    # reset() forgets a partial frame (a reopened port) but keeps the counters.
    decoder.feed(wire[:5])
    decoder.reset()
    assert decoder.pending == 0
    assert decoder.feed(wire) == [Pong(1, 2, 172369, 500)]
    assert decoder.counters.frames == 2 and decoder.counters.dropped == 0


# --------------------------------------------------------------------------------------------
# Fuzzing


def random_message(rng: random.Random) -> Message:
    seq = rng.randrange(0x10000)
    n = rng.randint(1, MAX_SEGMENTS)
    kind = rng.randrange(6)
    if kind == 0:
        return Ping(seq)
    if kind == 1:
        return VentAll(seq)
    if kind == 2:
        return Pong(seq, n, rng.randrange(2**32), rng.randrange(2**16))
    if kind == 3:
        return SetAndPoll(
            seq, tuple(tuple(rng.randrange(2**18) for _ in range(4)) for _ in range(n))
        )
    if kind == 4:
        segments = tuple(
            SegmentSample(
                tuple(rng.choice((rng.randrange(2**16), COUNT_FAILED)) for _ in range(6)),
                tuple(rng.randrange(-(2**31), 2**31) for _ in range(4)),
            )
            for _ in range(n)
        )
        return Readings(seq, rng.randrange(2**32), Status(rng.randrange(32)), segments)
    text = ''.join(chr(rng.randrange(32, 127)) for _ in range(rng.randrange(MAX_ERROR_TEXT + 1)))
    return ErrorReport(seq, rng.randrange(256), text)


def mutate(rng: random.Random, wire: bytes, other: bytes) -> bytes:
    """Corrupt an encoded frame the ways a serial line does; the result is neither frame."""
    while True:
        data = bytearray(wire)
        kind = rng.randrange(8)
        if kind == 0:  # noise: one to three bit errors, the delimiter included
            for _ in range(rng.randint(1, 3)):
                data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        elif kind == 1:  # a burst: one or two adjacent bytes replaced
            at = rng.randrange(len(data))
            for i in range(at, min(at + rng.randint(1, 2), len(data))):
                data[i] = rng.randrange(256)
        elif kind == 2:  # glitch: bytes inserted (after the delimiter they would not corrupt it)
            at = rng.randrange(len(data))
            data[at:at] = rng.randbytes(rng.randint(1, 4))
        elif kind == 3:  # overrun: bytes lost
            at = rng.randrange(len(data))
            del data[at : at + rng.randint(1, 4)]
        elif kind == 4:  # the sender reset or the cable was pulled mid-frame
            data = data[: rng.randrange(1, len(data))]
        elif kind == 5:  # the tail of one frame and the head of the next were lost
            data = data[: rng.randrange(1, len(data))] + other[rng.randrange(len(other)) :]
        elif kind == 6:  # two bytes transposed
            at = rng.randrange(len(data) - 1)
            data[at], data[at + 1] = data[at + 1], data[at]
        else:  # a frame of the right length whose bytes are all random
            data = bytearray(rng.randbytes(len(data) - 1)) + b'\x00'
        # A splice of frames with a common head can reproduce the other frame exactly.
        if bytes(data) not in (wire, other):
            return bytes(data)


def garbage(rng: random.Random) -> bytes:
    """Line noise, a bootloader banner, random frames, frames of another version or type."""
    kind = rng.randrange(5)
    if kind == 0:
        return rng.randbytes(rng.randint(1, 40))
    if kind == 1:  # long runs without a delimiter: some exceed MAX_ENCODED
        return bytes(rng.randrange(1, 256) for _ in range(rng.randint(100, 700)))
    if kind == 2:
        return b'\r\nArduino bridge booting...\r\n'
    if kind == 3:  # a random frame, its CRC random too
        body = bytes([1, rng.randrange(256)]) + rng.randbytes(rng.randint(2, 240))
        return protocol.cobs_encode(body) + b'\x00'
    # A correct CRC over a header no receiver of version 1 may accept.
    known_types = {int(kind) for kind in protocol.MessageType}
    if rng.random() < 0.5:
        header = bytes([rng.choice([v for v in range(256) if v != 1]), rng.randrange(256)])
    else:
        header = bytes([1, rng.choice([t for t in range(256) if t not in known_types])])
    return crc_valid_frame(header + rng.randbytes(rng.randint(2, 200)))


@dataclass
class Item:
    wire: bytes
    #: The message when the frame is sent intact, None for corruption.
    message: Message | None
    #: Messages whose frames went into a corruption (an insertion may leave one whole).
    sources: tuple[Message, ...] = ()


def check_stream(items: list[Item], chunk_sizes: list[int]) -> FrameDecoder:
    """Feed ``items`` in chunks and check what the decoder accepted against what was sent.

    Oracle: cut the stream at every 0x00. The decoder must return exactly the messages whose
    encoding is one of those pieces, in order: nothing else (no corrupted frame accepted, not
    even one whose damage only moved bytes around), and every such frame: after any garbage,
    the first delimiter resynchronises, so an intact frame is lost only when it is glued to a
    corruption that lacks its delimiter.
    """
    stream = b''.join(item.wire for item in items) + b'\x00'
    decoder = FrameDecoder()
    accepted: list[Message] = []
    offset = 0
    index = 0
    while offset < len(stream):
        size = chunk_sizes[index % len(chunk_sizes)]
        accepted += decoder.feed(stream[offset : offset + size])
        offset += size
        index += 1
    assert decoder.pending == 0
    known = {}
    for item in items:
        for message in (item.message, *item.sources):
            if message is not None:
                known[protocol.encode(message)[:-1]] = message
    expected = [known[piece] for piece in stream.split(b'\x00') if piece in known]
    assert accepted == expected
    assert decoder.counters.frames == len(accepted)
    # By name too: every intact frame that follows a delimiter is among the accepted ones.
    after_delimiter = [
        item.message
        for previous, item in zip([Item(b'\x00', None), *items], items, strict=False)
        if item.message is not None and previous.wire[-1:] == b'\x00'
    ]
    assert len(after_delimiter) <= len(accepted)
    assert set(after_delimiter) <= set(accepted)
    return decoder


def make_items(rng: random.Random, corrupt: int) -> list[Item]:
    items: list[Item] = []
    made = 0
    while made < corrupt:
        message = random_message(rng)
        wire = protocol.encode(message)
        roll = rng.random()
        if roll < 0.4:
            items.append(Item(wire, message))
        elif roll < 0.85:
            other = random_message(rng)
            items.append(Item(mutate(rng, wire, protocol.encode(other)), None, (message, other)))
            made += 1
        else:
            items.append(Item(garbage(rng), None))
            made += 1
    return items


@pytest.mark.parametrize('seed', [11, 12, 13, 14])
def test_fuzz_seeded_random_and_mutated_frames(seed):
    # Four seeds of 25,000 corrupt frames each (100,000 in all), with intact frames between.
    rng = random.Random(seed)
    items = make_items(rng, 25_000)
    sizes = [rng.choice((1, 2, 3, rng.randint(1, 64), rng.randint(1, 600))) for _ in range(997)]
    decoder = check_stream(items, sizes)
    intact = sum(item.message is not None for item in items)
    # Most intact frames survive: only those glued to an unterminated corruption are lost.
    assert decoder.counters.frames > 0.7 * intact
    assert decoder.counters.dropped > 0.5 * (len(items) - intact)
    assert decoder.counters.crc_errors and decoder.counters.oversize
    assert decoder.counters.malformed and decoder.counters.version_errors


@st.composite
def corrupted_streams(draw: st.DrawFn) -> tuple[list[Item], list[int]]:
    rng = random.Random(draw(st.integers(0, 2**32)))
    items = make_items(rng, draw(st.integers(1, 40)))
    # Raw bytes hypothesis chooses (and shrinks) as extra garbage at a chosen place.
    junk = draw(st.binary(max_size=300))
    items.insert(draw(st.integers(0, len(items))), Item(junk, None))
    sizes = draw(st.lists(st.integers(1, 300), min_size=1, max_size=20))
    return items, sizes


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(corrupted_streams())
def test_fuzz_hypothesis_streams(case):
    items, sizes = case
    check_stream(items, sizes)


@settings(max_examples=500, deadline=None)
@given(st.lists(st.binary(max_size=400), max_size=10))
def test_feed_never_raises_on_arbitrary_bytes(chunks):
    decoder = FrameDecoder()
    for chunk in chunks:
        for message in decoder.feed(chunk):
            # Whatever random bytes decoded to is a valid message that re-encodes to itself.
            assert protocol.decode_payload(protocol.encode_payload(message)) == message
    assert decoder.feed(b'\x00' + protocol.encode(Ping(1))) == [Ping(1)]
