"""The true material and skin presets: contents, provenance and validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skin_model import defaults
from skin_model.config import ConfigError
from skin_model.geometry import horizontal_length
from skin_model.stiffness import second_moment_hollow
from skin_sim import (
    load_material_preset,
    load_skin_preset,
    material_preset_names,
    skin_preset_names,
)
from skin_sim.presets import parse_material_preset, SKIN_DIR


def test_packaged_presets():
    assert material_preset_names() == [
        'dragon_skin_10_slow',
        'polyethylene_foam',
        'smooth_sil_935',
    ]
    assert skin_preset_names() == ['paper_2019']


@pytest.mark.parametrize(
    ('name', 'stiffness'),
    [('dragon_skin_10_slow', 0.065), ('smooth_sil_935', 0.105), ('polyethylene_foam', 0.090)],
)
def test_material_presets_use_the_papers_values(name, stiffness):
    material = load_material_preset(name)
    assert material.bending_stiffness == stiffness
    assert (material.radius, material.length) == (0.0175, 0.100)
    # Densities and bores come from skin_model, not from a copy.
    assert material.density == defaults.MATERIALS[name].density
    assert material.inner_radius == defaults.MATERIALS[name].inner_radius


def test_foam_stiffness_is_foam_plus_the_skins_share():
    # The documented derivation: E ~ 0.5 MPa on the 35.0 / 18 mm tube, plus the mean skin share
    # of the two 2019 segments (learned K_b minus the bare elastomer's E I).
    skin_share = np.mean(
        [
            0.065 - 265e3 * math.pi * 0.0175**4 / 4,
            0.105 - 536e3 * math.pi * 0.0175**4 / 4,
        ]
    )
    foam = 0.5e6 * second_moment_hollow(0.0175, 0.009)
    assert load_material_preset('polyethylene_foam').bending_stiffness == pytest.approx(
        foam + skin_share, rel=0.01
    )


def test_true_skin_deviates_slightly_from_the_nominal_one():
    true = load_skin_preset('paper_2019').spec
    nominal = defaults.paper_skin()
    slopes = [t.a0 / n.a0 - 1.0 for t, n in zip(true.sensors, nominal.sensors, strict=True)]
    assert max(abs(s) for s in slopes) <= 0.02
    assert min(abs(s) for s in slopes) > 0.0  # every sensor is unique
    for index, (t, n) in enumerate(zip(true.sensors, nominal.sensors, strict=True)):
        installed = (
            defaults.LENGTH
            if index < 4
            else horizontal_length(defaults.RADIUS, nominal.tab_length, nominal.stretch)
        )
        # Pivoted about the installed length: the nominal fit still reads it at rest.
        assert t.counts(installed) == pytest.approx(n.counts(installed), abs=1e-6)
    for t, n in zip(true.actuators, nominal.actuators, strict=True):
        ratios = [
            t.force(p, length) / n.force(p, length)
            for p in (69e3, 103e3, 138e3, 172e3)
            for length in (0.09, 0.1, 0.11)
        ]
        assert max(abs(r - 1.0) for r in ratios) <= 0.03
        assert abs(ratios[0] - 1.0) > 0.01


def test_skin_simulator_fields():
    skin = load_skin_preset('paper_2019')
    # The true skin's slack is the nominal default skin's: the estimator's derived offset,
    # 0.7 mm / (100 mm * 17.5 mm) = 0.4 1/m, is the dead band the simulated sensors have.
    assert skin.spec.slack == defaults.paper_skin().slack == 0.0007
    assert skin.noise_std > 0.0
    assert skin.spec.i2c is not None


def test_unknown_preset_names_the_field():
    with pytest.raises(ConfigError, match=r'material: unknown material preset .unobtainium.'):
        load_material_preset('unobtainium')
    with pytest.raises(ConfigError, match=r'skin: unknown skin preset'):
        load_skin_preset('no_such_skin')


def test_missing_preset_file(tmp_path):
    with pytest.raises(ConfigError, match='no such material file'):
        load_material_preset(tmp_path / 'absent.yaml')


def test_malformed_yaml_names_the_file(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('name: x\nbending_stiffness: [0.1\n')
    with pytest.raises(ConfigError, match=r'broken\.yaml: malformed YAML at line'):
        load_material_preset(path)


def test_negative_stiffness_names_field_and_unit(tmp_path):
    path = tmp_path / 'soft.yaml'
    path.write_text('name: soft\ndensity: 900\nbending_stiffness: -0.01\nradius: 0.02\n'
                    'length: 0.1\n')
    with pytest.raises(ConfigError, match=r'soft\.yaml: bending_stiffness: expected > 0 N m\^2'):
        load_material_preset(path)


def test_new_material_needs_its_density(tmp_path):
    with pytest.raises(ConfigError, match='density: missing'):
        parse_material_preset(
            {'name': 'cork', 'bending_stiffness': 0.2, 'radius': 0.02, 'length': 0.1}, 'cork.yaml'
        )


def test_bore_wider_than_the_segment(tmp_path):
    with pytest.raises(ConfigError, match='inner_radius'):
        parse_material_preset(
            {
                'name': 'tube',
                'density': 100.0,
                'bending_stiffness': 0.2,
                'radius': 0.02,
                'length': 0.1,
                'inner_radius': 0.03,
            },
            'tube.yaml',
        )


def test_unknown_field_in_a_skin_file(tmp_path):
    text = (SKIN_DIR / 'paper_2019.yaml').read_text().replace('noise_std:', 'noise_sd:')
    path = tmp_path / 'typo.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=r'typo\.yaml: sim\.noise_sd: unknown field'):
        load_skin_preset(path)


def test_a_new_skin_is_a_new_file(tmp_path):
    text = (SKIN_DIR / 'paper_2019.yaml').read_text().replace('name: paper_2019', 'name: mine')
    path = tmp_path / 'mine.yaml'
    path.write_text(text.replace('noise_std: 3.0', 'noise_std: 7.5'))
    skin = load_skin_preset('mine.yaml', base=tmp_path)
    assert (skin.name, skin.noise_std) == ('mine', 7.5)


def test_the_slack_of_the_old_sim_section_is_refused_with_where_it_went(tmp_path):
    # The slack is the skin's own field now (the estimator derives the offset from it).
    text = (SKIN_DIR / 'paper_2019.yaml').read_text().replace(
        'sim:\n', 'sim:\n  sensor_slack: 0.0007\n')
    path = tmp_path / 'old.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=r'old\.yaml: sim\.sensor_slack: moved: .*`slack`.*m'):
        load_skin_preset(path)


def test_the_packaged_skin_file_can_be_named_as_the_configured_skin(tmp_path):
    # One skin file format: the stack reads a skin file's calibrations, actuators and slack and
    # passes over its `sim` mapping, which only the simulator reads.
    from skin_model.config import load_experiment

    path = tmp_path / 'exp.yaml'
    path.write_text('segments:\n  - name: seg0\n    material: dragon_skin_10_slow\n'
                    f'    skin: {SKIN_DIR / "paper_2019.yaml"}\n')
    configured = load_experiment(path).segments[0].skin
    assert configured == load_skin_preset('paper_2019').spec
    assert configured.name == 'paper_2019' and configured.slack == 0.0007
