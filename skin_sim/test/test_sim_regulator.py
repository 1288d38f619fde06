"""The lab regulator: 10-bit sensor, bang-bang with a dead band, supply limit, flow rates."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from skin_model.units import PSI
from skin_sim import RegulatorLeak
from skin_sim.regulator import (
    adc_from_pressure,
    adc_level,
    ADC_STEP,
    DEFAULT_HALF_BAND,
    FILL_TIME,
    pressure_from_adc,
    Regulator,
    SENSOR_MIN,
)
from skin_sim.testing import plant as build


@pytest.mark.parametrize(
    ('psi', 'adc'), [(0.0, 102), (12.0, 430), (25.0, 784), (30.0, 921), (40.0, 1023)]
)
def test_asdx_030pg_transfer_function(psi, adc):
    assert adc_from_pressure(psi * PSI) == adc
    assert adc == min(1023, round(1023 * (0.1 + 0.8 * psi / 30.0)))


def test_adc_round_trip_and_clipping():
    for adc in range(0, 1024):
        assert adc_from_pressure(pressure_from_adc(adc)) == adc
    assert adc_from_pressure(SENSOR_MIN - 1000.0) == 0
    assert adc_from_pressure(math.nan) == 0


def test_default_half_band_is_ten_setpoint_units():
    # 10 units of the 8-bit set point register (the 10-bit reading >> 2): 1.47 psi.
    assert DEFAULT_HALF_BAND == pytest.approx(40 * ADC_STEP)
    assert DEFAULT_HALF_BAND / PSI == pytest.approx(1.466, abs=0.001)
    assert build().regulator(0, 0).half_band == DEFAULT_HALF_BAND


def test_fill_reaches_the_set_point_at_the_first_order_rate():
    plant = build()
    plant.set_setpoints(0, [0.0, 0.0, 0.0, 22.0 * PSI])
    regulator = plant.regulator(0, 3)
    elapsed = 0
    while regulator.valves & 1 or elapsed == 0:
        plant.step(0.001)
        elapsed += 1
    expected = FILL_TIME * math.log(206843.0 / (206843.0 - 22.0 * PSI))
    assert elapsed / 1000.0 == pytest.approx(expected, abs=0.003)
    # It stops at the set point, on its quantised reading.
    assert 22.0 * PSI - ADC_STEP <= regulator.pressure <= 22.0 * PSI + 300.0
    assert plant.measured_pressures(0)[3] == pressure_from_adc(regulator.sensor_adc())
    assert abs(plant.measured_pressures(0)[3] - regulator.pressure) <= ADC_STEP / 2


def test_dead_band_small_changes_inside_it_do_nothing():
    plant = build()
    plant.set_setpoints(0, [15.0 * PSI, 0.0, 0.0, 0.0])
    plant.step(2.0)
    held = plant.regulator(0, 0).pressure
    plant.set_setpoints(0, [14.0 * PSI, 0.0, 0.0, 0.0])  # 1 psi down: inside the 1.47 psi band
    plant.step(2.0)
    assert plant.regulator(0, 0).pressure == held
    plant.set_setpoints(0, [16.0 * PSI, 0.0, 0.0, 0.0])  # 1 psi up: still inside
    plant.step(2.0)
    assert plant.regulator(0, 0).pressure == held
    plant.set_setpoints(0, [12.0 * PSI, 0.0, 0.0, 0.0])  # 3 psi down: vents to the set point
    plant.step(2.0)
    assert 12.0 * PSI - 2 * ADC_STEP <= plant.regulator(0, 0).pressure <= 12.0 * PSI


def test_hysteresis_under_a_leak():
    plant = build()
    plant.set_setpoints(0, [0.0, 18.0 * PSI, 0.0, 0.0])
    plant.step(2.0)
    plant.inject(RegulatorLeak(0, 1, 20000.0))  # Pa/s: a refill every 0.5 s
    regulator = plant.regulator(0, 1)
    low = high = regulator.pressure
    refills = 0
    was_filling = False
    for _ in range(20000):
        plant.step(0.001)
        low = min(low, regulator.pressure)
        high = max(high, regulator.pressure)
        filling = bool(regulator.valves & 1)
        refills += filling and not was_filling
        was_filling = filling
    # Starts filling only once the reading is below sp - half band, stops at the set point.
    sp, band = 18.0 * PSI, DEFAULT_HALF_BAND
    assert sp - band - 2 * ADC_STEP <= low <= sp - band + ADC_STEP
    assert sp - ADC_STEP <= high <= sp + 800.0
    assert refills >= 10


def test_venting_goes_to_atmosphere():
    plant = build()
    plant.set_setpoints(0, [0.0, 0.0, 20.0 * PSI, 0.0])
    plant.step(1.0)
    plant.vent_all()
    plant.step(3.0)
    # The vent closes once the reading is down to the 0 Pa code: what is left is below what the
    # 10-bit sensor resolves, and far too little to pull.
    assert (plant.true_pressures(0) <= ADC_STEP / 2).all()
    assert plant.true_forces(0).tolist() == [0.0, 0.0, 0.0, 0.0]
    assert plant.measured_pressures(0) == pytest.approx([pressure_from_adc(102)] * 4)
    assert plant.regulator(0, 2).setpoint == 0.0


def test_supply_limit():
    plant = build()
    with pytest.raises(ValueError, match=r'pressures\[2\] .* is above the supply pressure'):
        plant.set_setpoints(0, [0.0, 0.0, 31.0 * PSI, 0.0])
    # The register can ask for more than the supply gives (the I2C set point byte reaches
    # 33.7 psi); the actuator then only approaches the supply.
    regulator = plant.regulator(0, 2)
    regulator.setpoint = 33.0 * PSI
    plant.step(5.0)
    assert 29.5 * PSI < regulator.pressure <= 206843.0
    assert regulator.valves == 1


def test_manual_mode():
    plant = build()
    regulator = plant.regulator(0, 0)
    regulator.mode = 1
    regulator.manual_valves = 0b01
    plant.step(0.1)
    filled = regulator.pressure
    assert filled > 5.0 * PSI
    regulator.manual_valves = 0b00
    plant.step(0.5)
    assert regulator.pressure == filled
    regulator.manual_valves = 0b10
    plant.step(3.0)
    assert regulator.pressure == 0.0
    regulator.mode = 0
    assert regulator.mode == 0


def test_negative_register_set_point_vents_for_good():
    plant = build()
    plant.set_setpoints(0, [10.0 * PSI, 0.0, 0.0, 0.0])
    plant.step(1.0)
    regulator = plant.regulator(0, 0)
    regulator.setpoint = -3.0 * PSI
    plant.step(3.0)
    assert regulator.pressure == 0.0
    assert regulator.valves == 0b10


def test_register_validation():
    regulator = build().regulator(0, 0)
    with pytest.raises(ValueError, match='setpoint must lie in'):
        regulator.setpoint = 40.0 * PSI
    with pytest.raises(ValueError, match='setpoint must be finite'):
        regulator.setpoint = math.nan
    with pytest.raises(ValueError, match='half_band must be >= 0'):
        regulator.half_band = -1.0
    with pytest.raises(ValueError, match='mode must be 0'):
        regulator.mode = 2
    with pytest.raises(ValueError, match='manual_valves must be an integer'):
        regulator.manual_valves = 4
    with pytest.raises(AttributeError):
        regulator.pressure = 5.0  # type: ignore[misc]


@settings(max_examples=300, deadline=None)
@given(
    st.floats(SENSOR_MIN, 30.0 * PSI),
    st.floats(0.0, 5.0 * PSI),
    st.floats(0.0, 30.0 * PSI),
    st.booleans(),
    st.booleans(),
)
def test_valve_decisions_are_made_on_the_10_bit_code(setpoint, half_band, pressure, fill, vent):
    regulator = Regulator(206843.0, 1e-3)
    regulator.setpoint = setpoint
    regulator.half_band = half_band
    regulator._pressure = pressure
    regulator._filling, regulator._venting = fill, vent
    regulator.advance()
    # The firmware's rule, on the rounded reading: fill below sp - hb until sp, vent above
    # sp + hb until sp.
    code = adc_from_pressure(pressure)
    stop = adc_level(setpoint)
    expect_fill = code < (stop if fill else adc_level(setpoint - half_band))
    expect_vent = code > (stop if vent else adc_level(setpoint + half_band))
    assert regulator.valves == (1 if expect_fill else 0) | (2 if expect_vent else 0)
