"""A cable between two test hosts with netem's faults, in user space: delay, jitter, loss, more."""

# This machine's kernel has no netem qdisc (skin_testing.netns.netem_missing), so the link of
# split hosts can run through a third namespace where this process bridges two veth ends at layer
# 2: every Ethernet frame read from one end (an AF_PACKET socket) is written to the other after a
# delay drawn as netem draws it (normal, mean ``delay``, deviation ``jitter``, never negative),
# unless it is lost; ``reorder`` % go out at once (netem's reordering: ahead of the delayed ones),
# ``duplicate`` % twice. A partition drops everything. Faults are set per direction by lines on
# stdin; ``stats`` prints the counts as one JSON line. Frames keep their order when jitter is 0.
#
# Usage (inside the wire namespace): python -m skin_testing.wire ROBOT_IF BASE_IF [SEED]
#   stdin: 'set robot|base|both delay=MS jitter=MS loss=PCT reorder=PCT duplicate=PCT'
#          'partition on|off', 'stats', 'quit'. Each answered with one JSON line on stdout.

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
import heapq
import json
import random
import selectors
import socket
import struct
import sys
import time
from typing import Any

#: Every protocol (linux/if_ether.h ETH_P_ALL), and the packet type of a frame this socket sent.
ETH_P_ALL = 0x0003
PACKET_OUTGOING = 4
#: Frame buffer: a jumbo frame's worth (the veth's MTU is 1500).
FRAME = 65536
#: The ancillary data that says a frame's checksum is left to the hardware (a veth's offload).
SOL_PACKET = 263
PACKET_AUXDATA = 8
TP_STATUS_CSUMNOTREADY = 1 << 3


@dataclass(frozen=True)
class Faults:
    """What one direction of the wire does to its frames: ms and percent, as netem takes them."""

    delay: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    reorder: float = 0.0
    duplicate: float = 0.0

    def __post_init__(self) -> None:
        for name in ('delay', 'jitter'):
            if not 0.0 <= getattr(self, name) <= 10_000.0:
                raise ValueError(f'{name}: expected 0..10000 ms, got {getattr(self, name)}')
        for name in ('loss', 'reorder', 'duplicate'):
            if not 0.0 <= getattr(self, name) <= 100.0:
                raise ValueError(f'{name}: expected 0..100 %, got {getattr(self, name)}')


@dataclass
class Direction:
    """One way along the wire: its faults and what they did."""

    faults: Faults = field(default_factory=Faults)
    received: int = 0
    sent: int = 0
    lost: int = 0
    partitioned: int = 0
    duplicated: int = 0
    reordered: int = 0

    def counts(self) -> dict[str, int]:
        return {k: v for k, v in asdict(self).items() if k != 'faults'}


def fix_checksum(frame: bytearray) -> None:
    """
    Clear the UDP checksum of an IPv4 frame whose checksum the sender left to its 'hardware'.

    A veth offloads it: the frame read here carries a partial sum, which the receiving stack,
    seeing a frame from a packet socket, would check and drop. IPv4 allows a UDP checksum of 0
    (none), which it accepts; nothing else is changed.
    """
    if len(frame) < 14 + 20 + 8 or frame[12:14] != b'\x08\x00':
        return
    header = (frame[14] & 0x0F) * 4
    if frame[23] == 17 and len(frame) >= 14 + header + 8:  # UDP
        frame[14 + header + 6:14 + header + 8] = b'\x00\x00'


def _packet_socket(interface: str) -> socket.socket:
    sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
    sock.setsockopt(SOL_PACKET, PACKET_AUXDATA, 1)
    sock.bind((interface, 0))
    sock.setblocking(False)
    return sock


class Wire:
    """The two ends and the frames in flight between them, sent when due."""

    def __init__(self, sockets: Mapping[str, Any], seed: int) -> None:
        """``sockets``: the 'robot' and 'base' ends (``open`` makes them; a test, stand-ins)."""
        self.random = random.Random(seed)
        self.sockets = dict(sockets)
        # A frame read at the robot's end travels towards the base: direction 'robot'.
        self.directions = {'robot': Direction(), 'base': Direction()}
        self.partitioned = False
        self._flight: list[tuple[float, int, str, bytes]] = []
        self._order = 0

    @classmethod
    def open(cls, robot_if: str, base_if: str, seed: int) -> Wire:
        """Open the wire between two interfaces of this namespace (AF_PACKET sockets: root)."""
        return cls({'robot': _packet_socket(robot_if), 'base': _packet_socket(base_if)}, seed)

    def command(self, line: str) -> dict[str, object]:
        """Apply one control line; return the answer (the counts, or an error naming the field)."""
        words = line.split()
        if not words:
            return {'error': 'empty command'}
        try:
            if words[0] == 'set' and len(words) >= 2 and words[1] in ('robot', 'base', 'both'):
                values: dict[str, float] = {}
                for word in words[2:]:
                    name, _, text = word.partition('=')
                    if name not in Faults.__dataclass_fields__:
                        raise ValueError(f'{name}: not a fault (delay, jitter, loss, reorder, '
                                         'duplicate)')
                    values[name] = float(text)
                for side in ('robot', 'base') if words[1] == 'both' else (words[1],):
                    self.directions[side].faults = replace(Faults(), **values)
            elif words[0] == 'partition' and words[1:] in (['on'], ['off']):
                self.partitioned = words[1] == 'on'
            elif words[0] not in ('stats', 'quit'):
                raise ValueError(f'unknown command {line.strip()!r}')
        except ValueError as error:
            return {'error': str(error)}
        return {'partitioned': self.partitioned, 'in_flight': self.in_flight,
                **{side: {**d.counts(), **asdict(d.faults)}
                   for side, d in self.directions.items()}}

    def receive(self, side: str) -> None:
        sock = self.sockets[side]
        while True:
            try:
                data, ancillary, _, address = sock.recvmsg(FRAME, socket.CMSG_SPACE(64))
            except BlockingIOError:
                return
            if address[2] == PACKET_OUTGOING:
                continue  # what this wire wrote itself
            frame = bytearray(data)
            for level, kind, payload in ancillary:
                if level == SOL_PACKET and kind == PACKET_AUXDATA:
                    status = struct.unpack_from('I', payload)[0]
                    if status & TP_STATUS_CSUMNOTREADY:
                        fix_checksum(frame)
            self.carry(side, bytes(frame))

    def carry(self, side: str, frame: bytes) -> None:
        """Take one frame read at ``side``'s end: lose it, or schedule it (and its copy)."""
        direction = self.directions[side]
        faults = direction.faults
        direction.received += 1
        if self.partitioned:
            direction.partitioned += 1
            return
        chance = self.random.random
        if faults.loss and chance() * 100.0 < faults.loss:
            direction.lost += 1
            return
        copies = 1
        if faults.duplicate and chance() * 100.0 < faults.duplicate:
            copies = 2
            direction.duplicated += 1
        now = time.monotonic()
        for _ in range(copies):
            delay = 0.0
            if faults.reorder and chance() * 100.0 < faults.reorder:
                direction.reordered += 1
            elif faults.delay or faults.jitter:
                delay = max(0.0, self.random.gauss(faults.delay, faults.jitter)) * 1e-3
            self._order += 1
            heapq.heappush(self._flight, (now + delay, self._order, side, frame))

    def send_due(self, now: float | None = None) -> float | None:
        """Send every frame due now; return s until the next one (None: nothing in flight)."""
        now = time.monotonic() if now is None else now
        while self._flight and self._flight[0][0] <= now:
            _, _, side, frame = heapq.heappop(self._flight)
            out = self.sockets['base' if side == 'robot' else 'robot']
            try:
                out.send(frame)
                self.directions[side].sent += 1
            except (BlockingIOError, OSError):
                self.directions[side].lost += 1  # the far end is down (a link set down)
        return self._flight[0][0] - now if self._flight else None

    @property
    def in_flight(self) -> int:
        return len(self._flight)


def main(argv: list[str]) -> int:
    if len(argv) not in (2, 3):
        print('usage: python -m skin_testing.wire ROBOT_IF BASE_IF [SEED]', file=sys.stderr)
        return 2
    wire = Wire.open(argv[0], argv[1], int(argv[2]) if len(argv) == 3 else 0)
    selector = selectors.DefaultSelector()
    for side, sock in wire.sockets.items():
        selector.register(sock, selectors.EVENT_READ, side)
    selector.register(sys.stdin, selectors.EVENT_READ, 'control')
    print(json.dumps({'ready': True}), flush=True)
    timeout: float | None = None
    while True:
        for key, _ in selector.select(timeout):
            if key.data == 'control':
                line = sys.stdin.readline()
                if not line or line.strip() == 'quit':
                    print(json.dumps(wire.command('stats')), flush=True)
                    return 0
                print(json.dumps(wire.command(line)), flush=True)
            else:
                wire.receive(key.data)
        timeout = wire.send_due()


if __name__ == '__main__':
    raise SystemExit(main(sys.argv[1:]))
