"""
``skin_driver device``: a software twin of the Arduino bridge, serving the serial protocol.

The twin opens a pseudo-terminal, prints the path of its slave side on stdout and behaves on the
master side as the bridge firmware does (docs/protocol.md): it answers PING, SET_AND_POLL and
VENT_ALL from a ``skin_sim`` plant that it advances by the elapsed wall time, clamps set points to
its own limit, and vents every actuator when the host sends no SET_AND_POLL for the host timeout.
``--link PATH`` keeps a symlink to the slave at a stable path, so that a new twin started with the
same link looks to the host like the same device plugged in again.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from dataclasses import dataclass
import errno
import math
import os
from pathlib import Path
import select
import signal
import sys
import time
import tty
from types import FrameType
from typing import Protocol

import numpy as np
import numpy.typing as npt

from skin_driver import protocol
from skin_driver.protocol import (
    ErrorCode,
    ErrorReport,
    Message,
    Ping,
    Pong,
    Readings,
    SegmentSample,
    SetAndPoll,
    Status,
    VentAll,
)
from skin_model import defaults
from skin_model.config import ConfigError, ExperimentConfig, load_experiment
from skin_ros.signals import STOP
from skin_sim.plant import MAX_CATCH_UP

#: The firmware's default set-point limit: 25 psi in whole Pa (172369).
DEFAULT_MAX_PRESSURE = round(defaults.MAX_PRESSURE)
DEFAULT_HOST_TIMEOUT = 0.5  # s
#: How often the twin wakes without host traffic, to keep the plant in step with wall time.
TICK = 0.02  # s
_MAX_COUNT = protocol.COUNT_FAILED - 1
_I32_MAX = 2**31 - 1


class Plant(Protocol):
    """What the twin needs of a plant (skin_sim.plant.Plant provides it)."""

    @property
    def segment_count(self) -> int: ...

    @property
    def responsive(self) -> bool: ...

    def set_setpoints(self, segment: int, pressures: Sequence[float]) -> None: ...

    def step(self, duration: float) -> None: ...

    def sensor_counts(self, segment: int) -> npt.NDArray[np.float64]: ...

    def measured_pressures(self, segment: int) -> npt.NDArray[np.float64]: ...

    def vent_all(self) -> None: ...


@dataclass(frozen=True)
class Firmware:
    """The bridge firmware's constants."""

    #: Set points above this (Pa) are lowered to it and flagged CLAMPED.
    max_pressure: int = DEFAULT_MAX_PRESSURE
    #: No SET_AND_POLL for this long (s) vents every actuator.
    host_timeout: float = DEFAULT_HOST_TIMEOUT
    #: Longest single plant step (s): the physics integrates short intervals faithfully.
    max_step: float = 0.05
    #: Longest wall interval (s) made up in one go after the process was descheduled.
    max_catch_up: float = MAX_CATCH_UP

    def __post_init__(self) -> None:
        if not 0 < self.max_pressure <= 0xFFFFFFFF:
            raise ValueError(f'max_pressure must lie in (0, 2**32) Pa, got {self.max_pressure}')
        # PONG carries it in whole ms: a shorter one would be reported as no time at all.
        if not 0.001 <= self.host_timeout <= 65.535:
            raise ValueError(
                f'host_timeout must lie in [0.001, 65.535] s, got {self.host_timeout}'
            )
        if not 0.0 < self.max_step <= self.max_catch_up:
            raise ValueError('max_step must be > 0 s and <= max_catch_up')


@dataclass
class BridgeCounters:
    requests: int = 0
    clamped: int = 0
    watchdog_vents: int = 0
    errors_sent: int = 0
    #: Requests ignored while the plant plays a device that stopped answering.
    ignored: int = 0


class Bridge:
    """
    The firmware's behaviour on a byte stream, with time passed in (no I/O, no clock).

    ``receive`` consumes host bytes and returns the reply bytes; ``tick`` advances the plant to
    ``now`` and runs the host-silence watchdog. serve() drives both from a pty.
    """

    def __init__(self, plant: Plant, firmware: Firmware, now: float) -> None:
        self.plant = plant
        self.firmware = firmware
        self.counters = BridgeCounters()
        self.decoder = protocol.FrameDecoder()
        self.segment_count = plant.segment_count
        self._start = now
        self._plant_time = now
        self._last_command = now
        #: True while set points from the host are applied (the watchdog is armed).
        self._commanded = False
        #: A watchdog vent not yet reported in READINGS.
        self._watchdog_fired = False
        self._setpoints = [(0, 0, 0, 0)] * self.segment_count

    @property
    def setpoints(self) -> list[tuple[int, int, int, int]]:
        """Set points (Pa) the firmware last wrote to the regulators, per segment."""
        return list(self._setpoints)

    def next_wakeup(self, now: float) -> float:
        """Return the monotonic time by which tick() must run again."""
        wakeup = now + TICK
        if self._commanded:
            wakeup = min(wakeup, self._last_command + self.firmware.host_timeout)
        return wakeup

    def tick(self, now: float) -> None:
        """Advance the plant to ``now``; vent if the host has been silent too long."""
        self._advance(now)
        if self._commanded and now - self._last_command >= self.firmware.host_timeout:
            self._vent()
            self._watchdog_fired = True
            self.counters.watchdog_vents += 1
            silent = now - self._last_command
            print(f'skin_driver device: host silent for {silent:.3f} s, vented', file=sys.stderr)

    def receive(self, data: bytes, now: float) -> bytes:
        """Consume bytes from the host at time ``now``; return the bytes to send back."""
        return b''.join([self.answer(message, now) for message in self.decoder.feed(data)])

    def answer(self, message: Message, now: float) -> bytes:
        """Answer one decoded host request at time ``now`` (nothing while the plant plays dead)."""
        self.tick(now)
        if not self.plant.responsive:
            self.counters.ignored += 1
            return b''
        reply = self._handle(message, now)
        if isinstance(reply, ErrorReport):
            self.counters.errors_sent += 1
        return protocol.encode(reply)

    def shutdown(self) -> None:
        """Vent every actuator, as the firmware does before it stops."""
        self._vent()

    def _advance(self, now: float) -> None:
        elapsed = min(now - self._plant_time, self.firmware.max_catch_up)
        self._plant_time = max(now, self._plant_time)
        while elapsed > 1e-9:
            duration = min(elapsed, self.firmware.max_step)
            self.plant.step(duration)
            elapsed -= duration

    def _vent(self) -> None:
        self.plant.vent_all()
        self._setpoints = [(0, 0, 0, 0)] * self.segment_count
        self._commanded = False

    def _handle(self, message: Message, now: float) -> Message:
        if isinstance(message, Ping):
            return Pong(
                message.seq,
                self.segment_count,
                self.firmware.max_pressure,
                round(self.firmware.host_timeout * 1000.0),
            )
        if isinstance(message, VentAll):
            self._vent()
            return self._readings(message.seq, now, Status.VENTED)
        if isinstance(message, SetAndPoll):
            return self._set_and_poll(message, now)
        return ErrorReport(
            message.seq,
            ErrorCode.UNEXPECTED_TYPE,
            f'{type(message).__name__} is not a host request',
        )

    def _set_and_poll(self, message: SetAndPoll, now: float) -> Message:
        self.counters.requests += 1
        if len(message.setpoints) != self.segment_count:
            return ErrorReport(
                message.seq,
                ErrorCode.SEGMENT_COUNT,
                f'serving {self.segment_count} segments, got {len(message.setpoints)}',
            )
        status = Status.NONE
        limit = self.firmware.max_pressure
        setpoints = []
        for values in message.setpoints:
            clamped = (min(v, limit) for v in values)
            setpoints.append(tuple(clamped))
            if max(values) > limit:
                status |= Status.CLAMPED
        if status & Status.CLAMPED:
            self.counters.clamped += 1
        try:
            for segment, values in enumerate(setpoints):
                self.plant.set_setpoints(segment, [float(v) for v in values])
        except ValueError as error:
            # A regulator that refuses its set point (above its supply): fail safe.
            self._vent()
            text = protocol.escape_text(str(error).encode())
            return ErrorReport(message.seq, ErrorCode.INTERNAL, text)
        self._setpoints = [(v[0], v[1], v[2], v[3]) for v in setpoints]
        self._commanded = True
        self._last_command = now
        return self._readings(message.seq, now, status)

    def _readings(self, seq: int, now: float, status: Status) -> Readings:
        if self._watchdog_fired:
            status |= Status.WATCHDOG_VENTED
            self._watchdog_fired = False
        samples = []
        for segment in range(self.segment_count):
            counts = []
            for value in self.plant.sensor_counts(segment):
                if math.isfinite(value):
                    counts.append(min(max(round(float(value)), 0), _MAX_COUNT))
                else:
                    counts.append(protocol.COUNT_FAILED)
                    status |= Status.SENSOR_FAULT
            pressures = []
            for value in self.plant.measured_pressures(segment):
                if math.isfinite(value):
                    pressures.append(min(max(round(float(value)), -_I32_MAX), _I32_MAX))
                else:
                    pressures.append(0)
                    status |= Status.REGULATOR_FAULT
            samples.append(SegmentSample(tuple(counts), tuple(pressures)))
        device_time_ms = round((now - self._start) * 1000.0) & 0xFFFFFFFF
        return Readings(seq, device_time_ms, status, tuple(samples))


class PseudoTerminal:
    """A pty in raw mode whose slave path stands for the bridge's serial port."""

    def __init__(self, link: Path | None = None) -> None:
        self.master, self._slave = os.openpty()
        # Raw: no echo, no line editing, no CR/LF translation, every byte passed through.
        tty.setraw(self._slave)
        # Replies are dropped, not blocked on, when nobody drains the slave (as a UART would).
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self._slave)
        self.link = link
        if link is not None:
            if link.exists() and not link.is_symlink():
                self.close()
                raise FileExistsError(f'{link} exists and is not a symlink; not replacing it')
            # Replace atomically: a host reopening the link sees the old or the new device.
            temporary = link.with_name(f'.{link.name}.{os.getpid()}')
            os.symlink(self.path, temporary)
            os.replace(temporary, link)

    def write(self, data: bytes) -> int:
        """Write what the pty takes now; return the number of bytes it could not take."""
        view = memoryview(data)
        while view:
            try:
                written = os.write(self.master, view)
            except BlockingIOError:
                return len(view)
            view = view[written:]
        return 0

    def close(self) -> None:
        """Close both sides and remove the link if it still names this pty."""
        if self.link is not None:
            try:
                if os.readlink(self.link) == self.path:
                    self.link.unlink()
            except OSError:
                pass  # already gone, or replaced by a newer twin: not ours to remove
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass


def serve(
    bridge: Bridge,
    pty: PseudoTerminal,
    stop_fd: int,
    clock: Callable[[], float] = time.monotonic,
) -> None:
    """Serve the bridge on ``pty`` until ``stop_fd`` becomes readable; vent on the way out."""
    try:
        while True:
            now = clock()
            timeout = max(bridge.next_wakeup(now) - now, 0.0)
            ready, _, _ = select.select([pty.master, stop_fd], [], [], timeout)
            if stop_fd in ready:
                return
            now = clock()
            if pty.master in ready:
                try:
                    data = os.read(pty.master, 4096)
                except BlockingIOError:
                    data = b''
                except OSError as error:
                    # EIO only while no slave fd is open; the twin holds one, so this is fatal.
                    if error.errno != errno.EIO:
                        raise
                    raise RuntimeError('pseudo-terminal hung up') from error
                reply = bridge.receive(data, now)
                if reply and pty.write(reply):
                    print('skin_driver device: host not reading, reply dropped', file=sys.stderr)
            bridge.tick(now)
    finally:
        bridge.shutdown()


def _make_plant(config: ExperimentConfig, seed: int | None) -> Plant:
    # Imported here so that the Bridge (and its tests) do not need the simulator loaded.
    from skin_sim.plant import Plant as SimPlant

    return SimPlant.from_experiment(config, seed)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='skin_driver device',
        description=(
            'Software twin of the Arduino bridge: serves the serial protocol (docs/protocol.md) '
            'on a pseudo-terminal from a simulated plant and prints the terminal path.'
        ),
    )
    parser.add_argument('--config', default='', help='experiment YAML (default: packaged)')
    parser.add_argument('--seed', type=int, default=None, help='plant seed (default: config)')
    parser.add_argument('--link', type=Path, default=None, help='keep a symlink to the pty here')
    parser.add_argument(
        '--host-timeout',
        type=float,
        default=DEFAULT_HOST_TIMEOUT,
        help='vent when no SET_AND_POLL arrives for this long, s (default 0.5)',
    )
    parser.add_argument(
        '--max-pressure',
        type=float,
        default=float(DEFAULT_MAX_PRESSURE),
        help=f'firmware set-point limit, Pa (default {DEFAULT_MAX_PRESSURE} = 25 psi)',
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the twin until SIGINT or SIGTERM; return the exit code."""
    stop_read, stop_write = os.pipe()

    def request_stop(signum: int, frame: FrameType | None) -> None:
        os.write(stop_write, b'\x00')

    # Installed first, so a signal during start-up also ends in a clean stop; one that came
    # while the entry point was still importing this module is in STOP.
    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    if STOP.is_set():
        return 0
    args = list(sys.argv[1:] if argv is None else argv)
    # Launch files append ROS arguments to every executable; this one is not a ROS node.
    if '--ros-args' in args:
        args = args[: args.index('--ros-args')]
    parser = _parser()
    options = parser.parse_args(args)
    if not math.isfinite(options.max_pressure):
        parser.error(f'--max-pressure must be a finite number of Pa, got {options.max_pressure}')
    try:
        firmware = Firmware(
            max_pressure=math.floor(options.max_pressure), host_timeout=options.host_timeout
        )
    except ValueError as error:
        parser.error(str(error))
    try:
        config = load_experiment(options.config)
        plant = _make_plant(config, options.seed)
    except (ConfigError, ValueError) as error:
        print(f'skin_driver device: {error}', file=sys.stderr)
        return 2
    try:
        pty = PseudoTerminal(options.link)
    except OSError as error:
        print(f'skin_driver device: cannot open a pseudo-terminal: {error}', file=sys.stderr)
        return 1
    try:
        print(pty.path, flush=True)
        where = f' (link {options.link})' if options.link else ''
        print(
            f'skin_driver device: {plant.segment_count} segment(s) on {pty.path}{where}, '
            f'limit {firmware.max_pressure} Pa, host timeout {firmware.host_timeout} s',
            file=sys.stderr,
            flush=True,
        )
        bridge = Bridge(plant, firmware, time.monotonic())
        serve(bridge, pty, stop_read)
    finally:
        pty.close()
    print(
        f'skin_driver device: stopped after {bridge.counters.requests} requests, '
        f'{bridge.decoder.counters.dropped} bad frames, '
        f'{bridge.counters.watchdog_vents} watchdog vents',
        file=sys.stderr,
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
