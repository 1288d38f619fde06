import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skin_model.kinematics import segment_transform, SENSOR_DIRECTIONS, stack_transforms
from skin_model.shape import (
    arc_frames,
    backbone,
    quaternion,
    stack_shape,
    surface_line,
)

L = 0.100  # m
R = 0.0175  # m
BENDS = [(0.0, 0.0), (2.0, 0.0), (0.0, -3.0), (1.5, -2.5), (-4.0, 4.0), (1e-12, 0.0),
         (30.0, 10.0)]


@pytest.mark.parametrize('kx, ky', BENDS)
def test_arc_frames_are_segment_transform_at_each_arc_length(kx, ky):
    frames = arc_frames(kx, ky, L, 11)
    assert frames.shape == (11, 4, 4)
    np.testing.assert_allclose(frames[0], np.eye(4), atol=1e-15)
    for k, s in enumerate(np.linspace(0.0, L, 11)[1:], start=1):
        np.testing.assert_allclose(frames[k], segment_transform(kx, ky, s), atol=1e-14)


@pytest.mark.parametrize('kx, ky', BENDS)
def test_backbone_is_the_frames_origins_and_ends_at_the_tip(kx, ky):
    points = backbone(kx, ky, L, 9)
    assert points.shape == (9, 3)
    np.testing.assert_allclose(points[-1], segment_transform(kx, ky, L)[:3, 3], atol=1e-15)
    # Constant curvature: every point is on the arc, so consecutive chords are equal.
    chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
    np.testing.assert_allclose(chords, chords[0], rtol=1e-9)
    kappa = math.hypot(kx, ky)
    expected = L / 8 if kappa * L < 1e-9 else 2.0 / kappa * math.sin(kappa * L / 16)
    assert chords[0] == pytest.approx(expected, rel=1e-9)


def test_surface_lines_stay_at_the_radius_in_each_cross_section():
    frames = arc_frames(3.0, -1.0, L, 7)
    for direction in SENSOR_DIRECTIONS:
        line = surface_line(frames, direction, R)
        offsets = line - frames[:, :3, 3]
        np.testing.assert_allclose(np.linalg.norm(offsets, axis=1), R, rtol=1e-12)
        # In the cross-section: perpendicular to the tangent (each frame's z).
        np.testing.assert_allclose(np.einsum('ni,ni->n', offsets, frames[:, :3, 2]), 0.0,
                                   atol=1e-15)


def test_surface_line_lengths_are_2019_eq6():
    # The actuator line at +y (2019 numbering: actuator 2) lengthens by kappa_x r l (Eq 6).
    kx, ky = 4.0, 0.0
    line = surface_line(arc_frames(kx, ky, L, 400), SENSOR_DIRECTIONS[1], R)
    length = np.sum(np.linalg.norm(np.diff(line, axis=0), axis=1))
    assert length == pytest.approx(L * (1.0 + kx * R), rel=1e-5)


def test_stack_shape_chains_the_forward_kinematics():
    curvatures = [(2.0, -1.0), (-3.0, 0.5), (0.0, 4.0)]
    lengths = [0.1, 0.08, 0.12]
    shapes = stack_shape(curvatures, lengths, 6)
    tips = stack_transforms(curvatures, lengths)
    base = np.eye(4)
    for shape, tip, (kx, ky), length in zip(shapes, tips, curvatures, lengths, strict=True):
        np.testing.assert_array_equal(shape.tip, tip)  # the same numbers the controllers use
        np.testing.assert_allclose(shape.base, base, atol=1e-15)
        np.testing.assert_allclose(shape.backbone[1:-1], (base @ np.c_[
            backbone(kx, ky, length, 6), np.ones(6)].T).T[1:-1, :3], atol=1e-15)
        base = tip


@pytest.mark.parametrize('bad, match', [
    ({'kappa_x': math.nan}, 'kappa_x.*1/m'),
    ({'length': 0.0}, 'length must be > 0 m'),
    ({'samples': 1}, 'samples must be >= 2'),
    ({'samples': 2.5}, 'samples must be an integer'),
])
def test_bad_arguments_are_refused_naming_them(bad, match):
    args = {'kappa_x': 1.0, 'kappa_y': 0.0, 'length': L, 'samples': 5} | bad
    with pytest.raises(ValueError, match=match):
        arc_frames(**args)


def test_stack_shape_names_the_bad_segment():
    with pytest.raises(ValueError, match='segment 1: length'):
        stack_shape([(0.0, 0.0), (1.0, 1.0)], [0.1, -0.1], 4)
    with pytest.raises(ValueError, match='one entry per segment'):
        stack_shape([(0.0, 0.0)], [0.1, 0.1], 4)


@pytest.mark.parametrize('seed', range(6))
def test_quaternion_matches_scipy(seed):
    rotation = Rotation.random(random_state=seed)
    x, y, z, w = quaternion(rotation.as_matrix())
    expected = rotation.as_quat()
    expected = expected if expected[3] >= 0 else -expected
    np.testing.assert_allclose((x, y, z, w), expected, atol=1e-12)


@pytest.mark.parametrize('angle', [0.0, 1e-9, 0.5, math.pi - 1e-9, math.pi])
@pytest.mark.parametrize('axis', [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0)])
def test_quaternion_at_the_angles_that_lose_precision(angle, axis):
    unit = np.array(axis, dtype=float) / np.linalg.norm(axis)
    matrix = Rotation.from_rotvec(unit * angle).as_matrix()
    q = np.array(quaternion(matrix))
    assert np.linalg.norm(q) == pytest.approx(1.0)
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), matrix, atol=1e-12)


def test_quaternion_of_a_segment_tip():
    tip = segment_transform(0.0, 5.0, L)  # bend about y by theta = 0.5 rad
    x, y, z, w = quaternion(tip[:3, :3])
    assert (x, z) == pytest.approx((0.0, 0.0), abs=1e-15)
    assert (y, w) == pytest.approx((math.sin(0.25), math.cos(0.25)))
