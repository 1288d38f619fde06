"""The plant's public API: construction, time, commands, determinism, robustness."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from skin_model.config import ExperimentConfig
from skin_model.kinematics import stack_transforms
from skin_model.units import PSI
from skin_sim import Plant, SensorDropout
from skin_sim.testing import plant as build
from skin_sim.testing import segment as truth
from skin_sim.testing import settle

SUPPLY = 206843.0


def test_default_plant_from_the_default_experiment():
    plant = Plant.from_experiment(ExperimentConfig())
    assert plant.segment_count == 1
    assert plant.physics_rate == 1000.0
    assert plant.time == 0.0
    assert plant.true_geometry(0) == (0.0175, 0.1)
    assert plant.true_bending_stiffness(0) == 0.065
    assert plant.true_curvature(0) == (0.0, 0.0)
    assert plant.measured_pressures(0).shape == (4,)
    assert plant.responsive


def test_time_advances_in_whole_steps_and_carries_the_rest():
    plant = build()
    for _ in range(5):
        plant.step(0.0004)
    assert plant.steps == 2 and plant.time == 0.002
    plant.step(0.0008)  # 0.8 of a step owed
    assert plant.steps == 2
    plant.step(0.0008)  # 1.6 owed: one step, 0.6 carried
    assert plant.steps == 3
    for _ in range(1000):
        plant.step(0.01)
    assert plant.steps == 10003
    assert plant.time == pytest.approx(10.003)


@pytest.mark.parametrize('duration', [-0.1, math.nan, math.inf, 'soon', None])
def test_bad_durations(duration):
    with pytest.raises(ValueError, match='duration must be a finite number >= 0 s'):
        build().step(duration)


@pytest.mark.parametrize(
    ('pressures', 'message'),
    [
        ([0.0, 0.0, 0.0], 'pressures must have 4 values in Pa, got 3'),
        ([0.0, math.nan, 0.0, 0.0], r'pressures\[1\] must be finite'),
        ([0.0, 0.0, -1.0, 0.0], r'pressures\[2\] must be >= 0 Pa'),
        ([0.0, 0.0, 0.0, 31.0 * PSI], r'pressures\[3\] .* is above the supply pressure'),
        (['a', 0.0, 0.0, 0.0], 'pressures must be 4 numbers in Pa'),
    ],
)
def test_bad_set_points_name_the_field(pressures, message):
    plant = build()
    with pytest.raises(ValueError, match=message):
        plant.set_setpoints(0, pressures)
    assert [plant.regulator(0, i).setpoint for i in range(4)] == [0.0] * 4  # nothing applied


def test_bad_indices():
    plant = build()
    with pytest.raises(ValueError, match=r'segment must be an integer in \[0, 0\]'):
        plant.sensor_counts(1)
    with pytest.raises(ValueError, match=r'actuator must be an integer in \[0, 3\]'):
        plant.regulator(0, 4)


@pytest.mark.parametrize(
    ('actuator', 'sign'), [(0, (0, -1)), (1, (-1, 0)), (2, (0, 1)), (3, (1, 0))]
)
def test_each_actuator_bends_its_way(actuator, sign):
    # 2019 Eq 7: actuator 4 gives +kappa_x, 2 -kappa_x, 3 +kappa_y, 1 -kappa_y.
    plant = build()
    command = [0.0] * 4
    command[actuator] = 20.0 * PSI
    settle(plant, 0, command, 2.0)
    kappa = plant.true_curvature(0)
    assert np.sign(np.round(kappa, 9)).tolist() == list(sign)
    # The pulling actuator is the one that shortened.
    assert plant.true_actuator_lengths(0).argmin() == actuator


def test_inline_force_is_the_force_surface():
    plant = build()
    surfaces = plant.config.segments[0].skin.spec.actuators
    for slot, l0, ax, ay, b0, b1, b2, b3, b4 in plant._actuators[0]:
        for p in (0.0, 1e3, 69e3, 150e3, 206e3):
            for kx, ky in ((0.0, 0.0), (4.0, -3.0), (-6.0, 2.0)):
                length = l0 + ax * kx + ay * ky
                f = b0 + b1 * p + (b2 + b3 * p + b4 * length) * length
                inline = f if p > 0.0 and f > 0.0 else 0.0
                assert inline == pytest.approx(surfaces[slot].force(p, length), abs=1e-9)


def test_tip_poses_follow_the_kinematics():
    plant = build([truth('smooth_sil_935'), truth('dragon_skin_10_slow')])
    poses = plant.tip_poses()
    assert poses[1][:3, 3] == pytest.approx([0.0, 0.0, 0.2])
    settle(plant, 0, [0.0, 0.0, 18.0 * PSI, 0.0], 5.0)
    poses = plant.tip_poses()
    expected = stack_transforms([plant.true_curvature(0), plant.true_curvature(1)], [0.1, 0.1])
    for got, want in zip(poses, expected, strict=True):
        assert got == pytest.approx(want)
    assert poses[1][0, 3] > 0.005  # bent towards +x (kappa_y > 0)


def run_session(seed: int) -> list[np.ndarray]:
    plant = build([truth('smooth_sil_935'), truth('dragon_skin_10_slow')], seed=seed)
    plant.inject(SensorDropout(1, 2, 0.3))
    out = []
    for k, pressures in enumerate([(0, 0, 0, 20), (0, 15, 0, 0), (10, 0, 0, 15)]):
        plant.set_setpoints(k % 2, [p * PSI for p in pressures])
        for _ in range(30):
            plant.step(0.02)
            out.extend([plant.sensor_counts(0), plant.sensor_counts(1)])
            out.append(plant.measured_pressures(k % 2))
            out.append(np.array(plant.true_curvature(0) + plant.true_curvature(1)))
    return out


def test_same_seed_same_outputs():
    a, b, c = run_session(11), run_session(11), run_session(12)
    assert all((x == y).all() for x, y in zip(a, b, strict=True))
    assert not all((x == y).all() for x, y in zip(a, c, strict=True))


@settings(max_examples=25, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.lists(st.floats(0.0, SUPPLY), min_size=4, max_size=4),
            st.integers(0, 1),
            st.floats(0.0, 1.5),
        ),
        min_size=1,
        max_size=6,
    ),
    st.sampled_from(['hanging', 'upright']),
)
def test_random_valid_set_points_never_give_nan(commands, orientation):
    plant = build(
        [truth('polyethylene_foam'), truth('dragon_skin_10_slow')], base_orientation=orientation
    )
    for pressures, segment, duration in commands:
        plant.set_setpoints(segment, pressures)
        plant.step(duration)
        for j in range(2):
            assert np.isfinite(plant.sensor_counts(j)).all()
            assert np.isfinite(plant.measured_pressures(j)).all()
            assert np.isfinite(plant.true_forces(j)).all()
            assert all(math.isfinite(k) for k in plant.true_curvature(j))
            assert abs(plant.true_curvature(j)[0]) < 30.0
        assert all(np.isfinite(p).all() for p in plant.tip_poses())
        assert (plant.true_pressures(segment) <= SUPPLY).all()
