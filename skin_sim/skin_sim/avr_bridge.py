"""
``python -m skin_sim.avr_bridge``: the bridge firmware run in simavr on a simulated plant.

The firmware ELF (skin_firmware, ``make firmware``) runs in the ``skin_avr_sim`` harness, which
gives its UART a pseudo-terminal and sends every event of its I2C bus here over a socket pair.
This process holds the plant and answers those events as the skin's devices at their configured
addresses (the register-level models of ``skin_sim.i2c_devices``), stepping the plant to the
firmware's simulated time. To the host it looks like ``skin_driver device``, the twin: the same
options, the pty's path on stdout's first line, logs on stderr, SIGTERM or SIGINT to stop.

Faults only hardware has are commands on stdin, one per line (each logged on stderr):

==================  =============================================================
``nack ADDR``       the device at ADDR (hex or decimal) stops acknowledging
``ack ADDR``        and answers again
``garbage ADDR``    a sensor board answers random bytes instead of its count
``clean ADDR``      and its count again
``sda low``         a device holds SDA low (the bus is stuck)
``sda release``     and lets it go
``brownout``        the bridge resets as after a brown-out
``hang``            the firmware hangs in a loop; only the AVR watchdog resets it
==================  =============================================================

The plant's own faults (skin_sim.faults, from the experiment) act as on the sim backend.
"""

from __future__ import annotations

import argparse
import binascii
from collections.abc import Sequence
import math
import os
from pathlib import Path
import random
import select
import signal
import socket
import struct
import subprocess
import sys
from types import FrameType

from skin_model import defaults
from skin_model.config import ConfigError, ExperimentConfig, load_experiment
from skin_sim.i2c_devices import (
    DESIRED_STATE,
    I2cDevice,
    MANUAL,
    OPERATION_MODE,
    RegulatorFirmware,
    RELEASE,
    SETPOINT_HIGH,
    setpoint_pressure,
    SimulatedI2cBus,
)
from skin_sim.plant import MAX_CATCH_UP, Plant

#: Where ``make firmware`` puts the ELFs and the harness, unless --firmware-dir says otherwise.
FIRMWARE_DIR_VARIABLE = 'SKIN_FIRMWARE_BUILD'
MCUS = {'atmega328p': 'bridge_uno.elf', 'atmega2560': 'bridge_mega.elf'}
BAUDS = (115200, 1000000)

# The harness's bus events (skin_firmware/sim/skin_avr_sim.c): START and TICK are answered
# with (ack, count, control, 0, the first READ_AHEAD bytes of a read); WRITE, END (data: bytes
# the master read) and STOP are not.
_EVENT = struct.Struct('<BBBBQ')
_ANSWER = struct.Struct('<BBBB8s')
READ_AHEAD = 8
START, WRITE, END, STOP, TICK = (ord(c) for c in 'SWEPT')
_READ_FLAG = 0x01
CONTROL_SDA_LOW = 0x01
CONTROL_BROWN_OUT = 0x02
CONTROL_HANG = 0x04
#: The plant steps only when the firmware's clock has moved this far, s: the bus sees tens
#: of events per cycle microseconds apart, and a sensor board measures at its own pace anyway.
STEP_GRANULARITY = 0.0005

# The firmware's EEPROM settings block (skin_firmware/bridge/config.h).
_CONFIG_HEAD = struct.Struct('<2sBBIIHB')
CONFIG_LAYOUT = 1
CONFIG_SEGMENTS = 8
DEVICES_PER_SEGMENT = 10
DEFAULT_HALF_BAND = 10


def eeprom_image(
    experiment: ExperimentConfig,
    baud: int,
    max_pressure: int,
    host_timeout: float,
    half_band: int = DEFAULT_HALF_BAND,
) -> bytes:
    """
    Return the bridge's EEPROM settings block for ``experiment``'s segments and skins.

    ``max_pressure`` is in whole Pa and ``host_timeout`` in s; the firmware refuses (and runs
    on its defaults) what this refuses here.
    """
    segments = experiment.segments
    if not 1 <= len(segments) <= CONFIG_SEGMENTS:
        raise ValueError(f'the bridge serves 1 to {CONFIG_SEGMENTS} segments, not {len(segments)}')
    if baud not in BAUDS:
        raise ValueError(f'baud must be one of {BAUDS} bit/s, got {baud}')
    if not 0 < max_pressure <= 206842:
        raise ValueError(f'max_pressure must be 1..206842 Pa (30 psi), got {max_pressure}')
    timeout_ms = round(host_timeout * 1000)
    if not 20 <= timeout_ms <= 10000:
        raise ValueError(f'host timeout must be 0.02..10 s, got {host_timeout} s')
    addresses = bytearray(CONFIG_SEGMENTS * DEVICES_PER_SEGMENT)
    for index, segment in enumerate(segments):
        if segment.skin.i2c is None:
            raise ValueError(
                f'segment {segment.name!r} (skin {segment.skin.name!r}) has no i2c addresses'
            )
        ids = (*segment.skin.i2c.sensors, *segment.skin.i2c.regulators)
        addresses[index * DEVICES_PER_SEGMENT : (index + 1) * DEVICES_PER_SEGMENT] = bytes(ids)
    block = _CONFIG_HEAD.pack(
        b'SK', CONFIG_LAYOUT, len(segments), baud, max_pressure, timeout_ms, half_band
    ) + bytes(addresses)
    # CRC-16/CCITT-FALSE: binascii's crc_hqx is the unreflected 0x1021 polynomial.
    return block + struct.pack('<H', binascii.crc_hqx(block, 0xFFFF))


def symbol_address(elf: Path, name: str) -> int:
    """
    Return the address of symbol ``name`` in ``elf``, as avr-nm gives it.

    Code symbols are byte addresses of flash; data symbols carry avr-gcc's 0x800000 offset.
    """
    listing = subprocess.run(['avr-nm', str(elf)], capture_output=True, text=True, check=True)
    for line in listing.stdout.splitlines():
        fields = line.split()
        if len(fields) == 3 and fields[2] == name:
            return int(fields[0], 16)
    raise ValueError(f'{elf} has no {name} symbol')


class GarbageBoard:
    """A sensor board that answers random bytes: what a board with a broken clock sends."""

    def __init__(self, seed: int) -> None:
        self._random = random.Random(seed)

    def write(self, data: bytes) -> None:
        del data

    def begin_read(self) -> None:
        return None

    def read_byte(self) -> int:
        return self._random.randrange(256)

    def peek(self, count: int) -> bytes:
        # Garbage need not repeat: what the master is shown is what it gets.
        return bytes(self._random.randrange(256) for _ in range(count))

    def read(self, length: int) -> bytes:
        return bytes(self.read_byte() for _ in range(length))


class BusPeer:
    """The skin's devices as the harness's TWI master meets them, event by event."""

    def __init__(self, plant: Plant, experiment: ExperimentConfig, max_pressure: int) -> None:
        self.plant = plant
        self.bus = SimulatedI2cBus.for_experiment(plant, experiment)
        self.max_pressure = max_pressure
        self.silent: set[int] = set()
        self.garbage: dict[int, GarbageBoard] = {}
        self.control = 0
        self.events = 0
        #: The highest set point pressure any regulator was given, Pa, and the writes above
        #: max_pressure (which must stay 0).
        self.highest_setpoint = 0.0
        self.above_limit = 0
        self._time = 0.0
        self._address = 0
        self._device: I2cDevice | None = None
        self._written = bytearray()
        #: Simulated time of each regulator's last set point above 0, s.
        self._commanded: dict[int, float] = {}

    def handle(self, kind: int, address: int, data: int, flags: int, time_ns: int) -> bytes:
        """Take one bus event; return its answer (START and TICK) or b'' (the others)."""
        self.events += 1
        self._advance(time_ns * 1e-9)
        if kind == WRITE:
            if self._device is not None:
                self._written.append(data)
            return b''
        if kind == END:
            # Advance the device past what the master read of the bytes it was shown.
            if self._device is not None:
                for _ in range(min(data, READ_AHEAD)):
                    self._device.read_byte()
            return b''
        if kind == STOP:
            self._flush()
            self._device = None
            return b''
        ack, ahead = 0, bytes(READ_AHEAD)
        if kind == START:
            self._flush()
            ack = self._start(address, bool(flags & _READ_FLAG))
            if ack and flags & _READ_FLAG and self._device is not None:
                ahead = self._device.peek(READ_AHEAD)
        answer = _ANSWER.pack(ack, READ_AHEAD, self.control, 0, ahead)
        # A reset or a hang is one event; the held line stays until released.
        self.control &= ~(CONTROL_BROWN_OUT | CONTROL_HANG)
        return answer

    def _advance(self, now: float) -> None:
        if now - self._time >= STEP_GRANULARITY:
            self.plant.step(min(now - self._time, MAX_CATCH_UP))
            self._time = now

    def _start(self, address: int, read: bool) -> int:
        self._device = None
        self._address = address
        if address in self.silent:
            return 0
        try:
            device: I2cDevice = self.garbage.get(address) or self.bus.device(address)
            if read:
                device.begin_read()
        except OSError:
            return 0
        self._device = device
        return 1

    def _flush(self) -> None:
        device, written = self._device, bytes(self._written)
        self._written.clear()
        if device is None or not written:
            return
        device.write(written)
        if isinstance(device, RegulatorFirmware) and len(written) > 1:
            self._watch(device, written[0], written[1:])

    def _watch(self, regulator: RegulatorFirmware, index: int, values: bytes) -> None:
        """Check every set point against the limit; log vents with the silence before them."""
        if index <= SETPOINT_HIGH < index + len(values):
            code = values[SETPOINT_HIGH - index]
            pressure = setpoint_pressure(code)
            self.highest_setpoint = max(self.highest_setpoint, pressure)
            if pressure > self.max_pressure:
                self.above_limit += 1
                _log(f'set point {pressure:.0f} Pa above max_pressure reached a regulator')
            if pressure > 0:
                self._commanded[self._address] = self._time
        registers = regulator.registers
        if (registers[OPERATION_MODE] == MANUAL and registers[DESIRED_STATE] == RELEASE
                and self._address in self._commanded):
            silent = self._time - self._commanded.pop(self._address)
            _log(f'regulator {self._address:#04x} vented {silent:.3f} s after its last set point')

    def command(self, line: str) -> None:
        """Apply one fault command (module docstring); raise ValueError for a bad one."""
        words = line.split()
        if not words:
            return
        verb, rest = words[0], words[1:]
        if verb in ('nack', 'ack', 'garbage', 'clean') and len(rest) == 1:
            address = int(rest[0], 0)
            if address not in self.bus.devices:
                raise ValueError(f'{line!r}: no device at i2c address {address:#04x}')
            if verb == 'nack':
                self.silent.add(address)
            elif verb == 'ack':
                self.silent.discard(address)
            elif verb == 'garbage':
                self.garbage[address] = GarbageBoard(address)
            else:
                self.garbage.pop(address, None)
        elif verb == 'sda' and rest in (['low'], ['release']):
            if rest == ['low']:
                self.control |= CONTROL_SDA_LOW
            else:
                self.control &= ~CONTROL_SDA_LOW
        elif verb == 'brownout' and not rest:
            self.control |= CONTROL_BROWN_OUT
        elif verb == 'hang' and not rest:
            self.control |= CONTROL_HANG
        else:
            raise ValueError(
                f'{line!r}: expected nack|ack|garbage|clean ADDR, sda low|release, brownout '
                'or hang'
            )
        _log(f'fault: {line.strip()}')


def _log(text: str) -> None:
    print(f'skin_sim avr_bridge: {text}', file=sys.stderr, flush=True)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='python -m skin_sim.avr_bridge',
        description=(
            'The bridge firmware in simavr on a simulated plant: serves the serial protocol '
            '(docs/protocol.md) on a pseudo-terminal and prints the terminal path.'
        ),
    )
    parser.add_argument('--config', default='', help='experiment YAML (default: packaged)')
    parser.add_argument('--seed', type=int, default=None, help='plant seed (default: config)')
    parser.add_argument('--link', type=Path, default=None, help='keep a symlink to the pty here')
    parser.add_argument('--host-timeout', type=float, default=0.5,
                        help='firmware watchdog: vent after this long without SET_AND_POLL, s')
    parser.add_argument('--max-pressure', type=float, default=float(round(defaults.MAX_PRESSURE)),
                        help='firmware set-point limit, Pa (default 172369 = 25 psi)')
    parser.add_argument('--baud', type=int, default=115200, choices=BAUDS,
                        help='line speed the firmware runs at, bit/s')
    parser.add_argument('--mcu', default='atmega328p', choices=sorted(MCUS),
                        help='the chip: atmega328p (Uno) or atmega2560 (Mega)')
    parser.add_argument('--speed', type=float, default=1.0,
                        help='simulated time per wall time (1: real time)')
    parser.add_argument('--firmware-dir', type=Path, default=None,
                        help=f'skin_firmware build directory (default ${FIRMWARE_DIR_VARIABLE})')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the firmware on the plant until SIGINT or SIGTERM; return the exit code."""
    stop_read, stop_write = os.pipe()

    def request_stop(signum: int, frame: FrameType | None) -> None:
        os.write(stop_write, b'\x00')

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    parser = _parser()
    options = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if not math.isfinite(options.max_pressure):
        parser.error(f'--max-pressure must be a finite number of Pa, got {options.max_pressure}')
    if not options.speed > 0:
        parser.error(f'--speed must be positive, got {options.speed}')
    build = options.firmware_dir or os.environ.get(FIRMWARE_DIR_VARIABLE)
    if not build:
        parser.error(f'--firmware-dir or ${FIRMWARE_DIR_VARIABLE} must name skin_firmware/build')
    build = Path(build)
    elf, harness = build / MCUS[options.mcu], build / 'skin_avr_sim'
    for path in (elf, harness):
        if not path.is_file():
            parser.error(f'{path} does not exist: run `make firmware` first')
    max_pressure = math.floor(options.max_pressure)
    try:
        experiment = load_experiment(options.config)
        image = eeprom_image(experiment, options.baud, max_pressure, options.host_timeout)
        plant = Plant.from_experiment(experiment, options.seed)
    except (ConfigError, ValueError) as error:
        print(f'skin_sim avr_bridge: {error}', file=sys.stderr)
        return 2
    eeprom = build / f'eeprom-{os.getpid()}.bin'
    eeprom.write_bytes(image)
    ours, theirs = socket.socketpair()
    command = [
        str(harness), '--elf', str(elf), '--mcu', options.mcu, '--bus-fd', str(theirs.fileno()),
        '--eeprom', str(eeprom), '--speed', str(options.speed),
        # avr-libc's `rjmp .` loop, where ``hang`` sends the core.
        '--hang-pc', str(symbol_address(elf, '__stop_program')),
    ]
    if options.link is not None:
        command += ['--link', str(options.link)]
    peer = BusPeer(plant, experiment, max_pressure)
    process = subprocess.Popen(command, stdout=subprocess.PIPE, pass_fds=(theirs.fileno(),))
    theirs.close()
    try:
        assert process.stdout is not None
        pty = process.stdout.readline().decode().strip()
        eeprom.unlink()
        if not pty:
            _log(f'the harness exited {process.wait()} before opening its pty')
            return 1
        print(pty, flush=True)
        _log(
            f'{options.mcu} firmware, {plant.segment_count} segment(s) at {options.baud} bit/s on '
            f'{pty}, limit {max_pressure} Pa, host timeout {options.host_timeout} s'
        )
        _serve(peer, ours, stop_read)
    finally:
        if process.poll() is None:
            process.terminate()
        # Closed before the wait: a harness blocked on an answer from us reads EOF and stops.
        ours.close()
        process.wait()
        eeprom.unlink(missing_ok=True)
    _log(
        f'stopped after {peer.events} bus events; highest set point {peer.highest_setpoint:.0f} '
        f'Pa, {peer.above_limit} above max_pressure'
    )
    return 0


def _serve(peer: BusPeer, bus: socket.socket, stop: int) -> None:
    pending = b''
    commands = b''
    stdin = sys.stdin.fileno()
    watched = [bus, stop, stdin]
    while True:
        ready, _, _ = select.select(watched, [], [])
        if stop in ready:
            return
        if stdin in ready:
            chunk = os.read(stdin, 4096)
            if not chunk:
                watched.remove(stdin)
            commands += chunk
            while b'\n' in commands:
                line, commands = commands.split(b'\n', 1)
                try:
                    peer.command(line.decode(errors='replace'))
                except ValueError as error:
                    _log(str(error))
        if bus in ready:
            chunk = bus.recv(65536)
            if not chunk:
                _log('the harness closed the bus')
                return
            pending += chunk
            answers = bytearray()
            while len(pending) >= _EVENT.size:
                answers += peer.handle(*_EVENT.unpack_from(pending))
                pending = pending[_EVENT.size :]
            bus.sendall(answers)


if __name__ == '__main__':
    sys.exit(main())
