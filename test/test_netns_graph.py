"""
The graph split over a network (issue 25): two namespace hosts joined by a veth pair, DDS on the
project's LAN profile, and the faults of a LAN between them (skin_testing.netns).

The driver runs on the "robot" host, a probe on the "base" host; every namespace the test made is
gone afterwards, also when it fails.
"""

from __future__ import annotations

from collections.abc import Iterator
import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from skin_model.units import PSI
from skin_testing.graph import executable_path
from skin_testing.netns import LAN_PROFILE, leftovers, split_hosts, SplitHosts, unavailable
from skin_testing.wire import Faults
from skin_testing.workspace import REPO

pytestmark = [pytest.mark.network,
              pytest.mark.skipif(bool(unavailable()), reason=unavailable() or '')]

TOPIC = '/skin/seg0/sensors/raw'
RATE = 100.0  # Hz, the driver's default


class Probe:
    """The counting probe on the base host (skin_testing.netns_probe), read line by line."""

    def __init__(self, hosts: SplitHosts, env: dict[str, str], log: Path) -> None:
        self.popen = subprocess.Popen(
            hosts.base.wrap([sys.executable, '-m', 'skin_testing.netns_probe', 'count', TOPIC]),
            env=env,
            stdout=subprocess.PIPE, stderr=log.open('wb'), text=True)
        self.samples: list[tuple[float, int]] = []

    def read_until(self, done, timeout: float) -> bool:
        """Take the probe's lines until ``done(samples)`` or ``timeout`` s."""
        assert self.popen.stdout is not None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            line = self.popen.stdout.readline()
            if not line:
                return False
            stamp, count = line.split()
            self.samples.append((float(stamp), int(count)))
            if done(self.samples):
                return True
        return False

    def rate(self, seconds: float) -> float:
        """Messages per second over the next ``seconds``."""
        start = len(self.samples)
        self.read_until(lambda s: s[-1][0] - s[start][0] >= seconds if len(s) > start else False,
                        seconds + 5.0)
        (t0, n0), (t1, n1) = self.samples[start], self.samples[-1]
        return (n1 - n0) / (t1 - t0)

    def close(self) -> None:
        self.popen.terminate()
        self.popen.wait(10)


@pytest.fixture
def hosts(tmp_path) -> Iterator[SplitHosts]:
    with split_hosts() as made:
        yield made
    assert not [name for name in leftovers() if name.startswith(made.robot.name.split('-')[0])]


def test_the_lan_profile_carries_the_driver_across_loss_and_a_partition(hosts, tmp_path):
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(LAN_PROFILE),
               ROS_DOMAIN_ID=str(60 + os.getpid() % 40))
    driver = subprocess.Popen(hosts.robot.wrap([str(executable_path('skin_driver', 'driver'))]),
                              env=env, stdout=subprocess.DEVNULL,
                              stderr=(tmp_path / 'driver.stderr').open('wb'))
    probe = Probe(hosts, env, tmp_path / 'probe.stderr')
    try:
        # Discovery across the link, multicast on eth0 only: the stream arrives at its rate.
        assert probe.read_until(lambda s: s[-1][1] > 50, 20.0), 'nothing crossed the link'
        clean = probe.rate(2.0)
        assert clean > 0.9 * RATE, clean
        # 20 % loss on what the robot sends: sensors/raw is reliable, so repairs keep it coming.
        hosts.loss(hosts.robot, 20)
        lossy = probe.rate(2.0)
        assert lossy > 0.8 * RATE, lossy
        hosts.loss(hosts.robot, 0)
        # A 3 s partition: nothing crosses; then the link returns and so does the stream, with
        # no process restarted.
        hosts.partition()
        cut = time.time()
        probe.read_until(lambda s: s[-1][0] > cut + 3.0, 10.0)
        during = [n for t, n in probe.samples if cut + 0.5 <= t <= cut + 3.0]
        assert during and during[-1] == during[0], f'messages crossed a cut link: {during}'
        hosts.heal()
        healed = time.time()
        assert probe.read_until(lambda s: s[-1][1] > during[-1] + 50, 20.0), \
            'the stream did not come back after the partition'
        back = next(t for t, n in probe.samples if t >= healed and n > during[-1]) - healed
        print(f'clean {clean:.1f} Hz, 20 % loss {lossy:.1f} Hz, back {back:.2f} s after the heal')
        assert driver.poll() is None, 'the driver exited'
    finally:
        probe.close()
        driver.terminate()
        assert driver.wait(10) == 0, (tmp_path / 'driver.stderr').read_text()


COMMAND = '/skin/seg0/pressure/command'
APPLIED = '/skin/seg0/pressure/applied'
TARGET = [0.0, 0.0, 0.0, 137895.0]  # Pa (20 psi) on a4
COMMAND_TIMEOUT = 0.5  # s, the driver's default
MAX_PRESSURE = 172369.0  # Pa, the packaged experiment's 25 psi


class Lines:
    """A process's stdout lines, gathered by a thread as they come (time, words)."""

    def __init__(self, popen: subprocess.Popen) -> None:
        self.popen = popen
        self.lines: list[list[str]] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            self.lines.append(line.split())

    def wait(self, done, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if done(list(self.lines)):
                return True
            # Another process's output, read by the thread above: nothing to wait on but it.
            time.sleep(0.02)
        return done(list(self.lines))


def applied_at(lines, since: float = 0.0):
    """(time, values) of every pressure/applied the robot host received after ``since``."""
    return [(float(w[1]), [float(v) for v in w[2:]]) for w in lines
            if w[0] == APPLIED and float(w[1]) >= since]


def test_a_partition_while_actuating_vents_within_the_command_timeout(hosts, tmp_path,
                                                                      reliability):
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(LAN_PROFILE),
               ROS_DOMAIN_ID=str(60 + os.getpid() % 40))
    python = [sys.executable, '-m', 'skin_testing.netns_probe']
    started = []

    def start(host, command, name):
        popen = subprocess.Popen(host.wrap(command), env=env, stdout=subprocess.PIPE, text=True,
                                 stderr=(tmp_path / f'{name}.stderr').open('wb'))
        started.append(popen)
        return popen

    try:
        driver = start(hosts.robot, [str(executable_path('skin_driver', 'driver'))], 'driver')
        # The robot host sees which commands crossed and what the driver applied.
        robot = Lines(start(hosts.robot, [*python, 'record', COMMAND, APPLIED], 'recorder'))
        start(hosts.base, [*python, 'publish', COMMAND, '10', ','.join(map(str, TARGET))],
              'commander')
        assert robot.wait(lambda ls: any(v == TARGET for _, v in applied_at(ls)), 30.0), \
            'the commands never reached the driver across the link'
        hosts.partition()
        cut = time.time()
        robot.wait(lambda ls: False, 3.0)  # the partition's length is the stimulus
        # Stamped before the link comes up: what arrives from then on crossed the healed link.
        healed = time.time()
        hosts.heal()
        assert robot.wait(lambda ls: any(v == TARGET for _, v in applied_at(ls, healed)), 20.0), \
            'commands did not resume after the link came back'
        back = next(t for t, v in applied_at(robot.lines, healed) if v == TARGET) - healed
        lines = list(robot.lines)
        # What the robot host saw, for a failure's post-mortem.
        (tmp_path / 'robot_host.txt').write_text('\n'.join(' '.join(w) for w in lines))
        crossed = [float(w[1]) for w in lines if w[0] == COMMAND and float(w[1]) < healed]
        last = max(crossed)
        # The vent: the first applied zeros after the driver took that last command (its
        # first cycles after the command may still show what it had before).
        after = applied_at(lines, last)
        took = next(i for i, (_, v) in enumerate(after) if v == TARGET)
        vented = next(t for t, v in after[took:] if not any(v))
        delay = vented - last
        # Every set point that reached the driver and every pressure it applied.
        peak = max(max(float(v) for v in w[2:]) for w in lines if w[0] in (COMMAND, APPLIED))
        print(f'cut at +{cut - last:.3f} s after the last command that crossed; vented '
              f'{delay:.3f} s after it; back {back:.2f} s after the heal; peak {peak:.0f} Pa')
        assert delay <= COMMAND_TIMEOUT + 0.1, delay
        assert peak <= MAX_PRESSURE, peak
        assert driver.poll() is None, 'the driver exited'
        reliability.row('network', 'a 3 s partition while actuating (driver on the robot host, '
                        'commands from the base host)', 'the driver vents on its command '
                        'watchdog, from the last command that crossed (bound: command_timeout + '
                        '0.1 s); commands resume after the heal, no restart', delay, 's',
                        COMMAND_TIMEOUT + 0.1)
    finally:
        for popen in reversed(started):
            popen.terminate()
        for popen in started:
            popen.wait(10)


# --- a session on the base host, its driver on the robot host -----------------------------------

DRAGON = REPO / 'skin_bringup' / 'config' / 'paper' / 'dragon.yaml'
#: The shortest session that still learns, tracks and records (as test_session_graph's).
SHORT = ['control=[{name: ff_fb, mode: ff_fb}]', 'learn.actuators=[1, 4]',
         f'learn.pressures=[{15 * PSI:.0f}, {22 * PSI:.0f}]', 'reference.dwell=1.5',
         'reference.axes=[x]']
#: The single-host bounds: learning within 10 % of the plant's K_b (the stiffness graph tests),
#: ff_fb's steady error on the staircase within the control issue's 0.3 1/m, every step settled.
STIFFNESS_BOUND = 0.10
STEADY_BOUND = 0.3
SESSION_TIMEOUT = 400.0  # s, a hang guard: the session runs on the plant's /clock


def lan_env() -> dict[str, str]:
    return dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(LAN_PROFILE),
                ROS_DOMAIN_ID=str(60 + os.getpid() % 40))


def remote_driver(hosts: SplitHosts, tmp_path: Path, env: dict[str, str]) -> subprocess.Popen:
    """Start on the robot host the driver the session would have started itself (its plan)."""
    from skin_bringup.processes import write_parameters
    from skin_bringup.session.session_plan import plan
    from skin_bringup.session_config import load_session

    (launch,) = [launch for kind, launch in plan(load_session(DRAGON, SHORT), None)
                 if kind == 'driver']
    command = launch.command(write_parameters(tmp_path / 'driver.yaml', launch.parameters))
    return subprocess.Popen(hosts.robot.wrap(command), env=env, stdout=subprocess.DEVNULL,
                            stderr=(tmp_path / 'driver.stderr').open('wb'))


def run_session(hosts: SplitHosts, tmp_path: Path, env: dict[str, str], *extra: str,
                on_line=None) -> tuple[int, str, dict]:
    """
    Run the session on the base host with --remote-driver; its exit code, output, summary.

    ``on_line`` sees each line of its output as it comes (to act at a step of the session).
    """
    output = tmp_path / 'sessions'
    command = [str(executable_path('skin_bringup', 'session')), str(DRAGON),
               *[a for o in SHORT for a in ('-p', o)], '--remote-driver', '--output',
               str(output), *extra]
    popen = subprocess.Popen(hosts.base.wrap(command), env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True, stdin=subprocess.DEVNULL)
    lines: list[str] = []
    timer = threading.Timer(SESSION_TIMEOUT, popen.kill)  # a hang guard
    timer.start()
    try:
        assert popen.stdout is not None
        for line in popen.stdout:
            lines.append(line)
            if on_line is not None:
                on_line(line)
        code = popen.wait()
    finally:
        timer.cancel()
        if popen.poll() is None:
            popen.kill()
            popen.wait()
    folders = [p for p in output.iterdir() if p.is_dir()] if output.is_dir() else []
    summary = json.loads((folders[0] / 'summary.json').read_text()) if folders else {}
    return code, ''.join(lines), summary


def recorded_everything(summary: dict) -> tuple[int, int, int]:
    """
    What the recorder said it wrote and dropped (its closing line), and the bag's own count.

    Both from the session folder on the base host; rosbags reads the bag (it is readable).
    """
    from rosbags.highlevel import AnyReader

    folder = Path(summary['folder'])
    logs = '\n'.join(p.read_text() for p in (folder / 'logs').glob('recorder*'))
    match = re.search(r'closed \S+: (\d+) messages on \d+ topics, (\d+) dropped', logs)
    assert match, f'the recorder did not close its bag: {logs[-800:]}'
    with AnyReader([folder / 'bag']) as reader:
        in_bag = sum(1 for _ in reader.messages())
    return int(match.group(1)), in_bag, int(match.group(2))


@pytest.fixture
def wired(tmp_path) -> Iterator[SplitHosts]:
    """The two hosts joined through the wire namespace (user-space netem), always removed."""
    with split_hosts(wire=True, seed=25) as made:
        yield made
    assert not [name for name in leftovers() if name.startswith(made.robot.name.split('-')[0])]


@pytest.mark.parametrize(('link', 'faults'), [
    ('clean', Faults()),
    ('5 ms +/- 2 ms delay, 1 % loss', Faults(delay=5.0, jitter=2.0, loss=1.0)),
    ('10 ms +/- 5 ms delay, 5 % reordered, 2 % duplicated',
     Faults(delay=10.0, jitter=5.0, reorder=5.0, duplicate=2.0)),
])
def test_a_session_across_the_link_learns_and_tracks_within_the_single_host_bounds(
        wired, tmp_path, link, faults, reliability):
    env = lan_env()
    wired.faults('both', faults)
    driver = remote_driver(wired, tmp_path, env)
    try:
        code, out, summary = run_session(wired, tmp_path, env)
        assert code == 0, out
        assert summary['outcome'] == 'completed', summary
        (segment,) = summary['segments']
        error = abs(segment['bending_stiffness'] / segment['truth'] - 1.0)
        (tracked,) = summary['tracking']
        written, in_bag, dropped = recorded_everything(summary)
        carried = wired.wire_stats()
        print(f'{link}: K_b {error:.1%} from the truth, steady error '
              f'{tracked["steady_error"]:.3f} 1/m, {tracked["settled"]}/{tracked["steps"]} '
              f'settled; bag {in_bag} of {written} written, {dropped} dropped; wire {carried}')
        assert error <= STIFFNESS_BOUND, segment
        assert tracked['settled'] == tracked['steps'] > 0, tracked
        assert tracked['steady_error'] <= STEADY_BOUND, tracked
        # Every message the recorder acknowledged is in the bag; what it missed it counted.
        assert in_bag == written, (in_bag, written)
        assert summary['peak_applied_pressure'] <= MAX_PRESSURE, summary
        assert driver.poll() is None, 'the driver exited'
        reliability.row('network', f'a session on the base host, its driver on the robot host, '
                        f'{link}', f'learns K_b within 10 % and tracks ff_fb within the single-'
                        f'host bounds ({tracked["settled"]}/{tracked["steps"]} steps settled); '
                        f'the bag holds all {written} messages the recorder wrote ({dropped} '
                        'counted dropped)', tracked['steady_error'], '1/m', STEADY_BOUND)
    finally:
        driver.terminate()
        driver.wait(10)


def bag_peaks(summary: dict) -> tuple[float, float]:
    """The highest pressure commanded and applied in the session's bag, Pa."""
    from rosbags.highlevel import AnyReader

    peaks = {'command': 0.0, 'applied': 0.0}
    with AnyReader([Path(summary['folder']) / 'bag']) as reader:
        wanted = [c for c in reader.connections
                  if c.topic.endswith(('/pressure/command', '/pressure/applied'))]
        for connection, _, raw in reader.messages(connections=wanted):
            kind = connection.topic.rsplit('/', 1)[1]
            values = reader.deserialize(raw, connection.msgtype).data
            peaks[kind] = max(peaks[kind], float(max(values, default=0.0)))
    return peaks['command'], peaks['applied']


def test_a_session_across_a_bad_link_tracks_or_disables_and_never_exceeds_max_pressure(
        wired, tmp_path, reliability):
    env = lan_env()
    driver = remote_driver(wired, tmp_path, env)
    bad = Faults(delay=50.0, loss=20.0)

    def degrade(line: str) -> None:
        # Learnt on a clean link; the link goes bad as tracking starts, the controller on it.
        if ' tracking ' in line and 'of references' in line:
            wired.faults('both', bad)

    try:
        code, out, summary = run_session(wired, tmp_path, env, on_line=degrade)
        carried = wired.wire_stats()
        assert carried['robot']['delay'] == bad.delay, f'tracking never started: {out}'
        command, applied = bag_peaks(summary)
        peak = max(command, applied, summary.get('peak_applied_pressure', 0.0))
        print(f'20 % loss, 50 ms: exit {code}, {summary["outcome"]}: {summary.get("reason")}; '
              f'peak {peak:.0f} Pa; wire {carried}')
        assert peak <= MAX_PRESSURE, (command, applied, summary)
        if code == 0:
            # Still tracking: within the single-host bounds.
            (tracked,) = summary['tracking']
            assert tracked['settled'] == tracked['steps'] > 0, tracked
            assert tracked['steady_error'] <= STEADY_BOUND, tracked
            outcome = (f'still tracks within the single-host bounds (steady error '
                       f'{tracked["steady_error"]:.3f} 1/m)')
        else:
            # Or the controller disabled itself and said why on /diagnostics, which the session
            # reports; nothing else is an acceptable end.
            assert 'stopped controlling: disabled: ' in summary['reason'], summary
            outcome = f'the controller disabled itself: {summary["reason"]}'
        assert driver.poll() is None, 'the driver exited'
        reliability.row('network', 'a session across a link with 20 % loss and 50 ms delay',
                        f'{outcome}; never above max_pressure', peak, 'Pa', MAX_PRESSURE)
    finally:
        driver.terminate()
        driver.wait(10)


def test_a_session_whose_remote_driver_is_unreachable_says_so_and_starts_nothing_else(
        wired, tmp_path):
    env = lan_env()
    wired.wire_partition(True)  # the robot host is there, its driver cannot be reached
    driver = remote_driver(wired, tmp_path, env)
    try:
        code, out, summary = run_session(wired, tmp_path, env, '-p', 'startup_timeout=5')
        assert code == 1, out
        assert 'the remote driver /skin/driver is unreachable' in out, out
        assert 'ROS_DOMAIN_ID=' in out and 'LAN profile' in out, out
        assert summary['outcome'] == 'failed', summary
    finally:
        driver.terminate()
        driver.wait(10)


class Control:
    """The control probe on the base host (netns_probe control): its lines, and enable."""

    def __init__(self, hosts: SplitHosts, env: dict[str, str], log: Path, spec) -> None:
        command = [sys.executable, '-m', 'skin_testing.netns_probe', 'control', 'skin', 'seg0',
                   'ff_fb', str(spec.radius), str(spec.length), str(spec.bending_stiffness),
                   str(KAPPA)]
        self.popen = subprocess.Popen(hosts.base.wrap(command), env=env, stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, stderr=log.open('wb'), text=True)
        self.lines = Lines(self.popen)

    def enable(self, timeout: float) -> float:
        """Ask until the controller says it is enabled; return when (wall time)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            asked = len(self.lines.lines)
            self.popen.stdin.write('enable\n')
            self.popen.stdin.flush()
            self.lines.wait(lambda ls, n=asked: any(w[0] == 'enable' for w in ls[n:]), 3.0)
            answer = next((w for w in self.lines.lines[asked:] if w[0] == 'enable'), None)
            if answer is not None and answer[2] == 'true':
                return float(answer[1])
        raise AssertionError(f'the controller never enabled: {self.lines.lines[-5:]}')

    def since(self, kind: str, after: float) -> list[list[str]]:
        return [w for w in self.lines.lines if w[0] == kind and float(w[1]) >= after]


KAPPA = 2.0  # 1/m about x: well inside what max_pressure bends the dragon segment to


def test_a_partition_while_tracking_disables_the_controller_and_a_new_enable_resumes(
        wired, tmp_path, reliability):
    from rosbags.highlevel import AnyReader

    from skin_model.config import load_experiment

    env = lan_env()
    spec = load_experiment(DRAGON).segments[0]
    started = []

    def start(host, command, name, **kwargs):
        popen = subprocess.Popen(host.wrap(command), env=env, text=True,
                                 stderr=(tmp_path / f'{name}.stderr').open('wb'), **kwargs)
        started.append(popen)
        return popen

    node = [str(executable_path('skin_driver', 'driver')), '--ros-args', '-p',
            f'config:={DRAGON}', '-p', 'backend:=sim', '-p', 'seed:=7']
    python = [sys.executable, '-m', 'skin_testing.netns_probe']
    bag = tmp_path / 'bag'
    base: dict[str, subprocess.Popen] = {}
    try:
        start(wired.robot, node, 'driver', stdout=subprocess.DEVNULL)
        robot = Lines(start(wired.robot, [*python, 'record', COMMAND, APPLIED], 'robot_record',
                            stdout=subprocess.PIPE))
        for package, executable, extra in (
                ('skin_estimation', 'estimator', ['-r', '__ns:=/skin/seg0']),
                ('skin_control', 'controller', ['-r', '__ns:=/skin/seg0', '-r', '__node:=ff_fb',
                                                '-p', 'mode:=ff_fb']),
                ('skin_bag', 'record', ['-r', '__ns:=/skin', '-p', f'output:={bag}'])):
            base[executable] = start(
                wired.base, [str(executable_path(package, executable)), '--ros-args', '-p',
                             f'config:={DRAGON}', *extra], executable, stdout=subprocess.DEVNULL)
        control = Control(wired, env, tmp_path / 'control.stderr', spec)
        started.append(control.popen)
        control.enable(60.0)
        # Tracking at pressure: the robot host receives the controller's commands.
        assert robot.wait(lambda ls: any(max(v) > 10_000.0 for _, v in applied_at(ls)), 20.0), \
            'the controller never pressurised the segment'
        robot.wait(lambda ls: False, 2.0)
        wired.partition()
        cut = time.time()
        # The driver vents on its watchdog; on the base host the owner's lease lapses (1 s) and
        # the controller disables itself, saying why.
        assert control.lines.wait(lambda ls: any(w[2] == '0' for w in control.since('owner', cut)),
                                  5.0), 'the owner lease did not lapse on the base host'
        assert control.lines.wait(lambda ls: any(
            w[3] == 'false' and w[4] == 'disabled:' for w in control.since('status', cut)),
            5.0), f'the controller did not disable itself: {control.lines.lines[-6:]}'
        control.lines.wait(lambda ls: False, max(0.0, cut + 3.0 - time.time()))
        healed = time.time()
        wired.heal()
        # Discovery recovers: the owner is alive again on the base host; a new enable (no
        # process restarted) resumes control: commands cross again.
        assert control.lines.wait(lambda ls: any(w[2] == '1' for w in control.since(
            'owner', healed)), 20.0), 'the owner did not come back after the heal'
        enabled = control.enable(20.0)

        def resumed(ls) -> list[float]:
            # Commands that crossed after the new enable, pressurising (the disabled controller
            # vented with zeros until its release reached the driver).
            return [float(w[1]) for w in ls if w[0] == COMMAND and float(w[1]) > enabled
                    and any(float(v) > 0.0 for v in w[2:])]

        # Tracking again for a second, the recorder taking it all in.
        assert robot.wait(lambda ls: len(resumed(ls)) >= 2 and resumed(ls)[-1] >
                          resumed(ls)[0] + 1.0, 15.0), 'no tracking after the new enable'
        back = resumed(robot.lines)[0] - healed
        lines = list(robot.lines)
        (tmp_path / 'robot_host.txt').write_text('\n'.join(' '.join(w) for w in lines))
        last = max(float(w[1]) for w in lines if w[0] == COMMAND and float(w[1]) < healed)
        after = applied_at(lines, last)
        vented = next(t for t, v in after if not any(v))
        delay = vented - last
        # Every set point that reached the driver and every pressure it applied.
        peak = max(max(float(v) for v in w[2:]) for w in lines if w[0] in (COMMAND, APPLIED))
        disabled = next(w for w in control.since('status', cut) if w[3] == 'false')
        lapse = next(float(w[1]) for w in control.since('owner', cut) if w[2] == '0') - last
        alive = [p.poll() for p in started]
        print(f'vented {delay:.3f} s after the last command that crossed; owner lease lapsed '
              f'{lapse:.2f} s after it; controller: {" ".join(disabled[4:])}; enabled again '
              f'{enabled - healed:.2f} s after the heal, commanding {back:.2f} s after it; '
              f'peak {peak:.0f} Pa')
        assert alive == [None] * len(started), f'a process exited: {alive}'
        assert delay <= COMMAND_TIMEOUT + 0.1, delay
        assert peak <= MAX_PRESSURE, peak
    finally:
        # Everything else first, the recorder after it, as the session stops its nodes.
        recorder = base.get('record')
        for group in ([p for p in started if p is not recorder], [recorder] if recorder else []):
            for popen in group:
                popen.send_signal(signal.SIGINT)
            for popen in group:
                popen.wait(15)
    # The recorder, stopped at the end, left a readable bag with the commands on both sides of
    # the partition.
    with AnyReader([bag]) as reader:
        commands = [stamp * 1e-9 for connection, stamp, _ in reader.messages()
                    if connection.topic == COMMAND]
    assert any(t < cut for t in commands) and any(t > healed for t in commands), (
        len(commands))
    reliability.row('network', 'a 3 s partition while tracking (controller, estimator and '
                    'recorder on the base host)', f'the driver vents on its watchdog; the owner '
                    f'lease lapses on the base host ({lapse:.2f} s) and the controller disables '
                    'itself; after the heal a new enable resumes control, no restart; the bag '
                    'is readable', delay, 's', COMMAND_TIMEOUT + 0.1)
