"""The sim backend and PlantClock: what they report of the plant besides its readings."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from skin_driver.backend import Condition, DeviceError, DeviceLimits
from skin_driver.i2c_backend import I2cBackend, SENSOR_SPAN
from skin_driver.sim_backend import PlantClock, SimBackend
from skin_model.config import ExperimentConfig
from skin_model.units import PSI
from skin_sim.faults import DeviceSilent, SensorNaN
from skin_sim.i2c_devices import SimulatedI2cBus
from skin_sim.plant import Plant
from skin_sim.sim_section import sim_config

VENTED = (0.0, 0.0, 0.0, 0.0)


def plant(supply_pressure: float | None = None) -> Plant:
    config = sim_config(ExperimentConfig())
    if supply_pressure is not None:
        config = replace(config, supply_pressure=supply_pressure)
    return Plant(config, seed=3)


def test_applied_is_what_the_plant_was_given():
    backend = SimBackend(plant())
    backend.open()
    command = (np.float64(12345.678), 0.0, 15.0 * PSI, 7)
    reading = backend.cycle([command], 0.01)
    (segment,) = reading.segments
    assert segment.applied == (12345.678, 0.0, 15.0 * PSI, 7.0)
    assert all(type(v) is float for v in segment.applied)
    assert segment.applied == tuple(backend.plant.regulator(0, a).setpoint for a in range(4))
    assert backend.cycle([VENTED], 0.01).segments[0].applied == VENTED


@pytest.mark.parametrize('supply', [None, 150e3])
def test_limits_are_the_supply_pressure_and_no_watchdog(supply):
    backend = SimBackend(plant(supply))
    expected = DeviceLimits(max_pressure=backend.plant.config.supply_pressure)
    assert backend.limits() == expected and expected.watchdog_timeout is None
    assert backend.limits().max_pressure == (supply or 206843.0)
    backend.open()
    assert backend.limits() == expected
    # The plant refuses what its supply cannot deliver: the limit is the truth about it.
    with pytest.raises(ValueError, match='supply'):
        backend.cycle([(0.0, 0.0, 0.0, backend.limits().max_pressure + 1.0)], 0.01)
    backend.cycle([(0.0, 0.0, 0.0, backend.limits().max_pressure)], 0.01)


def test_a_nan_count_is_a_sensor_fault():
    backend = SimBackend(plant())
    backend.open()
    assert backend.cycle([VENTED], 0.01).conditions == frozenset()
    backend.plant.inject(SensorNaN(0, 2))
    assert backend.cycle([VENTED], 0.01).conditions == {Condition.SENSOR_FAULT}
    backend.plant.clear_faults()
    assert backend.cycle([VENTED], 0.01).conditions == frozenset()


def test_set_points_for_the_wrong_number_of_segments_are_refused():
    backend = SimBackend(plant())
    with pytest.raises(ValueError, match='1 segments'):
        backend.cycle([VENTED, VENTED], 0.01)
    with pytest.raises(ValueError, match='1 segments'):
        backend.cycle([], 0.01)


def test_a_silent_plant_raises_and_sets_nothing():
    backend = SimBackend(plant())
    backend.open()
    backend.plant.inject(DeviceSilent())
    with pytest.raises(DeviceError):
        backend.cycle([(50e3, 0.0, 0.0, 0.0)], 0.01)
    assert backend.plant.regulator(0, 0).setpoint == 0.0


@pytest.mark.parametrize(('supply', 'expected'), [(None, SENSOR_SPAN), (150e3, 150e3)])
def test_plant_clock_limits_are_the_stricter_of_the_backend_and_the_supply(supply, expected):
    rig = plant(supply)
    experiment = ExperimentConfig()
    backend = I2cBackend(
        experiment, lambda: SimulatedI2cBus.for_experiment(rig, experiment), 100e3
    )
    clock = PlantClock(backend, rig)
    # The default supply is 30 psi rounded up to whole Pa: the sensor span is the stricter.
    assert clock.limits() == DeviceLimits(max_pressure=expected, watchdog_timeout=None)
