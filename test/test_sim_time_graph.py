"""Graph test: nodes on the ROS clock follow /clock, so a recorded stream replays exactly."""

from __future__ import annotations

from geometry_msgs.msg import Vector3Stamped
import pytest
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from skin_interfaces.msg import SegmentGeometry
from skin_model import defaults
from skin_model.estimation import (
    DEFAULT_GEOMETRY_DURATION,
    DEFAULT_MIN_GEOMETRY_SAMPLES,
    DEFAULT_REST_PRESSURE,
    RestMeasurements,
    SegmentEstimator,
)
from skin_ros.arrays import nanoseconds_of
from skin_ros.names import CLOCK, RobotNames
from skin_ros.qos import LATCHED_QOS

PSI = 6894.757
ROBOT = RobotNames('skin')
SEG = ROBOT.segment('seg0')


def _stamp(msg) -> int:
    return nanoseconds_of(msg.header.stamp)


def startup_geometry(events, start: int):
    """
    The geometry an estimator that began at raw sample ``events[start]`` measures at start-up.

    The estimator's own start-up measurement (skin_model.estimation.RestMeasurements) on the pure
    pipeline, each sample timed by the /clock before it.
    """
    skin = defaults.paper_skin()
    pipeline = SegmentEstimator(skin)
    measurements = RestMeasurements(skin, DEFAULT_GEOMETRY_DURATION,
                                    min_samples=DEFAULT_MIN_GEOMETRY_SAMPLES,
                                    rest_pressure=DEFAULT_REST_PRESSURE)
    now = None
    for kind, msg in events[:start]:
        if kind == 'clock':
            now = _seconds(msg)
    for kind, msg in events[start:]:
        if kind == 'clock':
            now = _seconds(msg)
            continue
        if now is None:
            continue
        if kind == 'pressure':
            measurements.pressures(list(msg.data))
            continue
        estimate = pipeline.update(list(msg.data), now)
        outcome = measurements.sample(pipeline, estimate, now)
        if outcome is not None and outcome.geometry is not None:
            geometry = outcome.geometry
            return geometry.radius, geometry.length, tuple(geometry.rest_lengths)
    return None


def _seconds(clock) -> float:
    return float(Time.from_msg(clock.clock).nanoseconds) * 1e-9


@pytest.mark.graph
def test_estimator_on_sim_time_replays_the_live_curvature_exactly(graph):
    probe = graph.probe
    # The live run: the sim publishes its plant time on /clock; the estimator follows it.
    # The estimator's inputs, /clock, sensors/raw and pressure/measured, each with the driver's
    # stamp of it (the DDS source timestamp): put in the order the driver published them below,
    # not the order the probe took them in (an executor takes one message per ready subscription
    # in turn, so a probe behind interleaves the topics its own way).
    inputs = [probe.collect_stamped(msg_type, topic, 100, lambda m, k=kind: (k, m))
              for kind, msg_type, topic in (
                  ('clock', Clock, CLOCK),
                  ('raw', Float64MultiArray, SEG.sensors_raw),
                  ('pressure', Float64MultiArray, SEG.pressure_measured))]
    live_lengths = probe.collect(Float64MultiArray, SEG.sensors_length, 100)
    live = probe.collect(Vector3Stamped, SEG.curvature, 100)
    live_geometry = probe.collect(SegmentGeometry, SEG.geometry, LATCHED_QOS)
    commands = probe.node.create_publisher(Float64MultiArray, SEG.pressure_command, 10)
    # 20 Hz: at 100 Hz on a loaded 2-core machine a /clock datagram is now and then lost and
    # resent after the sample it precedes (reliable QoS repairs the loss, not the order across
    # topics), and the live estimator then times that one sample with the previous /clock.
    driver = graph.start('skin_driver', 'driver', name='driver',
                         params={'backend': 'sim', 'seed': 4, 'publish_clock': True,
                                 'rate': 20.0})
    assert probe.spin_until(lambda: len(inputs[0]) + len(inputs[1]) > 20, 20.0), \
        'no /clock or sensors/raw'
    estimator = graph.start('skin_estimation', 'estimator', name='estimator_live',
                            params={'use_sim_time': True})
    assert probe.spin_until(lambda: len(live) > 20, 20.0), 'no live curvature'
    # Bend it, so the curvature moves through a step rather than sitting at rest.
    for pressure in (12.0 * PSI, 20.0 * PSI):
        for _ in range(10):
            commands.publish(Float64MultiArray(data=[0.0, 0.0, 0.0, pressure]))
            probe.spin_for(0.1)
    estimator.stop()
    driver.stop()
    probe.spin_for(0.2)
    live, live_lengths = list(live), list(live_lengths)  # the replay publishes on them too
    events = [event for _, event in sorted((e for stream in inputs for e in stream),
                                           key=lambda e: e[0])]
    assert len(live) > 50 and max(abs(c.vector.x) for c in live) > 1.0

    # Where the live estimator began. The probe may have missed its first outputs while they
    # discovered each other, and filtered rest readings soon repeat exactly, so the lengths alone
    # do not tell; the start-up geometry does: it averages the one second after the first sample.
    assert live_geometry, 'the live estimator published no geometry'
    target = live_geometry[0]
    raws = [i for i, (kind, _) in enumerate(events) if kind == 'raw']
    starts = [i for i in raws if startup_geometry(events, i) == (
        target.radius, target.length, tuple(target.rest_lengths))]
    assert len(starts) == 1, f'the live estimator began at one of {starts}'
    start = starts[0]
    clock_before = next(i for i in range(start, -1, -1) if events[i][0] == 'clock')

    # The replay: a fresh estimator on use_sim_time gets the same /clock and sensors/raw in the
    # same order, one raw sample at a time (each answered by its sensors/length).
    replayed_lengths = probe.collect(Float64MultiArray, SEG.sensors_length, 100)
    replayed = probe.collect(Vector3Stamped, SEG.curvature, 100)
    clock_pub = probe.node.create_publisher(Clock, CLOCK, 10)
    raw_pub = probe.node.create_publisher(Float64MultiArray, SEG.sensors_raw, 10)
    pressure_pub = probe.node.create_publisher(Float64MultiArray, SEG.pressure_measured, 10)
    graph.start('skin_estimation', 'estimator', name='estimator_replay',
                params={'use_sim_time': True})

    def estimator_subscribes(topic: str) -> bool:
        # By node name: the probe's own subscriptions to these topics match its publishers too.
        infos = probe.node.get_subscriptions_info_by_topic(topic)
        return any(info.node_name == 'estimator' for info in infos)

    assert probe.spin_until(lambda: estimator_subscribes(SEG.sensors_raw)
                            and estimator_subscribes(SEG.pressure_measured)
                            and estimator_subscribes(CLOCK), 20.0)
    # Matched from both sides once the estimator's sensors/length reaches the probe too.
    assert probe.spin_until(lambda: any(
        info.node_name == 'estimator'
        for info in probe.node.get_publishers_info_by_topic(SEG.sensors_length)), 20.0)
    answered = 0
    for kind, msg in events[clock_before:]:
        if kind == 'clock':
            clock_pub.publish(msg)
            continue
        if kind == 'pressure':
            pressure_pub.publish(msg)
            continue
        raw_pub.publish(msg)
        answered += 1
        assert probe.spin_until(lambda n=answered: len(replayed_lengths) >= n, 5.0), answered
    probe.spin_for(0.2)

    # The probe may have missed the first live estimates too (32 of them once, under two test
    # workers): line the two up by the first one it has. Every live estimate is compared below,
    # however many the probe missed.
    offset = next((i for i, c in enumerate(replayed) if _stamp(c) == _stamp(live[0])), None)
    assert offset is not None, f'no replayed estimate at {_stamp(live[0])} ns'
    pairs = list(zip(live, replayed[offset:], strict=False))
    assert len(pairs) == len(live) > 50
    for index, (a, b) in enumerate(pairs):
        assert _stamp(a) == _stamp(b), f'sample {index}: stamps {_stamp(a)} != {_stamp(b)}'
        assert (a.vector.x, a.vector.y) == (b.vector.x, b.vector.y), f'sample {index}'
