"""The backend contract on every backend: limits, what was applied and the conditions reported."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
import math
from pathlib import Path
import time

import pytest
from test_serial_backend import running_bridge

from skin_driver.backend import Backend, Condition, Reading
from skin_driver.i2c_backend import I2cBackend, SETPOINT_UNIT
from skin_driver.serial_backend import SerialBackend
from skin_driver.sim_backend import PlantClock, SimBackend
from skin_model import defaults
from skin_model.config import ExperimentConfig
from skin_model.pressures import Pressures, VENTED
from skin_model.units import PSI
from skin_sim.faults import SensorNaN
from skin_sim.i2c_devices import SimulatedI2cBus
from skin_sim.plant import Plant
from skin_testing.firmware import DeviceProcess, firmware_missing

#: How far (below, above) a command a backend may apply it, Pa: its resolution. Serial rounds
#: down to whole Pa; i2c takes the nearest set point unit, but the highest one at or below the
#: limit; sim takes the command as it is.
RESOLUTION = {'sim': (0.0, 0.0), 'serial': (1.0, 0.0), 'firmware': (1.0, 0.0),
              'i2c': (SETPOINT_UNIT, SETPOINT_UNIT / 2)}
COMMAND: Pressures = (50e3, 0.0, 15.0 * PSI, defaults.MAX_PRESSURE)


@dataclass
class Rig:
    kind: str
    backend: Backend
    plant: Plant | None
    #: The bridge firmware in simavr, whose plant lives in its own process.
    device: DeviceProcess | None = None

    def fail_board(self, sensor: int) -> None:
        """Make sensor board ``sensor`` of segment 0 stop answering."""
        if self.device is not None:
            self.device.command(f'nack {BOARDS[sensor]:#04x}')
            self.device.wait_for_log(f'fault: nack {BOARDS[sensor]:#04x}', 5.0)
        else:
            assert self.plant is not None
            self.plant.inject(SensorNaN(0, sensor))

    def restore_boards(self) -> None:
        if self.device is not None:
            for address in BOARDS:
                self.device.command(f'ack {address:#04x}')
            self.device.wait_for_log(f'fault: ack {BOARDS[-1]:#04x}', 5.0)
        else:
            assert self.plant is not None
            self.plant.clear_faults()


#: The default skin's sensor board addresses, v1..v4, h1, h2 (skin_model.defaults).
BOARDS = (0x10, 0x11, 0x12, 0x13, 0x14, 0x15)


@pytest.fixture(params=['sim', 'serial', 'firmware', 'i2c'])
def rig(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Rig]:
    experiment = ExperimentConfig()
    plant = Plant.from_experiment(experiment, seed=5)
    kind = request.param
    if kind == 'firmware':
        # The bridge firmware in simavr on the same experiment's plant (skin_sim.avr_bridge).
        if reason := firmware_missing():
            pytest.skip(reason)
        device = DeviceProcess('firmware', tmp_path, tmp_path / 'bridge', '--seed', '5')
        backend = SerialBackend(str(device.link), 1)
        try:
            yield Rig(kind, backend, None, device)
        finally:
            backend.close()
            device.close()
    elif kind == 'sim':
        yield Rig(kind, SimBackend(plant), plant)
    elif kind == 'serial':
        # The twin's firmware on the real plant, advanced by wall time, on a pty.
        with running_bridge(plant) as (path, _):
            backend = SerialBackend(path, 1)
            try:
                yield Rig(kind, backend, plant)
            finally:
                backend.close()
    else:
        bus = I2cBackend(
            experiment,
            lambda: SimulatedI2cBus.for_experiment(plant, experiment),
            defaults.MAX_PRESSURE,
        )
        yield Rig(kind, PlantClock(bus, plant), plant)


def settle(backend: Backend, command: Pressures, near: float, timeout: float = 10.0) -> Reading:
    """Cycle ``command`` until each measured pressure is within ``near`` Pa of it, or timeout s."""
    deadline = time.monotonic() + timeout
    while True:
        reading = backend.cycle([command], 0.01)
        (segment,) = reading.segments
        errors = [abs(p - c) for p, c in zip(segment.pressures, command, strict=True)]
        if max(errors) < near or time.monotonic() > deadline:
            return reading


def test_limits_are_known_before_open_and_only_get_stricter(rig):
    before = rig.backend.limits()
    assert math.isfinite(before.max_pressure) and before.max_pressure > 0.0
    rig.backend.open()
    after = rig.backend.limits()
    assert 0.0 < after.max_pressure <= before.max_pressure
    # The packaged experiment's 25 psi is within what every backend delivers.
    assert defaults.MAX_PRESSURE <= after.max_pressure
    # A watchdog, where there is one, leaves room for the driver's 100 Hz cycle.
    assert after.watchdog_timeout is None or after.watchdog_timeout >= 0.01
    assert after.watchdog_timeout == {'serial': 0.5, 'firmware': 0.5}.get(rig.kind)


def test_applied_is_the_command_at_the_device_resolution(rig):
    rig.backend.open()
    limit = rig.backend.limits().max_pressure
    reading = rig.backend.cycle([COMMAND], 0.01)
    (segment,) = reading.segments
    assert len(segment.applied) == 4 and all(isinstance(v, float) for v in segment.applied)
    below, above = RESOLUTION[rig.kind]
    for applied, command in zip(segment.applied, COMMAND, strict=True):
        assert 0.0 <= applied <= min(limit, defaults.MAX_PRESSURE)
        assert command - below <= applied <= command + above
    assert reading.conditions == frozenset()
    assert rig.backend.cycle([VENTED], 0.01).segments[0].applied == VENTED


def test_what_is_applied_is_what_the_regulators_settle_at(rig):
    rig.backend.open()
    reading = settle(rig.backend, COMMAND, near=0.5 * PSI)
    (segment,) = reading.segments
    # Filled from atmosphere, the plant's regulators stop at the set point they were given: the
    # one the backend says it applied (within the settling margin and one set point unit).
    assert segment.pressures == pytest.approx(segment.applied, abs=0.5 * PSI + SETPOINT_UNIT)
    assert segment.pressures[0] > 40e3
    assert reading.conditions == frozenset()


def test_a_failed_sensor_board_is_a_sensor_fault_on_every_backend(rig):
    rig.backend.open()
    assert rig.backend.cycle([VENTED], 0.01).conditions == frozenset()
    rig.fail_board(3)
    reading = rig.backend.cycle([VENTED], 0.01)
    assert isinstance(reading.conditions, frozenset)
    assert reading.conditions == {Condition.SENSOR_FAULT}
    counts = reading.segments[0].counts
    assert math.isnan(counts[3]) and all(math.isfinite(c) for i, c in enumerate(counts) if i != 3)
    rig.restore_boards()
    assert rig.backend.cycle([VENTED], 0.01).conditions == frozenset()
