"""Open-loop dynamics: settling time, creep, and the exactness of the fast paths."""

from __future__ import annotations

import numpy as np
import pytest

from skin_model.units import PSI
from skin_sim.testing import plant as build
from skin_sim.testing import segment as truth


def step_response(plant, command, duration=3.0):
    plant.set_setpoints(0, command)
    trace = []
    for _ in range(int(round(duration * 1000))):
        plant.step(0.001)
        trace.append(np.hypot(*plant.true_curvature(0)))
    plant.step(60.0)
    return np.array(trace), float(np.hypot(*plant.true_curvature(0)))


def settling_time(trace, final, band=0.05):
    outside = np.flatnonzero(np.abs(trace - final) > band * final)
    return (outside[-1] + 1) / 1000.0 if outside.size else 0.0


@pytest.mark.parametrize('material', ['dragon_skin_10_slow', 'smooth_sil_935'])
def test_open_loop_step_settles_in_0_3_to_0_5_s(material):
    # 0 -> 22 psi on one actuator, regulator fill included (2019 Table II feedforward: 0.4 s).
    trace, final = step_response(build([truth(material)]), [0.0, 0.0, 0.0, 22.0 * PSI])
    assert 0.3 <= settling_time(trace, final) <= 0.5
    # Overdamped: it never overshoots its final bend.
    assert trace.max() < final


def test_creep_a_held_bend_keeps_growing_by_a_few_percent():
    trace, final = step_response(build(), [0.0, 0.0, 0.0, 22.0 * PSI])
    after_settling = trace[600]
    assert after_settling < trace[-1] < final
    assert 0.01 < final / after_settling - 1.0 < 0.05


def test_fast_path_is_exact_within_tolerance():
    """A plant that skips converged stretches tracks one that steps every one of them."""
    fast, slow = build(), build()
    slow._step_tolerance = -1.0  # never converged: every step is computed
    sequence = [(0, 0, 0, 22), (0, 15, 0, 0), (0, 0, 0, 0), (20, 0, 0, 10)]
    slept = False
    for pressures in sequence:
        for plant in (fast, slow):
            plant.set_setpoints(0, [p * PSI for p in pressures])
        for _ in range(120):
            fast.step(0.5)
            slow.step(0.5)
            slept |= fast.quiescent
            assert fast.true_curvature(0) == pytest.approx(slow.true_curvature(0), abs=1e-6)
            assert (fast.true_pressures(0) == slow.true_pressures(0)).all()
    assert slept
    assert fast.time == slow.time == 240.0


def test_the_single_segment_kernel_equals_the_stack_kernel():
    single, stack = build(), build()
    stack._generic = True
    for pressures in [(0, 0, 0, 22), (0, 15, 15, 0), (10, 0, 0, 15), (0, 0, 0, 0)]:
        for plant in (single, stack):
            plant.set_setpoints(0, [p * PSI for p in pressures])
        for _ in range(40):
            single.step(0.01)
            stack.step(0.01)
            assert single.true_curvature(0) == pytest.approx(stack.true_curvature(0), abs=1e-12)
    assert single.steps == stack.steps == 1600


def test_a_wake_after_rest_continues_from_the_rest_state():
    plant = build()
    plant.set_setpoints(0, [0.0, 0.0, 0.0, 22.0 * PSI])
    plant.step(120.0)
    assert plant.quiescent
    rest = plant.true_curvature(0)
    plant.step(10.0)
    assert plant.true_curvature(0) == rest
    plant.set_setpoints(0, [0.0, 0.0, 0.0, 22.0 * PSI])  # same set point: nothing to do
    assert plant.quiescent
    plant.set_setpoints(0, [0.0, 0.0, 0.0, 10.0 * PSI])
    assert not plant.quiescent
    plant.step(0.5)
    assert plant.true_curvature(0)[0] < rest[0]


def test_stack_dynamics_two_segments_settle():
    plant = build([truth('smooth_sil_935'), truth('dragon_skin_10_slow')])
    plant.set_setpoints(1, [0.0, 15.0 * PSI, 0.0, 0.0])
    plant.step(1.0)
    moving = plant.true_curvature(1)
    plant.step(120.0)
    assert plant.quiescent
    assert plant.true_curvature(1)[0] == pytest.approx(moving[0], rel=0.05)
    assert plant.true_curvature(1)[0] < -0.5
