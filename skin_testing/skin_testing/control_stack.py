"""
Shared pieces of the control graph tests: a segment stack with controllers, runs and metrics.

A ``ControlStack`` is one robot on the sim backend: driver, one estimator and learner per
segment, one controller per segment and mode (each under its own name, so one can be enabled at a
time), and the reference node; the probe records references, estimated and true curvatures and
applied pressures, so that a run of one controller can be judged with skin_model.metrics.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
from pathlib import Path
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
import numpy as np
from rclpy.action import ActionClient
from rclpy.client import Client
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
import yaml

from skin_interfaces.action import LearnStiffness
from skin_interfaces.msg import SegmentModel
from skin_model import metrics
from skin_ros.arrays import nanoseconds_of
from skin_ros.diagnostics import READY_KEY, status_values
from skin_ros.names import CONTROLLER_ENABLE, DIAGNOSTICS, RobotNames, SegmentNames, status_name
from skin_testing.estimation_stack import latched_qos
from skin_testing.graph import Graph, NodeProcess

#: Controllers per segment: (node name, parameters). ``ff_generalized`` is 2019 §V-B's
#: generalized model (60 kN mm^2), ``ff`` the learned one.
CONTROLLERS = {
    'ff_generalized': {'mode': 'ff', 'stiffness_source': 'fixed'},
    'ff': {'mode': 'ff'},
    'fb': {'mode': 'fb'},
    'ff_fb': {'mode': 'ff_fb'},
}


def _stamp(msg: Any) -> float:
    return nanoseconds_of(msg.header.stamp) * 1e-9


def _arrived(into: list[Any], msg: Any) -> None:
    into.append((time.monotonic(), list(msg.data)))


def write_stack(directory: Path, robot: str, segments: list[dict[str, Any]],
                sim: dict[str, Any] | None = None) -> Path:
    """Write an experiment file: ``segments`` as the experiment names them, the sim's truth."""
    entries = [{'skin': 'paper_2019', **segment} for segment in segments]
    truth = [{'true_material': s['material']} for s in segments]
    data = {'robot': robot, 'segments': entries, 'sim': {'segments': truth, **(sim or {})}}
    path = directory / f'{robot}.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def configured_model(spec: Any) -> SegmentModel:
    """Return a segment's model before learning: its configured geometry and K_b."""
    return SegmentModel(radius=spec.radius, length=spec.length, rest_lengths=[spec.length] * 4,
                        bending_stiffness=spec.bending_stiffness,
                        stiffness_source=SegmentModel.CONFIGURED)


#: Queue depth of the probe's recordings of a run: 10 s of a 100 Hz stream.
RECORD_DEPTH = 1000


@dataclass
class Record:
    """What one segment did during one run, on the probe's side."""

    reference: list[Any]
    curvature: list[Any]
    truth: list[Any]
    applied: list[Any]


class ControlStack:
    def __init__(self, graph: Graph, config: Path, robot: str, segments: list[str], *,
                 reference: dict[str, Any] | None,
                 controllers: dict[str, dict[str, Any]] = CONTROLLERS, seed: int = 7,
                 driver: dict[str, Any] | None = None, sim_time: bool = False) -> None:
        """
        Start the robot's nodes; ``sim_time``: the driver's plant is the clock (/clock).

        On sim time a loaded machine slows the plant and every node with it, instead of the
        nodes finding the plant's readings late (a rod plant at real time on two busy cores);
        stamps, and the times start_reference returns, are then the plant's. One robot at a
        time per domain: two drivers would publish two /clocks.
        """
        self.graph = graph
        self.sim_time = sim_time
        clock = {'use_sim_time': True} if sim_time else {}
        self.robot = robot
        self.segments = segments
        probe = graph.probe
        self.probe = probe
        first = len(graph.processes)
        # ``driver``: other parameters of the driver (another backend: {'backend': 'serial', ...}).
        self.driver = graph.start('skin_driver', 'driver', name=f'{robot}_driver',
                                  params={'config': str(config), 'backend': 'sim', 'seed': seed,
                                          **({'publish_clock': True} if sim_time else {}),
                                          **(driver or {})},
                                  namespace=RobotNames(robot).namespace)
        self.config = config
        for segment in segments:
            ns = SegmentNames(robot, segment).namespace
            graph.start('skin_estimation', 'estimator', name=f'{robot}_{segment}_estimator',
                        params={'config': str(config), **clock}, namespace=ns)
            graph.start('skin_estimation', 'learner', name=f'{robot}_{segment}_learner',
                        params={'config': str(config), **clock}, namespace=ns)
        #: The controllers running now, by name: each one's process per segment.
        self.controllers: dict[str, list[NodeProcess]] = {}
        for name, params in controllers.items():
            self.start_controller(name, params)
        if reference is not None:  # None: another node (the tip node) gives the references
            graph.start('skin_control', 'reference', name=f'{robot}_reference',
                        params={'config': str(config), **clock, **reference})
        self.processes = [p for p in graph.processes[first:]
                          if not any(p in started for started in self.controllers.values())]
        self.diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS, 50)
        self.records = {s: Record([], [], [], []) for s in segments}
        self.models: dict[str, list[Any]] = {}
        for segment in segments:
            names = SegmentNames(robot, segment)
            record = self.records[segment]
            # RECORD_DEPTH deep: the probe records the run, and a probe behind a loaded machine
            # must not lose samples from its own queue (a gap in the truth loses a step).
            probe.node.create_subscription(Vector3Stamped, names.curvature_reference,
                                           record.reference.append, RECORD_DEPTH)
            probe.node.create_subscription(Vector3Stamped, names.curvature,
                                           record.curvature.append, RECORD_DEPTH)
            probe.node.create_subscription(Vector3Stamped, names.ground_truth_curvature,
                                           record.truth.append, RECORD_DEPTH)
            probe.node.create_subscription(Float64MultiArray, names.pressure_applied,
                                           functools.partial(_arrived, record.applied),
                                           RECORD_DEPTH)
            self.models[segment] = probe.collect(SegmentModel, names.model, latched_qos())
        self.start_client = probe.client(Trigger, RobotNames(robot).reference_start)
        self.stop_client = probe.client(Trigger, RobotNames(robot).reference_stop)

    def start_controller(self, name: str, params: dict[str, Any]) -> None:
        """Start a controller node called ``name`` with ``params`` on every segment."""
        self.controllers[name] = [
            self.graph.start('skin_control', 'controller', '--ros-args', '-r', f'__node:={name}',
                             name=f'{self.robot}_{segment}_{name}',
                             params={'config': str(self.config),
                                     **({'use_sim_time': True} if self.sim_time else {}),
                                     **params},
                             namespace=SegmentNames(self.robot, segment).namespace)
            for segment in self.segments]

    def stop_controller(self, name: str) -> None:
        """Stop controller ``name`` on every segment (SIGINT; each must exit 0)."""
        _stop_all(self.controllers.pop(name))

    def stop(self) -> None:
        """Stop every process of this stack (SIGINT; each must exit 0)."""
        for name in list(self.controllers):
            self.stop_controller(name)
        _stop_all(self.processes)

    # --- learning -------------------------------------------------------------------------
    def status(self, node: str, segment: str) -> Any:
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == status_name(node, SegmentNames(self.robot, segment).label):
                    return status
        return None

    def begin_learning(self, segment: str, actuators: tuple[int, ...] = ()) -> Future:
        """
        Send a learn_stiffness goal to ``segment``; return the result future.

        The learner's default goal (every actuator at its default pressures) unless
        ``actuators`` (1..4) names fewer.
        """
        probe = self.probe

        def ready() -> bool:
            status = self.status('learner', segment)
            return status is not None and status_values(status).get(READY_KEY) == 'true'

        assert probe.spin_until(ready, 40.0), f'{self.robot}/{segment} learner never ready'
        client = ActionClient(probe.node, LearnStiffness,
                              SegmentNames(self.robot, segment).learn_stiffness)
        assert probe.spin_until(client.server_is_ready, 15.0)
        goal = client.send_goal_async(LearnStiffness.Goal(actuators=list(actuators)))
        assert probe.spin_until(goal.done, 10.0) and goal.result().accepted
        result: Future = goal.result().get_result_async()
        return result

    def learn(self, segment: str, timeout: float = 90.0, actuators: tuple[int, ...] = ()) -> Any:
        """Run a learn_stiffness goal on ``segment`` (begin_learning); return the result."""
        result = self.begin_learning(segment, actuators)
        assert self.probe.spin_until(result.done, timeout), f'{self.robot}/{segment}: no result'
        return result.result().result

    # --- runs -----------------------------------------------------------------------------
    def call(self, client: Client, request: Any, timeout: float = 10.0,
             idempotent: bool = False) -> Any:
        assert self.probe.spin_until(client.service_is_ready, 15.0), client.srv_name
        return self.probe.call(client, request, timeout, idempotent=idempotent)

    def enable(self, controller: str, segment: str, on: bool = True,
               ready_within: float = 15.0) -> Any:
        """
        Call enable; a refusal because an input has not arrived *yet* is asked again.

        On a loaded machine the probe may see the curvature before the controller does; any
        other refusal (the segment is held, no model) is returned at once.
        """
        names = SegmentNames(self.robot, segment)
        client = self.probe.client(SetBool, names.controller(CONTROLLER_ENABLE, controller))
        deadline = time.monotonic() + ready_within
        while True:
            try:
                response = self.call(client, SetBool.Request(data=on), idempotent=True)
            except AssertionError as error:
                raise AssertionError(f'{error}\n{self._controller_state(controller, segment)}'
                                     ) from None
            if response.success or 'yet' not in response.message or time.monotonic() > deadline:
                return response
            self.probe.spin_for(0.1)  # the controller's next input, then ask again

    def _controller_state(self, controller: str, segment: str) -> str:
        """Whether the controller process runs, and its log: why a call went unanswered."""
        process = self.controllers[controller][self.segments.index(segment)]
        state = 'running' if process.alive() else f'exited {process.popen.returncode}'
        return (f'{process.name} ({state}) stdout:\n{process.stdout()[-2000:]}\n'
                f'stderr:\n{process.stderr()[-2000:]}')

    def start_reference(self) -> float:
        """Start the profile; return when, as the senders stamp (wall, or the plant's time)."""
        response = self.call(self.start_client, Trigger.Request())
        assert response.success, response.message
        if not self.sim_time:
            return time.time()
        # The newest truth the probe holds: no later than the start, so a run judged from it
        # begins with some of the profile's first hold at rest.
        stamps = [_stamp(r.truth[-1]) for r in self.records.values() if r.truth]
        assert stamps, f'{self.robot}: no truth recorded before the profile started'
        return max(stamps)

    def stop_reference(self) -> Any:
        return self.call(self.stop_client, Trigger.Request(), idempotent=True)

    # --- the probe's records, by the senders' stamps ----------------------------------------
    def recorded_until(self, until: float) -> bool:
        """Say whether every segment's estimate and truth reach the senders' time ``until``."""
        return all(stream and _stamp(stream[-1]) >= until
                   for record in self.records.values()
                   for stream in (record.curvature, record.truth))

    def wait_recorded(self, until: float, timeout: float = 30.0) -> None:
        """
        Spin until the records reach the senders' wall time ``until``.

        A probe behind a loaded machine takes the 100 Hz streams seconds after they were sent
        (their queues are RECORD_DEPTH deep so that it loses none): a run is judged once its
        records hold all of it, not when the wall clock says it ended.
        """
        if not self.probe.spin_until(lambda: self.recorded_until(until), timeout):
            newest = {s: [_stamp(stream[-1]) - until if stream else None
                          for stream in (r.curvature, r.truth)]
                      for s, r in self.records.items()}
            raise AssertionError(f'{self.robot}: the records did not reach {until:.2f} within '
                                 f'{timeout} s; newest estimate, truth minus it (s): {newest}')

    def truth_at(self, segment: str, when: float, timeout: float = 30.0) -> Any:
        """Return the first true curvature of ``segment`` stamped at ``when`` or later."""
        truth = self.records[segment].truth
        assert self.probe.spin_until(lambda: bool(truth) and _stamp(truth[-1]) >= when,
                                     timeout), f'{segment}: no truth stamped after {when:.2f}'
        return next(m for m in truth if _stamp(m) >= when)


def _stop_all(processes: list[NodeProcess]) -> None:
    for process in reversed(processes):
        code = process.stop()
        assert code == 0, f'{process.name} exited with {code}: {process.stderr()}'


def judge(record: Record, start: float, end: float, truth: bool = False) -> metrics.ControlMetrics:
    """Metrics of one segment between wall times ``start`` and ``end`` (stamps are wall time)."""
    stream = record.truth if truth else record.curvature
    measured = [m for m in stream if start <= _stamp(m) <= end]
    references = sorted((m for m in record.reference if _stamp(m) <= end), key=_stamp)
    t = np.array([_stamp(m) for m in measured])
    rows = np.array([(m.vector.x, m.vector.y) for m in measured])
    ref_t = np.array([_stamp(m) for m in references])
    ref_rows = np.array([(m.vector.x, m.vector.y) for m in references])
    reference = metrics.hold(ref_t, ref_rows, t)
    return metrics.control_metrics(t - t[0], reference, rows)
