"""The runner as real processes: exit codes, the vent hook and signals, however they arrive."""

from __future__ import annotations

import signal

import pytest

SUBJECT = ('-m', 'skin_testing.runner_subject')


def start(graph, behaviour):
    process = graph.start_python(f'subject_{behaviour}', *SUBJECT, behaviour)
    if behaviour != 'bad-config':
        process.wait_for_output('running')
    return process


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_signal_vents_and_exits_zero(graph, sig):
    process = start(graph, 'idle')
    assert process.stop(sig) == 0
    assert 'vented' in process.stdout() and 'Traceback' not in process.stderr()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_signal_wakes_an_idle_node_that_waits_for_work(graph, sig):
    # The executor waits with no poll (issue 27: an idle node is not woken 10 times a second to
    # look at its stop flag); the signal's wake-up pipe ends the wait (a 600 s backstop here).
    process = start(graph, 'idle-asleep')
    assert process.stop(sig, timeout=10.0) == 0
    assert 'vented' in process.stdout() and 'Traceback' not in process.stderr()


def test_fail_from_another_thread_wakes_the_runner(graph):
    process = start(graph, 'fail-from-thread')
    assert process.popen.wait(10) == 1
    assert 'vented' in process.stdout()
    assert 'stopping: the device thread ended' in process.stderr()
    graph.processes.remove(process)


def test_signals_during_a_slow_shutdown_do_not_cut_the_vent_short(graph):
    process = start(graph, 'slow-shutdown')
    process.send_signal(signal.SIGINT)
    process.wait_for_output('shutting down')
    process.send_signal(signal.SIGINT)
    process.send_signal(signal.SIGTERM)
    assert process.stop(signal.SIGINT) == 0
    assert process.stdout().endswith('vented\n')
    assert 'Traceback' not in process.stderr()


def test_a_failing_callback_takes_the_node_down_loudly_after_the_vent(graph):
    process = start(graph, 'raise-in-callback')
    assert process.popen.wait(20) == 1
    assert 'vented' in process.stdout()
    assert 'stopping on an unexpected ZeroDivisionError: division by zero' in process.stderr()
    graph.processes.remove(process)  # its non-zero exit is the point


def test_fail_stops_the_node_with_its_reason(graph):
    process = start(graph, 'fail')
    assert process.popen.wait(20) == 1
    assert 'vented' in process.stdout()
    assert 'stopping: the device thread cannot go on' in process.stderr()
    graph.processes.remove(process)


def test_a_configuration_error_exits_two_without_a_traceback(graph):
    process = start(graph, 'bad-config')
    assert process.popen.wait(20) == 2
    stderr = process.stderr()
    assert 'not started: parameter rate: must lie in [1, 1000] Hz, got 0' in stderr
    assert 'Traceback' not in stderr and 'vented' not in process.stdout()
    graph.processes.remove(process)


def test_malformed_ros_arguments_exit_two_without_a_traceback(graph):
    process = graph.start_python('subject_bad_args', *SUBJECT, 'idle', '--ros-args', '-p',
                                 'axes:=[x,y]')
    assert process.popen.wait(20) == 2
    stderr = process.stderr()
    assert "not started: failed to initialize rcl: Couldn't parse parameter override" in stderr
    assert 'Traceback' not in stderr
    graph.processes.remove(process)


def test_a_node_whose_supervisor_dies_vents_and_stops(graph, tmp_path):
    """A session command or test killed outright must not leave its nodes running unwatched."""
    import os
    import sys
    import time

    marker = tmp_path / 'subject.out'
    # The supervisor: a Python process that starts the subject with its own pid in the
    # environment (as the session command does), then waits to be killed.
    supervisor = graph.start_python('supervisor', '-c', (
        'import os, subprocess, sys\n'
        f'out = open({str(marker)!r}, "w")\n'
        f'env = dict(os.environ, SKIN_PARENT_PID=str(os.getpid()))\n'
        f'child = subprocess.Popen([{sys.executable!r}, *{SUBJECT!r}, "idle"], env=env, '
        'stdout=out, stderr=subprocess.STDOUT, start_new_session=True)\n'
        'print(child.pid, flush=True)\n'
        'child.wait()\n'))
    supervisor.wait_for_output('\n')
    child = int(supervisor.stdout().split()[0])
    deadline = time.monotonic() + 20.0
    while 'running' not in marker.read_text() and time.monotonic() < deadline:
        time.sleep(0.05)  # polling the subject's log file: there is no event to wait on
    supervisor.kill()
    while time.monotonic() < deadline:
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)  # an orphan cannot be waited for: poll whether it still exists
    else:
        os.kill(child, 9)
        pytest.fail('the node outlived its supervisor by 20 s')
    assert marker.read_text().endswith('vented\n')
    graph.processes.remove(supervisor)  # killed on purpose


def _stop_requested_at_start(env_pid: int, through_shell: bool) -> str:
    import os
    import subprocess
    import sys

    code = ('from skin_ros.signals import catch_stop_signals; '
            'print(catch_stop_signals().is_set())')
    command = [sys.executable, '-c', code]
    if through_shell:  # as `make demo` starts the session: a shell in between
        command = ['sh', '-c', ' '.join(f"'{c}'" for c in command) + '; true']
    env = {**os.environ, 'SKIN_PARENT_PID': str(env_pid)}
    return subprocess.run(command, env=env, capture_output=True, text=True, check=True,
                          timeout=60).stdout.strip()


def test_a_supervisor_alive_but_not_the_parent_does_not_stop_the_node():
    import os

    assert _stop_requested_at_start(os.getpid(), through_shell=False) == 'False'
    assert _stop_requested_at_start(os.getpid(), through_shell=True) == 'False'


def test_a_supervisor_already_dead_stops_the_node_at_once():
    import subprocess

    gone = subprocess.Popen(['true'])
    gone.wait()  # reaped: its pid names no process
    assert _stop_requested_at_start(gone.pid, through_shell=False) == 'True'
