"""Segments per machine (issue 27): how many simulated segments keep p99 loop latency <= 10 ms.

For 1, 2, ... segments (a stack of Dragon Skin segments on the sim backend at 100 Hz), every
segment's estimator, learner and ff_fb controller (100 Hz) run either as separate processes or
composed, one container per segment (skin_bringup container); the probe gives each controller its
model and a constant reference and enables it, then times each control period from the
curvature sample's publication to that of the error computed from it (DDS source timestamps,
skin_model.metrics.loop_latency) over a window. A count passes when every segment's p99 is at
most the 10 ms period; the figure is the largest count that passes, tried upwards until one
fails. The session's compose modes are not built yet, so "all in one process" is not measured.
"""

from __future__ import annotations

from pathlib import Path
import sys
import tempfile
import time

from figures import exit_status, report
from geometry_msgs.msg import Vector3Stamped
from std_srvs.srv import SetBool
import yaml

from skin_interfaces.msg import SegmentModel
from skin_model import metrics
from skin_model.config import load_experiment
from skin_ros.arrays import nanoseconds_of
from skin_ros.messages import curvature_message
from skin_ros.names import CONTROLLER_ENABLE, CONTROLLER_ERROR, RobotNames
from skin_ros.qos import LATCHED_QOS
from skin_testing.control_stack import configured_model, write_stack
from skin_testing.graph import bench_graph

ROBOT = 'stack'
RATE = 100.0  # Hz, the driver's and the controllers'
PERIOD = 1e3 / RATE  # ms
WINDOW = 10.0  # s measured, after SETTLE
SETTLE = 3.0
MOST = 6  # segments tried at most
TARGET = 4  # composed per segment (issue 27)


def run(count: int, composed: bool, directory: Path) -> dict[str, metrics.Latency | None]:
    """One graph of ``count`` segments; each segment's loop latency over the window."""
    segments = [f'seg{i}' for i in range(count)]
    directory.mkdir(parents=True, exist_ok=True)
    config = write_stack(directory, ROBOT, [{'name': s, 'material': 'dragon_skin_10_slow'}
                                            for s in segments])
    names = RobotNames(ROBOT)
    with bench_graph() as graph:
        graph.start('skin_driver', 'driver', name='driver',
                    params={'config': str(config), 'backend': 'sim'})
        for segment in segments:
            ns = names.segment(segment).namespace
            nodes = [('skin_estimation', 'estimator', '', {}),
                     ('skin_estimation', 'learner', '', {}),
                     ('skin_control', 'controller', 'ff_fb', {'mode': 'ff_fb', 'rate': RATE})]
            if composed:
                path = directory / f'{segment}.container.yaml'
                path.write_text(yaml.safe_dump({'nodes': [
                    {'package': p, 'executable': e, 'namespace': ns,
                     **({'name': n} if n else {}), 'parameters': {'config': str(config), **x}}
                    for p, e, n, x in nodes]}))
                graph.start('skin_bringup', 'container', str(path), name=f'{segment}_container')
            else:
                for package, executable, node, extra in nodes:
                    args = ('--ros-args', '-r', f'__node:={node}') if node else ()
                    graph.start(package, executable, *args, name=f'{segment}_{executable}',
                                params={'config': str(config), **extra}, namespace=ns)
        probe = graph.probe
        spec = load_experiment(config).segments[0]
        samples: dict[str, dict[int, int]] = {s: {} for s in segments}
        outputs: dict[str, list[tuple[int, int]]] = {s: [] for s in segments}
        keep = [False]
        for segment in segments:
            seg = names.segment(segment)
            model = probe.node.create_publisher(SegmentModel, seg.model, LATCHED_QOS)
            model.publish(configured_model(spec))
            reference = probe.node.create_publisher(Vector3Stamped, seg.curvature_reference, 10)
            probe.node.create_timer(0.1, lambda r=reference, f=seg.frame: r.publish(
                curvature_message(probe.node.get_clock().now().to_msg(), f, (2.0, 0.0))))

            def on_curvature(m, info, s=segment):
                if keep[0]:
                    samples[s][nanoseconds_of(m.header.stamp)] = info['source_timestamp']

            def on_error(m, info, s=segment):
                if keep[0]:
                    outputs[s].append((nanoseconds_of(m.header.stamp), info['source_timestamp']))

            probe.node.create_subscription(Vector3Stamped, seg.curvature, on_curvature, 1000)
            probe.node.create_subscription(Vector3Stamped, seg.controller(CONTROLLER_ERROR,
                                                                          'ff_fb'), on_error, 1000)
        for segment in segments:
            client = probe.node.create_client(SetBool, names.segment(segment).controller(
                CONTROLLER_ENABLE, 'ff_fb'))
            deadline = time.monotonic() + 90.0
            while True:
                if probe.spin_until(client.service_is_ready, 5.0):
                    if probe.call(client, SetBool.Request(data=True)).success:
                        break
                if time.monotonic() > deadline:
                    raise RuntimeError(f'{segment}: the controller never enabled')
                probe.spin_for(0.5)
        probe.spin_for(SETTLE)
        keep[0] = True
        probe.spin_for(WINDOW)
        keep[0] = False
    return {s: metrics.loop_latency(samples[s], outputs[s]) for s in segments}


def largest(composed: bool, directory: Path) -> tuple[int, list[str]]:
    """The largest count whose every p99 is within the period; each count tried, said."""
    passed, said = 0, []
    for count in range(1, MOST + 1):
        latencies = run(count, composed, directory / f'{"c" if composed else "s"}{count}')
        worst = max((lat.p99 if lat else float('inf')) for lat in latencies.values())
        said.append(f'{count}: p99 {worst:.1f} ms')
        if worst > PERIOD:
            break
        passed = count
    return passed, said


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        for composed, name in ((False, 'separate'), (True, 'per_segment')):
            (directory / name).mkdir()
            count, said = largest(composed, directory / name)
            report(f'segments.{name}.at_100Hz', count, 'segments',
                   TARGET if composed else None, 'higher',
                   detail=f'worst p99 per count: {"; ".join(said)}')
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
