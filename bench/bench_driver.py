"""Driver cost: CPU share and publish-period jitter at 100 and 500 Hz with two segments (issue 4).

The baseline is an idle rclpy node publishing the same messages at the same rate, measured in the
same run; the driver may cost at most 1.5x its CPU. Jitter is measured where users see it: the
arrival period of seg0/sensors/raw at a subscriber in this process.
"""

from pathlib import Path
import sys
import time

import numpy as np
from std_msgs.msg import Float64MultiArray

from skin_testing.graph import bench_graph, cpu_seconds

HERE = Path(__file__).resolve().parent

STACK = HERE.parent / 'skin_bringup' / 'config' / 'stacks' / 'two_segment.yaml'
WARMUP = 3.0
WINDOW = 10.0


def measure(graph, process, rate):
    arrivals = []
    graph.probe.node.create_subscription(
        Float64MultiArray, '/skin/seg0/sensors/raw', lambda _: arrivals.append(time.monotonic()),
        10)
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
    worst = 0.0
    for rate in (100.0, 500.0):
        driver = run(rate, 'driver')
        baseline = run(rate, 'baseline')
        ratio = driver['cpu'] / baseline['cpu']
        worst = max(worst, ratio)
        for name, figures in (('driver', driver), ('baseline', baseline)):
            print(f'driver.{rate:.0f}Hz.{name:8s} cpu {figures["cpu"]:5.1f} %  '
                  f'delivered {figures["rate"]:6.1f} Hz  '
                  f'period jitter p50 {figures["p50"]:.3f} ms  p99 {figures["p99"]:.3f} ms')
        verdict = 'ok' if ratio <= 1.5 else 'MISSED'
        print(f'driver.{rate:.0f}Hz.cpu_ratio {ratio:.2f}x baseline  (target <= 1.5x) {verdict}')
    return 0 if worst <= 1.5 else 1


if __name__ == '__main__':
    sys.exit(main())
