"""The sensor board's firmware in simavr: its count against the capacitance of the sensor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skin_model import defaults
from skin_sim.capacitive import sensor_for_calibration
from skin_testing.firmware import board_counts, BOARD_OHMS, firmware_missing

pytestmark = pytest.mark.skipif(bool(firmware_missing()), reason=firmware_missing() or '')

F_CPU = 16e6
#: The ATmega328P's worst-case input thresholds, as the harness's RC model has them: the board
#: charges to V_IH = 0.6 Vcc and discharges to V_IL = 0.3 Vcc.
RC_CYCLES = math.log(1 / 0.4) + math.log(1 / 0.3)
SATURATED = 0x01
FRESH = 0x02


def test_the_board_counts_the_capacitance_of_the_plants_sensor_as_it_stretches():
    # The simulator's stretchable capacitor behind sensor v1 of the paper skin (skin_sim's
    # physical sensor model), read at rest and stretched by up to 12 mm.
    calibration = defaults.SKINS['paper_2019']().sensors[0]
    capacitor, _ = sensor_for_calibration(calibration.a0, calibration.a1,
                                          calibration.gauge_length)
    lengths = calibration.gauge_length + np.array([0.0, 0.003, 0.006, 0.009, 0.012])
    capacitances = [capacitor.static_capacitance(float(length)) for length in lengths]
    counts = board_counts(capacitances)
    values = np.array([c for c, _ in counts], dtype=float)
    assert all(status == FRESH for _, status in counts), counts
    # The RC times in instruction cycles, f R C (ln(1/0.4) + ln(1/0.3)), plus the capture's own
    # latency: a few cycles an edge, never negative (measured 8.5 to 10.9 IC here).
    ideal = F_CPU * BOARD_OHMS * RC_CYCLES * np.array(capacitances)
    latency = values - ideal
    assert np.all((latency >= 0.0) & (latency <= 20.0)), latency
    # And it moves with the stretch: more IC for a longer sensor line, every step.
    assert np.all(np.diff(values) > 0), values


def test_a_capacitance_too_large_to_time_saturates_below_the_failure_sentinel():
    ((count, status),) = board_counts([1e-9])  # 1 nF: 2.1 ms a measurement, past 16 bits
    assert count == 0xFFFE and status == SATURATED | FRESH
