"""
The graph split over a network (issue 25): two namespace hosts joined by a veth pair, DDS on the
project's LAN profile, and the faults of a LAN between them (skin_testing.netns).

The driver runs on the "robot" host, a probe on the "base" host; every namespace the test made is
gone afterwards, also when it fails.
"""

from __future__ import annotations

from collections.abc import Iterator
import os
from pathlib import Path
import subprocess
import sys
import threading
import time

import pytest

from skin_testing.graph import executable_path
from skin_testing.netns import LAN_PROFILE, leftovers, split_hosts, SplitHosts, unavailable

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
        peak = max(max(v) for _, v in applied_at(lines))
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
