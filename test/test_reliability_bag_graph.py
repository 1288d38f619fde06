"""
Reliability, recording: a recorder the machine starves for a moment loses no message.

On two loaded cores a process can get no CPU for a good part of a second. Its DDS socket keeps
taking datagrams until its buffer is full; what overflows is asked for again, and a reliable
publisher can only send again what its history still holds. The 100 Hz streams' publishers keep
five seconds of samples (skin_ros.qos.PUBLISHER_DEPTH): a recorder stopped (SIGSTOP) for 2 s
beside the two-segment driver must still have every message, by sequence number.
"""

import signal
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from test_reliability_soak import read_mcap, sequence_gaps

from skin_ros.names import (
    DIAGNOSTICS,
    GROUND_TRUTH_CURVATURE,
    PRESSURE_APPLIED,
    PRESSURE_MEASURED,
    RobotNames,
    SENSORS_RAW,
    split_segment_name,
)
from skin_testing.workspace import REPO

#: s. Publishers keep 5 s of samples (STREAM_PUBLISHER_QOS, depth 500 at 100 Hz): a stall of
#: 2 s leaves 3 s for a loaded machine to give the recorder its CPU back. With a second of
#: history (depth 100) this stall lost 80 of each topic's 200 samples; at 0.8 s a fresh-clone
#: run under two test workers lost exactly one sample per topic.
STALL = 2.0
TOPICS = (SENSORS_RAW, PRESSURE_MEASURED, PRESSURE_APPLIED, GROUND_TRUTH_CURVATURE)
PREFIX = f"{RobotNames('skin').namespace}/"  # the demo's robot, left out of the table


@pytest.mark.graph
def test_a_recorder_starved_for_a_moment_loses_nothing(graph, tmp_path, reliability):
    bag = tmp_path / 'bag'
    recorder = graph.start('skin_bag', 'record', '-o', str(bag), name='record')
    graph.start('skin_driver', 'driver', params={
        'config': str(REPO / 'skin_bringup' / 'config' / 'demo.yaml'), 'seed': 3},
        name='driver')
    probe = graph.probe
    diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS)

    def recorded():
        return max((int(kv.value) for a in diagnostics for s in a.status
                    if s.name.startswith('recorder') for kv in s.values
                    if kv.key == 'messages'), default=0)

    assert probe.spin_until(lambda: recorded() > 500, 20.0), 'the recorder never recorded'
    recorder.send_signal(signal.SIGSTOP)
    time.sleep(STALL)  # the stall is the fault itself: the recorder gets no CPU this long
    recorder.send_signal(signal.SIGCONT)
    probe.spin_for(1.0)
    assert recorder.stop() == 0, recorder.stderr()[-2000:]
    sequences: dict[str, list[int]] = {}
    for topic, sequence, _, _, _ in read_mcap(bag):
        if split_segment_name(topic, TOPICS) is not None:
            sequences.setdefault(topic, []).append(sequence)
    assert len(sequences) == 2 * len(TOPICS), sorted(sequences)
    lost = {topic: sequence_gaps(s) for topic, s in sequences.items()}
    total = sum(len(s) for s in sequences.values())
    reliability.row('soak', f'the recorder stopped (SIGSTOP) for {STALL:g} s beside the '
                    'two-segment driver at 100 Hz',
                    f'{total} messages of {len(sequences)} topics; lost: '
                    f'{ {t.removeprefix(PREFIX): n for t, n in lost.items() if n} or "none"}',
                    float(sum(lost.values())), 'messages lost', 0.0)
