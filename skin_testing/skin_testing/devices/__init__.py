"""
Stand-in serial devices: one loop that serves the bridge protocol on a pseudo-terminal.

Every stand-in (the noisy and the slow twin run as scripts, the scripted devices of the serial
backend's tests run in a thread) is a ``PtyDevice``: the loop decodes what the host sends and
hands each request to the device's reply hook, which returns the bytes to answer at once, or
nothing. A device that answers from the twin's firmware gives the loop its ``Bridge`` (from
skin_driver.device, as ``skin_driver device`` serves it): the loop keeps the plant in step with
wall time, runs its watchdog and vents it on the way out.
"""

from __future__ import annotations

from collections.abc import Callable
import errno
import os
from pathlib import Path
import select
import signal
import time

from skin_driver import protocol
from skin_driver.device import Bridge, Firmware, PseudoTerminal
from skin_driver.protocol import Message

#: A device's answer to one decoded request: the bytes to write back now, or nothing.
Reply = Callable[[Message], bytes | None]


class PtyDevice:
    """
    A device on a pseudo-terminal of its own, served by ``serve`` until ``stop``.

    ``reply`` answers each request; ``send_at`` queues bytes for later instead (a device that
    answers late). ``tick`` is called with the time on every pass of the loop (at least every
    Bridge TICK with a ``bridge``), for a device with a state of its own to report. ``stop`` and
    ``wake`` may be called from another thread or a signal handler.
    """

    def __init__(self, reply: Reply, *, link: Path | None = None, bridge: Bridge | None = None,
                 tick: Callable[[float], None] | None = None) -> None:
        self.reply = reply
        self.bridge = bridge
        self.tick = tick
        self.pty = PseudoTerminal(link)
        #: The slave side: the port a host opens.
        self.path = self.pty.path
        #: Every byte the host sent, recorded before it is answered.
        self.raw = bytearray()
        self._decoder = protocol.FrameDecoder()
        self._later: list[tuple[float, bytes]] = []  # (monotonic due, bytes)
        self._wake_read, self._wake_write = os.pipe()
        self._stopping = False

    def send_at(self, due: float, data: bytes) -> None:
        """Write ``data`` to the host once time.monotonic() reaches ``due``."""
        self._later.append((due, data))

    def wake(self) -> None:
        """Make the loop pass now (its ``tick`` runs), without waiting for the host."""
        os.write(self._wake_write, b'\x01')

    def stop(self) -> None:
        """End ``serve`` at its next pass."""
        self._stopping = True
        self.wake()

    def serve(self) -> None:
        """Serve the host until ``stop``; a bridge is vented on the way out."""
        try:
            while True:
                ready, _, _ = select.select([self.pty.master, self._wake_read], [], [],
                                            self._timeout(time.monotonic()))
                if self._wake_read in ready:
                    os.read(self._wake_read, 64)
                if self._stopping:
                    return
                now = time.monotonic()
                if self.pty.master in ready:
                    self._receive()
                for item in [item for item in self._later if item[0] <= now]:
                    self._later.remove(item)
                    self.pty.write(item[1])
                if self.bridge is not None:
                    self.bridge.tick(now)
                if self.tick is not None:
                    self.tick(now)
        finally:
            if self.bridge is not None:
                self.bridge.shutdown()

    def close(self) -> None:
        """Close the pseudo-terminal (and its link) and the loop's wake-up pipe."""
        self.pty.close()
        for fd in (self._wake_read, self._wake_write):
            os.close(fd)

    def _timeout(self, now: float) -> float | None:
        """Return how long the loop may wait for the host (None: as long as it takes)."""
        due = [d for d, _ in self._later]
        if self.bridge is not None:
            due.append(self.bridge.next_wakeup(now))
        return max(min(due) - now, 0.0) if due else None

    def _receive(self) -> None:
        try:
            data = os.read(self.pty.master, 4096)
        except BlockingIOError:
            return
        except OSError as error:
            # EIO only while no slave fd is open; the device holds one, so this is fatal.
            if error.errno != errno.EIO:
                raise
            raise RuntimeError('pseudo-terminal hung up') from error
        self.raw += data
        for message in self._decoder.feed(data):
            answer = self.reply(message)
            if answer:
                self.pty.write(answer)


def twin_bridge(seed: int) -> Bridge:
    """Return the twin's firmware on the packaged experiment's simulated plant, as a device's."""
    # Imported here: a scripted device needs no simulator.
    from skin_model.config import load_experiment
    from skin_sim.plant import Plant

    return Bridge(Plant.from_experiment(load_experiment(''), seed), Firmware(), time.monotonic())


def run(device: PtyDevice) -> int:
    """Serve ``device`` as a script's main loop: print its path, stop on SIGINT or SIGTERM."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: device.stop())
    print(device.path, flush=True)
    try:
        device.serve()
    finally:
        device.close()
    return 0
