"""Tier 2: the learner node in this process against a static stand-in for driver and estimator."""

import math
import time

from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
import pytest
from rclpy.action import ActionClient
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from scipy import optimize
from std_msgs.msg import Float64MultiArray, String

from skin_estimation.learner import Learner
from skin_interfaces.action import LearnStiffness
from skin_interfaces.msg import SegmentGeometry, SegmentModel
from skin_model import defaults
from skin_model.learning import bend_direction
from skin_model.segment_model import Geometry
from skin_model.units import PSI
from skin_ros.arrays import ACTUATOR_LABEL, array_message
from skin_ros.diagnostics import Level, level_of, parse_bool, status_values
from skin_ros.messages import curvature_message, geometry_message
from skin_ros.names import (
    CLOCK,
    DIAGNOSTICS,
    LEARN_STIFFNESS,
    OWNER,
    PRESSURE_MEASURED,
    SegmentNames,
)
from skin_ros.qos import LATCHED_QOS
from skin_testing.fixtures import open_ros, set_parameter, StandInDriver

ros = pytest.fixture(open_ros, name='ros')
SEG = SegmentNames('skin', 'seg0')
R = 0.0175
L = 0.100
TRUE_KB = 0.080  # N m^2
SKIN = defaults.paper_skin()


class StaticSegment(StandInDriver):
    """
    Driver and estimator in one: regulators fill first-order, the bend is 2019 Eq 2 static.

    As the driver it arbitrates the actuators as StandInDriver does (skin_driver's answers, the
    only writer of the latched ``actuation/owner``, a vent on every grant and release).
    """

    def __init__(self, ros, geometry=True, claims=True, sim_clock=None):
        node = ros.helper
        self.ros = ros
        self.measured = [0.0] * 4
        self.owner = []  # actuation/owner as received
        self.models = []
        self.feedback = []
        self.diagnostics = []
        self.alive = True
        self.curvature = True  # the estimator publishes curvature
        #: None: no /clock; else the sim time (s) published, and what it advances per tick.
        self.sim_clock = sim_clock
        node.create_subscription(String, SEG.owner,
                                 lambda m: self.owner.append(m.data), LATCHED_QOS)
        node.create_subscription(SegmentModel, SEG.model, self.models.append, LATCHED_QOS)
        node.create_subscription(DiagnosticArray, DIAGNOSTICS, self.diagnostics.append, 10)
        self.pressure_pub = node.create_publisher(Float64MultiArray, SEG.pressure_measured,
                                                  10)
        self.curvature_pub = node.create_publisher(Vector3Stamped, SEG.curvature, 10)
        self.geometry_pub = node.create_publisher(SegmentGeometry, SEG.geometry, LATCHED_QOS)
        super().__init__(ros, SEG, claims=claims)
        if sim_clock is not None:
            self.clock_pub = node.create_publisher(Clock, CLOCK, 10)
            self.now = sim_clock[0]
        node.create_timer(0.01, self._tick)
        if geometry:
            self.publish_geometry()
        self.client = ActionClient(node, LearnStiffness, SEG.learn_stiffness)

    def publish_geometry(self, radius=R, length=L):
        self.geometry_pub.publish(geometry_message(
            Geometry(radius, length, (length,) * 4, 1.5), Time().to_msg(), SEG.frame))

    def _tick(self):
        if self.sim_clock is not None:
            self.now += self.sim_clock[1]
            self.clock_pub.publish(Clock(clock=Time(seconds=self.now).to_msg()))
        if not self.alive:
            return
        # Regulators: first-order approach to the command, 50 ms.
        self.measured = [m + (c - m) * 0.2 for m, c in zip(self.measured, self.command,
                                                            strict=True)]
        self.pressure_pub.publish(array_message(self.measured, ACTUATOR_LABEL))
        kx = ky = 0.0
        for index, p in enumerate(self.measured):
            if p > 100.0:
                kappa = equilibrium(index + 1, p)
                dx, dy = bend_direction(index + 1)
                kx += kappa * dx
                ky += kappa * dy
        if self.curvature:
            self.curvature_pub.publish(curvature_message(Time().to_msg(), SEG.frame, (kx, ky)))

    def send_goal(self, **fields):
        assert self.ros.spin_until(self.client.server_is_ready, 5.0)
        # Ask once the learner has seen pressures and curvature (what a goal needs, other than
        # geometry, which some tests withhold on purpose).
        learner = next(n for n in self.ros.nodes if isinstance(n, Learner))
        readings = learner.readings
        assert self.ros.spin_until(
            lambda: None not in (readings.pressure_at, readings.curvature_at), 5.0)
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

    def wait_status(self, condition, timeout=3.0):
        """Wait for a learner status whose key/values meet ``condition``; return them."""
        def met():
            status = self.learner_status()
            return status is not None and condition(status_values(status))

        assert self.ros.spin_until(met, timeout), self.learner_status()
        return status_values(self.learner_status())


def equilibrium(actuator, pressure):
    """Curvature where r F(p, l_a(kappa)) = K_b kappa (2019 Eqs 2, 3, 6)."""
    surface = SKIN.actuators[actuator - 1]

    def balance(kappa):
        return R * surface.force(pressure, L * (1.0 - kappa * R)) - TRUE_KB * kappa

    if balance(1e-9) <= 0.0:
        return 0.0
    return optimize.brentq(balance, 1e-9, 20.0, xtol=1e-12)


#: The stand-in does not creep: the only motion left once its regulators have filled is their
#: first-order 45 ms approach (0.2 of the error per 10 ms), which the learner extrapolates.
FAST = {'settle_window': 0.2, 'creep_time': 0.045}
CONTROLLER = SEG.node('controller')
VENTED = [0.0] * 4


def test_parameters_are_validated_on_set(ros):
    node = ros.make(Learner)
    for name, value, reason in [
        ('settle_window', 0.0, 'settle_window'),
        ('creep_time', 0.0, 'creep_time'),
        ('settle_tolerance', 0.9, 'settle_tolerance'),
        ('settle_floor', -1.0, 'settle_floor'),
        ('settle_band', 0.0, 'settle_band'),
        ('check_rate', 2.0, 'check_rate'),
        ('vent_pressure', 1e6, 'vent_pressure'),
        ('settle_timeout', math.nan, 'settle_timeout'),
        ('config', 'x.yaml', 'read-only'),
    ]:
        result = set_parameter(node, name, value)
        assert not result.successful, (name, value)
        assert reason in result.reason, result.reason
    assert set_parameter(node, 'check_rate', 20.0).successful
    assert node._check_timer.timer_period_ns == 50_000_000
    assert node.params.values.check_rate == 20.0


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
    # Nothing was actuated or even claimed by a refused goal.
    assert all(values == VENTED for _, values in segment.commands)
    assert segment.claims == [] and segment.holder == ''


def test_no_goal_before_geometry(ros):
    node = ros.make(Learner, FAST)
    segment = StaticSegment(ros, geometry=False)
    assert not segment.send_goal().accepted
    assert 'no geometry from the estimator yet' in node._last_rejection
    assert segment.models == []  # no model before a geometry: the controller would misuse it
    assert segment.claims == []


def test_a_goal_is_refused_when_the_driver_refuses_the_claim(ros):
    node = ros.make(Learner, FAST)
    segment = StaticSegment(ros)
    segment.give_to(CONTROLLER)
    assert ros.spin_until(lambda: node.actuation.owner == CONTROLLER, 3.0)
    # /diagnostics says a goal would be refused now, and why.
    values = segment.wait_status(lambda v: 'held by' in v['not_ready'])
    assert values['ready'] == 'false'
    assert values['not_ready'] == f'the actuators are held by {CONTROLLER} ({OWNER})'
    assert not segment.send_goal().accepted
    # The driver decided, and its reason is the rejection's.
    assert segment.claims == [(node.get_fully_qualified_name(), True)]
    assert node._last_rejection == (
        f'the driver did not grant the actuators: held by {CONTROLLER}')
    assert segment.holder == CONTROLLER and not node.actuation.holding
    assert all(values == VENTED for _, values in segment.commands)
    assert not node._busy
    # Once the controller lets go, the next goal is granted and runs.
    segment.give_to('')
    handle = segment.send_goal(actuators=[3], pressures=[20.0 * PSI])
    assert handle.accepted
    assert segment.result(handle).status == GoalStatus.STATUS_SUCCEEDED


def test_a_goal_is_refused_without_a_driver_to_grant_the_actuators(ros):
    # Also the learner that has not found the driver's claim service yet (a goal sent the moment
    # it started): it says so on /diagnostics, refuses without claiming, and is asked again.
    node = ros.make(Learner, FAST)
    segment = StaticSegment(ros, claims=False)
    reason = f'no driver serves {SEG.claim} yet: is the driver running?'
    values = segment.wait_status(lambda v: v['not_ready'] == reason)
    assert values['ready'] == 'false'
    assert not segment.send_goal().accepted
    assert node._last_rejection == reason
    assert segment.claims == [] and segment.commands == []


def test_a_short_sequence_learns_and_publishes_the_model(ros):
    node = ros.make(Learner, FAST)
    assert node.params.values.settings.criteria.creep_time == 0.045
    segment = StaticSegment(ros)
    me = node.get_fully_qualified_name()
    assert ros.spin_until(lambda: segment.models, 3.0)
    configured = segment.models[-1]
    assert configured.stiffness_source == SegmentModel.CONFIGURED
    assert configured.bending_stiffness == pytest.approx(0.060)
    assert configured.radius == R and configured.length == L
    handle = segment.send_goal(actuators=[4, 1], pressures=[18.5 * PSI, 22.0 * PSI])
    assert handle.accepted
    # A second goal while one runs is refused, without asking the driver.
    other = segment.client.send_goal_async(LearnStiffness.Goal())
    assert ros.spin_until(other.done, 5.0)
    assert not other.result().accepted
    assert f'another {LEARN_STIFFNESS} goal is running' in node._last_rejection
    response = segment.result(handle)
    result = response.result
    assert response.status == GoalStatus.STATUS_SUCCEEDED, result.message
    assert result.success
    assert [f.step for f in segment.feedback] == [1, 2, 3, 4]
    assert [f.actuator for f in segment.feedback] == [4, 4, 1, 1]
    assert all(f.total_steps == 4 and f.accepted for f in segment.feedback)
    # The stand-in bends exactly by 2019 Eq 2, so every sample is the true K_b (the measured
    # pressure is within the regulator's settle, the extrapolated bend is the equilibrium).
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
    assert ros.spin_until(lambda: segment.owner[-1:] == [''] and segment.holder == '', 2.0)
    assert segment.claims == [(me, True), (me, False)]
    assert segment.owner == ['', me, '']
    assert segment.commands[-1][1] == VENTED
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
    assert any(values != VENTED for _, values in segment.commands)
    cancel = handle.cancel_goal_async()
    asked = time.monotonic()
    assert ros.spin_until(cancel.done, 3.0)
    response = segment.result(handle)
    assert response.status == GoalStatus.STATUS_CANCELED
    assert response.result.message.startswith('canceled after 2 of 12 steps; vented')
    after = [(t, v) for t, v in segment.commands if t >= asked]
    vents = [i for i, (_, v) in enumerate(after) if v == VENTED]
    assert vents, 'no vent after the cancel'
    # The vent comes within one 0.1 s control period of the request, and nothing but vents
    # follows it (a re-published step command already in flight may precede it).
    assert after[vents[0]][0] - asked < 0.1
    assert all(v == VENTED for _, v in after[vents[0]:])
    assert ros.spin_until(lambda: segment.holder == '' and segment.owner[-1:] == [''], 2.0)
    assert node._busy is False


def test_stale_readings_abort_and_vent(ros):
    ros.make(Learner, {**FAST, 'stale_timeout': 0.2})
    segment = StaticSegment(ros)
    handle = segment.send_goal()
    assert handle.accepted
    assert ros.spin_until(lambda: len(segment.feedback) >= 1, 20.0)
    segment.alive = False  # the driver goes away
    response = segment.result(handle, timeout=5.0)
    assert response.status == GoalStatus.STATUS_ABORTED
    assert f'stale readings: no {PRESSURE_MEASURED} for' in response.result.message
    assert 'vented' in response.result.message
    # The vent may still be on its way when the result arrives; the release follows it.
    assert ros.spin_until(lambda: segment.commands[-1][1] == VENTED, 1.0)
    assert ros.spin_until(lambda: segment.holder == '', 2.0)


def test_the_goal_aborts_when_the_driver_takes_the_actuators_away(ros):
    node = ros.make(Learner, FAST)
    segment = StaticSegment(ros)
    handle = segment.send_goal()
    assert handle.accepted
    assert ros.spin_until(lambda: len(segment.feedback) >= 1, 20.0)
    assert node.actuation.holding and max(segment.command) > 0.0
    # The controller is given the segment (the driver vents it on the grant).
    segment.give_to(CONTROLLER)
    response = segment.result(handle, timeout=5.0)
    assert response.status == GoalStatus.STATUS_ABORTED
    assert response.result.message == (
        f'aborted after 1 of 12 steps: the driver gave the actuators of {SEG.label} to '
        f'{CONTROLLER}; vented, model unchanged')
    assert not node.actuation.holding and not node._busy
    # The learner sends nothing more: no command after the loss (those it had sent before it
    # heard of it may land after the grant's vent), and no release of what it no longer holds.
    sent = node.actuation.commands_sent
    assert ros.spin_until(lambda: len(segment.commands) == sent, 2.0)
    ros.spin_for(0.5)  # five watchdog feed periods: a learner still commanding would show
    assert node.actuation.commands_sent == sent and len(segment.commands) == sent
    assert segment.holder == CONTROLLER
    assert (node.get_fully_qualified_name(), False) not in segment.claims
    # The model is unchanged, and once the controller lets go a new goal can run.
    assert segment.models[-1].stiffness_source == SegmentModel.CONFIGURED
    segment.give_to('')
    handle = segment.send_goal(actuators=[2], pressures=[20.0 * PSI])
    assert handle.accepted
    assert segment.result(handle).status == GoalStatus.STATUS_SUCCEEDED


def test_readiness_on_diagnostics(ros):
    node = ros.make(Learner, FAST)
    segment = StaticSegment(ros, geometry=False)
    values = segment.wait_status(lambda v: 'no geometry' in v['not_ready'])
    assert values['ready'] == 'false'
    assert level_of(segment.learner_status()) == Level.WARN
    assert segment.learner_status().message.startswith('not ready: no geometry')
    assert values['stiffness_source'] == 'configured' and values['holding'] == 'false'
    segment.publish_geometry()
    values = segment.wait_status(lambda v: parse_bool(v['ready']))
    assert values['not_ready'] == '' and segment.learner_status().message == 'ready'
    assert level_of(segment.learner_status()) == Level.OK
    assert float(values['bending_stiffness']) == pytest.approx(0.060)
    # While a goal runs: not ready (another goal would be refused), holding the actuators.
    handle = segment.send_goal()
    assert handle.accepted
    values = segment.wait_status(lambda v: v['holding'] == 'true')
    assert values['ready'] == 'false'
    assert values['not_ready'] == f'another {LEARN_STIFFNESS} goal is running'
    assert values['owner'] == node.get_fully_qualified_name()
    assert values['state'].startswith('learning: ')
    assert level_of(segment.learner_status()) == Level.OK
    assert segment.learner_status().message == values['state']
    cancel = handle.cancel_goal_async()
    assert ros.spin_until(cancel.done, 3.0)
    assert segment.result(handle).status == GoalStatus.STATUS_CANCELED
    handle = segment.send_goal(actuators=[1], pressures=[20.0 * PSI])
    assert segment.result(handle).status == GoalStatus.STATUS_SUCCEEDED
    values = segment.wait_status(lambda v: v['stiffness_source'] == 'learned')
    assert values['ready'] == 'true' and values['holding'] == 'false'
    assert values['stiffness_samples'] == '1'
    assert float(values['bending_stiffness']) == pytest.approx(TRUE_KB, rel=0.01)
    assert values['last_result'].startswith('K_b = ')
    # The driver goes away: not ready, because the readings are stale.
    segment.alive = False
    values = segment.wait_status(lambda v: PRESSURE_MEASURED in v['not_ready'])
    assert values['ready'] == 'false'


def test_the_streams_wake_the_learner_only_while_a_goal_runs(ros):
    # Idle, curvature and pressures are taken when the readiness is asked for (skin_ros.gate):
    # ready all the same; from the grant to the goal's end every sample wakes the node.
    node = ros.make(Learner, FAST)
    segment = StaticSegment(ros)
    values = segment.wait_status(lambda v: parse_bool(v['ready']))
    assert values['not_ready'] == '' and not node._streams.is_open
    handle = segment.send_goal(actuators=[1], pressures=[20.0 * PSI])
    assert handle.accepted and node._streams.is_open
    assert segment.result(handle).status == GoalStatus.STATUS_SUCCEEDED
    assert ros.spin_until(lambda: not node._streams.is_open, 3.0)
    values = segment.wait_status(lambda v: v['stiffness_source'] == 'learned')
    assert values['ready'] == 'true'


def test_timeouts_run_on_the_ros_clock(ros):
    # use_sim_time: /clock runs at half the wall rate. A step whose curvature the estimator
    # withholds times out after settle_timeout s of sim time, i.e. 2 s of wall time.
    node = ros.make(Learner, {**FAST, 'use_sim_time': True})
    segment = StaticSegment(ros, sim_clock=(1000.0, 0.005))
    assert ros.spin_until(lambda: node._now() >= 1000.0, 3.0)
    handle = segment.send_goal(actuators=[3], pressures=[20.0 * PSI], settle_timeout=1.0)
    assert handle.accepted
    accepted_at = segment.now
    segment.curvature = False
    response = segment.result(handle, timeout=10.0)
    (feedback,) = segment.feedback
    assert feedback.note.startswith('did not settle within 1 s: no curvature for ')
    assert feedback.note.endswith(': the estimator withholds it (see /diagnostics)')
    assert response.status == GoalStatus.STATUS_ABORTED
    # On the wall clock the step would have ended after 0.5 s of sim time.
    assert segment.now - accepted_at > 0.9


def test_shutdown_mid_goal_vents_releases_and_aborts(ros):
    node = ros.make(Learner, FAST)
    segment = StaticSegment(ros)
    me = node.get_fully_qualified_name()
    handle = segment.send_goal()
    assert handle.accepted
    assert ros.spin_until(lambda: len(segment.feedback) >= 1 and max(segment.command) > 0.0,
                          20.0)
    node.shutdown()  # what the runner calls on SIGINT or SIGTERM, before destroying the node
    sent = node.actuation.commands_sent
    assert ros.spin_until(lambda: len(segment.commands) == sent and segment.holder == '', 2.0)
    assert segment.commands[-1][1] == VENTED  # the learner's own last command vents
    assert segment.claims == [(me, True), (me, False)]
    response = segment.result(handle, timeout=5.0)
    assert response.status == GoalStatus.STATUS_ABORTED
    assert response.result.message == ('aborted after 1 of 12 steps: the learner is shutting '
                                       'down; vented, model unchanged')
    # A second call (the fixture's) sends nothing.
    node.shutdown()
    assert node.actuation.commands_sent == sent
