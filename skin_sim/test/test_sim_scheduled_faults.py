"""sim.faults in an experiment file: each fault strikes at its simulated time, not before."""

from __future__ import annotations

import math

import pytest

from skin_model.config import ConfigError, parse_experiment
from skin_sim import Plant, SensorDead, SensorNaN
from skin_sim.sim_section import sim_config

SEGMENT = {'name': 'seg0', 'skin': 'paper_2019', 'material': 'dragon_skin_10_slow'}


def experiment(faults):
    return parse_experiment({'segments': [SEGMENT], 'sim': {'faults': faults}}, 'test.yaml',
                            None)


def test_a_scheduled_fault_strikes_at_its_time():
    plant = Plant.from_experiment(experiment(
        [{'kind': 'sensor_dead', 'at': 0.5, 'segment': 0, 'sensor': 1},
         {'kind': 'sensor_nan', 'sensor': 4}]))
    # at defaults to 0: the NaN fault is there from the start, the dead one not yet.
    assert plant.faults() == [SensorNaN(0, 4)]
    assert math.isnan(plant.sensor_counts(0)[4])
    plant.step(0.49)
    assert plant.sensor_counts(0)[1] != 0.0
    plant.step(0.02)
    assert SensorDead(0, 1) in plant.faults()
    assert plant.sensor_counts(0)[1] == 0.0


@pytest.mark.parametrize('entry, match', [
    ({'kind': 'sensor_gone', 'sensor': 1}, r'sim.faults\[0\].kind: unknown fault kind'),
    ({'kind': 'sensor_dead', 'sensor': 6}, r'sim.faults\[0\].sensor'),
    ({'kind': 'sensor_dead', 'sensor': 1, 'segment': 1}, r'sim.faults\[0\].segment'),
    ({'kind': 'sensor_dead', 'sensor': 1, 'at': -1.0}, r'sim.faults\[0\].at: expected >= 0 s'),
    ({'kind': 'regulator_leak', 'actuator': 0}, r'sim.faults\[0\].rate: missing'),
    ({'kind': 'sensor_dead', 'sensor': 1, 'when': 2.0}, r'sim.faults\[0\].when: unknown field'),
])
def test_bad_fault_entries_name_the_field(entry, match):
    with pytest.raises(ConfigError, match=match):
        sim_config(experiment([entry]))
