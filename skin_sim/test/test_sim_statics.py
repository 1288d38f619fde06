"""Static equilibrium against an independent solve of the model equations (issue 3 acceptance)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from skin_model import defaults
from skin_model.kinematics import line_lengths, segment_transform, SENSOR_DIRECTIONS
from skin_model.units import PSI
from skin_sim import SegmentTruth
from skin_sim.testing import plant as build
from skin_sim.testing import segment as truth
from skin_sim.testing import settle

PRESETS = ('dragon_skin_10_slow', 'smooth_sil_935', 'polyethylene_foam')
# Gauss-Legendre nodes for the exact gravity potential along the segment.
NODES, WEIGHTS = np.polynomial.legendre.leggauss(24)


def linear_density(segment: SegmentTruth) -> float:
    area = math.pi * (segment.radius**2 - segment.material.inner_radius**2)
    return segment.material.density * area + segment.skin.mass / segment.length


def gravity_potential(kappa_x: float, kappa_y: float, segment: SegmentTruth, g: float) -> float:
    """U of one hanging segment, from the exact constant-curvature positions (gravity along +z)."""
    arcs = 0.5 * segment.length * (NODES + 1.0)
    heights = [segment_transform(kappa_x, kappa_y, s)[2, 3] for s in arcs]
    return -g * linear_density(segment) * 0.5 * segment.length * float(np.dot(WEIGHTS, heights))


def independent_curvature(
    segment: SegmentTruth, actuator: int, pressure: float, gravity: float
) -> tuple[float, float]:
    """
    Solve K_b kappa = r F(p, l_a(kappa)) + gravity for a single pulling actuator, from scratch.

    The bend lies along the actuator's moment direction (-y_i, x_i) (2019 Eq 7); the gravity
    moment is minus the derivative of the exact potential per unit length, by central differences.
    """
    x, y = SENSOR_DIRECTIONS[actuator]
    direction = (-y, x)
    r, length = segment.radius, segment.length
    surface = segment.skin.spec.actuators[actuator]

    def residual(s: float) -> float:
        kx, ky = s * direction[0], s * direction[1]
        l_a = line_lengths(kx, ky, length, r)[actuator]
        h = 1e-4
        moment = 0.0
        if gravity > 0.0:
            dx, dy = direction
            up = gravity_potential((s + h) * dx, (s + h) * dy, segment, gravity)
            down = gravity_potential((s - h) * dx, (s - h) * dy, segment, gravity)
            moment = -(up - down) / (2 * h) / length
        return r * surface.force(pressure, l_a) + moment - segment.bending_stiffness * s

    s = brentq(residual, 1e-6, 30.0, xtol=1e-12)
    return s * direction[0], s * direction[1]


@pytest.mark.parametrize('material', PRESETS)
@pytest.mark.parametrize('psi', [10.0, 15.0, 20.0, 25.0])
@pytest.mark.parametrize('gravity', [0.0, 9.81])
def test_equilibrium_matches_an_independent_solve(material, psi, gravity):
    segment = truth(material)
    plant = build([segment], gravity=gravity)
    for actuator in (3, 0):  # a +kappa_x and a -kappa_y actuator
        command = [0.0] * 4
        command[actuator] = psi * PSI
        settle(plant, 0, command)
        pressure = float(plant.true_pressures(0)[actuator])
        # The regulator stops within one 10-bit code (253 Pa) plus one step of fill (< 700 Pa).
        assert pressure == pytest.approx(psi * PSI, abs=1000.0)
        expected = independent_curvature(segment, actuator, pressure, gravity)
        got = plant.true_curvature(0)
        assert np.hypot(*got) == pytest.approx(np.hypot(*expected), rel=0.01)
        assert got == pytest.approx(expected, rel=0.01, abs=1e-9)
        plant.set_setpoints(0, [0.0] * 4)
        plant.step(30.0)


def test_stiffness_from_equilibrium_is_the_true_one():
    # Without gravity, 2019 Eq 2 applied to the true force at the true curvature gives K_b back.
    plant = build([truth('smooth_sil_935')], gravity=0.0)
    settle(plant, 0, [0.0, 0.0, 18.5 * PSI, 0.0])
    force = plant.true_forces(0)[2]
    kappa = np.hypot(*plant.true_curvature(0))
    assert plant.true_geometry(0)[0] * force / kappa == pytest.approx(0.105, rel=1e-6)


# 2019 Table I (psi); the paper's Fig 4(b) shows these states at a few 1/m on Dragon Skin.
TABLE_I = defaults.TABLE_I_STATES_PSI  # 2019 Table I, psi


@pytest.mark.parametrize('state', TABLE_I)
def test_table_i_states_bend_a_few_per_metre(state):
    plant = build()
    settle(plant, 0, [p * PSI for p in state])
    kappa_x, kappa_y = plant.true_curvature(0)
    p1, p2, p3, p4 = state
    # Each pulling actuator bends the segment its own way (2019 Eq 7): 1 -ky, 2 -kx, 3 +ky, 4 +kx.
    assert np.sign(round(kappa_y, 6)) == np.sign(p3 - p1)
    assert np.sign(round(kappa_x, 6)) == np.sign(p4 - p2)
    assert 0.5 <= math.hypot(kappa_x, kappa_y) <= 6.0
