"""The node processes of a session: started as ``ros2 run`` would, logged, watched, stopped."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import os
from pathlib import Path
import shutil
import signal
import subprocess
import time
from typing import Any, IO

import yaml

from skin_ros.signals import PARENT_ENV

#: How long a process may take to stop after SIGINT before it is killed, s. The driver vents
#: and the recorder writes the bag's summary on the way out; both take well under a second.
STOP_TIMEOUT = 15.0


def executable_path(package: str, executable: str) -> Path:
    """Locate ``executable`` where ``ros2 run package executable`` looks for it."""
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix(package)) / 'lib' / package / executable


class _QuotingDumper(yaml.SafeDumper):
    """Quotes every string: rcl reads YAML 1.1, where a bare y, n or on is a boolean."""


_QuotingDumper.add_representer(
    str, lambda dumper, text: dumper.represent_scalar('tag:yaml.org,2002:str', text, style="'"))


def write_parameters(path: Path, values: Mapping[str, Any]) -> Path:
    """Write a ROS 2 parameter file that gives ``values`` to whichever node reads it."""
    path.write_text(yaml.dump({'/**': {'ros__parameters': dict(values)}}, Dumper=_QuotingDumper,
                              default_flow_style=False, sort_keys=True))
    return path


@dataclass(frozen=True)
class NodeLaunch:
    """One executable to start: what ``ros2 run`` and a launch file's ``Node`` would be given."""

    label: str  # unique in the session, e.g. 'seg0/estimator'; names its log
    package: str
    executable: str
    namespace: str = ''
    node_name: str = ''  # '' = the executable's own
    parameters: Mapping[str, Any] = field(default_factory=dict)
    arguments: tuple[str, ...] = ()
    #: SCHED_FIFO priority (1-99) the process runs at; 0: the default scheduler. The control
    #: path's processes get it so that the recorder, the session and the rest of the machine
    #: wait for them, never the other way round (why: docs/decisions.md#real-time-control-path).
    realtime: int = 0

    @property
    def file_stem(self) -> str:
        return self.label.replace('/', '.')

    def command(self, parameters_file: Path | None) -> list[str]:
        path = executable_path(self.package, self.executable)
        if not os.access(path, os.X_OK):
            raise FileNotFoundError(f'{self.package} {self.executable} is not installed at '
                                    f'{path} (build the workspace: make setup)')
        command = [str(path), *self.arguments, '--ros-args']
        if parameters_file is not None:
            command += ['--params-file', str(parameters_file)]
        if self.namespace:
            command += ['-r', f'__ns:={self.namespace}']
        if self.node_name:
            command += ['-r', f'__node:={self.node_name}']
        return command


def realtime_prefix(priority: int) -> list[str]:
    """
    Return what runs a command at SCHED_FIFO ``priority`` (nothing for 0).

    chrt(1) execs the command in place: the pid is the node's, and every thread it makes (DDS's
    among them) inherits the policy from the first.
    """
    return ['chrt', '--fifo', str(priority)] if priority else []


def realtime_refusal(priority: int) -> str | None:
    """Say why this user cannot run a process at SCHED_FIFO ``priority``; None when it can."""
    if shutil.which('chrt') is None:
        return 'chrt(1) is not installed (util-linux)'
    # Asked of the kernel itself: root in a container may lack CAP_SYS_NICE, and a user may
    # have an rtprio limit; only trying says.
    tried = subprocess.run(['chrt', '--fifo', str(priority), 'true'], capture_output=True,
                           text=True, check=False)
    if tried.returncode == 0:
        return None
    said = tried.stderr.strip().splitlines()
    return (f'{said[-1] if said else f"chrt exited with {tried.returncode}"} (as root, or '
            'with an rtprio limit for this user in /etc/security/limits.conf)')


class NodeProcess:
    """A started executable; its stdout and stderr go to one log file."""

    def __init__(self, launch: NodeLaunch, log_dir: Path, env: Mapping[str, str]) -> None:
        self.launch = launch
        self.log_path = log_dir / f'{launch.file_stem}.log'
        parameters = (write_parameters(log_dir / f'{launch.file_stem}.params.yaml',
                                       launch.parameters) if launch.parameters else None)
        self.command = [*realtime_prefix(launch.realtime), *launch.command(parameters)]
        self._log: IO[bytes] = self.log_path.open('wb')
        #: time.monotonic() of the start, and of the exit once ``wait`` saw it (None before).
        self.started_at = time.monotonic()
        self.ended_at: float | None = None
        # A session of its own: a Ctrl-C in the terminal reaches the session command only, which
        # then stops the nodes in the order that keeps the actuators vented and the bag whole.
        self.popen = subprocess.Popen(
            self.command, env=dict(env), stdout=self._log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, start_new_session=True)

    @property
    def label(self) -> str:
        return self.launch.label

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def alive(self) -> bool:
        return self.popen.poll() is None

    def tail(self, lines: int = 5) -> str:
        """Return the last lines of the log (why a node stopped)."""
        if not self._log.closed:
            self._log.flush()
        try:
            text = self.log_path.read_text(errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.strip().splitlines()[-lines:])

    def said(self, text: str) -> bool:
        """Tell whether ``text`` is on the log (a line a node writes once it is up)."""
        if not self._log.closed:
            self._log.flush()
        try:
            return text in self.log_path.read_text(errors='replace')
        except OSError:
            return False

    def reason(self) -> str:
        """Why the process is gone: its exit and what it said last (FATAL lines first)."""
        code = self.popen.poll()
        how = (f'killed by signal {signal.Signals(-code).name}' if code is not None and code < 0
               else f'exited with code {code}')
        text = self.tail(40).splitlines()
        fatal = [line for line in text if 'FATAL' in line or 'Error' in line]
        said = (fatal[-1] if fatal else text[-1]) if text else 'nothing on its log'
        return f'{self.label} {how}: {said.strip()}'

    def interrupt(self) -> None:
        if self.alive():
            self.popen.send_signal(signal.SIGINT)

    def wait(self, timeout: float) -> int:
        """Wait for the exit; SIGKILL after ``timeout`` s. Returns the exit code."""
        try:
            code = self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            code = self.popen.wait()
        finally:
            self._log.close()
        if self.ended_at is None:
            self.ended_at = time.monotonic()
        return code


class ProcessGroup:
    """Every process of a session; the session says which stop together, in which order."""

    def __init__(self, log_dir: Path, env: Mapping[str, str]) -> None:
        self.log_dir = log_dir
        self.log_dir.mkdir(parents=True, exist_ok=True)
        # PARENT_ENV: should the session itself be killed, every node vents and stops
        # (skin_ros.signals) instead of holding its actuators as an orphan.
        self.env = {**env, 'PYTHONUNBUFFERED': '1', 'RCUTILS_LOGGING_BUFFERED_STREAM': '0',
                    'RCUTILS_COLORIZED_OUTPUT': '0', PARENT_ENV: str(os.getpid())}
        self.processes: list[NodeProcess] = []
        self.stopping: set[str] = set()

    def start(self, launch: NodeLaunch) -> NodeProcess:
        if any(p.label == launch.label for p in self.processes):
            raise ValueError(f'two processes labelled {launch.label!r}')
        process = NodeProcess(launch, self.log_dir, self.env)
        self.processes.append(process)
        return process

    def get(self, label: str) -> NodeProcess:
        for process in self.processes:
            if process.label == label:
                return process
        raise KeyError(label)

    def died(self) -> list[NodeProcess]:
        """Return the processes that exited though nobody asked them to."""
        return [p for p in self.processes if p.label not in self.stopping and not p.alive()]

    def stop(self, processes: Sequence[NodeProcess],
             timeout: float = STOP_TIMEOUT) -> dict[str, int]:
        """SIGINT ``processes`` together and wait for each; return the exit codes by label."""
        for process in processes:
            self.stopping.add(process.label)
            process.interrupt()
        deadline = time.monotonic() + timeout
        return {p.label: p.wait(max(deadline - time.monotonic(), 0.1)) for p in processes}

    def kill_remaining(self) -> list[str]:
        """SIGKILL whatever still runs (the last resort of a shutdown); their labels."""
        left = [p for p in self.processes if p.alive()]
        for process in left:
            self.stopping.add(process.label)
            process.popen.kill()
            process.wait(5.0)
        return [p.label for p in left]
