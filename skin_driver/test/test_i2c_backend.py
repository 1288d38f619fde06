"""The i2c backend against the register-level model of the regulators and sensor boards."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
import errno
import math

import pytest

from skin_driver.backend import Condition, DeviceError, DeviceLimits
from skin_driver.i2c_backend import (
    adc_to_pa,
    I2cBackend,
    I2cBus,
    max_setpoint_code,
    sensor_railed,
    SENSOR_SPAN,
    setpoint_to_pa,
    SETPOINT_UNIT,
    smbus_factory,
)
from skin_model import defaults
from skin_model.config import ConfigError, ExperimentConfig
from skin_model.skin import I2cAddresses
from skin_model.units import PSI
from skin_sim.faults import DeviceSilent, SensorNaN, SensorStuck
from skin_sim.i2c_devices import pressure_bytes, RegulatorFirmware, RegulatorLike, SimulatedI2cBus
from skin_sim.plant import Plant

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


class Rig:
    """A real plant, the register model on it and an open backend on that model."""

    def __init__(self, experiment: ExperimentConfig, max_pressure: float = MAX) -> None:
        self.experiment = experiment
        self.plant = Plant.from_experiment(experiment, seed=11)
        self.buses: list[SimulatedI2cBus] = []
        self.backend = I2cBackend(experiment, self.open_bus, max_pressure, clock=lambda: 7.0)
        self.backend.open()

    @property
    def bus(self) -> SimulatedI2cBus:
        return self.buses[-1]

    def open_bus(self) -> I2cBus:
        self.buses.append(SimulatedI2cBus.for_experiment(self.plant, self.experiment))
        return self.buses[-1]

    def regulators(self, segment: int = 0):
        return [self.plant.regulator(segment, a) for a in range(4)]

    def registers(self, address: int) -> bytearray:
        firmware = self.bus.devices[address]
        assert isinstance(firmware, RegulatorFirmware)
        return firmware.registers

    def run(self, setpoints: Sequence[tuple[float, float, float, float]], duration: float):
        """Cycle at 100 Hz for ``duration`` s of plant time; return the last reading."""
        reading = None
        for _ in range(round(duration / 0.01)):
            reading = self.backend.cycle(setpoints, 0.01)
            self.plant.step(0.01)
        return reading


@pytest.fixture
def rig() -> Rig:
    return Rig(ExperimentConfig())


VENTED = (0.0, 0.0, 0.0, 0.0)


def test_open_vents_then_switches_to_automatic(rig):
    for address, regulator in zip(SKIN.i2c.regulators, rig.regulators(), strict=True):
        registers = rig.registers(address)
        assert (registers[16], registers[21], registers[22]) == (0, 10, 0)
        assert regulator.mode == 0
        assert regulator.setpoint == 0.0
        assert regulator.half_band == pytest.approx(10 * SETPOINT_UNIT)


def test_commands_reach_the_plant(rig):
    command = (15.0 * PSI, 0.0, 22.0 * PSI, MAX)
    rig.backend.cycle([command], 0.01)
    regulators = rig.regulators()
    assert [r.mode for r in regulators] == [0] * 4
    codes = [rig.registers(a)[16] for a in SKIN.i2c.regulators]
    assert codes == [128, 25, 175, 195]
    # Nearest set point unit, within half a unit (0.073 psi) of the command.
    assert regulators[0].setpoint / PSI == pytest.approx(15.0, abs=SETPOINT_UNIT / PSI / 2)
    assert regulators[1].setpoint == 0.0
    assert regulators[2].setpoint / PSI == pytest.approx(22.0, abs=SETPOINT_UNIT / PSI / 2)
    # The limit itself lands on the highest unit at or below it, 24.90 psi.
    assert regulators[3].setpoint == pytest.approx(setpoint_to_pa(195))
    assert regulators[3].setpoint < MAX


def test_pressures_come_back_in_pa(rig):
    command = (15.0 * PSI, 0.0, 22.0 * PSI, 8.0 * PSI)
    reading = rig.run([command], 3.0)
    assert reading.stamp == 7.0
    (segment,) = reading.segments
    truth = list(rig.plant.true_pressures(0))
    # The 10-bit read-back is what the regulators' sensors say, within half a code of the truth.
    assert segment.pressures == pytest.approx(list(rig.plant.measured_pressures(0)), abs=1e-6)
    half_code = adc_to_pa(0.5) - adc_to_pa(0.0)
    assert segment.pressures == pytest.approx(truth, abs=half_code)
    # And the bang-bang has settled inside its dead band around each command.
    band = 11 * SETPOINT_UNIT
    assert segment.pressures == pytest.approx(command, abs=band)
    assert truth[0] > 13.0 * PSI and truth[2] > 20.0 * PSI and truth[1] == 0.0


def test_counts_come_back_in_ic(rig):
    rest = rig.run([VENTED], 0.5).segments[0].counts
    reading = rig.run([(0.0, 0.0, 20.0 * PSI, 0.0)], 2.0)
    counts = reading.segments[0].counts
    calibrations = rig.plant.config.segments[0].skin.spec.sensors
    lengths = rig.plant.true_sensor_lengths(0)
    expected = [c.counts(length) for c, length in zip(calibrations, lengths, strict=True)]
    assert all(c == int(c) for c in counts)
    assert counts == pytest.approx(expected, abs=20.0)  # reading noise: 3 IC std
    # Actuator 3 bends the segment away from sensor 1, which stretches by about 1 mm.
    assert lengths[0] > 0.1009
    assert counts[0] > rest[0] + 80
    rig.plant.inject(SensorStuck(0, 5, 23456.0))
    reading = rig.run([VENTED], 0.01)
    assert reading.segments[0].counts[5] == 23456.0
    assert reading.segments[0].true_curvature is None


def test_two_segments_are_served_from_their_own_addresses():
    rig = Rig(two_segments())
    reading = rig.run([VENTED, (10.0 * PSI, 0.0, 0.0, 0.0)], 2.0)
    assert rig.plant.regulator(1, 0).setpoint / PSI == pytest.approx(10.0, abs=0.08)
    assert rig.plant.regulator(0, 0).setpoint == 0.0
    assert reading.segments[1].pressures[0] / PSI == pytest.approx(10.0, abs=1.6)
    assert reading.segments[0].pressures[0] / PSI == pytest.approx(0.0, abs=0.02)
    rig.plant.inject(SensorStuck(1, 0, 30000.0))
    reading = rig.run([VENTED, VENTED], 0.01)
    assert reading.segments[1].counts[0] == 30000.0
    assert reading.segments[0].counts[0] != 30000.0


def test_transfers_are_counted(rig):
    before = rig.backend.counters()['transfers']
    rig.backend.cycle([VENTED], 0.01)
    # Four set points, one automatic-mode refresh, four pressures, six counts.
    assert rig.backend.counters()['transfers'] - before == 15
    assert set(rig.backend.counters()) >= {
        'transfers',
        'regulator_errors',
        'sensor_errors',
        'bus_errors',
        'open_errors',
        'opens',
    }


def test_a_nan_sensor_gives_nan_and_is_counted(rig):
    rig.plant.inject(SensorNaN(0, 4))
    reading = rig.run([VENTED], 0.01)
    counts = reading.segments[0].counts
    assert math.isnan(counts[4])
    assert all(math.isfinite(c) for i, c in enumerate(counts) if i != 4)
    assert rig.backend.counters()['sensor_errors'] == 1
    rig.run([VENTED], 0.01)
    assert rig.backend.counters()['sensor_errors'] == 2


def test_an_absent_sensor_board_gives_nan_and_is_counted(rig):
    del rig.bus.devices[SKIN.i2c.sensors[1]]
    reading = rig.backend.cycle([VENTED], 0.01)
    assert math.isnan(reading.segments[0].counts[1])
    assert rig.backend.counters()['sensor_errors'] == 1
    assert rig.backend.counters()['regulator_errors'] == 0


def test_a_silent_regulator_raises_device_error_naming_it(rig):
    del rig.bus.devices[SKIN.i2c.regulators[1]]
    with pytest.raises(DeviceError, match='seg0 regulator a2 at 0x21'):
        rig.backend.cycle([VENTED], 0.01)
    assert rig.backend.counters()['regulator_errors'] == 1


def test_a_silent_device_raises_device_error(rig):
    rig.plant.inject(DeviceSilent())
    with pytest.raises(DeviceError):
        rig.backend.cycle([VENTED], 0.01)
    rig.backend.close()
    with pytest.raises(DeviceError):
        rig.backend.open()
    rig.plant.clear_faults()
    rig.backend.open()
    assert len(rig.backend.cycle([VENTED], 0.01).segments[0].counts) == 6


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
        rig.backend.cycle([VENTED], 0.01)
    experiment = ExperimentConfig()
    plant = Plant.from_experiment(experiment)
    backend = I2cBackend(
        experiment,
        lambda: LostSensorBus(SimulatedI2cBus.for_experiment(plant, experiment), SKIN.i2c.sensors),
        MAX,
    )
    backend.open()
    with pytest.raises(DeviceError, match='bus lost'):
        backend.cycle([VENTED], 0.01)
    assert backend.counters()['bus_errors'] == 1
    assert backend.counters()['sensor_errors'] == 0


def test_a_bus_that_cannot_be_opened_raises_device_error():
    def missing() -> I2cBus:
        raise FileNotFoundError(errno.ENOENT, 'No such file or directory', '/dev/i2c-9')

    backend = I2cBackend(ExperimentConfig(), missing, MAX)
    with pytest.raises(DeviceError, match='/dev/i2c-9'):
        backend.open()
    assert backend.counters()['open_errors'] == 1
    with pytest.raises(DeviceError, match='not open'):
        backend.cycle([VENTED], 0.01)
    backend.vent()  # best effort: nothing to vent through, and no exception
    backend.close()


def test_vent_opens_every_vent_valve_and_the_next_cycle_resumes_control(rig):
    rig.run([(20.0 * PSI,) * 4], 2.0)
    assert min(rig.plant.true_pressures(0)) > 18.0 * PSI
    rig.backend.vent()
    for address, regulator in zip(SKIN.i2c.regulators, rig.regulators(), strict=True):
        assert (regulator.mode, regulator.manual_valves) == (1, 0b10)
        assert rig.registers(address)[16] == 0
    rig.plant.step(2.0)
    assert max(rig.plant.true_pressures(0)) < 0.01 * PSI
    rig.run([(5.0 * PSI,) * 4], 2.0)
    for regulator in rig.regulators():
        assert regulator.mode == 0
        assert regulator.setpoint / PSI == pytest.approx(5.0, abs=0.08)
        assert regulator.pressure / PSI == pytest.approx(5.0, abs=1.6)


def test_vent_is_best_effort_and_reopens_a_closed_bus(rig):
    rig.run([(20.0 * PSI,) * 4], 2.0)
    del rig.bus.devices[SKIN.i2c.regulators[0]]
    rig.backend.vent()
    assert [r.manual_valves for r in rig.regulators()[1:]] == [0b10] * 3
    assert rig.backend.counters()['regulator_errors'] == 1
    # Closed (after a fault, say): vent opens a bus of its own, vents and closes it again.
    rig.backend.close()
    rig.backend.vent()
    assert len(rig.buses) == 2
    assert [r.manual_valves for r in rig.regulators()] == [0b10] * 4
    with pytest.raises(OSError):
        rig.buses[-1].read_i2c_block_data(SKIN.i2c.sensors[0], 0, 2)
    rig.plant.step(2.0)
    assert max(rig.plant.true_pressures(0)) < 0.01 * PSI


def test_a_regulator_that_restarted_is_put_back_under_automatic_control(rig):
    command = [(12.0 * PSI,) * 4]
    rig.run(command, 0.01)
    # A brown-out: the firmware comes back in manual hold with its power-up set point.
    address = SKIN.i2c.regulators[2]
    rig.bus.devices[address] = RegulatorFirmware(rig.plant.regulator(0, 2))
    assert rig.plant.regulator(0, 2).mode == 1
    rig.run(command, 0.04)
    assert rig.plant.regulator(0, 2).mode == 0
    assert rig.plant.regulator(0, 2).setpoint / PSI == pytest.approx(12.0, abs=0.08)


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
        rig.backend.cycle([VENTED, VENTED], 0.01)
    with pytest.raises(ValueError, match='4 set points'):
        rig.backend.cycle([(0.0,) * 3], 0.01)


def never_opened() -> I2cBus:
    pytest.fail('the backend opened a bus it should have refused to build')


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


def test_a_lower_limit_lowers_the_highest_code():
    rig = Rig(ExperimentConfig(), max_pressure=10.0 * PSI)
    rig.backend.cycle([(10.0 * PSI,) * 4], 0.01)
    code = max_setpoint_code(10.0 * PSI)
    assert rig.registers(SKIN.i2c.regulators[0])[16] == code == 93
    assert rig.plant.regulator(0, 0).setpoint == pytest.approx(setpoint_to_pa(code))
    assert rig.plant.regulator(0, 0).setpoint <= 10.0 * PSI


def test_a_narrower_half_band_is_written_on_open():
    experiment = ExperimentConfig()
    plant = Plant.from_experiment(experiment)
    backend = I2cBackend(
        experiment, lambda: SimulatedI2cBus.for_experiment(plant, experiment), MAX, half_band=3
    )
    backend.open()
    assert plant.regulator(0, 0).half_band == pytest.approx(3 * SETPOINT_UNIT)


def test_a_missing_linux_bus_is_a_device_error(tmp_path):
    # Through real smbus2: opening a /dev/i2c-N that is not there fails as hardware would.
    backend = I2cBackend(ExperimentConfig(), smbus_factory(str(tmp_path / 'i2c-99')), MAX)
    with pytest.raises(DeviceError, match='cannot open the i2c bus'):
        backend.open()
    assert backend.counters()['open_errors'] == 1


# --------------------------------------------------------------------------------------------
# What the backend tells the driver besides the readings: applied, conditions, limits


def test_applied_is_the_pressure_of_the_code_written(rig):
    command = (15.0 * PSI, 0.0, 22.0 * PSI, MAX)
    reading = rig.backend.cycle([command], 0.01)
    assert [rig.registers(a)[16] for a in SKIN.i2c.regulators] == [128, 25, 175, 195]
    applied = reading.segments[0].applied
    # Code 25 stands for a pressure below atmosphere: the regulator vents, it holds 0 Pa gauge.
    assert setpoint_to_pa(25) < 0.0
    assert applied == (setpoint_to_pa(128), 0.0, setpoint_to_pa(175), setpoint_to_pa(195))
    # What the firmware model hands its regulators (its own copy of the conversion).
    assert applied == pytest.approx([r.setpoint for r in rig.regulators()], abs=1e-9)
    assert all(isinstance(v, float) for v in applied)
    assert reading.conditions == frozenset()


def test_applied_after_a_vent_is_what_the_vent_wrote(rig):
    rig.run([(20.0 * PSI,) * 4], 0.5)
    rig.backend.vent()
    assert [r.setpoint for r in rig.regulators()] == [0.0] * 4
    # The driver's next, vented cycle: the regulators stay at atmosphere, and say so.
    reading = rig.backend.cycle([VENTED], 0.01)
    assert reading.segments[0].applied == VENTED
    assert [r.setpoint for r in rig.regulators()] == [0.0] * 4


def test_two_segments_report_their_own_applied_set_points():
    rig = Rig(two_segments())
    reading = rig.backend.cycle([VENTED, (10.0 * PSI, 0.0, 0.0, 5.0 * PSI)], 0.01)
    assert reading.segments[0].applied == VENTED
    tip = reading.segments[1].applied
    assert tip[0] == pytest.approx(10.0 * PSI, abs=SETPOINT_UNIT / 2)
    assert tip[3] == pytest.approx(5.0 * PSI, abs=SETPOINT_UNIT / 2)
    assert tip == pytest.approx([rig.plant.regulator(1, a).setpoint for a in range(4)], abs=1e-9)


def test_limits_are_the_sensor_span_without_a_watchdog(rig):
    assert rig.backend.limits() == DeviceLimits(max_pressure=SENSOR_SPAN, watchdog_timeout=None)
    assert SENSOR_SPAN == pytest.approx(30.0 * PSI)
    closed = I2cBackend(ExperimentConfig(), never_opened, MAX)
    assert closed.limits() == DeviceLimits(max_pressure=SENSOR_SPAN, watchdog_timeout=None)


def test_a_failed_sensor_board_is_a_sensor_fault(rig):
    rig.plant.inject(SensorNaN(0, 4))
    assert rig.run([VENTED], 0.01).conditions == {Condition.SENSOR_FAULT}
    rig.plant.clear_faults()
    assert rig.run([VENTED], 0.01).conditions == frozenset()
    del rig.bus.devices[SKIN.i2c.sensors[1]]
    assert rig.backend.cycle([VENTED], 0.01).conditions == {Condition.SENSOR_FAULT}


class RailedSensor(RegulatorFirmware):
    """The regulator's firmware with its sensor's output at an ADC rail (disconnected, shorted)."""

    def __init__(self, regulator: RegulatorLike, adc: int) -> None:
        self.adc = adc
        super().__init__(regulator)

    def _refresh_pressure(self) -> None:
        self.registers[19], self.registers[20] = pressure_bytes(self.adc)


@pytest.mark.parametrize('adc', [0, 1023])
def test_a_regulator_reading_at_an_adc_rail_is_a_regulator_fault(rig, adc):
    address = SKIN.i2c.regulators[1]
    rig.bus.devices[address] = RailedSensor(rig.plant.regulator(0, 1), adc)
    reading = rig.backend.cycle([VENTED], 0.01)
    assert reading.conditions == {Condition.REGULATOR_FAULT}
    # The reading itself is passed on as the sensor gave it.
    assert reading.segments[0].pressures[1] == adc_to_pa(adc)


def test_sensor_rails_are_no_pressure_of_the_rig():
    # Every code a healthy sensor gives between atmosphere and the 30 psi supply is in range.
    assert not any(sensor_railed(code) for code in range(1, 1023))
    assert sensor_railed(0) and sensor_railed(1023) and sensor_railed(math.nan)
    assert sensor_railed(-5.0) and sensor_railed(2000.0)


class GarbledPressureBus:
    """A bus on which one regulator's pressure reads come back with low bits the PIC never sets."""

    def __init__(self, bus: SimulatedI2cBus, address: int) -> None:
        self.bus = bus
        self.address = address

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None:
        self.bus.write_byte_data(i2c_addr, register, value)

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int) -> list[int]:
        data = self.bus.read_i2c_block_data(i2c_addr, register, length)
        if i2c_addr == self.address:
            data[1] |= 0x3F  # a floating SDA line reads 1s
        return data

    def close(self) -> None:
        self.bus.close()


def test_a_pressure_read_the_firmware_cannot_have_sent_is_a_regulator_fault():
    experiment = ExperimentConfig()
    plant = Plant.from_experiment(experiment)
    address = SKIN.i2c.regulators[3]
    backend = I2cBackend(
        experiment,
        lambda: GarbledPressureBus(SimulatedI2cBus.for_experiment(plant, experiment), address),
        MAX,
    )
    backend.open()
    assert backend.cycle([VENTED], 0.01).conditions == {Condition.REGULATOR_FAULT}
