"""The estimator node: sensors/raw -> filtered lengths, curvature and the learned rest geometry."""

from __future__ import annotations

from dataclasses import dataclass
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray

from skin_estimation.common import (
    array_message,
    array_values,
    declare_segment,
    describe,
    LATCHED_QOS,
    parameter_error,
    run,
    STREAM_QOS,
)
from skin_interfaces.msg import SegmentGeometry
from skin_interfaces.srv import LearnGeometry
from skin_model.estimation import (
    DEFAULT_GEOMETRY_DURATION,
    DEFAULT_MIN_GEOMETRY_SAMPLES,
    DEFAULT_REST_PRESSURE,
    DEFAULT_STALE_TIMEOUT,
    Estimate,
    GeometryError,
    OFFSET_MODES,
    RestSampler,
    SegmentEstimator,
)
from skin_model.filters import DEFAULT_ALPHA
from skin_model.geometry import RestGeometry
from skin_model.kinematics import STRETCH_THRESHOLD
from skin_model.skin import SENSOR_NAMES
from skin_model.validation import in_range

#: Longest geometry window a learn_geometry request may ask for (s).
MAX_GEOMETRY_DURATION = 60.0


@dataclass
class _Measurement:
    sampler: RestSampler
    future: Future
    automatic: bool  # the start-up measurement, repeated until it succeeds


def _check_min_samples(value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f'must be an integer >= 1 (samples), got {value!r}')


def _check_offset_mode(value: object) -> None:
    if value not in OFFSET_MODES:
        raise ValueError(f'must be one of {", ".join(OFFSET_MODES)}, got {value!r}')


class Estimator(Node):
    def __init__(self, **kwargs: object) -> None:
        super().__init__('estimator', **kwargs)
        self.segment = declare_segment(self)
        spec = self.segment.spec
        self.declare_parameter(
            'alpha',
            DEFAULT_ALPHA,
            describe(
                'exponential filter decay rate, s_f = alpha s_r + (1 - alpha) s_f,prev '
                '(2019 §III-B), unitless in (0, 1]',
                low=0.0,
                high=1.0,
            ),
        )
        self.declare_parameter(
            'offset_mode',
            'per_axis',
            describe(
                'where the curvature offset e goes: per_axis (each axis measured by one '
                'stretched sensor) or magnitude (2018 Eq 5 on |kappa|)'
            ),
        )
        self.declare_parameter(
            'stretch_threshold',
            STRETCH_THRESHOLD,
            describe(
                'strain over its rest length a vertical sensor must exceed to count as '
                'stretched (unitless)',
                low=0.0,
                high=0.1,
            ),
        )
        self.declare_parameter(
            'stale_timeout',
            DEFAULT_STALE_TIMEOUT,
            describe('no sensors/raw for this long (s) and the readings are stale',
                     low=0.01, high=10.0),
        )
        self.declare_parameter(
            'geometry_duration',
            DEFAULT_GEOMETRY_DURATION,
            describe('averaging window of a geometry measurement when learn_geometry asks for 0 '
                     'and at start-up, s', low=0.05, high=MAX_GEOMETRY_DURATION),
        )
        self.declare_parameter(
            'min_geometry_samples',
            DEFAULT_MIN_GEOMETRY_SAMPLES,
            describe('fewest samples with all six sensors sane a geometry measurement averages',
                     low=1, high=100000, integer=True),
        )
        self.declare_parameter(
            'rest_pressure',
            DEFAULT_REST_PRESSURE,
            describe('highest measured gauge pressure, Pa, that still counts as unactuated '
                     'while measuring the geometry', low=0.0, high=100e3),
        )
        self.pipeline = SegmentEstimator(
            spec.skin,
            spec.curvature_offset,
            alpha=self._param('alpha'),
            offset_mode=self._param('offset_mode'),
            stretch_threshold=self._param('stretch_threshold'),
            stale_timeout=self._param('stale_timeout'),
        )
        _check_min_samples(self._param('min_geometry_samples'))
        self.add_on_set_parameters_callback(self._on_set_parameters)

        topic = self.segment.topic
        self.length_pub = self.create_publisher(Float64MultiArray, topic('sensors/length'),
                                                STREAM_QOS)
        self.curvature_pub = self.create_publisher(Vector3Stamped, topic('curvature'),
                                                   STREAM_QOS)
        self.geometry_pub = self.create_publisher(SegmentGeometry, topic('geometry'),
                                                  LATCHED_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Float64MultiArray, topic('sensors/raw'), self._on_raw,
                                 STREAM_QOS)
        self.create_subscription(Float64MultiArray, topic('pressure/measured'),
                                 self._on_pressure, STREAM_QOS)
        # The service is a coroutine that awaits samples: its group must not exclude the
        # subscriptions (a mutually exclusive group stays held while a coroutine waits).
        self.create_service(LearnGeometry, topic('learn_geometry'), self._learn_geometry,
                            callback_group=ReentrantCallbackGroup())
        self.create_timer(1.0, self._diagnostics)

        self._measurement: _Measurement | None = None
        self._last: Estimate | None = None
        self._bad_input = ''
        self._published = 0
        self._withheld = 0
        self._geometry_note = 'measuring at start-up once readings arrive'
        self.get_logger().info(
            f'segment {self.segment.robot}/{spec.name} ({self.segment.experiment.source}), '
            f'topics under {self.resolve_topic_name(topic("curvature")).rsplit("/", 1)[0]}/'
        )

    def _param(self, name: str):  # type: ignore[no-untyped-def]
        return self.get_parameter(name).value

    @property
    def geometry(self) -> RestGeometry | None:
        """The geometry curvature is estimated against (None until the first measurement)."""
        return self.pipeline.geometry

    # --- parameters -----------------------------------------------------------------------
    def _on_set_parameters(self, params: list[rclpy.Parameter]) -> SetParametersResult:
        trial = SegmentEstimator(self.pipeline.skin, self.pipeline.curvature_offset)
        checks = {
            'alpha': lambda v: setattr(trial, 'alpha', v),
            'offset_mode': _check_offset_mode,
            'stretch_threshold': lambda v: setattr(trial, 'stretch_threshold', v),
            'stale_timeout': lambda v: setattr(trial, 'stale_timeout', v),
            'geometry_duration': lambda v: in_range('geometry_duration', v, 0.05,
                                                    MAX_GEOMETRY_DURATION, 's'),
            'min_geometry_samples': _check_min_samples,
            'rest_pressure': lambda v: in_range('rest_pressure', v, 0.0, 100e3, 'Pa'),
        }
        reason = parameter_error(params, checks)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        for param in params:
            if param.name in ('alpha', 'offset_mode', 'stretch_threshold', 'stale_timeout'):
                setattr(self.pipeline, param.name, param.value)
        return SetParametersResult(successful=True)

    # --- samples --------------------------------------------------------------------------
    def _on_raw(self, msg: Float64MultiArray) -> None:
        arrival = self.get_clock().now()
        now = time.monotonic()
        try:
            counts = array_values(msg, 'sensor', len(SENSOR_NAMES), 'IC')
        except ValueError as error:
            # Malformed input is refused whole: nothing of it is estimated or published.
            self._bad_input = f'sensors/raw refused: {error}'
            self.get_logger().warning(self._bad_input, throttle_duration_sec=1.0)
            return
        self._bad_input = ''
        estimate = self.pipeline.update(counts, now)
        self._last = estimate
        self.length_pub.publish(array_message(estimate.lengths, 'sensor'))
        if estimate.curvature is not None:
            msg_out = Vector3Stamped()
            msg_out.header.stamp = arrival.to_msg()
            msg_out.header.frame_id = self.segment.frame_id
            msg_out.vector.x, msg_out.vector.y = estimate.curvature
            self.curvature_pub.publish(msg_out)
            self._published += 1
        else:
            self._withheld += 1
        self._feed_measurement(estimate, now)

    def _on_pressure(self, msg: Float64MultiArray) -> None:
        if self._measurement is None:
            return
        try:
            values = array_values(msg, 'actuator', 4, 'Pa')
        except ValueError as error:
            self.get_logger().warning(f'pressure/measured refused: {error}',
                                      throttle_duration_sec=1.0)
            return
        self._measurement.sampler.add_pressures(values)

    # --- geometry -------------------------------------------------------------------------
    def _begin_measurement(self, duration: float, automatic: bool) -> _Measurement:
        sampler = RestSampler(
            self.pipeline.skin,
            duration,
            time.monotonic(),
            min_samples=self._param('min_geometry_samples'),
            rest_pressure=self._param('rest_pressure'),
        )
        self._measurement = _Measurement(sampler, Future(), automatic)
        return self._measurement

    def _feed_measurement(self, estimate: Estimate, now: float) -> None:
        if self._measurement is None:
            if self.geometry is None and estimate.all_sane:
                # Start-up: measure as soon as sane readings arrive (2019 §V-A: at power-up).
                self._begin_measurement(self._param('geometry_duration'), automatic=True)
            return
        measurement = self._measurement
        measurement.sampler.add(estimate)
        if measurement.sampler.done(now):
            self._finish_measurement()

    def _finish_measurement(self) -> None:
        measurement = self._measurement
        assert measurement is not None
        self._measurement = None
        try:
            geometry = measurement.sampler.result()
        except GeometryError as error:
            self._geometry_note = f'last measurement failed: {error}'
            self.get_logger().warning(f'geometry not measured: {error}',
                                      throttle_duration_sec=5.0 if measurement.automatic else 0.0)
            measurement.future.set_result(error)
            return
        self._set_geometry(geometry)
        measurement.future.set_result(geometry)

    def _set_geometry(self, geometry: RestGeometry) -> None:
        self.pipeline.geometry = geometry
        self._geometry_note = ''
        msg = SegmentGeometry()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.segment.frame_id
        _fill_geometry(msg, geometry, self.pipeline.curvature_offset)
        self.geometry_pub.publish(msg)
        rest = ', '.join(f'{x * 1e3:.2f}' for x in geometry.rest_lengths)
        self.get_logger().info(
            f'geometry: r = {geometry.radius * 1e3:.2f} mm, '
            f'l_seg = {geometry.length * 1e3:.2f} mm (rest lengths {rest} mm)'
        )

    async def _learn_geometry(
        self, request: LearnGeometry.Request, response: LearnGeometry.Response
    ) -> LearnGeometry.Response:
        duration = request.duration
        if not (math.isfinite(duration) and 0.0 <= duration <= MAX_GEOMETRY_DURATION):
            response.success = False
            response.message = (
                f'duration must lie in [0, {MAX_GEOMETRY_DURATION:g}] s (0 = default '
                f'{self._param("geometry_duration"):g} s), got {duration} s; nothing measured'
            )
            return response
        duration = duration or self._param('geometry_duration')
        # One measurement at a time: wait for a running one (the start-up one, or another
        # caller's), then measure this caller's own window.
        while self._measurement is not None:
            await self._measurement.future
        outcome = await self._begin_measurement(duration, automatic=False).future
        if isinstance(outcome, RestGeometry):
            response.success = True
            _fill_geometry(response, outcome, self.pipeline.curvature_offset)
            response.message = (
                f'measured over {duration:g} s: r = {outcome.radius * 1e3:.2f} mm, '
                f'l_seg = {outcome.length * 1e3:.2f} mm'
            )
        else:
            response.success = False
            response.message = f'geometry not measured ({outcome}); the previous one stands'
        return response

    # --- diagnostics ----------------------------------------------------------------------
    def _diagnostics(self) -> None:
        now = time.monotonic()
        measurement = self._measurement
        if measurement is not None:
            sampler = measurement.sampler
            if now - sampler.started_at > sampler.duration + self.pipeline.stale_timeout:
                # No sample closed the window: the readings stopped while measuring.
                self._finish_measurement()
        status = DiagnosticStatus(
            name=f'{self.get_name()}: {self.segment.robot}/{self.segment.spec.name}',
            hardware_id=f'{self.segment.robot}/{self.segment.spec.name}',
        )
        last = self._last
        problems = last.problems if last is not None else ()
        if self.pipeline.is_stale(now):
            status.level = DiagnosticStatus.ERROR
            status.message = f'no curvature: {self.pipeline.stale_reason(now)}'
        elif self._bad_input:
            status.level = DiagnosticStatus.ERROR
            status.message = f'no curvature: {self._bad_input}'
        elif last is not None and last.curvature is None:
            # Before the first geometry this is start-up, not a fault.
            status.level = DiagnosticStatus.ERROR if self.geometry else DiagnosticStatus.WARN
            status.message = f'no curvature: {last.reason}'
        elif problems:
            status.level = DiagnosticStatus.WARN
            status.message = 'curvature from the sane sensors; ' + '; '.join(problems)
        else:
            status.level = DiagnosticStatus.OK
            status.message = 'ok'
        values = {
            'curvature_published': str(self._published),
            'curvature_withheld': str(self._withheld),
            'methods': ', '.join(last.methods) if last is not None and last.curvature else '',
            'alpha': f'{self.pipeline.alpha:g}',
            'offset_mode': self.pipeline.offset_mode,
            'curvature_offset_per_m': f'{self.pipeline.curvature_offset:g}',
            'geometry': self._geometry_text(),
        }
        for name, reading in zip(SENSOR_NAMES, last.sensors if last else (), strict=False):
            values[f'sensor_{name}'] = (
                f'{reading.length * 1e3:.2f} mm' if reading.sane else reading.problem
            )
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        self._published = self._withheld = 0
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status.append(status)
        self.diag_pub.publish(array)

    def _geometry_text(self) -> str:
        geometry = self.geometry
        if geometry is None:
            return f'none yet ({self._geometry_note})'
        text = f'r = {geometry.radius * 1e3:.2f} mm, l_seg = {geometry.length * 1e3:.2f} mm'
        return f'{text}; {self._geometry_note}' if self._geometry_note else text


def _fill_geometry(
    msg: SegmentGeometry | LearnGeometry.Response, geometry: RestGeometry, offset: float
) -> None:
    msg.radius = geometry.radius
    msg.length = geometry.length
    msg.rest_lengths = [float(x) for x in geometry.rest_lengths]
    msg.curvature_offset = offset


def main() -> None:
    run(Estimator, 'estimator')


if __name__ == '__main__':
    main()
