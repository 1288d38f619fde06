"""Graph test: nodes on the ROS clock follow /clock, so a recorded stream replays exactly."""

from __future__ import annotations

from geometry_msgs.msg import Vector3Stamped
import pytest
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from skin_model import defaults
from skin_model.estimation import SegmentEstimator

PSI = 6894.757
NS = '/skin/seg0'


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


@pytest.mark.graph
def test_estimator_on_sim_time_replays_the_live_curvature_exactly(graph):
    probe = graph.probe
    # The live run: the sim publishes its plant time on /clock; the estimator follows it.
    events: list[tuple[str, object]] = []  # /clock and sensors/raw, in the order received
    probe.node.create_subscription(Clock, '/clock', lambda m: events.append(('clock', m)), 100)
    probe.node.create_subscription(Float64MultiArray, f'{NS}/sensors/raw',
                                   lambda m: events.append(('raw', m)), 100)
    live_lengths = probe.collect(Float64MultiArray, f'{NS}/sensors/length', 100)
    live = probe.collect(Vector3Stamped, f'{NS}/curvature', 100)
    commands = probe.node.create_publisher(Float64MultiArray, f'{NS}/pressure/command', 10)
    driver = graph.start('skin_driver', 'driver', name='driver',
                         params={'backend': 'sim', 'seed': 4, 'publish_clock': True})
    assert probe.spin_until(lambda: len(events) > 20, 20.0), 'no /clock or sensors/raw'
    estimator = graph.start('skin_estimation', 'estimator', name='estimator_live',
                            params={'use_sim_time': True})
    assert probe.spin_until(lambda: len(live) > 50, 20.0), 'no live curvature'
    # Bend it, so the curvature moves through a step rather than sitting at rest.
    for pressure in (12.0 * PSI, 20.0 * PSI):
        for _ in range(10):
            commands.publish(Float64MultiArray(data=[0.0, 0.0, 0.0, pressure]))
            probe.spin_for(0.1)
    estimator.stop()
    driver.stop()
    probe.spin_for(0.2)
    live, live_lengths = list(live), list(live_lengths)  # the replay publishes on them too
    assert len(live) > 150 and max(abs(c.vector.x) for c in live) > 1.0

    # Where the live estimator began: the raw sample from which the pure pipeline reproduces its
    # first filtered lengths (one sample is not enough: rest readings repeat now and then).
    skin = defaults.paper_skin()
    raws = [i for i, (kind, _) in enumerate(events) if kind == 'raw']
    window = 20

    def lengths_from(position: int) -> list[tuple[float, ...]]:
        pipeline = SegmentEstimator(skin, defaults.CURVATURE_OFFSET)
        return [tuple(pipeline.update(list(events[i][1].data), 0.01 * n).lengths)
                for n, i in enumerate(raws[position:position + window])]

    expected = [tuple(m.data) for m in live_lengths[:window]]
    starts = [raws[k] for k in range(len(raws) - window) if lengths_from(k) == expected]
    assert len(starts) == 1, f'the live estimator began at one of {starts}'
    start = starts[0]
    clock_before = next(i for i in range(start, -1, -1) if events[i][0] == 'clock')

    # The replay: a fresh estimator on use_sim_time gets the same /clock and sensors/raw in the
    # same order, one raw sample at a time (each answered by its sensors/length).
    replayed_lengths = probe.collect(Float64MultiArray, f'{NS}/sensors/length', 100)
    replayed = probe.collect(Vector3Stamped, f'{NS}/curvature', 100)
    clock_pub = probe.node.create_publisher(Clock, '/clock', 10)
    raw_pub = probe.node.create_publisher(Float64MultiArray, f'{NS}/sensors/raw', 10)
    graph.start('skin_estimation', 'estimator', name='estimator_replay',
                params={'use_sim_time': True})

    def estimator_subscribes(topic: str) -> bool:
        # By node name: the probe's own subscriptions to these topics match its publishers too.
        infos = probe.node.get_subscriptions_info_by_topic(topic)
        return any(info.node_name == 'estimator' for info in infos)

    assert probe.spin_until(lambda: estimator_subscribes(f'{NS}/sensors/raw')
                            and estimator_subscribes('/clock'), 20.0)
    # Matched from both sides once the estimator's sensors/length reaches the probe too.
    assert probe.spin_until(lambda: any(
        info.node_name == 'estimator'
        for info in probe.node.get_publishers_info_by_topic(f'{NS}/sensors/length')), 20.0)
    answered = 0
    for kind, msg in events[clock_before:]:
        if kind == 'clock':
            clock_pub.publish(msg)
            continue
        raw_pub.publish(msg)
        answered += 1
        assert probe.spin_until(lambda n=answered: len(replayed_lengths) >= n, 5.0), answered
    probe.spin_for(0.2)

    assert len(replayed) >= len(live) > 0
    pairs = list(zip(live, replayed, strict=False))
    for index, (a, b) in enumerate(pairs):
        assert _stamp(a) == _stamp(b), f'sample {index}: stamps {_stamp(a)} != {_stamp(b)}'
        assert (a.vector.x, a.vector.y) == (b.vector.x, b.vector.y), f'sample {index}'
