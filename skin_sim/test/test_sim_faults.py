"""Injected faults behave as named, and only a NaN fault makes the plant return NaN."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skin_model.units import PSI
from skin_sim import (
    DeviceSilent,
    RegulatorLeak,
    RegulatorStuck,
    SensorDead,
    SensorDropout,
    SensorNaN,
    SensorStuck,
)
from skin_sim.regulator import DEFAULT_HALF_BAND
from skin_sim.testing import plant as build


def test_stuck_sensor_freezes_at_its_last_value():
    plant = build()
    last = plant.sensor_counts(0)
    plant.inject(SensorStuck(0, 1))
    plant.set_setpoints(0, [0.0, 0.0, 0.0, 22.0 * PSI])  # bends sensor 2 a lot
    for _ in range(20):
        plant.step(0.05)
        counts = plant.sensor_counts(0)
        assert counts[1] == last[1]
    assert counts[3] != last[3] or counts[0] != last[0]  # the others still answer


def test_stuck_sensor_at_a_given_value_and_before_any_reading():
    plant = build()
    plant.inject(SensorStuck(0, 4, counts=12345.0))
    plant.inject(SensorStuck(0, 0))
    first = plant.sensor_counts(0)
    assert first[4] == 12345.0
    assert first[0] == pytest.approx(22925.0, abs=1.0)  # the noise-free value at rest
    assert all(plant.sensor_counts(0)[0] == first[0] for _ in range(10))


def test_dead_sensor_reads_zero():
    plant = build()
    plant.inject(SensorDead(0, 2))
    counts = plant.sensor_counts(0)
    assert counts[2] == 0.0
    assert np.isfinite(counts).all()


def test_nan_only_under_a_nan_fault():
    plant = build()
    assert np.isfinite(plant.sensor_counts(0)).all()
    plant.inject(SensorNaN(0, 5))
    counts = plant.sensor_counts(0)
    assert math.isnan(counts[5])
    assert np.isfinite(counts[:5]).all()
    plant.clear_faults()
    assert np.isfinite(plant.sensor_counts(0)).all()


@pytest.mark.parametrize(
    ('probability', 'low', 'high'), [(0.0, 0, 0), (0.5, 70, 130), (1.0, 200, 200)]
)
def test_dropout_repeats_the_previous_value(probability, low, high):
    # Dropouts draw from their own stream: a twin without the fault gets the same noise.
    plant, twin = build(), build()
    plant.inject(SensorDropout(0, 3, probability))
    previous = None
    missed = 0
    for _ in range(200):
        counts, fresh = plant.sensor_counts(0), twin.sensor_counts(0)
        assert (counts[[0, 1, 2, 4, 5]] == fresh[[0, 1, 2, 4, 5]]).all()
        if counts[3] != fresh[3] or (previous is not None and probability == 1.0):
            assert counts[3] == (previous[3] if previous is not None else fresh[3])
            missed += 1
        previous = counts
    assert low <= missed + (probability == 1.0) <= high + 1
    assert np.isfinite(previous).all()


def test_leak_drains_and_the_regulator_keeps_refilling():
    plant = build()
    plant.set_setpoints(0, [0.0, 0.0, 20.0 * PSI, 0.0])
    plant.step(1.0)
    plant.inject(RegulatorLeak(0, 2, 50000.0))
    pressures = []
    for _ in range(3000):
        plant.step(0.001)
        pressures.append(plant.regulator(0, 2).pressure)
    assert min(pressures) < 20.0 * PSI - 0.8 * DEFAULT_HALF_BAND
    assert max(pressures) > 20.0 * PSI - 300.0
    # A leaking actuator vented to 0 stays at 0: there is nothing left to lose.
    plant.set_setpoints(0, [0.0] * 4)
    plant.step(5.0)
    assert plant.regulator(0, 2).pressure == 0.0


def test_stuck_regulator_keeps_its_valves():
    plant = build()
    plant.set_setpoints(0, [0.0, 0.0, 0.0, 22.0 * PSI])
    plant.step(0.05)
    assert plant.regulator(0, 3).valves == 0b01  # filling
    plant.inject(RegulatorStuck(0, 3))
    plant.set_setpoints(0, [0.0] * 4)
    plant.step(2.0)
    # The fill valve stays open: the actuator goes to the supply pressure.
    assert plant.regulator(0, 3).pressure > 29.0 * PSI
    plant.clear_faults()
    plant.step(3.0)
    assert plant.regulator(0, 3).pressure < 100.0


def test_stuck_closed_regulator_holds_its_pressure():
    plant = build()
    plant.set_setpoints(0, [15.0 * PSI, 0.0, 0.0, 0.0])
    plant.step(1.0)
    held = plant.regulator(0, 0).pressure
    plant.inject(RegulatorStuck(0, 0))
    plant.vent_all()
    plant.step(2.0)
    assert plant.regulator(0, 0).pressure == held


def test_silent_device_keeps_its_physics():
    plant = build()
    assert plant.responsive
    plant.set_setpoints(0, [0.0, 0.0, 0.0, 22.0 * PSI])
    plant.inject(DeviceSilent())
    assert not plant.responsive
    plant.step(1.0)
    assert plant.time == 1.0
    assert plant.true_curvature(0)[0] > 1.0
    assert plant.faults() == [DeviceSilent()]
    plant.clear_faults()
    assert plant.responsive
    assert plant.faults() == []


def test_faults_are_listed_and_replaced():
    plant = build()
    plant.inject(SensorDead(0, 1))
    plant.inject(SensorNaN(0, 1))  # replaces the dead sensor
    plant.inject(RegulatorLeak(0, 0, 10.0))
    plant.inject(RegulatorStuck(0, 0))
    assert plant.faults() == [SensorNaN(0, 1), RegulatorLeak(0, 0, 10.0), RegulatorStuck(0, 0)]


def test_bad_faults():
    plant = build()
    with pytest.raises(ValueError, match=r'sensor must be an integer in \[0, 5\]'):
        SensorDead(0, 6)
    with pytest.raises(ValueError, match=r'actuator must be an integer in \[0, 3\]'):
        RegulatorStuck(0, 4)
    with pytest.raises(ValueError, match=r'probability must lie in \[0, 1\]'):
        SensorDropout(0, 0, 1.5)
    with pytest.raises(ValueError, match='rate must be finite and >= 0 Pa/s'):
        RegulatorLeak(0, 0, -1.0)
    with pytest.raises(ValueError, match=r'segment must be an integer in \[0, 0\]'):
        plant.inject(SensorDead(1, 0))
    with pytest.raises(TypeError, match='not a skin_sim fault'):
        plant.inject('stuck')  # type: ignore[arg-type]
