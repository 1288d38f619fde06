"""
Shared pieces of the estimation graph tests: experiment files, node stacks and probe streams.

Every stack is a driver on the sim backend in real time (time_scale 1), an estimator and a
learner for one segment, under its own robot name, so several stacks can share one DDS domain
(one graph) without their topics meeting. Experiment files are written into the test's tmp dir
with a ``sim:`` section that sets the truth the nodes must find.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Iterable, Sequence
import copy
import math
from pathlib import Path
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
import yaml

from skin_interfaces.msg import SegmentGeometry, SegmentModel
from skin_model import defaults
from skin_model.config import load_yaml, skin_to_dict
from skin_model.geometry import horizontal_length
from skin_ros.arrays import nanoseconds_of
from skin_ros.diagnostics import READY_KEY, status_values
from skin_ros.names import RobotNames, SegmentNames, status_name
from skin_sim.presets import load_material_preset, SKIN_DIR
from skin_testing.graph import Graph, NodeProcess, Probe

PSI = 6894.757
#: 2019 Table I actuation states, psi (p1, p2, p3, p4).
TABLE_I = defaults.TABLE_I_STATES_PSI  # 2019 Table I, psi
#: 2019 §V-A: the state estimate's error never exceeded this (1/m).
TABLE_I_BOUND = 0.7
#: Gauge of the vertical sensors on the short-segment skin (m): the default skin's 80 mm gauge
#: would sit unstretched on an 80 mm segment, below its calibrated range (10 % strain, 2018
#: §IV-C). 64 mm carries the paper's 25 % pre-strain (80 mm gauge on 100 mm) to an 80 mm segment.
SHORT_GAUGE = 0.064
#: The paper's pre-strain of an installed sensor: 80 mm vertical gauges on the 100 mm segment and
#: 65.96 mm horizontal ones on its 82.46 mm circumference less tabs (2019 §III-B), both 1.25.
PRESTRAIN = 1.25
#: The length (m) the default skin's actuators are cut for: the 100 mm segment (2019 §III).
ACTUATOR_LENGTH = defaults.LENGTH


def latched_qos() -> QoSProfile:
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _regauge(sensors: dict[str, Any], names: tuple[str, ...], gauge: float) -> None:
    """Give sensors a new gauge with the same IC-per-percent-strain response."""
    for name in names:
        cal = sensors[name]
        scale = cal['gauge_length'] / gauge
        # IC = A strain% + B at either gauge: a0 scales by the gauge ratio, a1 stays.
        cal['a0'] = cal['a0'] * scale
        cal['linear_min'] = cal['linear_min'] / scale
        cal['linear_max'] = cal['linear_max'] / scale
        cal['gauge_length'] = gauge


def _cut_actuators(actuators: dict[str, Any], scale: float) -> None:
    """
    Actuators of the same braid ``scale`` times as long: the same force at the same strain.

    A McKibben actuator's force depends on its contraction ratio, so F'(p, l) = F(p, l / scale):
    in 2019 Eq 3 b2 and b3 divide by the scale, b4 by its square, and the fitted range stretches.
    """
    for surface in actuators.values():
        surface['b2'] /= scale
        surface['b3'] /= scale
        surface['b4'] /= scale**2
        surface['length_min'] = surface.get('length_min', 0.080) * scale
        surface['length_max'] = surface.get('length_max', 0.120) * scale


def write_skin_pair(directory: Path, name: str, *, vertical_gauge: float | None = None,
                    horizontal_gauge: float | None = None,
                    actuator_scale: float = 1.0) -> tuple[Path, Path]:
    """
    Return a nominal skin and the sim's matching true skin, regauged and with actuators cut alike.

    The nominal one is the default skin (2018 Table I fits, Table II surfaces); the true one is the
    sim's paper_2019 preset (its per-part deviations, its slack and its ``sim`` physics) changed
    the same way. Files ``skin_<name>.yaml`` and ``skin_<name>_true.yaml`` in ``directory``.
    """
    paths = []
    for suffix, data in (('', skin_to_dict(defaults.paper_skin())),
                         ('_true', copy.deepcopy(load_yaml(SKIN_DIR / 'paper_2019.yaml')))):
        data['name'] = f'{name}{suffix}'
        if vertical_gauge is not None:
            _regauge(data['sensors'], ('v1', 'v2', 'v3', 'v4'), vertical_gauge)
        if horizontal_gauge is not None:
            _regauge(data['sensors'], ('h1', 'h2'), horizontal_gauge)
        if actuator_scale != 1.0:
            _cut_actuators(data['actuators'], actuator_scale)
        path = directory / f'skin_{name}{suffix}.yaml'
        path.write_text(yaml.safe_dump(data))
        paths.append(path)
    return paths[0], paths[1]


def write_short_skins(directory: Path, gauge: float = SHORT_GAUGE) -> tuple[Path, Path]:
    """Return the default skin and the sim's true one with ``gauge`` (m) vertical sensors."""
    return write_skin_pair(directory, 'short', vertical_gauge=gauge)


def write_segment_skins(directory: Path, radius: float, length: float) -> tuple[Path, Path]:
    """
    Return a skin made for a segment of ``radius`` and ``length`` (m), nominal and true.

    As the paper's skin is made for its 17.5 mm x 100 mm segment: every sensor gauge carries the
    paper's 25 % pre-strain once installed (on a 15 mm segment the default horizontal gauges would
    be slack, on a 25 mm one saturated; on 80 mm the vertical ones slack), and the actuators are
    cut to the segment's length (on 80 mm the default ones would be at the end of their Table II
    stroke, with no force left; on 120 mm at its start, pulling 25-38 N).
    """
    skin = defaults.paper_skin()
    horizontal = horizontal_length(radius, skin.tab_length, skin.stretch)
    return write_skin_pair(
        directory, f'r{radius * 1e3:.0f}l{length * 1e3:.0f}',
        vertical_gauge=length / PRESTRAIN, horizontal_gauge=horizontal / PRESTRAIN,
        actuator_scale=length / ACTUATOR_LENGTH)


def segment_stiffness(material: str, radius: float) -> float:
    """
    Return the true K_b (N m^2) of a sim ``material`` segment with its skin at ``radius`` (m).

    The sim's preset K_b is skin and segment together (2019 §V-B) at the preset's radius
    (skin_sim/README.md). Its bare elastomer's share is E I (E from skin_model.defaults.MATERIALS,
    I of the section), which scales as r^4; the rest is the skin's, a shell of fabric and
    actuators of the same thickness around the segment, whose I = pi r^3 t scales as r^3. K_b does
    not depend on the length.
    """
    preset = load_material_preset(material)
    bare = defaults.MATERIALS[material]
    bare_share = bare.elastic_modulus * bare.second_moment(preset.radius)
    skin_share = preset.bending_stiffness - bare_share
    return (bare.elastic_modulus * bare.second_moment(radius)
            + skin_share * (radius / preset.radius) ** 3)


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

    def __init__(self, graph: Graph, config: Path, robot: str, *, learner: bool = True,
                 seed: int = 11, estimator_params: dict[str, Any] | None = None) -> None:
        self.graph = graph
        self.config = config
        self.robot = robot
        self.seed = seed
        self.names = SegmentNames(robot, 'seg0')
        self.ns = self.names.namespace
        self.driver = self.start_driver()
        self.estimator = graph.start('skin_estimation', 'estimator', name=f'{robot}_estimator',
                                     params={'config': str(config), **(estimator_params or {})},
                                     namespace=self.ns)
        self.learner = self.start_learner() if learner else None
        probe = graph.probe
        self.probe = probe
        self.curvature = probe.collect(Vector3Stamped, self.names.curvature)
        self.truth = probe.collect(Vector3Stamped, self.names.ground_truth_curvature)
        # Measured pressures (Pa) and commands with their sender's stamp of each (wall s): timed
        # where they happened, not when a probe behind a loaded machine got to them.
        self.measured = probe.collect_stamped(Float64MultiArray, self.names.pressure_measured,
                                              10, lambda m: list(m.data))
        self.geometry = probe.collect(SegmentGeometry, self.names.geometry, latched_qos())
        self.model = probe.collect(SegmentModel, self.names.model, latched_qos())
        self.commands = probe.collect_stamped(Float64MultiArray, self.names.pressure_command,
                                              10, lambda m: list(m.data))
        self.command_pub = probe.node.create_publisher(Float64MultiArray,
                                                       self.names.pressure_command, 10)

    def start_driver(self, name: str | None = None) -> NodeProcess:
        return self.graph.start('skin_driver', 'driver', name=name or f'{self.robot}_driver',
                                params={'config': str(self.config), 'backend': 'sim',
                                        'time_scale': 1.0, 'seed': self.seed},
                                namespace=RobotNames(self.robot).namespace)

    def start_learner(self, name: str | None = None) -> NodeProcess:
        return self.graph.start('skin_estimation', 'learner', name=name or f'{self.robot}_learner',
                                params={'config': str(self.config)}, namespace=self.ns)

    def command(self, psi: tuple[float, ...]) -> None:
        self.command_pub.publish(Float64MultiArray(data=[p * PSI for p in psi]))

    def wait_learner_ready(self, diagnostics: list[DiagnosticArray], timeout: float = 20.0,
                           since: int = 0) -> None:
        """Wait until the learner's diagnostics (from index ``since`` on) say a goal would run."""
        def ready() -> bool:
            status = self.status(diagnostics[since:], 'learner')
            return status is not None and status_values(status).get(READY_KEY) == 'true'

        if not self.probe.spin_until(ready, timeout):
            status = self.status(diagnostics, 'learner')
            raise AssertionError(f'{self.robot} learner not ready: '
                                 f'{status.message if status else "no diagnostics"}')

    def status(self, diagnostics: list[DiagnosticArray], node: str) -> Any:
        """Return the latest diagnostic status of ``node`` ('estimator', 'learner') here."""
        for array in reversed(diagnostics):
            for status in array.status:
                if status.name == status_name(node, self.names.label):
                    return status
        return None


#: What the hold functions command: each stack with its state (psi, one per actuator).
StacksAndStates = Sequence[tuple[Stack, tuple[float, ...]]]


def hold(stacks_and_states: StacksAndStates, duration: float, probe: Probe) -> None:
    """Command each stack's state at 10 Hz for ``duration`` s, as a user's script would."""
    deadline = time.monotonic() + duration
    while time.monotonic() < deadline:
        for stack, state in stacks_and_states:
            stack.command(state)
        probe.spin_for(0.1)  # the command period


def hold_until(stacks_and_states: StacksAndStates, condition: Callable[[], bool], probe: Probe,
               timeout: float, what: str) -> None:
    """Command each stack's state at 10 Hz until ``condition()``; fail naming ``what`` if not."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f'{what} within {timeout} s')
        for stack, state in stacks_and_states:
            stack.command(state)
        probe.spin_for(0.1)  # the command period


def hold_for_estimates(stacks_and_states: StacksAndStates, count: int, probe: Probe,
                       timeout: float = 20.0) -> None:
    """Command each stack's state at 10 Hz until ``count`` new estimates came from each."""
    marks = {id(stack): len(stack.curvature) for stack, _ in stacks_and_states}
    hold_until(stacks_and_states, lambda: all(len(stack.curvature) - marks[id(stack)] >= count
                                              for stack, _ in stacks_and_states),
               probe, timeout, f'fewer than {count} estimates')


def settle(stacks_and_states: StacksAndStates, probe: Probe, timeout: float = 10.0,
           window: float = 0.3,
           tolerance: float = 0.02) -> None:
    """
    Command each stack's state at 10 Hz until its true curvature has stopped moving.

    Settled: over the last ``window`` s of ground truth (driver stamps) both axes moved less than
    ``tolerance`` 1/m. The last truth from before the window counts too: a driver late on a
    loaded machine may have sampled the window once or not at all, and the plant moved meanwhile.
    Fails the test if any stack is still moving after ``timeout`` s.
    """
    marks = {id(stack): len(stack.truth) for stack, _ in stacks_and_states}

    def settled(stack: Stack) -> bool:
        truths = stack.truth[marks[id(stack)]:]
        if len(truths) < 2 or _stamp(truths[-1]) - _stamp(truths[0]) < window:
            return False
        start = _stamp(truths[-1]) - window
        first = max(i for i, t in enumerate(truths) if _stamp(t) <= start)
        recent = truths[first:]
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


def _stamp(msg: Any) -> float:
    return nanoseconds_of(msg.header.stamp) * 1e-9


def curvature_errors(estimates: Iterable[Any], truths: Sequence[Any]) -> list[float]:
    """
    |estimate - truth| (1/m) for each estimate, against the truth of the same device cycle.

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


def mean_truth(truths: Sequence[Any]) -> tuple[float, float]:
    xs = [t.vector.x for t in truths]
    ys = [t.vector.y for t in truths]
    return sum(xs) / len(xs), sum(ys) / len(ys)
