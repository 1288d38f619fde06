"""
Stack dynamics in curvature coordinates: mass, stiffness, damping, creep and gravity matrices.

Each segment j is a constant-curvature section (2019 §II) whose generalised coordinates are its
curvatures (kappa_x, kappa_y). At first order in the bend the two bending planes decouple and share
the same matrices, so everything here is per plane: an N x N system for a stack of N segments,
base first. Generalised forces are virtual work per unit curvature (N m^2): an actuator of tension
F whose length l_a(kappa) is 2019 Eq 6 contributes Q = -F dl_a/dkappa, which is r l F with the sign
of 2019 Eq 7, so that at rest K_b l kappa = r l F is 2019 Eq 2 (times l).

Along a plane, the tangent angle at arc s is theta(s) = sum_j kappa_j psi_j(s) with psi_j the
length of segment j below s, and the lateral displacement u(s) = sum_j kappa_j phi_j(s), phi_j the
integral of psi_j. Hence, with mu the mass per length, mu_r the slices' rotary inertia per length
and w(s) the weight of everything beyond s:

    kinetic energy    T = 1/2 kappa'^T M kappa',  M = int mu phi phi^T + int mu_r psi psi^T
                                                      + sum tips m phi phi^T
    elastic energy    U = 1/2 kappa^T K kappa,    K = diag(K_b,j l_j)
    gravity           U = +-1/2 kappa^T G kappa,  G = int w psi psi^T

Gravity enters through the potential's second-order expansion about the straight stack: along +z
of the base frame (``hanging``) the stack is a pendulum and G restores, making every segment, the
base most of all, look stiffer; against it (``upright``) G is subtracted. The small-angle form
overstates the pendulum moment by 1 - sin(theta)/theta, 4 % at a 0.5 rad bend, of a term that is
about a tenth of the stiffness. Damping is Kelvin-Voigt, C = diag(damping_time K_b l), and an
optional standard-linear-solid branch (stiffness creep_ratio K, dashpot time creep_time) makes a
held bend creep: instantaneous stiffness (1 + creep_ratio) K, long-term K.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from skin_model.validation import FloatArray, non_negative, positive

#: Gauss-Legendre points per segment: the integrands are polynomials of degree <= 5 per segment.
_QUADRATURE_POINTS = 6


@dataclass(frozen=True)
class SegmentBody:
    """The mechanical truth of one segment, skin included."""

    length: float  # m
    bending_stiffness: float  # N m^2
    linear_density: float  # kg/m
    rotary_density: float  # kg m, slices' moment of inertia about a diameter, per length
    tip_mass: float = 0.0  # kg, a point mass at the segment's tip
    damping_time: float = 0.0  # s
    creep_ratio: float = 0.0
    creep_time: float = 1.0  # s

    def __post_init__(self) -> None:
        positive('length', self.length, 'm')
        positive('bending_stiffness', self.bending_stiffness, 'N m^2')
        non_negative('linear_density', self.linear_density, 'kg/m')
        non_negative('rotary_density', self.rotary_density, 'kg m')
        non_negative('tip_mass', self.tip_mass, 'kg')
        non_negative('damping_time', self.damping_time, 's')
        non_negative('creep_ratio', self.creep_ratio, '(N m^2 per N m^2)')
        positive('creep_time', self.creep_time, 's')


@dataclass(frozen=True)
class StackMatrices:
    """Per-plane matrices of a stack (N x N), in curvature coordinates."""

    mass: FloatArray  # kg m^4
    stiffness: FloatArray  # N m^3, diag(K_b l)
    damping: FloatArray  # N m^3 s
    creep: FloatArray  # N m^3, creep branch stiffness
    creep_rate: FloatArray  # 1/s, diag(1 / creep_time)
    gravity: FloatArray  # N m^3, signed: + restores (hanging), - destabilises (upright)

    @property
    def static_stiffness(self) -> FloatArray:
        """K + G: what holds a relaxed stack against a static load."""
        result: FloatArray = self.stiffness + self.gravity
        return result


def _shape_functions(
    lengths: Sequence[float], s: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Evaluate psi (slope) and phi (lateral displacement) per unit curvature at arcs s."""
    starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    lengths_arr = np.asarray(lengths, dtype=np.float64)
    local = s[:, None] - starts[None, :]
    inside = np.clip(local, 0.0, lengths_arr[None, :])
    psi = inside
    beyond = np.maximum(local - lengths_arr[None, :], 0.0)
    phi = 0.5 * inside**2 + lengths_arr[None, :] * beyond
    return psi, phi


def stack_matrices(
    bodies: Sequence[SegmentBody], gravity: float, hanging: bool
) -> StackMatrices:
    """Build the per-plane matrices of a stack, base first (see the module docstring)."""
    if not bodies:
        raise ValueError('a stack needs at least one segment')
    gravity = non_negative('gravity', gravity, 'm/s^2')
    lengths = [b.length for b in bodies]
    count = len(bodies)
    nodes, weights = np.polynomial.legendre.leggauss(_QUADRATURE_POINTS)
    mass = np.zeros((count, count))
    weight_stiffness = np.zeros((count, count))
    start = 0.0
    for j, body in enumerate(bodies):
        s = start + 0.5 * body.length * (nodes + 1.0)
        w = 0.5 * body.length * weights
        psi, phi = _shape_functions(lengths, s)
        mass += body.linear_density * (phi.T * w) @ phi
        mass += body.rotary_density * (psi.T * w) @ psi
        # Mass beyond each point: the rest of this segment, every distal segment and the tips.
        distal = body.linear_density * (start + body.length - s)
        distal += sum(b.linear_density * b.length for b in bodies[j + 1 :])
        distal += sum(b.tip_mass for b in bodies[j:])
        weight_stiffness += gravity * ((psi.T * (w * distal)) @ psi)
        start += body.length
    tip = 0.0
    for body in bodies:
        tip += body.length
        _, phi_tip = _shape_functions(lengths, np.array([tip]))
        mass += body.tip_mass * phi_tip.T @ phi_tip
    k = np.array([b.bending_stiffness * b.length for b in bodies])
    return StackMatrices(
        mass=mass,
        stiffness=np.diag(k),
        damping=np.diag(np.array([b.damping_time for b in bodies]) * k),
        creep=np.diag(np.array([b.creep_ratio for b in bodies]) * k),
        creep_rate=np.diag([1.0 / b.creep_time for b in bodies]),
        gravity=weight_stiffness if hanging else -weight_stiffness,
    )


def state_space(matrices: StackMatrices) -> tuple[FloatArray, FloatArray]:
    """
    Continuous A (3N x 3N) and B (3N x N) of the state [kappa, kappa', creep] per plane.

    M kappa'' = -(K + K_c + G) kappa - C kappa' + K_c z + Q, z' = (kappa - z) / creep_time, where
    z is the creep dashpot's curvature and Q the actuators' generalised force.
    """
    count = matrices.mass.shape[0]
    eye = np.eye(count)
    zero = np.zeros((count, count))
    inverse = np.linalg.inv(matrices.mass)
    total = matrices.stiffness + matrices.creep + matrices.gravity
    a = np.block(
        [
            [zero, eye, zero],
            [-inverse @ total, -inverse @ matrices.damping, inverse @ matrices.creep],
            [matrices.creep_rate, zero, -matrices.creep_rate],
        ]
    )
    b = np.vstack([zero, inverse, zero])
    return a, b


def discretise(a: FloatArray, b: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretisation: x+ = Ad x + Bd u with u held over ``dt``."""
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a
    block[:n, n:] = b
    exponential = expm(block * dt)
    return exponential[:n, :n], exponential[:n, n:]
