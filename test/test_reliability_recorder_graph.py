"""
Reliability of the recorder and the player: SIGKILL of the recorder mid-session and ``recover``,
SIGINT and SIGTERM of ``record`` and ``play``, and the player's thread.

The recovered bag is read back with rosbags, a reader this project did not write.
"""

from __future__ import annotations

from pathlib import Path
import signal
import time

import pytest
from rosbags.highlevel import AnyReader
from std_msgs.msg import Float64MultiArray

from skin_bag.reader import open_bag
from skin_ros.names import DIAGNOSTICS, SegmentNames
from skin_testing.control_stack import write_stack
from skin_testing.workspace import REPO

FLUSH_PERIOD = 0.5  # s, the recorder's parameter here
#: The recorder's promise (skin_bag README): killed, it loses at most its last flush period;
#: the bag's own test holds it to a second.
LOSS_BOUND = 1.0  # s
REFERENCE_BAG = REPO / 'bags' / 'dragon'
DRAGON = SegmentNames('dragon', 'seg0')  # the reference bag's segment
REC = SegmentNames('rec', 'seg0')


def stop(process, sig, probe) -> None:
    process.send_signal(sig)
    probe.spin_until(lambda: not process.alive(), 15.0)
    code = process.stop(sig)
    stderr = process.stderr()
    assert code == 0, f'{process.name} exited with {code} on {sig.name}:\n{stderr}'
    assert 'Traceback' not in stderr + process.stdout(), stderr


def read(path: Path) -> dict[str, list[int]]:
    """Log times (ns) of every message of the bag by topic, each message deserialised."""
    out: dict[str, list[int]] = {}
    with AnyReader([path]) as reader:
        for connection, stamp, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            out.setdefault(connection.topic, []).append(stamp)
    return out


@pytest.mark.graph
def test_a_recorder_killed_mid_session_leaves_a_bag_recover_makes_readable(graph, tmp_path,
                                                                          reliability):
    probe = graph.probe
    config = str(write_stack(tmp_path, 'rec', [{'name': 'seg0',
                                                'material': 'dragon_skin_10_slow'}]))
    bag = tmp_path / 'session_bag'
    graph.start('skin_driver', 'driver', name='driver',
                params={'config': config, 'backend': 'sim'})
    graph.start('skin_estimation', 'estimator', name='estimator', params={'config': config},
                namespace=REC.namespace)
    recorder = graph.start('skin_bag', 'record', '-o', str(bag), name='record',
                           params={'config': config, 'flush_period': FLUSH_PERIOD})
    lengths = probe.collect(Float64MultiArray, REC.sensors_length)
    # Recording for a few seconds of the session: the estimator has measured and estimates.
    assert probe.spin_until(lambda: len(lengths) > 200, 30.0), 'the estimator never ran'
    assert probe.spin_until(lambda: f'recording {REC.curvature} (' in recorder.stderr(), 10.0)
    probe.spin_for(1.0)
    killed = time.time_ns()
    recorder.kill()
    graph.processes.remove(recorder)  # killed on purpose
    assert not (bag / 'metadata.yaml').exists(), 'a killed recorder wrote its metadata'
    recover = graph.start('skin_bag', 'recover', str(bag), name='recover')
    assert recover.popen.wait(60) == 0, recover.stderr()
    graph.processes.remove(recover)
    messages = read(bag)
    stack = [REC.sensors_raw, REC.pressure_applied, REC.curvature,
             REC.sensors_length, DIAGNOSTICS]
    missing = [t for t in stack if not messages.get(t)]
    assert not missing, f'recovered bag without {missing}: {sorted(messages)}'
    lost = (killed - max(messages[REC.sensors_raw])) * 1e-9
    reliability.row('process', 'SIGKILL the recorder mid-session', '`recover` exit 0; the bag '
                    'reads with rosbags, every stack topic in it; what was lost is the tail '
                    'before the kill', lost, 's', LOSS_BOUND)


@pytest.mark.graph
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_record_and_play_exit_0_on_a_stop_signal(graph, tmp_path, reliability, sig):
    probe = graph.probe
    bag = tmp_path / 'played_and_recorded'
    player = graph.start('skin_bag', 'play', str(REFERENCE_BAG), name='play',
                         params={'loop': True})
    raw = DRAGON.sensors_raw
    recorder = graph.start('skin_bag', 'record', raw, DIAGNOSTICS, '-o', str(bag),
                           name='record')
    assert probe.spin_until(lambda: f'recording {raw} (' in recorder.stderr(), 30.0), \
        recorder.stderr()
    probe.spin_for(0.5)  # half a second of recording
    stop(recorder, sig, probe)
    opened = open_bag(bag)  # complete: no recover needed
    assert opened.topics[raw].count > 0
    reliability.row('shutdown', f'{sig.name} to the recorder (skin_bag record) while it records',
                    'exit 0, no traceback, a complete bag (summary, metadata.yaml)', ok=True)
    stop(player, sig, probe)
    reliability.row('shutdown', f'{sig.name} to the player (skin_bag play) while it plays',
                    'exit 0, no traceback', ok=True)
