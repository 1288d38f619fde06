"""Plain tests of skin_ros.names: every builder gives the name of the design's graph table."""

from __future__ import annotations

import pytest

from skin_ros import names
from skin_ros.names import RobotNames, SegmentNames

#: docs/design.md §3's graph table, as the design spells each name: relative to the segment's
#: namespace unless it starts with '/'; ``<robot>`` stands for the robot's namespace.
DESIGN_SEGMENT_NAMES = {
    'SENSORS_RAW': 'sensors/raw',
    'SENSORS_LENGTH': 'sensors/length',
    'CURVATURE': 'curvature',
    'CURVATURE_REFERENCE': 'curvature/reference',
    'PRESSURE_COMMAND': 'pressure/command',
    'PRESSURE_MEASURED': 'pressure/measured',
    'GEOMETRY': 'geometry',
    'MODEL': 'model',
    'GROUND_TRUTH_CURVATURE': 'ground_truth/curvature',
    'LEARN_GEOMETRY': 'learn_geometry',
    'LEARN_STIFFNESS': 'learn_stiffness',
    'PRESSURE_APPLIED': 'pressure/applied',
    'OWNER': 'actuation/owner',
    'CLAIM': 'actuation/claim',
}
DESIGN_ROBOT_NAMES = {
    'ESTOP': '/<robot>/estop',
    'RESET': '/<robot>/reset',
    'TIP_TARGET': '/<robot>/tip/target',
    'TIP_POSITION': '/<robot>/tip/position',
    'MARKERS': '/<robot>/markers',
}
DESIGN_GLOBAL_NAMES = {'CLOCK': '/clock', 'DIAGNOSTICS': '/diagnostics'}


@pytest.mark.parametrize(('constant', 'name'), DESIGN_SEGMENT_NAMES.items())
def test_segment_constants_are_the_design_table(constant, name):
    assert getattr(names, constant) == name


@pytest.mark.parametrize(('constant', 'name'), DESIGN_ROBOT_NAMES.items())
def test_robot_constants_are_the_design_table(constant, name):
    assert f'/<robot>/{getattr(names, constant)}' == name


@pytest.mark.parametrize(('constant', 'name'), DESIGN_GLOBAL_NAMES.items())
def test_global_constants_are_the_design_table(constant, name):
    assert getattr(names, constant) == name


def test_the_default_controller_enable_is_the_design_table():
    assert names.controller_name(names.CONTROLLER, names.CONTROLLER_ENABLE) == 'controller/enable'


def test_segment_topics_are_the_table_topics_in_its_order():
    topics = [n for n in DESIGN_SEGMENT_NAMES.values()
              if n not in ('learn_geometry', 'learn_stiffness', 'actuation/claim')]
    assert sorted(names.SEGMENT_TOPICS) == sorted(topics)
    assert len(set(names.SEGMENT_TOPICS)) == len(names.SEGMENT_TOPICS)


def test_segment_names_are_absolute_under_robot_and_segment():
    seg = SegmentNames('arm', 'seg1')
    assert seg.namespace == '/arm/seg1' and seg.label == 'arm/seg1'
    assert seg.sensors_raw == '/arm/seg1/sensors/raw'
    assert seg.sensors_length == '/arm/seg1/sensors/length'
    assert seg.curvature == '/arm/seg1/curvature'
    assert seg.curvature_reference == '/arm/seg1/curvature/reference'
    assert seg.pressure_command == '/arm/seg1/pressure/command'
    assert seg.pressure_measured == '/arm/seg1/pressure/measured'
    assert seg.pressure_applied == '/arm/seg1/pressure/applied'
    assert seg.geometry == '/arm/seg1/geometry'
    assert seg.model == '/arm/seg1/model'
    assert seg.ground_truth_curvature == '/arm/seg1/ground_truth/curvature'
    assert seg.learn_geometry == '/arm/seg1/learn_geometry'
    assert seg.learn_stiffness == '/arm/seg1/learn_stiffness'
    assert seg.owner == '/arm/seg1/actuation/owner'
    assert seg.claim == '/arm/seg1/actuation/claim'
    assert seg.tip_pose == '/arm/seg1/tip/pose'
    assert seg.ground_truth_tip_pose == '/arm/seg1/ground_truth/tip/pose'
    assert seg('anything/else') == '/arm/seg1/anything/else'


def test_controller_names_hang_below_the_controller_node():
    seg = SegmentNames('skin', 'seg0')
    assert seg.controller(names.CONTROLLER_ENABLE) == '/skin/seg0/controller/enable'
    assert seg.controller(names.CONTROLLER_ERROR, 'ff_fb') == '/skin/seg0/ff_fb/error'
    assert [seg.controller(n) for n in names.CONTROLLER_OUTPUTS] == [
        '/skin/seg0/controller/error', '/skin/seg0/controller/reference',
        '/skin/seg0/controller/feedforward', '/skin/seg0/controller/feedback']
    assert seg.node('learner') == '/skin/seg0/learner'


def test_robot_names_and_frames():
    robot = RobotNames('skin')
    assert robot.namespace == '/skin' and robot('x') == '/skin/x'
    assert (robot.estop, robot.reset) == ('/skin/estop', '/skin/reset')
    assert (robot.tip_target, robot.tip_position, robot.tip_distance) == (
        '/skin/tip/target', '/skin/tip/position', '/skin/tip/distance')
    assert robot.markers == '/skin/markers'
    assert (robot.reference_start, robot.reference_stop) == (
        '/skin/reference/start', '/skin/reference/stop')
    assert robot.node('driver') == '/skin/driver'
    assert robot.label(names.DEVICE_SUBJECT) == 'skin/device'
    assert robot.segment('seg2') == SegmentNames('skin', 'seg2')
    # Frames are tf frame ids: no leading slash.
    assert robot.base_frame == 'skin/base'
    assert robot.segment('seg2').frame == 'skin/seg2/base'
    assert robot.segment('seg2').tip_frame == 'skin/seg2/tip'


def test_node_names_join_a_namespace_once():
    assert names.node_name('/', 'driver') == '/driver'
    assert names.node_name('/skin/', 'driver') == '/skin/driver'
    assert names.status_name('driver', 'skin/device') == 'driver: skin/device'


@pytest.mark.parametrize(('name', 'inside'), [
    ('/skin/seg0/curvature', True), ('/skin/markers', True), ('/skin', False),
    ('/skinny/markers', False), ('/clock', False)])
def test_in_namespace(name, inside):
    assert names.in_namespace(name, '/skin') is inside


def test_split_names_take_only_the_named_relatives():
    assert names.split_segment_name('/skin/seg0/ground_truth/curvature') == (
        'skin', 'seg0', 'ground_truth/curvature')
    assert names.split_segment_name('/skin/seg0/curvature', (names.MODEL,)) is None
    # The robot's tip target is not a segment called tip.
    assert names.split_segment_name('/skin/tip/target') is None
    assert names.split_segment_name('/skin/seg0/ff_fb/error') is None
    assert names.split_segment_name('skin/seg0/curvature') is None
    assert names.split_robot_name('/skin/tip/target', (names.TIP_TARGET,)) == (
        'skin', 'tip/target')
    assert names.split_robot_name('/skin/seg0/tip/target', (names.TIP_TARGET,)) is None
    for topic in SegmentNames('a', 'b').sensors_raw, SegmentNames('a', 'b').owner:
        robot, segment, relative = names.split_segment_name(topic)
        assert SegmentNames(robot, segment)(relative) == topic
