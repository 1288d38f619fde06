"""Tier 2: the learner node in this process against a static stand-in for driver and estimator."""

import math
import time

from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
import pytest
from rclpy.action import ActionClient
from ros_fixtures import open_ros, set_parameter
from scipy import optimize
from std_msgs.msg import Float64MultiArray, String

from skin_estimation.common import array_message, LATCHED_QOS
from skin_estimation.learner import Learner
from skin_interfaces.action import LearnStiffness
from skin_interfaces.msg import SegmentGeometry, SegmentModel
from skin_model import defaults
from skin_model.learning import bend_direction
from skin_model.units import PSI

ros = pytest.fixture(open_ros, name='ros')
NS = '/skin/seg0'
R = 0.0175
L = 0.100
TRUE_KB = 0.080  # N m^2
SKIN = defaults.paper_skin()


class StaticSegment:
    """Driver and estimator in one: regulators fill first-order, the bend is 2019 Eq 2 static."""

    def __init__(self, ros, geometry=True):
        node = ros.helper
        self.ros = ros
        self.command = [0.0] * 4
        self.measured = [0.0] * 4
        self.commands = []  # (monotonic s, values)
        self.owner = []
        self.models = []
        self.feedback = []
        self.diagnostics = []
        self.alive = True
        node.create_subscription(Float64MultiArray, f'{NS}/pressure/command', self._on_command,
                                 10)
        node.create_subscription(String, f'{NS}/actuation/owner',
                                 lambda m: self.owner.append(m.data), LATCHED_QOS)
        node.create_subscription(SegmentModel, f'{NS}/model', self.models.append, LATCHED_QOS)
        node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 10)
        self.pressure_pub = node.create_publisher(Float64MultiArray, f'{NS}/pressure/measured',
                                                  10)
        self.curvature_pub = node.create_publisher(Vector3Stamped, f'{NS}/curvature', 10)
        self.geometry_pub = node.create_publisher(SegmentGeometry, f'{NS}/geometry', LATCHED_QOS)
        self.owner_pub = node.create_publisher(String, f'{NS}/actuation/owner', LATCHED_QOS)
        node.create_timer(0.01, self._tick)
        if geometry:
            self.publish_geometry()
        self.client = ActionClient(node, LearnStiffness, f'{NS}/learn_stiffness')

    def publish_geometry(self, radius=R, length=L):
        msg = SegmentGeometry(radius=radius, length=length, rest_lengths=[length] * 4,
                              curvature_offset=1.5)
        self.geometry_pub.publish(msg)

    def _on_command(self, msg):
        self.command = list(msg.data)
        self.commands.append((time.monotonic(), list(msg.data)))

    def _tick(self):
        if not self.alive:
            return
        # Regulators: first-order approach to the command, 50 ms.
        self.measured = [m + (c - m) * 0.2 for m, c in zip(self.measured, self.command,
                                                            strict=True)]
        self.pressure_pub.publish(array_message(self.measured, 'actuator'))
        kx = ky = 0.0
        for index, p in enumerate(self.measured):
            if p > 100.0:
                kappa = equilibrium(index + 1, p)
                dx, dy = bend_direction(index + 1)
                kx += kappa * dx
                ky += kappa * dy
        msg = Vector3Stamped()
        msg.vector.x, msg.vector.y = kx, ky
        self.curvature_pub.publish(msg)

    def send_goal(self, **fields):
        assert self.ros.spin_until(self.client.server_is_ready, 5.0)
        # Ask once the learner has seen pressures and curvature (what a goal needs, other than
        # geometry, which some tests withhold on purpose).
        learner = next(n for n in self.ros.nodes if isinstance(n, Learner))
        assert self.ros.spin_until(
            lambda: None not in (learner._last_pressure, learner._last_curvature), 5.0)
        future = self.client.send_goal_async(
            LearnStiffness.Goal(**fields), feedback_callback=lambda f: self.feedback.append(
                f.feedback))
        assert self.ros.spin_until(future.done, 5.0)
        return future.result()

    def result(self, handle, timeout=30.0):
        future = handle.get_result_async()
        assert self.ros.spin_until(future.done, timeout), 'no result'
        return future.result()

    def learner_status(self):
        for msg in reversed(self.diagnostics):
            for status in msg.status:
                if status.name.startswith('learner'):
                    return status
        return None


def equilibrium(actuator, pressure):
    """Curvature where r F(p, l_a(kappa)) = K_b kappa (2019 Eqs 2, 3, 6)."""
    surface = SKIN.actuators[actuator - 1]

    def balance(kappa):
        return R * surface.force(pressure, L * (1.0 - kappa * R)) - TRUE_KB * kappa

    if balance(1e-9) <= 0.0:
        return 0.0
    return optimize.brentq(balance, 1e-9, 20.0, xtol=1e-12)


FAST = {'settle_window': 0.2}


def test_parameters_are_validated_on_set(ros):
    node = ros.make(Learner)
    for name, value, reason in [
        ('settle_window', 0.0, 'settle_window'),
        ('curvature_rate', -1.0, 'curvature_rate'),
        ('command_rate', 2.0, 'command_rate'),
        ('vent_pressure', 1e6, 'vent_pressure'),
        ('settle_timeout', math.nan, 'settle_timeout'),
        ('config', 'x.yaml', 'read-only'),
    ]:
        result = set_parameter(node, name, value)
        assert not result.successful, (name, value)
        assert reason in result.reason, result.reason
    assert set_parameter(node, 'command_rate', 20.0).successful
    assert node._command_timer.timer_period_ns == 50_000_000


@pytest.mark.parametrize('goal, reason', [
    ({'actuators': [5]}, 'actuators[0] = 5: actuators are numbered 1..4'),
    ({'actuators': [2, 2]}, 'name an actuator twice'),
    ({'pressures': [-1.0]}, 'pressures[0] = -1 Pa'),
    ({'pressures': [100e3, 180e3]}, 'pressures[1] = 180000 Pa (26.1 psi) is outside [0, 172369'),
    ({'pressures': [math.nan]}, 'pressures[0] = nan must be a finite gauge pressure (Pa)'),
    ({'settle_timeout': -2.0}, 'settle_timeout = -2 s is outside [0, 60] s'),
])
def test_bad_goals_are_rejected_with_the_reason(ros, goal, reason):
    node = ros.make(Learner, FAST)
    segment = StaticSegment(ros)
    handle = segment.send_goal(**goal)
    assert not handle.accepted
    assert reason in node._last_rejection
    assert ros.spin_until(lambda: (s := segment.learner_status()) is not None
                          and reason in s.message, 3.0)
    # Nothing was actuated by a refused goal.
    assert all(values == [0.0] * 4 for _, values in segment.commands)
    assert segment.owner == []


def test_no_goal_before_geometry(ros):
    node = ros.make(Learner, FAST)
    segment = StaticSegment(ros, geometry=False)
    assert not segment.send_goal().accepted
    assert 'no geometry from the estimator yet' in node._last_rejection
    assert segment.models == []  # no model before a geometry: the controller would misuse it


def test_no_goal_while_another_node_owns_the_actuators(ros):
    node = ros.make(Learner, FAST)
    segment = StaticSegment(ros)
    segment.owner_pub.publish(String(data='/skin/seg0/controller'))
    assert ros.spin_until(lambda: node.claims.owner == '/skin/seg0/controller', 3.0)
    assert not segment.send_goal().accepted
    assert node._last_rejection == (
        'the actuators are owned by /skin/seg0/controller (actuation/owner)')
    segment.owner_pub.publish(String(data=''))
    assert ros.spin_until(lambda: node.claims.owner == '', 3.0)
    handle = segment.send_goal(actuators=[3], pressures=[20.0 * PSI])
    assert handle.accepted
    assert segment.result(handle).status == GoalStatus.STATUS_SUCCEEDED


def test_a_short_sequence_learns_and_publishes_the_model(ros):
    node = ros.make(Learner, FAST)
    segment = StaticSegment(ros)
    assert ros.spin_until(lambda: segment.models, 3.0)
    configured = segment.models[-1]
    assert configured.stiffness_source == SegmentModel.CONFIGURED
    assert configured.bending_stiffness == pytest.approx(0.060)
    assert configured.radius == R and configured.length == L
    handle = segment.send_goal(actuators=[4, 1], pressures=[18.5 * PSI, 22.0 * PSI])
    assert handle.accepted
    # A second goal while one runs is refused.
    other = segment.client.send_goal_async(LearnStiffness.Goal())
    assert ros.spin_until(other.done, 5.0)
    assert not other.result().accepted
    assert 'another learn_stiffness goal is running' in node._last_rejection
    response = segment.result(handle)
    result = response.result
    assert response.status == GoalStatus.STATUS_SUCCEEDED, result.message
    assert result.success
    assert [f.step for f in segment.feedback] == [1, 2, 3, 4]
    assert [f.actuator for f in segment.feedback] == [4, 4, 1, 1]
    assert all(f.total_steps == 4 and f.accepted for f in segment.feedback)
    # The stand-in bends exactly by 2019 Eq 2, so every sample is the true K_b (the measured
    # pressure is within the regulator's settle, the window mean matches the equilibrium).
    assert result.bending_stiffness == pytest.approx(TRUE_KB, rel=0.01)
    assert len(result.samples) == 4
    assert result.ci95 > 0.0
    i = math.pi * R**4 / 4.0
    assert result.elastic_modulus == pytest.approx(result.bending_stiffness / i, rel=1e-9)
    assert ros.spin_until(lambda: segment.models[-1].stiffness_source == SegmentModel.LEARNED,
                          3.0)
    learned = segment.models[-1]
    assert learned.bending_stiffness == result.bending_stiffness
    assert learned.stiffness_samples == 4
    # Claimed at the start, released at the end; the last command vents.
    assert ros.spin_until(lambda: segment.owner[-1:] == [''], 2.0)
    assert segment.owner == [node.get_fully_qualified_name(), '']
    assert segment.commands[-1][1] == [0.0] * 4
    # A re-measured geometry of the same segment keeps the learned K_b; another segment does not.
    segment.publish_geometry(radius=R + 0.0002)
    assert ros.spin_until(lambda: segment.models[-1].radius == R + 0.0002, 3.0)
    assert segment.models[-1].stiffness_source == SegmentModel.LEARNED
    segment.publish_geometry(radius=0.0225, length=0.120)
    assert ros.spin_until(lambda: segment.models[-1].radius == 0.0225, 3.0)
    assert segment.models[-1].stiffness_source == SegmentModel.CONFIGURED


def test_cancel_vents_at_once(ros):
    node = ros.make(Learner, FAST)
    segment = StaticSegment(ros)
    handle = segment.send_goal()
    assert handle.accepted
    assert ros.spin_until(lambda: len(segment.feedback) >= 2, 20.0)
    assert any(values != [0.0] * 4 for _, values in segment.commands)
    cancel = handle.cancel_goal_async()
    asked = time.monotonic()
    assert ros.spin_until(cancel.done, 3.0)
    response = segment.result(handle)
    assert response.status == GoalStatus.STATUS_CANCELED
    assert response.result.message.startswith('canceled after 2 of 12 steps; vented')
    after = [(t, v) for t, v in segment.commands if t >= asked]
    vents = [i for i, (_, v) in enumerate(after) if v == [0.0] * 4]
    assert vents, 'no vent after the cancel'
    # The vent comes within one 0.1 s control period of the request, and nothing but vents
    # follows it (a re-published step command already in flight may precede it).
    assert after[vents[0]][0] - asked < 0.1
    assert all(v == [0.0] * 4 for _, v in after[vents[0]:])
    assert node._busy is False and segment.owner[-1:] == ['']


def test_stale_readings_abort_and_vent(ros):
    ros.make(Learner, {**FAST, 'stale_timeout': 0.2})
    segment = StaticSegment(ros)
    handle = segment.send_goal()
    assert handle.accepted
    assert ros.spin_until(lambda: len(segment.feedback) >= 1, 20.0)
    segment.alive = False  # the driver goes away
    response = segment.result(handle, timeout=5.0)
    assert response.status == GoalStatus.STATUS_ABORTED
    assert 'stale readings: no pressure/measured for' in response.result.message
    assert 'vented' in response.result.message
    # The vent may still be on its way when the result arrives.
    assert ros.spin_until(lambda: segment.commands[-1][1] == [0.0] * 4, 1.0)
