"""
The learner node: the learn_stiffness action (2019 §V-B) and the segment's control model.

Actuator ownership (DESIGN §3: exactly one node commands a segment's actuators at a time). Each
segment has a latched (transient local, depth 1) std_msgs/String topic ``actuation/owner``. A node
takes the actuators by publishing its fully qualified name there and gives them back by publishing
''. Every candidate (this learner, the controller) subscribes and refuses to command while the
current owner is another node. A late joiner receives the last sample of every publisher in no
particular order, so the current owner is the sample with the latest source timestamp
(skin_model.learning.ActuationClaims). The learner claims when a goal starts and releases when it
ends, however it ends; should another node claim while a goal runs, the goal aborts and vents.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray, String

from skin_estimation.common import (
    array_message,
    array_values,
    declare_segment,
    describe,
    LATCHED_QOS,
    OWNER_TOPIC,
    parameter_error,
    run,
    STREAM_QOS,
)
from skin_interfaces.action import LearnStiffness
from skin_interfaces.msg import SegmentGeometry, SegmentModel
from skin_model.learning import (
    ActuationClaims,
    DEFAULT_SETTLE_TIMEOUT,
    GoalError,
    MAX_SETTLE_TIMEOUT,
    plan_steps,
    same_segment,
    settle_timeout,
    SettleCriteria,
    SettleDetector,
    step_sample,
    StepSample,
    summarize,
    unsettled_sample,
)
from skin_model.units import PSI
from skin_model.validation import in_range

VENTED = (0.0, 0.0, 0.0, 0.0)


class Outcome(enum.Enum):
    SETTLED = 'settled'
    TIMEOUT = 'timeout'
    CANCEL = 'cancel'
    ABORT = 'abort'


@dataclass
class _Wait:
    """One commanded state being waited on; the Future completes with (Outcome, reason)."""

    detector: SettleDetector
    deadline: float  # monotonic s
    future: Future


@dataclass(frozen=True)
class _Geometry:
    radius: float
    length: float
    rest_lengths: tuple[float, ...]
    curvature_offset: float


class Learner(Node):
    def __init__(self, **kwargs: object) -> None:
        super().__init__('learner', **kwargs)
        self.segment = declare_segment(self)
        self.declare_parameter(
            'settle_timeout',
            DEFAULT_SETTLE_TIMEOUT,
            describe('longest wait for one step to settle when the goal asks for 0, s',
                     low=0.1, high=MAX_SETTLE_TIMEOUT),
        )
        defaults = SettleCriteria()
        self.declare_parameter(
            'settle_window',
            defaults.window,
            describe('window over which a settled step must stay steady, s', low=0.05, high=5.0),
        )
        self.declare_parameter(
            'curvature_rate',
            defaults.curvature_rate,
            describe('settled: |d kappa / dt| over the window below this, 1/m per s',
                     low=0.01, high=10.0),
        )
        self.declare_parameter(
            'pressure_tolerance',
            defaults.pressure_tolerance,
            describe('settled: every measured pressure within this of its command, Pa '
                     '(default 2 psi, the regulator holds within its 1.47 psi half band)',
                     low=100.0, high=50e3),
        )
        self.declare_parameter(
            'pressure_rate',
            defaults.pressure_rate,
            describe('settled: every measured pressure changing slower than this, Pa/s',
                     low=10.0, high=200e3),
        )
        self.declare_parameter(
            'vent_pressure',
            0.5 * PSI,
            describe('vented: every measured pressure below this, Pa', low=50.0, high=20e3),
        )
        self.declare_parameter(
            'rest_timeout',
            DEFAULT_SETTLE_TIMEOUT,
            describe('longest wait for the segment to vent and come to rest between actuators, s',
                     low=0.1, high=MAX_SETTLE_TIMEOUT),
        )
        self.declare_parameter(
            'stale_timeout',
            0.5,
            describe('no pressure/measured (or curvature) for this long, s, and readings are '
                     'stale: a running goal aborts and vents', low=0.05, high=10.0),
        )
        self.declare_parameter(
            'command_rate',
            10.0,
            describe('rate at which the step command is re-published, Hz (the driver vents a '
                     'segment whose commands stop for its command_timeout, 0.5 s by default)',
                     low=4.0, high=100.0),
        )
        self._checks = {
            'settle_window': lambda v: SettleCriteria(window=v),
            'curvature_rate': lambda v: SettleCriteria(curvature_rate=v),
            'pressure_tolerance': lambda v: SettleCriteria(pressure_tolerance=v),
            'pressure_rate': lambda v: SettleCriteria(pressure_rate=v),
            'settle_timeout': lambda v: in_range('settle_timeout', v, 0.1, MAX_SETTLE_TIMEOUT,
                                                 's'),
            'rest_timeout': lambda v: in_range('rest_timeout', v, 0.1, MAX_SETTLE_TIMEOUT, 's'),
            'vent_pressure': lambda v: in_range('vent_pressure', v, 50.0, 20e3, 'Pa'),
            'stale_timeout': lambda v: in_range('stale_timeout', v, 0.05, 10.0, 's'),
            'command_rate': lambda v: in_range('command_rate', v, 4.0, 100.0, 'Hz'),
        }
        reason = parameter_error(
            [self.get_parameter(name) for name in self._checks], self._checks
        )
        if reason:
            raise ValueError(f'parameter {reason}')
        self.add_on_set_parameters_callback(self._on_set_parameters)

        topic = self.segment.topic
        self.command_pub = self.create_publisher(Float64MultiArray, topic('pressure/command'),
                                                 STREAM_QOS)
        self.model_pub = self.create_publisher(SegmentModel, topic('model'), LATCHED_QOS)
        self.owner_pub = self.create_publisher(String, topic(OWNER_TOPIC), LATCHED_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.curvature_topic = self.resolve_topic_name(topic('curvature'))
        self.create_subscription(Vector3Stamped, topic('curvature'), self._on_curvature,
                                 STREAM_QOS)
        self.create_subscription(Float64MultiArray, topic('pressure/measured'),
                                 self._on_pressure, STREAM_QOS)
        self.create_subscription(SegmentGeometry, topic('geometry'), self._on_geometry,
                                 LATCHED_QOS)
        self.create_subscription(String, topic(OWNER_TOPIC), self._on_owner, LATCHED_QOS)
        self._server = ActionServer(
            self,
            LearnStiffness,
            topic('learn_stiffness'),
            execute_callback=self._execute,
            goal_callback=self._on_goal,
            cancel_callback=self._on_cancel,
            # The goal runs as a coroutine awaiting settle Futures: cancel requests and the
            # other callbacks must run meanwhile, which a mutually exclusive group would block.
            callback_group=ReentrantCallbackGroup(),
        )
        self._command_timer = self.create_timer(1.0 / self._param('command_rate'),
                                                self._on_command_timer)
        self.create_timer(1.0, self._diagnostics)

        self.me = self.get_fully_qualified_name()
        self.claims = ActuationClaims()
        self.geometry: _Geometry | None = None
        self.learned: tuple[float, float, int] | None = None  # K_b, std, samples
        self.learned_at: _Geometry | None = None
        self._busy = False  # a goal is accepted or running
        self._active: ServerGoalHandle | None = None  # the running goal
        self._closing = False  # shutdown() ran: the node is going away
        self._owning = False
        self._command: tuple[float, ...] | None = None  # re-published while a goal runs
        self._wait: _Wait | None = None
        self._cancel_handle: ServerGoalHandle | None = None
        self._last_curvature: float | None = None  # monotonic s
        self._last_pressure: float | None = None
        self._pressures: list[float] = [math.nan] * 4
        self._status = 'idle'
        self._last_rejection = ''
        self._last_result = ''
        self.get_logger().info(
            f'segment {self.segment.robot}/{self.segment.spec.name}: learn_stiffness at '
            f'{self.resolve_topic_name(topic("learn_stiffness"))}'
        )

    def _param(self, name: str):  # type: ignore[no-untyped-def]
        return self.get_parameter(name).value

    def _on_set_parameters(self, params: list[rclpy.Parameter]) -> SetParametersResult:
        reason = parameter_error(params, self._checks)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        for param in params:
            if param.name == 'command_rate':
                self._command_timer.timer_period_ns = int(1e9 / param.value)
        return SetParametersResult(successful=True)

    def _criteria(self) -> SettleCriteria:
        return SettleCriteria(
            window=self._param('settle_window'),
            curvature_rate=self._param('curvature_rate'),
            pressure_tolerance=self._param('pressure_tolerance'),
            pressure_rate=self._param('pressure_rate'),
        )

    # --- inputs -----------------------------------------------------------------------------
    def _on_curvature(self, msg: Vector3Stamped) -> None:
        now = time.monotonic()
        kx, ky = msg.vector.x, msg.vector.y
        if not (math.isfinite(kx) and math.isfinite(ky)):
            self.get_logger().warning('curvature refused: not finite (1/m)',
                                      throttle_duration_sec=1.0)
            return
        self._last_curvature = now
        wait = self._wait
        if wait is not None and not wait.future.done():
            wait.detector.add_curvature(now, kx, ky)
            if wait.detector.settled:
                wait.future.set_result((Outcome.SETTLED, ''))

    def _on_pressure(self, msg: Float64MultiArray) -> None:
        now = time.monotonic()
        try:
            values = array_values(msg, 'actuator', 4, 'Pa')
        except ValueError as error:
            self.get_logger().warning(f'pressure/measured refused: {error}',
                                      throttle_duration_sec=1.0)
            return
        self._last_pressure = now
        self._pressures = values
        wait = self._wait
        if wait is not None and not wait.future.done():
            wait.detector.add_pressures(now, values)

    def _on_geometry(self, msg: SegmentGeometry) -> None:
        values = (msg.radius, msg.length, msg.curvature_offset, *msg.rest_lengths)
        if not all(math.isfinite(v) for v in values) or msg.radius <= 0.0 or msg.length <= 0.0:
            self.get_logger().warning('geometry refused: radius and length must be > 0 m')
            return
        geometry = _Geometry(msg.radius, msg.length, tuple(msg.rest_lengths),
                             msg.curvature_offset)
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

    def _on_owner(self, msg: String, info: dict) -> None:  # type: ignore[type-arg]
        self.claims.update(msg.data, float(info.get('source_timestamp', 0)))
        wait = self._wait
        if (self._owning and self.claims.held_by_other(self.me) and wait is not None
                and not wait.future.done()):
            wait.future.set_result(
                (Outcome.ABORT, f'{self.claims.owner} claimed the actuators during the goal')
            )

    # --- model --------------------------------------------------------------------------------
    def _publish_model(self) -> None:
        geometry = self.geometry
        if geometry is None:
            return
        msg = SegmentModel()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.segment.frame_id
        msg.radius = geometry.radius
        msg.length = geometry.length
        msg.rest_lengths = [float(x) for x in geometry.rest_lengths]
        msg.curvature_offset = geometry.curvature_offset
        if self.learned is None:
            msg.bending_stiffness = self.segment.spec.bending_stiffness
            msg.bending_stiffness_std = 0.0
            msg.stiffness_samples = 0
            msg.stiffness_source = SegmentModel.CONFIGURED
        else:
            msg.bending_stiffness, msg.bending_stiffness_std, msg.stiffness_samples = self.learned
            msg.stiffness_source = SegmentModel.LEARNED
        self.model_pub.publish(msg)

    # --- actuation ----------------------------------------------------------------------------
    def _send(self, command: tuple[float, ...]) -> None:
        self._command = command
        self.command_pub.publish(array_message(command, 'actuator'))

    def _vent_now(self) -> None:
        """Command 0 Pa on all four actuators at once (cancel, abort, the end of a goal)."""
        self._send(VENTED)

    def _claim(self) -> None:
        self._owning = True
        self.owner_pub.publish(String(data=self.me))

    def _release(self) -> None:
        self._command = None
        if self._owning:
            self._owning = False
            self.owner_pub.publish(String(data=''))

    def _on_command_timer(self) -> None:
        """Keep the driver's watchdog fed; time out waits; abort on stale readings."""
        if self._command is not None:
            self.command_pub.publish(array_message(self._command, 'actuator'))
        wait = self._wait
        if wait is None or wait.future.done():
            return
        now = time.monotonic()
        stale = self._param('stale_timeout')
        if self._last_pressure is None or now - self._last_pressure > stale:
            age = 'never' if self._last_pressure is None else f'{now - self._last_pressure:.2f} s'
            wait.future.set_result((
                Outcome.ABORT,
                f'stale readings: no pressure/measured for {age} (stale_timeout {stale:g} s); '
                'is the driver running?',
            ))
            return
        curvature_age = math.inf if self._last_curvature is None else now - self._last_curvature
        if curvature_age > stale and self.count_publishers(self.curvature_topic) == 0:
            wait.future.set_result((
                Outcome.ABORT,
                f'no curvature for {curvature_age:.2f} s and no estimator publishes '
                f'{self.curvature_topic}',
            ))
            return
        if now >= wait.deadline:
            why = wait.detector.problem()
            if curvature_age > stale:
                why = (f'no curvature for {curvature_age:.2f} s: the estimator withholds it '
                       '(see /diagnostics)')
            wait.future.set_result((Outcome.TIMEOUT, why))

    async def _hold(self, command: tuple[float, ...], criteria: SettleCriteria,
                    timeout: float) -> tuple[Outcome, str, SettleDetector]:
        """Command ``command`` and wait until it settles, times out, is cancelled or aborted."""
        now = time.monotonic()
        detector = SettleDetector(command, criteria, now)
        if self._cancel_handle is not None:  # cancelled between two steps
            return Outcome.CANCEL, '', detector
        wait = _Wait(detector, now + timeout, Future())
        self._wait = wait
        self._send(command)
        outcome, reason = await wait.future
        self._wait = None
        return outcome, reason, detector

    # --- the action ---------------------------------------------------------------------------
    def _reject(self, reason: str) -> GoalResponse:
        self._last_rejection = reason
        self.get_logger().warning(f'learn_stiffness goal rejected: {reason}')
        return GoalResponse.REJECT

    def _not_ready(self) -> str:
        """Why a goal could not run now ('' when it could): geometry and fresh readings."""
        if self.geometry is None:
            return 'no geometry from the estimator yet (learn_geometry first)'
        now = time.monotonic()
        stale = self._param('stale_timeout')
        if self._last_pressure is None or now - self._last_pressure > stale:
            return f'no pressure/measured in the last {stale:g} s: is the driver running?'
        if self._last_curvature is None or now - self._last_curvature > stale:
            return (f'no curvature in the last {stale:g} s: the estimator is not publishing it '
                    '(see /diagnostics)')
        return ''

    def _on_goal(self, goal: LearnStiffness.Goal) -> GoalResponse:
        if self._busy:
            return self._reject('another learn_stiffness goal is running')
        if self.claims.held_by_other(self.me):
            return self._reject(f'the actuators are owned by {self.claims.owner} '
                                f'({OWNER_TOPIC})')
        try:
            plan_steps(list(goal.actuators), list(goal.pressures),
                       self.segment.experiment.max_pressure)
            settle_timeout(goal.settle_timeout, self._param('settle_timeout'))
        except GoalError as error:
            return self._reject(str(error))
        not_ready = self._not_ready()
        if not_ready:
            return self._reject(not_ready)
        self._busy = True
        self._last_rejection = ''
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle: ServerGoalHandle) -> CancelResponse:
        # Vent here, in the cancel path, not when the sequence next looks: at once.
        self._vent_now()
        self._cancel_handle = goal_handle
        wait = self._wait
        if wait is not None and not wait.future.done():
            wait.future.set_result((Outcome.CANCEL, 'cancel requested'))
        return CancelResponse.ACCEPT

    async def _execute(self, goal_handle: ServerGoalHandle) -> LearnStiffness.Result:
        goal = goal_handle.request
        steps = plan_steps(list(goal.actuators), list(goal.pressures),
                           self.segment.experiment.max_pressure)
        timeout = settle_timeout(goal.settle_timeout, self._param('settle_timeout'))
        geometry = self.geometry
        assert geometry is not None  # checked when the goal was accepted
        samples: list[StepSample] = []
        self._cancel_handle = None
        self._active = goal_handle
        self._claim()
        self._status = f'learning: {len(steps)} steps'
        self.get_logger().info(
            f'learn_stiffness: {len(steps)} steps, settle timeout {timeout:g} s')
        try:
            previous = None
            for step in steps:
                if previous is not None and step.actuator != previous:
                    # Between actuators: vent and let the segment come back to rest.
                    outcome, reason = await self._rest()
                    if outcome is not None:
                        return self._stop(goal_handle, outcome, reason, samples, len(steps))
                previous = step.actuator
                outcome, reason, detector = await self._hold(step.command, self._criteria(),
                                                             timeout)
                if outcome in (Outcome.CANCEL, Outcome.ABORT):
                    return self._stop(goal_handle, outcome, reason, samples, len(steps))
                settled = detector.state()
                if outcome is Outcome.SETTLED and settled is not None:
                    sample = step_sample(step, settled, geometry.radius, geometry.length,
                                         self.segment.spec.skin.actuators[step.actuator - 1])
                else:
                    sample = unsettled_sample(step, settled, timeout, reason)
                samples.append(sample)
                self._feedback(goal_handle, sample, len(steps))
            self._vent_now()
            result = summarize(samples, self.segment.spec.material, geometry.radius)
            msg = _result_message(result.success, result.message, samples, result)
            if result.success and result.statistics is not None:
                stats = result.statistics
                self.learned = (stats.mean, stats.std, stats.count)
                self.learned_at = geometry
                self._publish_model()
                goal_handle.succeed()
            else:
                goal_handle.abort()
            self._finished(result.message)
            return msg
        finally:
            # After shutdown() the node is being destroyed with this coroutine still pending:
            # shutdown() has vented and released already, and the publishers are gone.
            if not self._closing:
                self._vent_now()
                self._release()
            self._wait = None
            self._cancel_handle = None
            self._active = None
            self._busy = False

    async def _rest(self) -> tuple[Outcome | None, str]:
        """Vent and wait for rest; (None, '') when at rest, else why the goal must stop."""
        criteria = SettleCriteria(
            window=self._param('settle_window'),
            curvature_rate=self._param('curvature_rate'),
            pressure_tolerance=self._param('vent_pressure'),
            pressure_rate=self._param('pressure_rate'),
        )
        outcome, reason, _ = await self._hold(VENTED, criteria, self._param('rest_timeout'))
        if outcome in (Outcome.CANCEL, Outcome.ABORT):
            return outcome, reason
        if outcome is Outcome.TIMEOUT:
            vent = self._param('vent_pressure')
            if any(not p <= vent for p in self._pressures):
                return Outcome.ABORT, f'the segment did not vent: {reason}'
            # Still creeping back: the next actuator's equilibrium does not depend on it.
            self.get_logger().warning(f'not fully at rest between actuators: {reason}')
        return None, ''

    def _feedback(self, goal_handle: ServerGoalHandle, sample: StepSample, total: int) -> None:
        feedback = LearnStiffness.Feedback()
        feedback.step = sample.step.index
        feedback.total_steps = total
        feedback.actuator = sample.step.actuator
        feedback.pressure = sample.step.pressure
        feedback.curvature = sample.curvature
        feedback.sample = sample.stiffness
        feedback.accepted = sample.accepted
        feedback.note = sample.note
        goal_handle.publish_feedback(feedback)
        text = (f'step {sample.step.index}/{total}: actuator {sample.step.actuator} at '
                f'{sample.step.pressure / PSI:.1f} psi, kappa = {sample.curvature:.2f} 1/m')
        if sample.accepted:
            self.get_logger().info(f'{text}, K_b = {sample.stiffness * 1e3:.1f} kN mm^2')
        else:
            self.get_logger().warning(f'{text}, excluded: {sample.note}')

    def _stop(self, goal_handle: ServerGoalHandle, outcome: Outcome, reason: str,
              samples: list[StepSample], total: int) -> LearnStiffness.Result:
        self._vent_now()
        done = len(samples)
        if outcome is Outcome.CANCEL:
            message = f'canceled after {done} of {total} steps; vented, model unchanged'
            goal_handle.canceled()
        else:
            message = f'aborted after {done} of {total} steps: {reason}; vented, model unchanged'
            goal_handle.abort()
        self.get_logger().warning(f'learn_stiffness {message}')
        geometry = self.geometry
        partial = summarize(samples, self.segment.spec.material,
                            geometry.radius if geometry else 1.0)
        self._finished(message)
        return _result_message(False, message, samples, partial)

    def _finished(self, message: str) -> None:
        self._last_result = message
        self._status = 'idle'

    # --- diagnostics and shutdown -----------------------------------------------------------
    def _diagnostics(self) -> None:
        status = DiagnosticStatus(
            name=f'{self.get_name()}: {self.segment.robot}/{self.segment.spec.name}',
            hardware_id=f'{self.segment.robot}/{self.segment.spec.name}',
        )
        # The message says whether a goal would be accepted now, and why not.
        if self._busy:
            status.level, status.message = DiagnosticStatus.OK, self._status
        elif not_ready := self._not_ready():
            status.level, status.message = DiagnosticStatus.WARN, f'not ready: {not_ready}'
        else:
            status.level, status.message = DiagnosticStatus.OK, 'ready'
        if self._last_rejection and not self._busy:
            status.level = DiagnosticStatus.WARN
            status.message += f'; last goal rejected: {self._last_rejection}'
        learned = self.learned
        stiffness = learned[0] if learned else self.segment.spec.bending_stiffness
        values = {
            'state': self._status,
            'owner': self.claims.owner,
            'stiffness_source': 'configured' if learned is None else 'learned',
            'bending_stiffness_kn_mm2': f'{stiffness * 1e3:.1f}',
            'last_result': self._last_result,
            'last_rejection': self._last_rejection,
        }
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status.append(status)
        self.diag_pub.publish(array)

    def shutdown(self) -> None:
        """Vent the segment, end a running goal and give the actuators back, then go."""
        if self._busy or self._owning:
            self._vent_now()
        self._release()
        active = self._active
        if active is not None and active.is_active:
            self.get_logger().warning('shutting down: running learn_stiffness goal aborted, '
                                      'segment vented')
            active.abort()
        self._closing = True
        for publisher in (self.command_pub, self.owner_pub):
            publisher.wait_for_all_acked(Duration(seconds=0.5))


def _result_message(success: bool, message: str, samples: list[StepSample],
                    summary) -> LearnStiffness.Result:  # type: ignore[no-untyped-def]
    result = LearnStiffness.Result()
    result.success = success
    result.message = message
    stats = summary.statistics
    result.bending_stiffness = stats.mean if stats else math.nan
    result.bending_stiffness_std = stats.std if stats else math.nan
    result.ci95 = stats.ci95 if stats else math.nan
    result.samples = [float(s.stiffness) for s in samples if s.accepted]
    result.elastic_modulus = summary.elastic_modulus
    return result


def main() -> None:
    run(Learner, 'learner')


if __name__ == '__main__':
    main()
