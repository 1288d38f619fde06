"""Gravity on stacks: the base of a hanging stack looks stiffer, of an upright one softer."""

from __future__ import annotations

import numpy as np
import pytest

from skin_model.units import PSI
from skin_sim.testing import plant as build
from skin_sim.testing import segment as truth
from skin_sim.testing import settle


def apparent_stiffness(segments, orientation: str, psi: float = 22.0) -> float:
    """2019 Eq 2 on the base segment with actuator 4 at ``psi``: r F / kappa, from the truth."""
    plant = build(segments, base_orientation=orientation)
    settle(plant, 0, [0.0, 0.0, 0.0, psi * PSI])
    kappa = float(np.hypot(*plant.true_curvature(0)))
    return plant.true_geometry(0)[0] * float(plant.true_forces(0)[3]) / kappa


@pytest.mark.parametrize('psi', [15.0, 22.0])
def test_hanging_stack_stiffens_the_base_upright_softens_it(psi):
    base, top = truth('smooth_sil_935'), truth('dragon_skin_10_slow')
    alone = apparent_stiffness([base], 'hanging', psi)
    stacked = apparent_stiffness([base, top], 'hanging', psi)
    upright = apparent_stiffness([base, top], 'upright', psi)
    upright_alone = apparent_stiffness([base], 'upright', psi)
    # 2019 §V-C found the base of a two-segment stack stiffer (140 vs 100 kN mm^2): only a
    # restoring gravity moment, a hanging stack, does that.
    assert stacked > alone * 1.05
    assert upright < upright_alone < alone
    assert upright < 0.105 < alone


@pytest.mark.parametrize('orientation', ['hanging', 'upright'])
def test_apparent_stiffness_is_what_a_settled_bend_reads(orientation):
    base, top = truth('smooth_sil_935'), truth('dragon_skin_10_slow')
    plant = build([base, top], base_orientation=orientation)
    # First order in the bend: the settled 15 psi bend of the base (about 0.3 rad) agrees to 2 %.
    settled = apparent_stiffness([base, top], orientation, psi=15.0)
    assert plant.apparent_bending_stiffness(0) == pytest.approx(settled, rel=0.02)
    assert (plant.apparent_bending_stiffness(0) > 0.105) == (orientation == 'hanging')
    assert plant.true_bending_stiffness(0) == pytest.approx(0.105)


def test_no_gravity_no_effect():
    base, top = truth('smooth_sil_935'), truth('dragon_skin_10_slow')
    plant = build([base, top], gravity=0.0)
    settle(plant, 0, [0.0, 0.0, 0.0, 22.0 * PSI])
    kappa = float(np.hypot(*plant.true_curvature(0)))
    assert 0.0175 * plant.true_forces(0)[3] / kappa == pytest.approx(0.105, rel=1e-6)
    assert plant.apparent_bending_stiffness(0) == pytest.approx(0.105, rel=1e-12)
    assert plant.true_curvature(1) == pytest.approx((0.0, 0.0), abs=1e-9)


def test_hanging_top_segment_swings_back_towards_the_vertical():
    plant = build([truth('smooth_sil_935'), truth('dragon_skin_10_slow')])
    settle(plant, 0, [0.0, 0.0, 0.0, 22.0 * PSI])
    base_kx, _ = plant.true_curvature(0)
    top_kx, top_ky = plant.true_curvature(1)
    assert base_kx > 1.0
    assert top_kx < 0.0 and top_ky == pytest.approx(0.0, abs=1e-12)


def test_a_stack_too_soft_to_stand_is_refused():
    soft = truth('dragon_skin_10_slow', bending_stiffness=0.002)
    with pytest.raises(ValueError, match=r"base_orientation 'upright': the stack buckles"):
        build([soft, soft, soft], base_orientation='upright')
    build([soft, soft, soft], base_orientation='hanging')  # a hanging one only gets stiffer
