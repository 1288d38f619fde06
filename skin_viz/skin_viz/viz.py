"""The viz node: the stack's shape as MarkerArray and tip poses, optionally a Rerun web view."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TYPE_CHECKING

from geometry_msgs.msg import PointStamped, PoseStamped, Vector3Stamped
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

from skin_interfaces.msg import SegmentGeometry, SegmentModel
from skin_model.config import load_experiment
from skin_ros.arrays import ACTUATOR_LABEL, array_values, nanoseconds_of
from skin_ros.declarations.viz_parameters import VizParameters
from skin_ros.diagnostics import DiagnosticsPublisher, Level, Status, subject_name
from skin_ros.messages import curvature_of
from skin_ros.names import (
    CURVATURE,
    CURVATURE_REFERENCE,
    GEOMETRY,
    GROUND_TRUTH_CURVATURE,
    MODEL,
    PRESSURE_MEASURED,
    RobotNames,
    STACK_SUBJECT,
    TIP_TARGET,
)
from skin_ros.params import ParameterTable
from skin_ros.qos import LATCHED_QOS, STREAM_QOS
from skin_ros.runner import run, SkinNode
from skin_viz.markers import MarkerBuilder, tip_pose
from skin_viz.scene import ESTIMATED, Scene, TRUE

if TYPE_CHECKING:
    from skin_viz.foxglove_server import FoxgloveServer
    from skin_viz.rerun_view import RerunView, WebViewer



class Viz(SkinNode):
    def __init__(self, **kwargs: object) -> None:
        super().__init__('viz', **kwargs)
        self.settings = ParameterTable(self, VizParameters)
        params = self.settings.values
        self.experiment = load_experiment(params.config)
        robot = self.experiment.robot
        names = [s.name for s in self.experiment.segments]
        self.scene = Scene(robot, [(s.name, s.radius, s.length) for s in self.experiment.segments],
                           params.samples, params.stale_after)
        self.markers = MarkerBuilder(robot, self.experiment.max_pressure)
        self.names = RobotNames(robot)
        self.frame = self.names.base_frame
        #: The newest message of each topic since the last update, with what takes it in.
        self._inbox: dict[str, tuple[Callable[[Any, float], None], Any]] = {}
        self.updates = 0
        self.marker_pub = self.create_publisher(MarkerArray, self.names.markers, STREAM_QOS)
        self.pose_pubs = {
            ESTIMATED: {name: self.create_publisher(
                PoseStamped, self.names.segment(name).tip_pose, STREAM_QOS) for name in names},
            TRUE: {name: self.create_publisher(
                PoseStamped, self.names.segment(name).ground_truth_tip_pose, STREAM_QOS)
                for name in names},
        }
        for name in names:
            segment = self.names.segment(name)
            inputs: list[tuple[Any, str, Callable[[Any, float], None], Any]] = [
                (Vector3Stamped, CURVATURE, self._curvature(name, ESTIMATED), STREAM_QOS),
                (Vector3Stamped, CURVATURE_REFERENCE, self._reference(name), STREAM_QOS),
                (Float64MultiArray, PRESSURE_MEASURED, self._pressures(name), STREAM_QOS),
                (SegmentGeometry, GEOMETRY, self._geometry(name, GEOMETRY), LATCHED_QOS),
                (SegmentModel, MODEL, self._geometry(name, MODEL), LATCHED_QOS),
            ]
            if params.truth:
                inputs.append((Vector3Stamped, GROUND_TRUTH_CURVATURE,
                               self._curvature(name, TRUE), STREAM_QOS))
            for kind, topic, take, qos in inputs:
                self.create_subscription(kind, segment(topic),
                                         self._deliver(segment(topic), take), qos)
        self.create_subscription(PointStamped, self.names.tip_target,
                                 self._deliver(TIP_TARGET, self._on_target), STREAM_QOS)
        self.web: WebViewer | None = None
        self.view: RerunView | None = None
        self.web_restarts = 0
        self._web_exit = ''  # how the last web viewer ended, for /diagnostics
        if params.web:
            self._start_web(params.grpc_port, params.web_port)
        self.foxglove: FoxgloveServer | None = None
        if params.foxglove:
            # Imported here: without foxglove:=true the node neither loads nor pays for the SDK.
            from skin_viz.foxglove_server import FoxgloveServer

            self.foxglove = FoxgloveServer(
                self, [f'/{robot}', '/diagnostics'], params.foxglove_address,
                params.foxglove_port, f'skin_viz {robot}')
        self.create_timer(1.0 / params.rate, self._tick)
        self.diagnostics = DiagnosticsPublisher(self, self._diagnose)
        self.get_logger().info(
            f'{robot}: {", ".join(names)} as {self.names.markers} (frame {self.frame}) at '
            f'{params.rate:g} Hz' + (f'; web view at {self.web.url}' if self.web else '')
            + (f'; Foxglove at {self.foxglove_url}' if self.foxglove else ''))

    @property
    def foxglove_url(self) -> str:
        if self.foxglove is None:
            return ''
        return f'ws://{self.settings.values.foxglove_address}:{self.foxglove.port}'


    def _start_web(self, grpc_port: int, web_port: int) -> None:
        # Imported here: without web:=true the node neither loads nor pays for the SDK.
        import rerun as rr

        from skin_viz.rerun_view import RerunView, WebViewer

        web = WebViewer(grpc_port, web_port)
        self.web = web
        recording = rr.RecordingStream(f'skin_viz {self.experiment.robot}')
        recording.connect_grpc(web.grpc_url)
        # On sim time the node's clock is the plant's: its seconds go on a duration timeline.
        sim_time = bool(self.get_parameter('use_sim_time').value)
        self.view = RerunView(recording, self.scene, sim_time)

    def _watch_web(self) -> None:
        """Start the web viewer again, on the same ports, when its process has ended."""
        web = self.web
        if web is None or (code := web.process.poll()) is None:
            return
        # The viewer is a child process: nothing else would notice it gone, and the page the
        # user has open would stay blank while /diagnostics still offered its address.
        self.web_restarts += 1
        self._web_exit = f'the rerun web viewer exited with {code}'
        self.get_logger().error(f'{self._web_exit}: starting it again on ports '
                                f'{web.grpc_port} and {web.web_port}')
        if self.view is not None:
            self.view.recording.disconnect()
        self.web = self.view = None
        # A viewer that cannot be started again raises here and stops the node loudly.
        self._start_web(web.grpc_port, web.web_port)

    # --- input ---------------------------------------------------------------------------------
    def _now(self) -> float:
        return float(self.get_clock().now().nanoseconds) * 1e-9

    def _deliver(self, topic: str,
                 take: Callable[[Any, float], None]) -> Callable[[Any], None]:
        # A subscription only keeps the newest message: the update takes each in once, at its
        # own time, so 100 Hz streams cost no more than an idle node's callbacks.
        def post(msg: Any) -> None:
            self._inbox[topic] = (take, msg)
        return post

    def _refuse(self, topic: str, error: ValueError) -> None:
        self.refusals.refuse(topic, str(error))

    def _curvature(self, name: str, kind: str) -> Callable[[Vector3Stamped, float], None]:
        def on_curvature(msg: Vector3Stamped, now: float) -> None:
            stamp = nanoseconds_of(msg.header.stamp)
            try:
                self.scene.set_curvature(name, kind, *curvature_of(msg), stamp, now)
            except ValueError as error:
                self._refuse(f'{name} {kind} curvature', error)
        return on_curvature

    def _reference(self, name: str) -> Callable[[Vector3Stamped, float], None]:
        def on_reference(msg: Vector3Stamped, now: float) -> None:
            stamp = nanoseconds_of(msg.header.stamp)
            try:
                self.scene.set_reference(name, *curvature_of(msg), stamp, now)
            except ValueError as error:
                self._refuse(f'{name} {CURVATURE_REFERENCE}', error)
        return on_reference

    def _pressures(self, name: str) -> Callable[[Float64MultiArray, float], None]:
        def on_pressures(msg: Float64MultiArray, now: float) -> None:
            try:
                values = array_values(msg, ACTUATOR_LABEL, 4, 'Pa')
                self.scene.set_pressures(name, values, now)
            except ValueError as error:
                self._refuse(f'{name} {PRESSURE_MEASURED}', error)
        return on_pressures

    def _geometry(self, name: str, source: str) -> Callable[[Any, float], None]:
        def on_geometry(msg: SegmentGeometry | SegmentModel, now: float) -> None:
            try:
                self.scene.set_geometry(name, msg.radius, msg.length, source)
            except ValueError as error:
                self._refuse(f'{name} {source}', error)
        return on_geometry

    def _on_target(self, msg: PointStamped, now: float) -> None:
        if msg.header.frame_id not in ('', self.frame):
            self._refuse(TIP_TARGET, ValueError(
                f'frame_id must be {self.frame!r}, got {msg.header.frame_id[:60]!r}'))
            return
        try:
            self.scene.set_target(msg.point.x, msg.point.y, msg.point.z, now)
        except ValueError as error:
            self._refuse(TIP_TARGET, error)

    # --- output --------------------------------------------------------------------------------
    def _tick(self) -> None:
        self._watch_web()
        now = self._now()
        inbox, self._inbox = self._inbox, {}
        for take, msg in inbox.values():
            take(msg, now)
        truth = self.settings.values.truth
        self.marker_pub.publish(self.markers.update(self.scene, now, truth))
        for kind in (ESTIMATED, TRUE) if truth else (ESTIMATED,):
            for shown in self.scene.shown(kind, now):
                self.pose_pubs[kind][shown.state.name].publish(
                    tip_pose(self.frame, shown.shape.tip, shown.sample.stamp))
        if self.view is not None:
            self._log_view(now, truth)
        self.updates += 1

    def _log_view(self, now: float, truth: bool) -> None:
        view = self.view
        assert view is not None
        view.at(now)
        for state in self.scene.segments:
            for series, sample in ((ESTIMATED, state.estimated), ('reference', state.reference),
                                   (TRUE, state.true if truth else None)):
                if sample is not None and self.scene.fresh(sample.received, now):
                    view.curvature(state.name, series, sample.x, sample.y)
            if state.pressures is not None and self.scene.fresh(state.pressures_received, now):
                view.pressures(state.name, state.pressures)
        view.stack(self.scene, now, truth)

    def _diagnose(self) -> list[Status]:
        status = Status(subject_name(self, self.names.label(STACK_SUBJECT)),
                        self.experiment.robot)
        now = self._now()
        shown = {s.state.name for s in self.scene.shown(ESTIMATED, now)}
        missing = [s.name for s in self.scene.segments if s.name not in shown]
        if missing:
            status.report(Level.WARN, f'no fresh curvature of {", ".join(missing)}: not drawn')
        if self.web_restarts:
            status.report(Level.WARN, f'{self._web_exit}; started again ({self.web_restarts} '
                          'restarts)')
        if self.foxglove is not None and self.foxglove.unknown:
            status.report(Level.WARN, 'not offered to Foxglove (type not installed here): '
                          + ', '.join(sorted(self.foxglove.unknown)))
        fox = self.foxglove
        status.set(foxglove_url=self.foxglove_url,
                   foxglove_topics=len(fox.topics) if fox else 0,
                   foxglove_subscribed=','.join(fox.subscribed) if fox else '')
        status.set(updates=self.updates, drawn=','.join(sorted(shown)),
                   web_url=self.web.url if self.web else '', web_restarts=self.web_restarts,
                   **{f'{s.name}_geometry': f'{s.geometry_source} r={s.radius:.4g} m '
                      f'l={s.length:.4g} m' for s in self.scene.segments})
        return [status]

    def shutdown(self) -> None:
        if self.foxglove is not None:
            self.foxglove.close()
        if self.view is not None:
            self.view.recording.flush()
            self.view.recording.disconnect()
        if self.web is not None:
            self.web.close()


def main(args: list[str] | None = None) -> None:
    run(Viz, 'viz', args)

