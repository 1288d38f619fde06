"""Unit tests of the i2c backend's pure conversions: Pa, ADC codes, set point bytes, counts."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st
import pytest

from skin_driver.i2c_backend import (
    adc_to_pa,
    decode_count,
    decode_pressure,
    max_setpoint_code,
    pa_to_adc,
    setpoint_code,
    setpoint_to_pa,
    SETPOINT_UNIT,
)
from skin_model.units import PSI

ALL_CODES = range(256)


def test_sensor_transfer_function_is_the_asdx_030pg():
    # 0 and 30 psi at 10 % and 90 % of a 10-bit ADC sharing the sensor's supply.
    assert pa_to_adc(0.0) == pytest.approx(102.3)
    assert pa_to_adc(30.0 * PSI) == pytest.approx(920.7)
    assert adc_to_pa(102.3) == pytest.approx(0.0, abs=1e-9)
    assert adc_to_pa(511.5) / PSI == pytest.approx(15.0)


@given(st.floats(-50e3, 300e3))
def test_adc_to_pa_inverts_pa_to_adc(pressure):
    assert adc_to_pa(pa_to_adc(pressure)) == pytest.approx(pressure, abs=1e-6)


def test_one_setpoint_unit_is_0147_psi():
    assert SETPOINT_UNIT / PSI == pytest.approx(0.1466, abs=1e-4)
    steps = [setpoint_to_pa(c + 1) - setpoint_to_pa(c) for c in range(255)]
    assert steps == pytest.approx([SETPOINT_UNIT] * 255)


@pytest.mark.parametrize('code', ALL_CODES)
def test_setpoint_pressure_reads_back_as_its_own_code(code):
    # The firmware compares adc >> 2 with the byte: the byte's pressure must sit in its bin.
    adc = round(pa_to_adc(setpoint_to_pa(code)))
    assert adc >> 2 == code
    assert setpoint_code(setpoint_to_pa(code)) == code


def test_power_up_and_vent_codes():
    assert setpoint_code(0.0) == 25
    assert setpoint_to_pa(25) / PSI == pytest.approx(-0.029, abs=0.001)
    assert setpoint_to_pa(0) / PSI == pytest.approx(-3.695, abs=0.001)
    assert setpoint_to_pa(127) / PSI == pytest.approx(14.93, abs=0.01)


@given(st.floats(setpoint_to_pa(0), setpoint_to_pa(255)))
def test_setpoint_code_is_nearest(pressure):
    code = setpoint_code(pressure)
    assert abs(setpoint_to_pa(code) - pressure) <= SETPOINT_UNIT / 2 + 1e-6


@given(st.floats(-1e9, 1e9), st.integers(0, 255))
def test_setpoint_code_is_bounded(pressure, ceiling):
    code = setpoint_code(pressure, ceiling)
    assert 0 <= code <= ceiling


@pytest.mark.parametrize('pressure', [math.nan, math.inf, -math.inf])
def test_setpoint_code_refuses_non_finite(pressure):
    with pytest.raises(ValueError, match='finite'):
        setpoint_code(pressure)


def test_max_code_of_the_default_limit():
    # 25 psi lies between codes 195 (24.90 psi) and 196 (25.04 psi): the limit takes 195.
    assert max_setpoint_code(25.0 * PSI) == 195
    assert setpoint_to_pa(195) / PSI == pytest.approx(24.897, abs=0.001)
    assert setpoint_to_pa(196) > 25.0 * PSI
    assert max_setpoint_code(setpoint_to_pa(196)) == 196
    assert max_setpoint_code(1e9) == 255


@given(st.floats(1.0, 400e3))
def test_max_code_is_the_highest_at_or_below_the_limit(max_pressure):
    code = max_setpoint_code(max_pressure)
    assert setpoint_to_pa(code) <= max_pressure
    assert code == 255 or setpoint_to_pa(code + 1) > max_pressure


def test_pressure_bytes_decode_to_ten_bits():
    assert decode_pressure([107, 128]) == 430
    assert decode_pressure([255, 0xFF]) == 1023
    for adc in range(1024):
        assert decode_pressure([adc >> 2, (adc & 3) << 6]) == adc


def test_counts_are_big_endian():
    assert decode_count([0x59, 0x8D]) == 22925
    assert decode_count([0, 1]) == 1
    assert decode_count([0xFF, 0xFF]) == 65535
