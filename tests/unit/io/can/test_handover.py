"""The in-process handover interface (hil/io/can/handover.py) against python-can's virtual one: the same
frames, byte for byte, delivered as virtual delivers them, without its deep copy; and the embedded
link on either interface gives the same run to the bit."""

from __future__ import annotations

import threading
import time
from itertools import count
from pathlib import Path

import can
import pytest

from hil.io.can.bus import BusSettings, open_bus
from hil.io.can.codec import Codec
from hil.io.can.handover import INTERFACE, HandoverBus
from hil.io.can.port import CanPort, tx_message

SLOTS = [s for s in can.Message.__slots__ if s != "__weakref__"]
CYCLES = 4500  # 45 s of UDDS: its first slowing down, with regen
_channels = count()


def _channel() -> str:
    return f"test-handover-{next(_channels)}"


@pytest.fixture
def pair():
    channel = _channel()
    a, b = open_bus(BusSettings(INTERFACE, channel)), open_bus(BusSettings(INTERFACE, channel))
    yield a, b
    a.shutdown()
    b.shutdown()


def _frame(**kw: object) -> can.Message:
    args = {"timestamp": 12.5, "arbitration_id": 0xB1, "is_extended_id": False, "data": b"\x01\x02\x03\x04"}
    args.update(kw)
    return can.Message(**args)  # type: ignore[arg-type]


def test_it_is_a_python_can_interface_registered_by_entry_point():
    assert INTERFACE in can.interfaces.VALID_INTERFACES
    bus = can.Bus(interface=INTERFACE, channel=_channel())
    try:
        assert isinstance(bus, HandoverBus) and isinstance(bus, can.BusABC)
    finally:
        bus.shutdown()


def test_a_frame_arrives_as_virtual_delivers_it_but_stamped_with_the_senders_time(pair):
    a, b = pair
    sent = _frame(is_rx=False)
    a.send(sent)
    got = b.recv(0.0)
    assert got is not None and got is not sent and got.data is not sent.data
    for slot in SLOTS:
        want = {"is_rx": True, "channel": a.channel_id}.get(slot, getattr(sent, slot))
        assert getattr(got, slot) == want, slot
    sent.data[0] = 0xFF  # the sender's message changed after the send: what arrived is not
    assert got.data == bytearray(b"\x01\x02\x03\x04")
    assert b.recv(0.0) is None and a.recv(0.0) is None  # once, and not back to its sender


def test_every_attribute_of_a_message_is_set_as_can_message_sets_it():
    """The port's messages and the handover's copies are made without can.Message.__init__: every slot is
    set, to what it would set (a python-can that adds a slot fails here, not on the bench)."""
    data = b"\x10\x20\x30"
    made = tx_message(0x123, data, 3.25)
    want = can.Message(timestamp=3.25, arbitration_id=0x123, is_extended_id=False, data=data, is_rx=False)
    for slot in SLOTS:
        assert getattr(made, slot) == getattr(want, slot), slot
        assert type(getattr(made, slot)) is type(getattr(want, slot)), slot
    channel = _channel()
    a, b = HandoverBus(channel), HandoverBus(channel)
    try:
        odd = can.Message(
            timestamp=1.0, arbitration_id=0x1ABCDE, is_extended_id=True, data=b"\x01" * 12, is_fd=True,
            bitrate_switch=True, error_state_indicator=True,
        )  # fmt: skip
        a.send(odd)
        got = b.recv(0.0)
        assert got is not None
        for slot in SLOTS:
            want_value = {"is_rx": True, "channel": channel}.get(slot, getattr(odd, slot))
            assert getattr(got, slot) == want_value, slot
    finally:
        a.shutdown()
        b.shutdown()


def test_every_other_bus_of_the_channel_gets_each_frame_in_order_and_channels_are_apart():
    channel, other = _channel(), _channel()
    buses = [HandoverBus(channel) for _ in range(3)]
    stranger = HandoverBus(other)
    try:
        for k in range(5):
            buses[0].send(_frame(arbitration_id=k))
        for bus in buses[1:]:
            assert [bus.recv(0.0).arbitration_id for _ in range(5)] == list(range(5))  # type: ignore[union-attr]
            assert bus.recv(0.0) is None
        assert buses[0].recv(0.0) is None and stranger.recv(0.0) is None
    finally:
        for bus in (*buses, stranger):
            bus.shutdown()


def test_own_frames_come_back_only_when_asked_marked_as_sent():
    channel = _channel()
    a, b = HandoverBus(channel, receive_own_messages=True), HandoverBus(channel)
    try:
        a.send(_frame())
        own = a.recv(0.0)
        assert own is not None and own.is_rx is False and b.recv(0.0).is_rx is True  # type: ignore[union-attr]
    finally:
        a.shutdown()
        b.shutdown()


def test_the_wall_clock_stamps_frames_when_timestamps_are_not_preserved():
    channel = _channel()
    a, b = HandoverBus(channel, preserve_timestamps=False), HandoverBus(channel)
    try:
        before = time.time()
        a.send(_frame(timestamp=1.0))
        got = b.recv(0.0)
        assert got is not None and before <= got.timestamp <= time.time()
    finally:
        a.shutdown()
        b.shutdown()


def test_a_receive_waits_for_a_frame_from_another_thread_and_times_out_without_one(pair):
    a, b = pair
    t0 = time.monotonic()
    assert b.recv(0.05) is None and time.monotonic() - t0 >= 0.04
    timer = threading.Timer(0.05, lambda: a.send(_frame()))
    timer.start()
    got = b.recv(5.0)
    timer.join()
    assert got is not None and got.arbitration_id == 0xB1


def test_filters_are_python_cans_own_as_on_virtual():
    seen = {}
    for interface in (INTERFACE, "virtual"):
        channel = _channel()
        a, b = open_bus(BusSettings(interface, channel)), open_bus(BusSettings(interface, channel))
        b.set_filters([{"can_id": 0xB0, "can_mask": 0x7FF, "extended": False}])
        for frame_id in (0xB1, 0xB0, 0xB2, 0xB0):
            a.send(_frame(arbitration_id=frame_id))
        seen[interface] = [None if m is None else m.arbitration_id for m in (b.recv(0.0) for _ in range(5))]
        a.shutdown()
        b.shutdown()
    assert seen[INTERFACE] == seen["virtual"] and seen[INTERFACE].count(0xB0) == 2


def test_a_closed_bus_refuses_and_leaves_its_channel():
    channel = _channel()
    a, b = HandoverBus(channel), HandoverBus(channel)
    b.shutdown()
    a.send(_frame())  # nobody else on the channel: handed to no one
    with pytest.raises(can.CanOperationError):
        b.send(_frame())
    with pytest.raises(can.CanOperationError):
        b.recv(0.0)
    c = HandoverBus(channel)
    try:
        a.send(_frame())
        assert c.recv(0.0) is not None
    finally:
        a.shutdown()
        c.shutdown()
    b.shutdown()  # twice: a no-op


def test_ports_see_the_same_frames_on_handover_and_virtual():
    """A port's frames and what the other port makes of them (decoded, supervised, kept) are the same on
    either interface."""
    codec = Codec()
    seen = {}
    for interface in (INTERFACE, "virtual"):
        channel = _channel()
        log: list[tuple[float, int, bytes, bool]] = []

        def tap(m: can.Message, log=log) -> None:
            log.append((m.timestamp, m.arbitration_id, bytes(m.data), m.is_rx))

        tx = CanPort(open_bus(BusSettings(interface, channel)), codec, (), "TX", tap=tap)
        rx = CanPort(open_bus(BusSettings(interface, channel)), codec, ("BENCH_Sensor",), "RX", tap=tap)
        got = []
        for k in range(40):
            tx.send_fields("BENCH_Sensor", {"master_cylinder_bar": k * 3.7 if k % 7 else float("nan")}, timestamp=k)
            got += rx.receive(k * 0.01)
        seen[interface] = (log, got, dict(rx.arrivals), rx.frames_rx, rx.supervisor.counts())
        tx.close()
        rx.close()
    assert repr(seen[INTERFACE]) == repr(seen["virtual"])


def test_an_embedded_lockstep_run_is_the_same_to_the_bit_on_either_interface():
    """The bench and its embedded BCU through UDDS's first stop (regen, supervision, the CAN log's frames)."""
    from hil.io.files.config import load_bench, load_vehicle
    from hil.io.files.schedule import load_schedule
    from hil.runtime import links
    from hil.runtime.bench import BenchCore
    from hil.runtime.loop import handshake

    root = Path(__file__).resolve().parents[4]
    bench = load_bench(root / "configs/bench/embedded.yaml")
    vehicle = load_vehicle(bench.vehicle)
    codec = Codec()
    runs = {}
    for interface in (INTERFACE, "virtual"):
        frames: list[tuple[float, int, bytes, bool]] = []
        settings = links.embedded_settings(interface)
        assert settings.interface == interface
        tap = lambda m, frames=frames: frames.append((m.timestamp, m.arbitration_id, bytes(m.data), m.is_rx))  # noqa: E731
        port = links.bench_port(settings, codec, bench.bcu.timeout_cycles, tap=tap)
        request = links.LinkRequest(settings, vehicle, bench.vehicle, "I", "closed", "lockstep", bench, codec)
        link = links.open_link(request)
        assert link.peer is not None
        core = BenchCore(vehicle, bench, port, load_schedule("udds"), 60.0)
        handshake(core, 5.0, peer=link.peer)
        states = []
        regen_nm = 0.0
        for _ in range(CYCLES):
            assert core.cycle(core.t, 1.0, link.peer)
            for _ in range(core.steps_per_cycle):
                core.step()
            states.append(repr((core.state, core.inputs)))
            regen_nm = max(regen_nm, core.state.regen_torque_nm)
        runs[interface] = (frames, states, port.supervisor.counts(), port.e2e_errors, regen_nm)
        port.close()
        link.stop()
    assert runs[INTERFACE] == runs["virtual"]
    assert runs[INTERFACE][4] > 1.0 and len(runs[INTERFACE][0]) > 5 * CYCLES  # it braked with regen, over CAN
