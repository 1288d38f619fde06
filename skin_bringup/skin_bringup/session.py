"""
The session command: one experiment file run end to end, from the first process to the report.

``session`` starts the recorder, the driver, each segment's estimator, learner and controllers,
and the reference node as processes (what the launch file starts on a ROS 2 install); learns the
geometry, then the stiffness segment by segment, base first (2019 §V-C); tracks the profile with
each controller in turn on every segment; stops everything in the order that keeps the actuators
vented and the bag whole (the driver after the nodes that command it, the recorder last); runs
``skin_bag report`` on the bag and prints the figures.

Outcomes and exit codes: 0 when the experiment ran to its end, and 0 after Ctrl-C (SIGINT or
SIGTERM), once everything is vented and the bag closed; 1 when it could not go on (a node died,
the device never answered, learning failed: the reason is printed and the bag stays readable);
2 when the experiment file or an override is wrong, before anything starts.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import datetime
import json
import math
import os
from pathlib import Path
import re
import subprocess
import sys
import threading
import time
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table
from std_srvs.srv import SetBool, Trigger
import yaml

from skin_bringup import summary as summaries
from skin_bringup.client import (
    SessionClient,
    SessionError,
    SessionTimeoutError,
    StopRequestedError,
)
from skin_bringup.processes import executable_path, NodeLaunch, ProcessGroup
from skin_bringup.session_config import (
    Campaign,
    check_nodes,
    Checker,
    is_campaign,
    load_campaign,
    load_session,
    SessionConfig,
)
from skin_bringup.summary import SegmentFigures, SessionSummary, TrackingFigures
from skin_interfaces.action import LearnStiffness
from skin_interfaces.msg import SegmentModel
from skin_interfaces.srv import LearnGeometry
from skin_model.config import ConfigError
from skin_model.units import PSI
from skin_ros.diagnostics import NOT_READY_KEY, READY_KEY

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_CONFIGURATION = 2
#: Longest wait for a service answer, s (the nodes answer in milliseconds when alive).
CALL_TIMEOUT = 10.0
#: Longest wait for a controller to accept enable (it needs a model, curvature and a reference).
ENABLE_TIMEOUT = 20.0
#: Longest a report may take, s (a few seconds for the demo's bag).
REPORT_TIMEOUT = 300.0
SIDECAR = 'session.yaml'
#: What starts first: the path from the device to the curvature, and the recorder watching it.
FIRST_KINDS = ('recorder', 'driver', 'estimator')
#: The stop order: the nodes that command actuators first, then what they read, then the
#: driver (which vents on its way out), then the recorder, so the bag holds the venting.
STOP_STAGES = (('controller', 'learner', 'reference', 'viz'), ('estimator',), ('driver',),
               ('recorder',))


@dataclass(frozen=True)
class Phase:
    """What ran when, in the stamps' time (the report's spans)."""

    kind: str  # 'geometry', 'learning' or 'tracking'
    segment: str
    start: float  # s
    end: float  # s
    controller: str = ''


def sim_time(config: SessionConfig) -> bool:
    """
    Tell whether the nodes run on the plant's clock (/clock from the sim backend's driver).

    On the simulator they do, unless ``driver.publish_clock`` is false: a bag of the session then
    times every sample as the nodes did, and ``skin_bag replay`` reproduces them exactly.
    """
    return config.backend == 'sim' and bool(config.parameters('driver').get('publish_clock',
                                                                               True))


def plan(config: SessionConfig, bag: Path | None) -> list[tuple[str, NodeLaunch]]:
    """Every process of the session, as (kind, launch), in the order they start."""
    experiment = config.experiment
    robot = experiment.robot
    common: dict[str, Any] = {'config': str(config.path)}
    clock: dict[str, Any] = {'use_sim_time': True} if sim_time(config) else {}
    out: list[tuple[str, NodeLaunch]] = []
    if bag is not None:
        # The recorder keeps wall time (it times by receipt and records /clock as a topic).
        out.append(('recorder', NodeLaunch(
            'recorder', 'skin_bag', 'record', namespace=f'/{robot}',
            parameters={**common, **config.parameters('recorder'), 'output': str(bag)})))
    driver = {**common, 'backend': config.backend, 'seed': config.seed,
              **({'publish_clock': True} if clock else {}), **config.parameters('driver')}
    out.append(('driver', NodeLaunch('driver', 'skin_driver', 'driver', namespace=f'/{robot}',
                                     parameters=driver)))
    common.update(clock)
    for segment in experiment.segments:
        ns = f'/{robot}/{segment.name}'
        out.append(('estimator', NodeLaunch(
            f'{segment.name}/estimator', 'skin_estimation', 'estimator', namespace=ns,
            parameters={**common, **config.parameters('estimator')})))
    for segment in experiment.segments:
        ns = f'/{robot}/{segment.name}'
        out.append(('learner', NodeLaunch(
            f'{segment.name}/learner', 'skin_estimation', 'learner', namespace=ns,
            parameters={**common, **config.parameters('learner')})))
        for run in config.controllers:
            out.append(('controller', NodeLaunch(
                f'{segment.name}/{run.name}', 'skin_control', 'controller', namespace=ns,
                node_name=run.name,
                parameters={**common, **run.parameters.values, 'mode': run.mode})))
    if config.reference is not None:
        out.append(('reference', NodeLaunch(
            'reference', 'skin_control', 'reference', namespace=f'/{robot}',
            parameters={**common, **config.reference.values})))
    if config.view:
        out.append(('viz', NodeLaunch('viz', 'skin_viz', 'viz', namespace=f'/{robot}',
                                      parameters={**common, 'web': True,
                                                  **config.parameters('viz')})))
    return out


def node_checkers() -> dict[str, Checker]:
    """Each node's own parameter checks, so that a wrong value fails before anything starts."""
    from skin_bag.recorder import RecorderParameters
    from skin_ros.declarations.controller import ControllerParameters
    from skin_ros.declarations.driver import DriverParameters
    from skin_ros.declarations.estimator import EstimatorParameters
    from skin_ros.declarations.learner import LearnerParameters
    from skin_ros.declarations.reference import build_profile, ReferenceParameters
    from skin_ros.declarations.viz import VizParameters
    from skin_ros.parameters import check_values

    def checker(schema: type[Any], then: Callable[[Any], object] | None = None) -> Checker:
        def check(values: Mapping[str, Any]) -> object:
            snapshot = check_values(schema, {'config': '', **values})
            return then(snapshot) if then is not None else snapshot
        return check

    return {
        'driver': checker(DriverParameters),
        'estimator': checker(EstimatorParameters),
        'learner': checker(LearnerParameters),
        'controller': checker(ControllerParameters),
        'reference': checker(ReferenceParameters, build_profile),
        'viz': checker(VizParameters),
        'recorder': checker(RecorderParameters),
    }


def profile_duration(config: SessionConfig) -> float:
    """Return the reference profile's length, s (what each controller tracks)."""
    from skin_ros.declarations.reference import build_profile, ReferenceParameters
    from skin_ros.parameters import check_values

    if config.reference is None:
        return 0.0
    return build_profile(check_values(ReferenceParameters, dict(config.reference.values))).duration


def preflight(config: SessionConfig) -> None:
    """Refuse a device that cannot be there before anything starts (ConfigError names it)."""
    driver = config.parameters('driver')
    source = config.experiment.source
    if config.backend == 'serial':
        port = str(driver.get('port', '/dev/ttyACM0'))
        if not Path(port).exists():
            raise ConfigError(source, 'session.driver.port',
                              f'no serial port {port!r}: is the bridge plugged in? (set the port '
                              'with --port or session.driver.port)')
    if config.backend == 'i2c':
        bus = str(driver.get('i2c_bus', '/dev/i2c-1'))
        if bus != 'sim' and not Path(bus).exists():
            raise ConfigError(source, 'session.driver.i2c_bus',
                              f'no I2C bus {bus!r} (set it with --i2c-bus or '
                              'session.driver.i2c_bus)')


def sim_truth(config: SessionConfig) -> dict[str, tuple[float, float]]:
    """
    Return the sim's K_b per segment, (with gravity, material's), N m^2; empty off the sim.

    With gravity is what a learner on the real plant would find: the base of a hanging stack
    reads stiffer (2019 §V-C), and learning is judged against it.
    """
    if config.backend != 'sim':
        return {}
    from skin_sim.plant import Plant
    from skin_sim.sim_section import sim_config

    plant = Plant(sim_config(config.experiment), seed=config.seed)
    return {s.name: (plant.apparent_bending_stiffness(i), plant.true_bending_stiffness(i))
            for i, s in enumerate(config.experiment.segments)}


class Display:
    """What the user sees: rich lines and progress bars on the terminal, plain lines elsewhere."""

    def __init__(self, console: Console) -> None:
        self.console = console

    def step(self, text: str) -> None:
        self.console.print(f'[bold cyan]>[/] {text}', highlight=False)

    def note(self, text: str) -> None:
        self.console.print(f'  {text}', highlight=False)

    def address(self, text: str, url: str) -> None:
        """Print a line ending in an address, never wrapped (it is copied whole)."""
        self.console.print(f'[bold cyan]>[/] {text} {url}', highlight=False, soft_wrap=True)

    def warn(self, text: str) -> None:
        self.console.print(f'[bold yellow]![/] {text}', highlight=False)

    def error(self, text: str) -> None:
        self.console.print(f'[bold red]x[/] {text}', highlight=False)

    def progress(self) -> Progress:
        return Progress(TextColumn('  {task.description}'), BarColumn(), TextColumn(
            '{task.completed:.0f}/{task.total:.0f}'), TimeRemainingColumn(),
            console=self.console, transient=True)


class Session:
    """One run of an experiment; ``run`` returns its summary whatever happens."""

    def __init__(self, config: SessionConfig, display: Display, stop: threading.Event,
                 started: float, folder: Path) -> None:
        self.config = config
        self.display = display
        self.stop = stop
        self.started = started
        self.folder = folder
        self.robot = config.experiment.robot
        self.segments = [s.name for s in config.experiment.segments]
        self.bag = folder / 'bag' if config.record else None
        self.group = ProcessGroup(folder / 'logs', os.environ)
        self.kinds: dict[str, str] = {}
        self.phases: list[Phase] = []
        self.summary = SessionSummary(
            name=folder.name, experiment=str(config.path), backend=config.backend,
            folder=str(folder), logs=str(folder / 'logs'),
            segments=[SegmentFigures(name) for name in self.segments])
        self.client: SessionClient | None = None
        #: (segment, controller) now enabled, with the time.monotonic() of its enable.
        self.enabled: dict[tuple[str, str], float] = {}
        self.reference_running = False

    # --- the run --------------------------------------------------------------------------
    def run(self) -> SessionSummary:
        summary = self.summary
        for name, (truth, material) in sim_truth(self.config).items():
            summary.segment(name).truth = truth
            summary.segment(name).material_truth = material
        clean = False
        try:
            self.client = SessionClient(self.robot, self.segments, self.stop, self._check,
                                        use_sim_time=sim_time(self.config))
            self._start()
            self._learn_geometry()
            self._learn_stiffness()
            self._track()
            clean = True
        except StopRequestedError:
            summary.outcome, summary.reason = summaries.INTERRUPTED, 'stopped by the user'
            self.display.warn('stopping on request: venting, closing the bag')
        except SessionError as error:
            summary.outcome, summary.reason = summaries.FAILED, str(error)
            summary.exit_code = EXIT_FAILED
            self.display.error(f'session stopped: {error}')
        except FileNotFoundError as error:  # an executable that is not installed
            summary.outcome, summary.reason = summaries.FAILED, str(error)
            summary.exit_code = EXIT_FAILED
            self.display.error(str(error))
        finally:
            self._shutdown(clean)
        self._report()
        summary.wall_time = time.monotonic() - self.started
        summary.write(self.folder / 'summary.json')
        (self.folder / 'summary.md').write_text(summaries.markdown(summary))
        return summary

    def _check(self) -> None:
        """Stop the session with its reason when a node died or a controller stopped."""
        dead = self.group.died()
        if dead:
            raise SessionError('; '.join(p.reason() for p in dead))
        if self.client is None:
            return
        watch = self.client.watch
        for (segment, controller), since in self.enabled.items():
            # A controller that lost its claim (it stalled past command_timeout, the driver
            # restarted) disables itself and says why ('disabled: <reason>'); tracking on
            # without it would measure nothing. Only what it reported since its enable counts.
            name = f'{controller}: {self.robot}/{segment}'
            status = watch.status(name)
            if (status is not None and watch.received.get(name, -math.inf) > since
                    and watch.values(name).get('enabled') == 'false'
                    and status.message.startswith('disabled: ')):
                raise SessionError(f'{segment}/{controller} stopped controlling: '
                                   f'{status.message}')

    @property
    def ros(self) -> SessionClient:
        assert self.client is not None
        return self.client

    # --- start-up -------------------------------------------------------------------------
    def _start(self) -> None:
        launches = plan(self.config, self.bag)
        self.display.address(f'starting {len(launches)} nodes for {self.robot} '
                             f'({", ".join(self.segments)}) on the {self.config.backend} '
                             'backend; logs in', str(self.group.log_dir))
        # The sensing path first (recorder, driver, estimators): on two cores every process
        # start costs a second of CPU, and curvature flows sooner when those start alone.
        for kind, launch in launches:
            if kind in ('recorder', 'driver'):
                self._launch(kind, launch)
        if self.bag is not None:
            # The estimators start once the recorder has subscribed to the stack's streams (its
            # first line says so): it then meets the driver's publishers no later than they do,
            # and the bag holds every sample they use from their first (their start-up
            # geometry), so that replay can follow them.
            self._wait_for_log('recorder', 'recording /', 'the recorder subscribing')
        for kind, launch in launches:
            if kind == 'estimator':
                self._launch(kind, launch)
        self._wait_for_device()
        ros = self.ros
        seen = ros.watch.segments
        ros.spin_until(lambda: all(s.first_curvature is not None for s in seen.values()),
                       self.config.startup_timeout, 'curvature from every estimator')
        earliest = min(s.first_curvature for s in seen.values() if s.first_curvature is not None)
        self.summary.first_curvature = earliest - self.started
        self.display.note(f'curvature flowing {self.summary.first_curvature:.1f} s after the '
                          'start')
        for kind, launch in launches:
            if kind not in FIRST_KINDS:
                self._launch(kind, launch)
        expected = [f'learner: {self.robot}/{s}' for s in self.segments]
        expected += [f'{run.name}: {self.robot}/{s}' for s in self.segments
                     for run in self.config.controllers]
        if self.config.reference is not None:
            expected.append(f'reference: {self.robot}/reference')
        statuses = ros.watch.statuses
        ros.spin_until(lambda: all(name in statuses for name in expected),
                       self.config.startup_timeout, 'every node reporting on /diagnostics')
        self.display.note(f'all {len(launches)} nodes up after '
                          f'{time.monotonic() - self.started:.1f} s')
        if self.config.view:
            self._announce_view()

    def _announce_view(self) -> None:
        """Print the web view's address, which the viz node logs once its server is up."""
        viz = self.group.get('viz')
        found: list[str] = []

        def logged() -> bool:
            match = re.search(r'web view at (\S+)', viz.tail(40))
            if match:
                found.append(match.group(1))
            return bool(found)

        try:
            # Part of the start-up, so its timeout: the viz node is not among the nodes waited
            # for on /diagnostics, and loading the viewer SDK and starting its server took it
            # 24 s on a loaded machine (the log line came 12 s after the others were up).
            self.ros.spin_until(logged, self.config.startup_timeout, 'the web view')
        except SessionTimeoutError:  # a death or a refusal meanwhile says so itself
            self.display.warn(f'the viz node never said where its web view is (log: '
                              f'{viz.log_path})')
            return
        self.display.address('live view: open in a browser', found[0])

    def _wait_for_log(self, label: str, text: str, what: str) -> None:
        process = self.group.get(label)
        self.ros.spin_until(lambda: process.said(text), self.config.startup_timeout, what)

    def _launch(self, kind: str, launch: NodeLaunch) -> None:
        self.kinds[launch.label] = kind
        self.group.start(launch)

    def _wait_for_device(self) -> None:
        """Wait for the driver to report, then for its device to answer (device_timeout)."""
        name = f'driver: {self.robot}/device'
        ros = self.ros
        watch = ros.watch
        segments = watch.segments.values()

        def answered() -> bool:
            # The driver publishes pressure/applied from each reading the device answered: the
            # first of every segment comes sooner than /diagnostics says connected (1 Hz).
            return (all(s.applied for s in segments)
                    or watch.values(name).get('connected') == 'true')

        ros.spin_until(lambda: watch.status(name) is not None or answered(),
                       self.config.startup_timeout, 'the driver reporting on /diagnostics')
        try:
            ros.spin_until(answered, self.config.device_timeout, 'the device never answered')
        except SessionTimeoutError:  # a death or a refusal meanwhile says so itself
            status = watch.status(name)
            said = status.message if status is not None else 'the driver never reported'
            raise SessionError(f'the device on {self._device_text()} never answered within '
                                 f'{self.config.device_timeout:g} s ({said})') from None
        self.display.note(f'device answering ({self._device_text()})')

    def _device_text(self) -> str:
        driver = self.config.parameters('driver')
        if self.config.backend == 'serial':
            return f'serial port {driver.get("port", "/dev/ttyACM0")}'
        if self.config.backend == 'i2c':
            return f'I2C bus {driver.get("i2c_bus", "/dev/i2c-1")}'
        return 'the simulated stack'

    # --- learning -------------------------------------------------------------------------
    def _learn_geometry(self) -> None:
        if not self.config.learning.geometry:
            return
        ros = self.ros
        self.display.step('learning the geometry at rest (2019 Eq 4)')
        request = LearnGeometry.Request(duration=self.config.learning.geometry_duration)
        start = ros.now()
        clients = {s: ros.service(LearnGeometry, f'/{self.robot}/{s}/learn_geometry')
                   for s in self.segments}
        for client in clients.values():
            ros.spin_until(client.service_is_ready, CALL_TIMEOUT,
                           f'service {client.srv_name}')
        futures = {s: c.call_async(request) for s, c in clients.items()}
        timeout = CALL_TIMEOUT + 2.0 * max(request.duration, 5.0)
        ros.spin_until(lambda: all(f.done() for f in futures.values()), timeout,
                       'learn_geometry')
        end = ros.now()
        for segment, future in futures.items():
            response = future.result()
            if not response.success:
                raise SessionError(f'{segment}: learn_geometry failed: {response.message}')
            figures = self.summary.segment(segment)
            figures.radius, figures.length = response.radius, response.length
            figures.curvature_offset = response.curvature_offset
            self.display.note(f'{segment}: r {response.radius * 1e3:.2f} mm, l '
                              f'{response.length * 1e3:.1f} mm, offset '
                              f'{response.curvature_offset:.2f} 1/m')
            self.phases.append(Phase('geometry', segment, start, end))

    def _learn_stiffness(self) -> None:
        for segment in self.config.learning.stiffness:
            self._learn_segment(segment)

    def _learn_segment(self, segment: str) -> None:
        ros = self.ros
        learning = self.config.learning
        status = f'learner: {self.robot}/{segment}'
        values = ros.watch.values
        try:
            ros.spin_until(lambda: values(status).get(READY_KEY) == 'true', CALL_TIMEOUT * 3,
                           f'{segment} learner ready')
        except SessionTimeoutError:  # a death or a refusal meanwhile says so itself
            why = values(status).get(NOT_READY_KEY, 'no status')
            raise SessionError(f'{segment}: the learner is not ready: {why}') from None
        goal = LearnStiffness.Goal()
        goal.actuators = list(learning.actuators)
        goal.pressures = list(learning.pressures)
        goal.settle_timeout = learning.settle_timeout
        total = (len(learning.actuators) or 4) * (len(learning.pressures) or 3)
        self.display.step(f'{segment}: learning the bending stiffness, {total} steps (2019 §V-B)')
        progress = self.display.progress()
        task = progress.add_task(f'{segment} K_b', total=total)

        def feedback(message: Any) -> None:
            f = message.feedback
            progress.update(task, completed=f.step, total=f.total_steps)
            head = (f'{segment} step {f.step}/{f.total_steps}: actuator {f.actuator} at '
                    f'{f.pressure / PSI:.1f} psi, {f.curvature:.2f} 1/m')
            if f.accepted:
                progress.console.print(f'  {head} -> K_b {f.sample * 1e3:.1f} kN mm^2',
                                       highlight=False)
            else:
                progress.console.print(f'  {head}: excluded ({f.note})', highlight=False)

        client = ros.action(LearnStiffness, f'/{self.robot}/{segment}/learn_stiffness')
        start = ros.now()
        began = time.monotonic()
        with progress:
            handle = ros.send_goal(client, goal, CALL_TIMEOUT, f'{segment} learn_stiffness',
                                   feedback)
            try:
                response = ros.wait_future(handle.get_result_async(), learning.timeout,
                                           f'{segment} learning')
            except (StopRequestedError, SessionError):
                handle.cancel_goal_async()
                ros.spin_once()
                raise
        result = response.result
        self.phases.append(Phase('learning', segment, start, ros.now()))
        if not result.success:
            raise SessionError(f'{segment}: learning failed: {result.message}')
        figures = self.summary.segment(segment)
        figures.bending_stiffness = result.bending_stiffness
        figures.std, figures.ci95 = result.bending_stiffness_std, result.ci95
        figures.samples, figures.source = len(result.samples), 'learned'
        figures.learning_time = time.monotonic() - began
        truth = ''
        if not math.isnan(figures.truth):
            truth = (f' (sim with gravity {figures.truth * 1e3:.1f}, '
                     f'{figures.truth_error * 100:+.1f} %)')
        self.display.note(f'{segment}: K_b {result.bending_stiffness * 1e3:.1f} +/- '
                          f'{result.ci95 * 1e3:.1f} kN mm^2 from {len(result.samples)} samples '
                          f'in {figures.learning_time:.1f} s{truth}')
        self._wait_for_model(segment, result.bending_stiffness)

    def _wait_for_model(self, segment: str, stiffness: float) -> None:
        """Wait until the learned model is on the latched topic the controllers read."""
        seen = self.ros.watch.segments[segment]

        def published() -> bool:
            model = seen.model
            return (model is not None and model.stiffness_source == SegmentModel.LEARNED
                    and math.isclose(model.bending_stiffness, stiffness, rel_tol=1e-9))

        self.ros.spin_until(published, CALL_TIMEOUT, f'{segment}: learned model on model')

    # --- tracking -------------------------------------------------------------------------
    def _track(self) -> None:
        if self.config.reference is None or not self.config.controllers:
            return
        duration = profile_duration(self.config)
        ros = self.ros
        for run in self.config.controllers:
            self.display.step(f'{run.name} ({run.mode}) tracking {duration:.0f} s of references '
                              f'on {", ".join(self.segments)}')
            for segment in self.segments:
                self._enable(segment, run.name)
            start = self._start_reference()
            progress = self.display.progress()
            task = progress.add_task(f'{run.name}', total=duration)

            def tick(begin: float = start, job: Any = task, bar: Progress = progress) -> None:
                bar.update(job, completed=min(ros.now() - begin, duration))

            with progress:
                self._wait_on_clock(start + duration, f'{run.name} tracking', tick)
            end = ros.now()
            self._stop_reference()
            for segment in self.segments:
                self._disable(segment, run.name)
                self.phases.append(Phase('tracking', segment, start, end, run.name))

    def _wait_on_clock(self, until: float, what: str, tick: Callable[[], None]) -> None:
        """
        Spin until the ROS clock reads ``until`` (s).

        On the simulator that clock is the plant's, which a loaded machine runs slower than the
        wall: the wait fails only when the clock stalls (no 0.5 s of it in CALL_TIMEOUT).
        """
        ros = self.ros
        while ros.now() < until:
            mark = ros.now()
            ros.spin_until(lambda: ros.now() >= min(until, mark + 0.5),  # noqa: B023
                           CALL_TIMEOUT, f'{what}: the clock stalled', tick)

    def _enable(self, segment: str, controller: str) -> None:
        ros = self.ros
        client = ros.service(SetBool, f'/{self.robot}/{segment}/{controller}/enable')
        answer: list[Any] = []
        pending: list[Any] = []

        def enabled() -> bool:
            if pending and pending[0].done():
                response = pending.pop().result()
                answer[:] = [response]
                if response.success:
                    return True
            if not pending and client.service_is_ready():
                pending.append(client.call_async(SetBool.Request(data=True)))
            return False

        try:
            ros.spin_until(enabled, ENABLE_TIMEOUT, f'{segment}/{controller} enable')
        except SessionTimeoutError:  # a death or a refusal meanwhile says so itself
            said = answer[0].message if answer else 'no answer'
            raise SessionError(f'{segment}/{controller} would not enable: {said}') from None
        self.enabled[(segment, controller)] = time.monotonic()

    def _disable(self, segment: str, controller: str) -> None:
        client = self.ros.service(SetBool, f'/{self.robot}/{segment}/{controller}/enable')
        response = self.ros.call(client, SetBool.Request(data=False), CALL_TIMEOUT,
                                 f'{segment}/{controller} disable')
        self.enabled.pop((segment, controller), None)
        if not response.success:
            raise SessionError(f'{segment}/{controller} would not disable: {response.message}')

    def _start_reference(self) -> float:
        client = self.ros.service(Trigger, f'/{self.robot}/reference/start')
        start = self.ros.now()
        response = self.ros.call(client, Trigger.Request(), CALL_TIMEOUT, 'reference start')
        if not response.success:
            raise SessionError(f'the reference did not start: {response.message}')
        self.reference_running = True
        return start

    def _stop_reference(self) -> None:
        client = self.ros.service(Trigger, f'/{self.robot}/reference/stop')
        self.ros.call(client, Trigger.Request(), CALL_TIMEOUT, 'reference stop')
        self.reference_running = False

    # --- shutdown -------------------------------------------------------------------------
    def _shutdown(self, clean: bool) -> None:
        """
        Vent, stop every node in order, keep the bag readable; never raises.

        A second Ctrl-C lands here too (the stop flag is already set, nothing is interrupted by
        it); whatever goes wrong in one step, the later ones run and the last kills what is left.
        """
        summary = self.summary
        try:
            self._stop_nodes(clean)
        except Exception as error:  # the processes must still be stopped
            summary.problems.append(f'shutdown: {type(error).__name__}: {error}')
        finally:
            killed = self.group.kill_remaining()
            if killed:
                summary.problems.append('killed after the stop failed: ' + ', '.join(killed))
        if self.client is not None:
            try:
                self.client.close()
            except Exception as error:
                summary.problems.append(f'closing the ROS client: {error}')
            self.client = None
        try:
            self._write_sidecar()
        except OSError as error:
            summary.problems.append(f'session sidecar not written: {error}')
        if summary.problems and summary.outcome == summaries.COMPLETED:
            summary.exit_code = EXIT_FAILED
            summary.outcome, summary.reason = summaries.FAILED, summary.problems[0]

    def _stop_nodes(self, clean: bool) -> None:
        ros = self.client
        summary = self.summary
        if ros is not None and not clean and self._alive('driver'):
            answer = ros.call_quietly(ros.service(Trigger, f'/{self.robot}/estop'),
                                      Trigger.Request(), 3.0)
            if answer is None or not answer.success:
                summary.problems.append('estop did not answer: the driver vents on its way out')
            else:
                self.display.note('estop: every actuator vented')
        for stage in STOP_STAGES:
            # One that died on its own is already named in the reason, and not stopped again.
            processes = [p for p in self.group.processes
                         if self.kinds.get(p.label) in stage and p.alive()]
            if stage == ('recorder',) and ros is not None:
                self._settle_applied(ros)
            codes = self.group.stop(processes)
            for label, code in codes.items():
                if code != 0:
                    summary.problems.append(f'{label} exited with {code} on stop: '
                                            f'{self.group.get(label).tail(2)}')
        for process in self.group.processes:
            if process.label not in self.group.stopping:
                process.wait(0.1)  # died on its own: closes its log
        if ros is not None:
            seen = ros.watch.segments.values()
            summary.peak_applied_pressure = max((s.peak_applied for s in seen), default=0.0)
            summary.final_applied_pressure = max(
                (max(s.applied, default=0.0) for s in seen), default=0.0)

    def _alive(self, label: str) -> bool:
        try:
            return self.group.get(label).alive()
        except KeyError:
            return False

    def _settle_applied(self, ros: SessionClient) -> None:
        """Take in what the stopped driver sent last (its vent) before judging it (1 s at most)."""
        seen = ros.watch.segments.values()
        deadline = time.monotonic() + 1.0
        while (any(max(s.applied, default=0.0) > 0.0 for s in seen)
               and time.monotonic() < deadline):
            ros.executor.spin_once(timeout_sec=0.05)

    def _write_sidecar(self) -> None:
        if self.bag is None or not self.bag.is_dir():
            return
        data = {
            'session': self.summary.name,
            'experiment': str(self.config.path),
            'outcome': self.summary.outcome,
            'reason': self.summary.reason,
            'phases': [{'kind': p.kind, 'segment': p.segment, 'start': p.start, 'end': p.end,
                        **({'controller': p.controller} if p.controller else {})}
                       for p in self.phases],
        }
        (self.bag / SIDECAR).write_text(yaml.safe_dump(data, sort_keys=False))

    # --- report ---------------------------------------------------------------------------
    def _report(self) -> None:
        summary = self.summary
        if self.bag is None:
            return
        if not (self.bag / 'metadata.yaml').is_file():
            summary.problems.append(f'no bag was written at {self.bag}')
            return
        summary.bag = str(self.bag)
        directory = self.folder / 'report'
        self.display.address('report on', str(self.bag))
        try:
            command = [str(executable_path('skin_bag', 'report')), str(self.bag), '--output',
                       str(directory)]
            done = subprocess.run(command, capture_output=True, text=True,
                                  timeout=REPORT_TIMEOUT, check=False)
        except (OSError, subprocess.TimeoutExpired) as error:
            summary.problems.append(f'report failed: {error}')
            return
        if done.returncode != 0:
            summary.problems.append(f'report exited with {done.returncode}: '
                                    f'{done.stderr.strip()[-500:]}')
            return
        summary.report = str(directory / 'report.md')
        summary.plots = sorted(str(p) for p in directory.glob('*.png'))
        self._read_figures(directory / 'report.json')

    def _read_figures(self, path: Path) -> None:
        figures = json.loads(path.read_text())
        modes = {run.name: run.mode for run in self.config.controllers}
        for item in figures.get('tracking', []):
            estimated = item['estimated']
            truth = item.get('truth') or {}
            self.summary.tracking.append(TrackingFigures(
                segment=item['segment'], controller=item['controller'],
                mode=modes.get(item['controller'], ''),
                error_per_second=estimated['error_per_second'],
                rms_error=estimated['rms_error'], settling_time=estimated['settling_time'],
                settling_time_median=estimated['settling_time_median'],
                steady_error=estimated['steady_error'], steps=estimated['steps'],
                settled=estimated['settled'],
                truth_error_per_second=truth.get('error_per_second', math.nan),
                truth_steady_error=truth.get('steady_error', math.nan)))


# --- the command ------------------------------------------------------------------------------

def session_folder(output: Path, name: str) -> Path:
    """Make a new folder ``<output>/<name>-<date>-<time>`` (never an existing one)."""
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    output.mkdir(parents=True, exist_ok=True)
    for attempt in range(1, 1000):
        folder = output / (f'{name}-{stamp}' if attempt == 1 else f'{name}-{stamp}-{attempt}')
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        return folder
    raise RuntimeError(f'no free session folder under {output}')


def print_summary(console: Console, summary: SessionSummary) -> None:
    style = {summaries.COMPLETED: 'bold green', summaries.INTERRUPTED: 'bold yellow',
             summaries.FAILED: 'bold red'}[summary.outcome]
    console.print(f'\n[{style}]session {summary.outcome}[/]'
                  + (f': {summary.reason}' if summary.reason else ''), highlight=False)
    for title, header, rows in (
            ('learned model', summaries.SEGMENT_HEADER, summaries.segment_rows(summary)),
            ('tracking (skin_model.metrics on the estimated curvature)',
             summaries.TRACKING_HEADER, summaries.tracking_rows(summary))):
        if not rows:
            continue
        table = Table(title=title, title_justify='left')
        for column in header:
            table.add_column(column, justify='left' if column in ('segment', 'controller',
                                                                  'source') else 'right')
        for row in rows:
            table.add_row(*row)
        console.print(table)
    if not math.isnan(summary.peak_applied_pressure):
        console.print(f'highest pressure sent {summary.peak_applied_pressure / PSI:.2f} psi; '
                      f'at the end {summary.final_applied_pressure / PSI:.2f} psi',
                      highlight=False)
    console.print(f'first curvature {summary.first_curvature:.1f} s after the start; '
                  f'{summary.wall_time:.0f} s in all', highlight=False)
    for problem in summary.problems:
        console.print(f'[yellow]problem:[/] {problem}', highlight=False)
    console.print(f'bag:     {summary.bag or "not recorded"}', highlight=False, soft_wrap=True)
    console.print(f'report:  {summary.report or "none"}', highlight=False, soft_wrap=True)
    for plot in summary.plots:
        console.print(f'plot:    {plot}', highlight=False, soft_wrap=True)
    console.print(f'summary: {Path(summary.folder) / "summary.md"}', highlight=False,
                  soft_wrap=True)
    console.print(f'logs:    {summary.logs}', highlight=False, soft_wrap=True)


def parse_arguments(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='session', description='Run a whole experiment from one file: start the nodes, '
        'learn geometry and stiffness, track the profile with each controller, record a bag '
        'and report on it. Ctrl-C vents, closes the bag and exits 0.')
    parser.add_argument('experiment', nargs='?', default='',
                        help='experiment (or campaign) YAML; default: the packaged demo.yaml')
    parser.add_argument('-p', '--set', action='append', default=[], metavar='FIELD=VALUE',
                        help='override a field of the session section, e.g. driver.seed=3, '
                        'reference.dwell=2.0, learn.stiffness=[seg0] (repeatable)')
    parser.add_argument('--backend', choices=('sim', 'serial', 'i2c'))
    parser.add_argument('--port', help='serial port of the Arduino bridge (serial backend)')
    parser.add_argument('--i2c-bus', help='I2C bus device (i2c backend)')
    parser.add_argument('--seed', type=int, help="the simulated plant's seed")
    parser.add_argument('--output', help='directory the session folder is made in '
                        '(default: sessions)')
    parser.add_argument('--no-record', action='store_true', help='do not record a bag')
    parser.add_argument('--view', action='store_true', help='also start the viz node and its '
                        'Rerun browser view')
    parser.add_argument('--check', action='store_true', help='check the file and print the '
                        'plan; start nothing')
    return parser.parse_args(argv)


def overrides(args: argparse.Namespace) -> list[str]:
    out = list(args.set)
    for flag, field_path in (('backend', 'backend'), ('port', 'driver.port'),
                             ('i2c_bus', 'driver.i2c_bus'), ('seed', 'seed'),
                             ('output', 'output')):
        value = getattr(args, flag)
        if value is not None:
            # A string value is quoted so YAML keeps it one (a port named 'on' stays a name).
            out.append(f'{field_path}={value}' if flag == 'seed' else
                       f'{field_path}={json.dumps(str(value))}')
    if args.no_record:
        out.append('record=false')
    if args.view:
        out.append('view=true')
    return out


def default_experiment() -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory('skin_bringup')) / 'config' / 'demo.yaml'


def run_session(config: SessionConfig, console: Console, stop: threading.Event,
                started: float, folder: Path | None = None) -> SessionSummary:
    folder = folder if folder is not None else session_folder(config.output, config.name)
    summary = Session(config, Display(console), stop, started, folder).run()
    print_summary(console, summary)
    return summary


def main(argv: Sequence[str] | None = None, started: float | None = None,
         stop: threading.Event | None = None) -> None:
    from skin_ros.signals import catch_stop_signals

    started = time.monotonic() if started is None else started
    args = parse_arguments(argv)
    # Off a terminal (make's log, a CI job) rich would wrap the tables at 80 columns.
    console = Console(highlight=False, width=None if sys.stdout.isatty() else 120)
    path = Path(args.experiment) if args.experiment else default_experiment()
    try:
        campaign: Campaign | None = None
        if is_campaign(path):
            campaign = load_campaign(path, overrides(args))
            configs = list(campaign.runs)
        else:
            configs = [load_session(path, overrides(args))]
        checkers = node_checkers()
        for config in configs:
            check_nodes(config, checkers)
            preflight(config)
    except ConfigError as error:
        console.print(f'[bold red]session: not started:[/] {error}', highlight=False)
        raise SystemExit(EXIT_CONFIGURATION) from None
    if args.check:
        for config in configs:
            launches = plan(config, Path('<bag>') if config.record else None)
            console.print(f'{config.path}: {len(launches)} nodes: '
                          + ', '.join(launch.label for _, launch in launches), highlight=False)
        return
    stop = catch_stop_signals() if stop is None else stop
    if campaign is None:
        summary = run_session(configs[0], console, stop, started)
        raise SystemExit(summary.exit_code)
    from skin_bringup.paper import run_campaign

    raise SystemExit(run_campaign(campaign, console, stop, started))


if __name__ == '__main__':
    main(sys.argv[1:])
