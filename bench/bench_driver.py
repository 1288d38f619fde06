"""Driver cost: CPU share and publish-period jitter at 100 and 500 Hz with two segments (issue 4).

The baseline is an idle rclpy node publishing the same messages at the same rate, measured in the
same run; the driver may cost at most 1.5x its CPU. Jitter is measured where users see it: the
arrival period of seg0/sensors/raw at a subscriber in this process.
"""

from pathlib import Path
import sys
import time

from figures import exit_status, report
import numpy as np
from std_msgs.msg import Float64MultiArray

from skin_ros.names import SegmentNames
from skin_testing.graph import bench_graph, cpu_seconds

HERE = Path(__file__).resolve().parent


STACK = HERE.parent / 'skin_bringup' / 'config' / 'stacks' / 'two_segment.yaml'
WARMUP = 3.0
WINDOW = 10.0


def measure(graph, process, rate):
    arrivals = []
    graph.probe.node.create_subscription(
        Float64MultiArray, SegmentNames('skin', 'seg0').sensors_raw,
        lambda _: arrivals.append(time.monotonic()), 10)
    if not graph.probe.spin_until(lambda: len(arrivals) > 10, 20.0):
        raise RuntimeError(f'{process.name}: no sensors/raw')
    graph.probe.spin_for(WARMUP)
    arrivals.clear()
    cpu0, t0 = cpu_seconds(process.pid), time.monotonic()
    graph.probe.spin_for(WINDOW)
    cpu1, t1 = cpu_seconds(process.pid), time.monotonic()
    periods = np.diff(np.array(arrivals))
    jitter = np.abs(periods - 1.0 / rate) * 1e3
    return {
        'cpu': 100.0 * (cpu1 - cpu0) / (t1 - t0),
        'rate': len(arrivals) / (t1 - t0),
        'p50': float(np.percentile(jitter, 50)),
        'p99': float(np.percentile(jitter, 99)),
    }


def run(rate, which):
    with bench_graph() as graph:
        if which == 'driver':
            process = graph.start('skin_driver', 'driver', name='driver', params={
                'backend': 'sim', 'config': str(STACK), 'rate': rate})
        else:
            process = graph.start_python('baseline', str(HERE / 'baseline_publisher.py'),
                                         str(rate), '2')
        return measure(graph, process, rate)


def main():
    for rate in (100.0, 500.0):
        driver = run(rate, 'driver')
        baseline = run(rate, 'baseline')
        for name, measured in (('driver', driver), ('baseline', baseline)):
            label = f'driver.{rate:.0f}Hz.{name}'
            report(f'{label}.cpu', measured['cpu'], '% of a core',
                   detail=f'delivered {measured["rate"]:.1f} Hz')
            report(f'{label}.period_jitter.p50', measured['p50'], 'ms')
            report(f'{label}.period_jitter.p99', measured['p99'], 'ms')
        report(f'driver.{rate:.0f}Hz.cpu_ratio', driver['cpu'] / baseline['cpu'], 'x', 1.5,
               detail='over the baseline publisher')
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
