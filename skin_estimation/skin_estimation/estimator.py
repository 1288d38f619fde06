"""The estimator node: sensors/raw -> filtered lengths, curvature and the learned rest geometry."""

from __future__ import annotations

from collections.abc import Mapping
import math

from geometry_msgs.msg import Vector3Stamped
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.subscription import Subscription
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray

from skin_interfaces.msg import SegmentGeometry
from skin_interfaces.srv import LearnGeometry
from skin_model.estimation import (
    Estimate,
    MeasurementOutcome,
    RestMeasurements,
    SegmentEstimator,
)
from skin_model.geometry import RestGeometry
from skin_model.segment_model import Geometry
from skin_model.skin import SENSOR_NAMES
from skin_ros.arrays import ACTUATOR_LABEL, array_message, array_values, SENSOR_LABEL
from skin_ros.declarations.estimator_parameters import EstimatorParameters, MAX_GEOMETRY_DURATION
from skin_ros.diagnostics import DiagnosticsPublisher, Level, Status, subject_name
from skin_ros.messages import curvature_message, fill_geometry, geometry_message
from skin_ros.names import (
    CLOCK,
    CURVATURE,
    GEOMETRY,
    LEARN_GEOMETRY,
    PRESSURE_MEASURED,
    SENSORS_LENGTH,
    SENSORS_RAW,
)
from skin_ros.params import ParameterTable
from skin_ros.qos import LATCHED_QOS, STREAM_PUBLISHER_QOS, STREAM_QOS
from skin_ros.runner import run, SkinNode
from skin_ros.sample_time import SampleTime
from skin_ros.segment import segment_context
from skin_ros.timing import bounded, yield_to_readers

#: How long learn_geometry waits for the first measured pressures of a new subscription, s.
PRESSURE_WAIT = 1.0


class Estimator(SkinNode):
    def __init__(self, **kwargs: object) -> None:
        super().__init__('estimator', **kwargs)
        self.settings = ParameterTable(self, EstimatorParameters, self._apply)
        params = self.settings.values
        self.segment = segment_context(self, params)
        spec = self.segment.spec
        self.pipeline = SegmentEstimator(
            spec.skin,
            spec.curvature_offset,
            alpha=params.alpha,
            offset_mode=params.offset_mode,
            stretch_threshold=params.stretch_threshold,
            stale_timeout=params.stale_timeout,
        )
        # The start-up and requested rest measurements: skin_model, shared with bag replay.
        self.measurements = RestMeasurements(
            spec.skin,
            params.geometry_duration,
            min_samples=params.min_geometry_samples,
            rest_pressure=params.rest_pressure,
        )

        self.sample_time = SampleTime(self)
        topic = self.segment.topic
        self.length_pub = self.create_publisher(Float64MultiArray, topic(SENSORS_LENGTH),
                                                STREAM_PUBLISHER_QOS)
        self.curvature_pub = self.create_publisher(Vector3Stamped, topic(CURVATURE),
                                                   STREAM_PUBLISHER_QOS)
        self.geometry_pub = self.create_publisher(SegmentGeometry, topic(GEOMETRY),
                                                  LATCHED_QOS)
        self.create_subscription(Float64MultiArray, topic(SENSORS_RAW),
                                 self._on_raw, STREAM_QOS)
        # Only a rest measurement reads the measured pressures (an actuated segment fails it): a
        # subscription beside it would wake the node again right after each curvature, when
        # the controller waits for a core.
        self._pressure_subscription: Subscription | None = None
        self._pressures_seen = False  # by the subscription there is now
        self._pressure_arrived: Future | None = None  # resolved by its first sample
        self._requests = 0  # learn_geometry calls not yet begun
        self._follow_pressures()
        # The service is a coroutine that awaits samples: its group must not exclude the
        # subscriptions (a mutually exclusive group stays held while a coroutine waits).
        self.create_service(LearnGeometry, topic(LEARN_GEOMETRY), self._learn_geometry,
                            callback_group=ReentrantCallbackGroup())
        self.diagnostics = DiagnosticsPublisher(self, self._diagnose)

        #: Resolved with the outcome of the measurement under way (a service call awaits it).
        self._measured: Future | None = None
        self._last: Estimate | None = None
        self._bad_input = ''
        self._published = 0
        self._withheld = 0
        self._waiting_for_clock = 0
        self._geometry_note = 'measuring at start-up once readings arrive'
        self.get_logger().info(
            f'segment {self.segment.label} ({self.segment.experiment.source}), '
            f'topics under {self.resolve_topic_name(topic(CURVATURE)).rsplit("/", 1)[0]}/'
        )

    def _now(self) -> float:
        """Return the node's ROS time, s: wall time, or the bag's or the sim's (use_sim_time)."""
        return float(self.sample_time.now().nanoseconds) * 1e-9

    @property
    def geometry(self) -> RestGeometry | None:
        """The geometry curvature is estimated against (None until the first measurement)."""
        return self.pipeline.geometry

    # --- parameters -----------------------------------------------------------------------
    def _apply(self, params: EstimatorParameters) -> None:
        self.pipeline.alpha = params.alpha
        self.pipeline.offset_mode = params.offset_mode
        self.pipeline.stretch_threshold = params.stretch_threshold
        self.pipeline.stale_timeout = params.stale_timeout
        self.measurements.duration = params.geometry_duration
        self.measurements.min_samples = params.min_geometry_samples
        self.measurements.rest_pressure = params.rest_pressure

    # --- samples --------------------------------------------------------------------------
    def _on_raw(self, msg: Float64MultiArray, info: Mapping[str, int]) -> None:
        arrival = self.sample_time.of(info)
        if arrival is None:
            self._waiting_for_clock += 1  # use_sim_time and no /clock yet: the sample has no time
            return
        now = float(arrival.nanoseconds) * 1e-9
        try:
            counts = array_values(msg, SENSOR_LABEL, len(SENSOR_NAMES), 'IC')
        except ValueError as error:
            # Malformed input is refused whole: nothing of it is estimated or published.
            self._bad_input = f'{SENSORS_RAW} refused: {error}'
            self.refusals.refuse(SENSORS_RAW, str(error))
            return
        self._bad_input = ''
        estimate = self.pipeline.update(counts, now)
        self._last = estimate
        # Curvature first: a controller waits on it; the lengths are for the record.
        if estimate.curvature is not None:
            self.curvature_pub.publish(curvature_message(
                arrival.to_msg(), self.segment.frame_id, estimate.curvature))
            yield_to_readers()
            self._published += 1
        else:
            self._withheld += 1
        self.length_pub.publish(array_message(estimate.lengths, SENSOR_LABEL))
        outcome = self.measurements.sample(self.pipeline, estimate, now)
        if outcome is not None:
            self._measurement_ended(outcome)
        self._follow_pressures()

    def _on_pressure(self, msg: Float64MultiArray) -> None:
        try:
            values = array_values(msg, ACTUATOR_LABEL, 4, 'Pa')
        except ValueError as error:
            self.refusals.refuse(PRESSURE_MEASURED, str(error))
            return
        self.measurements.pressures(values)
        self._pressures_seen = True
        arrived = self._pressure_arrived
        if arrived is not None and not arrived.done():
            arrived.set_result(True)

    def _follow_pressures(self) -> None:
        """
        Subscribe to pressure/measured while a rest measurement runs or is to come; else not.

        One is to come while there is no geometry (the start-up measurement, begun by the first
        sample and begun again until one succeeds) and while a learn_geometry call waits.
        """
        wanted = (self.pipeline.geometry is None or self.measurements.running is not None
                  or self._requests > 0)
        if wanted and self._pressure_subscription is None:
            self._pressure_subscription = self.create_subscription(
                Float64MultiArray, self.segment.topic(PRESSURE_MEASURED), self._on_pressure,
                STREAM_QOS)
            self._pressures_seen = False
        elif not wanted and self._pressure_subscription is not None:
            self.destroy_subscription(self._pressure_subscription)
            self._pressure_subscription = None

    # --- geometry -------------------------------------------------------------------------
    def _measurement_ended(self, outcome: MeasurementOutcome) -> None:
        future, self._measured = self._measured, None
        if outcome.geometry is None:
            self._geometry_note = f'last measurement failed: {outcome.error}'
            self.get_logger().warning(f'geometry not measured: {outcome.error}',
                                      throttle_duration_sec=5.0 if outcome.automatic else 0.0)
        else:
            self._set_geometry(outcome.geometry)
        if future is not None:
            future.set_result(outcome)

    def _set_geometry(self, geometry: RestGeometry) -> None:
        self.pipeline.geometry = geometry
        self._geometry_note = ''
        self.geometry_pub.publish(geometry_message(
            Geometry.of(geometry, self._offset()), self.sample_time.now().to_msg(),
            self.segment.frame_id))
        rest = ', '.join(f'{x * 1e3:.2f}' for x in geometry.rest_lengths)
        self.get_logger().info(
            f'geometry: r = {geometry.radius * 1e3:.2f} mm, '
            f'l_seg = {geometry.length * 1e3:.2f} mm (rest lengths {rest} mm), curvature offset '
            f'{self._offset():.3f} 1/m ({self._offset_origin()})'
        )

    def _offset(self) -> float:
        """Return the offset in use once a geometry is set (docs/design.md §5)."""
        offset = self.pipeline.curvature_offset
        assert offset is not None  # configured, or derived when the geometry was set
        return offset

    def _offset_origin(self) -> str:
        if self.pipeline.offset_source == 'configured':
            return f'configured in {self.segment.experiment.source}'
        return f"the skin's {self.pipeline.skin.slack * 1e3:.2f} mm slack over l r"

    async def _learn_geometry(
        self, request: LearnGeometry.Request, response: LearnGeometry.Response
    ) -> LearnGeometry.Response:
        duration = request.duration
        if not (math.isfinite(duration) and 0.0 <= duration <= MAX_GEOMETRY_DURATION):
            response.success = False
            response.message = (
                f'duration must lie in [0, {MAX_GEOMETRY_DURATION:g}] s (0 = default '
                f'{self.settings.values.geometry_duration:g} s), got {duration} s; '
                'nothing measured'
            )
            self.refusals.refuse(LEARN_GEOMETRY, response.message)
            return response
        duration = duration or self.settings.values.geometry_duration
        # One measurement at a time: wait for a running one (the start-up one, or another
        # caller's), then measure this caller's own window.
        self._requests += 1
        try:
            self._follow_pressures()
            if not self._pressures_seen:
                # A new subscription: a window opened before its first sample would not see an
                # actuated segment. A driver publishes them at its rate, so none within
                # PRESSURE_WAIT means there are none to wait for (as without a driver's).
                if self._pressure_arrived is None or self._pressure_arrived.done():
                    self._pressure_arrived = Future()
                await bounded(self, self._pressure_arrived, PRESSURE_WAIT)
            while self.measurements.running is not None:
                await self._measurement_future()
            self.measurements.begin(self._now(), duration)
        finally:
            self._requests -= 1
        outcome: MeasurementOutcome = await self._measurement_future()
        geometry = outcome.geometry
        if geometry is not None:
            response.success = True
            fill_geometry(response, Geometry.of(geometry, self._offset()))
            response.message = (
                f'measured over {duration:g} s: r = {geometry.radius * 1e3:.2f} mm, '
                f'l_seg = {geometry.length * 1e3:.2f} mm'
            )
        else:
            response.success = False
            response.message = (f'geometry not measured ({outcome.error}); the previous one '
                                'stands')
        return response

    def _measurement_future(self) -> Future:
        """Return the Future the measurement under way resolves with its outcome."""
        if self._measured is None:
            self._measured = Future()
        return self._measured

    # --- diagnostics ----------------------------------------------------------------------
    def _diagnose(self) -> list[Status]:
        now = self._now()
        # No sample closed the window: the readings stopped while measuring.
        outcome = self.measurements.expire(self.pipeline, now, self.pipeline.stale_timeout)
        if outcome is not None:
            self._measurement_ended(outcome)
        status = Status(subject_name(self, self.segment.label), self.segment.label)
        last = self._last
        problems = last.problems if last is not None else ()
        if self.pipeline.is_stale(now):
            status.report(Level.ERROR, f'no curvature: {self.pipeline.stale_reason(now)}')
        elif self._bad_input:
            status.report(Level.ERROR, f'no curvature: {self._bad_input}')
        elif last is not None and last.curvature is None:
            # Before the first geometry this is start-up, not a fault.
            status.report(Level.ERROR if self.geometry else Level.WARN,
                          f'no curvature: {last.reason}')
        elif problems:
            status.report(Level.WARN, 'curvature from the sane sensors; ' + '; '.join(problems))
        if not self.sample_time.now().nanoseconds:
            status.report(Level.WARN, f'use_sim_time: waiting for {CLOCK}; {SENSORS_RAW} not used')
        geometry = self.geometry
        status.set(
            curvature_published=self._published,
            curvature_withheld=self._withheld,
            samples_before_clock=self._waiting_for_clock,
            methods=', '.join(last.methods) if last is not None and last.curvature else '',
            alpha=self.pipeline.alpha,
            offset_mode=self.pipeline.offset_mode,
            curvature_offset_per_m=self.pipeline.curvature_offset,
            offset_source=self.pipeline.offset_source,
            smallest_bend_per_m=self.pipeline.smallest_bend,
            radius_m=geometry.radius if geometry else None,
            length_m=geometry.length if geometry else None,
            geometry_note=self._geometry_note,
        )
        for name, reading in zip(SENSOR_NAMES, last.sensors if last else (), strict=False):
            status.values[f'sensor_{name}'] = (
                f'{reading.length * 1e3:.2f} mm' if reading.sane else reading.problem
            )
        self._published = self._withheld = 0
        return [status]


def main() -> None:
    run(Estimator, 'estimator')


if __name__ == '__main__':
    main()
