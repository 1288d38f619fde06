"""The sim section of an experiment file: defaults, overrides and errors naming the field."""

from __future__ import annotations

import textwrap

import pytest

from skin_model.config import ConfigError, ExperimentConfig, load_experiment
from skin_sim import Plant, sim_config

EXPERIMENT = """\
robot: skin
segments:
  - name: seg0
    skin: paper_2019
    material: smooth_sil_935
  - name: seg1
    skin: paper_2019
    material: dragon_skin_10_slow
"""


def write(tmp_path, sim: str, name: str = 'experiment.yaml'):
    path = tmp_path / name
    path.write_text(EXPERIMENT + textwrap.dedent(sim))
    return load_experiment(path)


def test_default_experiment_without_sim_section():
    config = sim_config(ExperimentConfig())
    (segment,) = config.segments
    assert segment.material.name == 'dragon_skin_10_slow'
    assert segment.skin.name == 'paper_2019'
    assert (segment.radius, segment.length, segment.bending_stiffness) == (0.0175, 0.1, 0.065)
    assert (config.seed, config.physics_rate, config.base_orientation) == (0, 1000.0, 'hanging')
    assert config.supply_pressure == 206843.0


def test_truth_follows_the_configured_materials_and_geometry(tmp_path):
    text = EXPERIMENT.replace(
        'material: smooth_sil_935', 'material: smooth_sil_935\n    radius: 0.02'
    )
    path = tmp_path / 'e.yaml'
    path.write_text(text)
    config = sim_config(load_experiment(path))
    assert [s.material.name for s in config.segments] == ['smooth_sil_935', 'dragon_skin_10_slow']
    assert config.segments[0].radius == 0.02
    assert config.segments[0].bending_stiffness == 0.105


def test_full_sim_section(tmp_path):
    (tmp_path / 'materials').mkdir()
    (tmp_path / 'materials' / 'stiff.yaml').write_text(
        'name: stiff\ndensity: 1100\nbending_stiffness: 0.2\nradius: 0.02\nlength: 0.12\n'
    )
    experiment = write(
        tmp_path,
        """\
        sim:
          seed: 7
          physics_rate: 2000.0
          base_orientation: upright
          supply_pressure: 200000.0
          gravity: 0.0
          regulator: {fill_time: 0.1, vent_time: 0.05}
          segments:
            - true_material: materials/stiff.yaml
              tip_mass: 0.01
            - skin: paper_2019
              radius: 0.018
              bending_stiffness: 0.07
        """,
    )
    config = sim_config(experiment)
    base, top = config.segments
    assert (base.material.name, base.radius, base.length, base.bending_stiffness) == (
        'stiff', 0.02, 0.12, 0.2)
    assert base.tip_mass == 0.01
    assert top.material.name == 'dragon_skin_10_slow'  # the configured material
    assert (top.radius, top.length, top.bending_stiffness) == (0.018, 0.1, 0.07)
    assert (config.seed, config.physics_rate, config.base_orientation) == (7, 2000.0, 'upright')
    assert (config.gravity, config.fill_time, config.vent_time) == (0.0, 0.1, 0.05)
    plant = Plant.from_experiment(experiment)
    assert plant.physics_rate == 2000.0
    assert plant.true_geometry(0) == (0.02, 0.12)


@pytest.mark.parametrize(
    ('sim', 'message'),
    [
        ('sim: {segments: [{bending_stiffness: -0.1}, {}]}',
         r'sim\.segments\[0\]\.bending_stiffness: expected > 0 N m\^2, got -0\.1'),
        ('sim: {segments: [{true_material: unobtainium}, {}]}',
         r'sim\.segments\[0\]\.true_material: unknown material preset .unobtainium.'),
        ('sim: {segments: [{}, {skin: nothing}]}',
         r'sim\.segments\[1\]\.skin: unknown skin preset'),
        ('sim: {segments: [{true_material: gone.yaml}, {}]}',
         r'sim\.segments\[0\]\.true_material: no such material file'),
        ('sim: {segments: [{}]}', r'sim\.segments: expected 2 entries'),
        ('sim: {segments: [{}, {radius: 0.0}]}', r'sim\.segments\[1\]\.radius: expected > 0 m'),
        ('sim: {base_orientation: sideways}', r'sim\.base_orientation: expected one of'),
        ('sim: {supply_pressure: -5.0}', r'sim\.supply_pressure: expected > 0 Pa'),
        ('sim: {physics_rate: 10.0}', r'sim\.physics_rate: expected >= 100 Hz'),
        ('sim: {seed: -1}', r'sim\.seed: expected an integer'),
        ('sim: {sead: 1}', r'sim\.sead: unknown field'),
        ('sim: {segments: [{colour: red}, {}]}', r'sim\.segments\[0\]\.colour: unknown field'),
        ('sim: {regulator: {fill_time: 0}}', r'sim\.regulator\.fill_time: expected > 0 s'),
        # A missing field names the form it expects, and its unit.
        ('sim: {faults: [{kind: sensor_dead}]}', r'sim\.faults\[0\]\.sensor: missing, expected an '
         r'integer in \[0, 5\] \(index in sensors/raw\)'),
        ('sim: {faults: [{at: 1.0}]}', r'sim\.faults\[0\]\.kind: missing, expected a fault kind '
         r'\(sensor_dead, .*device_silent\)'),
        ('sim: {faults: [{kind: regulator_leak, actuator: 1}]}',
         r'sim\.faults\[0\]\.rate: missing, expected a number in Pa/s'),
    ],
)
def test_bad_sim_sections_name_the_field(tmp_path, sim, message):
    experiment = write(tmp_path, sim + '\n')
    with pytest.raises(ConfigError, match=r'experiment\.yaml: ' + message):
        sim_config(experiment)


def test_malformed_material_file_names_that_file(tmp_path):
    (tmp_path / 'bad.yaml').write_text('name: bad\n  density: : 3\n')
    experiment = write(tmp_path, 'sim: {segments: [{true_material: bad.yaml}, {}]}\n')
    with pytest.raises(ConfigError, match=r'bad\.yaml: malformed YAML'):
        sim_config(experiment)


def test_configured_material_without_a_true_preset(tmp_path):
    (tmp_path / 'clay.yaml').write_text('name: clay\ndensity: 1800\n')
    path = tmp_path / 'e.yaml'
    path.write_text(EXPERIMENT.replace('material: smooth_sil_935', 'material: clay.yaml'))
    with pytest.raises(ConfigError, match=r'segments\[0\]\.material: the simulator has no true'):
        sim_config(load_experiment(path))


def test_seed_argument_overrides_the_file(tmp_path):
    experiment = write(tmp_path, 'sim: {seed: 3}\n')
    a = Plant.from_experiment(experiment).sensor_counts(0)
    b = Plant.from_experiment(experiment, seed=3).sensor_counts(0)
    c = Plant.from_experiment(experiment, seed=4).sensor_counts(0)
    assert (a == b).all()
    assert not (a == c).all()


def test_the_true_material_has_a_key_of_its_own(tmp_path):
    # segments[i].material is the configured material (skin_model: E, density, bore); the sim's
    # true one is a skin_sim preset of another format (K_b, geometry, damping, creep), so it has
    # its own key, and the old shared key is refused saying so.
    experiment = write(tmp_path, 'sim: {segments: [{true_material: polyethylene_foam}, {}]}\n')
    assert sim_config(experiment).segments[0].material.name == 'polyethylene_foam'
    old = write(tmp_path, 'sim: {segments: [{material: polyethylene_foam}, {}]}\n', 'old.yaml')
    with pytest.raises(ConfigError, match=r'old\.yaml: sim\.segments\[0\]\.material: renamed '
                                          r'true_material') as error:
        sim_config(old)
    assert 'segments[0].material is the configured material' in str(error.value)
