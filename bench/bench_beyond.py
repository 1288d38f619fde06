"""
Beyond-the-paper benchmarks (issue 10): the tip inverse's solve time, adaptive K_b convergence on
the two-segment stack, and the tip error at steady state.

1. skin_model.stack.solve_tip on random reachable targets of 2 and 5 segment stacks, from the
   straight stack: median and p99 solve time (targets: under 2 ms and 10 ms).
2. The two-segment stack of 2019 §V-C learns (base first), then both segments' ff controllers start
   from the generalized 60 kN mm^2 with adapt: true and track the staircase (1.25 1/m steps: a
   softer model under-bends the stiff base, and a bend below the skin's 0.49 1/m is invisible to
   adaptation as to the estimator): the time each adapted K_b needs to come within 10 % of the
   learned one, and to stay there.
3. Then the tip node drives the learned stack (ff_fb) to three targets: the true tip's distance
   to each target at steady state.
"""

from __future__ import annotations

import math
import sys
import time

from figures import exit_status, report
from geometry_msgs.msg import PointStamped
import numpy as np
from std_msgs.msg import Float64

from skin_interfaces.msg import SegmentModel
from skin_model import defaults
from skin_model.control import ControlModel, reachable_set
from skin_model.stack import Bounds, solve_tip, tip_position
from skin_ros.arrays import nanoseconds_of
from skin_ros.names import RobotNames
from skin_testing.control_stack import ControlStack, write_stack
from skin_testing.graph import bench_graph

ARM = RobotNames('arm')  # the stack's robot
STAIRCASE = {'profile': 'staircase', 'step': 1.25, 'levels': 1, 'dwell': 3.0, 'axes': ['x', 'y'],
             'loop': True}


def solve_times() -> None:
    surfaces = defaults.paper_skin().actuators
    for count, target_ms in ((2, 2.0), (5, 10.0)):
        bounds = []
        for index in range(count):
            r = reachable_set(ControlModel(0.0175, 0.1, 0.118 if index == 0 else 0.069,
                                           surfaces), defaults.MAX_PRESSURE)
            bounds.append(Bounds(-r.x_negative, r.x_positive, -r.y_negative, r.y_positive))
        rng = np.random.default_rng(count)
        times, worst = [], 0.0
        for _ in range(200):
            truth = [(rng.uniform(b.x_low, b.x_high), rng.uniform(b.y_low, b.y_high))
                     for b in bounds]
            target = tip_position(truth, [0.1] * count)
            started = time.perf_counter()
            solution = solve_tip(target, [0.1] * count, bounds, [(0.0, 0.0)] * count)
            times.append(time.perf_counter() - started)
            worst = max(worst, solution.distance)
        report(f'beyond.solve_tip.{count}_segments.median', float(np.median(times)) * 1e3, 'ms',
               target_ms, strict=True, detail='200 random reachable targets from the straight '
               f'stack; worst reach {worst * 1e3:.4f} mm')
        report(f'beyond.solve_tip.{count}_segments.p99', float(np.percentile(times, 99)) * 1e3,
               'ms')


def stack_run() -> None:
    with bench_graph() as graph:
        probe = graph.probe
        config = write_stack(graph.directory, 'arm', [
            {'name': 'seg0', 'material': 'smooth_sil_935'},
            {'name': 'seg1', 'material': 'dragon_skin_10_slow'}])
        stack = ControlStack(graph, config, 'arm', ['seg0', 'seg1'], reference=STAIRCASE,
                             controllers={
                                 'adaptive': {'mode': 'ff', 'stiffness_source': 'fixed',
                                              'adapt': True},
                                 'controller': {'mode': 'ff_fb'}})
        learned = {s: stack.learn(s).bending_stiffness for s in ('seg0', 'seg1')}
        for segment in stack.segments:
            assert stack.enable('adaptive', segment).success
        started = stack.start_reference()
        probe.spin_for(60.0)
        stack.stop_reference()
        for segment in stack.segments:
            assert stack.enable('adaptive', segment, on=False).success
            history = [(nanoseconds_of(m.header.stamp) * 1e-9 - started,
                        m.bending_stiffness) for m in stack.models[segment]
                       if m.stiffness_source == SegmentModel.ADAPTED]
            target = learned[segment]
            inside = [abs(k - target) <= 0.1 * target for _, k in history]
            first = next((t for (t, _), ok in zip(history, inside, strict=True) if ok), None)
            stays = next((history[i][0] for i in range(len(history))
                          if all(inside[i:])), None)
            final = history[-1][1] if history else float('nan')
            adapting = (f'from 60.0 kN mm^2 to the learned {target * 1e3:.1f}; '
                        f'{final * 1e3:.1f} after 60 s ({len(history)} updates)')
            report(f'beyond.adaptive.{segment}.within_10_percent',
                   first if first is not None else math.nan, 's', detail=adapting)
            report(f'beyond.adaptive.{segment}.within_10_percent_for_good',
                   stays if stays is not None else math.nan, 's')
        tip_error(graph, stack, graph.directory / 'arm.yaml')


def tip_error(graph, stack, config) -> None:
    probe = graph.probe
    for process in [p for p in graph.processes if p.name.endswith('_reference')]:
        process.stop()
    graph.start('skin_control', 'tip', name='tip', params={'config': str(config)})
    publisher = probe.node.create_publisher(PointStamped, ARM.tip_target, 10)
    distances = probe.collect(Float64, ARM.tip_distance, 100)

    def go(target):
        msg = PointStamped()
        msg.header.frame_id = ARM.base_frame
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in target)
        mark = len(distances)
        publisher.publish(msg)
        probe.spin_until(lambda: len(distances) > mark + 30 and abs(
            np.mean([d.data for d in distances[-10:]])
            - np.mean([d.data for d in distances[-20:-10]])) < 2e-4, 20.0)

    home = np.array([0.0, 0.0, 0.2])
    go(home)
    for segment in stack.segments:
        assert stack.enable('controller', segment).success
    for curvatures in [((0.9, 0.0), (0.9, 0.0)), ((0.0, -0.8), (0.0, -0.8)),
                       ((-0.6, 0.6), (-0.6, 0.6))]:
        go(home)
        target = tip_position(curvatures, [0.1, 0.1])
        go(target)
        truth = [(stack.records[s].truth[-1].vector.x, stack.records[s].truth[-1].vector.y)
                 for s in stack.segments]
        error = float(np.linalg.norm(tip_position(truth, [0.1, 0.1]) - target))
        report(f'beyond.tip.error[target {np.round(target * 1e3, 1)} mm]', error * 1e3, 'mm',
               detail="the true tip's distance at steady state; estimated "
                      f'{distances[-1].data * 1e3:.2f} mm')


def main() -> int:
    parts = sys.argv[1:] or ['solve', 'stack']
    if 'solve' in parts:
        solve_times()
    if 'stack' in parts:
        stack_run()
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
