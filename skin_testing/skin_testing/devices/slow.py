"""
A bridge twin that answers every request late, and says on stdout when the host vents.

Run as a script by graph tests: ``python slow_device.py LINK DELAY``. It serves the protocol of
docs/protocol.md from a skin_sim plant like ``skin_driver device``, but holds each answer for
DELAY s, as a device on a congested bus would, and prints ``VENT_ALL`` for every VENT_ALL frame
it receives, so a test can tell that the host's last word was a vent.
"""

from __future__ import annotations

import os
from pathlib import Path
import select
import signal
import sys
import time

from skin_driver import protocol
from skin_driver.device import Bridge, Firmware, PseudoTerminal
from skin_model.config import load_experiment
from skin_sim.plant import Plant


def main() -> int:
    link, delay = Path(sys.argv[1]), float(sys.argv[2])
    stop_read, stop_write = os.pipe()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: os.write(stop_write, b'\x00'))
    bridge = Bridge(Plant.from_experiment(load_experiment(''), 1), Firmware(), time.monotonic())
    pty = PseudoTerminal(link)
    watcher = protocol.FrameDecoder()
    pending: list[tuple[float, bytes]] = []  # (due, reply)
    print(pty.path, flush=True)
    try:
        while True:
            now = time.monotonic()
            due = min([d for d, _ in pending] + [bridge.next_wakeup(now)])
            ready, _, _ = select.select([pty.master, stop_read], [], [], max(due - now, 0.0))
            if stop_read in ready:
                return 0
            now = time.monotonic()
            if pty.master in ready:
                try:
                    data = os.read(pty.master, 4096)
                except BlockingIOError:
                    data = b''
                for message in watcher.feed(data):
                    if isinstance(message, protocol.VentAll):
                        print('VENT_ALL', flush=True)
                reply = bridge.receive(data, now)
                if reply:
                    pending.append((now + delay, reply))
            for item in [p for p in pending if p[0] <= now]:
                pending.remove(item)
                pty.write(item[1])
            bridge.tick(now)
    finally:
        bridge.shutdown()
        pty.close()


if __name__ == '__main__':
    sys.exit(main())
