import math

import numpy as np
import pytest
from scipy.linalg import expm

from skin_model import kinematics
from skin_model.kinematics import (
    apply_curvature_offset,
    curvature_2018_eq1,
    curvature_2019_eq1,
    CurvatureUnobservableError,
    estimate_curvature,
    line_lengths,
    segment_transform,
    slack_curvature_offset,
    smallest_bend,
    stack_transforms,
    STRETCH_THRESHOLD,
    to_2018_numbering,
)

R = 0.0175  # m, 2019 §III
L = 0.100  # m
#: 2019 §V-A: each vertical sensor's own rest length.
PAPER_REST = (0.1004, 0.1033, 0.1017, 0.0984)


def hand_lengths(kappa_x, kappa_y, length, radius, rest=None, axial=0.0):
    # 2019 Eq 6 (and Eq 1 solved for the lengths), 2019 numbering: 1 and 3 measure kappa_y,
    # 2 and 4 kappa_x; sensor 2 lengthens for kappa_x > 0, sensor 1 for kappa_y > 0. ``axial``
    # adds the same strain to every line.
    strains = (kappa_y * radius, kappa_x * radius, -kappa_y * radius, -kappa_x * radius)
    rest = rest or (length,) * 4
    return tuple(r * (1.0 + axial + s) for r, s in zip(rest, strains, strict=True))


@pytest.mark.parametrize('kx, ky', [(0.0, 0.0), (2.0, 0.0), (0.0, -3.0), (1.5, -2.5), (-4, 4)])
def test_line_lengths_is_2019_eq6(kx, ky):
    assert line_lengths(kx, ky, L, R) == pytest.approx(hand_lengths(kx, ky, L, R), abs=1e-15)


CURVATURES = [
    (2.0, 0.0),
    (-2.0, 0.0),
    (0.0, 1.0),
    (0.0, -1.0),
    (3.0, -1.5),
    (-0.5, 4.0),
    (-5.0, -5.0),
    (0.25, 0.25),
    (0.0, 0.0),
]


@pytest.mark.parametrize('kx, ky', CURVATURES)
def test_round_trip_single_sensor(kx, ky):
    lengths = line_lengths(kx, ky, L, R)
    est = estimate_curvature(lengths, (L,) * 4, R)
    assert est.kappa_x == pytest.approx(kx, abs=1e-12)
    assert est.kappa_y == pytest.approx(ky, abs=1e-12)
    # One taut sensor per bent axis: the 2019 Eq 1 / 2018 Eq 2 form.
    expected_x = 'rest' if kx == 0 else ('sensor 2' if kx > 0 else 'sensor 4')
    expected_y = 'rest' if ky == 0 else ('sensor 1' if ky > 0 else 'sensor 3')
    assert (est.method_x, est.method_y) == (expected_x, expected_y)
    assert est.magnitude == pytest.approx(math.hypot(kx, ky), abs=1e-12)


@pytest.mark.parametrize('kx, ky', CURVATURES)
def test_round_trip_with_each_sensors_own_rest_length(kx, ky):
    lengths = hand_lengths(kx, ky, L, R, rest=PAPER_REST)
    est = estimate_curvature(lengths, PAPER_REST, R)
    assert (est.kappa_x, est.kappa_y) == pytest.approx((kx, ky), abs=1e-12)


@pytest.mark.parametrize('kx, ky', [(1.0, 0.0), (-1.0, 0.5), (0.0, 0.0), (0.4, -0.8)])
@pytest.mark.parametrize('axial', [0.025, 0.05])
def test_round_trip_pair(kx, ky, axial):
    # Axial strain on every line stretches both sides of each axis (here more than |kappa| r plus
    # the 0.3 % threshold): 2018 Eq 1 cancels it.
    lengths = hand_lengths(kx, ky, L, R, axial=axial)
    est = estimate_curvature(lengths, (L,) * 4, R)
    assert (est.method_x, est.method_y) == ('pair', 'pair')
    assert (est.kappa_x, est.kappa_y) == pytest.approx((kx, ky), abs=1e-12)
    # A single sensor would have read the axial strain as bending.
    assert (lengths[1] / L - 1.0) / R != pytest.approx(kx, abs=0.1)


@pytest.mark.parametrize('kx, ky', [(2.0, -1.5), (-3.0, 0.5), (1.0, 1.0), (-0.7, -2.2)])
def test_2019_eq1_and_2018_eqs_1_2_agree_after_renumbering(kx, ky):
    lengths_2019 = line_lengths(kx, ky, L, R)
    (x_a, x_b), (y_a, y_b) = curvature_2019_eq1(lengths_2019, L, R)
    assert (x_a, x_b, y_a, y_b) == pytest.approx((kx, kx, ky, ky), abs=1e-12)
    s1, s2, s3, s4 = to_2018_numbering(lengths_2019)
    # 2018 Eq 1.
    assert curvature_2018_eq1((s1, s2, s3, s4), L, R) == pytest.approx((kx, ky), abs=1e-12)
    # 2018 Eq 2 by hand, all four forms.
    assert (s4 - L) / (L * R) == pytest.approx(kx, abs=1e-12)
    assert (L - s2) / (L * R) == pytest.approx(kx, abs=1e-12)
    assert (s1 - L) / (L * R) == pytest.approx(ky, abs=1e-12)
    assert (L - s3) / (L * R) == pytest.approx(ky, abs=1e-12)
    # Without the renumbering the 2018 equations would read the x bend backwards.
    wrong_x, _ = curvature_2018_eq1(lengths_2019, L, R)
    assert wrong_x == pytest.approx(-kx, abs=1e-12)


def test_numbering_map():
    # 2018 sensor 4 is 2019 sensor 2 (lengthens for kappa_x > 0), 2018 sensor 2 is 2019 sensor 4.
    assert to_2018_numbering((1.0, 2.0, 3.0, 4.0)) == (1.0, 4.0, 3.0, 2.0)
    assert kinematics.MAP_2018_TO_2019 == {1: 1, 2: 4, 3: 3, 4: 2}


@pytest.mark.parametrize('slack', [0.05, 0.09, 0.0995, 0.1, 0.2 * L])
def test_compressed_sensor_is_never_used(slack):
    # kappa_x > 0 compresses sensor 4: whatever it reads must not change kappa_x.
    lengths = list(line_lengths(2.0, -1.0, L, R))
    reference = estimate_curvature(lengths, (L,) * 4, R)
    lengths[3] = slack
    lengths[0] = slack * 0.99  # sensor 1 is compressed by kappa_y < 0
    est = estimate_curvature(lengths, (L,) * 4, R)
    assert (est.kappa_x, est.kappa_y) == (reference.kappa_x, reference.kappa_y)
    assert (est.method_x, est.method_y) == ('sensor 2', 'sensor 3')
    # Marking the compressed sensors invalid (out of their linear range) changes nothing either.
    est = estimate_curvature(lengths, (L,) * 4, R, valid=(False, True, True, False))
    assert (est.kappa_x, est.kappa_y) == pytest.approx((2.0, -1.0), abs=1e-12)


def test_invalid_taut_sensor_is_not_used_when_its_partner_is_taut():
    lengths = hand_lengths(1.0, 0.0, L, R, axial=0.03)
    est = estimate_curvature(lengths, (L,) * 4, R, valid=(True, True, True, False))
    assert est.method_x == 'sensor 2'
    # Sensor 2 alone also carries the axial strain: what the one-sensor form reports.
    assert est.kappa_x == pytest.approx((1.0 * R + 0.03) / R, abs=1e-12)


@pytest.mark.parametrize(
    'kx, ky, valid, axis, sensor',
    [
        (2.0, 0.0, (True, False, True, True), 'x', 2),
        (-2.0, 0.0, (True, True, True, False), 'x', 4),
        (0.0, 1.5, (False, True, True, True), 'y', 1),
        (0.0, -1.5, (True, True, False, True), 'y', 3),
        (0.0, 0.0, (True, False, True, False), 'x', 2),
    ],
)
def test_invalid_needed_sensor_raises(kx, ky, valid, axis, sensor):
    lengths = line_lengths(kx, ky, L, R)
    with pytest.raises(CurvatureUnobservableError, match=rf'kappa_{axis}.*sensor {sensor}'):
        estimate_curvature(lengths, (L,) * 4, R, valid=valid)
    assert issubclass(CurvatureUnobservableError, ValueError)


def test_rest_within_threshold_reads_zero():
    lengths = line_lengths(0.05, -0.05, L, R)  # 0.0875 % strain, below the 0.15 % threshold
    est = estimate_curvature(lengths, (L,) * 4, R)
    assert (est.kappa_x, est.kappa_y, est.method_x, est.method_y) == (0.0, 0.0, 'rest', 'rest')
    est = estimate_curvature(lengths, (L,) * 4, R, threshold=0.0)
    assert (est.kappa_x, est.kappa_y) == pytest.approx((0.05, -0.05), abs=1e-12)


def test_estimate_rejects_malformed_input():
    good = line_lengths(1.0, 0.0, L, R)
    with pytest.raises(ValueError, match='lengths must have 4'):
        estimate_curvature(good[:3], (L,) * 4, R)
    with pytest.raises(ValueError, match='rest_lengths'):
        estimate_curvature(good, (L, L, 0.0, L), R)
    with pytest.raises(ValueError, match='sensor_radius'):
        estimate_curvature(good, (L,) * 4, -R)
    with pytest.raises(ValueError, match='valid must have 4'):
        estimate_curvature(good, (L,) * 4, R, valid=(True, True))
    with pytest.raises(ValueError, match='threshold'):
        estimate_curvature(good, (L,) * 4, R, threshold=-0.1)
    with pytest.raises(ValueError, match=r'lengths\[2\]'):
        estimate_curvature((L, L, math.nan, L), (L,) * 4, R)


def test_offset_magnitude_mode_is_2018_eq5():
    # |kappa| = 5 -> 5 + 1.5 along the same direction (0.6, 0.8).
    kx, ky = apply_curvature_offset(3.0, 4.0, 1.5, per_axis=False)
    assert math.hypot(kx, ky) == pytest.approx(6.5, abs=1e-12)
    assert (kx, ky) == pytest.approx((0.6 * 6.5, 0.8 * 6.5), abs=1e-12)
    assert apply_curvature_offset(-2.0, 0.0, 1.5, per_axis=False) == pytest.approx((-3.5, 0.0))
    assert apply_curvature_offset(0.0, 0.0, 1.5, per_axis=False) == (0.0, 0.0)


def test_offset_per_axis_mode():
    assert apply_curvature_offset(3.0, 4.0, 1.5) == pytest.approx((4.5, 5.5), abs=1e-12)
    assert apply_curvature_offset(-3.0, 4.0, 1.5) == pytest.approx((-4.5, 5.5), abs=1e-12)
    assert apply_curvature_offset(2.0, 0.0, 1.5) == pytest.approx((3.5, 0.0), abs=1e-12)
    assert apply_curvature_offset(0.0, -1.0, 1.5) == pytest.approx((0.0, -2.5), abs=1e-12)
    assert apply_curvature_offset(0.0, 0.0, 1.5) == (0.0, 0.0)
    with pytest.raises(ValueError, match='offset'):
        apply_curvature_offset(1.0, 1.0, math.nan)


def test_slack_offset_is_slack_over_l_r():
    # docs/design.md §5: offset = slack / (l r); 0.7 mm on the 100 mm x 17.5 mm segment is 0.4 1/m,
    # and it grows as the segment gets shorter and thinner.
    assert slack_curvature_offset(0.0007, 0.100, 0.0175) == pytest.approx(0.4, rel=1e-12)
    assert slack_curvature_offset(0.0007, 0.080, 0.015) == pytest.approx(0.0007 / 0.0012)
    assert slack_curvature_offset(0.0, 0.1, 0.0175) == 0.0
    # By construction: a single stretched sensor, read against its rest length through the slack,
    # under-reads the bend by exactly the offset (2019 Eq 1).
    kappa, length, radius, slack = 2.5, 0.09, 0.02, 0.0006
    line = length * (1.0 + kappa * radius)
    read = (line - slack) / length - 1.0
    assert kappa - read / radius == pytest.approx(
        slack_curvature_offset(slack, length, radius), rel=1e-9)
    for bad, match in (((-1e-4, 0.1, 0.0175), 'slack'), ((1e-4, 0.0, 0.0175), 'length'),
                       ((1e-4, 0.1, math.nan), 'sensor_radius')):
        with pytest.raises(ValueError, match=match):
            slack_curvature_offset(*bad)


def test_smallest_bend_is_offset_plus_threshold_over_r():
    # The default skin on the default segment: 0.4 + 0.0015 / 0.0175 = 0.486 1/m.
    assert smallest_bend(0.4, STRETCH_THRESHOLD, 0.0175) == pytest.approx(0.4857, abs=1e-4)
    # A bend just above it stretches its sensor past the threshold through the slack; just below,
    # neither.
    slack, length, radius = 0.0007, 0.1, 0.0175
    edge = smallest_bend(slack_curvature_offset(slack, length, radius), STRETCH_THRESHOLD, radius)
    for kappa, seen in ((edge * 1.01, True), (edge * 0.99, False)):
        lengths = [length, length + max(0.0, length * kappa * radius - slack), length, length]
        estimate = estimate_curvature(lengths, (length,) * 4, radius)
        assert (estimate.method_x == 'sensor 2') is seen


def twist_pose(kx, ky, length):
    # Independent reference: a constant body twist, angular rate (kx, ky, 0) and linear (0, 0, 1)
    # per unit arc length, integrated by the matrix exponential.
    twist = np.zeros((4, 4))
    twist[:3, :3] = [[0.0, 0.0, ky], [0.0, 0.0, -kx], [-ky, kx, 0.0]]
    twist[2, 3] = 1.0
    return expm(length * twist)


def test_straight_segment_tip():
    pose = segment_transform(0.0, 0.0, 0.1)
    np.testing.assert_allclose(pose, [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.1], [0, 0, 0, 1]])


def test_quarter_circle_about_x_goes_to_minus_y():
    kappa = math.pi / (2.0 * L)  # a quarter circle of radius 2 L / pi
    rho = 1.0 / kappa
    pose = segment_transform(kappa, 0.0, L)
    np.testing.assert_allclose(pose[:3, 3], [0.0, -rho, rho], atol=1e-12)
    # The tangent at the tip points along -y; the x axis is the bending axis and stays.
    np.testing.assert_allclose(pose[:3, 2], [0.0, -1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(pose[:3, 0], [1.0, 0.0, 0.0], atol=1e-12)


def test_quarter_circle_about_y_goes_to_plus_x():
    kappa = math.pi / (2.0 * L)
    rho = 1.0 / kappa
    pose = segment_transform(0.0, kappa, L)
    np.testing.assert_allclose(pose[:3, 3], [rho, 0.0, rho], atol=1e-12)
    np.testing.assert_allclose(pose[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize('kx, ky', [(2.0, 0.0), (0.0, 2.0), (-3.0, 1.0), (5.0, -7.0), (1e-7, 0)])
def test_segment_pose_matches_the_twist_exponential(kx, ky):
    pose = segment_transform(kx, ky, L)
    np.testing.assert_allclose(pose, twist_pose(kx, ky, L), atol=1e-12)
    rotation = pose[:3, :3]
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize('kx, ky', [(4.0, 0.0), (0.0, -4.0), (3.0, 2.0), (-6.0, -1.0)])
def test_sensor_lines_of_the_bent_pose_have_eq6_lengths(kx, ky):
    # Follow the line at radius R in the cross-section along the bent segment and measure it: the
    # frame of segment_transform and the numbering of line_lengths must agree.
    directions = kinematics.SENSOR_DIRECTIONS
    s = np.linspace(0.0, L, 2001)
    for index, (dx, dy) in enumerate(directions):
        points = np.array(
            [
                (segment_transform(kx, ky, si) if si > 0 else np.eye(4))
                @ np.array([R * dx, R * dy, 0.0, 1.0])
                for si in s
            ]
        )
        measured = float(np.sum(np.linalg.norm(np.diff(points[:, :3], axis=0), axis=1)))
        assert measured == pytest.approx(line_lengths(kx, ky, L, R)[index], rel=1e-7)


def test_two_segment_stack_by_hand():
    kappa = math.pi / (2.0 * L)
    rho = 1.0 / kappa
    # Two quarter circles about x make a half circle: the tip is 2 rho to -y, pointing down.
    poses = stack_transforms([(kappa, 0.0), (kappa, 0.0)], [L, L])
    np.testing.assert_allclose(poses[0][:3, 3], [0.0, -rho, rho], atol=1e-12)
    np.testing.assert_allclose(poses[1][:3, 3], [0.0, -2.0 * rho, 0.0], atol=1e-12)
    np.testing.assert_allclose(poses[1][:3, 2], [0.0, 0.0, -1.0], atol=1e-12)
    # A quarter about x, then a quarter about the second segment's own y: after the first the local
    # frame is x = (1,0,0), y = (0,0,1), z = (0,-1,0); the second adds rho x + rho z.
    poses = stack_transforms([(kappa, 0.0), (0.0, kappa)], [L, L])
    np.testing.assert_allclose(poses[1][:3, 3], [rho, -2.0 * rho, rho], atol=1e-12)
    np.testing.assert_allclose(poses[1][:3, 2], [1.0, 0.0, 0.0], atol=1e-12)


def test_stack_composes_segment_poses():
    curvatures = [(2.0, -1.0), (-3.0, 0.5), (0.0, 4.0)]
    lengths = [0.1, 0.12, 0.09]
    poses = stack_transforms(curvatures, lengths)
    expected = np.eye(4)
    for (kx, ky), length, pose in zip(curvatures, lengths, poses, strict=True):
        expected = expected @ twist_pose(kx, ky, length)
        np.testing.assert_allclose(pose, expected, atol=1e-12)


def test_stack_rejects_bad_input():
    with pytest.raises(ValueError, match='one entry per segment'):
        stack_transforms([(1.0, 0.0)], [0.1, 0.1])
    with pytest.raises(ValueError, match=r'segment 1: length must be > 0'):
        stack_transforms([(1.0, 0.0), (0.0, 0.0)], [0.1, 0.0])
    with pytest.raises(ValueError, match=r'segment 0: kappa_y'):
        stack_transforms([(1.0, math.nan)], [0.1])
