import math

import numpy as np
import pytest
from visualization_msgs.msg import Marker

from skin_model.kinematics import stack_transforms
from skin_model.shape import backbone, quaternion, stack_shape
from skin_ros.names import base_frame
from skin_viz.markers import (
    ACTUATORS_NS,
    ESTIMATED_NS,
    FULL_PRESSURE,
    MarkerBuilder,
    NO_PRESSURE,
    pressure_colour,
    TARGET_NS,
    tip_pose,
    TRUE_NS,
    UNKNOWN_PRESSURE,
)
from skin_viz.scene import ESTIMATED, Scene, TRUE

MAX_PRESSURE = 172.4e3
SEGMENTS = [('seg0', 0.0175, 0.100), ('seg1', 0.015, 0.080)]
SAMPLES = 12


def points(marker):
    return np.array([(p.x, p.y, p.z) for p in marker.points])


def by_key(array):
    return {(m.ns, m.id): m for m in array.markers}


def feed(scene, now, curvatures, truths=None, pressures=None):
    for (name, _, _), (kx, ky) in zip(SEGMENTS, curvatures, strict=False):
        scene.set_curvature(name, ESTIMATED, kx, ky, round((now - 0.01) * 1e9), now)
    for (name, _, _), (kx, ky) in zip(SEGMENTS, truths or [], strict=False):
        scene.set_curvature(name, TRUE, kx, ky, round((now - 0.02) * 1e9), now)
    for (name, _, _), values in zip(SEGMENTS, pressures or [], strict=False):
        scene.set_pressures(name, values, now)


@pytest.fixture
def scene():
    return Scene('skin', SEGMENTS, SAMPLES, stale_after=0.5)


def test_tube_points_are_the_kinematics_backbone(scene):
    curvatures = [(3.0, -1.5), (-2.0, 4.0)]
    feed(scene, 10.0, curvatures, truths=[(2.5, -1.0), (-1.5, 3.0)])
    markers = by_key(MarkerBuilder('skin', MAX_PRESSURE).update(scene, 10.0))
    lengths = [length for _, _, length in SEGMENTS]
    shapes = stack_shape(curvatures, lengths, SAMPLES)
    tips = stack_transforms(curvatures, lengths)
    # Segment 0 starts at the base: its tube is exactly the backbone of skin_model.shape.
    np.testing.assert_allclose(points(markers[(ESTIMATED_NS, 0)]),
                               backbone(*curvatures[0], lengths[0], SAMPLES), atol=1e-15)
    for index, (shape, tip) in enumerate(zip(shapes, tips, strict=True)):
        tube = points(markers[(ESTIMATED_NS, index)])
        np.testing.assert_array_equal(tube, shape.backbone)
        np.testing.assert_array_equal(tube[-1], tip[:3, 3])  # the controllers' own numbers
        np.testing.assert_array_equal(tube[0], (np.eye(4) if index == 0 else tips[0])[:3, 3])
    true_tips = stack_transforms([(2.5, -1.0), (-1.5, 3.0)], lengths)
    np.testing.assert_array_equal(points(markers[(TRUE_NS, 1)])[-1], true_tips[1][:3, 3])


def test_markers_are_valid(scene):
    feed(scene, 5.0, [(1.0, 2.0), (0.0, -3.0)], truths=[(1.1, 2.1), (0.1, -3.1)],
         pressures=[(0.0, 50e3, 100e3, 172.4e3), (0.0,) * 4])
    scene.set_target(0.01, 0.02, 0.17, 5.0)
    array = MarkerBuilder('skin', MAX_PRESSURE).update(scene, 5.0)
    assert len(array.markers) == 2 + 2 + 8 + 1
    for marker in array.markers:
        assert marker.header.frame_id == base_frame('skin')
        assert marker.action == Marker.ADD
        values = [marker.scale.x, marker.color.r, marker.color.g, marker.color.b,
                  marker.color.a, marker.pose.orientation.w]
        values += [v for p in marker.points for v in (p.x, p.y, p.z)]
        assert all(math.isfinite(v) for v in values), (marker.ns, marker.id)
        assert marker.scale.x > 0.0
        assert all(0.0 <= c <= 1.0 for c in (marker.color.r, marker.color.g, marker.color.b,
                                             marker.color.a))
        if marker.type == Marker.LINE_STRIP:
            assert len(marker.points) == SAMPLES
    markers = by_key(array)
    assert markers[(ESTIMATED_NS, 0)].scale.x == pytest.approx(2 * 0.0175)  # a tube of radius r
    assert markers[(ESTIMATED_NS, 1)].scale.x == pytest.approx(2 * 0.015)
    # The tube is stamped with the curvature sample it shows.
    assert markers[(ESTIMATED_NS, 0)].header.stamp.sec == 4
    assert markers[(ESTIMATED_NS, 0)].header.stamp.nanosec == 990_000_000
    assert (markers[(TARGET_NS, 0)].pose.position.z) == pytest.approx(0.17)


def test_ids_are_stable_across_updates(scene):
    builder = MarkerBuilder('skin', MAX_PRESSURE)
    keys = []
    for step, now in enumerate((1.0, 1.1, 1.2)):
        feed(scene, now, [(step, -step), (2.0 * step, 1.0)], truths=[(0, 0), (0, 0)],
             pressures=[(step * 1e4,) * 4] * 2)
        array = builder.update(scene, now)
        keys.append([(m.ns, m.id) for m in array.markers])
        assert len(set(keys[-1])) == len(keys[-1]), 'two markers share an id'
    assert keys[0] == keys[1] == keys[2]
    assert set(keys[0]) == {(ESTIMATED_NS, 0), (ESTIMATED_NS, 1), (TRUE_NS, 0), (TRUE_NS, 1),
                            *((ACTUATORS_NS, k) for k in range(8))}


def test_markers_are_deleted_when_a_segment_disappears(scene):
    builder = MarkerBuilder('skin', MAX_PRESSURE)
    feed(scene, 1.0, [(1.0, 0.0), (0.0, 1.0)], truths=[(1.0, 0.0), (0.0, 1.0)])
    builder.update(scene, 1.0)
    # Only seg0 goes on: seg1's curvature turns stale.
    scene.set_curvature('seg0', ESTIMATED, 1.0, 0.0, 1600000000, 1.6)
    scene.set_curvature('seg0', TRUE, 1.0, 0.0, 1600000000, 1.6)
    array = builder.update(scene, 1.6)
    deleted = {(m.ns, m.id) for m in array.markers if m.action == Marker.DELETE}
    added = {(m.ns, m.id) for m in array.markers if m.action == Marker.ADD}
    assert deleted == {(ESTIMATED_NS, 1), (TRUE_NS, 1), *((ACTUATORS_NS, k) for k in range(4, 8))}
    assert added == {(ESTIMATED_NS, 0), (TRUE_NS, 0), *((ACTUATORS_NS, k) for k in range(4))}
    assert all(m.header.frame_id == base_frame('skin') for m in array.markers)
    # Deleted once: the next update neither deletes nor draws them again.
    scene.set_curvature('seg0', ESTIMATED, 1.0, 0.0, 1700000000, 1.7)
    scene.set_curvature('seg0', TRUE, 1.0, 0.0, 1700000000, 1.7)
    again = builder.update(scene, 1.7)
    assert {(m.ns, m.id) for m in again.markers} == added
    # It comes back under the same ids.
    feed(scene, 1.8, [(1.0, 0.0), (0.0, 1.0)], truths=[(1.0, 0.0), (0.0, 1.0)])
    back = by_key(builder.update(scene, 1.8))
    assert (ESTIMATED_NS, 1) in back and back[(ESTIMATED_NS, 1)].action == Marker.ADD


def test_a_missing_base_segment_takes_the_whole_stack_away(scene):
    builder = MarkerBuilder('skin', MAX_PRESSURE)
    feed(scene, 1.0, [(1.0, 0.0), (0.0, 1.0)])
    builder.update(scene, 1.0)
    scene.set_curvature('seg1', ESTIMATED, 0.0, 1.0, 2000000000, 2.0)  # seg1 fresh, seg0 stale
    array = builder.update(scene, 2.0)
    assert all(m.action == Marker.DELETE for m in array.markers)
    assert len(array.markers) == 2 + 8


def test_truth_can_be_left_out(scene):
    feed(scene, 1.0, [(1.0, 0.0), (0.0, 1.0)], truths=[(1.0, 0.0), (0.0, 1.0)])
    array = MarkerBuilder('skin', MAX_PRESSURE).update(scene, 1.0, truth=False)
    assert not [m for m in array.markers if m.ns == TRUE_NS]


def test_actuator_strips_are_coloured_by_pressure_on_the_skin(scene):
    feed(scene, 1.0, [(0.0, 0.0), (0.0, 0.0)],
         pressures=[(0.0, MAX_PRESSURE / 2, MAX_PRESSURE, math.nan)])
    markers = by_key(MarkerBuilder('skin', MAX_PRESSURE).update(scene, 1.0))
    colour = [tuple(getattr(markers[(ACTUATORS_NS, k)].color, c) for c in 'rgb')
              for k in range(4)]
    assert colour[0] == pytest.approx(NO_PRESSURE)
    assert colour[2] == pytest.approx(FULL_PRESSURE)
    assert colour[1] == pytest.approx(tuple((a + b) / 2 for a, b in zip(NO_PRESSURE,
                                                                        FULL_PRESSURE,
                                                                        strict=True)))
    assert colour[3] == UNKNOWN_PRESSURE
    # Straight segment: actuator 3 (+x, 2019 numbering) runs along x = r (outside the tube).
    strip = points(markers[(ACTUATORS_NS, 2)])
    assert np.all(strip[:, 0] > 0.0175) and np.all(strip[:, 0] < 0.0175 * 1.3)
    np.testing.assert_allclose(strip[:, 1], 0.0, atol=1e-15)
    # seg1 has no pressures: unknown, drawn black rather than as 0 Pa.
    assert tuple(getattr(markers[(ACTUATORS_NS, 4)].color, c) for c in 'rgb') == UNKNOWN_PRESSURE


def test_pressure_colour_is_bounded():
    assert pressure_colour(-5.0, MAX_PRESSURE) == pytest.approx(NO_PRESSURE)
    assert pressure_colour(3 * MAX_PRESSURE, MAX_PRESSURE) == pytest.approx(FULL_PRESSURE)
    assert pressure_colour(math.inf, MAX_PRESSURE) == UNKNOWN_PRESSURE


def test_geometry_changes_the_tube(scene):
    scene.set_geometry('seg0', 0.02, 0.12, 'geometry')
    feed(scene, 1.0, [(2.0, 0.0)])
    markers = by_key(MarkerBuilder('skin', MAX_PRESSURE).update(scene, 1.0))
    assert markers[(ESTIMATED_NS, 0)].scale.x == pytest.approx(0.04)
    np.testing.assert_allclose(points(markers[(ESTIMATED_NS, 0)])[-1],
                               stack_transforms([(2.0, 0.0)], [0.12])[0][:3, 3])


def test_tip_pose_is_the_transform():
    tip = stack_transforms([(3.0, 1.0), (-2.0, 2.0)], [0.1, 0.08])[1]
    msg = tip_pose(base_frame('skin'), tip, 12_250_000_000)
    assert msg.header.frame_id == base_frame('skin')
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 250_000_000)
    position = (msg.pose.position.x, msg.pose.position.y, msg.pose.position.z)
    assert position == pytest.approx(tuple(tip[:3, 3]))
    orientation = msg.pose.orientation
    assert (orientation.x, orientation.y, orientation.z, orientation.w) == pytest.approx(
        quaternion(tip[:3, :3]))


@pytest.mark.parametrize('call, match', [
    (lambda s: s.set_curvature('seg0', ESTIMATED, math.nan, 0.0, 1, 1.0), 'kappa_x.*1/m'),
    (lambda s: s.set_curvature('seg0', TRUE, 0.0, math.inf, 1, 1.0), 'true kappa_y.*1/m'),
    (lambda s: s.set_curvature('seg9', ESTIMATED, 0.0, 0.0, 1, 1.0), "unknown segment 'seg9'"),
    (lambda s: s.set_curvature('seg0', ESTIMATED, 0.0, 0.0, 1.5, 1.0), 'stamp must be a whole'),
    (lambda s: s.set_pressures('seg0', [1.0, 2.0], 1.0), 'expected 4 values in Pa'),
    (lambda s: s.set_geometry('seg0', 0.0, 0.1, 'geometry'), 'radius must be > 0 m'),
    (lambda s: s.set_target(0.0, math.nan, 0.0, 1.0), 'target y.*m'),
])
def test_bad_input_is_refused_and_changes_nothing(scene, call, match):
    feed(scene, 1.0, [(1.0, 0.0), (0.0, 1.0)])
    before = [(s.estimated, s.true, s.pressures, s.radius, s.length) for s in scene.segments]
    with pytest.raises(ValueError, match=match):
        call(scene)
    assert [(s.estimated, s.true, s.pressures, s.radius, s.length)
            for s in scene.segments] == before
    assert scene.target is None
