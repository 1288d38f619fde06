"""Tier 2: the controller node in this process against stand-ins for driver, estimator, learner."""

from __future__ import annotations

import math
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
import pytest
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from skin_control.controller import Controller
from skin_interfaces.msg import SegmentModel
from skin_interfaces.srv import ClaimActuation
from skin_model import defaults
from skin_model.control import feedforward_pressures
from skin_model.segment_model import Geometry, Model, Stiffness, StiffnessSource
from skin_ros.diagnostics import Level, level_of, status_values
from skin_ros.messages import curvature_message, model_message
from skin_ros.names import (
    CONTROLLER,
    CONTROLLER_ENABLE,
    CONTROLLER_ERROR,
    CONTROLLER_FEEDFORWARD,
    CURVATURE_REFERENCE,
    DIAGNOSTICS,
    SegmentNames,
    status_name,
)
from skin_ros.parameter_spec import ParameterError
from skin_ros.qos import LATCHED_QOS
from skin_testing.fixtures import open_ros, set_parameter, StandInDriver

ros = pytest.fixture(open_ros, name='ros')
SEG = SegmentNames('skin', 'seg0')
R, L = 0.0175, 0.100
SURFACES = defaults.paper_skin().actuators
LEARNER = SEG.node('learner')
MAX = defaults.MAX_PRESSURE


class Segment:
    """Estimator and learner stand-ins: curvature, references and the latched model."""

    def __init__(self, ros, claims=True):
        node = ros.helper
        self.ros = ros
        self.driver = StandInDriver(ros, claims=claims)
        self.curvature_pub = node.create_publisher(Vector3Stamped, SEG.curvature, 10)
        self.reference_pub = node.create_publisher(Vector3Stamped, SEG.curvature_reference,
                                                   10)
        self.model_pub = node.create_publisher(SegmentModel, SEG.model, LATCHED_QOS)
        self.errors = []
        self.feedforward = []
        self.diagnostics = []
        node.create_subscription(Vector3Stamped, SEG.controller(CONTROLLER_ERROR),
                                 self.errors.append, 10)
        node.create_subscription(Float64MultiArray, SEG.controller(CONTROLLER_FEEDFORWARD),
                                 lambda m: self.feedforward.append(list(m.data)), 10)
        node.create_subscription(DiagnosticArray, DIAGNOSTICS, self.diagnostics.append, 10)
        self.enable_client = node.create_client(SetBool, SEG.controller(CONTROLLER_ENABLE))
        self.curvature = (0.0, 0.0)
        self.feeding = True
        node.create_timer(0.01, self._feed)

    def _feed(self):
        if self.feeding:
            self.curvature_pub.publish(vector(*self.curvature))

    def model(self, stiffness=0.065, radius=R, length=L):
        self.model_pub.publish(model(stiffness, radius=radius, length=length))

    def reference(self, kx, ky):
        self.reference_pub.publish(vector(kx, ky))

    def enable(self, on=True):
        assert self.ros.spin_until(self.enable_client.service_is_ready, 5.0)
        future = self.enable_client.call_async(SetBool.Request(data=on))
        assert self.ros.spin_until(future.done, 5.0)
        return future.result()

    def status(self):
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == status_name(CONTROLLER, SEG.label):
                    return status
        return None

    def commands_after(self, mark):
        return [c for _, c in self.driver.commands[mark:]]


def vector(kx, ky):
    return curvature_message(Time(), SEG.frame, (kx, ky))


def model(stiffness, source=StiffnessSource.CONFIGURED, radius=R, length=L):
    return model_message(Model(Geometry(radius, length, (length,) * 4, 0.0),
                               Stiffness(stiffness, source=source)), Time(), SEG.frame)


def start(ros, claims=True, **params):
    segment = Segment(ros, claims)
    controller = ros.make(Controller, params, namespace=SEG.namespace)
    return segment, controller


def ready(ros, segment, controller, reference=(1.0, 0.0)):
    segment.model()
    segment.reference(*reference)
    assert ros.spin_until(lambda: controller.law.model is not None
                          and controller.reference is not None
                          and controller.curvature is not None, 5.0)


def test_enable_is_refused_with_a_reason_until_everything_is_there(ros):
    segment, controller = start(ros, mode='ff_fb')
    ros.spin_for(0.2)
    response = segment.enable()
    assert not response.success and f'no model on {SEG.model} yet' in response.message
    segment.model()
    assert ros.spin_until(lambda: controller.law.model is not None, 5.0)
    response = segment.enable()
    assert not response.success and f'no {CURVATURE_REFERENCE} yet' in response.message
    segment.reference(1.0, 0.0)
    segment.driver.give_to(LEARNER)
    assert ros.spin_until(lambda: controller.actuation.owner == LEARNER, 5.0)
    response = segment.enable()
    assert not response.success and f'held by {LEARNER}' in response.message
    assert 'the driver did not grant the actuators' in response.message
    assert segment.driver.claims == [(SEG.node(CONTROLLER), True)]
    segment.driver.give_to('')
    assert ros.spin_until(lambda: controller.actuation.owner == '', 5.0)
    response = segment.enable()
    assert response.success, response.message
    assert segment.driver.claims == [(SEG.node(CONTROLLER), True)] * 2


def test_enable_waits_until_the_driver_is_discovered(ros):
    """
    Regression: a controller enabled the moment it started answered "no driver serves ...: is the
    driver running?" while the driver ran, and said it was ready: finding the driver's claim
    service takes discovery a moment. Not found yet is a readiness condition, asked again.
    """
    segment, controller = start(ros, claims=False, mode='ff')
    ready(ros, segment, controller)
    response = segment.enable()
    assert not response.success
    assert response.message == (f'not enabled: no driver serves {SEG.claim} yet: '
                                'is the driver running?')
    mark = len(segment.diagnostics)
    assert ros.spin_until(lambda: len(segment.diagnostics) > mark and segment.status(), 3.0)
    values = status_values(segment.status())
    assert values['ready'] == 'false'
    assert values['not_ready'] == f'no driver serves {SEG.claim} yet: is the driver running?'
    assert segment.driver.commands == []
    # The driver's claim service appears: the next enable is granted.
    ros.helper.create_service(ClaimActuation, SEG.claim, segment.driver._on_claim)
    assert ros.spin_until(controller.actuation.driver_serves, 5.0)
    response = segment.enable()
    assert response.success, response.message


def test_feedforward_commands_the_model_and_outputs_are_published(ros):
    segment, controller = start(ros, mode='ff')
    ready(ros, segment, controller, reference=(1.2, -0.4))
    assert segment.enable().success
    mark = len(segment.driver.commands)
    assert ros.spin_until(lambda: len(segment.commands_after(mark)) > 3, 3.0)
    expected = feedforward_pressures(1.2, -0.4, 0.065, R, L, SURFACES)
    assert segment.commands_after(mark)[-1] == pytest.approx(expected)
    assert ros.spin_until(lambda: segment.errors and segment.feedforward, 2.0)
    assert segment.feedforward[-1] == pytest.approx(expected)
    # A new model is taken without restarting.
    segment.model(stiffness=0.105)
    stiffer = feedforward_pressures(1.2, -0.4, 0.105, R, L, SURFACES)
    assert ros.spin_until(lambda: segment.driver.commands[-1][1] == pytest.approx(stiffer), 3.0)


def test_a_reference_step_is_commanded_on_the_next_sample_not_the_next_period(ros):
    segment, controller = start(ros, mode='ff', rate=1.0)  # a period of 1 s, samples at 100 Hz
    periods = []  # (monotonic s, feedforward Pa): one per period
    ros.helper.create_subscription(Float64MultiArray, SEG.controller(CONTROLLER_FEEDFORWARD),
                                   lambda m: periods.append((time.monotonic(), list(m.data))),
                                   10)
    ready(ros, segment, controller, reference=(0.5, 0.0))
    assert segment.enable().success
    # Two periods on the held reference (the first sample, then half a period early).
    assert ros.spin_until(lambda: len(periods) >= 2, 3.0)
    second = periods[1][0]
    segment.reference(1.0, 0.0)
    stepped = feedforward_pressures(1.0, 0.0, 0.065, R, L, SURFACES)
    assert ros.spin_until(lambda: len(periods) >= 3, 3.0)
    # The grid's next period is a whole period after the second: this one is the step's own.
    when, feedforward = periods[2]
    assert feedforward == pytest.approx(stepped)
    assert when - second < 0.9, f'the step waited {when - second:.2f} s for the grid'
    assert segment.driver.commands[-1][1] == pytest.approx(stepped)


def test_a_period_the_check_runs_takes_the_sample_already_queued(ros):
    """
    Regression (the 3-minute soak): with a cycle's /clock taken before its curvature, the
    periodic check ran a period on the sample before while the new one waited in the queue, so
    its command came 10-15 ms after that sample and the new sample was skipped. The check now
    takes what is queued first.
    """
    segment, controller = start(ros, mode='ff')
    ready(ros, segment, controller)
    assert segment.enable().success
    assert ros.spin_until(lambda: len(segment.errors) > 3, 3.0)
    # The controller off the executor: a sample it has not been handed waits in its queue,
    # and only the check (called here as its timer would) can find it there.
    ros.executor.remove_node(controller)
    try:
        segment.feeding = False
        queued = vector(0.4, 0.0)
        queued.header.stamp.sec = 4242
        segment.curvature_pub.publish(queued)

        def commanded_from_it() -> bool:
            controller._tick()
            return any(e.header.stamp.sec == 4242 for e in segment.errors)

        assert ros.spin_until(commanded_from_it, 3.0)
        assert controller.curvature[:2] == pytest.approx((0.4, 0.0))
    finally:
        ros.executor.add_node(controller)


def test_a_restarted_learners_configured_model_does_not_replace_the_learned_stiffness(ros):
    """
    Regression: a learner restarted after learning republishes the configured K_b, and the
    controller took it: ff_fb's pressure fell ~1 psi and its error rose past 0.15 1/m
    (test_reliability_process_graph's reference-kill row, which failed on it now and then).
    """
    segment, controller = start(ros, mode='ff')
    ready(ros, segment, controller)

    def publish(stiffness, source, radius=R):
        segment.model_pub.publish(model(stiffness, source, radius=radius))

    def held(stiffness, radius=R):
        model = controller.law.model
        return model is not None and model.bending_stiffness == pytest.approx(stiffness) \
            and model.radius == pytest.approx(radius)

    publish(0.066, StiffnessSource.LEARNED)
    assert ros.spin_until(lambda: held(0.066), 5.0)
    publish(0.060, StiffnessSource.CONFIGURED, radius=0.018)  # the restarted learner's
    assert ros.spin_until(lambda: held(0.066, radius=0.018), 5.0)  # its geometry, learned K_b
    assert controller.segment_model.stiffness.source == StiffnessSource.LEARNED
    publish(0.070, StiffnessSource.LEARNED)  # learning again changes it
    assert ros.spin_until(lambda: held(0.070), 5.0)


def test_fixed_stiffness_uses_the_generalized_60_by_default(ros):
    segment, controller = start(ros, mode='ff', stiffness_source='fixed')
    ready(ros, segment, controller)
    assert controller.law.model.bending_stiffness == pytest.approx(0.060)


@pytest.mark.parametrize('bad', [(math.nan, 0.0), (0.0, math.inf), (1e300, 0.0), (-80.0, 0.0)])
def test_bad_references_are_refused_and_the_last_good_one_kept(ros, bad):
    segment, controller = start(ros, mode='ff')
    ready(ros, segment, controller, reference=(0.8, 0.0))
    assert segment.enable().success
    segment.reference(*bad)
    assert ros.spin_until(lambda: controller.refusals.total > 0, 3.0)
    assert controller.reference == (0.8, 0.0)
    assert f'{CURVATURE_REFERENCE} refused' in controller.refusals.last
    assert '1/m' in controller.refusals.last
    expected = feedforward_pressures(0.8, 0.0, 0.065, R, L, SURFACES)
    mark = len(segment.driver.commands)
    assert ros.spin_until(lambda: len(segment.commands_after(mark)) > 2, 2.0)
    commands = segment.commands_after(mark)
    assert all(c == pytest.approx(expected) for c in commands), \
        (f'expected {expected}, got {[c for c in commands if c != pytest.approx(expected)][:3]}'
         f' (stale: {controller.stale})')


def test_references_flipping_sign_every_cycle_stay_in_bounds(ros):
    segment, controller = start(ros, mode='ff_fb', rate=50.0)
    ready(ros, segment, controller)
    assert segment.enable().success
    for index in range(100):
        sign = 1.0 if index % 2 else -1.0
        segment.reference(sign * 5.0, -sign * 5.0)  # beyond reach: clamped, then bounded
        segment.curvature = (-sign * 2.0, sign * 2.0)
        ros.spin_for(0.02)
    values = [p for _, c in segment.driver.commands for p in c]
    assert len(values) > 100 and all(0.0 <= p <= MAX for p in values)
    assert controller._clamped > 0


def test_stale_curvature_vents_and_control_resumes(ros):
    increment = 0.75 * 6894.757  # one period of Eq 8 at a 1 1/m error
    segment, controller = start(ros, mode='fb', stale_after=0.2)
    ready(ros, segment, controller)
    assert segment.enable().success
    # The PD integrates the 1 1/m error: several increments, well above one.
    assert ros.spin_until(lambda: segment.driver.commands
                          and max(segment.driver.commands[-1][1]) > 5 * increment, 5.0)
    segment.feeding = False
    assert ros.spin_until(lambda: controller.stale, 2.0)
    assert ros.spin_until(lambda: segment.driver.commands[-1][1] == [0.0] * 4, 1.0)
    assert ros.spin_until(lambda: (s := segment.status()) is not None
                          and level_of(s) is Level.ERROR and 'stale' in s.message, 3.0)
    mark = len(segment.driver.commands)
    segment.feeding = True
    assert ros.spin_until(lambda: not controller.stale, 2.0)
    assert ros.spin_until(lambda: any(max(c) > 0.0 for c in segment.commands_after(mark)), 2.0)
    # No PD state crossed the gap: control starts again from one increment, no spike. (1.5:
    # the first period after the gap may run late on a busy machine.)
    first = next(c for c in segment.commands_after(mark) if max(c) > 0.0)
    assert max(first) <= 1.5 * increment


def test_disable_releases_and_a_taken_claim_disables(ros):
    segment, controller = start(ros, mode='ff')
    ready(ros, segment, controller)
    assert segment.enable().success
    assert ros.spin_until(lambda: controller.actuation.owner == controller.actuation.me, 3.0)
    response = segment.enable(False)
    assert response.success and 'released' in response.message
    assert ros.spin_until(lambda: segment.driver.claims[-1] == (SEG.node(CONTROLLER), False),
                          2.0)
    # The vent is a topic and the release a service: either may arrive first.
    assert ros.spin_until(lambda: segment.driver.commands[-1][1] == [0.0] * 4, 2.0)
    assert segment.enable().success
    assert ros.spin_until(lambda: controller.actuation.owner == controller.actuation.me, 3.0)
    segment.driver.give_to(LEARNER)  # e.g. the driver restarted and granted anew
    assert ros.spin_until(lambda: not controller.enabled, 3.0)
    assert ros.spin_until(lambda: (s := segment.status()) is not None
                          and s.message.startswith('disabled: the driver gave'), 3.0)
    assert status_values(segment.status())['enabled'] == 'false'


def test_parameters_are_checked_and_mode_changes_at_run_time(ros):
    with pytest.raises(ParameterError, match='mode: expected one of ff, fb, ff_fb'):
        ros.make(Controller, {'mode': 'pid'})
    with pytest.raises(ParameterError, match=r'kp: must lie in \[0, 1e\+06\] Pa per 1/m'):
        ros.make(Controller, {'kp': -1.0})
    segment, controller = start(ros, mode='ff')
    assert set_parameter(controller, 'mode', 'fb').successful
    assert controller.law.mode == 'fb'
    result = set_parameter(controller, 'rate', 0.0)
    assert not result.successful and 'rate' in result.reason


def test_measured_pressures_are_taken_only_while_adapting(ros):
    """Only adaptation reads pressure/measured: the node subscribes while adapt is on."""
    segment, controller = start(ros, mode='ff_fb')
    topic = SEG.pressure_measured
    measured = ros.helper.create_publisher(Float64MultiArray, topic, 10)

    def own():
        return [s for s in controller.subscriptions if s.topic_name == topic]

    assert own() == []
    assert set_parameter(controller, 'adapt', True).successful
    assert len(own()) == 1
    assert ros.spin_until(lambda: measured.get_subscription_count() == 1, 5.0)
    measured.publish(Float64MultiArray(data=[1000.0, 2000.0, 3000.0, 4000.0]))
    assert ros.spin_until(lambda: controller.pressures == [1000.0, 2000.0, 3000.0, 4000.0], 5.0)
    assert set_parameter(controller, 'adapt', False).successful
    assert own() == [] and controller.pressures is None
    assert ros.spin_until(lambda: measured.get_subscription_count() == 0, 5.0)


def test_curvature_before_the_first_clock_is_not_taken_as_stale(ros):
    """
    Regression: on use_sim_time a controller timed the curvature that came before its first
    /clock at 0 and, enabled once the clock ran (at 10.34 s), refused: "curvature is stale
    (10.34 s old)" with fresh samples flowing (test_rod_graph under make test). Such a sample
    is not timed: the curvature has not arrived *yet*, which the caller asks again.
    """
    from rosgraph_msgs.msg import Clock

    segment, controller = start(ros, mode='ff', use_sim_time=True)
    segment.model()
    segment.reference(1.0, 0.0)
    ros.spin_for(0.5)
    assert controller.curvature is None
    response = segment.enable()
    assert not response.success
    assert response.message == 'not enabled: no curvature from the estimator yet'
    clock = ros.helper.create_publisher(Clock, '/clock', 10)
    tick = Clock()
    tick.clock.sec = 10
    clock.publish(tick)
    assert ros.spin_until(lambda: controller.curvature is not None, 5.0)
    assert controller._curvature_age() < 1.0


def test_on_sim_time_a_sample_before_its_clock_runs_its_period_at_its_stamp(ros):
    """
    Regression (the 30-minute soak): on sim time a sample the executor handed over before its
    cycle's /clock was timed by the clock before, read a period early, was not due and was
    skipped (one sample in eight), and the check then ran a period on the sample before. A
    sample's time on the plant's clock is its stamp.
    """
    from rosgraph_msgs.msg import Clock

    segment, controller = start(ros, mode='ff', use_sim_time=True, rate=100.0)
    segment.feeding = False
    clock = ros.helper.create_publisher(Clock, '/clock', 10)

    def cycle(ms, with_clock=True):
        if with_clock:
            tick = Clock()
            tick.clock.sec, tick.clock.nanosec = 10, ms * 1_000_000
            clock.publish(tick)
            assert ros.spin_until(
                lambda: controller.get_clock().now().nanoseconds == 10**10 + ms * 10**6, 5.0)
        sample = vector(0.2, 0.0)
        sample.header.stamp.sec, sample.header.stamp.nanosec = 10, ms * 1_000_000
        segment.curvature_pub.publish(sample)

    def answered(ms):
        return any(e.header.stamp.sec == 10 and e.header.stamp.nanosec == ms * 1_000_000
                   for e in segment.errors)

    cycle(0)
    segment.model()
    segment.reference(1.0, 0.0)
    assert ros.spin_until(lambda: controller.curvature is not None
                          and controller.law.model is not None
                          and controller.reference is not None, 5.0)
    assert segment.enable().success
    cycle(10)
    assert ros.spin_until(lambda: answered(10), 5.0)
    # The next cycle's sample comes before its /clock: its own period, at its own time.
    cycle(20, with_clock=False)
    assert ros.spin_until(lambda: answered(20), 5.0)
    assert [e.header.stamp.nanosec // 1_000_000 for e in segment.errors
            if e.header.stamp.sec == 10].count(10) == 1


def test_a_disabled_controller_is_woken_by_no_stream_and_still_knows_its_readiness(ros):
    """
    Issue 27: disabled, the 100 Hz curvature and the references wake the node not once (their
    gate is closed, the timer stopped); it still reports ready from the newest queued samples,
    and stale when the estimator stops. Enabled, every sample is taken as it comes.
    """
    segment, controller = start(ros, mode='ff')
    delivered = []
    handle = controller._curvature_subscription.callback
    controller._curvature_subscription.callback = lambda m: (delivered.append(m), handle(m))
    segment.model()
    segment.reference(1.0, 0.0)
    mark = len(segment.diagnostics)
    assert ros.spin_until(lambda: len(segment.diagnostics) > mark + 1, 5.0)
    assert delivered == [] and controller._timer.is_canceled()
    values = status_values(segment.status())
    assert values['ready'] == 'true', values
    assert controller.curvature == (0.0, 0.0) and controller.reference == (1.0, 0.0)
    # Enabled: each sample as it comes, the timer running.
    assert segment.enable().success
    ros.spin_for(0.5)
    assert len(delivered) >= 30 and not controller._timer.is_canceled()
    assert segment.enable(False).success
    ros.spin_for(0.1)
    taken = len(delivered)
    ros.spin_for(0.5)
    assert len(delivered) == taken and controller._timer.is_canceled()
    # The estimator stops: its last sample, queued, ages into a stale one on diagnostics.
    segment.feeding = False
    stale_after = controller.settings.values.stale_after
    mark = len(segment.diagnostics)
    assert ros.spin_until(lambda: len(segment.diagnostics) > mark and status_values(
        segment.status()).get('not_ready', '').startswith('curvature is stale'),
        stale_after + 3.0), status_values(segment.status())
    response = segment.enable()
    assert not response.success and 'curvature is stale' in response.message
