"""Segments per machine (issue 27): how many simulated segments keep p99 loop latency <= 10 ms.

For 1, 2, ... segments (a stack of Dragon Skin segments on the sim backend at 100 Hz), every
segment's estimator, learner and ff_fb controller (100 Hz) run in each of the session's compose
modes: separate processes, one container per segment (per_segment), or every node, the driver's
too, in one container (all), as skin_bringup's session plans them; the probe gives each
controller its model and a constant reference and enables it, then times each control period
from the curvature sample's publication to that of the error computed from it (DDS source
timestamps, skin_model.metrics.loop_latency) over a window. A count passes when every segment's
p99 is at most the 10 ms period; the figure is the largest count that passes, tried upwards
until one fails. Every mode runs twice: on the default scheduler, and with every process at
SCHED_FIFO priority 10 as ``session.realtime`` runs the control path (``*.realtime.*``).
"""

from __future__ import annotations

from pathlib import Path
import sys
import tempfile
import time

from figures import exit_status, report
from geometry_msgs.msg import Vector3Stamped
from std_srvs.srv import SetBool

from skin_bringup.container_file import Entry, write
from skin_interfaces.msg import SegmentModel
from skin_model import metrics
from skin_model.config import load_experiment
from skin_ros.arrays import nanoseconds_of
from skin_ros.messages import curvature_message
from skin_ros.names import CONTROLLER_ENABLE, CONTROLLER_ERROR, RobotNames
from skin_ros.qos import LATCHED_QOS
from skin_testing.control_stack import configured_model, write_stack
from skin_testing.graph import bench_graph, cpu_seconds, Graph

ROBOT = 'stack'
RATE = 100.0  # Hz, the driver's and the controllers'
PERIOD = 1e3 / RATE  # ms
WINDOW = 10.0  # s measured, after SETTLE
SETTLE = 3.0
MOST = 6  # segments tried at most
MODES = ('separate', 'per_segment', 'all')  # the session's compose modes
#: issue 27: at least 4 composed per segment; separate processes no worse than before (2).
TARGETS = {'per_segment': 4, 'separate': 2}
#: (mode, realtime, count) -> each process's CPU over the window, % of a core.
CPU: dict[tuple[str, int, int], dict[str, float]] = {}
#: The SCHED_FIFO priority of the realtime runs (session.realtime).
REALTIME = 10


def start(graph: Graph, mode: str, segments: list[str], config: Path, directory: Path,
          realtime: int) -> None:
    """
    Start the driver and every segment's nodes, grouped into processes as ``mode`` says.

    ``realtime``: the SCHED_FIFO priority of every process (all of them are the control path
    here, as ``session.realtime`` makes them), 0 for the default scheduler.
    """
    names = RobotNames(ROBOT)
    parameters = {'config': str(config)}
    driver = Entry('skin_driver', 'driver', parameters={**parameters, 'backend': 'sim'})
    groups: dict[str, list[Entry]] = {'driver': [driver]} if mode != 'all' else {}
    for segment in segments:
        ns = names.segment(segment).namespace
        entries = [Entry('skin_estimation', 'estimator', namespace=ns, parameters=parameters),
                   Entry('skin_estimation', 'learner', namespace=ns, parameters=parameters),
                   Entry('skin_control', 'controller', 'ff_fb', ns,
                         {**parameters, 'mode': 'ff_fb', 'rate': RATE})]
        if mode == 'separate':
            groups.update({f'{segment}_{e.executable}': [e] for e in entries})
        else:
            groups.setdefault('all' if mode == 'all' else segment, []).extend(entries)
    if mode == 'all':
        groups['all'].insert(0, driver)  # the session's 'all' starts with the driver
    for label, entries in groups.items():
        if mode == 'separate' or label == 'driver':
            (entry,) = entries
            args = ('--ros-args', '-r', f'__node:={entry.name}') if entry.name else ()
            graph.start(entry.package, entry.executable, *args, name=label,
                        params=dict(entry.parameters), namespace=entry.namespace,
                        realtime=realtime)
        else:
            path = write(directory / f'{label}.container.yaml', entries)
            graph.start('skin_bringup', 'container', str(path), name=f'{label}_container',
                        realtime=realtime)


def run(count: int, mode: str, directory: Path,
        realtime: int) -> dict[str, metrics.Latency | None]:
    """One graph of ``count`` segments; each segment's loop latency over the window."""
    segments = [f'seg{i}' for i in range(count)]
    directory.mkdir(parents=True, exist_ok=True)
    config = write_stack(directory, ROBOT, [{'name': s, 'material': 'dragon_skin_10_slow'}
                                            for s in segments])
    names = RobotNames(ROBOT)
    with bench_graph() as graph:
        start(graph, mode, segments, config, directory, realtime)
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
            client = probe.client(SetBool, names.segment(segment).controller(
                CONTROLLER_ENABLE, 'ff_fb'))
            deadline = time.monotonic() + 90.0
            while True:
                if probe.spin_until(client.service_is_ready, 5.0):
                    if probe.call(client, SetBool.Request(data=True), idempotent=True).success:
                        break
                if time.monotonic() > deadline:
                    raise RuntimeError(f'{segment}: the controller never enabled')
                probe.spin_for(0.5)
        probe.spin_for(SETTLE)
        before = {p.name: cpu_seconds(p.pid) for p in graph.processes}
        keep[0] = True
        began = time.monotonic()
        probe.spin_for(WINDOW)
        keep[0] = False
        window = time.monotonic() - began
        used = {p.name: 100.0 * ((cpu_seconds(p.pid) or 0.0) - (before[p.name] or 0.0)) / window
                for p in graph.processes}
    CPU[(mode, realtime, count)] = used
    return {s: metrics.loop_latency(samples[s], outputs[s]) for s in segments}


def largest(mode: str, directory: Path, realtime: int) -> tuple[int, list[str]]:
    """The largest count whose every p99 is within the period; each count tried, said."""
    passed, said = 0, []
    for count in range(1, MOST + 1):
        latencies = run(count, mode, directory / f'{mode}{realtime}_{count}', realtime)
        worst = max((lat.p99 if lat else float('inf')) for lat in latencies.values())
        said.append(f'{count}: p99 {worst:.1f} ms')
        if worst > PERIOD:
            break
        passed = count
    return passed, said


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        for realtime in (0, REALTIME):
            for mode in MODES:
                count, said = largest(mode, directory, realtime)
                name = f'segments.{mode}{".realtime" if realtime else ""}.at_100Hz'
                report(name, count, 'segments', TARGETS.get(mode), 'higher',
                       detail=f'worst p99 per count: {"; ".join(said)}')
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
