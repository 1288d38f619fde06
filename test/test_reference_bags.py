"""CI replays the reference sessions of bags/: replay reproduces them, report their metrics."""

from __future__ import annotations

import json
import math

import pytest
import yaml

from skin_bag.executables import report as report_command
from skin_bag.reader import open_bag
from skin_bag.recording import Session
from skin_bag.replay import (
    COMMAND_TOLERANCE,
    CURVATURE_TOLERANCE,
    replay,
    STEP_TIME_TOLERANCE,
    STIFFNESS_TOLERANCE,
)
from skin_bag.report import make_report, read_phases
from skin_ros.names import SegmentNames, SESSION_SIDECAR
from skin_testing.workspace import REPO

BAGS = sorted(p for p in (REPO / 'bags').iterdir() if (p / 'metadata.yaml').is_file())
#: The sessions bags/README.md lists: one segment on each preset, the two-segment stack.
EXPECTED = {'dragon': 1, 'smooth': 1, 'stack': 2}
MAX_SIZE = 2_000_000  # bytes per bag (issue 11)
#: The controller node of bags/dragon's tracking phase.
DRAGON_CONTROLLER = SegmentNames('dragon', 'seg0').node('ff_fb')


def test_every_reference_session_is_there_and_small():
    assert {p.name for p in BAGS} == set(EXPECTED)
    for bag in BAGS:
        size = sum(f.stat().st_size for f in bag.iterdir() if f.is_file())
        assert size < MAX_SIZE, f'{bag.name}: {size} bytes'


@pytest.fixture(scope='module', params=BAGS, ids=[p.name for p in BAGS])
def session(request):
    return Session.load(request.param)


def test_replay_reproduces_the_recorded_curvature_and_commands(session):
    result = replay(session)
    assert result.failures() == [], result.describe()
    segments = EXPECTED[session.bag.path.name]
    assert len(result.estimators) == segments and len(result.controllers) == segments
    assert len(result.learners) == segments
    for estimator in result.estimators:
        # Every recorded curvature sample reproduced within the stated tolerance.
        assert estimator.aligned and estimator.curvature.recorded_only == 0
        assert estimator.curvature.matched > 2000
        assert estimator.curvature.max_difference <= CURVATURE_TOLERANCE
    for controller in result.controllers:
        assert controller.mode == 'ff_fb' and controller.periods > 100
        assert controller.feedforward.max_difference <= COMMAND_TOLERANCE
        assert controller.feedback.max_difference <= COMMAND_TOLERANCE
        assert controller.feedback.recorded_only == 0
    for learner in result.learners:
        assert learner.steps == learner.recorded_steps == 12
        assert learner.step_time.max_difference <= STEP_TIME_TOLERANCE
        assert learner.stiffness_error <= STIFFNESS_TOLERANCE


def test_replay_is_bit_for_bit_the_same_through_rosbags_decoding(session):
    # The chunk walk and the compiled decoders against mcap's reader in log time order and
    # rosbags' typestore on every message: each replayed curvature, command and learner result
    # the same float64 bits.
    reference = Session.load(session.bag.path, reference=True)
    assert replay(session).fingerprint() == replay(reference).fingerprint()


def _close(measured, recorded, where):
    assert set(recorded) <= set(measured), where
    for key, value in recorded.items():
        if isinstance(value, float) and math.isnan(value):
            assert math.isnan(measured[key]), f'{where}.{key}'
        else:
            assert measured[key] == pytest.approx(value, rel=1e-9, abs=1e-12), f'{where}.{key}'


def test_report_reproduces_the_metrics_recorded_with_the_bag(session):
    directory = session.bag.path
    sidecar = yaml.safe_load((directory / SESSION_SIDECAR).read_text())
    figures = make_report(session, read_phases(directory)).figures()
    recorded = sidecar['metrics']
    assert len(figures['tracking']) == len(recorded['tracking'])
    for item in figures['tracking']:
        live = recorded['tracking'][item['segment']]
        assert item['controller'] == live['controller']
        _close(item['estimated'], live['estimated'], f'{item["segment"]}.estimated')
        _close(item['truth'], live['truth'], f'{item["segment"]}.truth')
    assert {item['segment'] for item in figures['learned']} == set(recorded['learned'])
    for item in figures['learned']:
        live = recorded['learned'][item['segment']]
        assert item['samples'] == live['samples']
        for key in ('bending_stiffness', 'std', 'ci95'):
            assert item[key] == pytest.approx(live[key], rel=1e-9), f'{item["segment"]}.{key}'
    assert figures['drops'] == 0


def test_report_command_writes_what_the_session_command_reads(tmp_path, capsys):
    bag = REPO / 'bags' / 'dragon'
    report_command([str(bag), '--output', str(tmp_path / 'out')])
    out = tmp_path / 'out'
    data = json.loads((out / 'report.json').read_text())
    assert set(data) == {'tracking', 'learned', 'drops'}
    (tracking,) = data['tracking']
    assert set(tracking) == {'segment', 'controller', 'start', 'end', 'estimated', 'truth',
                             'latency'}
    # Sample to command, per control period (10 Hz here): bags/dragon 1.9 / 4.2 / 6.4 ms.
    latency = tracking['latency']
    assert latency['count'] >= 150
    assert 0.0 < latency['median'] <= latency['p99'] <= latency['maximum'] < 100.0
    assert {'error_per_second', 'rms_error', 'settling_time', 'settling_time_median',
            'overshoot', 'steady_error', 'steps', 'settled'} <= set(tracking['estimated'])
    assert tracking['truth'] is not None
    assert f'| seg0 | {DRAGON_CONTROLLER} |' in (out / 'report.md').read_text()
    assert 'latency median / p99 / max (ms)' in (out / 'report.md').read_text()
    assert (out / 'seg0.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'report.md' in capsys.readouterr().out


def test_reference_bags_state_their_counts():
    for bag in BAGS:
        opened = open_bag(bag)
        assert sum(1 for _ in opened.messages()) == opened.count > 10000


def test_report_without_a_sidecar_infers_the_tracking_spans(tmp_path):
    import shutil

    from skin_bag.recording import SessionError

    bag = tmp_path / 'dragon'
    shutil.copytree(REPO / 'bags' / 'dragon', bag)
    (bag / SESSION_SIDECAR).unlink()
    assert read_phases(bag) is None
    session = Session.load(bag)
    (tracking,) = make_report(session, None).tracking
    # The span the controller published in: the recorded tracking phase, to within a period.
    recorded = yaml.safe_load((REPO / 'bags' / 'dragon' / SESSION_SIDECAR).read_text())
    (phase,) = [p for p in recorded['phases'] if p['kind'] == 'tracking']
    assert tracking.controller == DRAGON_CONTROLLER
    assert abs(tracking.start - phase['start']) < 0.2 and abs(tracking.end - phase['end']) < 0.2
    (bag / SESSION_SIDECAR).write_text('phases:\n- {kind: tracking, segment: seg0}\n')
    with pytest.raises(SessionError, match=r'session.yaml: phases must be a list of'):
        read_phases(bag)


def test_recorded_bags_decode_with_rosbags_and_mcap_from_their_own_definitions():
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores

    for bag in BAGS:
        metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())
        stated = {t['topic_metadata']['name']: t['message_count'] for t in
                  metadata['rosbag2_bagfile_information']['topics_with_message_count']}
        with Reader(bag) as reader:
            store = get_typestore(Stores.EMPTY)  # nothing but what the bag says
            for connection in reader.connections:
                store.register(get_types_from_msg(connection.msgdef.data, connection.msgtype))
            counts: dict[str, int] = {}
            for connection, _, data in reader.messages():
                store.deserialize_cdr(data, connection.msgtype)
                counts[connection.topic] = counts.get(connection.topic, 0) + 1
        assert counts == stated, bag.name
        counts = {}
        with (bag / f'{bag.name}_0.mcap').open('rb') as stream:
            for _, channel, _, decoded in make_reader(
                    stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                assert decoded is not None
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
        assert counts == stated, bag.name


def test_replay_command_prints_and_writes_the_comparison(tmp_path, capsys):
    from skin_bag.executables import replay as replay_command

    replay_command([str(REPO / 'bags' / 'smooth'), '--json', str(tmp_path / 'replay.json')])
    out = capsys.readouterr().out
    assert 'within the stated tolerances' in out and 'estimator seg0' in out
    data = json.loads((tmp_path / 'replay.json').read_text())
    assert data['failures'] == [] and data['speed'] > 1.0
    assert data['estimators'][0]['curvature']['max_difference'] <= CURVATURE_TOLERANCE
