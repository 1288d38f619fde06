"""Plain tests of skin_model.segment_model: a geometry's problems, and the control model."""

from __future__ import annotations

from dataclasses import replace
import math

import pytest

from skin_model.defaults import default_segment
from skin_model.segment_model import Geometry, Model, Stiffness, StiffnessSource

GEOMETRY = Geometry(0.0175, 0.1, (0.1, 0.1, 0.1, 0.1), 0.4)


def test_a_sane_geometry_has_no_problem():
    assert GEOMETRY.problem() == ''


@pytest.mark.parametrize(('change', 'problem'), [
    ({'radius': 0.0}, 'radius must be a finite number > 0 m, got 0.0'),
    ({'radius': math.nan}, 'radius must be a finite number > 0 m, got nan'),
    ({'length': -1.0}, 'length must be a finite number > 0 m, got -1.0'),
    ({'length': math.inf}, 'length must be a finite number > 0 m, got inf'),
    ({'curvature_offset': math.nan}, 'curvature_offset must be finite (1/m), got nan'),
    ({'rest_lengths': (0.1, math.inf, 0.1, 0.1)},
     'rest_lengths must be finite (m), got [0.1, inf, 0.1, 0.1]'),
])
def test_a_geometry_names_its_problem_field_and_unit(change, problem):
    assert replace(GEOMETRY, **change).problem() == problem


def test_a_model_gives_the_control_model_with_its_own_or_a_fixed_stiffness():
    surfaces = default_segment().skin.actuators
    model = Model(GEOMETRY, Stiffness(0.065, 0.004, 12, StiffnessSource.LEARNED))
    control = model.control_model(surfaces)
    assert (control.radius, control.length, control.bending_stiffness) == (0.0175, 0.1, 0.065)
    assert control.surfaces == surfaces
    assert model.control_model(surfaces, 0.06).bending_stiffness == 0.06
    with pytest.raises(ValueError, match='bending_stiffness must be > 0'):
        model.control_model(surfaces, 0.0)


def test_a_configured_stiffness_is_the_default():
    assert Stiffness(0.06) == Stiffness(0.06, 0.0, 0, StiffnessSource.CONFIGURED)
