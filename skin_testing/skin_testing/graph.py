"""
Tier-3 test harness: start node executables as processes on a private, loopback-only DDS domain.

Each ``graph`` fixture gets its own ROS_DOMAIN_ID and the project's Fast DDS loopback profile, so
graphs of parallel or consecutive tests never see each other and no DDS packet leaves 127.0.0.1.
Processes are started from the colcon install space exactly as ``ros2 run`` would find them. On
teardown every process gets SIGINT and must exit 0 without a traceback on stderr.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
import contextlib
import itertools
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any

import pytest

from skin_bringup.processes import executable_path, realtime_prefix
from skin_ros.calls import ResentCall
from skin_ros.context import ContextNode
from skin_ros.signals import PARENT_ENV
from skin_testing.workspace import PROFILE

# Fast DDS derives ports from the domain id (7400 + 250 d); ids above 232 overflow. Test sessions
# that run side by side on one machine (two checkouts, or CI beside a developer) each take their
# own range with SKIN_TEST_DOMAINS=low-high, so their graphs never meet.
_LOW, _HIGH = (int(v) for v in os.environ.get('SKIN_TEST_DOMAINS', '10-99').split('-'))


def _worker_range(low: int, high: int) -> tuple[int, int]:
    """Return this pytest-xdist worker's share of [low, high] (all of it without xdist)."""
    count = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1'))
    worker = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0').removeprefix('gw'))
    size = (high - low + 1) // max(count, 1)
    if size < 1:
        raise RuntimeError(f'SKIN_TEST_DOMAINS {low}-{high} is too small for {count} workers')
    return low + worker * size, low + (worker + 1) * size - 1


_WORKER_LOW, _WORKER_HIGH = _worker_range(_LOW, _HIGH)
# Started at a pid-dependent id: a quick re-run does not meet what a killed run left behind.
_DOMAINS = itertools.count((os.getpid() * 7) % (_WORKER_HIGH - _WORKER_LOW + 1))


def next_domain_id() -> int:
    """Return a domain id no other graph of this test session uses, cycling through the range."""
    return _WORKER_LOW + next(_DOMAINS) % (_WORKER_HIGH - _WORKER_LOW + 1)


class NodeProcess:
    """One started executable, with its output captured to files in the test's tmp_path."""

    def __init__(self, name: str, args: list[str], env: dict[str, str], log_dir: Path) -> None:
        self.name = name
        self.args = args
        self.stdout_path = log_dir / f'{name}.stdout'
        self.stderr_path = log_dir / f'{name}.stderr'
        self._stdout = self.stdout_path.open('wb')
        self._stderr = self.stderr_path.open('wb')
        self.popen = subprocess.Popen(
            args, env=env, stdout=self._stdout, stderr=self._stderr, stdin=subprocess.DEVNULL,
            start_new_session=True,
        )

    @property
    def pid(self) -> int:
        return self.popen.pid

    def stdout(self) -> str:
        if not self._stdout.closed:
            self._stdout.flush()
        return self.stdout_path.read_text(errors='replace')

    def stderr(self) -> str:
        if not self._stderr.closed:
            self._stderr.flush()
        return self.stderr_path.read_text(errors='replace')

    def alive(self) -> bool:
        return self.popen.poll() is None

    def wait_for_output(self, text: str, timeout: float = 10.0) -> str:
        """Block until ``text`` appears on stdout; return the stdout so far."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            out = self.stdout()
            if text in out:
                return out
            if not self.alive():
                break
            time.sleep(0.02)  # polling a log file: there is no event to wait on
        raise AssertionError(
            f'{self.name}: {text!r} not on stdout within {timeout} s\n'
            f'stdout:\n{self.stdout()}\nstderr:\n{self.stderr()}'
        )

    def send_signal(self, sig: int) -> None:
        if self.alive():
            self.popen.send_signal(sig)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        """Send ``sig`` and wait for the exit code (SIGKILL after ``timeout``)."""
        self.send_signal(sig)
        try:
            code = self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            code = self.popen.wait()
            raise AssertionError(f'{self.name} ignored signal {sig} for {timeout} s') from None
        finally:
            self._stdout.close()
            self._stderr.close()
        return code

    def kill(self) -> None:
        """SIGKILL, as when a process crashes: no clean-up runs."""
        if self.alive():
            self.popen.kill()
        self.popen.wait()


class Graph:
    """The processes of one test on one private domain, plus an in-process probe node."""

    def __init__(self, tmp_path: Path) -> None:
        #: The graph's own directory (its logs under graph/), for files the test writes.
        self.directory = tmp_path
        self.domain_id = next_domain_id()
        self.log_dir = tmp_path / 'graph'
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ)
        self.env.update({
            'ROS_DOMAIN_ID': str(self.domain_id),
            'FASTRTPS_DEFAULT_PROFILES_FILE': str(PROFILE),
            'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
            'PYTHONUNBUFFERED': '1',
            'RCUTILS_LOGGING_BUFFERED_STREAM': '0',
            # A test run killed mid-graph leaves no orphan node holding its actuators.
            PARENT_ENV: str(os.getpid()),
        })
        self.processes: list[NodeProcess] = []
        self._probe: Probe | None = None

    def start(self, package: str, executable: str, *args: str,
              params: dict[str, Any] | None = None, name: str | None = None,
              namespace: str | None = None, realtime: int = 0) -> NodeProcess:
        """
        Start an installed executable with ``--ros-args -p k:=v`` for each parameter.

        ``namespace`` pushes the node into it (``-r __ns:=...``): nodes of several robots in one
        graph then have names of their own, as ROS requires. ``realtime``: its SCHED_FIFO
        priority, as the session gives the control path (skin_bringup.processes.NodeLaunch).
        """
        path = executable_path(package, executable)
        if not os.access(path, os.X_OK):
            raise AssertionError(f'{path} is not an installed executable: run make setup')
        command = [*realtime_prefix(realtime), str(path), *args]
        if params or namespace:
            command.append('--ros-args')
            for key, value in (params or {}).items():
                command += ['-p', f'{key}:={_param_text(value)}']
            if namespace:
                command += ['-r', f'__ns:={namespace}']
        process = NodeProcess(name or f'{executable}{len(self.processes)}', command, self.env,
                              self.log_dir)
        self.processes.append(process)
        return process

    def restart(self, process: NodeProcess, name: str | None = None) -> NodeProcess:
        """Start ``process``'s command again (after it was killed), under a name of its own."""
        again = NodeProcess(name or f'{process.name}_again{len(self.processes)}', process.args,
                            self.env, self.log_dir)
        self.processes.append(again)
        return again

    def start_python(self, name: str, *args: str) -> NodeProcess:
        """Start ``python args...`` in the graph's environment (for scripts that are not nodes)."""
        process = NodeProcess(name, [sys.executable, *args], self.env, self.log_dir)
        self.processes.append(process)
        return process

    @property
    def probe(self) -> Probe:
        if self._probe is None:
            self._probe = Probe(self.domain_id)
        return self._probe

    def close(self) -> list[str]:
        """Stop everything; return the problems found (bad exit codes, tracebacks)."""
        problems = []
        if self._probe is not None:
            self._probe.close()
        for process in reversed(self.processes):
            if process.popen.returncode is not None and process.popen.returncode < 0:
                continue  # killed on purpose by the test
            was_running = process.alive()
            code = process.stop() if was_running else process.popen.wait()
            stderr = process.stderr()
            if code != 0:
                problems.append(f'{process.name} exited with {code}\nstderr:\n{stderr}')
            if 'Traceback' in stderr:
                problems.append(f'{process.name} printed a traceback:\n{stderr}')
        return problems


@contextlib.contextmanager
def bench_graph() -> Iterator[Graph]:
    """Open a graph in a directory of its own, for a benchmark; close it, saying its problems."""
    with tempfile.TemporaryDirectory() as tmp:
        graph = Graph(Path(tmp))
        try:
            yield graph
        finally:
            problems = graph.close()
            if problems:
                print('\n'.join(problems), file=sys.stderr)


def _param_text(value: Any, quote: bool = False) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, list | tuple):
        # Inside a list a bare y, n or on would be read as a YAML boolean.
        return '[' + ','.join(_param_text(v, quote=True) for v in value) + ']'
    if quote and isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    return str(value)


class Probe(ContextNode):
    """An rclpy node in the test process, on its own context and the graph's domain."""

    def __init__(self, domain_id: int) -> None:
        os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
        super().__init__('test_probe', domain_id=domain_id)

    def collect(self, msg_type: Any, topic: str, qos: Any = 10) -> list[Any]:
        """Subscribe and return the list that every message on ``topic`` is appended to."""
        received: list[Any] = []
        self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def collect_stamped(self, msg_type: Any, topic: str, qos: Any = 10,
                        value: Callable[[Any], Any] = lambda m: m) -> list[tuple[float, Any]]:
        """
        Subscribe and return the list of (sender's stamp, ``value(message)``) for ``topic``.

        The stamp is the DDS source timestamp (wall s): when the sender published it. Tests judge
        what the stack did around an event by it, not by when the probe got to the message: a
        probe behind a loaded machine takes messages late, and out of order across topics.
        """
        received: list[tuple[float, Any]] = []

        def on_message(msg: Any, info: Any) -> None:
            received.append((info['source_timestamp'] * 1e-9, value(msg)))

        # rclpy's annotation leaves out the (message, info) callback it also takes.
        self.node.create_subscription(msg_type, topic, on_message, qos)  # type: ignore[arg-type]
        return received

    def wait_for_message(self, msg_type: Any, topic: str, timeout: float = 15.0,
                         qos: Any = 10) -> Any:
        received = self.collect(msg_type, topic, qos)
        if not self.spin_until(lambda: bool(received), timeout):
            raise AssertionError(f'no message on {topic} within {timeout} s')
        return received[0]

    def wait_for_service(self, srv_type: Any, name: str, timeout: float = 15.0) -> Any:
        client = self.client(srv_type, name)
        if not self.spin_until(client.service_is_ready, timeout):
            raise AssertionError(f'service {name} not available within {timeout} s')
        return client

    def call(self, client: Any, request: Any, timeout: float = 15.0,
             idempotent: bool = False) -> Any:
        """
        Call ``client``; AssertionError after ``timeout`` s without an answer.

        An ``idempotent`` request (enable, disable, estop) is resent while unanswered, as the
        stack's own callers do (skin_ros.calls): a response lost to discovery is then no failure.
        """
        call = ResentCall(self.node, client, request) if idempotent else None
        future = call.future if call is not None else client.call_async(request)
        try:
            answered = self.spin_until(future.done, timeout)
        finally:
            if call is not None:
                call.close()
        if not answered:
            copies = f' ({call.sent} copies sent)' if call is not None else ''
            raise AssertionError(
                f'service call to {client.srv_name} timed out after {timeout} s{copies}')
        return future.result()


@pytest.fixture
def graph(tmp_path: Path) -> Iterator[Graph]:
    """Give this test's node processes a private DDS domain; teardown checks clean exits."""
    graph = Graph(tmp_path)
    try:
        yield graph
    finally:
        problems = graph.close()
    if problems:
        pytest.fail('\n\n'.join(problems))


def cpu_seconds(pid: int) -> float | None:
    """User plus system CPU time of a process, s (/proc/<pid>/stat); None once it is gone."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _socket_inodes(pid: int) -> set[str]:
    inodes = set()
    fd_dir = Path(f'/proc/{pid}/fd')
    for fd in fd_dir.iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue  # the descriptor closed while we looked
        if target.startswith('socket:['):
            inodes.add(target[8:-1])
    return inodes


def _decode_address(text: str) -> str:
    address, _, port = text.partition(':')
    if len(address) == 8:
        raw = bytes.fromhex(address)[::-1]  # /proc/net/udp prints IPv4 in host byte order
        return f'{".".join(str(b) for b in raw)}:{int(port, 16)}'
    words = [bytes.fromhex(address[i:i + 8])[::-1].hex() for i in range(0, 32, 8)]
    return f'[{"".join(words)}]:{int(port, 16)}'


def bound_addresses(pid: int) -> list[str]:
    """Every local address a process has a UDP or TCP socket bound to, as 'ip:port' strings."""
    inodes = _socket_inodes(pid)
    found = []
    for table in ('udp', 'udp6', 'tcp', 'tcp6'):
        path = Path(f'/proc/{pid}/net/{table}')
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            if fields[9] in inodes:
                found.append(_decode_address(fields[1]))
    return found
