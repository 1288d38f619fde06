"""Viz cost: CPU at 10 and 30 Hz without a viewer against an idle rclpy node; .rrd speed.

Both runs see the same sim stack (driver and estimators of the two-segment stack, 100 Hz). The
baseline subscribes to the same topics as viz and publishes a MarkerArray of the same size and the
tip poses at the same rate, built once; viz computes them (issue 13: at most 1.5x). The
conversion speed is bag time converted per second of wall time, on a bag of the same stack's
topics written with rosbags.
"""

from pathlib import Path
import sys
import tempfile

from figures import exit_status, report
from visualization_msgs.msg import MarkerArray

from skin_ros.names import RobotNames
from skin_testing.graph import bench_graph, cpu_seconds

HERE = Path(__file__).resolve().parent

SKIN = RobotNames('skin')  # the stack's robot
STACK = HERE.parent / 'skin_bringup' / 'config' / 'stacks' / 'two_segment.yaml'
WARMUP = 3.0
WINDOW = 10.0
BASELINE = HERE / 'viz_baseline.py'


def run(rate, which):
    with bench_graph() as graph:
        graph.start('skin_driver', 'driver', name='driver',
                    params={'config': str(STACK), 'backend': 'sim'})
        for s in ('seg0', 'seg1'):
            graph.start('skin_estimation', 'estimator', name=f'{s}_estimator',
                        params={'config': str(STACK)}, namespace=SKIN.segment(s).namespace)
        if which == 'viz':
            process = graph.start('skin_viz', 'viz', name='viz',
                                  params={'config': str(STACK), 'rate': rate})
        else:
            process = graph.start_python('baseline', str(BASELINE), str(rate))
        arrays = graph.probe.collect(MarkerArray, SKIN.markers, 10)
        if not graph.probe.spin_until(
                lambda: any(len(a.markers) >= 12 for a in arrays), 40.0):
            raise RuntimeError(f'{which}: no full MarkerArray on {SKIN.markers}')
        graph.probe.spin_for(WARMUP)
        arrays.clear()
        cpu0 = cpu_seconds(process.pid)
        graph.probe.spin_for(WINDOW)
        cpu1 = cpu_seconds(process.pid)
        return {'cpu': 100.0 * (cpu1 - cpu0) / WINDOW, 'rate': len(arrays) / WINDOW}


def conversion_speed():
    from skin_testing.session_bag import write_bag
    from skin_viz.rrd import convert

    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'session'
        write_bag(bag)
        result = convert(bag, Path(tmp) / 'session.rrd')
        return result


def main():
    for rate in (10.0, 30.0):
        viz = run(rate, 'viz')
        baseline = run(rate, 'baseline')
        for name, measured in (('viz', viz), ('baseline', baseline)):
            report(f'viz.{rate:.0f}Hz.{name}.cpu', measured['cpu'], '% of a core',
                   detail=f'markers delivered {measured["rate"]:.1f} Hz')
        report(f'viz.{rate:.0f}Hz.cpu_ratio', viz['cpu'] / baseline['cpu'], 'x', 1.5,
               detail='over the baseline node')
    result = conversion_speed()
    report('viz.rrd.speed', result.speed, 'x real time',
           detail=f'{result.messages} messages, {result.end - result.start:.1f} s of bag in '
                  f'{result.seconds:.2f} s')
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
