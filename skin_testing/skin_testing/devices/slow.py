"""
A bridge twin that answers every request late, and says on stdout when the host vents.

Run as a script by graph tests: ``python -m skin_testing.devices.slow LINK DELAY``. It serves the
protocol of docs/protocol.md from a skin_sim plant like ``skin_driver device``, but holds each
answer for DELAY s, as a device on a congested bus would, and prints ``VENT_ALL`` for every
VENT_ALL frame it receives, so a test can tell that the host's last word was a vent.
"""

from __future__ import annotations

from pathlib import Path
import sys
import time

from skin_driver import protocol
from skin_driver.protocol import Message
from skin_testing.devices import PtyDevice, run, twin_bridge


def main() -> int:
    link, delay = Path(sys.argv[1]), float(sys.argv[2])
    bridge = twin_bridge(1)

    def reply(message: Message) -> None:
        if isinstance(message, protocol.VentAll):
            print('VENT_ALL', flush=True)
        now = time.monotonic()
        answer = bridge.answer(message, now)
        if answer:
            device.send_at(now + delay, answer)

    device = PtyDevice(reply, link=link, bridge=bridge)
    return run(device)


if __name__ == '__main__':
    sys.exit(main())
