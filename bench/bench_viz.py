"""Viz cost: CPU at 10 and 30 Hz without a viewer against an idle rclpy node; .rrd speed.

And the live Foxglove server's cost (issue 25): the viz node's CPU at 10 Hz with foxglove:=true
and Foxglove's own client (npm) subscribed to what the shipped layout shows (the markers, each
segment's curvature, reference, measured pressures and tip pose), beside the same node without
the server, in the same run.

Both runs see the same sim stack (driver and estimators of the two-segment stack, 100 Hz). The
baseline subscribes to the same topics as viz and publishes a MarkerArray of the same size and the
tip poses at the same rate, built once; viz computes them (issue 13: at most 1.5x). The
conversion speed is bag time converted per second of wall time, on a bag of the same stack's
topics written with rosbags.
"""

from pathlib import Path
import re
import sys
import tempfile

from figures import exit_status, report
from visualization_msgs.msg import MarkerArray

from skin_ros.names import RobotNames
from skin_testing import foxglove
from skin_testing.graph import bench_graph, cpu_seconds

HERE = Path(__file__).resolve().parent

SKIN = RobotNames('skin')  # the stack's robot
STACK = HERE.parent / 'skin_bringup' / 'config' / 'stacks' / 'two_segment.yaml'
WARMUP = 3.0
WINDOW = 10.0
BASELINE = HERE / 'viz_baseline.py'


def layout_topics():
    """The topics the shipped layout (skin_viz/foxglove/skin.json) shows, for two segments."""
    topics = [SKIN.markers]
    for s in ('seg0', 'seg1'):
        names = SKIN.segment(s)
        topics += [names.curvature, names.curvature_reference, names.pressure_measured,
                   names.tip_pose]
    return topics


def run(rate, which):
    with bench_graph() as graph:
        graph.start('skin_driver', 'driver', name='driver',
                    params={'config': str(STACK), 'backend': 'sim'})
        for s in ('seg0', 'seg1'):
            graph.start('skin_estimation', 'estimator', name=f'{s}_estimator',
                        params={'config': str(STACK)}, namespace=SKIN.segment(s).namespace)
        if which in ('viz', 'foxglove'):
            extra = {'foxglove': True, 'foxglove_port': 0} if which == 'foxglove' else {}
            process = graph.start('skin_viz', 'viz', name='viz',
                                  params={'config': str(STACK), 'rate': rate, **extra})
        else:
            process = graph.start_python('baseline', str(BASELINE), str(rate))
        arrays = graph.probe.collect(MarkerArray, SKIN.markers, 10)
        if not graph.probe.spin_until(
                lambda: any(len(a.markers) >= 12 for a in arrays), 40.0):
            raise RuntimeError(f'{which}: no full MarkerArray on {SKIN.markers}')
        client = None
        if which == 'foxglove':
            said = []  # the node logs its server's address (on stderr) once it listens
            if not graph.probe.spin_until(lambda: bool(said.extend(
                    re.findall(r'Foxglove at (\S+)', process.stderr())) or said), 20.0):
                raise RuntimeError(f'viz did not say where its Foxglove server is: '
                                   f'{process.stderr()[-400:]}')
            url = said[0]
            # Counts no run reaches: subscribed for the whole window, then stopped.
            client = foxglove.start_client(url, 3 * (WARMUP + WINDOW),
                                           dict.fromkeys(layout_topics(), 10 ** 9))
        graph.probe.spin_for(WARMUP)
        arrays.clear()
        cpu0 = cpu_seconds(process.pid)
        graph.probe.spin_for(WINDOW)
        cpu1 = cpu_seconds(process.pid)
        out = {'cpu': 100.0 * (cpu1 - cpu0) / WINDOW, 'rate': len(arrays) / WINDOW}
        if client is not None:
            code, got, err = foxglove.report(client, stop=True)
            if code != 3:
                raise RuntimeError(f'the Foxglove client ended by itself ({code}): {got} {err}')
            out['client'] = {t: r['received'] for t, r in got['topics'].items()}
        return out


def conversion_speed():
    from skin_testing.session_bag import write_bag
    from skin_viz.rrd import convert

    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'session'
        write_bag(bag)
        result = convert(bag, Path(tmp) / 'session.rrd')
        return result


def main():
    if foxglove.client_missing() is None:
        alone, served = run(10.0, 'viz'), run(10.0, 'foxglove')
        received = sum(served['client'].values())
        report('viz.10Hz.foxglove.cpu', served['cpu'], '% of a core',
               detail=f'{received} messages of {len(served["client"])} topics to the client '
                      'during warm-up and window')
        report('viz.10Hz.foxglove.cpu_extra', served['cpu'] - alone['cpu'], '% of a core',
               detail=f'beside the same viz without the server ({alone["cpu"]:.1f} %)')
    else:
        print(f'viz.10Hz.foxglove: skipped ({foxglove.client_missing()})')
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
