"""
The session command run as a user runs it, as a process: the demo, serial through the bridge
firmware in simavr, a device that never answers, and Ctrl-C during learning and during tracking.

Bags are read back with rosbags (a reader we did not write): readable, and the last pressures
every segment was sent are zero.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import re
import signal
import subprocess

import pytest

from skin_model.units import PSI
from skin_ros.names import CLOCK, DIAGNOSTICS, RobotNames
from skin_testing.firmware import FIRMWARE_BUILD, firmware_missing
from skin_testing.graph import executable_path
from skin_testing.workspace import REPO

DEMO = REPO / 'skin_bringup' / 'config' / 'demo.yaml'
DRAGON = REPO / 'skin_bringup' / 'config' / 'paper' / 'dragon.yaml'
#: One segment, two actuators at two pressures, a short staircase on one axis: the shortest
#: session that still learns, tracks and records.
SHORT = ['control=[{name: ff_fb, mode: ff_fb}]', 'learn.actuators=[1, 4]',
         f'learn.pressures=[{15 * PSI:.0f}, {22 * PSI:.0f}]', 'reference.dwell=1.5',
         'reference.axes=[x]']
#: A hang guard, s. The demo takes about a minute here (58 s, its nodes up after 6 s beside
#: three CPU hogs), but it runs on the plant's /clock, so its wall time grows with the machine's
#: load: on a loaded CI machine its nodes took 44 s to come up, seven times as long, and the
#: whole demo did not end within the 240 s this was (its rerun passed).
SESSION_TIMEOUT = 600.0
SKIN = RobotNames('skin')  # the demo's robot


def stop_group(process: subprocess.Popen, timeout: float = 30.0) -> None:
    """SIGINT to ``process``'s process group, as Ctrl-C in a terminal; SIGKILL after timeout."""
    os.killpg(process.pid, signal.SIGINT)
    try:
        process.wait(timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()


def start_session(graph, tmp_path: Path, *args: str, name: str = 'session'):
    output = tmp_path / 'sessions'
    process = graph.start('skin_bringup', 'session', *args, '--output', str(output), name=name)
    return process, output


def finish(graph, process, timeout: float = SESSION_TIMEOUT) -> int:
    code = process.popen.wait(timeout)
    graph.processes.remove(process)  # exited on its own: not stopped again at teardown
    return code


def summary_of(output: Path) -> dict:
    (folder,) = [p for p in output.iterdir() if p.is_dir()]
    return json.loads((folder / 'summary.json').read_text())


def read_bag(path: Path) -> dict[str, list]:
    """Every message of the bag by topic, deserialised by rosbags (the bag is readable)."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list] = {}
    with AnyReader([path]) as reader:
        for connection, stamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                (stamp, reader.deserialize(raw, connection.msgtype)))
    return out


def assert_vented(summary: dict, bag: dict[str, list] | None, segments: list[str]) -> None:
    assert summary['final_applied_pressure'] == 0.0, summary
    if bag is None:
        return
    for segment in segments:
        applied = bag[SKIN.segment(segment).pressure_applied]
        assert list(applied[-1][1].data) == [0.0] * 4, f'{segment} was left pressurised'


# A campaign (make campaign, after make test in CI): the README's make demo runs the whole
# two-segment session, about 90 s of make test's wall time, which the rod graph now needs.
@pytest.mark.graph
@pytest.mark.campaign
def test_make_demo_learns_tracks_records_and_reports(graph, tmp_path):
    # The README's command itself, on this graph's domain, its session folder in tmp_path.
    output = tmp_path / 'sessions'
    log = tmp_path / 'make_demo.log'
    with log.open('wb') as sink:
        # make in a process group of its own: on a timeout the whole group gets what Ctrl-C in
        # a terminal sends, so the session make started vents and ends rather than living on
        # (subprocess.run's timeout kills make alone: its session ran on beside the rerun).
        make = subprocess.Popen(
            ['make', '-s', 'demo', f'DEMO_DOMAIN={graph.domain_id}',
             f'DEMO_ARGS=--output {output}'], cwd=REPO, env=graph.env, stdout=sink,
            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
        try:
            code = make.wait(SESSION_TIMEOUT)
        except subprocess.TimeoutExpired:
            stop_group(make)
            raise AssertionError(f'make demo did not end within {SESSION_TIMEOUT:g} s:\n'
                                 + log.read_text(errors='replace')) from None
    out = log.read_text(errors='replace')
    assert code == 0, out
    assert 'session completed' in out and 'learned model' in out and 'tracking' in out
    summary = summary_of(output)
    assert summary['outcome'] == 'completed' and not summary['problems']
    for segment in summary['segments']:
        # Judged against what a gravity-free model should read on the simulated plant.
        assert segment['source'] == 'learned'
        assert abs(segment['bending_stiffness'] / segment['truth'] - 1.0) < 0.10, segment
    tracking = {t['segment']: t for t in summary['tracking']}
    assert set(tracking) == {'seg0', 'seg1'}
    for figures in tracking.values():
        assert figures['controller'] == 'ff_fb'
        assert figures['truth_steady_error'] <= 0.3, figures  # the control issue's bound
    assert Path(summary['report']).is_file() and summary['plots']
    info = subprocess.run([str(executable_path('skin_bag', 'info')), summary['bag']],
                          capture_output=True, text=True, timeout=60, check=False)
    assert info.returncode == 0 and 'Messages:' in info.stdout, info.stdout + info.stderr
    bag = read_bag(Path(summary['bag']))
    assert {SKIN.segment('seg0').curvature, SKIN.segment('seg1').curvature,
            SKIN.segment('seg0').model, DIAGNOSTICS, CLOCK} <= set(bag)
    assert_vented(summary, bag, ['seg0', 'seg1'])
    assert summary['peak_applied_pressure'] <= 25 * PSI


# A campaign too (make campaign, after make test in CI): two whole sessions, one on the firmware
# in simavr, about 70 s of a worker, which make test's 12 minutes no longer had.
@pytest.mark.graph
@pytest.mark.campaign
def test_serial_backend_through_the_firmware_runs_as_the_sim_does(graph, tmp_path):
    # backend serial on the bridge firmware (skin_firmware in simavr, issue 24): learning and
    # ff_fb tracking give what the sim backend gives on the same plant. (The twin, its Python
    # stand-in, meets the driver end to end in test_driver_graph and the process tests.)
    if reason := firmware_missing():
        pytest.skip(reason)
    link = tmp_path / 'skin_tty'
    device = graph.start_python('firmware', '-m', 'skin_sim.avr_bridge', '--link', str(link),
                                '--config', str(DRAGON), '--seed', '7',
                                '--firmware-dir', str(FIRMWARE_BUILD))
    device.wait_for_output('/dev/pts/')
    results = {}
    for backend in ('serial', 'sim'):
        extra = ['--backend', backend] + (['--port', str(link)] if backend == 'serial' else [])
        if backend == 'sim':  # and the live view beside it (session --view), on free ports
            extra += ['--view', '-p', 'viz.web_port=0', '-p', 'viz.grpc_port=0']
        process, output = start_session(graph, tmp_path / backend, str(DRAGON),
                                        *[a for o in SHORT for a in ('-p', o)], *extra,
                                        name=f'session_{backend}')
        code = finish(graph, process)
        assert code == 0, process.stdout() + process.stderr()
        results[backend] = summary_of(output)
    assert re.search(r'^> live view: open in a browser http://127\.0\.0\.1:\d+/\?url=\S+$',
                     process.stdout(), re.M), process.stdout()
    serial, sim = results['serial'], results['sim']
    assert serial['backend'] == 'serial' and serial['outcome'] == 'completed'
    (learned_serial,), (learned_sim,) = serial['segments'], sim['segments']
    # The same plant behind the wire: the same stiffness within the two runs' noise.
    assert learned_serial['bending_stiffness'] == pytest.approx(
        learned_sim['bending_stiffness'], rel=0.05)
    assert learned_serial['radius'] == pytest.approx(learned_sim['radius'], rel=0.02)
    # ff_fb on the staircase: every step settles, and the steady error (on the estimate: a
    # serial device knows no truth) is within the control issue's 0.3 1/m, as on sim.
    # Measured here: firmware 0.047, sim 0.038 1/m; 4 of 4 steps settled each.
    (tracked,), (tracked_sim,) = serial['tracking'], sim['tracking']
    assert tracked['controller'] == tracked_sim['controller'] == 'ff_fb', tracked
    assert tracked['settled'] == tracked['steps'] == tracked_sim['steps'] > 0, tracked
    assert tracked['steady_error'] <= 0.3 and tracked_sim['steady_error'] <= 0.3, (
        tracked, tracked_sim)
    assert_vented(serial, None, ['seg0'])


@pytest.mark.graph
def test_a_device_that_never_answers_ends_the_session_with_nothing_pressurised(graph, tmp_path):
    controller, terminal = os.openpty()  # a port with nobody behind it: nothing ever answers
    port = os.ttyname(terminal)
    try:
        process, output = start_session(graph, tmp_path, str(DRAGON), '--no-record',
                                        '--backend', 'serial', '--port', port,
                                        '-p', 'device_timeout=2.0')
        code = finish(graph, process)
    finally:
        os.close(controller)
        os.close(terminal)
    out = process.stdout()
    assert code == 1, out
    summary = summary_of(output)
    assert summary['outcome'] == 'failed' and 'never answered' in summary['reason']
    assert f'serial port {port}' in summary['reason']
    assert summary['peak_applied_pressure'] == 0.0  # nothing was ever sent above vent
    assert 'Traceback' not in out + process.stderr()


def child_process(pid: int, executable: str) -> int:
    """The pid of the child of ``pid`` running ``executable`` (from /proc)."""
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:
            listed = (task / 'children').read_text().split()
        except FileNotFoundError:
            continue  # a thread that ended while the tasks were listed
        for child in listed:
            command = Path(f'/proc/{child}/cmdline').read_bytes().split(b'\0')
            # A Python executable runs as `python <script>`: look at both.
            if any(part.endswith(f'/{executable}'.encode()) for part in command[:2]):
                return int(child)
    raise AssertionError(f'no {executable} under process {pid}')


@pytest.mark.graph
def test_a_node_that_dies_stops_the_session_with_its_reason_and_a_readable_bag(graph, tmp_path):
    process, output = start_session(graph, tmp_path, str(DRAGON),
                                    *[a for o in SHORT for a in ('-p', o)])
    process.wait_for_output('tracking', timeout=120.0)
    os.kill(child_process(process.pid, 'estimator'), signal.SIGKILL)
    code = finish(graph, process, timeout=60.0)
    out = process.stdout()
    assert code == 1, out + process.stderr()
    summary = summary_of(output)
    assert summary['outcome'] == 'failed'
    assert summary['reason'].startswith('seg0/estimator killed by signal SIGKILL'), summary
    bag = read_bag(Path(summary['bag']))
    assert_vented(summary, bag, ['seg0'])
    assert 'Traceback' not in out + process.stderr()


@pytest.mark.graph
@pytest.mark.parametrize('during', ['learning', 'tracking'])
def test_ctrl_c_vents_closes_the_bag_and_exits_0(graph, tmp_path, during, reliability):
    process, output = start_session(graph, tmp_path, str(DRAGON),
                                    *[a for o in SHORT for a in ('-p', o)])
    # The per-step lines come while the learner holds a pressure; the tracking line as the
    # reference starts: a SIGINT at either lands with actuators pressurised.
    process.wait_for_output('step 2/4' if during == 'learning' else 'tracking', timeout=120.0)
    process.send_signal(signal.SIGINT)
    code = finish(graph, process, timeout=60.0)
    out = process.stdout()
    assert code == 0, out + process.stderr()
    assert 'session interrupted' in out and 'Traceback' not in out + process.stderr()
    summary = summary_of(output)
    assert summary['outcome'] == 'interrupted'
    bag = read_bag(Path(summary['bag']))
    assert_vented(summary, bag, ['seg0'])
    assert summary['peak_applied_pressure'] > 10 * PSI  # it was pressurised when stopped
    reliability.row('shutdown', f'SIGINT (Ctrl-C) to a session while {during} (pressurised)',
                    'exit 0, no traceback, "session interrupted", the bag readable',
                    summary['final_applied_pressure'] / PSI, 'psi at the end', 0.0)


# Campaigns (make campaign, after make test in CI): whole sessions, which make test's 12 minutes
# have no room for; one per compose mode of issue 27, and a fault in each.
@pytest.mark.graph
@pytest.mark.campaign
@pytest.mark.parametrize('mode', ['per_segment', 'all'])
def test_a_composed_session_learns_tracks_and_records_as_separate_processes_do(graph, tmp_path,
                                                                             mode):
    process, output = start_session(graph, tmp_path, str(DRAGON),
                                    *[a for o in [*SHORT, f'compose={mode}'] for a in ('-p', o)])
    code = finish(graph, process)
    out = process.stdout() + process.stderr()
    assert code == 0, out
    summary = summary_of(output)
    assert summary['outcome'] == 'completed' and not summary['problems'], summary
    rows = json.loads((Path(summary['logs']) / 'processes.json').read_text())
    containers = [r for r in rows if r['kind'] == 'container']
    assert len(containers) == 1 and all(r['exit_code'] == 0 for r in rows), rows
    if mode == 'all':
        assert [r['kind'] for r in rows] == ['recorder', 'container'], rows
    (segment,) = summary['segments']
    assert abs(segment['bending_stiffness'] / segment['truth'] - 1.0) <= 0.10, segment
    (tracked,) = summary['tracking']
    assert tracked['settled'] == tracked['steps'] > 0 and tracked['steady_error'] <= 0.3
    assert tracked['latency_p99'] > 0.0, tracked
    assert_vented(summary, read_bag(Path(summary['bag'])), ['seg0'])


@pytest.mark.graph
@pytest.mark.campaign
@pytest.mark.parametrize('mode', ['per_segment', 'all'])
def test_a_composed_session_whose_container_dies_stops_with_its_reason(graph, tmp_path, mode):
    process, output = start_session(graph, tmp_path, str(DRAGON),
                                    *[a for o in [*SHORT, f'compose={mode}'] for a in ('-p', o)])
    process.wait_for_output('tracking', timeout=120.0)
    os.kill(child_process(process.pid, 'container'), signal.SIGKILL)
    code = finish(graph, process, timeout=60.0)
    out = process.stdout()
    assert code == 1, out + process.stderr()
    summary = summary_of(output)
    label = 'seg0/container' if mode == 'per_segment' else 'container'
    assert summary['reason'].startswith(f'{label} killed by signal SIGKILL'), summary
    # Separate processes or not, nothing is left pressurised: per segment the driver vents on
    # its watchdog; with everything in one process the driver went with it, and the plant
    # with it: the recorder's bag ends where the container died.
    bag = read_bag(Path(summary['bag']))
    if mode == 'per_segment':
        assert_vented(summary, bag, ['seg0'])
    assert 'Traceback' not in out + process.stderr()
