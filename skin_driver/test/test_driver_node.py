"""Tier 2: the driver node in this process, on a fresh rclpy context, with the sim backend."""

import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from skin_driver.driver import Driver
from skin_testing.graph import next_domain_id


@pytest.fixture
def driver():
    context = Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    node = Driver(context=context)
    try:
        yield node
    finally:
        node.shutdown()
        node.destroy_node()
        context.try_shutdown()


def test_max_pressure_may_only_be_lowered(driver):
    result = driver.set_parameters([Parameter('max_pressure', value=300e3)])[0]
    assert not result.successful and 'max_pressure' in result.reason and 'Pa' in result.reason
    assert driver.gate.max_pressure == pytest.approx(172368.925)
    assert driver.set_parameters([Parameter('max_pressure', value=100e3)])[0].successful
    assert driver.gate.max_pressure == 100e3
    assert driver.gate.check([0.0, 0.0, 0.0, 120e3]) is not None


def test_ranges_and_read_only_parameters_are_enforced(driver):
    assert not driver.set_parameters([Parameter('rate', value=5000.0)])[0].successful
    assert not driver.set_parameters([Parameter('backend', value='serial')])[0].successful
    assert not driver.set_parameters([Parameter('config', value='/tmp/x.yaml')])[0].successful
    result = driver.set_parameters([Parameter('command_timeout', value=0.25)])[0]
    assert result.successful and driver.gate.command_timeout == 0.25


def test_unknown_backend_is_refused_by_name():
    context = Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    try:
        expected = "parameter backend: expected one of sim, serial, i2c, got 'can'"
        with pytest.raises(ValueError, match=expected):
            Driver(context=context, parameter_overrides=[Parameter('backend', value='can')])
    finally:
        context.try_shutdown()


def test_shutdown_vents_the_plant(driver):
    plant = driver.backend.plant
    driver.gate.submit(0, [0.0, 0.0, 0.0, 100e3], now=time.monotonic())
    plant.set_setpoints(0, [0.0, 0.0, 0.0, 100e3])
    driver.shutdown()
    assert all(plant.regulator(0, i).setpoint == 0.0 for i in range(4))


def test_the_experiments_sim_seed_is_used_unless_the_seed_parameter_is_given(tmp_path):
    import numpy as np

    from skin_driver.driver import make_backend
    from skin_model.config import load_experiment
    from skin_ros.declarations.driver_parameters import DriverParameters
    from skin_sim.plant import Plant

    path = tmp_path / 'seeded.yaml'
    path.write_text('segments:\n  - name: seg0\n    skin: paper_2019\n'
                    '    material: dragon_skin_10_slow\nsim:\n  seed: 7\n')
    experiment = load_experiment(path)

    def readings(plant):
        return np.array([plant.sensor_counts(0) for _ in range(20)])

    from_file = readings(Plant.from_experiment(experiment))
    assert not np.array_equal(from_file, readings(Plant.from_experiment(experiment, seed=0)))
    # The parameter's default (-1) means the experiment's sim.seed ...
    default = DriverParameters(config=str(path))
    assert default.seed == -1
    assert np.array_equal(readings(make_backend(default, experiment).plant), from_file)
    # ... and a seed given explicitly overrides it.
    given = DriverParameters(config=str(path), seed=3)
    assert np.array_equal(readings(make_backend(given, experiment).plant),
                          readings(Plant.from_experiment(experiment, seed=3)))


def test_the_seed_parameter_says_what_its_default_means(driver):
    assert driver.get_parameter('seed').value == -1
    description = driver.describe_parameter('seed').description
    assert "-1 = the experiment's sim.seed" in description
