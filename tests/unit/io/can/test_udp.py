"""hil/io/can/udp.py: udp_multicast without the echo of a bus's own frames (dropped in the kernel by a
socket filter), and its lean receive, in a private namespace."""

from __future__ import annotations

import socket
import time

import can
import pytest
from can.interfaces.udp_multicast.utils import pack_message, unpack_message
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.io.can.bus import BusSettings, open_bus
from hil.io.can.udp import EchoFreeUdpMulticastBus, Packer, Unpacker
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


def test_a_nodes_own_frames_never_reach_its_socket(netns: str) -> None:
    # the socket filter drops them before they are queued: nothing for recv() to skip, however many were sent
    def run() -> tuple[int, bool, list]:
        a = open_bus(BusSettings("udp_multicast", GROUP))
        b = open_bus(BusSettings("udp_multicast", GROUP))
        try:
            assert isinstance(a, EchoFreeUdpMulticastBus)
            for k in range(200):  # within b's receive buffer (about 256 of these datagrams)
                a.send(frame(k))
            got_b = len(drain(b))
            try:
                a._rx.recv(4096, socket.MSG_DONTWAIT)
                queued = True
            except BlockingIOError:
                queued = False
            b.send(frame(7, 0x200))
            return got_b, queued, drain(a)
        finally:
            a.shutdown()
            b.shutdown()

    got_b, queued, at_a = ns.call_inside(netns, run)
    assert got_b == 200
    assert not queued  # not one of a's 200 datagrams in a's own socket
    assert [(m.arbitration_id, m.data[0]) for m in at_a] == [(0x200, 7)]


def test_frames_of_python_cans_own_bus_arrive_whole_with_the_kernels_timestamp(netns: str) -> None:
    def run() -> tuple[list, float, float]:
        ours = open_bus(BusSettings("udp_multicast", GROUP))
        plain = can.Bus(interface="udp_multicast", channel=GROUP)
        try:
            sent = [
                can.Message(arbitration_id=0x1ABCDE0, is_extended_id=True, data=b"\x01\x02\x03"),
                can.Message(arbitration_id=0x7FF, is_extended_id=False, data=bytes(range(8))),
                can.Message(arbitration_id=0x123, is_fd=True, bitrate_switch=True, data=bytes(range(64))),
                can.Message(arbitration_id=0x42, is_remote_frame=True, dlc=4),
            ]
            before = time.time()
            for m in sent:
                plain.send(m)
            got = drain(ours)
            return [(s, g) for s, g in zip(sent, got, strict=True)], before, time.time()
        finally:
            ours.shutdown()
            plain.shutdown()

    pairs, before, after = ns.call_inside(netns, run)
    for sent, got in pairs:
        assert sent.equals(got, timestamp_delta=None)  # every field but the timestamp, as python-can compares
        assert before <= got.timestamp <= after  # the kernel's receive time (SO_TIMESTAMPNS), as python-can's


def test_receive_filters_still_apply(netns: str) -> None:
    # with a filter set, recv() takes python-can's path: only matching frames, the rest skipped
    def run() -> list:
        a = open_bus(BusSettings("udp_multicast", GROUP))
        b = open_bus(BusSettings("udp_multicast", GROUP))
        try:
            a.set_filters([{"can_id": 0x200, "can_mask": 0x7FF, "extended": False}])
            for k in range(3):
                b.send(frame(k, 0x100))
                b.send(frame(k, 0x200))
            return drain(a)
        finally:
            a.shutdown()
            b.shutdown()

    got = ns.call_inside(netns, run)
    assert [(m.arbitration_id, m.data[0]) for m in got] == [(0x200, k) for k in range(3)]


@pytest.mark.parametrize("timeout", [0.0, 0.05])
def test_recv_returns_none_when_nothing_comes(netns: str, timeout: float) -> None:
    def run() -> tuple[object, float]:
        a = open_bus(BusSettings("udp_multicast", GROUP))
        try:
            t0 = time.monotonic()
            return a.recv(timeout), time.monotonic() - t0
        finally:
            a.shutdown()

    got, waited = ns.call_inside(netns, run)
    assert got is None
    assert waited >= timeout  # waited its timeout out, not less


@st.composite
def messages(draw: st.DrawFn) -> can.Message:
    fd = draw(st.booleans())
    extended = draw(st.booleans())
    remote = not fd and draw(st.booleans())
    data = b"" if remote else draw(st.binary(max_size=64 if fd else 8))
    return can.Message(
        timestamp=draw(st.floats(allow_nan=False) | st.integers(0, 2**40)),
        arbitration_id=draw(st.integers(0, 0x1FFFFFFF if extended else 0x7FF)),
        is_extended_id=extended,
        is_remote_frame=remote,
        is_error_frame=draw(st.booleans()),
        channel=draw(st.none() | st.integers(0, 3) | st.text(max_size=5)),
        dlc=draw(st.integers(0, 8)) if remote else None,
        data=draw(st.sampled_from([bytes, bytearray]))(data),
        is_fd=fd,
        bitrate_switch=fd and draw(st.booleans()),
        error_state_indicator=fd and draw(st.booleans()),
    )


@given(st.lists(messages(), min_size=1, max_size=20))
@settings(max_examples=300, deadline=None)
def test_the_packer_makes_python_cans_datagrams_to_the_byte(frames):
    packer = Packer()
    for msg in frames + frames:  # each shape's first frame, and the same again from the shape's parts
        assert packer.pack(msg) == pack_message(msg)
    assert None not in packer._shapes.values()  # every shape packed by its parts, none left to pack_message


def _fields(msg: can.Message) -> tuple[object, ...]:
    return tuple(getattr(msg, name) for name in can.Message.__slots__ if name != "__weakref__") + (type(msg.data),)


@given(st.lists(messages(), min_size=1, max_size=20), st.floats(0.0, 2e9))
@settings(max_examples=300, deadline=None)
def test_the_unpacker_reads_python_cans_datagrams_as_python_can_does(frames, t):
    """Each datagram pack_message makes reads as unpack_message(check=True) reads it, every attribute (or
    fails as it fails), the shape's first and the same again, also with data that holds the data key's own
    bytes."""
    unpacker = Unpacker()
    tricky = can.Message(arbitration_id=1, data=b"\xa4data\xc4\x01")  # the data key and a length in the data
    plain = can.Message(arbitration_id=0xB0, data=b"\x01\x02")
    for msg in [*frames, *frames, tricky, tricky, plain, plain]:
        datagram = pack_message(msg)
        try:
            want = unpack_message(datagram, replace={"timestamp": t}, check=True)
        except ValueError as e:
            with pytest.raises(ValueError, match=str(e)):
                unpacker.unpack(datagram, t)
            continue
        assert _fields(unpacker.unpack(datagram, t)) == _fields(want)
    assert any(proto is not None for proto in unpacker._shapes.values())  # plain's second frame: the fast path
