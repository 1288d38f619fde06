"""
Graph test: K_b is learned within 10 % on segments across 15-25 mm radius and 80-120 mm length.

Four stacks (driver on the sim, estimator, learner) share one graph, one per corner of the range,
each segment wrapped in a skin made for it (skin_testing.estimation_stack.write_segment_skins) and
given the K_b its material and radius make (segment_stiffness), none of them a preset's. The
configured geometry stays the packaged 17.5 mm x 100 mm: the estimator learns the real one and
derives its curvature offset from the skin's slack and it, and the default learning sequence runs
on all four at once.
"""

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.action import ActionClient

from skin_interfaces.action import LearnStiffness
from skin_ros.names import DIAGNOSTICS
from skin_testing.estimation_stack import (
    segment_stiffness,
    Stack,
    write_experiment,
    write_segment_skins,
)

pytestmark = pytest.mark.graph

MATERIAL = 'dragon_skin_10_slow'
#: (radius, length) in m: the corners of the range.
CORNERS = [(0.015, 0.080), (0.015, 0.120), (0.025, 0.080), (0.025, 0.120)]


def test_stiffness_is_learned_within_10_percent_across_radius_and_length(graph, tmp_path):
    stacks = []
    for radius, length in CORNERS:
        robot = f'r{radius * 1e3:.0f}l{length * 1e3:.0f}'
        directory = tmp_path / robot
        directory.mkdir()
        nominal, true = write_segment_skins(directory, radius, length)
        truth = segment_stiffness(MATERIAL, radius)
        config = write_experiment(directory, robot, material=MATERIAL, skin=str(nominal), truth={
            'radius': radius, 'length': length, 'bending_stiffness': truth, 'skin': str(true)})
        stacks.append((Stack(graph, config, robot), radius, length, truth))
    probe = graph.probe
    diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS)
    assert probe.spin_until(lambda: all(s.geometry and s.model for s, *_ in stacks), 60.0), \
        'no start-up geometry from every estimator'
    goals = []
    for stack, *_ in stacks:
        stack.wait_learner_ready(diagnostics)
        client = ActionClient(probe.node, LearnStiffness, stack.names.learn_stiffness)
        assert probe.spin_until(client.server_is_ready, 15.0)
        goal = client.send_goal_async(LearnStiffness.Goal())
        assert probe.spin_until(goal.done, 10.0) and goal.result().accepted
        goals.append((client, goal.result().get_result_async()))
    assert probe.spin_until(lambda: all(result.done() for _, result in goals), 120.0), \
        'not every learning sequence ended'
    figures = []
    for (stack, radius, length, truth), (_, result) in zip(stacks, goals, strict=True):
        learned = result.result().result
        geometry = stack.geometry[-1]
        error = learned.bending_stiffness / truth - 1.0
        figures.append(
            f'{stack.robot}: geometry r {geometry.radius * 1e3:.2f} mm, l '
            f'{geometry.length * 1e3:.2f} mm, offset {geometry.curvature_offset:.3f} 1/m; K_b '
            f'{learned.bending_stiffness * 1e3:.1f} kN mm^2, true {truth * 1e3:.1f} '
            f'({error:+.1%}): {learned.message}')
        # The offset is the skin's slack over l r of the geometry the estimator learned.
        assert geometry.curvature_offset == pytest.approx(
            0.0007 / (geometry.length * geometry.radius), rel=1e-9)
        assert geometry.radius == pytest.approx(radius, abs=0.5e-3)
        assert geometry.length == pytest.approx(length, abs=1.0e-3)
        assert learned.success, figures[-1]
        assert len(learned.samples) == 12, figures[-1]
    print('\n'.join(figures))
    for figure, (*_, truth), (_, result) in zip(figures, stacks, goals, strict=True):
        assert result.result().result.bending_stiffness == pytest.approx(truth, rel=0.10), figure
