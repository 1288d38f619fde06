"""
A bridge twin whose line picks up garbage on a signal: serial noise for the reliability test.

Run as a script by graph tests: ``python -m skin_testing.devices.noisy LINK SEED``. It serves the
protocol of docs/protocol.md from a skin_sim plant like ``skin_driver device``. On SIGUSR1 it
starts a short burst (BURST s): before every answer a seeded random run of bytes (ending in a
frame delimiter, as line noise between frames does) and every fourth answer with one byte
flipped, so frames are dropped and resent but never three in a row. On SIGUSR2 it starts a long
burst (OUTAGE s): only garbage, no answer at all, as a line that has gone bad. It prints
BURST_START/BURST_END and VENT_ALL (when the host vents) on stdout.
"""

from __future__ import annotations

from pathlib import Path
import random
import signal
import sys
import time

from skin_driver import protocol
from skin_driver.protocol import Message
from skin_testing.devices import PtyDevice, run, twin_bridge

BURST = 1.0  # s
OUTAGE = 1.0  # s


class NoisyLine:
    """The noise on the line: the bursts started by signals, and the answers they garble."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)
        self.until = 0.0
        self.kind = ''
        self.answers = 0
        self.shown = False  # whether BURST_START was printed and BURST_END not yet

    def start(self, kind: str) -> None:
        self.until = time.monotonic() + (BURST if kind == 'short' else OUTAGE)
        self.kind = kind

    def show(self, now: float) -> None:
        """Print BURST_START or BURST_END when a burst began or ended."""
        active = now < self.until
        if active != self.shown:
            self.shown = active
            print('BURST_START' if active else 'BURST_END', flush=True)

    def garble(self, answer: bytes) -> bytes:
        """Return what reaches the host of ``answer`` sent now."""
        if not answer or time.monotonic() >= self.until:
            return answer
        rng = self.rng
        noise = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
        if self.kind == 'long':
            return noise  # the answer is lost in the noise
        self.answers += 1
        if self.answers % 4 == 1:
            flipped = bytearray(answer)
            flipped[rng.randrange(len(flipped) - 1)] ^= 1 << rng.randrange(8)
            answer = bytes(flipped)
        return noise + b'\x00' + answer


def main() -> int:
    link, seed = Path(sys.argv[1]), int(sys.argv[2])
    line = NoisyLine(seed)
    bridge = twin_bridge(5)

    def reply(message: Message) -> bytes:
        if isinstance(message, protocol.VentAll):
            print('VENT_ALL', flush=True)
        return line.garble(bridge.answer(message, time.monotonic()))

    device = PtyDevice(reply, link=link, bridge=bridge, tick=line.show)

    def burst(kind: str) -> None:
        line.start(kind)
        device.wake()  # BURST_START now, not at the loop's next pass

    signal.signal(signal.SIGUSR1, lambda signum, frame: burst('short'))
    signal.signal(signal.SIGUSR2, lambda signum, frame: burst('long'))
    return run(device)


if __name__ == '__main__':
    sys.exit(main())
