"""
A bridge twin whose line picks up garbage on a signal: serial noise for the reliability test.

Run as a script by graph tests: ``python noisy_device.py LINK SEED``. It serves the protocol of
docs/protocol.md from a skin_sim plant like ``skin_driver device``. On SIGUSR1 it starts a short
burst (BURST s): before every answer a seeded random run of bytes (ending in a frame delimiter,
as line noise between frames does) and every fourth answer with one byte flipped, so frames are
dropped and resent but never three in a row. On SIGUSR2 it starts a long burst (OUTAGE s): only
garbage, no answer at all, as a line that has gone bad. It prints BURST_START/BURST_END and
VENT_ALL (when the host vents) on stdout.
"""

from __future__ import annotations

import os
from pathlib import Path
import random
import select
import signal
import sys
import time

from skin_driver import protocol
from skin_driver.device import Bridge, Firmware, PseudoTerminal
from skin_model.config import load_experiment
from skin_sim.plant import Plant

BURST = 1.0  # s
OUTAGE = 1.0  # s


def main() -> int:
    link, seed = Path(sys.argv[1]), int(sys.argv[2])
    rng = random.Random(seed)
    stop_read, stop_write = os.pipe()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: os.write(stop_write, b'\x00'))
    burst: dict[str, float | str] = {'until': 0.0, 'kind': ''}

    def start(kind: str) -> None:
        burst['until'] = time.monotonic() + (BURST if kind == 'short' else OUTAGE)
        burst['kind'] = kind
        os.write(stop_write, b'\x01')  # wake the loop

    signal.signal(signal.SIGUSR1, lambda signum, frame: start('short'))
    signal.signal(signal.SIGUSR2, lambda signum, frame: start('long'))
    bridge = Bridge(Plant.from_experiment(load_experiment(''), 5), Firmware(), time.monotonic())
    pty = PseudoTerminal(link)
    watcher = protocol.FrameDecoder()
    answers = 0
    in_burst = False
    print(pty.path, flush=True)
    try:
        while True:
            now = time.monotonic()
            ready, _, _ = select.select([pty.master, stop_read], [], [],
                                        max(bridge.next_wakeup(now) - now, 0.0))
            now = time.monotonic()
            if stop_read in ready:
                if b'\x00' in os.read(stop_read, 64):
                    return 0
            active = now < float(burst['until'])
            if active != in_burst:
                in_burst = active
                print('BURST_START' if active else 'BURST_END', flush=True)
            if pty.master in ready:
                try:
                    data = os.read(pty.master, 4096)
                except BlockingIOError:
                    data = b''
                for message in watcher.feed(data):
                    if isinstance(message, protocol.VentAll):
                        print('VENT_ALL', flush=True)
                reply = bridge.receive(data, now)
                if reply and active:
                    noise = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
                    if burst['kind'] == 'long':
                        reply = noise  # the answer is lost in the noise
                    else:
                        answers += 1
                        if answers % 4 == 1:
                            flipped = bytearray(reply)
                            flipped[rng.randrange(len(flipped) - 1)] ^= 1 << rng.randrange(8)
                            reply = bytes(flipped)
                        reply = noise + b'\x00' + reply
                if reply:
                    pty.write(reply)
            bridge.tick(now)
    finally:
        bridge.shutdown()
        pty.close()


if __name__ == '__main__':
    sys.exit(main())
