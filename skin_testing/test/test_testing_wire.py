"""The user-space wire of the split hosts: netem's faults on frames, per direction, seeded."""

from __future__ import annotations

import pytest

from skin_testing.wire import fix_checksum, Wire


class End:
    """A stand-in for one end's packet socket: what the wire sent out of it."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def send(self, frame: bytes) -> int:
        self.sent.append(frame)
        return len(frame)


def wire(seed: int = 1) -> tuple[Wire, End, End]:
    robot, base = End(), End()
    return Wire({'robot': robot, 'base': base}, seed), robot, base


def frames(n: int) -> list[bytes]:
    return [i.to_bytes(4, 'big') for i in range(n)]


def test_a_clean_wire_carries_every_frame_at_once_in_order_to_the_other_end():
    w, robot, base = wire()
    for frame in frames(50):
        w.carry('robot', frame)
    assert w.send_due() is None
    assert base.sent == frames(50) and robot.sent == []


def test_delay_holds_frames_until_due_and_jitter_never_sends_early():
    w, _, base = wire()
    w.command('set robot delay=20 jitter=5')
    for frame in frames(200):
        w.carry('robot', frame)
    now = w._flight[0][0] - 1.0  # before the first is due
    assert w.send_due(now) is not None and base.sent == []
    w.send_due(now + 10.0)
    assert sorted(base.sent) == frames(200)
    # Jitter reorders (netem's too): some frames overtook others.
    assert base.sent != frames(200)


def test_loss_duplication_and_reordering_come_at_their_rates_and_are_counted():
    w, _, base = wire(seed=25)
    w.command('set robot delay=10 loss=20 duplicate=5 reorder=10')
    for frame in frames(10_000):
        w.carry('robot', frame)
    w.send_due(float('inf'))
    counts = w.command('stats')['robot']
    assert counts['lost'] == pytest.approx(2000, rel=0.1)
    assert counts['duplicated'] == pytest.approx(0.05 * 8000, rel=0.15)
    assert counts['reordered'] == pytest.approx(0.1 * (8000 + counts['duplicated']), rel=0.15)
    assert counts['sent'] == len(base.sent) == 10_000 - counts['lost'] + counts['duplicated']


def test_the_directions_are_set_apart_and_a_partition_drops_everything():
    w, robot, base = wire()
    w.command('set base loss=100')
    w.carry('robot', b'up')
    w.carry('base', b'down')
    w.send_due()
    assert base.sent == [b'up'] and robot.sent == []
    w.command('set base')  # cleared
    w.command('partition on')
    w.carry('robot', b'cut')
    w.send_due()
    assert base.sent == [b'up'] and w.command('stats')['robot']['partitioned'] == 1
    w.command('partition off')
    w.carry('base', b'back')
    w.send_due()
    assert robot.sent == [b'back']


@pytest.mark.parametrize(('line', 'error'), [
    ('set robot delay=-1', 'delay: expected 0..10000 ms, got -1.0'),
    ('set both loss=101', 'loss: expected 0..100 %, got 101.0'),
    ('set robot rate=3', 'rate: not a fault (delay, jitter, loss, reorder, duplicate)'),
    ('set sideways delay=1', "unknown command 'set sideways delay=1'"),
    ('partition maybe', "unknown command 'partition maybe'"),
])
def test_a_bad_command_is_refused_naming_the_field_and_changes_nothing(line, error):
    w, _, _ = wire()
    assert w.command(line) == {'error': error}
    assert w.command('stats')['robot']['delay'] == 0.0


def test_an_offloaded_udp_checksum_is_cleared_and_nothing_else_touched():
    udp = bytearray(14 + 20 + 8 + 4)
    udp[12:14] = b'\x08\x00'
    udp[14] = 0x45  # IPv4, 20-byte header
    udp[23] = 17  # UDP
    udp[40:42] = b'\xab\xcd'  # a partial checksum left to the "hardware"
    tcp = bytearray(udp)
    tcp[23] = 6
    fix_checksum(udp)
    fix_checksum(tcp)
    assert udp[40:42] == b'\x00\x00' and tcp[40:42] == b'\xab\xcd'
