"""
Estimation costs (issue 5, Performance): learning sequence wall time, estimator cost per sample.

1. The full default learn_stiffness sequence (12 steps, 2019 §V-B) on the sim backend in real time
   (time_scale 1), driver, estimator and learner as processes on a private loopback domain;
   target under 12 s, set by the plant's settling, not by fixed waits: each step ends when the
   measured pressures are steady and the bend has converged to within 3 % of the final value
   its creep extrapolates to (skin_model.learning.SettleCriteria). The learned K_b is compared
   with the sim's truth.
2. The estimator's cost per raw sample: the pure pipeline (skin_model.estimation) and the node's
   whole sensors/raw callback (message to array, pipeline, two messages built and published),
   called in this process.
"""

import statistics
import sys
import time
import timeit

from figures import exit_status, report

from skin_ros.names import DIAGNOSTICS, SegmentNames, status_name
from skin_testing.graph import bench_graph, next_domain_id
from skin_testing.workspace import PROFILE

SEG = SegmentNames('skin', 'seg0')  # the packaged default's segment
TARGET_S = 12.0
PSI = 6894.757


def learning_time() -> tuple[float, str]:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.action import ActionClient

    from skin_interfaces.action import LearnStiffness
    from skin_interfaces.msg import SegmentGeometry
    from skin_ros.diagnostics import READY_KEY, status_values
    from skin_testing.estimation_stack import latched_qos

    with bench_graph() as graph:
        params = {'backend': 'sim', 'time_scale': 1.0, 'seed': 5}
        graph.start('skin_driver', 'driver', params=params, name='driver')
        graph.start('skin_estimation', 'estimator', name='estimator')
        graph.start('skin_estimation', 'learner', name='learner')
        probe = graph.probe
        geometry = probe.collect(SegmentGeometry, SEG.geometry, latched_qos())
        if not probe.spin_until(lambda: bool(geometry), 40.0):
            raise RuntimeError('no geometry from the estimator')
        client = ActionClient(probe.node, LearnStiffness, SEG.learn_stiffness)
        if not probe.spin_until(client.server_is_ready, 15.0):
            raise RuntimeError('no learn_stiffness server')
        # Ask once the learner says a goal would run (geometry, fresh pressures, curvature).
        diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS)

        def ready() -> bool:
            return any(s.name == status_name('learner', SEG.label)
                       and status_values(s).get(READY_KEY) == 'true'
                       for a in diagnostics[-3:] for s in a.status)

        if not probe.spin_until(ready, 20.0):
            raise RuntimeError('the learner never became ready')
        steps = []
        goal = client.send_goal_async(
            LearnStiffness.Goal(),
            feedback_callback=lambda f: steps.append((time.monotonic(), f.feedback)))
        if not probe.spin_until(goal.done, 10.0) or not goal.result().accepted:
            raise RuntimeError('goal not accepted')
        started = time.monotonic()
        result = goal.result().get_result_async()
        if not probe.spin_until(result.done, 90.0):
            raise RuntimeError('no result within 90 s')
        elapsed = time.monotonic() - started
        outcome = result.result().result
        previous = started
        lines = []
        for stamp, step in steps:
            lines.append(f'    step {step.step:2d}: actuator {step.actuator} at '
                         f'{step.pressure / PSI:4.1f} psi, {stamp - previous:.2f} s, kappa '
                         f'{step.curvature:.2f} 1/m, '
                         + (f'K_b {step.sample * 1e3:.1f} kN mm^2' if step.accepted
                            else f'excluded ({step.note})'))
            previous = stamp
        truth = _true_stiffness()
        lines.append(f"    {outcome.message}; the sim's truth {truth * 1e3:.1f} kN mm^2 "
                     f'({outcome.bending_stiffness / truth - 1.0:+.1%})')
        return elapsed, '\n'.join(lines)


def _true_stiffness() -> float:
    """K_b (N m^2) of the simulated segment the packaged default experiment runs on."""
    from skin_model.config import ExperimentConfig
    from skin_sim.sim_section import sim_config

    return sim_config(ExperimentConfig()).segments[0].bending_stiffness


def pipeline_us() -> tuple[float, float]:
    """Best and median us per SegmentEstimator.update on a bent segment's six counts."""
    from skin_model import defaults, kinematics
    from skin_model.estimation import SegmentEstimator
    from skin_model.geometry import horizontal_length, RestGeometry

    segment = defaults.default_segment()
    skin = segment.skin
    estimator = SegmentEstimator(skin, segment.curvature_offset)
    estimator.geometry = RestGeometry(segment.radius, segment.length, (segment.length,) * 4)
    lh = horizontal_length(segment.radius, skin.tab_length, skin.stretch)
    vertical = kinematics.line_lengths(0.0, -2.5, segment.length, segment.radius)
    counts = [c.counts(x) for c, x in zip(skin.sensors, (*vertical, lh, lh), strict=True)]
    clock = [0.0]

    def run() -> None:
        clock[0] += 0.01
        estimator.update(counts, clock[0])

    timer = timeit.Timer(run)
    number = 20000
    times = [t / number * 1e6 for t in timer.repeat(repeat=7, number=number)]
    assert estimator.update(counts, clock[0] + 0.01).curvature is not None
    return min(times), statistics.median(times)


def callback_us() -> tuple[float, float]:
    """Best and median us per Estimator._on_raw: the node's whole per-sample work, no DDS wait."""
    import os

    import rclpy
    from rclpy.context import Context
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from skin_estimation.estimator import Estimator
    from skin_model import defaults, kinematics
    from skin_model.geometry import horizontal_length, RestGeometry

    os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
    rclpy.logging.set_logger_level('estimator', rclpy.logging.LoggingSeverity.WARN)
    context = Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    node = Estimator(context=context)
    try:
        segment = defaults.default_segment()
        skin = segment.skin
        geometry = RestGeometry(segment.radius, segment.length, (segment.length,) * 4)
        node.pipeline.geometry = geometry
        lh = horizontal_length(segment.radius, skin.tab_length, skin.stretch)
        vertical = kinematics.line_lengths(0.0, -2.5, segment.length, segment.radius)
        msg = Float64MultiArray()
        msg.layout.dim.append(MultiArrayDimension(label='sensor', size=6, stride=6))
        msg.data = [c.counts(x) for c, x in zip(skin.sensors, (*vertical, lh, lh), strict=True)]
        info = {'source_timestamp': 0, 'received_timestamp': 0}
        timer = timeit.Timer(lambda: node._on_raw(msg, info))
        number = 5000
        times = [t / number * 1e6 for t in timer.repeat(repeat=5, number=number)]
        return min(times), statistics.median(times)
    finally:
        node.destroy_node()
        context.try_shutdown()


def main() -> int:
    best, median = pipeline_us()
    report('estimation.pipeline', best, 'us per sample',
           detail=f'skin_model.estimation.SegmentEstimator.update; median of 7 runs {median:.1f}')
    best, median = callback_us()
    report('estimation.sensors_raw_callback', best, 'us per sample',
           detail='array in, pipeline, sensors/length and curvature published; median '
                  f'{median:.1f}')
    elapsed, steps = learning_time()
    report('estimation.learn_stiffness', elapsed, 's', TARGET_S, strict=True,
           detail='the default sequence, 12 steps, sim backend, real time')
    print(steps)
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
