"""hil/io/can/udp.py: udp_multicast without the echo of a bus's own frames, in a private namespace."""

from __future__ import annotations

import time

import can

from hil.io.can.bus import BusSettings, open_bus
from hil.io.can.udp import ECHO_WINDOW, EchoFreeUdpMulticastBus
from tests.support import netns as ns

GROUP = "239.74.163.7"


def frame(k: int, ident: int = 0x100) -> can.Message:
    return can.Message(timestamp=k * 0.01, arbitration_id=ident, is_extended_id=False, data=bytes([k % 256] * 8))


def drain(bus: can.BusABC, timeout: float = 0.2) -> list[can.Message]:
    got = []
    while (m := bus.recv(timeout)) is not None:
        got.append(m)
        timeout = 0.05
    return got


def test_a_node_gets_the_others_frames_and_never_its_own(netns: str) -> None:
    def run() -> tuple[list, list, list]:
        a = open_bus(BusSettings("udp_multicast", GROUP))
        b = open_bus(BusSettings("udp_multicast", GROUP))
        plain = can.Bus(interface="udp_multicast", channel=GROUP)  # python-can's own: a listener on the wire
        try:
            assert isinstance(a, EchoFreeUdpMulticastBus)
            for k in range(5):
                a.send(frame(k, 0x100))
            b.send(frame(9, 0x200))
            a.send(frame(5, 0x100))
            return drain(a), drain(b), drain(plain)
        finally:
            for bus in (a, b, plain):
                bus.shutdown()

    at_a, at_b, on_wire = ns.call_inside(netns, run)
    assert [(m.arbitration_id, m.data[0]) for m in at_a] == [(0x200, 9)]  # b's frame only
    assert [(m.arbitration_id, m.data[0]) for m in at_b] == [(0x100, k) for k in range(6)]
    # the wire format is python-can's: its own bus reads every frame, in order
    assert [(m.arbitration_id, m.data[0]) for m in on_wire] == [(0x100, k) for k in range(5)] + [(0x200, 9), (0x100, 5)]


def test_an_echo_in_the_queue_does_not_end_a_non_blocking_drain(netns: str) -> None:
    # recv(0) must go past the node's own echo to the other node's frame queued behind it: a realtime
    # cycle drains with timeout 0 and would otherwise leave the BCU's command for the next cycle
    def run() -> list:
        a = open_bus(BusSettings("udp_multicast", GROUP))
        b = open_bus(BusSettings("udp_multicast", GROUP))
        try:
            a.send(frame(1))
            b.send(frame(2, 0x200))
            drain(b)
            time.sleep(0.05)  # both datagrams are in a's socket by now
            got = []
            while (m := a.recv(0.0)) is not None:
                got.append(m)
            return got
        finally:
            a.shutdown()
            b.shutdown()

    got = ns.call_inside(netns, run)
    assert [(m.arbitration_id, m.data[0]) for m in got] == [(0x200, 2)]


def test_an_echo_that_never_comes_is_forgotten(netns: str) -> None:
    # an echo lost (a full receive buffer) must not make the bus drop a later frame or grow without end
    def run() -> tuple[int, list]:
        a = open_bus(BusSettings("udp_multicast", GROUP))
        b = open_bus(BusSettings("udp_multicast", GROUP))
        try:
            assert isinstance(a, EchoFreeUdpMulticastBus)
            for k in range(ECHO_WINDOW + 10):
                a._echoes.append(b"never sent %d" % k)  # as if their datagrams had been lost
            a.send(frame(3))
            b.send(frame(4, 0x200))
            return len(a._echoes), drain(a)
        finally:
            a.shutdown()
            b.shutdown()

    size, got = ns.call_inside(netns, run)
    assert size == ECHO_WINDOW
    assert [(m.arbitration_id, m.data[0]) for m in got] == [(0x200, 4)]
