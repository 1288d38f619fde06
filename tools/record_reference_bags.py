"""
Record the reference sessions of bags/ from the simulator, with the stack and skin_bag's record.

Each session runs on a private loopback DDS domain (skin_testing.graph): the recorder first,
then the driver on the sim backend publishing the plant's time on /clock, and every node on
``use_sim_time``, so that a replay can time each sample exactly as the nodes did. Per segment:
the estimator, the learner and one ff_fb controller; one reference node. The session learns each
segment's stiffness (the default goal, base first), then tracks a short 2019 Fig 5 staircase
with ff_fb, stops and closes the bag. Beside the bag's metadata, session.yaml says how it was
made (the command, the seed), its phases in sample time and the metrics measured live on what the
session's own probe received, computed by skin_bag.report's functions.

    python tools/record_reference_bags.py                  # every session into bags/
    python tools/record_reference_bags.py --session dragon --output /tmp/bags --seed 7

Run after ``source tools/env.sh`` and ``make setup``; SKIN_TEST_DOMAINS picks the DDS domains.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass, field
from pathlib import Path
import shutil
import sys
import tempfile
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.action import ActionClient
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool, Trigger
import yaml

from skin_bag.recording import Sample
from skin_bag.report import Figures, Phase, tracking_metrics
from skin_interfaces.action import LearnStiffness
from skin_model.scheduling import NS_PER_S
from skin_ros.arrays import nanoseconds_of
from skin_ros.diagnostics import READY_KEY, status_values
from skin_ros.names import (
    CLOCK,
    CONTROLLER_ENABLE,
    CURVATURE,
    CURVATURE_REFERENCE,
    DIAGNOSTICS,
    GROUND_TRUTH_CURVATURE,
    PRESSURE_APPLIED,
    RobotNames,
    SegmentNames,
    SENSORS_LENGTH,
    SESSION_SIDECAR,
    status_name,
)
from skin_testing.control_stack import write_stack
from skin_testing.graph import Graph

REPO = Path(__file__).resolve().parent.parent

#: The staircase tracked (2019 Fig 5, short): each axis to +1 1/m, back through 0 to -1 1/m.
STAIRCASE = {'profile': 'staircase', 'step': 1.0, 'levels': 1, 'dwell': 1.5, 'axes': ['x', 'y']}
TRACKING = 10 * STAIRCASE['dwell']  # s: the rest, 8 levels, the last hold
SEED = 7
#: The controller node of every segment (its name in the bags).
CONTROLLER = 'ff_fb'
#: Not recorded, to keep the bags under 2 MB: the filtered lengths (they compress worst of all
#: streams, and a replay recomputes them; the estimator start is found by its geometry instead)
#: and the applied pressures (the commands after the driver's gate: in these sessions never
#: bounded, so the commands and measured pressures tell the same).
EXCLUDE = rf'/({SENSORS_LENGTH}|{PRESSURE_APPLIED})$'


@dataclass(frozen=True)
class SessionPlan:
    robot: str
    segments: list[dict[str, str]]
    scale: float = 1.0  # on the staircase (2019 §V-C kept the stack within both segments' reach)


SESSIONS = {
    'dragon': SessionPlan('dragon', [{'name': 'seg0', 'material': 'dragon_skin_10_slow'}]),
    'smooth': SessionPlan('smooth', [{'name': 'seg0', 'material': 'smooth_sil_935'}]),
    # 2019 §V-C: Smooth-Sil 935 at the base, Dragon Skin 10 Slow on top.
    'stack': SessionPlan('stack', [{'name': 'seg0', 'material': 'smooth_sil_935'},
                                   {'name': 'seg1', 'material': 'dragon_skin_10_slow'}], 0.75),
}


@dataclass
class Probe:
    """What the session's probe received: /clock and each segment's streams, as Samples."""

    now: int = 0  # ns, the latest /clock
    curvature: dict[str, list[Sample]] = field(default_factory=dict)
    reference: dict[str, list[Sample]] = field(default_factory=dict)
    truth: dict[str, list[Sample]] = field(default_factory=dict)


def _sample(msg: Vector3Stamped) -> Sample:
    stamp = nanoseconds_of(msg.header.stamp)
    return Sample(0, 0, (msg.vector.x, msg.vector.y), stamp)


def record_session(name: str, output: Path, seed: int, work: Path) -> dict[str, Any]:
    plan = SESSIONS[name]
    robot = plan.robot
    segments = [s['name'] for s in plan.segments]
    config = write_stack(work, robot, plan.segments)
    graph = Graph(work)
    probe = graph.probe
    heard = Probe()

    def on_clock(msg: Clock) -> None:
        heard.now = nanoseconds_of(msg.clock)

    probe.node.create_subscription(Clock, CLOCK, on_clock, 100)
    for segment in segments:
        names = SegmentNames(robot, segment)
        for store, topic in ((heard.curvature, CURVATURE),
                             (heard.reference, CURVATURE_REFERENCE),
                             (heard.truth, GROUND_TRUTH_CURVATURE)):
            samples: list[Sample] = store.setdefault(segment, [])
            probe.node.create_subscription(Vector3Stamped, names(topic),
                                           lambda m, s=samples: s.append(_sample(m)), 1000)
    diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS, 50)
    bag = output / name
    sim = {'use_sim_time': True, 'config': str(config)}
    try:
        recorder = graph.start('skin_bag', 'record', name='recorder', params={
            'config': str(config), 'output': str(bag), 'exclude': EXCLUDE,
            'flush_period': 1.0})
        wait_for_log(recorder, 'recording')
        stack = []
        for segment in segments:
            ns = SegmentNames(robot, segment).namespace
            stack.append(graph.start('skin_estimation', 'learner', namespace=ns,
                                     name=f'{segment}_learner', params=sim))
            stack.append(graph.start('skin_control', 'controller', '--ros-args', '-r',
                                     f'__node:={CONTROLLER}', namespace=ns,
                                     name=f'{segment}_{CONTROLLER}',
                                     params={**sim, 'mode': 'ff_fb'}))
        stack.append(graph.start('skin_control', 'reference', name='reference', params={
            **sim, **STAIRCASE, 'scales': [plan.scale]}))
        # Then the driver, once those are up, and the estimators once the recorder takes the
        # driver's streams: the bag holds every sample an estimator used, from its first, and
        # little before it.
        expected = [status_name(node, SegmentNames(robot, segment).label)
                    for segment in segments for node in ('learner', CONTROLLER)]
        assert probe.spin_until(lambda: all(_status(diagnostics, name) for name in expected),
                                60.0), f'not every node came up: {expected}'
        stack.insert(0, graph.start('skin_driver', 'driver', name='driver',
                                    namespace=RobotNames(robot).namespace, params={
                                        'config': str(config), 'backend': 'sim', 'seed': seed,
                                        'publish_clock': True}))
        for segment in segments:
            wait_for_log(recorder, f'recording {SegmentNames(robot, segment).sensors_raw}')
        for segment in segments:
            stack.append(graph.start('skin_estimation', 'estimator',
                                     namespace=SegmentNames(robot, segment).namespace,
                                     name=f'{segment}_estimator', params=sim))

        phases: list[Phase] = []
        learned: dict[str, dict[str, Any]] = {}
        for segment in segments:  # base first, then top (2019 §V-C)
            learned[segment] = learn(probe, diagnostics, robot, segment, heard, phases)
        started = track(probe, robot, segments, heard, phases)
        # The driver first: the session is over, and the bag ends with it.
        assert stack[0].stop() == 0, stack[0].stderr()
        assert recorder.stop() == 0, recorder.stderr()
        for process in reversed(stack[1:]):
            assert process.stop() == 0, f'{process.name}: {process.stderr()}'
        print(recorder.stderr().strip().splitlines()[-1])
    finally:
        problems = graph.close()
    if problems:
        raise RuntimeError('\n'.join(problems))

    tracking = {}
    for phase in phases:
        if phase.kind != 'tracking':
            continue
        start, end = round(phase.start * NS_PER_S), round(phase.end * NS_PER_S)
        figures = tracking_metrics(heard.curvature[phase.segment], heard.reference[phase.segment],
                                   start, end)
        truth = tracking_metrics(heard.truth[phase.segment], heard.reference[phase.segment],
                                 start, end)
        assert figures is not None, f'{phase.segment}: no curvature while tracking'
        tracking[phase.segment] = {'controller': phase.controller, 'estimated': _plain(figures),
                                   'truth': _plain(truth) if truth else None}
    _ = started
    sidecar = {
        'session': name,
        'made_by': f'python tools/record_reference_bags.py --session {name} --seed {seed}',
        'seed': seed,
        'robot': robot,
        'segments': plan.segments,
        'staircase': {**STAIRCASE, 'scale': plan.scale},
        'phases': [asdict(p) for p in phases],
        'metrics': {'tracking': tracking, 'learned': learned},
    }
    (bag / SESSION_SIDECAR).write_text(yaml.safe_dump(sidecar, sort_keys=False))
    return sidecar


def wait_for_log(process: Any, text: str, timeout: float = 30.0) -> None:
    """Wait until ``text`` is in the process's log (stderr): there is no event to wait on."""
    deadline = time.monotonic() + timeout
    while text not in process.stderr():
        assert process.alive() and time.monotonic() < deadline, \
            f'{process.name}: no {text!r} in its log:\n{process.stderr()}'
        time.sleep(0.05)


def _plain(figures: Figures) -> dict[str, float | int]:
    return {k: (float(v) if isinstance(v, float) else v) for k, v in asdict(figures).items()}


def _status(diagnostics: list[Any], name: str) -> Any:
    for array in reversed(diagnostics):
        for status in array.status:
            if status.name == name:
                return status
    return None


def learn(probe: Any, diagnostics: list[Any], robot: str, segment: str, heard: Probe,
          phases: list[Phase]) -> dict[str, Any]:
    """Run the default learn_stiffness goal on ``segment``; return what it learned."""
    names = SegmentNames(robot, segment)

    def ready() -> bool:
        status = _status(diagnostics, status_name('learner', names.label))
        return status is not None and status_values(status).get(READY_KEY) == 'true'

    assert probe.spin_until(ready, 60.0), f'{names.label}: the learner never got ready'
    client = ActionClient(probe.node, LearnStiffness, names.learn_stiffness)
    assert probe.spin_until(client.server_is_ready, 15.0)
    start = heard.now
    goal = client.send_goal_async(LearnStiffness.Goal())
    assert probe.spin_until(goal.done, 10.0) and goal.result().accepted, 'goal refused'
    result = goal.result().get_result_async()
    assert probe.spin_until(result.done, 120.0), f'{robot}/{segment}: no learning result'
    answer = result.result().result
    assert answer.success, answer.message
    phases.append(Phase('learning', segment, start / NS_PER_S, heard.now / NS_PER_S))
    print(f'{robot}/{segment}: {answer.message}')
    return {'bending_stiffness': answer.bending_stiffness, 'std': answer.bending_stiffness_std,
            'ci95': answer.ci95, 'samples': len(answer.samples)}


def track(probe: Any, robot: str, segments: list[str], heard: Probe,
          phases: list[Phase]) -> int:
    """Enable ff_fb on every segment, run the staircase once, disable; add the phases."""
    def call(client: Any, request: Any) -> Any:
        assert probe.spin_until(client.service_is_ready, 15.0), client.srv_name
        future = client.call_async(request)
        assert probe.spin_until(future.done, 10.0), client.srv_name
        return future.result()

    # The model of a segment learned last reaches its controller first.
    for segment in segments:
        enable = probe.node.create_client(SetBool, SegmentNames(robot, segment).controller(
            CONTROLLER_ENABLE, CONTROLLER))
        deadline = time.monotonic() + 10.0
        while True:
            response = call(enable, SetBool.Request(data=True))
            if response.success or time.monotonic() > deadline:
                break
            probe.spin_for(0.2)  # not ready yet (a model or fresh curvature): ask again
        assert response.success, response.message
    start_client = probe.node.create_client(Trigger, RobotNames(robot).reference_start)
    stop_client = probe.node.create_client(Trigger, RobotNames(robot).reference_stop)
    assert call(start_client, Trigger.Request()).success
    start = heard.now
    target = start + round(TRACKING * NS_PER_S)
    assert probe.spin_until(lambda: heard.now >= target, TRACKING + 20.0), 'the clock stalled'
    call(stop_client, Trigger.Request())
    for segment in segments:
        disable = probe.node.create_client(SetBool, SegmentNames(robot, segment).controller(
            CONTROLLER_ENABLE, CONTROLLER))
        assert call(disable, SetBool.Request(data=False)).success
        phases.append(Phase('tracking', segment, start / NS_PER_S, target / NS_PER_S,
                            SegmentNames(robot, segment).node(CONTROLLER)))
    return start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--session', choices=sorted(SESSIONS), action='append',
                        help='session(s) to record (default: all)')
    parser.add_argument('--output', type=Path, default=REPO / 'bags',
                        help='directory the bags go into (default bags/)')
    parser.add_argument('--seed', type=int, default=SEED, help="the simulated plant's seed")
    parser.add_argument('--force', action='store_true', help='replace existing bags')
    args = parser.parse_args()
    for name in args.session or sorted(SESSIONS):
        bag = args.output / name
        if bag.exists():
            if not args.force:
                print(f'{bag} exists; --force replaces it', file=sys.stderr)
                return 2
            shutil.rmtree(bag)
        with tempfile.TemporaryDirectory(prefix=f'skin_bag_{name}_') as work:
            record_session(name, args.output, args.seed, Path(work))
        size = sum(p.stat().st_size for p in bag.iterdir())
        print(f'{bag}: {size / 1e6:.2f} MB')
    return 0


if __name__ == '__main__':
    sys.exit(main())
