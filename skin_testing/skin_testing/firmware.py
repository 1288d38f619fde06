"""
Serial devices for tests as processes: the Python twin and the bridge firmware in simavr.

Both print their pty's path on stdout's first line, keep a symlink to it at ``link``, log to
stderr and stop on SIGTERM, so a test written against one runs against the other. The firmware
(``skin_sim.avr_bridge``) also takes fault commands on stdin (``command``). Each runs from the
sources under test, not from install/ (which may predate them).
"""

from __future__ import annotations

import os
from pathlib import Path
import select
import signal
import subprocess
import sys
import time

from skin_sim.avr_bridge import symbol_address
from skin_testing.workspace import REPO

#: Where ``make firmware`` builds the ELFs and the harness.
FIRMWARE_BUILD = REPO / 'skin_firmware' / 'build'
SOURCES = [REPO / name for name in ('skin_driver', 'skin_model', 'skin_ros', 'skin_sim')]
#: What each kind of device is started as.
MODULES = {'twin': 'skin_driver.device', 'firmware': 'skin_sim.avr_bridge'}


def firmware_missing() -> str | None:
    """Why the firmware cannot run here (a skip reason), or None when it can."""
    names = ('bridge_uno.elf', 'bridge_mega.elf', 'sensor_board.elf', 'skin_avr_sim',
             'skin_board_sim')
    needed = [FIRMWARE_BUILD / name for name in names]
    absent = [path.name for path in needed if not path.is_file()]
    if absent:
        return (
            f'{", ".join(absent)} not built in {FIRMWARE_BUILD}: `make firmware` (it needs '
            "Debian's gcc-avr, avr-libc and libsimavr-dev, which `make setup` installs as root)"
        )
    return None


#: The board's drive resistor, Ohm (skin_firmware/README.md, "The sensor board").
BOARD_OHMS = 4.7e6


def board_counts(capacitances: list[float], ohms: float = BOARD_OHMS) -> list[tuple[int, int]]:
    """
    Return the (count, status) the sensor board publishes for each capacitance (F) in turn.

    Its firmware runs in simavr with an RC model on its pins (skin_firmware/sim/skin_board_sim.c).
    """
    elf = FIRMWARE_BUILD / 'sensor_board.elf'
    address = symbol_address(elf, 'registers')
    result = subprocess.run(
        [str(FIRMWARE_BUILD / 'skin_board_sim'), '--elf', str(elf), '--registers', hex(address),
         '--ohms', repr(ohms), *map(repr, capacitances)],
        capture_output=True, text=True, check=True, timeout=60)
    lines = result.stdout.split('\n')[: len(capacitances)]
    out = []
    for line in lines:
        _, count, status, measurements = line.split()
        if int(measurements) < 2:
            raise AssertionError(f'the board measured {measurements} times: {result.stderr}')
        out.append((int(count), int(status)))
    return out


class DeviceProcess:
    """A serial device in a subprocess, the host's end of it at the stable ``link``."""

    def __init__(self, kind: str, log_dir: Path, link: Path, *args: str) -> None:
        self.kind = kind
        env = dict(os.environ)
        env['PYTHONPATH'] = os.pathsep.join([*map(str, SOURCES), env.get('PYTHONPATH', '')])
        command = [sys.executable, '-m', MODULES[kind], '--link', str(link), *args]
        if kind == 'firmware':
            command += ['--firmware-dir', str(FIRMWARE_BUILD)]
        index = len(list(log_dir.glob(f'{kind}-*.stderr')))
        self.stderr_path = log_dir / f'{kind}-{index}.stderr'
        self._stderr = self.stderr_path.open('wb')
        self.link = link
        self.popen = subprocess.Popen(
            command,
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            stdin=subprocess.PIPE if kind == 'firmware' else subprocess.DEVNULL,
            env=env,
        )
        self.path = self._first_line(timeout=30.0)

    def _first_line(self, timeout: float) -> str:
        assert self.popen.stdout is not None
        fd = self.popen.stdout.fileno()
        deadline = time.monotonic() + timeout
        line = b''
        while not line.endswith(b'\n'):
            remaining = deadline - time.monotonic()
            ready, _, _ = select.select([fd], [], [], max(remaining, 0.0))
            if not ready:
                self.kill()
                raise AssertionError(
                    f'{self.kind} printed no path in {timeout} s: {self.stderr()}'
                )
            chunk = os.read(fd, 1)
            if not chunk:
                raise AssertionError(f'{self.kind} exited {self.popen.wait()}: {self.stderr()}')
            line += chunk
        return line.decode().strip()

    def command(self, line: str) -> None:
        """Send one fault command to the firmware's bus (skin_sim.avr_bridge)."""
        if self.popen.stdin is None:
            raise ValueError(f'a {self.kind} takes no fault commands')
        self.popen.stdin.write(line.encode() + b'\n')
        self.popen.stdin.flush()

    def stderr(self) -> str:
        if not self._stderr.closed:
            self._stderr.flush()
        return self.stderr_path.read_text()

    def wait_for_log(self, text: str, timeout: float) -> str:
        """Return the first stderr line containing ``text``, waiting up to ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while True:
            for line in self.stderr().splitlines():
                if text in line:
                    return line
            if time.monotonic() > deadline:
                raise AssertionError(f'no {text!r} in the {self.kind} log: {self.stderr()}')
            # Polls a log file another process writes; nothing to wait on but its growth.
            time.sleep(0.02)

    def stop(self, signum: int = signal.SIGTERM, timeout: float = 10.0) -> int:
        """Signal the device and return its exit code."""
        if self.popen.poll() is None:
            self.popen.send_signal(signum)
        return self.popen.wait(timeout)

    def kill(self) -> None:
        """Kill the device without letting it clean up, as a pulled cable or a crash would."""
        if self.popen.poll() is None:
            self.popen.kill()
        self.popen.wait(10.0)

    def close(self) -> None:
        self.kill()
        for stream in (self.popen.stdout, self.popen.stdin):
            if stream is not None:
                stream.close()
        self._stderr.close()
