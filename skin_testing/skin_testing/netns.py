"""
Two test hosts on this machine: network namespaces joined by a veth pair, with tc netem faults.

A graph split "across machines" runs its robot-side processes in one namespace and its base-side
processes in the other (``Host.wrap`` puts ``ip netns exec`` in front of a command). Each
namespace has its loopback and one end of the veth pair, named ``eth0`` as in a container, with
an address of 10.231.0.0/24 that exists only there, and a multicast route, so DDS discovers across
the link through the project's LAN profile (skin_bringup/config/fastdds_lan.xml) and nothing else
leaves the namespaces. Faults are a netem qdisc on the veth (delay with jitter, loss, reordering,
duplication) on either side where the kernel has netem (``netem_missing`` says when not), random
loss with nftables where it has not, and a partition (both ends down, then up).

``split_hosts`` always removes what it made, also when the test fails: deleting a namespace
deletes its veth end, which deletes the pair and their qdiscs. ``leftovers`` lists namespaces
of this prefix that still exist, for the test to check after.

Needs root (``ip netns`` and ``tc``); ``unavailable()`` says why not, for a skip.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
import itertools
import os
from pathlib import Path
import shutil
import subprocess
import uuid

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


@dataclass(frozen=True)
class Netem:
    """A netem qdisc's settings: ms, percent."""

    delay: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    reorder: float = 0.0
    duplicate: float = 0.0

    def arguments(self) -> list[str]:
        out = ['netem']
        if self.delay or self.jitter:
            out += ['delay', f'{self.delay}ms', f'{self.jitter}ms']
        if self.loss:
            out += ['loss', f'{self.loss}%']
        if self.reorder:
            # netem reorders only delayed packets: these go out at once, the rest wait.
            out += ['reorder', f'{self.reorder}%']
        if self.duplicate:
            out += ['duplicate', f'{self.duplicate}%']
        return out


class SplitHosts:
    """The robot host and the base host, joined by a veth pair (``split_hosts`` makes one)."""

    def __init__(self, prefix: str) -> None:
        self.robot = Host(f'{prefix}-robot', f'{SUBNET}.1')
        self.base = Host(f'{prefix}-base', f'{SUBNET}.2')
        self._loss: dict[str, bool] = {}

    @property
    def hosts(self) -> tuple[Host, Host]:
        return self.robot, self.base

    def create(self) -> None:
        robot, base = self.hosts
        for host in self.hosts:
            _run('ip', 'netns', 'add', host.name)
            # A machine of its own: ``ip netns exec`` mounts /etc/netns/NAME/* over /etc, and
            # Fast DDS takes a peer with this machine's id for a process of the same host,
            # which it would reach on the loopback, not across the link.
            etc = ETC_NETNS / host.name
            etc.mkdir(parents=True, exist_ok=True)
            (etc / 'machine-id').write_text(uuid.uuid4().hex + '\n')
        # Made in the robot namespace, one end moved to the base's: both are eth0 in theirs.
        robot.run('ip', 'link', 'add', INTERFACE, 'type', 'veth', 'peer', 'name', 'peer0')
        robot.run('ip', 'link', 'set', 'peer0', 'netns', base.name)
        base.run('ip', 'link', 'set', 'peer0', 'name', INTERFACE)
        for host in self.hosts:
            host.run('ip', 'link', 'set', 'lo', 'up')
            host.run('ip', 'addr', 'add', f'{host.address}/24', 'dev', INTERFACE)
            host.run('ip', 'link', 'set', INTERFACE, 'up')
            # DDS discovery multicasts to 239.255.0.1: without a default route it needs one.
            host.run('ip', 'route', 'add', '224.0.0.0/4', 'dev', INTERFACE)

    def netem(self, host: Host, settings: Netem) -> None:
        """Put ``settings`` on ``host``'s side of the link (what it sends), replacing any."""
        host.run('tc', 'qdisc', 'replace', 'dev', INTERFACE, 'root', *settings.arguments())

    def clear(self, host: Host) -> None:
        """Remove ``host``'s netem qdisc."""
        host.run('tc', 'qdisc', 'del', 'dev', INTERFACE, 'root')

    def loss(self, host: Host, percent: int) -> None:
        """
        Drop ``percent`` % of what ``host`` sends on the link, at random, with nftables.

        Without netem in the kernel (``netem_missing``) this is the loss of ``Netem.loss``; 0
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
        """Remove both namespaces (their veth ends, the pair and its qdiscs go with them)."""
        for host in self.hosts:
            subprocess.run(['ip', 'netns', 'delete', host.name], capture_output=True)
            shutil.rmtree(ETC_NETNS / host.name, ignore_errors=True)


@contextmanager
def split_hosts(prefix: str | None = None) -> Iterator[SplitHosts]:
    """Make the two hosts; always delete them on the way out."""
    prefix = prefix or f'{PREFIX}{os.getpid()}x{next(_COUNTER)}'
    hosts = SplitHosts(prefix)
    try:
        hosts.create()
        yield hosts
    finally:
        hosts.delete()
