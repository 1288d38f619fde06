"""The session runner: one experiment's run from the first process to the last, and its report."""

# Starts the recorder, the driver, each segment's estimator and learner, and the reference node
# as processes (what the launch file starts on a ROS 2 install, which starts the controllers with
# them); learns the geometry, then the stiffness segment by segment, base first (2019 §V-C);
# tracks the profile with each controller in turn on every segment, each controller's nodes
# started for their run and stopped after it (an idle controller takes every curvature sample
# for nothing); stops everything in the order that keeps the actuators vented and the bag whole
# (the driver after the nodes that command it, the recorder last); runs ``skin_bag report`` on
# the bag. logs/processes.json says when each process ran.

from __future__ import annotations

from collections.abc import Callable
import json
import math
import os
from pathlib import Path
import re
import threading
import time
from typing import Any

from rich.progress import Progress
from std_srvs.srv import SetBool, Trigger

from skin_bringup import summary as summaries
from skin_bringup.client import (
    SessionClient,
    SessionError,
    SessionTimeoutError,
    StopRequestedError,
)
from skin_bringup.processes import NodeLaunch, NodeProcess, ProcessGroup
from skin_bringup.session.session_display import Display
from skin_bringup.session.session_learning import CALL_TIMEOUT, learn_geometry, learn_stiffness
from skin_bringup.session.session_plan import (
    compose,
    driver_settings,
    plan,
    profile_duration,
    recorded,
    sim_time,
    sim_truth,
)
from skin_bringup.session.session_report import Phase, report, write_sidecar
from skin_bringup.session_config import SessionConfig
from skin_bringup.summary import SegmentFigures, SessionSummary
from skin_interfaces.action import LearnStiffness
from skin_interfaces.srv import LearnGeometry
from skin_ros.calls import ResentCall
from skin_ros.names import CONTROLLER_ENABLE, CONTROLLER_OUTPUTS, RobotNames

# Outcomes and exit codes: 0 when the experiment ran to its end, and 0 after Ctrl-C (SIGINT or
# SIGTERM), once everything is vented and the bag closed; 1 when it could not go on (a node died,
# the device never answered, learning failed: the reason is printed and the bag stays readable);
# 2 when the experiment file or an override is wrong, before anything starts.
EXIT_OK = 0
EXIT_FAILED = 1
EXIT_CONFIGURATION = 2
#: Longest wait for a controller to accept enable (it needs a model, curvature and a reference).
ENABLE_TIMEOUT = 20.0
#: s of silence on /diagnostics (1 Hz) after which a remote driver is taken for unreachable.
REMOTE_DRIVER_SILENCE = 3.0
#: What starts first: the path from the device to the curvature, and the recorder watching it.
FIRST_KINDS = ('recorder', 'driver', 'estimator')
#: What starts for its own run only (session._track), not with the others.
RUN_KINDS = ('controller',)
#: When each process of the session ran, in its logs folder.
PROCESSES = 'processes.json'
#: The stop order: the nodes that command actuators first, then what they read, then the
#: driver (which vents on its way out), then the recorder, so the bag holds the venting.
STOP_STAGES = (('controller', 'learner', 'reference', 'viz', 'container'), ('estimator',),
               ('driver',), ('recorder',))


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
        self.names = RobotNames(self.robot)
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
        #: Each controller's launches (one per segment), by its name; started for its run.
        self.controllers: dict[str, list[NodeLaunch]] = {}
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
        report(self.bag, self.folder, self.config, summary, self.display)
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
        if self.config.remote_driver:
            # No process of ours to die: the driver across the network is gone when it stops
            # reporting (a partition, its machine down); a session going on would command nobody.
            heard = watch.received.get(self._driver_status)
            if heard is not None and time.monotonic() - heard > REMOTE_DRIVER_SILENCE:
                raise SessionError(
                    f'the remote driver {self.names.node("driver")} is unreachable: nothing on '
                    f'/diagnostics for {time.monotonic() - heard:.1f} s')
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
        launches = []
        planned = compose(self.config, plan(self.config, self.bag), self.group.log_dir)
        for kind, launch in planned:
            if kind in RUN_KINDS:
                self.controllers.setdefault(launch.node_name, []).append(launch)
            else:
                launches.append((kind, launch))
        self._make_clients()
        later = (f' (and {len(self.controllers)} controllers, each for its run)'
                 if self.controllers else '')
        self.display.address(f'starting {len(launches)} nodes{later} for {self.robot} '
                             f'({", ".join(self.segments)}) on the {self.config.backend} '
                             'backend; logs in', str(self.group.log_dir))
        # The sensing path first (recorder, driver, estimators): curvature flows sooner when
        # those start alone (why: docs/decisions.md#start-order).
        # A container takes the place of its first node: 'all' of the driver, 'per_segment'
        # of the segment's estimator.
        first = 'driver' if self.config.compose == 'all' else 'estimator'
        for kind, launch in launches:
            if kind in ('recorder', 'driver') or (kind == 'container' and first == 'driver'):
                self._launch(kind, launch)
        if self.bag is not None:
            # The estimators start once the recorder has subscribed to the stack's streams (its
            # first line says so): it then meets the driver's publishers no later than they do,
            # and the bag holds every sample they use from their first (their start-up
            # geometry), so that replay can follow them.
            self._wait_for_log('recorder', 'recording /', 'the recorder subscribing')
        for kind, launch in launches:
            if kind == 'estimator' or (kind == 'container' and first == 'estimator'):
                self._launch(kind, launch)
        self._wait_for_device()
        ros = self.ros
        seen = ros.watch.segments
        ros.spin_until(lambda: all(s.first_curvature is not None for s in seen.values()),
                       self.config.startup_timeout, 'curvature from every estimator')
        earliest = min(s.first_curvature for s in seen.values() if s.first_curvature is not None)
        ros.curvature_seen()
        self.summary.first_curvature = earliest - self.started
        self.display.note(f'curvature flowing {self.summary.first_curvature:.1f} s after the '
                          'start')
        for kind, launch in launches:
            if kind not in FIRST_KINDS and launch.label not in self.kinds:
                self._launch(kind, launch)
        expected = [f'learner: {self.robot}/{s}' for s in self.segments]
        if self.config.reference is not None:
            expected.append(f'reference: {self.robot}/reference')
        statuses = ros.watch.statuses
        ros.spin_until(lambda: all(name in statuses for name in expected),
                       self.config.startup_timeout, 'every node reporting on /diagnostics')
        self.display.note(f'all {len(launches)} nodes up after '
                          f'{time.monotonic() - self.started:.1f} s')
        if self.config.view:
            self._announce_view()

    def _make_clients(self) -> None:
        """
        Make the client of every service and action the session will call, before the nodes.

        A server answers only a client whose response reader it has discovered, and each side
        learns the other's endpoints separately: made now, each client is known to its server
        long before its first call (why: docs/decisions.md#lost-service-responses).
        """
        ros, names = self.ros, self.names
        ros.service(Trigger, names.estop)
        if self.config.reference is not None:
            ros.service(Trigger, names.reference_start)
            ros.service(Trigger, names.reference_stop)
        for segment in self.segments:
            segment_names = names.segment(segment)
            ros.service(LearnGeometry, segment_names.learn_geometry)
            ros.action(LearnStiffness, segment_names.learn_stiffness)
            for controller in self.controllers:
                ros.service(SetBool, segment_names.controller(CONTROLLER_ENABLE, controller))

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
            # for on /diagnostics, and its viewer can be slow to start
            # (why: docs/decisions.md#web-view-timeout).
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

    @property
    def _driver_status(self) -> str:
        return f'driver: {self.robot}/device'

    def _wait_for_device(self) -> None:
        """Wait for the driver to report, then for its device to answer (device_timeout)."""
        name = self._driver_status
        ros = self.ros
        watch = ros.watch
        segments = watch.segments.values()

        def answered() -> bool:
            # The driver publishes pressure/applied from each reading the device answered: the
            # first of every segment comes sooner than /diagnostics says connected (1 Hz).
            return (all(s.applied for s in segments)
                    or watch.values(name).get('connected') == 'true')

        try:
            ros.spin_until(lambda: watch.status(name) is not None or answered(),
                           self.config.startup_timeout, 'the driver reporting on /diagnostics')
        except SessionTimeoutError:
            if not self.config.remote_driver:
                raise
            domain = os.environ.get('ROS_DOMAIN_ID', '0')
            raise SessionError(
                f'the remote driver {self.names.node("driver")} is unreachable: nothing from it '
                f"in {self.config.startup_timeout:g} s (is it running on the robot's machine "
                f'with ROS_DOMAIN_ID={domain} and the LAN profile, multicast open between '
                'them?)') from None
        try:
            ros.spin_until(answered, self.config.device_timeout, 'the device never answered')
        except SessionTimeoutError:  # a death or a refusal meanwhile says so itself
            status = watch.status(name)
            said = status.message if status is not None else 'the driver never reported'
            raise SessionError(f'the device on {self._device_text()} never answered within '
                                 f'{self.config.device_timeout:g} s ({said})') from None
        self.display.note(f'device answering ({self._device_text()})')

    def _device_text(self) -> str:
        if self.config.remote_driver:
            return f'the remote driver {self.names.node("driver")}'
        if self.config.backend == 'serial':
            return f'serial port {driver_settings(self.config).port}'
        if self.config.backend == 'i2c':
            return f'I2C bus {driver_settings(self.config).i2c_bus}'
        return 'the simulated stack'

    # --- learning -------------------------------------------------------------------------
    def _learn_geometry(self) -> None:
        learn_geometry(self.ros, self.config, self.display, self.summary, self.phases)

    def _learn_stiffness(self) -> None:
        for segment in self.config.learning.stiffness:
            self._learn_segment(segment)

    def _learn_segment(self, segment: str) -> None:
        learn_stiffness(self.ros, self.config, self.display, self.summary, self.phases, segment)

    # --- tracking -------------------------------------------------------------------------
    def _track(self) -> None:
        if self.config.reference is None or not self.config.controllers:
            return
        duration = profile_duration(self.config)
        ros = self.ros
        for run in self.config.controllers:
            self._start_controller(run.name)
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
            self._stop_controller(run.name)

    def _start_controller(self, controller: str) -> None:
        """
        Start ``controller``'s node on every segment; return once each reports and is recorded.

        It comes up after learning, so the learned model is already latched for it. Its enable
        waits for that and for its curvature and reference; this waits for its first status (a
        controller that dies meanwhile stops the session with its last words) and, when
        recording, for the recorder's subscriptions to its outputs, so that the bag holds them
        from the first.
        """
        ros = self.ros
        since = time.monotonic()
        processes = []
        for launch in self.controllers.get(controller, []):
            self._launch('controller', launch)
            processes.append(self.group.get(launch.label))
        watch = ros.watch
        names = {f'{controller}: {self.robot}/{s}': self.names.segment(s) for s in self.segments}

        def reporting() -> bool:
            return all(watch.received.get(name, -math.inf) >= since for name in names)

        self._wait_started(processes, reporting, f'{controller} reporting on /diagnostics')
        if self.bag is None:
            return
        recorder = self.names.node('recorder')
        outputs = [t for segment in names.values() for t in
                   (segment.controller(o, controller) for o in CONTROLLER_OUTPUTS)
                   if recorded(self.config, t)]

        def subscribed() -> bool:
            return all(any(f'{i.node_namespace.rstrip("/")}/{i.node_name}' == recorder
                           for i in ros.node.get_subscriptions_info_by_topic(topic))
                       for topic in outputs)

        self._wait_started(processes, subscribed, f'the recorder subscribing to {controller}')
        self.display.note(f'{controller} up after {time.monotonic() - since:.1f} s')

    def _wait_started(self, processes: list[NodeProcess], condition: Callable[[], bool],
                      what: str) -> None:
        try:
            self.ros.spin_until(condition, self.config.startup_timeout, what)
        except SessionTimeoutError as error:  # a death meanwhile says so itself
            logs = ', '.join(str(p.log_path) for p in processes)
            said = '; '.join(f'{p.label}: {p.tail(1) or "nothing on its log"}'
                             for p in processes)
            raise SessionError(f'{error} ({said}; logs: {logs})') from None

    def _stop_controller(self, controller: str) -> None:
        """
        Stop ``controller``'s nodes (disabled: vented and released) before the next one starts.

        A disabled controller holds nothing, so it stops without commanding; the driver has the
        actuators back once it says nobody holds them (the controller's release; without it, the
        claim lapses after command_timeout), and the next controller claims them from there.
        """
        processes = [self.group.get(launch.label)
                     for launch in self.controllers.get(controller, [])]
        for label, code in self.group.stop(processes).items():
            if code != 0:
                self.summary.problems.append(f'{label} exited with {code} on stop: '
                                             f'{self.group.get(label).tail(2)}')
        ros = self.ros
        gone = {s: self.names.segment(s).node(controller) for s in self.segments}
        seen = ros.watch.segments
        ros.spin_until(lambda: all(seen[s].owner != node for s, node in gone.items()),
                       CALL_TIMEOUT, f'the driver taking the actuators back from {controller}')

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
        client = ros.service(SetBool, self.names.segment(segment).controller(
            CONTROLLER_ENABLE, controller))
        answer: list[Any] = []
        pending: list[ResentCall] = []

        def enabled() -> bool:
            if pending and pending[0].done():
                response = pending.pop().result()
                answer[:] = [response]
                if response.success:
                    return True
            if not pending and client.service_is_ready():
                # Refused (not ready yet) is asked again; unanswered is resent meanwhile.
                pending.append(ResentCall(ros.node, client, SetBool.Request(data=True)))
            return False

        try:
            ros.spin_until(enabled, ENABLE_TIMEOUT, f'{segment}/{controller} enable')
        except SessionTimeoutError:  # a death or a refusal meanwhile says so itself
            said = answer[0].message if answer else 'no answer'
            raise SessionError(f'{segment}/{controller} would not enable: {said}') from None
        finally:
            for call in pending:
                call.close()
        self.enabled[(segment, controller)] = time.monotonic()

    def _disable(self, segment: str, controller: str) -> None:
        client = self.ros.service(SetBool, self.names.segment(segment).controller(
            CONTROLLER_ENABLE, controller))
        response = self.ros.call(client, SetBool.Request(data=False), CALL_TIMEOUT,
                                 f'{segment}/{controller} disable', idempotent=True)
        self.enabled.pop((segment, controller), None)
        if not response.success:
            raise SessionError(f'{segment}/{controller} would not disable: {response.message}')

    def _start_reference(self) -> float:
        client = self.ros.service(Trigger, self.names.reference_start)
        start = self.ros.now()
        response = self.ros.call(client, Trigger.Request(), CALL_TIMEOUT, 'reference start')
        if not response.success:
            raise SessionError(f'the reference did not start: {response.message}')
        self.reference_running = True
        return start

    def _stop_reference(self) -> None:
        client = self.ros.service(Trigger, self.names.reference_stop)
        self.ros.call(client, Trigger.Request(), CALL_TIMEOUT, 'reference stop', idempotent=True)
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
            self._write_processes()
        except OSError as error:
            summary.problems.append(f'{PROCESSES} not written: {error}')
        try:
            write_sidecar(self.bag, self.config, summary, self.phases)
        except OSError as error:
            summary.problems.append(f'session sidecar not written: {error}')
        if summary.problems and summary.outcome == summaries.COMPLETED:
            summary.exit_code = EXIT_FAILED
            summary.outcome, summary.reason = summaries.FAILED, summary.problems[0]

    def _stop_nodes(self, clean: bool) -> None:
        ros = self.client
        summary = self.summary
        driver_up = (self._alive('driver') or self._alive('container')
                     if not self.config.remote_driver
                     else ros is not None and self._driver_status in ros.watch.received)
        if ros is not None and not clean and driver_up:
            answer = ros.call_quietly(ros.service(Trigger, self.names.estop),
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

    def _write_processes(self) -> None:
        """Say when each process ran: s after the session's start, and as Unix time."""
        wall = time.time() - time.monotonic()  # Unix time of time.monotonic() == 0

        def times(key: str, at: float | None) -> dict[str, float | None]:
            return {key: None if at is None else round(at - self.started, 3),
                    f'{key}_unix': None if at is None else round(at + wall, 3)}

        rows = [{'label': p.label, 'kind': self.kinds.get(p.label, ''), 'pid': p.popen.pid,
                 **times('started', p.started_at), **times('ended', p.ended_at),
                 'exit_code': p.returncode, 'log': str(p.log_path)}
                for p in self.group.processes]
        (self.group.log_dir / PROCESSES).write_text(json.dumps(rows, indent=1) + '\n')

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
