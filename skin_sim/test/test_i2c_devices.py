"""Register-level tests of the simulated regulator firmware and sensor boards."""

from __future__ import annotations

import binascii
from dataclasses import dataclass, field, replace
import errno

import numpy as np
from numpy.typing import NDArray
import pytest

from skin_model import defaults
from skin_model.config import ExperimentConfig
from skin_model.skin import I2cAddresses
from skin_model.units import PSI
from skin_sim.faults import DeviceSilent, SensorDead, SensorNaN, SensorStuck
from skin_sim.i2c_devices import BOARD_FRESH, BOARD_SATURATED, SimulatedI2cBus
from skin_sim.plant import MAX_CATCH_UP, Plant

SENSORS = (0x10, 0x11, 0x12, 0x13, 0x14, 0x15)
REGULATORS = (0x20, 0x21, 0x22, 0x23)
ADDRESSES = I2cAddresses(sensors=SENSORS, regulators=REGULATORS)
# One set point unit, written out from the ASDX 030PG data (0-30 psi over 10-90 % of 1023 codes).
UNIT_PSI = 4 * 30.0 / (0.8 * 1023)


@dataclass
class FakeRegulator:
    """A plant regulator reduced to its registers and the sensor's transfer function."""

    setpoint: float = -1.0
    half_band: float = -1.0
    mode: int = -1
    manual_valves: int = -1
    pressure: float = 0.0

    def sensor_adc(self) -> int:
        adc = round(1023 * (0.1 + 0.8 * self.pressure / (30.0 * PSI)))
        return min(max(adc, 0), 1023)


@dataclass
class FakePlant:
    segment_count: int = 1
    responsive: bool = True
    counts: NDArray[np.float64] = field(
        default_factory=lambda: np.array([21000.0, 21100.0, 21200.0, 21300.0, 21400.0, 21500.0])
    )
    regulators: list[FakeRegulator] = field(
        default_factory=lambda: [FakeRegulator() for _ in range(4)]
    )
    stepped: list[float] = field(default_factory=list)
    time: float = 0.0
    samples: int = 0

    def step(self, duration: float) -> None:
        self.stepped.append(duration)
        self.time += duration

    def sensor_counts(self, segment: int) -> NDArray[np.float64]:
        assert segment == 0
        self.samples += 1
        return self.counts.copy()

    def regulator(self, segment: int, actuator: int) -> FakeRegulator:
        assert segment == 0
        return self.regulators[actuator]


@pytest.fixture
def plant() -> FakePlant:
    return FakePlant()


@pytest.fixture
def bus(plant: FakePlant) -> SimulatedI2cBus:
    return SimulatedI2cBus(plant, [ADDRESSES])


def test_power_up_is_the_firmware_default_manual_hold(plant, bus):
    for regulator in plant.regulators:
        assert regulator.mode == 1
        assert regulator.manual_valves == 0
        assert regulator.half_band == pytest.approx(10 * UNIT_PSI * PSI)
        # 127 sits at ADC codes 508..511, about 15 psi on a gauge sensor.
        assert regulator.setpoint / PSI == pytest.approx((509.5 / 1023 - 0.1) * 37.5)
        assert regulator.setpoint / PSI == pytest.approx(14.93, abs=0.01)


def test_setpoint_write_reaches_the_plant_regulator(plant, bus):
    bus.write_byte_data(0x22, 22, 0)
    bus.write_byte_data(0x22, 16, 196)
    regulator = plant.regulators[2]
    assert regulator.mode == 0
    assert regulator.setpoint / PSI == pytest.approx(25.0, abs=UNIT_PSI / 2)
    assert regulator.setpoint / PSI == pytest.approx((785.5 / 1023 - 0.1) * 37.5)
    # The others keep their power-up set point.
    assert plant.regulators[1].setpoint / PSI == pytest.approx(14.93, abs=0.01)


@pytest.mark.parametrize('code', [0, 1, 25])
def test_setpoints_below_atmosphere_reach_the_plant_as_zero(plant, bus, code):
    # Code 25 is -0.03 psi, code 0 -3.7 psi: either way the firmware vents to atmosphere.
    bus.write_byte_data(0x20, 16, code)
    assert plant.regulators[0].setpoint == 0.0
    bus.write_byte_data(0x20, 16, 26)
    assert plant.regulators[0].setpoint / PSI == pytest.approx(0.117, abs=0.001)


@pytest.mark.parametrize(
    ('pressure_psi', 'adc'), [(0.0, 102), (12.0, 430), (25.0, 784), (30.0, 921), (40.0, 1023)]
)
def test_pressure_reads_back_left_justified(plant, bus, pressure_psi, adc):
    plant.regulators[1].pressure = pressure_psi * PSI
    high, low = bus.read_i2c_block_data(0x21, 19, 2)
    assert high == adc >> 2
    assert low == (adc & 0b11) << 6
    assert low & 0b0011_1111 == 0
    assert (high << 2) | (low >> 6) == adc


def test_only_send_pressure_makes_every_read_return_the_pressure(plant, bus):
    plant.regulators[0].pressure = 12.0 * PSI
    assert bus.read_i2c_block_data(0x20, 16, 2) == [107, 128]
    assert bus.read_byte_data(0x20, 22) == 107


def test_registers_read_back_once_only_send_pressure_is_cleared(plant, bus):
    plant.regulators[0].pressure = 12.0 * PSI
    bus.write_byte_data(0x20, 23, 0)
    bus.write_i2c_block_data(0x20, 16, [150, 7, 2])
    assert bus.read_i2c_block_data(0x20, 16, 8) == [150, 7, 2, 107, 128, 10, 1, 0]
    assert bus.read_byte_data(0x20, 21) == 10


def test_block_write_advances_the_index_and_drops_bytes_past_the_array(plant, bus):
    bus.write_byte_data(0x20, 23, 0)
    bus.write_i2c_block_data(0x20, 30, [1, 2, 3, 4])
    assert bus.read_i2c_block_data(0x20, 30, 4) == [1, 2, 0xFF, 0xFF]


def test_pressure_bytes_are_refreshed_over_a_write(plant, bus):
    plant.regulators[3].pressure = 12.0 * PSI
    bus.write_i2c_block_data(0x23, 19, [0, 0])
    assert bus.read_i2c_block_data(0x23, 19, 2) == [107, 128]


def test_half_band_write_reaches_the_plant(plant, bus):
    bus.write_byte_data(0x21, 21, 3)
    assert plant.regulators[1].half_band / PSI == pytest.approx(3 * UNIT_PSI)
    assert plant.regulators[1].half_band / PSI == pytest.approx(0.440, abs=0.001)


def test_manual_states_drive_the_valves(plant, bus):
    regulator = plant.regulators[0]
    bus.write_byte_data(0x20, 22, 0)
    assert regulator.mode == 0
    bus.write_byte_data(0x20, 18, 2)  # inflate, but automatic mode ignores it
    assert regulator.mode == 0
    bus.write_byte_data(0x20, 22, 1)
    assert (regulator.mode, regulator.manual_valves) == (1, 0b01)
    bus.write_byte_data(0x20, 18, 0)
    assert regulator.manual_valves == 0b10
    bus.write_byte_data(0x20, 18, 1)
    assert regulator.manual_valves == 0
    bus.write_byte_data(0x20, 18, 2)
    bus.write_byte_data(0x20, 18, 9)  # no such state: the PIC leaves the valves alone
    assert regulator.manual_valves == 0b01


def test_unknown_mode_closes_both_valves(plant, bus):
    bus.write_byte_data(0x20, 18, 2)
    bus.write_byte_data(0x20, 22, 5)
    assert (plant.regulators[0].mode, plant.regulators[0].manual_valves) == (1, 0)


def test_a_segment_s_boards_share_one_sample_per_instant(plant, bus):
    for address in SENSORS:
        bus.read_i2c_block_data(address, 0, 2)
    assert plant.samples == 1
    plant.counts[0] = 30000.0
    assert bus.read_i2c_block_data(SENSORS[0], 0, 2) == [0x52, 0x08]
    plant.step(0.001)
    assert bus.read_i2c_block_data(SENSORS[0], 0, 2) == [0x75, 0x30]
    assert plant.samples == 2


def test_sensor_boards_return_counts_big_endian(plant, bus):
    plant.counts[:] = [22925.0, 0.0, 255.0, 256.0, 65534.0, 20400.0]
    expected = [[0x59, 0x8D], [0, 0], [0, 0xFF], [1, 0], [0xFF, 0xFE], [0x4F, 0xB0]]
    assert [bus.read_i2c_block_data(a, 0, 2) for a in SENSORS] == expected
    assert bus.read_byte_data(SENSORS[0], 0) == 0x59
    # Past the six registers (skin_firmware/sensor_board): released SDA.
    assert bus.read_i2c_block_data(SENSORS[0], 0x42, 4) == [0xFF] * 4


def test_sensor_board_registers_check_the_count_as_the_firmware_board_does(plant, bus):
    plant.counts[0] = 22925.0
    first = bus.read_i2c_block_data(SENSORS[0], 0, 8)
    count, status, check, sequence = first[:2], first[2], first[3:5], first[5]
    assert count == [0x59, 0x8D] and first[6:] == [0xFF, 0xFF]
    assert status == BOARD_FRESH  # a measurement not yet read
    assert binascii.crc_hqx(bytes(first[:3]), 0xFFFF).to_bytes(2, 'big') == bytes(check)
    # Read again before the plant moves: the same measurement, no longer fresh.
    again = bus.read_i2c_block_data(SENSORS[0], 0, 6)
    assert again[:2] == count and again[2] == 0 and again[5] == sequence
    assert binascii.crc_hqx(bytes(again[:3]), 0xFFFF).to_bytes(2, 'big') == bytes(again[3:5])
    plant.step(0.001)
    newer = bus.read_i2c_block_data(SENSORS[0], 5, 1)  # from the index written
    assert newer == [(sequence + 1) & 0xFF]
    assert bus.read_i2c_block_data(SENSORS[0], 2, 1) == [BOARD_FRESH]


def test_sensor_counts_saturate_below_the_failure_sentinel(plant, bus):
    plant.counts[0] = 70000.0
    plant.counts[1] = -5.0
    # 0xFFFF is the bridge's "board did not answer" (docs/protocol.md §3): a count stops short.
    assert bus.read_i2c_block_data(SENSORS[0], 0, 3) == [0xFF, 0xFE, BOARD_FRESH | BOARD_SATURATED]
    assert bus.read_i2c_block_data(SENSORS[1], 0, 2) == [0, 0]


def test_sensor_board_with_a_nan_count_does_not_answer(plant, bus):
    plant.counts[3] = np.nan
    with pytest.raises(OSError) as caught:
        bus.read_i2c_block_data(SENSORS[3], 0, 2)
    assert caught.value.errno == errno.EREMOTEIO
    assert bus.read_i2c_block_data(SENSORS[2], 0, 2) == [0x52, 0xD0]


def test_sensor_board_ignores_writes(plant, bus):
    bus.write_byte_data(SENSORS[0], 0, 0x12)
    bus.write_i2c_block_data(SENSORS[0], 3, [1, 2, 3])
    assert bus.read_i2c_block_data(SENSORS[0], 0, 2) == [0x52, 0x08]


@pytest.mark.parametrize(
    'transfer',
    [
        lambda b: b.read_byte_data(0x30, 19),
        lambda b: b.write_byte_data(0x30, 16, 0),
        lambda b: b.read_i2c_block_data(0x30, 19, 2),
        lambda b: b.write_i2c_block_data(0x30, 16, [0]),
    ],
    ids=['read_byte_data', 'write_byte_data', 'read_i2c_block_data', 'write_i2c_block_data'],
)
def test_absent_address_raises_enxio(bus, transfer):
    with pytest.raises(OSError) as caught:
        transfer(bus)
    assert caught.value.errno == errno.ENXIO


def test_silent_plant_fails_every_transfer(plant, bus):
    plant.responsive = False
    for address in (*SENSORS, *REGULATORS):
        with pytest.raises(OSError) as caught:
            bus.read_i2c_block_data(address, 19, 2)
        assert caught.value.errno == errno.EREMOTEIO
    with pytest.raises(OSError):
        bus.write_byte_data(REGULATORS[0], 16, 0)
    plant.responsive = True
    assert bus.read_i2c_block_data(SENSORS[0], 0, 2) == [0x52, 0x08]


def test_closed_bus_fails_every_transfer(bus):
    bus.close()
    with pytest.raises(OSError) as caught:
        bus.read_i2c_block_data(SENSORS[0], 0, 2)
    assert caught.value.errno == errno.EBADF


@pytest.mark.parametrize(
    'transfer',
    [
        lambda b: b.write_byte_data(0x20, 16, 256),
        lambda b: b.write_byte_data(0x20, 16, -1),
        lambda b: b.write_byte_data(0x20, 300, 0),
        lambda b: b.write_i2c_block_data(0x20, 16, [1, 2.5]),
        lambda b: b.read_i2c_block_data(0x20, 19, 33),
        lambda b: b.read_i2c_block_data(0x20, 19, 0),
    ],
)
def test_malformed_transfers_are_refused(plant, bus, transfer):
    with pytest.raises(ValueError):
        transfer(bus)
    # Nothing half-written reached the plant.
    assert plant.regulators[0].setpoint / PSI == pytest.approx(14.93, abs=0.01)


def test_addresses_must_be_distinct_and_one_set_per_segment(plant):
    with pytest.raises(ValueError, match='0x10'):
        SimulatedI2cBus(FakePlant(segment_count=2), [ADDRESSES, ADDRESSES])
    with pytest.raises(ValueError, match='2 address sets'):
        SimulatedI2cBus(plant, [ADDRESSES, ADDRESSES])


def test_clock_advances_the_plant_before_each_transfer(plant):
    now = [10.0]
    bus = SimulatedI2cBus(plant, [ADDRESSES], clock=lambda: now[0])
    bus.read_i2c_block_data(SENSORS[0], 0, 2)
    assert plant.stepped == []
    now[0] = 10.25
    bus.read_i2c_block_data(SENSORS[0], 0, 2)
    bus.read_i2c_block_data(SENSORS[1], 0, 2)
    now[0] = 10.5
    bus.write_byte_data(REGULATORS[0], 16, 0)
    assert plant.stepped == pytest.approx([0.25, 0.25])
    assert bus.transfers == 4


def test_after_a_stall_of_the_host_the_plant_makes_up_at_most_max_catch_up(plant):
    now = [10.0]
    bus = SimulatedI2cBus(plant, [ADDRESSES], clock=lambda: now[0])
    bus.read_i2c_block_data(SENSORS[0], 0, 2)
    now[0] = 13.0  # a host descheduled for 3 s
    bus.read_i2c_block_data(SENSORS[0], 0, 2)
    now[0] = 13.01  # then it follows the clock again, from where the clock is
    bus.read_i2c_block_data(SENSORS[0], 0, 2)
    assert plant.stepped == pytest.approx([MAX_CATCH_UP, 0.01])


# On the real plant: registers drive its regulators, boards read its sensors.


@pytest.fixture
def real() -> tuple[Plant, SimulatedI2cBus]:
    experiment = ExperimentConfig()
    plant = Plant.from_experiment(experiment, seed=3)
    return plant, SimulatedI2cBus.for_experiment(plant, experiment)


def test_real_plant_powers_up_in_manual_hold(real):
    plant, _ = real
    for actuator in range(4):
        regulator = plant.regulator(0, actuator)
        assert (regulator.mode, regulator.manual_valves) == (1, 0)
        assert regulator.setpoint / PSI == pytest.approx(14.93, abs=0.01)
    plant.step(1.0)
    assert list(plant.true_pressures(0)) == [0.0] * 4


def test_real_plant_regulates_to_a_written_setpoint(real):
    plant, bus = real
    bus.write_byte_data(REGULATORS[1], 16, 128)  # ADC 512..515: 15.07 psi
    bus.write_byte_data(REGULATORS[1], 22, 0)
    plant.step(3.0)
    regulator = plant.regulator(0, 1)
    assert regulator.setpoint / PSI == pytest.approx((513.5 / 1023 - 0.1) * 37.5)
    # Settled inside the dead band: the default half band is 10 units, 1.47 psi.
    assert regulator.pressure / PSI == pytest.approx(15.07, abs=10 * UNIT_PSI)
    assert regulator.pressure > 13.0 * PSI
    high, low = bus.read_i2c_block_data(REGULATORS[1], 19, 2)
    assert (high << 2) | (low >> 6) == regulator.sensor_adc()
    assert plant.regulator(0, 0).pressure == 0.0  # still in manual hold


def test_real_plant_narrow_half_band_settles_closer(real):
    plant, bus = real
    bus.write_byte_data(REGULATORS[2], 21, 1)
    bus.write_byte_data(REGULATORS[2], 16, 128)
    bus.write_byte_data(REGULATORS[2], 22, 0)
    plant.step(3.0)
    assert plant.regulator(0, 2).pressure / PSI == pytest.approx(15.07, abs=2 * UNIT_PSI)


def test_real_plant_manual_states_fill_and_vent(real):
    plant, bus = real
    bus.write_byte_data(REGULATORS[0], 18, 2)
    plant.step(0.1)
    filled = plant.regulator(0, 0).pressure
    assert filled > 5.0 * PSI
    bus.write_byte_data(REGULATORS[0], 18, 1)
    plant.step(0.5)
    assert plant.regulator(0, 0).pressure == pytest.approx(filled)
    bus.write_byte_data(REGULATORS[0], 18, 0)
    plant.step(2.0)
    assert plant.regulator(0, 0).pressure < 0.01 * PSI


def test_real_plant_sensor_boards_report_its_counts(real):
    plant, bus = real
    plant.step(0.5)
    counts = [int.from_bytes(bytes(bus.read_i2c_block_data(a, 0, 2)), 'big') for a in SENSORS]
    truth = plant.config.segments[0].skin.spec.sensors
    lengths = plant.true_sensor_lengths(0)
    expected = [c.counts(length) for c, length in zip(truth, lengths, strict=True)]
    assert 15000 < min(expected)
    assert counts == pytest.approx(expected, abs=20.0)  # noise std 3 IC


def test_real_plant_sensor_faults_reach_the_bus(real):
    plant, bus = real
    plant.inject(SensorStuck(0, 2, 23456.0))
    plant.inject(SensorDead(0, 3))
    plant.inject(SensorNaN(0, 4))
    plant.step(0.01)
    assert bus.read_i2c_block_data(SENSORS[2], 0, 2) == [0x5B, 0xA0]
    assert bus.read_i2c_block_data(SENSORS[3], 0, 2) == [0, 0]
    with pytest.raises(OSError):
        bus.read_i2c_block_data(SENSORS[4], 0, 2)


def test_real_plant_device_silent_fails_every_transfer(real):
    plant, bus = real
    plant.inject(DeviceSilent())
    for address in (*SENSORS, *REGULATORS):
        with pytest.raises(OSError) as caught:
            bus.read_i2c_block_data(address, 19, 2)
        assert caught.value.errno == errno.EREMOTEIO
    with pytest.raises(OSError):
        bus.write_byte_data(REGULATORS[0], 22, 0)
    assert plant.regulator(0, 0).mode == 1  # the write never arrived
    plant.clear_faults()
    bus.write_byte_data(REGULATORS[0], 22, 0)
    assert plant.regulator(0, 0).mode == 0


def test_for_experiment_needs_addresses_on_every_segment(real):
    plant, _ = real
    bare = replace(defaults.default_segment(), skin=replace(defaults.paper_skin(), i2c=None))
    with pytest.raises(ValueError, match="segment 'seg0'.*no i2c addresses"):
        SimulatedI2cBus.for_experiment(plant, ExperimentConfig(segments=(bare,)))
