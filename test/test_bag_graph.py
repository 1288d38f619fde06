"""Graph tests of skin_bag: record and play as processes, a killed recorder, live estimator."""

from __future__ import annotations

import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
import pytest
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, String

from skin_bag.reader import open_bag
from skin_bag.recording import Session
from skin_bag.recover import recover
from skin_bag.replay import replay
from skin_ros.arrays import nanoseconds_of
from skin_ros.diagnostics import status_values
from skin_ros.names import CLOCK, DIAGNOSTICS, SegmentNames
from skin_ros.qos import STREAM_QOS
from skin_testing.workspace import REPO

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
EXIT_CONFIGURATION = 2  # skin_ros.runner: refused at start-up
#: The reference bag's segment (bags/dragon).
DRAGON = SegmentNames('dragon', 'seg0')
#: 1/m: a live estimator against the recorded stream (see the test for why not exact).
LIVE_CURVATURE_TOLERANCE = 0.005
#: Messages of the flood test's tail.
TAIL = 5


def _wait_for_recorder(graph, publisher, timeout=15.0):
    """Wait until the recorder has subscribed to ``publisher``'s topic."""
    assert graph.probe.spin_until(lambda: publisher.get_subscription_count() > 0, timeout), \
        'the recorder never subscribed'


@pytest.mark.graph
def test_play_gives_every_message_of_a_rosbags_bag_in_order(graph, tmp_path):
    # Written by rosbags directly, not by record: MCAP storage, its own schemas and QoS.
    store = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / 'other_tool'
    count = 200
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        chatter = writer.add_connection('/chatter', 'std_msgs/msg/String', typestore=store)
        for i in range(count):
            msg = store.types['std_msgs/msg/String'](data=f'message {i}')
            writer.write(chatter, 1_000_000_000 + i * 5_000_000,
                         store.serialize_cdr(msg, 'std_msgs/msg/String'))
    received = graph.probe.collect(String, '/chatter', RELIABLE)
    # 1000 deep: a probe behind must not lose /clock messages from its own queue (10 deep: 28 of
    # the 50 were left once with the test process's Python starved).
    clock = graph.probe.collect(Clock, CLOCK, RELIABLE)
    player = graph.start('skin_bag', 'play', str(bag), '--wait-for-subscribers', '--clock',
                         '50', name='play')
    assert graph.probe.spin_until(lambda: len(received) == count or not player.alive(), 30.0)
    graph.probe.spin_until(lambda: len(received) == count, 5.0)
    assert [m.data for m in received] == [f'message {i}' for i in range(count)]
    assert player.popen.wait(15.0) == 0, player.stderr()
    assert f'played {count} messages' in player.stderr()
    # --clock: the bag's timeline (1 s from t = 1 s) at 50 Hz, for use_sim_time nodes.
    times = [nanoseconds_of(m.clock) * 1e-9 for m in clock]
    assert len(times) >= 40 and times == sorted(times)
    assert 1.0 <= times[0] < 1.05 and 1.9 < times[-1] <= 2.0


@pytest.mark.graph
def test_record_counts_the_drops_of_a_flood(graph, tmp_path):
    bag = tmp_path / 'flooded'
    recorder = graph.start('skin_bag', 'record', '/bench/data', '-o', str(bag), name='record',
                           params={'depth': 1})
    best_effort = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    publisher = graph.probe.node.create_publisher(Float64MultiArray, '/bench/data', best_effort)
    _wait_for_recorder(graph, publisher)
    diagnostics = graph.probe.collect(DiagnosticArray, DIAGNOSTICS, 50)
    # Lead-in messages (-2, -3, ...) until one is in, then a flood that a one-deep queue cannot
    # hold, then a tail: every message lost from the first received to the last lies between two
    # received, where the sequence numbers show it.
    lead_in = 0
    first_in = 'recording /bench/data (std_msgs/msg/Float64MultiArray)'
    while first_in not in recorder.stderr():
        assert lead_in < 150, recorder.stderr()
        publisher.publish(Float64MultiArray(data=[-2.0 - lead_in]))
        lead_in += 1
        graph.probe.spin_for(0.1)
    flood = 5000
    for i in range(flood):
        publisher.publish(Float64MultiArray(data=[float(i + 1)]))
    # The tail: a few messages apart (1e6, 1e6 + 1, ...); the last of them received closes the
    # count (a best effort message can be lost on loopback too).
    for j in range(TAIL):
        graph.probe.spin_for(0.3)
        publisher.publish(Float64MultiArray(data=[1e6 + j]))

    def status():
        for array in reversed(diagnostics):
            for item in array.status:
                if item.name == 'recorder: bag':
                    return item
        return None

    def drops_reported():
        item = status()
        return item is not None and int(status_values(item).get('drops', 0)) > 0

    assert graph.probe.spin_until(drops_reported, 15.0), 'no drops on /diagnostics'
    assert status().level == DiagnosticStatus.WARN
    assert recorder.stop(signal.SIGINT) == 0, recorder.stderr()
    opened = open_bag(bag)
    store = opened.typestore()
    values = [store.deserialize_cdr(m.data, 'std_msgs/msg/Float64MultiArray').data[0]
              for m in opened.messages(['/bench/data'])]
    assert values[-1] >= 1e6, 'no message of the tail was received'
    recorded = len(values)
    drops = int(opened.custom_data['skin_bag.drops'])
    # From the first message received to the last.
    sent = lead_in - int(-2.0 - values[0]) + flood + int(values[-1] - 1e6) + 1
    assert drops > 0 and recorded + drops == sent, opened.custom_data['skin_bag.drops_by_topic']


@pytest.mark.graph
def test_record_closes_a_complete_bag_on_sigint(graph, tmp_path):
    bag = tmp_path / 'recorded'
    recorder = graph.start('skin_bag', 'record', '/bench/data', '-o', str(bag), name='record')
    publisher = graph.probe.node.create_publisher(Float64MultiArray, '/bench/data', RELIABLE)
    _wait_for_recorder(graph, publisher)
    count = 500
    for i in range(count):
        publisher.publish(Float64MultiArray(data=[float(i)] * 8))
        if i % 50 == 0:
            graph.probe.spin_for(0.01)
    # Reliable: once the recorder has acknowledged every message, it holds them all.
    assert publisher.wait_for_all_acked(Duration(seconds=15.0))
    assert recorder.stop(signal.SIGINT) == 0, recorder.stderr()
    opened = open_bag(bag)
    assert opened.topics['/bench/data'].count == count
    store = opened.typestore()
    values = [store.deserialize_cdr(m.data, 'std_msgs/msg/Float64MultiArray').data[0]
              for m in opened.messages(['/bench/data'])]
    assert values == [float(i) for i in range(count)]
    assert opened.custom_data['skin_bag.drops'] == '0'
    assert 'closed' in recorder.stderr() and '500 messages' in recorder.stderr()


@pytest.mark.graph
def test_a_killed_recorder_loses_at_most_the_last_second(graph, tmp_path):
    bag = tmp_path / 'killed'
    recorder = graph.start('skin_bag', 'record', '/bench/data', '-o', str(bag), name='record',
                           params={'flush_period': 0.5})
    publisher = graph.probe.node.create_publisher(Float64MultiArray, '/bench/data', RELIABLE)
    _wait_for_recorder(graph, publisher)
    sent = []  # (monotonic time, index)
    # 300 messages, about 3 s at 100 Hz: counted, not timed, so a loaded machine that paces
    # them slower still sends more than a second's worth before the last second.
    for index in range(300):
        publisher.publish(Float64MultiArray(data=[float(index)]))
        sent.append((time.monotonic(), index))
        graph.probe.spin_for(0.01)  # 100 Hz
    killed = time.monotonic()
    recorder.kill()
    result = recover(bag)
    assert result.rewritten, result.describe()
    opened = open_bag(bag)
    store = opened.typestore()
    kept = {int(store.deserialize_cdr(m.data, 'std_msgs/msg/Float64MultiArray').data[0])
            for m in opened.messages(['/bench/data'])}
    older = [i for t, i in sent if t < killed - 1.0]
    assert len(older) > 150
    assert set(older) <= kept, f'lost {sorted(set(older) - kept)[:10]}...'
    assert result.kept == len(kept) + (result.kept - opened.topics['/bench/data'].count)


@pytest.mark.graph
def test_bad_arguments_refuse_to_start(graph, tmp_path):
    missing = graph.start('skin_bag', 'play', str(tmp_path / 'missing'), name='missing')
    negative = graph.start('skin_bag', 'play', str(REPO / 'bags' / 'dragon'), '--rate', '-1',
                           name='negative')
    unknown = graph.start('skin_bag', 'play', str(REPO / 'bags' / 'dragon'), '--topics',
                          '/nope', name='unknown')
    for process, reason in ((missing, 'missing: no such bag'), (negative, 'rate'),
                            (unknown, "topics: '/nope' is not in")):
        assert process.popen.wait(30.0) == EXIT_CONFIGURATION, process.stderr()
        assert reason in process.stderr(), process.stderr()
        graph.processes.remove(process)  # exited with its error code on purpose


@pytest.mark.graph
def test_play_into_a_live_estimator_gives_the_recorded_curvature(graph):
    """
    The bag's raw samples, pressures and /clock played into an estimator on use_sim_time.

    Played from the raw sample the recorded estimator began with (which replay finds). At least
    95 % of the curvatures the live estimator publishes carry the stamp of a recorded one (its
    samples are timed by the played /clock), at least 90 % of the recorded samples of its span
    come again (best effort streams), and each equals the recorded one within
    LIVE_CURVATURE_TOLERANCE. Not exactly:
    the live estimator measures its start-up geometry on the first second of samples it takes,
    which discovery decides, so its rest lengths differ from the recorded ones by the sensor
    noise averaged over that window (micrometres), and a bent segment's curvature by ~1e-3 1/m.
    replay, which starts on the recorded estimator's first sample, reproduces it exactly.
    """
    bag = REPO / 'bags' / 'dragon'
    session = Session.load(bag)
    segment = session.segments['seg0']
    (estimated,) = replay(session).estimators
    first = segment.raw[estimated.start_index]
    # Just before the first raw sample, so the /clock that times it is played too.
    offset = (first.log_time - session.bag.start) / 1e9 - 0.05
    recorded = {s.stamp: s.values for s in segment.curvature}
    live = graph.probe.collect(Vector3Stamped, DRAGON.curvature, STREAM_QOS)
    # Judged from the first recorded curvature on: the recorder subscribes to a topic when
    # discovery shows it, so a bag may lack an estimator's first curvatures (bags/dragon: its
    # first is 2.5 s after the first raw sample the estimator took; its rest window took 1 s).
    first_recorded = min(recorded)

    def stamp_ns(msg) -> int:
        return nanoseconds_of(msg.header.stamp)

    def judged(messages):
        return [m for m in messages if stamp_ns(m) >= first_recorded]

    # The experiment the recorder stored with the bag (the session's own file is gone).
    experiment = graph.log_dir / 'experiment.yaml'
    experiment.write_text(session.bag.custom_data['skin_bag.experiment'])
    graph.start('skin_estimation', 'estimator', namespace=DRAGON.namespace, name='estimator',
                params={'use_sim_time': True, 'config': str(experiment)})
    player = graph.start('skin_bag', 'play', str(bag), '--topics', CLOCK,
                         DRAGON.sensors_raw, DRAGON.pressure_measured,
                         '--start-offset', f'{offset:.3f}', '--wait-for-subscribers',
                         # Half speed: the estimator runs on the played /clock, so its results
                         # are the same, and a loaded machine (make test) does not put it behind
                         # its 10-deep queue, where it would drop raw samples and filter another
                         # stream: once 0.012 1/m off at full speed in make test, 0.00056 alone.
                         '--rate', '0.5', name='play')
    # 8 s of session: rest, then the first learning steps bend the segment to ~2 1/m.
    assert graph.probe.spin_until(lambda: len(judged(live)) >= 800, 60.0), \
        f'{len(live)} curvature samples\n{player.stderr()}'
    player.stop()
    live = judged(live)
    stamps = [stamp_ns(m) for m in live]
    same = [(m, s) for m, s in zip(live, stamps, strict=True) if s in recorded]
    # A raw sample handled before the /clock played just ahead of it (another topic, so another
    # queue: a loaded machine can take them in either order) is timed by the clock before.
    assert len(same) >= 0.95 * len(live), f'{len(live) - len(same)} of {len(live)} mistimed'
    span = [s for s in recorded if stamps[0] <= s <= stamps[-1]]
    assert len(same) >= 0.9 * len(span)
    worst = max(max(abs(m.vector.x - recorded[s][0]), abs(m.vector.y - recorded[s][1]))
                for m, s in same)
    assert worst <= LIVE_CURVATURE_TOLERANCE, (
        f'worst {worst:.5f} 1/m over {len(same)} samples of {len(span)} recorded in the span')
    bent = max(abs(v) for m in live for v in (m.vector.x, m.vector.y))
    assert bent > 1.0  # the comparison covers a bent segment, not only the rest
