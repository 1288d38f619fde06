"""The mechanics matrices against closed forms and an independent gravity potential."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skin_model.kinematics import segment_transform
from skin_sim.mechanics import discretise, SegmentBody, stack_matrices, state_space


def body(length=0.1, stiffness=0.065, mu=1.4, mu_r=2.6e-5, tip=0.0):
    return SegmentBody(
        length=length,
        bending_stiffness=stiffness,
        linear_density=mu,
        rotary_density=mu_r,
        tip_mass=tip,
        damping_time=0.1,
        creep_ratio=0.04,
        creep_time=2.0,
    )


def test_single_segment_closed_forms():
    b = body(tip=0.02)
    m = stack_matrices([b], 9.81, hanging=True)
    length, mu, mu_r = b.length, b.linear_density, b.rotary_density
    # u(s) = kappa s^2 / 2: int mu (s^2/2)^2 = mu l^5 / 20; slopes int mu_r s^2 = mu_r l^3 / 3.
    expected_mass = mu * length**5 / 20 + mu_r * length**3 / 3 + 0.02 * (length**2 / 2) ** 2
    assert m.mass[0, 0] == pytest.approx(expected_mass, rel=1e-12)
    # Weight beyond s is mu (l - s) + tip: G = g int (mu (l - s) + tip) s^2 ds.
    expected_gravity = 9.81 * (mu * length**4 / 12 + 0.02 * length**3 / 3)
    assert m.gravity[0, 0] == pytest.approx(expected_gravity, rel=1e-12)
    assert m.stiffness[0, 0] == pytest.approx(0.065 * 0.1)
    upright = stack_matrices([b], 9.81, hanging=False)
    assert upright.gravity[0, 0] == pytest.approx(-expected_gravity)


def exact_potential(kappas, bodies, g):
    """U of a hanging planar stack (gravity along +z), positions from segment_transform."""
    nodes, weights = np.polynomial.legendre.leggauss(16)
    pose = np.eye(4)
    energy = 0.0
    for kappa, b in zip(kappas, bodies, strict=True):
        for s, w in zip(0.5 * b.length * (nodes + 1), 0.5 * b.length * weights, strict=True):
            z = (pose @ segment_transform(0.0, kappa, s))[2, 3]
            energy -= g * b.linear_density * w * z
        pose = pose @ segment_transform(0.0, kappa, b.length)
        energy -= g * b.tip_mass * pose[2, 3]
    return energy


def test_gravity_matrix_is_the_hessian_of_the_exact_potential():
    bodies = [body(mu=1.6, tip=0.01), body(length=0.12, mu=1.2, tip=0.03)]
    m = stack_matrices(bodies, 9.81, hanging=True)
    h = 1e-3
    hessian = np.zeros((2, 2))
    for i in range(2):
        for j in range(2):

            def u(di, dj, i=i, j=j):
                k = [0.0, 0.0]
                k[i] += di
                k[j] += dj
                return exact_potential(k, bodies, 9.81)

            hessian[i, j] = (u(h, h) - u(h, -h) - u(-h, h) + u(-h, -h)) / (4 * h * h)
    assert m.gravity == pytest.approx(hessian, rel=1e-4)


def test_mass_matrix_from_kinetic_energy_of_the_exact_kinematics():
    bodies = [body(mu=1.6, mu_r=0.0, tip=0.01), body(length=0.12, mu=1.2, mu_r=0.0, tip=0.03)]
    m = stack_matrices(bodies, 0.0, hanging=True)
    nodes, weights = np.polynomial.legendre.leggauss(16)

    def lateral(kappas):
        out = []
        pose = np.eye(4)
        for kappa, b in zip(kappas, bodies, strict=True):
            for s in 0.5 * b.length * (nodes + 1):
                out.append((pose @ segment_transform(0.0, kappa, s))[0, 3])
            pose = pose @ segment_transform(0.0, kappa, b.length)
            out.append(pose[0, 3])
        return np.array(out)

    h = 1e-6
    jac = np.column_stack(
        [(lateral([h, 0.0]) - lateral([-h, 0.0])) / (2 * h),
         (lateral([0.0, h]) - lateral([0.0, -h])) / (2 * h)]
    )
    w = []
    for b in bodies:
        w.extend(b.linear_density * 0.5 * b.length * weights)
        w.append(b.tip_mass)
    expected = jac.T @ (np.array(w)[:, None] * jac)
    assert m.mass == pytest.approx(expected, rel=1e-6)


def test_discrete_fixed_point_is_the_static_solution():
    bodies = [body(), body(stiffness=0.105)]
    m = stack_matrices(bodies, 9.81, hanging=True)
    a, b = state_space(m)
    ad, bd = discretise(a, b, 1e-3)
    u = np.array([0.01, -0.004])
    x = np.linalg.solve(np.eye(6) - ad, bd @ u)
    kappa = np.linalg.solve(m.static_stiffness, u)
    assert x[:2] == pytest.approx(kappa, rel=1e-9)
    assert x[2:4] == pytest.approx([0.0, 0.0], abs=1e-9)
    assert x[4:] == pytest.approx(kappa, rel=1e-9)  # the creep branch has relaxed
    assert max(abs(np.linalg.eigvals(ad))) < 1.0
    assert math.isclose(np.linalg.det(ad), np.exp(np.trace(a) * 1e-3), rel_tol=1e-9)


def test_bad_bodies():
    with pytest.raises(ValueError, match='bending_stiffness must be > 0'):
        body(stiffness=-1.0)
    with pytest.raises(ValueError, match='at least one segment'):
        stack_matrices([], 9.81, hanging=True)
