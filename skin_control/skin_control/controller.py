"""The controller node: one segment's curvature by feedforward, PD feedback or both (2019 §V-B)."""

from __future__ import annotations

from dataclasses import replace
import math
from typing import Any

from geometry_msgs.msg import Vector3Stamped
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.subscription import Subscription
from rclpy.time import Time
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from skin_interfaces.msg import SegmentModel
from skin_model.adaptive import AdaptiveSettings, AdaptiveStiffness
from skin_model.control import (
    ControlModel,
    ControlOutput,
    CurvatureController,
    DEFAULT_RATE,
)
from skin_model.scheduling import PeriodSchedule
from skin_model.segment_model import Model, Stiffness, StiffnessSource
from skin_model.units import PSI
from skin_ros.actuation import ActuationClient
from skin_ros.arrays import ACTUATOR_LABEL, array_message, array_values, nanoseconds_of
from skin_ros.declarations.controller_parameters import ControllerParameters
from skin_ros.diagnostics import DiagnosticsPublisher, Level, Readiness, Status, subject_name
from skin_ros.gate import take_queued
from skin_ros.messages import curvature_message, curvature_values, model_message, model_of
from skin_ros.names import (
    CONTROLLER_ENABLE,
    CONTROLLER_ERROR,
    CONTROLLER_FEEDBACK,
    CONTROLLER_FEEDFORWARD,
    controller_name,
    CONTROLLER_REFERENCE,
    CURVATURE,
    CURVATURE_REFERENCE,
    MODEL,
    PRESSURE_MEASURED,
)
from skin_ros.params import ParameterTable
from skin_ros.qos import COMMAND_QOS, LATCHED_QOS, STREAM_PUBLISHER_QOS, STREAM_QOS
from skin_ros.runner import run, SkinNode
from skin_ros.sample_time import age, arrival
from skin_ros.segment import segment_context

#: Periods run on curvature samples; the timer only vents on stale curvature and covers samples
#: slower than the rate, so above 20 Hz it need not wake the node (and delay a sample) as often.
MAX_TIMER_RATE = 20.0  # Hz
#: On sim time, a curvature stamp within this of the clock (ns) times its sample (one second).
STAMP_TRUSTED = 1_000_000_000


def _timer_period(rate: float) -> float:
    return 1.0 / min(rate, MAX_TIMER_RATE)


class Controller(SkinNode):
    GATE_CLOCK_WHILE_IDLE = True  # /clock, too, is taken only while enabled

    def __init__(self, **kwargs: object) -> None:
        super().__init__('controller', **kwargs)
        self.settings = ParameterTable(self, ControllerParameters, self._apply)
        params = self.settings.values
        self.segment = segment_context(self, params)
        self.law = self._make_law(params)
        group = ReentrantCallbackGroup()
        # Enabling awaits the driver's answer to the claim: the other callbacks run meanwhile.
        self.actuation = ActuationClient(self, self.segment, on_lost=self._on_lost,
                                         callback_group=group)
        topic = self.segment.topic
        # Curvature (100 Hz) and references wake the node only while it is enabled (the gate is
        # open from the grant to the disable); disabled, DDS keeps their newest samples and the
        # node takes them when it is asked whether it could enable (diagnostics, enable), so a
        # disabled controller costs next to nothing (issue 27) and says what it always said.
        self._streams = self.idle_gate
        self._curvature_subscription = self.create_subscription(
            Vector3Stamped, topic(CURVATURE), self._on_curvature, STREAM_QOS,
            callback_group=self._streams)
        self._reference_subscription = self.create_subscription(
            Vector3Stamped, topic(CURVATURE_REFERENCE), self._on_reference, COMMAND_QOS,
            callback_group=self._streams)
        self.create_subscription(SegmentModel, topic(MODEL), self._on_model, LATCHED_QOS)
        # The adapted model goes out on the same latched topic: readers take the newest stamp.
        self.model_pub = self.create_publisher(SegmentModel, topic(MODEL), LATCHED_QOS)
        # Only adaptation reads the measured pressures: without it their 100 Hz stream would
        # wake the node between its curvature samples for nothing, and delay the next command.
        self.pressures: list[float] | None = None  # measured, Pa
        self._pressure_subscription: Subscription | None = None
        self._follow_pressures(params.adapt)
        # Outputs for bags and plots under the node's own name: with the default name,
        # /<robot>/<segment>/controller/{error,feedforward,feedback,reference} and .../enable.
        def own(name: str) -> str:
            return topic(controller_name(self.get_name(), name))

        self.error_pub = self.create_publisher(Vector3Stamped, own(CONTROLLER_ERROR),
                                               STREAM_PUBLISHER_QOS)
        self.feedforward_pub = self.create_publisher(
            Float64MultiArray, own(CONTROLLER_FEEDFORWARD), STREAM_PUBLISHER_QOS)
        self.feedback_pub = self.create_publisher(Float64MultiArray, own(CONTROLLER_FEEDBACK),
                                                  STREAM_PUBLISHER_QOS)
        self.reference_pub = self.create_publisher(Vector3Stamped, own(CONTROLLER_REFERENCE),
                                                   STREAM_PUBLISHER_QOS)
        self.enable_service = self.resolve_service_name(own(CONTROLLER_ENABLE))
        self.create_service(SetBool, own(CONTROLLER_ENABLE), self._enable, callback_group=group)
        # Runs only while enabled: disabled, it has no stale curvature to vent on.
        self._timer = self.create_timer(_timer_period(params.rate), self._tick, autostart=False)
        self.diagnostics = DiagnosticsPublisher(self, self._diagnose)

        self.enabled = False
        #: The latest model taken from the model topic (the learner's, or one kept from it).
        self.segment_model: Model | None = None
        self.adaptive: AdaptiveStiffness | None = None
        self.curvature: tuple[float, float] | None = None
        self.curvature_at: Time | None = None  # ROS time of arrival
        self.curvature_stamp: Any = None  # header stamp of that curvature
        self.reference: tuple[float, float] | None = None
        self.stale = False
        self.last_output: ControlOutput | None = None
        #: skin_model's schedule, the one replay runs (skin_bag): the same periods from the same
        #: samples.
        self.schedule = PeriodSchedule(params.rate)
        self._clamped = 0
        self._adapted_reference: tuple[float, float] | None = None
        self._note = ''
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self.get_logger().info(
            f'{params.mode} control of {self.segment.label} at {params.rate:g} Hz; enable at '
            f'{self.enable_service}')

    # --- parameters and model -----------------------------------------------------------------
    def _make_law(self, params: ControllerParameters) -> CurvatureController:
        return CurvatureController(params.mode, self.segment.max_pressure, params.kp, params.kd,
                                   period=1.0 / DEFAULT_RATE, hold=params.feedback_hold)

    def _apply(self, params: ControllerParameters) -> None:
        model = self.law.model
        self.law = self._make_law(params)
        self.law.model = self._control_model(params) if self.segment_model is not None else model
        self._restart_adaptation()
        self._follow_pressures(params.adapt)
        self.schedule.rate = params.rate
        self._timer.timer_period_ns = round(1e9 * _timer_period(params.rate))

    def _control_model(self, params: ControllerParameters) -> ControlModel | None:
        model = self.segment_model
        if model is None:
            return None
        fixed = params.bending_stiffness if params.stiffness_source == 'fixed' else None
        return model.control_model(self.segment.spec.skin.actuators, fixed)

    def _restart_adaptation(self) -> None:
        """Adapt from the model in use now (a new learned model, or new settings)."""
        params = self.settings.values
        model = self.law.model
        self.adaptive = None if not params.adapt or model is None else AdaptiveStiffness(
            model.bending_stiffness, model.radius, model.length, model.surfaces,
            self.segment.max_pressure,
            AdaptiveSettings(forgetting=params.adapt_forgetting, max_step=params.adapt_max_step))

    def _follow_pressures(self, adapt: bool) -> None:
        """Subscribe to pressure/measured while adapting, and only then."""
        if adapt and self._pressure_subscription is None:
            self._pressure_subscription = self.create_subscription(
                Float64MultiArray, self.segment.topic(PRESSURE_MEASURED), self._on_pressure,
                STREAM_QOS)
        elif not adapt and self._pressure_subscription is not None:
            self.destroy_subscription(self._pressure_subscription)
            self._pressure_subscription = None
            self.pressures = None  # adapting again waits for fresh ones

    def _on_pressure(self, msg: Float64MultiArray) -> None:
        try:
            self.pressures = array_values(msg, ACTUATOR_LABEL, 4, 'Pa')
        except ValueError as error:
            self.refusals.refuse(PRESSURE_MEASURED, str(error))

    def _on_model(self, msg: SegmentModel) -> None:
        model = model_of(msg)
        if model.stiffness.source == StiffnessSource.ADAPTED:
            return  # a controller's estimate (this one's own, too): the learner's is the base
        values = (model.geometry.radius, model.geometry.length, model.stiffness.value)
        if not all(math.isfinite(v) and v > 0.0 for v in values):
            self.refusals.refuse(
                MODEL, f'radius ({msg.radius} m), length ({msg.length} m) and '
                f'bending_stiffness ({msg.bending_stiffness} N m^2) must be finite, > 0')
            return
        previous = self.segment_model
        if (model.stiffness.source == StiffnessSource.CONFIGURED and previous is not None
                and previous.stiffness.source == StiffnessSource.LEARNED):
            # A learner restarted after learning publishes the configured K_b again: the
            # learned one stays ("the configured one until learning"); the geometry is new.
            self.get_logger().info(
                f'model: the configured K_b {model.stiffness.value * 1e3:.1f} kN mm^2 (a '
                'restarted learner) does not replace the learned '
                f'{previous.stiffness.value * 1e3:.1f}; learn again to change it')
            model = replace(model, stiffness=previous.stiffness)
        self.segment_model = model
        try:
            self.law.model = self._control_model(self.settings.values)
        except ValueError as error:
            self.segment_model = previous
            self.refusals.refuse(MODEL, str(error))
            return
        self._restart_adaptation()
        used = self.law.model
        stiffness = used.bending_stiffness if used is not None else math.nan
        self.get_logger().info(
            f'model: K_b {stiffness * 1e3:.1f} kN mm^2 ({self.settings.values.stiffness_source}),'
            f' r {model.geometry.radius * 1e3:.2f} mm, l {model.geometry.length * 1e3:.1f} mm')

    # --- inputs -------------------------------------------------------------------------------
    def _sample_time(self, msg: Vector3Stamped) -> Time | None:
        """
        Return when a sample the executor hands over now arrived; None before the first /clock.

        On the plant's clock that is its stamp, the time of the cycle it was read in: the
        executor may hand the sample over before that cycle's /clock, and timed by the clock
        taken so far it read a period early, was not due and was skipped, and the check ran
        the next period on the sample before (in the 30-minute soak, one sample in eight;
        docs/decisions.md#a-period-on-the-newest-sample). A stamp far from the clock (none, or
        another clock's) is not trusted: such a sample is timed by the clock.
        """
        now = arrival(self)
        if now is None or not self._sim_time:
            return now
        stamp = nanoseconds_of(msg.header.stamp)
        if abs(stamp - now.nanoseconds) > STAMP_TRUSTED:
            return now
        return Time(nanoseconds=stamp, clock_type=now.clock_type)

    def _on_curvature(self, msg: Vector3Stamped, received: Time | None = None) -> None:
        """Take one curvature sample; ``received``: when it arrived, if not now (queued)."""
        now = self._sample_time(msg) if received is None else received
        if now is None:
            return  # before the first /clock: not timed, so not taken (skin_ros.sample_time)
        try:
            self.curvature = curvature_values(msg, self.segment.spec.radius)
        except ValueError as error:
            # Refused whole: the last good sample ages, and a stale one vents (stale_after).
            self.refusals.refuse(CURVATURE, str(error))
            return
        self.curvature_stamp = msg.header.stamp
        self.curvature_at = now
        if self.enabled:
            self._step(now, self.schedule.on_sample(now.nanoseconds, self.reference))

    def _on_reference(self, msg: Vector3Stamped) -> None:
        try:
            self.reference = curvature_values(msg, self.segment.spec.radius)
        except ValueError as error:
            self.refusals.refuse(CURVATURE_REFERENCE, f'{error}; the last good reference stays')

    def _take_streams(self) -> None:
        """Take the samples queued while the gate was closed, each timed by its arrival."""
        self.refresh_clock()  # first: the staleness of what is taken is read on this clock
        if self._streams.is_open:
            return  # the executor hands them over as they come
        self._take_queued()

    def _take_queued(self) -> None:
        """Take the references and curvature samples queued now, oldest first."""
        for msg, _ in take_queued(self._reference_subscription):
            self._on_reference(msg)
        for msg, info in take_queued(self._curvature_subscription):
            # On sim time the sample's stamp (_sample_time); off it the middleware's reception
            # time, on the system clock as the ROS clock is.
            stamp = 0 if self._sim_time else int(info.get('received_timestamp') or 0)
            self._on_curvature(msg, Time(nanoseconds=stamp, clock_type=self.get_clock()
                                         .clock_type) if stamp else None)

    def _open_streams(self, enabled: bool) -> None:
        """Let the streams and the timer wake the node while enabled, and only then."""
        self._streams.is_open = enabled
        if enabled:
            self._timer.reset()
        else:
            self._timer.cancel()

    # --- enable, disable ------------------------------------------------------------------------
    def _not_ready(self) -> str:
        self._take_streams()
        if self.law.needs_model and self.law.model is None:
            return f'no model on {self.resolve_topic_name(self.segment.topic(MODEL))} yet'
        if self.curvature is None:
            return 'no curvature from the estimator yet'
        if self._curvature_age() > self.settings.values.stale_after:
            return f'curvature is stale ({self._curvature_age():.2f} s old)'
        if self.reference is None:
            return f'no {CURVATURE_REFERENCE} yet'
        return self.actuation.missing_driver()

    def _curvature_age(self) -> float:
        return age(self.get_clock().now(), self.curvature_at)

    async def _enable(
        self, request: SetBool.Request, response: SetBool.Response
    ) -> SetBool.Response:
        if not request.data:
            was = self.enabled
            self._disable()
            response.success = True
            response.message = 'disabled: vented and released' if was else 'already disabled'
            return response
        if self.enabled:
            response.success, response.message = True, 'already enabled'
            return response
        not_ready = self._not_ready()
        if not_ready:
            response.success = False
            response.message = f'not enabled: {not_ready}'
            return response
        claim = await self.actuation.claim()
        if not claim.granted:
            response.success = False
            response.message = (f'not enabled: the driver did not grant the actuators: '
                                f'{claim.message}')
            return response
        self.law.reset()
        self.stale = False
        self.schedule.reset()
        self._take_streams()  # what came while the driver answered
        self.enabled = True
        self._open_streams(True)
        self._note = ''
        response.success = True
        response.message = f'enabled: {self.settings.values.mode} control of {self.segment.label}'
        self.get_logger().info(response.message)
        return response

    def _disable(self) -> None:
        self.enabled = False
        self._open_streams(False)
        self.actuation.release()

    def _on_lost(self, reason: str) -> None:
        self.enabled = False
        self._open_streams(False)
        self._note = f'disabled: {reason}'
        self.get_logger().warning(self._note)

    # --- the control period -------------------------------------------------------------------
    # A period runs on the curvature sample that makes it due (PeriodSchedule), so a command
    # follows its sample within the processing time, not a timer's phase, and on the first sample
    # after a step of the reference, so a step waits a sample (10 ms at 100 Hz), not up to a
    # period; the timer at ``rate`` vents on stale curvature and runs a period itself when
    # samples come slower than the rate.
    def _tick(self) -> None:
        if not self.enabled:
            return
        # A sample already queued runs its period on its own path first: the check below is for
        # samples that are late, and one waiting behind this timer is not. Without this, a
        # busy machine that delivered a cycle's /clock before its curvature ran the period on
        # the sample before (its command 10-15 ms after that sample, the next sample skipped):
        # 9 in 10 of the soak's late periods (docs/decisions.md#a-period-on-the-newest-sample).
        self._take_queued()
        params = self.settings.values
        if self._curvature_age() > params.stale_after:
            if not self.stale:
                self.stale = True
                self.get_logger().warning(
                    f'curvature stale ({self._curvature_age():.2f} s > stale_after '
                    f'{params.stale_after:g} s): vented until it is fresh again')
            # Vent at once; no PD state carries over the gap, so nothing spikes when it ends.
            self.actuation.vent()
            self.law.reset()
            self.schedule.reset()
            return
        now = self.get_clock().now()
        self._step(now, self.schedule.on_check(now.nanoseconds, self.reference))

    def _step(self, now: Time, dt: float | None) -> None:
        if dt is None:
            return  # not due, or the ROS clock did not move (a paused bag)
        self.stale = False
        assert self.reference is not None  # checked on enable, and never cleared
        out = self.law.step(self.reference, self.curvature, dt)
        if out.clamped:
            self._clamped += 1
        self.actuation.command(out.pressures)
        self.last_output = out
        self._publish(out, now)
        self._adapt(now, out)

    def _adapt(self, now: Time, out: ControlOutput) -> None:
        adaptive, model = self.adaptive, self.law.model
        if adaptive is None or model is None or self.curvature is None or self.pressures is None:
            return
        if out.reference != self._adapted_reference:
            adaptive.reset_window()  # a new reference: the state it settles to is a new one
            self._adapted_reference = out.reference
        update = adaptive.add(float(now.nanoseconds) * 1e-9, self.curvature, self.pressures)
        if update is None or not update.accepted:
            return
        self.law.model = replace(model, bending_stiffness=adaptive.stiffness)
        base = self.segment_model
        assert base is not None  # a law model comes from a model message
        adapted = Stiffness(adaptive.stiffness, 0.0, adaptive.samples, StiffnessSource.ADAPTED)
        self.model_pub.publish(model_message(replace(base, stiffness=adapted), now.to_msg(),
                                             self.segment.frame_id))

    def _publish(self, out: ControlOutput, now: Time) -> None:
        frame = self.segment.frame_id
        # The error is about the curvature it was computed from: it carries that sample's stamp
        # (so sample-to-command latency can be read off it); the reference is the one used now.
        for publisher, values, stamp in ((self.error_pub, out.error, self.curvature_stamp),
                                         (self.reference_pub, out.reference, now.to_msg())):
            publisher.publish(curvature_message(stamp, frame, values))
        self.feedforward_pub.publish(array_message(out.feedforward, ACTUATOR_LABEL))
        self.feedback_pub.publish(array_message(out.feedback, ACTUATOR_LABEL))

    # --- diagnostics and shutdown ----------------------------------------------------------------
    def _diagnose(self) -> list[Status]:
        params = self.settings.values
        status = Status(subject_name(self, self.segment.label), self.segment.label)
        not_ready = self._not_ready()
        if self.enabled:
            status.message = f'{params.mode} control enabled'
            if self.stale:
                status.report(Level.ERROR, 'curvature stale: vented')
        else:
            status.message = self._note or 'disabled'
        if not not_ready and not self.enabled and self.actuation.held_by_other():
            # The driver decides on enable; its owner topic says what it would answer now.
            not_ready = f'the actuators are held by {self.actuation.owner}'
        status.readiness(Readiness.now() if not not_ready or self.enabled
                         else Readiness.blocked(not_ready))
        model = self.law.model
        reachable = self.law.reachable
        out = self.last_output
        status.set(
            enabled=self.enabled, mode=params.mode, stale=self.stale,
            bending_stiffness=model.bending_stiffness if model else None,
            stiffness_source=params.stiffness_source,
            reachable_x=(f'[{-reachable.x_negative:.2f}, {reachable.x_positive:.2f}]'
                         if reachable else ''),
            reachable_y=(f'[{-reachable.y_negative:.2f}, {reachable.y_positive:.2f}]'
                         if reachable else ''),
            references_clamped=self._clamped,
            error_per_m=math.hypot(*out.error) if out else None,
            pressures_psi=' '.join(f'{p / PSI:.2f}' for p in out.pressures) if out else '',
            owner=self.actuation.owner,
            adapt=params.adapt,
            adapted_samples=self.adaptive.samples if self.adaptive else None,
            adapted_refused=self.adaptive.refused if self.adaptive else None,
            adapt_last=(self.adaptive.last.note or 'accepted') if self.adaptive
            and self.adaptive.last else '',
        )
        return [status]

    def shutdown(self) -> None:
        self.enabled = False
        self._streams.is_open = False
        self.actuation.shutdown()


def main() -> None:
    run(Controller, 'controller')


if __name__ == '__main__':
    main()
