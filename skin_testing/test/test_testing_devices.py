"""The stand-in devices' loop in this process: replies, late replies, the bridge it keeps."""

from __future__ import annotations

from collections.abc import Iterator
import contextlib
import os
import select
import threading
import time

import pytest

from skin_driver import protocol
from skin_driver.protocol import Message, Ping, Pong, Readings, SetAndPoll, Status, VentAll
from skin_testing.devices import PtyDevice, twin_bridge


@contextlib.contextmanager
def serving(device: PtyDevice) -> Iterator[int]:
    """Serve ``device`` in a thread; yield the host's end (its port, opened)."""
    thread = threading.Thread(target=device.serve, daemon=True)
    thread.start()
    port = os.open(device.path, os.O_RDWR | os.O_NOCTTY)
    try:
        yield port
    finally:
        os.close(port)
        device.stop()
        thread.join(10.0)
        device.close()
        assert not thread.is_alive()


def answers(port: int, count: int, timeout: float = 5.0) -> list[Message]:
    """Read until ``count`` frames came from the device (fewer when ``timeout`` s pass)."""
    decoder = protocol.FrameDecoder()
    received: list[Message] = []
    deadline = time.monotonic() + timeout
    while len(received) < count and (remaining := deadline - time.monotonic()) > 0.0:
        if select.select([port], [], [], remaining)[0]:
            received += decoder.feed(os.read(port, 4096))
    return received


def pong(message: Message) -> bytes | None:
    if isinstance(message, Ping):
        return protocol.encode(Pong(message.seq, 1, 172369, 500))
    return None  # anything else goes unanswered


def test_each_decoded_request_gets_the_hooks_answer_and_the_bytes_are_kept():
    device = PtyDevice(pong)
    with serving(device) as port:
        # Two requests in one write, and one the hook leaves unanswered between them.
        requests = protocol.encode(Ping(1)) + protocol.encode(VentAll(2)) + protocol.encode(
            Ping(3))
        os.write(port, requests)
        assert answers(port, 2) == [Pong(1, 1, 172369, 500), Pong(3, 1, 172369, 500)]
        assert answers(port, 1, timeout=0.3) == []  # nothing for the VENT_ALL
        assert bytes(device.raw) == requests


def test_an_answer_sent_for_later_comes_no_sooner():
    device: PtyDevice

    def late(message: Message) -> None:
        device.send_at(time.monotonic() + 0.3, pong(message) or b'')

    device = PtyDevice(late)
    with serving(device) as port:
        sent = time.monotonic()
        os.write(port, protocol.encode(Ping(7)))
        assert answers(port, 1) == [Pong(7, 1, 172369, 500)]
        assert time.monotonic() - sent >= 0.3


def test_a_bridge_device_answers_from_the_firmware_and_is_vented_when_it_stops():
    bridge = twin_bridge(1)
    ticks: list[float] = []
    ticked = threading.Event()

    def tick(now: float) -> None:
        ticks.append(now)
        if len(ticks) >= 3:
            ticked.set()

    device = PtyDevice(lambda m: bridge.answer(m, time.monotonic()), bridge=bridge, tick=tick)
    with serving(device) as port:
        os.write(port, protocol.encode(SetAndPoll(4, ((1000, 0, 0, 0),))))
        (reading,) = answers(port, 1)
        assert isinstance(reading, Readings) and reading.seq == 4
        assert reading.status == Status.NONE
        assert bridge.setpoints == [(1000, 0, 0, 0)]
        # Without host traffic the loop still passes (Bridge TICK): the plant keeps time.
        assert ticked.wait(5.0)
    assert bridge.setpoints == [(0, 0, 0, 0)]


@pytest.mark.parametrize('how', ['stop', 'wake'])
def test_stop_ends_the_loop_and_wake_does_not(how):
    device = PtyDevice(pong)
    thread = threading.Thread(target=device.serve, daemon=True)
    thread.start()
    try:
        getattr(device, how)()
        thread.join(0.5)
        assert thread.is_alive() == (how == 'wake')
    finally:
        device.stop()
        thread.join(10.0)
        device.close()
    assert not thread.is_alive()
