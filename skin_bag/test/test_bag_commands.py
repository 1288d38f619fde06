"""Tier 1: the commands' arguments, and what they refuse (missing bag, unknown topic, bad rate)."""

from __future__ import annotations

from pathlib import Path

import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from skin_bag.executables import info, play_arguments, record_arguments, recover, replay, report
from skin_bag.player import plan
from skin_bag.reader import open_bag
from skin_bag.storage import BagWriter
from skin_ros.declarations.player_parameters import parse_remap, PlayerParameters
from skin_ros.declarations.recorder_parameters import RecorderParameters
from skin_ros.names import CLOCK


def small_bag(path: Path) -> Path:
    with BagWriter(path) as writer:
        chatter = writer.add_topic('/chatter', 'std_msgs/msg/String')
        clock = writer.add_topic(CLOCK, 'rosgraph_msgs/msg/Clock')
        for i in range(10):
            writer.write(chatter, serialize_message(String(data=str(i))), 10**9 + i * 10**7,
                         10**9 + i * 10**7)
        from rosgraph_msgs.msg import Clock

        writer.write(clock, serialize_message(Clock()), 10**9, 10**9)
    return path


def test_ros2_bag_spellings_become_parameters():
    values = record_arguments(['/a', '/b', '-o', 'out', '-x', 'raw$', '--compression', 'none',
                               '-d', '5'])
    assert values == {'topics': ['/a', '/b'], 'output': 'out', 'all_topics': None,
                      'regex': None, 'exclude': 'raw$', 'include_hidden': None,
                      'compression': 'none', 'duration': 5.0}
    played = play_arguments(['bag', '-r', '2', '--clock', '50', '--remap', '/a:=/b', '-l'])
    assert played['bag'] == 'bag' and played['rate'] == 2.0 and played['loop']
    assert played['clock'] and played['clock_rate'] == 50.0 and played['remap'] == ['/a:=/b']
    assert play_arguments(['bag', '--clock'])['clock'] is True


def test_bad_arguments_are_refused_with_a_reason(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        play_arguments(['bag', '--clock', '-5'])
    assert exit_info.value.code == 2
    assert '--clock: the rate must be > 0 Hz, got -5' in capsys.readouterr().err
    with pytest.raises(ValueError, match='bag: give the bag'):
        PlayerParameters(bag='')
    with pytest.raises(ValueError, match="remap: 'a' must be an absolute topic name"):
        parse_remap('a:=/b')
    with pytest.raises(ValueError, match="remap: '/a' must be 'from:=to'"):
        PlayerParameters(bag='x', remap=('/a',))
    with pytest.raises(ValueError, match='exclude: .* is not a regular expression'):
        PlayerParameters(bag='x', exclude='(')
    with pytest.raises(ValueError, match="topics: 'chatter' must be an absolute"):
        RecorderParameters(topics=('chatter',))
    bag = open_bag(small_bag(tmp_path / 'small'))
    with pytest.raises(ValueError, match="topics: '/nope' is not in .*small.*/chatter"):
        plan(bag, PlayerParameters(bag='x', topics=('/nope',)))
    with pytest.raises(ValueError, match='start_offset: 5 s is past the end'):
        plan(bag, PlayerParameters(bag='x', start_offset=5.0))
    chosen = plan(bag, PlayerParameters(bag='x', clock=True, remap=('/chatter:=/talk',)))
    assert chosen.topics == {'/chatter': '/talk'} and CLOCK in chosen.skipped
    for command in (info, recover, replay, report):
        with pytest.raises(SystemExit) as exit_info:
            command([str(tmp_path / 'missing')])
        assert exit_info.value.code == 1
        assert 'missing: no such bag' in capsys.readouterr().err


def test_info_prints_the_bag(tmp_path, capsys):
    info([str(small_bag(tmp_path / 'small'))])
    out = capsys.readouterr().out
    assert 'Messages:          11' in out and 'Topic: /chatter | Type: std_msgs/msg/String' in out


def test_play_help_says_what_to_use_when_every_message_matters(capsys):
    with pytest.raises(SystemExit):
        play_arguments(['--help'])
    out = capsys.readouterr().out
    assert 'when every message matters' in out
    assert '--wait-for-subscribers' in out and '--delay S' in out
    assert '--wait-for-all-acked' in out


def test_the_installed_replay_script_exits_as_the_command_does(tmp_path):
    # The script leaves by os._exit: its status and messages must still be the command's.
    import subprocess

    from ament_index_python.packages import get_package_prefix

    from skin_bag.executables import EXIT_FAILED

    script = Path(get_package_prefix('skin_bag')) / 'lib' / 'skin_bag' / 'replay'
    missing = subprocess.run([str(script), str(tmp_path / 'nope')], capture_output=True,
                             text=True, timeout=60, check=False)
    assert missing.returncode == EXIT_FAILED
    assert 'no such bag' in missing.stderr and missing.stdout == ''
    usage = subprocess.run([str(script)], capture_output=True, text=True, timeout=60,
                           check=False)
    assert usage.returncode == 2 and 'usage: replay' in usage.stderr
    from skin_testing.workspace import REPO

    # Everything printed reaches the pipe before the process leaves.
    result = subprocess.run([str(script), str(REPO / 'bags' / 'dragon')], capture_output=True,
                            text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.rstrip().endswith('within the stated tolerances'), result.stdout
