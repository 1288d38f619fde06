"""The reference node: curvature references for a robot's segments from a named profile."""

from __future__ import annotations

from collections.abc import Callable
import math

from geometry_msgs.msg import Vector3Stamped
from rclpy.time import Time
from std_srvs.srv import Trigger

from skin_interfaces.msg import SegmentModel
from skin_model import profiles
from skin_model.config import load_experiment
from skin_model.control import reachable_set, ReachableSet
from skin_model.profiles import Profile
from skin_ros.declarations.reference_parameters import build_profile, ReferenceParameters
from skin_ros.diagnostics import DiagnosticsPublisher, Level, Status, subject_name
from skin_ros.messages import curvature_message, model_of
from skin_ros.names import REFERENCE_SUBJECT, RobotNames
from skin_ros.params import ParameterTable
from skin_ros.qos import COMMAND_PUBLISHER_QOS, LATCHED_QOS
from skin_ros.runner import run, SkinNode
from skin_ros.sample_time import age


class Reference(SkinNode):
    def __init__(self, **kwargs: object) -> None:
        super().__init__('reference', **kwargs)
        self.settings = ParameterTable(self, ReferenceParameters)
        params = self.settings.values
        self.experiment = load_experiment(params.config)
        names = [s.name for s in self.experiment.segments]
        chosen = names if params.segments in ((), ('',)) else list(params.segments)
        for name in chosen:
            self.experiment.segment(name)  # ValueError naming the segment and the known ones
        if len(params.scales) not in (1, len(chosen)):
            raise ValueError(f'parameter scales: expected 1 or {len(chosen)} factors (one per '
                             f'segment of {chosen}), got {len(params.scales)}')
        scales = params.scales * len(chosen) if len(params.scales) == 1 else params.scales
        base = build_profile(params)
        self.profiles: dict[str, Profile] = {
            name: base if scale == 1.0 else profiles.Scaled(base, scale)
            for name, scale in zip(chosen, scales, strict=True)
        }
        self.names = RobotNames(self.experiment.robot)
        self.reference_pubs = {name: self.create_publisher(
            Vector3Stamped, self.names.segment(name).curvature_reference, COMMAND_PUBLISHER_QOS)
            for name in chosen}
        self.frames = {name: self.names.segment(name).frame for name in chosen}
        self.reachable: dict[str, ReachableSet] = {}
        for name in chosen:
            self.create_subscription(SegmentModel, self.names.segment(name).model,
                                     self._model_callback(name), LATCHED_QOS)
        self.create_service(Trigger, self.names.reference_start, self._start)
        self.create_service(Trigger, self.names.reference_stop, self._stop)
        self.create_timer(1.0 / params.rate, self._tick)
        self.diagnostics = DiagnosticsPublisher(self, self._diagnose)
        self.started_at: Time | None = None
        self.finished = False
        self.clamped: dict[str, str] = {}
        self.last: dict[str, tuple[float, float]] = {}
        if params.autostart:
            self._begin()
        self.get_logger().info(
            f'{params.profile} profile of {base.duration:.1f} s for {", ".join(chosen)}; start at '
            f'{self.names.reference_start}')

    @property
    def duration(self) -> float:
        return max(p.duration for p in self.profiles.values())

    def _model_callback(self, name: str) -> Callable[[SegmentModel], None]:
        return lambda msg: self._on_model(name, msg)

    def _on_model(self, name: str, msg: SegmentModel) -> None:
        spec = self.experiment.segment(name)
        try:
            model = model_of(msg).control_model(spec.skin.actuators)
            self.reachable[name] = reachable_set(model, self.experiment.max_pressure)
        except ValueError as error:
            self.refusals.refuse(self.names.segment(name).model, str(error))

    def _begin(self) -> None:
        self.started_at = self.get_clock().now()
        self.finished = False

    def _start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._begin()
        response.success = True
        response.message = f'started: {self.duration:.1f} s of references'
        return response

    def _stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        was = self.started_at is not None
        self.started_at = None
        response.success = True
        response.message = 'stopped; the controllers keep the last reference' if was else \
            'not running'
        return response

    def elapsed(self) -> float:
        """Seconds (ROS time) since the start; 0 before it: the profile's first value holds."""
        if self.started_at is None:
            return 0.0
        return age(self.get_clock().now(), self.started_at)

    def _tick(self) -> None:
        if self.started_at is None and self.last:
            # Stopped after a run: the last references hold (the controllers keep them anyway).
            self._publish(self.last)
            return
        t = self.elapsed()
        if t > self.duration:
            if self.settings.values.loop:
                self._begin()
                t = 0.0
            elif not self.finished:
                self.finished = True
                self.get_logger().info('profile finished: holding its last value')
        references = {}
        for name, profile in self.profiles.items():
            kx, ky = profile.at(t)
            reachable = self.reachable.get(name)
            if reachable is not None:
                cx, cy, clamped = reachable.clamp(kx, ky)
                if clamped:
                    note = (f'({kx:.2f}, {ky:.2f}) 1/m clamped to ({cx:.2f}, {cy:.2f}): beyond '
                            f'what the model reaches at max_pressure')
                    if self.clamped.get(name) != note:
                        self.get_logger().warning(f'{name}: reference {note}',
                                                  throttle_duration_sec=1.0)
                    self.clamped[name] = note
                    kx, ky = cx, cy
            references[name] = (kx, ky)
        self._publish(references)
        if self.started_at is not None:
            self.last = references

    def _publish(self, references: dict[str, tuple[float, float]]) -> None:
        stamp = self.get_clock().now().to_msg()
        for name, (kx, ky) in references.items():
            self.reference_pubs[name].publish(curvature_message(stamp, self.frames[name],
                                                                (kx, ky)))

    def _diagnose(self) -> list[Status]:
        status = Status(subject_name(self, self.names.label(REFERENCE_SUBJECT)),
                        self.experiment.robot)
        running = self.started_at is not None
        elapsed = self.elapsed()
        status.message = ('stopped' if not running else
                          'finished: holding the last value' if self.finished else 'running')
        for name, note in self.clamped.items():
            status.report(Level.WARN, f'{name}: {note}')
        status.set(running=running, finished=self.finished, elapsed_s=elapsed,
                   duration_s=self.duration,
                   remaining_s=max(self.duration - elapsed, 0.0) if running else None,
                   **{f'{name}_reference': f'({v[0]:.3f}, {v[1]:.3f})'
                      for name, v in self.last.items()},
                   **{f'{name}_reachable_x': (f'[{-r.x_negative:.2f}, {r.x_positive:.2f}]')
                      for name, r in self.reachable.items()})
        if not all(math.isfinite(v) for pair in self.last.values() for v in pair):
            status.report(Level.ERROR, 'a reference is not finite')
        return [status]


def main() -> None:
    run(Reference, 'reference')


if __name__ == '__main__':
    main()
