"""
The learner node: the learn_stiffness action (2019 §V-B) and the segment's control model.

The sequence itself is ``skin_model.learning.LearningSequence``; this node feeds it curvature,
measured pressures and ticks on the node's ROS clock (``use_sim_time`` works), sends the command
it holds through the actuation client, and turns its events into feedback, the result, the latched
``model`` and /diagnostics. The driver arbitrates the actuators (docs/design.md §3): a goal is
accepted only once the driver has granted them, they are released however the goal ends, and a goal
whose actuators the driver takes back aborts at once.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math

from geometry_msgs.msg import Vector3Stamped
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray

from skin_interfaces.action import LearnStiffness
from skin_interfaces.msg import SegmentGeometry, SegmentModel
from skin_model.learning import (
    Event,
    Finished,
    GoalError,
    LearningResult,
    LearningSequence,
    Outcome,
    plan_steps,
    Readings,
    RestIncomplete,
    Resting,
    same_segment,
    settle_timeout,
    StepFinished,
    StepStarted,
)
from skin_model.segment_model import Geometry, Model, Stiffness, StiffnessSource
from skin_model.units import PSI
from skin_ros.actuation import ActuationClient
from skin_ros.arrays import ACTUATOR_LABEL, array_values, nanoseconds_of
from skin_ros.declarations.learner_parameters import LearnerParameters
from skin_ros.diagnostics import (
    DiagnosticsPublisher,
    Level,
    printable,
    Readiness,
    Status,
    subject_name,
)
from skin_ros.gate import take_queued
from skin_ros.messages import curvature_values, geometry_of, model_message
from skin_ros.names import (
    CURVATURE,
    DIAGNOSTICS,
    GEOMETRY,
    LEARN_STIFFNESS,
    MODEL,
    OWNER,
    PRESSURE_MEASURED,
)
from skin_ros.params import ParameterTable
from skin_ros.qos import LATCHED_QOS, STREAM_QOS
from skin_ros.runner import run, SkinNode
from skin_ros.sample_time import SampleTime
from skin_ros.segment import segment_context


@dataclass
class _Goal:
    """The running goal: its handle, its sequence and the Future its coroutine awaits."""

    handle: ServerGoalHandle
    sequence: LearningSequence
    done: Future


class Learner(SkinNode):
    GATE_CLOCK_WHILE_IDLE = True  # /clock, too, is taken only while a goal runs

    def __init__(self, **kwargs: object) -> None:
        super().__init__('learner', **kwargs)
        self.params = ParameterTable(self, LearnerParameters, on_change=self._on_parameters)
        values = self.params.values
        self.segment = segment_context(self, values)
        topic = self.segment.topic
        self.actuation = ActuationClient(self, self.segment, on_lost=self._on_lost)
        self.model_pub = self.create_publisher(SegmentModel, topic(MODEL), LATCHED_QOS)
        self.curvature_topic = self.resolve_topic_name(topic(CURVATURE))
        # The two 100 Hz streams wake the node only while a goal needs them (the gate is open
        # from the grant to the goal's end); idle, their newest samples are taken when the
        # readiness is asked for, and an idle learner costs next to nothing.
        self._streams = self.idle_gate
        self._curvature_subscription = self.create_subscription(
            Vector3Stamped, topic(CURVATURE), self._on_curvature, STREAM_QOS,
            callback_group=self._streams)
        self._pressure_subscription = self.create_subscription(
            Float64MultiArray, topic(PRESSURE_MEASURED), self._on_pressure,
            STREAM_QOS, callback_group=self._streams)
        #: Samples are timed by the stream they came in, not by when they are handled: a
        #: learner that falls behind judges settling on the same times, and so does a replay.
        self.sample_time = SampleTime(self)
        self.create_subscription(SegmentGeometry, topic(GEOMETRY), self._on_geometry,
                                 LATCHED_QOS)
        self._server = ActionServer(
            self,
            LearnStiffness,
            topic(LEARN_STIFFNESS),
            # rclpy would swallow an exception of the goal's coroutine: it stops the node.
            execute_callback=self.fail_on_exception(LEARN_STIFFNESS, self._execute),
            goal_callback=self._on_goal,
            cancel_callback=self._on_cancel,
            # The goal callback awaits the driver's grant and the goal runs as a coroutine
            # awaiting its sequence: cancel requests and the stream callbacks must run meanwhile,
            # which a mutually exclusive group would block.
            callback_group=ReentrantCallbackGroup(),
        )
        # Runs only while a goal runs: an idle learner has nothing to check.
        self._check_timer = self.create_timer(1.0 / values.check_rate, self._on_check,
                                              autostart=False)
        self._diagnostics = DiagnosticsPublisher(self, self._statuses)

        #: The streams as last heard, on the ROS clock: goals need them fresh.
        self.readings = Readings()
        self.geometry: Geometry | None = None
        self.learned: Stiffness | None = None
        self.learned_at: Geometry | None = None
        self._busy = False  # a goal is being claimed for, accepted or running
        self._goal: _Goal | None = None
        self._closing = False  # shutdown() ran: the node is going away
        self._state = 'idle'
        self._last_rejection = ''
        self._last_result = ''
        self.get_logger().info(
            f'segment {self.segment.label}: learn_stiffness at '
            f'{self.resolve_topic_name(topic(LEARN_STIFFNESS))}'
        )

    def _now(self) -> float:
        """Return the node's ROS clock in s (sim time under use_sim_time)."""
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_parameters(self, values: LearnerParameters) -> None:
        period = int(1e9 / values.check_rate)
        if self._check_timer.timer_period_ns != period:
            self._check_timer.timer_period_ns = period
        if self._goal is not None:
            self._goal.sequence.settings = values.settings

    # --- inputs -----------------------------------------------------------------------------
    def _on_curvature(self, msg: Vector3Stamped) -> None:
        try:
            # A bend beyond 1/r would be a stiffness sample of a broken estimate.
            kx, ky = curvature_values(msg, self.segment.spec.radius)
        except ValueError as error:
            self.refusals.refuse(CURVATURE, str(error))
            return
        # The estimator stamps each curvature with its raw sample's time; unstamped, the clock.
        stamp = nanoseconds_of(msg.header.stamp)
        now = stamp * 1e-9 if stamp else self._now()
        self.readings.note_curvature(now)
        if self._goal is not None:
            self._handle(self._goal.sequence.curvature(now, kx, ky))

    def _on_pressure(self, msg: Float64MultiArray, info: Mapping[str, int]) -> None:
        try:
            values = array_values(msg, ACTUATOR_LABEL, 4, 'Pa')
        except ValueError as error:
            self.refusals.refuse(PRESSURE_MEASURED, str(error))
            return
        arrival = self.sample_time.of(info)
        if arrival is None:
            return  # use_sim_time and no /clock yet: the sample has no time
        now = arrival.nanoseconds * 1e-9
        self.readings.note_pressures(now, values)
        if self._goal is not None:
            self._handle(self._goal.sequence.pressures(now, values))

    def _take_streams(self) -> None:
        """Hand the samples queued while the gate was closed to their callbacks now."""
        self.refresh_clock()
        if self._streams.is_open:
            return  # the executor takes them as they come
        for msg, _ in take_queued(self._curvature_subscription):
            self._on_curvature(msg)
        for msg, info in take_queued(self._pressure_subscription):
            self._on_pressure(msg, info)

    def _on_check(self) -> None:
        if self._goal is not None:
            publishing = self.count_publishers(self.curvature_topic) > 0
            self._handle(self._goal.sequence.tick(self._now(), publishing))

    def _on_lost(self, reason: str) -> None:
        # The driver vented the segment when it took the actuators back; the client sends
        # nothing more, and the goal ends here.
        if self._goal is not None:
            self._handle(self._goal.sequence.abort(self._now(), printable(reason)))

    def _on_geometry(self, msg: SegmentGeometry) -> None:
        geometry = geometry_of(msg)
        problem = geometry.problem()
        if problem:
            self.refusals.refuse(GEOMETRY, f'{problem}; the previous geometry stands')
            return
        learned_at = self.learned_at
        if self.learned is not None and learned_at is not None and not same_segment(
            learned_at.radius, learned_at.length, geometry.radius, geometry.length
        ):
            # The skin is on another segment now: what was learned belongs to the old one.
            self.get_logger().warning(
                f'geometry changed from r = {learned_at.radius * 1e3:.2f} mm, l = '
                f'{learned_at.length * 1e3:.2f} mm to r = {geometry.radius * 1e3:.2f} mm, l = '
                f'{geometry.length * 1e3:.2f} mm: back to the configured K_b'
            )
            self.learned = None
            self.learned_at = None
        self.geometry = geometry
        self._publish_model()

    # --- the sequence's outputs ---------------------------------------------------------------
    def _handle(self, events: list[Event]) -> None:
        """Turn the sequence's events into feedback, logs and the result; hold its command."""
        goal = self._goal
        if goal is None:
            return
        for event in events:
            if isinstance(event, StepStarted):
                step = event.step
                self._state = (f'learning: step {step.index} of {event.total}, actuator '
                               f'{step.actuator} at {step.pressure / PSI:.1f} psi')
            elif isinstance(event, Resting):
                self._state = (f'learning: vented after actuator {event.after}, waiting for rest'
                               f' before actuator {event.before}')
            elif isinstance(event, StepFinished):
                self._feedback(goal.handle, event)
            elif isinstance(event, RestIncomplete):
                self.get_logger().warning(event.message)
            elif isinstance(event, Finished):
                self._last_result = event.message
                self._state = 'idle'
                if event.outcome is Outcome.SUCCEEDED:
                    self.get_logger().info(f'learn_stiffness: {event.message}')
                else:
                    self.get_logger().warning(f'learn_stiffness {event.message}')
                goal.done.set_result(event)
        if self.actuation.holding and self.actuation.last_command != goal.sequence.command:
            self.actuation.command(goal.sequence.command)

    def _feedback(self, goal_handle: ServerGoalHandle, event: StepFinished) -> None:
        sample = event.sample
        feedback = LearnStiffness.Feedback()
        feedback.step = sample.step.index
        feedback.total_steps = event.total
        feedback.actuator = sample.step.actuator
        feedback.pressure = sample.step.pressure
        feedback.curvature = sample.curvature
        feedback.sample = sample.stiffness
        feedback.accepted = sample.accepted
        feedback.note = sample.note
        goal_handle.publish_feedback(feedback)
        text = (f'step {sample.step.index}/{event.total}: actuator {sample.step.actuator} at '
                f'{sample.step.pressure / PSI:.1f} psi, kappa = {sample.curvature:.2f} 1/m')
        if sample.accepted:
            self.get_logger().info(f'{text}, K_b = {sample.stiffness * 1e3:.1f} kN mm^2')
        else:
            self.get_logger().warning(f'{text}, excluded: {sample.note}')

    def _publish_model(self) -> None:
        geometry = self.geometry
        if geometry is None:
            return
        stiffness = (self.learned if self.learned is not None
                     else Stiffness(self.segment.spec.bending_stiffness))
        self.model_pub.publish(model_message(Model(geometry, stiffness),
                                             self.get_clock().now().to_msg(),
                                             self.segment.frame_id))

    # --- the action ---------------------------------------------------------------------------
    def _reject(self, reason: str) -> GoalResponse:
        self._last_rejection = reason
        self.get_logger().warning(f'learn_stiffness goal rejected: {reason}')
        return GoalResponse.REJECT

    def _blocked(self) -> str:
        """Why a goal could not start now ('' when it could), short of asking the driver."""
        if self._busy:
            return 'another learn_stiffness goal is running'
        if self.geometry is None:
            return 'no geometry from the estimator yet (learn_geometry first)'
        now = self._now()
        stale = self.params.values.stale_timeout
        if self.readings.pressure_age(now) > stale:
            return f'no {PRESSURE_MEASURED} in the last {stale:g} s: is the driver running?'
        if self.readings.curvature_age(now) > stale:
            return (f'no {CURVATURE} in the last {stale:g} s: the estimator is not publishing it '
                    f'(see {DIAGNOSTICS})')
        return self.actuation.missing_driver()

    async def _on_goal(self, goal: LearnStiffness.Goal) -> GoalResponse:
        if self._busy:
            return self._reject('another learn_stiffness goal is running')
        try:
            plan_steps(list(goal.actuators), list(goal.pressures), self.segment.max_pressure)
            settle_timeout(goal.settle_timeout, self.params.values.settle_timeout)
        except GoalError as error:
            return self._reject(str(error))
        self._take_streams()
        blocked = self._blocked()
        if blocked:
            return self._reject(blocked)
        # The driver decides who commands the segment: ask it last, once all else is in order.
        self._busy = True
        self._state = 'claiming the actuators'
        claim = await self.actuation.claim()
        if not claim.granted:
            self._busy = False
            self._state = 'idle'
            return self._reject(f'the driver did not grant the actuators: '
                                f'{printable(claim.message)}')
        self._last_rejection = ''
        self._streams.is_open = True  # until the goal ends (_execute)
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle: ServerGoalHandle) -> CancelResponse:
        # Vent here, in the cancel path, not when the goal's coroutine next runs: at once.
        goal = self._goal
        if goal is not None and goal.handle is goal_handle:
            self._handle(goal.sequence.cancel(self._now()))
        return CancelResponse.ACCEPT

    async def _execute(self, goal_handle: ServerGoalHandle) -> LearnStiffness.Result:
        # Everything after the grant is inside the try: however the goal ends, the actuators are
        # vented and released and the node takes goals again (or, on a defect, stops loudly).
        try:
            request = goal_handle.request
            values = self.params.values
            steps = plan_steps(list(request.actuators), list(request.pressures),
                               self.segment.max_pressure)
            timeout = settle_timeout(request.settle_timeout, values.settle_timeout)
            geometry = self.geometry
            assert geometry is not None  # checked when the goal was accepted
            sequence = LearningSequence(
                steps, timeout, geometry.radius, geometry.length, self.segment.spec,
                values.settings, readings=self.readings, curvature_topic=self.curvature_topic,
            )
            goal = _Goal(goal_handle, sequence, Future())
            self._goal = goal
            self._check_timer.reset()
            self.get_logger().info(
                f'learn_stiffness: {len(steps)} steps, settle timeout {timeout:g} s')
            now = self._now()
            if goal_handle.is_cancel_requested:  # cancelled before this coroutine first ran
                self._handle(sequence.cancel(now))
            elif not self.actuation.holding:
                self._handle(sequence.abort(now, 'the driver took the actuators back before '
                                                 'the first step'))
            else:
                self._handle(sequence.start(now))
            finished: Finished = await goal.done
            if self._closing:
                # shutdown() has aborted the goal, vented and released already.
                return _result_message(finished.result)
            # Released before the result is out: a client that enables a controller on it finds
            # the segment free at the driver.
            await self.actuation.release_confirmed()
            if finished.outcome is Outcome.SUCCEEDED and finished.result.statistics is not None:
                stats = finished.result.statistics
                self.learned = Stiffness(stats.mean, stats.std, stats.count,
                                         StiffnessSource.LEARNED)
                self.learned_at = geometry
                self._publish_model()
                goal_handle.succeed()
            elif finished.outcome is Outcome.CANCELED:
                goal_handle.canceled()
            else:
                goal_handle.abort()
            return _result_message(finished.result)
        finally:
            # After shutdown() the node is being destroyed with this coroutine still pending:
            # shutdown() has vented and released already.
            if not self._closing:
                self.actuation.release()
                self._check_timer.cancel()
            self._streams.is_open = False
            self._goal = None
            self._busy = False

    # --- diagnostics and shutdown -----------------------------------------------------------
    def _statuses(self) -> list[Status]:
        label = self.segment.label
        status = Status(subject_name(self, label), label)
        self._take_streams()
        blocked = self._blocked()
        if not blocked and self.actuation.held_by_other():
            blocked = f'the actuators are held by {self.actuation.owner} ({OWNER})'
        # The readiness says whether a goal would be accepted now, and why not.
        status.readiness(Readiness.blocked(blocked) if blocked else Readiness.now())
        if self._busy:
            status.report(Level.OK, self._state)
        elif blocked:
            status.report(Level.WARN, f'not ready: {blocked}')
        else:
            status.report(Level.OK, 'ready')
        if self._last_rejection and not self._busy:
            status.report(Level.WARN, f'last goal rejected: {self._last_rejection}')
        learned = self.learned
        status.set(
            state=self._state,
            owner=self.actuation.owner,
            holding=self.actuation.holding,
            stiffness_source='configured' if learned is None else 'learned',
            bending_stiffness=learned.value if learned else self.segment.spec.bending_stiffness,
            bending_stiffness_std=learned.std if learned else 0.0,
            stiffness_samples=learned.samples if learned else 0,
            last_result=self._last_result,
            last_rejection=self._last_rejection,
        )
        return [status]

    def shutdown(self) -> None:
        """Vent the segment, end a running goal and give the actuators back, then go."""
        goal = self._goal
        if goal is not None:
            self._handle(goal.sequence.abort(self._now(), 'the learner is shutting down'))
            if goal.handle.is_active:
                goal.handle.abort()
        self._closing = True
        self.actuation.shutdown()


def _result_message(result: LearningResult) -> LearnStiffness.Result:
    msg = LearnStiffness.Result()
    msg.success = result.success
    msg.message = result.message
    stats = result.statistics
    msg.bending_stiffness = stats.mean if stats else math.nan
    msg.bending_stiffness_std = stats.std if stats else math.nan
    msg.ci95 = stats.ci95 if stats else math.nan
    msg.samples = list(result.samples)
    msg.elastic_modulus = result.elastic_modulus
    return msg


def main() -> None:
    run(Learner, 'learner')


if __name__ == '__main__':
    main()
