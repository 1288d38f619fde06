"""
Two test hosts on this machine: network namespaces joined by a veth pair, with netem's faults.

A graph split "across machines" runs its robot-side processes in one namespace and its base-side
processes in the other (``Host.wrap`` puts ``ip netns exec`` in front of a command). Each
namespace has its loopback and one end of the veth pair, named ``eth0`` as in a container, with
an address of 10.231.0.0/24 that exists only there, and a multicast route, so DDS discovers across
the link through the project's LAN profile (skin_bringup/config/fastdds_lan.xml) and nothing else
leaves the namespaces. Faults are a netem qdisc on the veth (delay with jitter, loss, reordering,
duplication) on either side where the kernel has netem (``netem_missing`` says when not), random
loss with nftables, and a partition (both ends down, then up). ``split_hosts(wire=True)`` runs the
link through a third namespace instead, where ``skin_testing.wire`` carries every frame with
netem's delay, jitter, loss, reordering and duplication in user space, per direction, and counts
what it did (this machine's kernel has no netem).

``split_hosts`` always removes what it made, also when the test fails: the wire process is
stopped, and deleting a namespace deletes its veth ends, which deletes the pairs and their
qdiscs. ``leftovers`` lists namespaces of this prefix that still exist, for the test to check
after.

Needs root (``ip netns`` and ``tc``); ``unavailable()`` says why not, for a skip.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass
import itertools
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
from typing import Any
import uuid

from skin_testing.wire import Faults
from skin_testing.workspace import REPO

#: The project's LAN profile, whose allowlist names the interface eth0.
LAN_PROFILE = REPO / 'skin_bringup' / 'config' / 'fastdds_lan.xml'
INTERFACE = 'eth0'
ETC_NETNS = Path('/etc/netns')
PREFIX = 'skin'
SUBNET = '10.231.0'
_COUNTER = itertools.count()


def unavailable() -> str | None:
    """Why namespace hosts cannot be made here (a skip reason), or None."""
    if os.geteuid() != 0:
        return 'network namespaces need root (ip netns, tc)'
    for tool in ('ip', 'tc', 'nft'):
        if shutil.which(tool) is None:
            return f'{tool} is not installed'
    return None


def netem_missing() -> str | None:
    """
    Why this kernel has no netem qdisc (a skip reason for delay, jitter and reordering), or None.

    Measured here: a kernel built without CONFIG_NET_SCH_NETEM and without modules refuses
    ``tc qdisc ... netem`` ("Specified qdisc kind is unknown"); loss works without it (``Loss``,
    nftables' random numbers).
    """
    probe = f'{PREFIX}probe{os.getpid()}'
    try:
        _run('ip', 'netns', 'add', probe)
        result = subprocess.run(['ip', 'netns', 'exec', probe, 'tc', 'qdisc', 'add', 'dev', 'lo',
                                 'root', 'netem', 'delay', '1ms'], capture_output=True, text=True)
    finally:
        subprocess.run(['ip', 'netns', 'delete', probe], capture_output=True)
    if result.returncode != 0:
        return f'this kernel has no netem qdisc: {result.stderr.strip()}'
    return None


def _run(*argv: str) -> None:
    result = subprocess.run(argv, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f'{" ".join(argv)} failed: {result.stderr.strip()}')


def leftovers(prefix: str = PREFIX) -> list[str]:
    """Namespaces (and their /etc/netns folders) whose names start with ``prefix``, now."""
    listing = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True, check=True)
    names = [line.split()[0] for line in listing.stdout.splitlines() if line.strip()]
    folders = [p.name for p in ETC_NETNS.iterdir()] if ETC_NETNS.is_dir() else []
    return [name for name in names + folders if name.startswith(prefix)]


@dataclass(frozen=True)
class Host:
    """One namespace: its name and its address on the link."""

    name: str
    address: str

    def wrap(self, command: Sequence[str]) -> list[str]:
        """``command`` run inside this host's namespace."""
        return ['ip', 'netns', 'exec', self.name, *command]

    def run(self, *command: str) -> str:
        """Run a command inside the namespace; return its stdout (raise on failure)."""
        result = subprocess.run(self.wrap(command), capture_output=True, text=True)
        if result.returncode != 0:
            raise RuntimeError(f'{self.name}: {" ".join(command)} failed: {result.stderr.strip()}')
        return result.stdout


def netem_arguments(faults: Faults) -> list[str]:
    """Return the netem qdisc of ``faults`` as ``tc qdisc ... root`` takes it."""
    out = ['netem']
    if faults.delay or faults.jitter:
        out += ['delay', f'{faults.delay}ms', f'{faults.jitter}ms']
    if faults.loss:
        out += ['loss', f'{faults.loss}%']
    if faults.reorder:
        # netem reorders only delayed packets: these go out at once, the rest wait.
        out += ['reorder', f'{faults.reorder}%']
    if faults.duplicate:
        out += ['duplicate', f'{faults.duplicate}%']
    return out


class SplitHosts:
    """
    The robot host and the base host, joined by a veth pair (``split_hosts`` makes one).

    With ``wire``, by two: each host's eth0 to one end in the wire namespace, where
    ``skin_testing.wire`` carries the frames across (``faults``, ``wire_partition``).
    """

    def __init__(self, prefix: str, wire: bool = False, seed: int = 0) -> None:
        self.robot = Host(f'{prefix}-robot', f'{SUBNET}.1')
        self.base = Host(f'{prefix}-base', f'{SUBNET}.2')
        self.wire = Host(f'{prefix}-wire', '') if wire else None
        self.seed = seed
        self._wire: subprocess.Popen[str] | None = None
        self._loss: dict[str, bool] = {}

    @property
    def hosts(self) -> tuple[Host, Host]:
        return self.robot, self.base

    @property
    def namespaces(self) -> list[Host]:
        return [*self.hosts, *([self.wire] if self.wire else [])]

    def create(self) -> None:
        robot, base = self.hosts
        if self.wire is not None:
            _run('ip', 'netns', 'add', self.wire.name)
        for host in self.hosts:
            _run('ip', 'netns', 'add', host.name)
            # A machine of its own: ``ip netns exec`` mounts /etc/netns/NAME/* over /etc, and
            # Fast DDS takes a peer with this machine's id for a process of the same host,
            # which it would reach on the loopback, not across the link.
            etc = ETC_NETNS / host.name
            etc.mkdir(parents=True, exist_ok=True)
            (etc / 'machine-id').write_text(uuid.uuid4().hex + '\n')
        if self.wire is None:
            # Made in the robot namespace, one end moved to the base's: both eth0 in theirs.
            robot.run('ip', 'link', 'add', INTERFACE, 'type', 'veth', 'peer', 'name', 'peer0')
            robot.run('ip', 'link', 'set', 'peer0', 'netns', base.name)
            base.run('ip', 'link', 'set', 'peer0', 'name', INTERFACE)
        else:
            self._create_wire()
        for host in self.hosts:
            host.run('ip', 'link', 'set', 'lo', 'up')
            host.run('ip', 'addr', 'add', f'{host.address}/24', 'dev', INTERFACE)
            host.run('ip', 'link', 'set', INTERFACE, 'up')
            # DDS discovery multicasts to 239.255.0.1: without a default route it needs one.
            host.run('ip', 'route', 'add', '224.0.0.0/4', 'dev', INTERFACE)

    def _create_wire(self) -> None:
        wire = self.wire
        assert wire is not None
        for host, end in ((self.robot, 'robot'), (self.base, 'base')):
            # Made in the host, the peer moved into the wire: eth0 there, named after it here.
            host.run('ip', 'link', 'add', INTERFACE, 'type', 'veth', 'peer', 'name', end)
            host.run('ip', 'link', 'set', end, 'netns', wire.name)
            # Promiscuous: a frame for the far host's address is the wire's to carry too.
            wire.run('ip', 'link', 'set', end, 'promisc', 'on', 'up')
        self._wire = subprocess.Popen(
            wire.wrap([sys.executable, '-m', 'skin_testing.wire', 'robot', 'base',
                       str(self.seed)]),
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
            env={**os.environ, 'PYTHONPATH': os.pathsep.join(
                [str(REPO / 'skin_testing'), os.environ.get('PYTHONPATH', '')])})
        self._ask_wire(None)  # its first line: ready

    def _ask_wire(self, line: str | None) -> dict[str, Any]:
        process = self._wire
        if process is None or process.stdin is None or process.stdout is None:
            raise RuntimeError('these hosts have no wire (split_hosts(wire=True))')
        if line is not None:
            process.stdin.write(line + '\n')
            process.stdin.flush()
        answer = process.stdout.readline()
        if not answer:
            raise RuntimeError(f'the wire exited ({process.poll()})')
        reply: dict[str, Any] = json.loads(answer)
        if 'error' in reply:
            raise ValueError(f'wire: {reply["error"]}')
        return reply

    def faults(self, towards: str, faults: Faults) -> dict[str, Any]:
        """
        Put ``faults`` on what the wire carries from ``towards``'s host ('robot', 'base', 'both').

        Replaces that direction's faults (Faults() clears them); returns the wire's counts.
        """
        settings = ' '.join(f'{k}={v}' for k, v in asdict(faults).items())
        return self._ask_wire(f'set {towards} {settings}')

    def wire_partition(self, cut: bool) -> dict[str, Any]:
        """Drop every frame on the wire (``cut``) or carry them again; return the counts."""
        return self._ask_wire(f'partition {"on" if cut else "off"}')

    def wire_stats(self) -> dict[str, Any]:
        """Return what the wire did so far: per direction received, sent, lost, duplicated, ..."""
        return self._ask_wire('stats')

    def netem(self, host: Host, faults: Faults) -> None:
        """Put ``faults`` on ``host``'s side of the link (what it sends), replacing any."""
        host.run('tc', 'qdisc', 'replace', 'dev', INTERFACE, 'root', *netem_arguments(faults))

    def clear(self, host: Host) -> None:
        """Remove ``host``'s netem qdisc."""
        host.run('tc', 'qdisc', 'del', 'dev', INTERFACE, 'root')

    def loss(self, host: Host, percent: int) -> None:
        """
        Drop ``percent`` % of what ``host`` sends on the link, at random, with nftables.

        Without netem in the kernel (``netem_missing``) this is the loss of ``Faults.loss``; 0
        removes it.
        """
        if not 0 <= percent <= 100:
            raise ValueError(f'loss must be 0..100 %, got {percent}')
        if self._loss.pop(host.name, False):
            host.run('nft', 'delete', 'table', 'netdev', 'skin_loss')
        if percent == 0:
            return
        rules = (
            'table netdev skin_loss {\n'
            f'  chain egress {{ type filter hook egress device {INTERFACE} priority 0;\n'
            f'    numgen random mod 100 < {percent} drop\n'
            '  }\n'
            '}\n'
        )
        subprocess.run(host.wrap(['nft', '-f', '-']), input=rules, text=True, check=True,
                       capture_output=True)
        self._loss[host.name] = True

    def qdiscs(self, host: Host) -> str:
        return host.run('tc', 'qdisc', 'show', 'dev', INTERFACE)

    def partition(self) -> None:
        """Cut the link: both ends down."""
        for host in self.hosts:
            host.run('ip', 'link', 'set', INTERFACE, 'down')

    def heal(self) -> None:
        """Bring the link back, addresses and the multicast route with it."""
        for host in self.hosts:
            host.run('ip', 'link', 'set', INTERFACE, 'up')
            # A link going down drops its routes; the address stays.
            host.run('ip', 'route', 'replace', '224.0.0.0/4', 'dev', INTERFACE)

    def delete(self) -> None:
        """Stop the wire, remove every namespace (veth ends, pairs and qdiscs go with them)."""
        if self._wire is not None:
            self._wire.kill()
            self._wire.wait()
            for stream in (self._wire.stdin, self._wire.stdout):
                if stream is not None:
                    stream.close()
            self._wire = None
        for host in self.namespaces:
            subprocess.run(['ip', 'netns', 'delete', host.name], capture_output=True)
            shutil.rmtree(ETC_NETNS / host.name, ignore_errors=True)


@contextmanager
def split_hosts(prefix: str | None = None, wire: bool = False,
                seed: int = 0) -> Iterator[SplitHosts]:
    """Make the two hosts (joined through a wire namespace with ``wire``); always delete them."""
    prefix = prefix or f'{PREFIX}{os.getpid()}x{next(_COUNTER)}'
    hosts = SplitHosts(prefix, wire, seed)
    try:
        hosts.create()
        yield hosts
    finally:
        hosts.delete()
