"""The control loop across a link: sample to command back on the robot host, split over one host.

Issue 25. Two namespace hosts joined by a veth pair (skin_testing.netns, no delay added), DDS on
the project's LAN profile in both. The chain is the driver (sim backend, 100 Hz) with its
plant, the estimator and the ff_fb controller at 100 Hz; a probe on the robot host times each
sample from the driver's stamp to the arrival there of the command computed from it (netns_probe
loop). The
split graph has the estimator and the controller on the base host, so a sample crosses the link
to the estimator and its command crosses back; the same chain on one host runs all of it on the
robot host, with the same profile. Windows alternate (split, one, one, split, ...) so the
machine's drift lands on both. Needs root (ip netns); prints why not otherwise.
"""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys
import time

from figures import exit_status, report
import numpy as np

from skin_model.config import load_experiment
from skin_ros.names import CONTROLLER_ERROR, RobotNames
from skin_testing.graph import executable_path
from skin_testing.netns import LAN_PROFILE, split_hosts, SplitHosts, unavailable

HERE = Path(__file__).resolve().parent
DRAGON = HERE.parent / 'skin_bringup' / 'config' / 'paper' / 'dragon.yaml'
SEG = RobotNames('skin').segment('seg0')
KAPPA = 2.0  # 1/m, the constant reference
RATE = 100.0  # Hz, the controller's (as bench_control's latency chain): a command per sample
WINDOW = 10.0  # s per window
ROUNDS = 2
SETTLE = 3.0  # s after the first command before a window starts


def window(hosts: SplitHosts, split: bool, index: int) -> list[float]:
    """One window of the chain; the latencies (s) the robot host's probe measured."""
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(LAN_PROFILE),
               ROS_DOMAIN_ID=str(60 + (os.getpid() + index) % 40))
    spec = load_experiment(DRAGON).segments[0]
    far = hosts.base if split else hosts.robot
    python = [sys.executable, '-m', 'skin_testing.netns_probe']
    started: list[subprocess.Popen] = []

    def start(host, command, **kwargs) -> subprocess.Popen:
        popen = subprocess.Popen(host.wrap(command), env=env, text=True,
                                 stderr=subprocess.DEVNULL, **kwargs)
        started.append(popen)
        return popen

    def node(package: str, executable: str, *extra: str) -> list[str]:
        return [str(executable_path(package, executable)), '--ros-args', '-p',
                f'config:={DRAGON}', *extra]

    try:
        start(hosts.robot, node('skin_driver', 'driver', '-p', 'backend:=sim', '-p', 'seed:=7'),
              stdout=subprocess.DEVNULL)
        start(far, node('skin_estimation', 'estimator', '-r', f'__ns:={SEG.namespace}'),
              stdout=subprocess.DEVNULL)
        start(far, node('skin_control', 'controller', '-r', f'__ns:={SEG.namespace}', '-r',
                        '__node:=ff_fb', '-p', 'mode:=ff_fb', '-p', f'rate:={RATE}'),
              stdout=subprocess.DEVNULL)
        control = start(far, [*python, 'control', 'skin', 'seg0', 'ff_fb', str(spec.radius),
                              str(spec.length), str(spec.bending_stiffness), str(KAPPA)],
                        stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        loop = start(hosts.robot, [*python, 'loop', SEG.pressure_command,
                                   SEG.controller(CONTROLLER_ERROR, 'ff_fb')],
                     stdout=subprocess.PIPE)
        assert control.stdin is not None and control.stdout is not None
        assert loop.stdout is not None
        deadline = time.monotonic() + 60.0
        enabled = False
        while not enabled:
            if time.monotonic() > deadline:
                raise RuntimeError('the controller never enabled')
            control.stdin.write('enable\n')
            control.stdin.flush()
            line = control.stdout.readline()
            while line and not line.startswith('enable'):  # status and owner lines
                line = control.stdout.readline()
            enabled = line.split()[2] == 'true'
            if not enabled:
                time.sleep(0.5)  # refused (no curvature yet): ask again, as a user would
        latencies: list[float] = []
        start_at = time.monotonic() + SETTLE
        while time.monotonic() < start_at + WINDOW:
            words = loop.stdout.readline().split()
            if words and words[0] == 'loop' and time.monotonic() >= start_at:
                value = float(words[1])
                if np.isfinite(value):
                    latencies.append(value)
        return latencies
    finally:
        for popen in started:
            popen.terminate()
        for popen in started:
            popen.wait(15)


def main() -> int:
    reason = unavailable()
    if reason is not None:
        print(f'network: skipped ({reason})')
        return 0
    runs: dict[bool, list[float]] = {True: [], False: []}
    with split_hosts() as hosts:
        for index in range(ROUNDS):
            for split in ((True, False) if index % 2 == 0 else (False, True)):
                runs[split] += window(hosts, split, index)

    def percentiles(values: list[float]) -> tuple[float, float]:
        ms = np.array(values) * 1e3
        return float(np.percentile(ms, 50)), float(np.percentile(ms, 99))

    split_p, one_p = percentiles(runs[True]), percentiles(runs[False])
    report('network.loop_latency.split.p50', split_p[0], 'ms',
           detail=f'p99 {split_p[1]:.2f} ms over {len(runs[True])} samples: sample on the robot '
                  'host -> estimator and controller on the base host -> command on the robot '
                  'host')
    report('network.loop_latency.one_host.p50', one_p[0], 'ms',
           detail=f'p99 {one_p[1]:.2f} ms over {len(runs[False])} samples, the same chain on '
                  'the robot host')
    report('network.loop_latency.ratio', split_p[0] / one_p[0], 'x',
           detail=f'p50 split over one host; p99 {split_p[1] / one_p[1]:.2f}x; {ROUNDS} '
                  f'alternating windows of {WINDOW:g} s each, 0 ms added delay')
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
