"""The i2c backend against the register-level model of the regulators and sensor boards."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
import errno
import math

import numpy as np
from numpy.typing import NDArray
import pytest

from skin_driver.backend import DeviceError
from skin_driver.i2c_backend import (
    adc_to_pa,
    I2cBackend,
    I2cBus,
    max_setpoint_code,
    setpoint_to_pa,
    SETPOINT_UNIT,
)
from skin_model import defaults
from skin_model.config import ConfigError, ExperimentConfig
from skin_model.skin import I2cAddresses
from skin_model.units import PSI
from skin_sim.i2c_devices import RegulatorFirmware, SimulatedI2cBus

MAX = defaults.MAX_PRESSURE
SKIN = defaults.paper_skin()
SECOND_SKIN = replace(
    SKIN,
    i2c=I2cAddresses(
        sensors=(0x30, 0x31, 0x32, 0x33, 0x34, 0x35), regulators=(0x40, 0x41, 0x42, 0x43)
    ),
)


def two_segments() -> ExperimentConfig:
    base = defaults.default_segment('seg0')
    tip = replace(defaults.default_segment('seg1'), skin=SECOND_SKIN)
    return ExperimentConfig(segments=(base, tip))


@dataclass
class FakeRegulator:
    setpoint: float = 0.0
    half_band: float = 0.0
    mode: int = 0
    manual_valves: int = 0
    pressure: float = 0.0

    def sensor_adc(self) -> int:
        return min(max(round(1023 * (0.1 + 0.8 * self.pressure / (30 * PSI))), 0), 1023)


@dataclass
class FakePlant:
    segment_count: int
    responsive: bool = True
    counts: list[NDArray[np.float64]] = field(default_factory=list)
    regulators: list[list[FakeRegulator]] = field(default_factory=list)

    @classmethod
    def from_experiment(cls, experiment: ExperimentConfig) -> FakePlant:
        n = len(experiment.segments)
        return cls(
            segment_count=n,
            counts=[
                np.arange(6, dtype=np.float64) * 100.0 + 21000.0 + 1000.0 * s for s in range(n)
            ],
            regulators=[[FakeRegulator() for _ in range(4)] for _ in range(n)],
        )

    def step(self, duration: float) -> None:
        for row in self.regulators:
            for regulator in row:
                if regulator.mode == 0:
                    regulator.pressure = max(regulator.setpoint, 0.0)

    def sensor_counts(self, segment: int) -> NDArray[np.float64]:
        return self.counts[segment].copy()

    def regulator(self, segment: int, actuator: int) -> FakeRegulator:
        return self.regulators[segment][actuator]


class Rig:
    """A plant, the register model on it and an open backend."""

    def __init__(self, experiment: ExperimentConfig, max_pressure: float = MAX) -> None:
        self.experiment = experiment
        self.plant = FakePlant.from_experiment(experiment)
        self.buses: list[SimulatedI2cBus] = []
        self.backend = I2cBackend(experiment, self.open_bus, max_pressure, clock=lambda: 7.0)
        self.backend.open()

    @property
    def bus(self) -> SimulatedI2cBus:
        return self.buses[-1]

    def open_bus(self) -> I2cBus:
        self.buses.append(SimulatedI2cBus.for_experiment(self.plant, self.experiment))
        return self.buses[-1]

    def settle(self, setpoints: Sequence[tuple[float, float, float, float]], cycles: int = 3):
        reading = None
        for _ in range(cycles):
            reading = self.backend.cycle(setpoints, 0.01)
            self.plant.step(0.01)
        return reading


@pytest.fixture
def rig() -> Rig:
    return Rig(ExperimentConfig())


def test_open_vents_then_switches_to_automatic(rig):
    for regulator in rig.plant.regulators[0]:
        assert regulator.mode == 0
        assert regulator.setpoint == pytest.approx(setpoint_to_pa(0))
        assert regulator.half_band == pytest.approx(10 * SETPOINT_UNIT)


def test_commands_reach_the_plant(rig):
    command = (15.0 * PSI, 0.0, 22.0 * PSI, MAX)
    rig.backend.cycle([command], 0.01)
    regulators = rig.plant.regulators[0]
    assert [r.mode for r in regulators] == [0] * 4
    # Nearest set point unit, within half a unit (0.073 psi) of the command.
    setpoints = [r.setpoint / PSI for r in regulators[:3]]
    assert setpoints == pytest.approx([15.0, 0.0, 22.0], abs=SETPOINT_UNIT / PSI / 2)
    # The limit itself lands on the highest unit at or below it, 24.90 psi.
    assert regulators[3].setpoint == pytest.approx(setpoint_to_pa(195))
    assert regulators[3].setpoint < MAX


def test_readings_come_back_in_pa_and_ic(rig):
    reading = rig.settle([(15.0 * PSI, 0.0, 22.0 * PSI, 8.0 * PSI)])
    assert reading.stamp == 7.0
    (segment,) = reading.segments
    truth = [r.pressure for r in rig.plant.regulators[0]]
    # 10-bit read-back: within half an ADC code of the truth, 0.018 psi.
    half_code = adc_to_pa(0.5) - adc_to_pa(0.0)
    assert segment.pressures == pytest.approx(truth, abs=half_code)
    assert [p / PSI for p in segment.pressures] == pytest.approx([15.0, 0.0, 22.0, 8.0], abs=0.1)
    assert segment.counts == tuple(rig.plant.counts[0])
    assert segment.true_curvature is None


def test_two_segments_are_served_from_their_own_addresses():
    rig = Rig(two_segments())
    reading = rig.settle([(0.0, 0.0, 0.0, 0.0), (10.0 * PSI, 0.0, 0.0, 0.0)])
    assert [r.setpoint / PSI for r in rig.plant.regulators[1]][0] == pytest.approx(10.0, abs=0.08)
    assert rig.plant.regulators[0][0].setpoint < 0.0
    assert reading.segments[1].counts == tuple(rig.plant.counts[1])
    assert reading.segments[0].counts == tuple(rig.plant.counts[0])


def test_transfers_are_counted(rig):
    before = rig.backend.counters()['transfers']
    rig.backend.cycle([(0.0, 0.0, 0.0, 0.0)], 0.01)
    # Four set points, one automatic-mode refresh, four pressures, six counts.
    assert rig.backend.counters()['transfers'] - before == 15


def test_a_silent_sensor_board_gives_nan_and_is_counted(rig):
    del rig.bus.devices[SKIN.i2c.sensors[4]]
    reading = rig.backend.cycle([(0.0, 0.0, 0.0, 0.0)], 0.01)
    counts = reading.segments[0].counts
    assert math.isnan(counts[4])
    assert [c for i, c in enumerate(counts) if i != 4] == [
        21000.0,
        21100.0,
        21200.0,
        21300.0,
        21500.0,
    ]
    assert rig.backend.counters()['sensor_errors'] == 1
    rig.backend.cycle([(0.0, 0.0, 0.0, 0.0)], 0.01)
    assert rig.backend.counters()['sensor_errors'] == 2


def test_a_nan_count_reaches_the_reading_as_nan(rig):
    rig.plant.counts[0][1] = math.nan
    reading = rig.backend.cycle([(0.0, 0.0, 0.0, 0.0)], 0.01)
    assert math.isnan(reading.segments[0].counts[1])
    assert rig.backend.counters()['sensor_errors'] == 1


def test_a_silent_regulator_raises_device_error_naming_it(rig):
    del rig.bus.devices[SKIN.i2c.regulators[1]]
    with pytest.raises(DeviceError, match='seg0 regulator a2 at 0x21'):
        rig.backend.cycle([(0.0, 0.0, 0.0, 0.0)], 0.01)
    assert rig.backend.counters()['regulator_errors'] == 1


def test_a_silent_device_raises_device_error(rig):
    rig.plant.responsive = False
    with pytest.raises(DeviceError):
        rig.backend.cycle([(0.0, 0.0, 0.0, 0.0)], 0.01)
    rig.backend.close()
    with pytest.raises(DeviceError):
        rig.backend.open()
    rig.plant.responsive = True
    rig.backend.open()
    assert rig.backend.cycle([(0.0, 0.0, 0.0, 0.0)], 0.01).segments[0].counts[0] == 21000.0


class LostSensorBus:
    """A bus whose adapter vanishes when a sensor board is read."""

    def __init__(self, bus: SimulatedI2cBus, sensors: Sequence[int]) -> None:
        self.bus = bus
        self.sensors = set(sensors)

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None:
        self.bus.write_byte_data(i2c_addr, register, value)

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int) -> list[int]:
        if i2c_addr in self.sensors:
            raise OSError(errno.ENODEV, 'No such device')
        return self.bus.read_i2c_block_data(i2c_addr, register, length)

    def close(self) -> None:
        self.bus.close()


def test_losing_the_bus_raises_device_error(rig):
    rig.bus.close()
    with pytest.raises(DeviceError):
        rig.backend.cycle([(0.0, 0.0, 0.0, 0.0)], 0.01)
    experiment = ExperimentConfig()
    plant = FakePlant.from_experiment(experiment)
    backend = I2cBackend(
        experiment,
        lambda: LostSensorBus(SimulatedI2cBus.for_experiment(plant, experiment), SKIN.i2c.sensors),
        MAX,
    )
    backend.open()
    with pytest.raises(DeviceError, match='bus lost'):
        backend.cycle([(0.0, 0.0, 0.0, 0.0)], 0.01)
    assert backend.counters()['bus_errors'] == 1


def test_a_bus_that_cannot_be_opened_raises_device_error():
    def missing() -> I2cBus:
        raise FileNotFoundError(errno.ENOENT, 'No such file or directory', '/dev/i2c-9')

    backend = I2cBackend(ExperimentConfig(), missing, MAX)
    with pytest.raises(DeviceError, match='/dev/i2c-9'):
        backend.open()
    assert backend.counters()['open_errors'] == 1
    with pytest.raises(DeviceError, match='not open'):
        backend.cycle([(0.0, 0.0, 0.0, 0.0)], 0.01)
    backend.vent()  # best effort: nothing to vent through, and no exception
    backend.close()


def test_vent_opens_every_vent_valve_and_the_next_cycle_resumes_control(rig):
    rig.backend.cycle([(20.0 * PSI,) * 4], 0.01)
    rig.backend.vent()
    for regulator in rig.plant.regulators[0]:
        assert (regulator.mode, regulator.manual_valves) == (1, 0b10)
        assert regulator.setpoint == pytest.approx(setpoint_to_pa(0))
    rig.backend.cycle([(5.0 * PSI,) * 4], 0.01)
    for regulator in rig.plant.regulators[0]:
        assert regulator.mode == 0
        assert regulator.setpoint / PSI == pytest.approx(5.0, abs=0.08)


def test_vent_is_best_effort_and_reopens_a_closed_bus(rig):
    rig.backend.cycle([(20.0 * PSI,) * 4], 0.01)
    del rig.bus.devices[SKIN.i2c.regulators[0]]
    rig.backend.vent()
    assert [r.manual_valves for r in rig.plant.regulators[0][1:]] == [0b10] * 3
    assert rig.backend.counters()['regulator_errors'] == 1
    rig.backend.close()
    rig.plant.regulators[0][3].manual_valves = 0
    rig.backend.vent()
    assert len(rig.buses) == 2
    assert rig.plant.regulators[0][3].manual_valves == 0b10
    with pytest.raises(OSError):
        rig.buses[-1].read_i2c_block_data(SKIN.i2c.sensors[0], 0, 2)


def test_a_regulator_that_restarted_is_put_back_under_automatic_control(rig):
    command = [(12.0 * PSI,) * 4]
    rig.backend.cycle(command, 0.01)
    # A brown-out: the firmware comes back in manual hold with its power-up set point.
    address = SKIN.i2c.regulators[2]
    rig.bus.devices[address] = RegulatorFirmware(rig.plant.regulators[0][2])
    assert rig.plant.regulators[0][2].mode == 1
    for _ in range(4):
        rig.backend.cycle(command, 0.01)
    assert rig.plant.regulators[0][2].mode == 0
    assert rig.plant.regulators[0][2].setpoint / PSI == pytest.approx(12.0, abs=0.08)


@pytest.mark.parametrize(
    'bad',
    [math.nan, math.inf, -math.inf, -1.0, -1e-9, MAX * (1 + 1e-12), 1e12],
)
def test_out_of_range_set_points_are_refused_before_any_transfer(rig, bad):
    before = rig.backend.counters()['transfers']
    with pytest.raises(ValueError, match='seg0 a3'):
        rig.backend.cycle([(0.0, 0.0, bad, 0.0)], 0.01)
    assert rig.backend.counters()['transfers'] == before


def test_malformed_set_point_lists_are_refused(rig):
    with pytest.raises(ValueError, match='1 segments'):
        rig.backend.cycle([(0.0,) * 4, (0.0,) * 4], 0.01)
    with pytest.raises(ValueError, match='4 set points'):
        rig.backend.cycle([(0.0,) * 3], 0.01)


def test_a_segment_without_addresses_is_a_configuration_error():
    bare = replace(defaults.default_segment('seg1'), skin=replace(SKIN, i2c=None))
    experiment = ExperimentConfig(segments=(defaults.default_segment('seg0'), bare))
    with pytest.raises(ConfigError, match=r"segments\[1\].skin.i2c.*'seg1'"):
        I2cBackend(experiment, never_opened, MAX)


def test_segments_sharing_addresses_are_a_configuration_error():
    experiment = ExperimentConfig(
        segments=(defaults.default_segment('seg0'), defaults.default_segment('seg1'))
    )
    with pytest.raises(ConfigError, match="0x10 of segment 'seg1'.*'seg0'"):
        I2cBackend(experiment, never_opened, MAX)


def never_opened() -> I2cBus:
    pytest.fail('the backend opened a bus it should have refused to build')


@pytest.mark.parametrize(
    ('kwargs', 'match'),
    [
        ({'max_pressure': math.nan}, 'max_pressure'),
        ({'max_pressure': 0.0}, 'max_pressure'),
        ({'max_pressure': -5.0}, 'max_pressure'),
        ({'max_pressure': MAX, 'half_band': 0}, 'half_band'),
        ({'max_pressure': MAX, 'half_band': 256}, 'half_band'),
        ({'max_pressure': MAX, 'half_band': True}, 'half_band'),
    ],
)
def test_bad_constructor_arguments_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        I2cBackend(ExperimentConfig(), never_opened, **kwargs)


def test_the_limit_code_follows_max_pressure():
    rig = Rig(ExperimentConfig(), max_pressure=10.0 * PSI)
    rig.backend.cycle([(10.0 * PSI,) * 4], 0.01)
    code = max_setpoint_code(10.0 * PSI)
    assert rig.plant.regulators[0][0].setpoint == pytest.approx(setpoint_to_pa(code))
    assert rig.plant.regulators[0][0].setpoint <= 10.0 * PSI
