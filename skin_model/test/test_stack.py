import math

import numpy as np
import pytest

from skin_model import defaults
from skin_model.control import ControlModel, reachable_set
from skin_model.stack import Bounds, solve_tip, tip_position

L = 0.100
SURFACES = defaults.paper_skin().actuators


def webster_jones(kx, ky, length):
    """An independent composition (Webster and Jones 2010): Rz(phi) Ry-arc Rz(-phi)."""
    kappa = math.hypot(kx, ky)
    # Bending about n = (nx, ny, 0): the tip goes towards n x z = (ny, -nx, 0) at angle phi.
    phi = math.atan2(-kx, ky)
    theta = kappa * length

    def rz(a):
        return np.array([[math.cos(a), -math.sin(a), 0, 0], [math.sin(a), math.cos(a), 0, 0],
                         [0, 0, 1, 0], [0, 0, 0, 1]])

    arc = np.eye(4)
    if kappa > 0:
        arc[:3, :3] = [[math.cos(theta), 0, math.sin(theta)], [0, 1, 0],
                       [-math.sin(theta), 0, math.cos(theta)]]
        arc[:3, 3] = [(1 - math.cos(theta)) / kappa, 0, math.sin(theta) / kappa]
    else:
        arc[2, 3] = length
    return rz(phi) @ arc @ rz(-phi)


def test_forward_kinematics_matches_an_independent_composition():
    rng = np.random.default_rng(1)
    for _ in range(200):
        count = rng.integers(1, 6)
        curvatures = rng.uniform(-4.0, 4.0, size=(count, 2))
        lengths = rng.uniform(0.05, 0.15, size=count)
        pose = np.eye(4)
        for (kx, ky), length in zip(curvatures, lengths, strict=True):
            pose = pose @ webster_jones(kx, ky, length)
        tip = tip_position(curvatures, list(lengths))
        assert np.max(np.abs(tip - pose[:3, 3])) < 1e-9


def test_a_bend_towards_plus_x_curvature_moves_the_tip_along_minus_y():
    # Actuator 4 (+kappa_x) pulls at -y (2019 Fig 1c): the tip goes there.
    tip = tip_position([(2.0, 0.0)], [L])
    assert tip[1] < 0.0 and abs(tip[0]) < 1e-15 and tip[2] < L


def stack_bounds(stiffnesses=(0.118, 0.069)):
    bounds = []
    for stiffness in stiffnesses:
        r = reachable_set(ControlModel(0.0175, L, stiffness, SURFACES), defaults.MAX_PRESSURE)
        bounds.append(Bounds(-r.x_negative, r.x_positive, -r.y_negative, r.y_positive))
    return bounds


def test_two_hundred_reachable_targets_are_reached_within_a_tenth_of_a_millimetre():
    rng = np.random.default_rng(7)
    bounds = stack_bounds()
    worst = 0.0
    for _ in range(200):
        truth = [(rng.uniform(b.x_low, b.x_high), rng.uniform(b.y_low, b.y_high))
                 for b in bounds]
        target = tip_position(truth, [L, L])
        current = [(rng.uniform(b.x_low, b.x_high), rng.uniform(b.y_low, b.y_high))
                   for b in bounds]
        solution = solve_tip(target, [L, L], bounds, current)
        reached = tip_position(solution.curvatures, [L, L])
        worst = max(worst, float(np.linalg.norm(reached - target)))
        assert solution.reachable
        for (kx, ky), b in zip(solution.curvatures, bounds, strict=True):
            assert b.x_low <= kx <= b.x_high and b.y_low <= ky <= b.y_high
    assert worst < 1e-4, worst


def test_where_many_fit_the_one_nearest_the_current_state_is_taken():
    bounds = stack_bounds()
    target = tip_position([(1.0, 0.0), (0.5, 0.0)], [L, L])
    near_a = solve_tip(target, [L, L], bounds, current=[(1.0, 0.0), (0.5, 0.0)])
    assert np.ravel(near_a.curvatures) == pytest.approx([1.0, 0.0, 0.5, 0.0], abs=1e-3)
    # Another fit of the same tip exists (base bends more, top less): started near it, kept.
    other = [(1.3, 0.0), (-0.1, 0.0)]
    target_other = tip_position(other, [L, L])
    near_b = solve_tip(target_other, [L, L], bounds, current=[(1.25, 0.0), (0.0, 0.0)])
    assert np.ravel(near_b.curvatures) == pytest.approx(np.ravel(other), abs=0.05)


def test_an_unreachable_target_gives_the_nearest_reachable_point():
    bounds = stack_bounds()
    solution = solve_tip((0.5, 0.0, 0.0), [L, L], bounds)
    assert not solution.reachable and solution.distance > 0.3
    # Nearest: every segment bent as far as it goes towards the target (+x: +kappa_y).
    for (_, ky), b in zip(solution.curvatures, bounds, strict=True):
        assert ky == pytest.approx(b.y_high, abs=1e-3)


def test_bad_input_names_the_argument():
    bounds = stack_bounds()
    with pytest.raises(ValueError, match=r'target\[0\] must be finite \(in m\)'):
        solve_tip((math.nan, 0.0, 0.2), [L, L], bounds)
    with pytest.raises(ValueError, match='bounds must have one entry per segment'):
        solve_tip((0.0, 0.0, 0.2), [L, L], bounds[:1])
    with pytest.raises(ValueError, match=r'lengths\[1\] must be > 0 m'):
        solve_tip((0.0, 0.0, 0.2), [L, 0.0], bounds)
    with pytest.raises(ValueError, match='bounds must contain the straight segment'):
        Bounds(0.1, 1.0, -1.0, 1.0)
