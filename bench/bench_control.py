"""
Control benchmarks (issue 9): the 2019 comparison beside Table II, cost per cycle, latency.

1. Each controller (generalized ff, learned ff, fb, ff_fb, and ff_fb with 2019 Eq 8 as printed)
   tracks the same staircase on Dragon Skin and Smooth-Sil (one preset, one graph, at a time)
   after learning; error/s and settling
   time print beside the paper's Table II, and beside the open-loop plant's own settling measured
   in the same run: the learned feedforward pressures as steps on the same simulated plant and
   estimator, in-process in simulated time (the physical floor; goal for ff_fb: at most 1.25x
   it).
2. The controller's cost per cycle: the law alone, and the node's whole control period.
3. At 100 Hz, the latency from a sensors/raw sample to the command it causes (the controller's
   error message, published right after the command, carries the stamp of the curvature it used:
   the sample's reception by the estimator's middleware), p50 and p99, beside a bare rclpy
   relay chain of the same hops and processes (bench/relay_chain.py) in the same run; target at
   most 1.15x. Driver, estimator and fb controller (no model needed) against source, relay, relay.
   A command arrives when the middleware hands it to the probe's reader (its reception stamp):
   when the probe's own executor got round to the callback is printed beside it, but is not a
   hop of either chain (the probe takes two streams of ours, command and error, to one of the
   relay's). The two chains run in alternating windows (three of each), the order swapped every
   round; the first hop (sample -> curvature) in a window of each of its own.
"""

from __future__ import annotations

import functools
from pathlib import Path
import sys
import time
import timeit

from builtin_interfaces.msg import Time
from figures import exit_status, report
from geometry_msgs.msg import Vector3Stamped
import numpy as np
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from skin_model import defaults, metrics
from skin_model.config import load_experiment
from skin_model.control import feedforward_pressures
from skin_model.estimation import RestMeasurements, SegmentEstimator
from skin_model.profiles import staircase
from skin_ros.arrays import nanoseconds_of
from skin_ros.messages import curvature_message
from skin_ros.names import CONTROLLER_ENABLE, CONTROLLER_ERROR, SegmentNames
from skin_sim.plant import Plant
from skin_testing.control_stack import CONTROLLERS, ControlStack, judge, write_stack
from skin_testing.graph import bench_graph, cpu_seconds

HERE = Path(__file__).resolve().parent


SEG = SegmentNames('skin', 'seg0')  # the packaged default's segment
PRESETS = {'dragon': 'dragon_skin_10_slow', 'smooth': 'smooth_sil_935'}
STAIRCASE = {'profile': 'staircase', 'step': 1.0, 'levels': 1, 'dwell': 4.0, 'axes': ['x', 'y']}
DURATION = 10 * STAIRCASE['dwell']
DRIVER_RATE = 100.0  # Hz, the driver's cycle (its default rate)
#: 2019 Table II settling times, s (mean +/- std over trials).
TABLE_II = {'ff': '0.4 +/- 0.5 (Dragon) 0.4 +/- 0.6 (Smooth)',
            'fb': '1.9 +/- 0.6 (Dragon) 2.1 +/- 1.1 (Smooth)',
            'ff_fb': '1.0 +/- 1.5 (Dragon) 1.0 +/- 1.8 (Smooth)'}
BENCH_CONTROLLERS = {**CONTROLLERS, 'ff_fb_paper': {'mode': 'ff_fb', 'feedback_hold': 0.0}}


def _stamp(msg) -> float:
    return nanoseconds_of(msg.header.stamp) * 1e-9


def _arrival(info) -> tuple[float, float]:
    """When a message reached the probe: (middleware reception, the probe's callback), s."""
    return info['received_timestamp'] * 1e-9, time.time()


def comparison() -> None:
    learned, rows, floors = {}, {}, {}
    # One preset at a time: both at once (two plants, twelve controller processes on two cores)
    # slowed every step by the machine's load (ff_fb 0.26 s against 0.19-0.20 s alone).
    for robot, material in PRESETS.items():
        with bench_graph() as graph:
            config = write_stack(graph.directory, robot, [{'name': 'seg0', 'material': material}])
            stack = ControlStack(graph, config, robot, ['seg0'], reference=STAIRCASE,
                                 controllers=BENCH_CONTROLLERS)
            learned[robot] = stack.learn('seg0').bending_stiffness
            for controller in BENCH_CONTROLLERS:
                assert stack.enable(controller, 'seg0').success
                t0 = stack.start_reference()
                graph.probe.spin_for(DURATION + 0.5)
                stack.stop_reference()
                assert stack.enable(controller, 'seg0', on=False).success
                rows[(robot, controller)] = judge(stack.records['seg0'], t0, t0 + DURATION)
            floors[robot] = open_loop(config, learned[robot])
    print('settling: the time after a step from which the estimated curvature stays within 10 %'
          ' of the step (>= 0.05 1/m) of where it settles; error/s: time average of |error|')
    for robot, stiffness in learned.items():
        floor = floors[robot]
        report(f'control.{robot}.learned_stiffness', stiffness * 1e3, 'kN mm^2')
        report(f'control.{robot}.open_loop.settling', floor.settling_time, 's',
               detail=f'the plant alone, learned ff pressures as steps; error/s '
                      f'{floor.error_per_second:.3f} 1/m')
        for controller in BENCH_CONTROLLERS:
            row = rows[(robot, controller)]
            paper = TABLE_II.get(controller.split('_generalized')[0].replace('_paper', ''), '')
            name = f'control.{robot}.{controller}'
            report(f'{name}.error_per_second', row.error_per_second, '1/m')
            report(f'{name}.settling', row.settling_time, 's',
                   detail=f'+/- {row.settling_time_std:.2f} s, median '
                          f'{row.settling_time_median:.2f} s, '
                          f'{row.settling_time / floor.settling_time:.2f}x the plant; 2019 Table '
                          f'II: {paper or "none"} s')
            report(f'{name}.overshoot', row.overshoot, '')
    worst = max(rows[(robot, 'ff_fb')].settling_time / floors[robot].settling_time
                for robot in PRESETS)
    report('control.ff_fb_settling_vs_plant', worst, 'x', 1.25,
           detail="the worse preset: ff_fb settling over the open-loop plant's")


def open_loop(config: Path, stiffness: float, seed: int = 7) -> metrics.ControlMetrics:
    """
    The physical floor: the learned feedforward pressures as steps, without a controller.

    The graph's plant (its experiment file and the driver's seed) and estimator, run in-process
    in simulated time: each step's pressures are set in the driver cycle the staircase steps in,
    and the estimator sees the samples as the node does. A floor measured through the graph, by
    this process publishing commands at 100 Hz, lagged with this process's load (once 0.88 s,
    once no steps settled at all); the plant and estimator themselves do not.
    """
    experiment = load_experiment(config)
    spec = experiment.segments[0]
    plant = Plant.from_experiment(experiment, seed=seed)
    estimator = SegmentEstimator(spec.skin, spec.curvature_offset)
    profile = staircase(STAIRCASE['step'], STAIRCASE['levels'], STAIRCASE['dwell'],
                        STAIRCASE['axes'])
    cycle = 1.0 / DRIVER_RATE
    now = 0.0

    def run(pressures) -> object:
        nonlocal now
        plant.set_setpoints(0, pressures)
        plant.step(cycle)
        now += cycle
        return estimator.update(plant.sensor_counts(0), now)

    # The estimator node's own start-up rest measurement, which sets the geometry it measures.
    measurements = RestMeasurements(spec.skin)
    while estimator.geometry is None:
        measurements.pressures(list(plant.measured_pressures(0)))
        measurements.sample(estimator, run((0.0,) * 4), now)
    geometry = estimator.geometry
    t, references, measured = [], [], []
    for k in range(round(DURATION * DRIVER_RATE)):
        kx, ky = profile.at(k * cycle)
        estimate = run(feedforward_pressures(kx, ky, stiffness, geometry.radius, geometry.length,
                                             spec.skin.actuators))
        if estimate.curvature is not None:
            t.append(k * cycle)
            references.append((kx, ky))
            measured.append(estimate.curvature)
    return metrics.control_metrics(np.array(t), np.array(references), np.array(measured))


def cost_per_cycle() -> None:
    from skin_control.controller import Controller
    from skin_interfaces.msg import SegmentModel
    from skin_model.control import ControlModel, CurvatureController
    from skin_ros.qos import LATCHED_QOS
    from skin_testing.fixtures import Ros, StandInDriver

    law = CurvatureController('ff_fb', model=ControlModel(0.0175, 0.1, 0.065,
                                                          defaults.paper_skin().actuators))
    number = 5000
    best = min(timeit.repeat(lambda: law.step((1.0, -0.5), (0.9, -0.45), 0.1), number=number,
                             repeat=5)) / number * 1e6
    report('control.law_step', best, 'us',
           detail='ff_fb, skin_model.control.CurvatureController.step')
    ros = Ros()
    try:
        StandInDriver(ros)
        node = ros.make(Controller, {'mode': 'ff_fb'}, namespace=SEG.namespace)
        ros.helper.create_publisher(SegmentModel, SEG.model, LATCHED_QOS).publish(
            SegmentModel(radius=0.0175, length=0.1, rest_lengths=[0.1] * 4,
                         bending_stiffness=0.065))
        reference = ros.helper.create_publisher(Vector3Stamped, SEG.curvature_reference,
                                                10)
        curvature = ros.helper.create_publisher(Vector3Stamped, SEG.curvature, 10)

        def feed() -> bool:
            msg = curvature_message(Time(), SEG.frame, (1.0, 0.0))
            reference.publish(msg)
            curvature.publish(msg)
            return node.law.model is not None and node.reference and node.curvature

        assert ros.spin_until(feed, 5.0)
        task = ros.executor.create_task(node.actuation.claim())
        assert ros.spin_until(task.done, 5.0) and task.result().granted
        node.enabled = True
        number = 2000
        best = min(timeit.repeat(node._tick, number=number, repeat=5)) / number * 1e6
        report('control.node_period', best, 'us', detail='Controller._tick: law, command '
               'through the actuation client, four outputs published')
    finally:
        ros.close()


def _chain_cpu(processes, measure) -> list[float]:
    """CPU each process took while ``measure()`` ran, in cores (s of CPU per s)."""
    def each() -> list[float]:
        return [cpu_seconds(p.pid) or 0.0 for p in processes]

    before, began = each(), time.monotonic()
    measure()
    elapsed = time.monotonic() - began
    return [(after - b) / elapsed for after, b in zip(each(), before, strict=True)]


def _our_chain(seconds: float, first_hop: bool = False) -> dict[str, list]:
    """
    Driver, estimator and fb controller at 100 Hz: latencies (s) and CPU over ``seconds``.

    ``first_hop``: the probe takes the curvature too (sample -> curvature), as a third stream.
    """
    with bench_graph() as graph:
        probe = graph.probe
        chain = [
            graph.start('skin_driver', 'driver', name='driver', params={'backend': 'sim'}),
            graph.start('skin_estimation', 'estimator', name='estimator',
                        namespace=SEG.namespace),
            graph.start('skin_control', 'controller', name='controller',
                        params={'mode': 'fb', 'rate': 100.0}, namespace=SEG.namespace)]
        reference = probe.node.create_publisher(Vector3Stamped,
                                                SEG.curvature_reference, 10)
        # The command has no stamp; the error that follows it in the same period does. Each
        # sample's latency is that of the last command received before its error.
        commands: list[tuple[float, float]] = []
        arrivals: dict[float, tuple[float, float]] = {}

        def on_error(msg):
            if commands:
                arrivals.setdefault(_stamp(msg), commands[-1])

        probe.node.create_subscription(Float64MultiArray, SEG.pressure_command,
                                       lambda _, info: commands.append(_arrival(info)), 100)
        estimated: dict[float, tuple[float, float]] = {}
        if first_hop:
            probe.node.create_subscription(
                Vector3Stamped, SEG.curvature,
                lambda m, info: estimated.setdefault(_stamp(m), _arrival(info)), 100)
        probe.node.create_subscription(Vector3Stamped, SEG.controller(CONTROLLER_ERROR),
                                       on_error, 100)
        client = probe.node.create_client(SetBool, SEG.controller(CONTROLLER_ENABLE))

        def enabled() -> bool:
            reference.publish(curvature_message(Time(), SEG.frame, (0.5, 0.0)))
            if not client.service_is_ready():
                return False
            future = client.call_async(SetBool.Request(data=True))
            probe.spin_until(future.done, 2.0)
            return future.done() and future.result().success

        deadline = time.monotonic() + 60.0
        while not enabled():
            assert time.monotonic() < deadline, 'the controller never enabled'
            probe.spin_for(0.5)
        arrivals.clear()
        cpu = _chain_cpu(chain, lambda: probe.spin_for(seconds))
        return {'latency': [(arrival[0] - stamp, arrival[1] - stamp)
                            for stamp, arrival in arrivals.items()],
                'hop': [estimated[stamp][0] - stamp for stamp in arrivals
                        if stamp in estimated],
                'cpu': cpu}


def _relay_chain(seconds: float, first_hop: bool = False,
                 yielding: bool = False) -> dict[str, list]:
    """The bare rclpy relay chain of the same hops and processes, as ``_our_chain`` measures."""
    with bench_graph() as graph:
        probe = graph.probe
        chain = [graph.start_python(f'relay_{role}', str(HERE / 'relay_chain.py'), role, '100',
                                    'yield' if yielding else 'bare')
                 for role in ('command', 'relay', 'source')]
        arrivals: dict[float, tuple[float, float]] = {}
        probe.node.create_subscription(
            Vector3Stamped, '/relay/command',
            lambda m, info: arrivals.setdefault(_stamp(m), _arrival(info)), 100)
        relayed: dict[float, tuple[float, float]] = {}
        if first_hop:
            probe.node.create_subscription(
                Vector3Stamped, '/relay/curvature',
                lambda m, info: relayed.setdefault(_stamp(m), _arrival(info)), 100)
        assert probe.spin_until(lambda: len(arrivals) > 50, 30.0), 'no relayed commands'
        arrivals.clear()
        cpu = _chain_cpu(chain, lambda: probe.spin_for(seconds))
        return {'latency': [(arrival[0] - stamp, arrival[1] - stamp)
                            for stamp, arrival in arrivals.items()],
                'hop': [relayed[stamp][0] - stamp for stamp in arrivals if stamp in relayed],
                'cpu': cpu}


def latency(seconds: float = 10.0, rounds: int = 3) -> None:
    """
    Our chain against the relay chain, alternately (ABBAAB...), ``rounds`` windows each.

    One window of each (the relay chain's own p50 moved 0.59-1.28 ms between runs on this
    machine) put the machine's drift between them on one side; alternating windows, the order
    swapped every round, spread it over both. The figure is of the pooled samples; each round's
    ratio prints too.

    The probe takes only what the figure needs in those windows. Taking the middle hop's stream
    as well (for the first-hop figure) made it a fourth busy process on two cores at the moment
    the last node of the chain wakes: both chains slowed (relay p50 0.93 -> 1.19 ms), ours more
    (1.25 -> 1.71 ms), for its estimator is still at work then. The first hop is measured in a
    window of its own after the rounds.

    Our estimator and controller give up the CPU right after their latency-critical publishes
    (skin_ros.timing.yield_to_readers); the bare relay chain, the target's baseline, does not.
    A relay chain that yields as well runs in the same rounds, and its ratio prints beside: what
    the yield alone is worth, and how far our nodes' own work is from a relay's.
    """
    def percentiles(values):
        values = np.array(values) * 1e3
        return float(np.percentile(values, 50)), float(np.percentile(values, 99))

    def ratio(a, b) -> float:
        ours_p, base_p = percentiles(a), percentiles(b)
        return max(ours_p[0] / base_p[0], ours_p[1] / base_p[1])

    runs: dict[str, list[dict[str, list]]] = {'ours': [], 'relay': [], 'yielding': []}
    measure = {'ours': _our_chain, 'relay': _relay_chain,
               'yielding': functools.partial(_relay_chain, yielding=True)}
    for index in range(rounds):
        order = ('ours', 'relay', 'yielding') if index % 2 == 0 else ('yielding', 'relay', 'ours')
        for name in order:
            runs[name].append(measure[name](seconds))
        mine, theirs = runs['ours'][-1]['latency'], runs['relay'][-1]['latency']
        report(f'control.latency_100Hz.round_{index + 1}.ratio',
               ratio([r for r, _ in mine], [r for r, _ in theirs]), 'x',
               detail=f'{" then ".join(order)}: p50 {percentiles([r for r, _ in mine])[0]:.2f} '
                      f'vs {percentiles([r for r, _ in theirs])[0]:.2f} ms (yielding relay '
                      f"{percentiles([r for r, _ in runs['yielding'][-1]['latency']])[0]:.2f})")

    def pooled(name: str, key: str) -> list:
        return [value for run in runs[name] for value in run[key]]

    ours, baseline = pooled('ours', 'latency'), pooled('relay', 'latency')
    ours_cpu = np.mean([run['cpu'] for run in runs['ours']], axis=0)
    base_cpu = np.mean([run['cpu'] for run in runs['relay']], axis=0)
    ours_p = percentiles([received for received, _ in ours])
    base_p = percentiles([received for received, _ in baseline])
    ours_cb = percentiles([handled for _, handled in ours])
    base_cb = percentiles([handled for _, handled in baseline])
    hops = {name: measure[name](seconds / 2.0, first_hop=True)['hop']
            for name in ('ours', 'relay')}
    report('control.latency_100Hz.first_hop.p50', percentiles(hops['ours'])[0], 'ms',
           detail=f"estimator, to the probe; relay {percentiles(hops['relay'])[0]:.2f} ms, a "
                  'window of each with the probe taking it')
    report('control.latency_100Hz.to_callback.p50', ours_cb[0], 'ms',
           detail="to the probe's callback, not a hop of the chain; relay "
                  f'{base_cb[0]:.2f} ms')
    report('control.latency_100Hz.to_callback.p99', ours_cb[1], 'ms',
           detail=f'relay {base_cb[1]:.2f} ms')
    report('control.latency_100Hz.cpu', sum(ours_cpu) * 100, '% of a core',
           detail=f'driver with the plant, estimator, controller: '
                  f'{", ".join(f"{c * 100:.0f}" for c in ours_cpu)} %; relay chain '
                  f'{sum(base_cpu) * 100:.0f} % (command, relay, source: '
                  f'{", ".join(f"{c * 100:.0f}" for c in base_cpu)} %)')
    yielding = [received for received, _ in pooled('yielding', 'latency')]
    yielding_p = percentiles(yielding)
    report('control.latency_100Hz.vs_yielding_relay',
           ratio([received for received, _ in ours], yielding), 'x',
           detail='beside a relay chain that yields after each publish as ours do (not the '
                  f'baseline of the target): p50 {yielding_p[0]:.2f} ms p99 '
                  f'{yielding_p[1]:.2f} ms')
    report('control.latency_100Hz.p50', ours_p[0], 'ms',
           detail=f'sample -> command over {len(ours)} samples; relay chain {base_p[0]:.2f} ms '
                  f'over {len(baseline)}')
    report('control.latency_100Hz.p99', ours_p[1], 'ms', detail=f'relay chain {base_p[1]:.2f} ms')
    report('control.latency_100Hz.ratio',
           ratio([received for received, _ in ours], [received for received, _ in baseline]),
           'x', 1.15, detail="the worse of p50 and p99 over the relay chain's, "
                             f'{rounds} alternating windows of {seconds:g} s each')


def main() -> int:
    parts = sys.argv[1:] or ['cost', 'latency', 'comparison']
    if 'cost' in parts:
        cost_per_cycle()
    if 'latency' in parts:
        latency()
    if 'comparison' in parts:
        comparison()
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
