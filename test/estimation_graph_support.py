"""
Shared pieces of the estimation graph tests: experiment files, node stacks and probe streams.

Every stack is a driver on the sim backend in real time (time_scale 1), an estimator and a
learner for one segment, under its own robot name, so several stacks can share one DDS domain
(one graph) without their topics meeting. Experiment files are written into the test's tmp dir
with a ``sim:`` section that sets the truth the nodes must find.
"""

from __future__ import annotations

import bisect
import copy
import math
from pathlib import Path
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray
import yaml

from skin_interfaces.msg import SegmentGeometry, SegmentModel
from skin_model import defaults
from skin_model.config import load_yaml, skin_to_dict
from skin_ros.diagnostics import READY_KEY, status_values
from skin_sim.presets import SKIN_DIR

PSI = 6894.757
#: 2019 Table I actuation states, psi (p1, p2, p3, p4).
TABLE_I = defaults.TABLE_I_STATES_PSI  # 2019 Table I, psi
#: 2019 §V-A: the state estimate's error never exceeded this (1/m).
TABLE_I_BOUND = 0.7
#: Gauge of the vertical sensors on the short-segment skin (m): the default skin's 80 mm gauge
#: would sit unstretched on an 80 mm segment, below its calibrated range (10 % strain, 2018
#: §IV-C). 64 mm carries the paper's 25 % pre-strain (80 mm gauge on 100 mm) to an 80 mm segment.
SHORT_GAUGE = 0.064


def latched_qos():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _regauge(sensors: dict[str, Any], gauge: float) -> None:
    """Give the vertical sensors a new gauge with the same IC-per-percent-strain response."""
    for name in ('v1', 'v2', 'v3', 'v4'):
        cal = sensors[name]
        scale = cal['gauge_length'] / gauge
        # IC = A strain% + B at either gauge: a0 scales by the gauge ratio, a1 stays.
        cal['a0'] = cal['a0'] * scale
        cal['linear_min'] = cal['linear_min'] / scale
        cal['linear_max'] = cal['linear_max'] / scale
        cal['gauge_length'] = gauge


def write_short_skins(directory: Path, gauge: float = SHORT_GAUGE) -> tuple[Path, Path]:
    """A nominal skin and the sim's matching true skin with ``gauge`` (m) vertical sensors.

    The nominal one is the default skin (2018 Table I fits) regauged; the true one is the sim's
    paper_2019 preset (its per-sensor deviations and its ``sim`` physics) regauged the same way.
    """
    nominal = skin_to_dict(defaults.paper_skin())
    nominal['name'] = f'short_{gauge * 1e3:.0f}mm'
    _regauge(nominal['sensors'], gauge)
    true = copy.deepcopy(load_yaml(SKIN_DIR / 'paper_2019.yaml'))
    true['name'] = f'short_{gauge * 1e3:.0f}mm_true'
    _regauge(true['sensors'], gauge)
    nominal_path = directory / 'skin_short.yaml'
    true_path = directory / 'skin_short_true.yaml'
    nominal_path.write_text(yaml.safe_dump(nominal))
    true_path.write_text(yaml.safe_dump(true))
    return nominal_path, true_path


def write_experiment(directory: Path, robot: str, *, material: str = 'dragon_skin_10_slow',
                     skin: str = 'paper_2019', truth: dict[str, Any] | None = None,
                     faults: list[dict[str, Any]] | None = None, **segment: Any) -> Path:
    """One-segment experiment ``robot``/seg0; ``truth`` is the sim's segment entry."""
    entry = {'name': 'seg0', 'skin': skin, 'material': material, **segment}
    sim: dict[str, Any] = {'segments': [{'true_material': material, **(truth or {})}]}
    if faults:
        sim['faults'] = faults
    data = {'robot': robot, 'segments': [entry], 'sim': sim}
    path = directory / f'{robot}.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


class Stack:
    """Driver, estimator (and learner) of one robot's seg0, and the probe's view of them."""

    def __init__(self, graph, config: Path, robot: str, *, learner: bool = True,
                 seed: int = 11, estimator_params: dict[str, Any] | None = None) -> None:
        self.graph = graph
        self.config = config
        self.robot = robot
        self.seed = seed
        self.ns = f'/{robot}/seg0'
        self.driver = self.start_driver()
        self.estimator = graph.start('skin_estimation', 'estimator', name=f'{robot}_estimator',
                                     params={'config': str(config), **(estimator_params or {})},
                                     namespace=self.ns)
        self.learner = self.start_learner() if learner else None
        probe = graph.probe
        self.probe = probe
        self.curvature = probe.collect(Vector3Stamped, f'{self.ns}/curvature')
        self.truth = probe.collect(Vector3Stamped, f'{self.ns}/ground_truth/curvature')
        self.measured: list[Float64MultiArray] = []
        self.measured_at: list[float] = []  # monotonic s of arrival, one per measured message

        def on_measured(msg: Float64MultiArray) -> None:
            self.measured.append(msg)
            self.measured_at.append(time.monotonic())

        probe.node.create_subscription(Float64MultiArray, f'{self.ns}/pressure/measured',
                                       on_measured, 10)
        self.geometry = probe.collect(SegmentGeometry, f'{self.ns}/geometry', latched_qos())
        self.model = probe.collect(SegmentModel, f'{self.ns}/model', latched_qos())
        self.commands: list[tuple[float, list[float]]] = []
        probe.node.create_subscription(
            Float64MultiArray, f'{self.ns}/pressure/command',
            lambda m: self.commands.append((time.monotonic(), list(m.data))), 10)
        self.command_pub = probe.node.create_publisher(Float64MultiArray,
                                                       f'{self.ns}/pressure/command', 10)

    def start_driver(self, name: str | None = None):
        return self.graph.start('skin_driver', 'driver', name=name or f'{self.robot}_driver',
                                params={'config': str(self.config), 'backend': 'sim',
                                        'time_scale': 1.0, 'seed': self.seed},
                                namespace=f'/{self.robot}')

    def start_learner(self, name: str | None = None):
        return self.graph.start('skin_estimation', 'learner', name=name or f'{self.robot}_learner',
                                params={'config': str(self.config)}, namespace=self.ns)

    def command(self, psi: tuple[float, ...]) -> None:
        self.command_pub.publish(Float64MultiArray(data=[p * PSI for p in psi]))

    def wait_learner_ready(self, diagnostics: list[DiagnosticArray], timeout: float = 20.0,
                           since: int = 0):
        """Wait until the learner's diagnostics (from index ``since`` on) say a goal would run."""
        def ready() -> bool:
            status = self.status(diagnostics[since:], 'learner')
            return status is not None and status_values(status).get(READY_KEY) == 'true'

        if not self.probe.spin_until(ready, timeout):
            status = self.status(diagnostics, 'learner')
            raise AssertionError(f'{self.robot} learner not ready: '
                                 f'{status.message if status else "no diagnostics"}')

    def status(self, diagnostics: list[DiagnosticArray], node: str):
        """The latest diagnostic status of ``node`` ('estimator', 'learner') for this robot."""
        for array in reversed(diagnostics):
            for status in array.status:
                if status.name == f'{node}: {self.robot}/seg0':
                    return status
        return None


def hold(stacks_and_states, duration: float, probe) -> None:
    """Command each stack's state at 10 Hz for ``duration`` s, as a user's script would."""
    deadline = time.monotonic() + duration
    while time.monotonic() < deadline:
        for stack, state in stacks_and_states:
            stack.command(state)
        probe.spin_for(0.1)  # the command period


def settle(stacks_and_states, probe, timeout: float = 10.0, window: float = 0.3,
           tolerance: float = 0.02) -> None:
    """
    Command each stack's state at 10 Hz until its true curvature has stopped moving.

    Settled: over the last ``window`` s of ground truth (driver stamps) both axes moved less than
    ``tolerance`` 1/m. Fails the test if any stack is still moving after ``timeout`` s.
    """
    marks = {id(stack): len(stack.truth) for stack, _ in stacks_and_states}

    def settled(stack) -> bool:
        truths = stack.truth[marks[id(stack)]:]
        if len(truths) < 2 or _stamp(truths[-1]) - _stamp(truths[0]) < window:
            return False
        recent = [t for t in truths if _stamp(t) >= _stamp(truths[-1]) - window]
        return all(max(v) - min(v) < tolerance for v in (
            [t.vector.x for t in recent], [t.vector.y for t in recent]))

    deadline = time.monotonic() + timeout
    while not all(settled(stack) for stack, _ in stacks_and_states):
        if time.monotonic() > deadline:
            moving = [stack.robot for stack, _ in stacks_and_states if not settled(stack)]
            raise AssertionError(f'true curvature of {moving} still moving after {timeout} s')
        for stack, state in stacks_and_states:
            stack.command(state)
        probe.spin_for(0.1)  # the command period


def _stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def curvature_errors(estimates, truths) -> list[float]:
    """|estimate - truth| (1/m) for each estimate, against the truth of the same device cycle.

    The estimate is stamped when its raw sample arrived, the truth when the driver published
    that cycle: the truth to compare with is the last one stamped at or before the estimate.
    """
    truths = sorted(truths, key=_stamp)
    stamps = [_stamp(t) for t in truths]
    errors = []
    for estimate in estimates:
        index = bisect.bisect_right(stamps, _stamp(estimate)) - 1
        if index < 0:
            continue
        truth = truths[index].vector
        errors.append(math.hypot(estimate.vector.x - truth.x, estimate.vector.y - truth.y))
    return errors


def mean_truth(truths) -> tuple[float, float]:
    xs = [t.vector.x for t in truths]
    ys = [t.vector.y for t in truths]
    return sum(xs) / len(xs), sum(ys) / len(ys)
