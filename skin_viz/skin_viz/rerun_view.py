"""
The Rerun view of a stack: what is logged where, the layout, and the local web viewer.

Entities, under the robot's name: ``<robot>/stack/{estimated,true}/<segment>`` (the backbone as a
line strip of the segment's radius), ``<robot>/stack/tips/{estimated,true}`` and
``<robot>/stack/target`` (points), ``<robot>/curvature/<segment>/{x,y}/{estimated,reference,true}``
and ``<robot>/pressure/<segment>/p1..p4`` (scalars, 1/m and Pa), on the time the data carry: the
timestamp timeline ``time`` (UTC) for wall-clock data, the duration timeline ``sim_time`` (s of
the plant's clock) for a graph on ``use_sim_time``, whose seconds are no date. The live node and
the bag converter log through this one class.

The viewer's "latency" badge is its own end-to-end figure: from each row's log call in the SDK
(its RowId's wall-clock time) to the viewer ingesting it, whichever timeline the row is on. A page
opened after the node started receives the server's history first, and the badge shows the age of
that backlog until the viewer has caught up.

The web viewer is the ``rerun`` executable the rerun-sdk wheel ships, started with
``--serve-web --bind 127.0.0.1``: the SDK's in-process servers listen on every interface, this one
on loopback only. Its analytics are switched off (``RERUN_ANALYTICS=false``) and the viewer page is
pointed at a local examples manifest, so nothing of it goes to the internet.
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path
import signal
import socket
import subprocess
import time
from urllib.parse import quote

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from skin_viz.markers import ESTIMATED_COLOUR, TARGET_COLOUR, TRUE_COLOUR
from skin_viz.scene import ESTIMATED, KINDS, Scene, TRUE

TIMELINE = 'time'
SIM_TIMELINE = 'sim_time'
#: Series colours: estimated, reference, true (as in the 3D view; the reference in green).
_RGB = {ESTIMATED: ESTIMATED_COLOUR, 'reference': TARGET_COLOUR, TRUE: TRUE_COLOUR}
_PRESSURE_COLOURS = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189)]
LOOPBACK = '127.0.0.1'
#: Radius of the true backbone's line as a share of the segment radius.
TRUE_LINE = 0.3


def _rgb(colour: tuple[float, ...]) -> list[int]:
    return [round(255 * c) for c in colour[:3]]


def blueprint(robot: str, segments: list[str], height: float) -> rrb.Blueprint:
    """
    Lay out the 3D stack left, curvature per segment and axis and pressures right.

    ``height`` (m), the unbent stack's length, places the camera to see all of it.
    """
    rows = []
    for name in segments:
        rows.append(rrb.Horizontal(
            rrb.TimeSeriesView(origin=f'{robot}/curvature/{name}/x',
                               name=f'{name} kappa_x (1/m)'),
            rrb.TimeSeriesView(origin=f'{robot}/curvature/{name}/y',
                               name=f'{name} kappa_y (1/m)'),
            rrb.TimeSeriesView(origin=f'{robot}/pressure/{name}', name=f'{name} pressure (Pa)'),
        ))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin=f'{robot}/stack', name=f'{robot} stack (m)',
                              eye_controls=rrb.EyeControls3D(
                                  position=(1.1 * height, -1.1 * height, 0.9 * height),
                                  look_target=(0.0, 0.0, 0.45 * height), eye_up=(0.0, 0.0, 1.0))),
            rrb.Vertical(*rows),
            column_shares=[2, 3],
        ),
        collapse_panels=True,
    )


class RerunView:
    """Logs a scene to a Rerun recording: the 3D stack at a time, and the series as they come."""

    def __init__(self, recording: rr.RecordingStream, scene: Scene,
                 sim_time: bool = False) -> None:
        self.recording = recording
        self.sim_time = sim_time
        self.robot = robot = scene.robot
        self.segments = segments = [s.name for s in scene.segments]
        self._drawn: dict[str, set[str]] = {kind: set() for kind in KINDS}
        height = sum(s.length for s in scene.segments)
        recording.send_blueprint(blueprint(robot, segments, height))
        root = f'{robot}/stack'
        # The base frame's z is the unbent segment axis (REP 103 right-handed).
        recording.log(root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for name in segments:
            for axis in ('x', 'y'):
                for series in (ESTIMATED, 'reference', TRUE):
                    recording.log(f'{robot}/curvature/{name}/{axis}/{series}',
                                  rr.SeriesLines(colors=[_rgb(_RGB[series])], names=[series],
                                                 widths=[1.5]), static=True)
            for k in range(4):
                recording.log(f'{robot}/pressure/{name}/p{k + 1}',
                              rr.SeriesLines(colors=[_PRESSURE_COLOURS[k]], names=[f'p{k + 1}']),
                              static=True)

    def at(self, seconds: float) -> None:
        """
        Set the time of what is logged next: ``seconds`` on the feeder's clock.

        Since the epoch on ``time`` for wall-clock data; since the plant's start on ``sim_time``
        (a duration, not a date) when the feeder runs on sim time.
        """
        if self.sim_time:
            self.recording.set_time(SIM_TIMELINE, duration=seconds)
        else:
            self.recording.set_time(TIMELINE, timestamp=seconds)

    def curvature(self, segment: str, series: str, x: float, y: float) -> None:
        base = f'{self.robot}/curvature/{segment}'
        self.recording.log(f'{base}/x/{series}', rr.Scalars(x))
        self.recording.log(f'{base}/y/{series}', rr.Scalars(y))

    def pressures(self, segment: str, values: tuple[float, ...]) -> None:
        for k, value in enumerate(values):
            self.recording.log(f'{self.robot}/pressure/{segment}/p{k + 1}', rr.Scalars(value))

    def stack(self, scene: Scene, now: float, truth: bool = True) -> None:
        """Log the 3D stack at ``now``: backbones, tips, target; clear where a segment went."""
        root = f'{self.robot}/stack'
        for kind in KINDS:
            shown = scene.shown(kind, now) if kind == ESTIMATED or truth else []
            colour = _rgb(ESTIMATED_COLOUR if kind == ESTIMATED else TRUE_COLOUR)
            # The estimate as a tube of the segment's radius, the truth as a thin line inside
            # it: where the estimate is wrong, the truth leaves the tube.
            share = 1.0 if kind == ESTIMATED else TRUE_LINE
            names = set()
            for item in shown:
                names.add(item.state.name)
                self.recording.log(f'{root}/{kind}/{item.state.name}', rr.LineStrips3D(
                    [item.shape.backbone], radii=[share * item.state.radius], colors=[colour]))
            for name in self._drawn[kind] - names:
                self.recording.log(f'{root}/{kind}/{name}', rr.Clear(recursive=False))
            self._drawn[kind] = names
            if shown:
                tips = np.array([item.shape.tip[:3, 3] for item in shown])
                self.recording.log(f'{root}/tips/{kind}', rr.Points3D(
                    tips, radii=[0.25 * shown[-1].state.radius], colors=[colour],
                    labels=[item.state.name for item in shown] if kind == ESTIMATED else None))
            else:
                self.recording.log(f'{root}/tips/{kind}', rr.Clear(recursive=False))
        if scene.target is not None and scene.fresh(scene.target_received, now):
            self.recording.log(f'{root}/target', rr.Points3D(
                [scene.target], radii=[0.3 * scene.segments[-1].radius],
                colors=[_rgb(TARGET_COLOUR)]))


def free_port() -> int:
    """Return a TCP port free on the loopback interface now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((LOOPBACK, 0))
        port: int = probe.getsockname()[1]
        return port


def rerun_executable() -> Path:
    """Return the ``rerun`` viewer and server executable of the installed rerun-sdk wheel."""
    import rerun_cli

    path = Path(rerun_cli.__file__).resolve().parent / 'rerun'
    if not os.access(path, os.X_OK):
        raise RuntimeError(f'rerun-sdk is installed without its rerun executable ({path})')
    return path


def _die_with_parent() -> None:
    # PR_SET_PDEATHSIG: the server goes when the node goes, even when the node is killed.
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGTERM)


class WebViewer:
    """The Rerun web viewer and its gRPC server on 127.0.0.1, in a child process."""

    def __init__(self, grpc_port: int = 0, web_port: int = 0, timeout: float = 20.0) -> None:
        self.grpc_port = grpc_port or free_port()
        self.web_port = web_port or free_port()
        env = dict(os.environ, RERUN_ANALYTICS='false')
        command = [str(rerun_executable()), '--serve-web', '--bind', LOOPBACK,
                   '--port', str(self.grpc_port), '--web-viewer-port', str(self.web_port),
                   '--server-memory-limit', '512MiB']
        self.process = subprocess.Popen(command, env=env, stdin=subprocess.DEVNULL,
                                        preexec_fn=_die_with_parent)
        try:
            self._wait_listening(timeout)
        except BaseException:
            self.close()
            raise

    def _wait_listening(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        pending = {self.grpc_port, self.web_port}
        while pending:
            if self.process.poll() is not None:
                raise RuntimeError(f'the rerun web viewer exited with {self.process.returncode} '
                                   f'(ports {self.grpc_port}, {self.web_port} taken?)')
            if time.monotonic() > deadline:
                raise RuntimeError(f'the rerun web viewer did not listen on {sorted(pending)} '
                                   f'within {timeout:g} s')
            for port in list(pending):
                with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
                    if probe.connect_ex((LOOPBACK, port)) == 0:
                        pending.discard(port)
            if pending:
                time.sleep(0.05)  # a server starting up: there is nothing to wait on but a port

    @property
    def grpc_url(self) -> str:
        return f'rerun+http://{LOOPBACK}:{self.grpc_port}/proxy'

    @property
    def url(self) -> str:
        """The page to open: the viewer, connected to the stream, with no examples to fetch."""
        base = f'http://{LOOPBACK}:{self.web_port}'
        manifest = f'{base}/no_examples.json'
        return (f'{base}/?url={quote(self.grpc_url, safe="")}'
                f'&manifest_url={quote(manifest, safe="")}')

    def close(self, timeout: float = 5.0) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
