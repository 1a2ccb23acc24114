"""The timing and bus frame faults of a CanPort (hil/io/can/faults.py): delay (tx and rx), silence (tx and rx)
and babble, between two ports, one per node, on a real python-can `virtual` bus, with a raw sniffer watching
the wire. Time is the nodes' simulated time: the `timestamp` of send() and tick(), the `now_s` of receive()."""

from __future__ import annotations

import itertools
import math
import time

import can
import pytest

from hil.errors import DbcError
from hil.io.can.codec import Codec, FrameError
from hil.io.can.faults import FrameFault, FrameFaults
from hil.io.can.port import CanPort
from hil.io.can.supervision import Fault

CODEC = Codec()
_channels = itertools.count()
CYCLE_S = 0.01  # BENCH_Sensor's and BENCH_Vehicle's DBC cycle time
SENSOR = "BENCH_Sensor"
VEHICLE = "BENCH_Vehicle"
VEHICLE_VALUES = {"ClutchLocked": 1, "VehicleSpeed": 50.0, "MotorSpeed": 2864.75, "CvtRatio": 1.0}
QUIET = {"timeout": 0, "crc": 0, "counter": 0, "stale": 0, "dlc": 0, "invalid": 0, "episodes": 0}


def sensor(i: int) -> dict[str, float]:
    """The i-th sensor frame's values: each frame's data is its own."""
    return {"MasterCylPressure": 10.0 + i}


class Nodes:
    """Two nodes on one fresh virtual channel: `tx` sends (and taps what it sends into `tapped`), `rx`
    supervises BENCH_Sensor and BENCH_Vehicle; `sniffer` is a plain bus that sees the wire."""

    def __init__(self) -> None:
        channel = f"test_frame_faults_timing_{next(_channels)}"
        self.buses: list[can.BusABC] = []
        self.tapped: list[can.Message] = []
        self.tx = CanPort(self._bus(channel), CODEC, (), "TX", tap=self.tapped.append)
        self.rx = CanPort(self._bus(channel), CODEC, (SENSOR, VEHICLE), "RX")
        self.sniffer = self._bus(channel)

    def _bus(self, channel: str) -> can.BusABC:
        bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.buses.append(bus)
        return bus

    def wire(self) -> list[can.Message]:
        """Every frame the sniffer has seen since the last call."""
        out = []
        while (msg := self.sniffer.recv(0.0)) is not None:
            out.append(msg)
        return out

    def counts(self) -> dict[str, int]:
        return self.rx.supervisor.counts()

    def close(self) -> None:
        self.tx.stop_cyclic()
        for bus in self.buses:
            bus.shutdown()


@pytest.fixture
def nodes():
    made: list[Nodes] = []

    def make() -> Nodes:
        n = Nodes()
        made.append(n)
        return n

    yield make
    for n in made:
        n.close()


def t_of(i: int) -> float:
    return i * CYCLE_S  # the i-th 10 ms cycle, never a running sum


def data(msgs: list[can.Message]) -> list[bytes]:
    return [bytes(m.data) for m in msgs]


# -- tx delay -------------------------------------------------------------------------------------------


def test_tx_delay_of_20ms_puts_each_frame_on_the_wire_two_sends_later_with_its_own_data(nodes):
    n = nodes()
    assert CODEC.spec(SENSOR).cycle_time_s == CYCLE_S
    delay = FrameFault(SENSOR, "delay", delay_s=0.02)
    n.tx.faults.start(delay)
    returned: list[int | None] = []
    decoded: list[list[tuple[int | None, float]]] = []
    for i in range(8):
        returned.append(n.tx.send(SENSOR, sensor(i), timestamp=t_of(i)))
        got = n.rx.receive(t_of(i))
        decoded.append([(d.counter, d.values["MasterCylPressure"]) for d in got])
    assert returned == [None, None, 0, 1, 2, 3, 4, 5]
    # what the receiver decoded each cycle is what send() said went out: the frame of two cycles before
    assert decoded == [[], [], [(0, 10.0)], [(1, 11.0)], [(2, 12.0)], [(3, 13.0)], [(4, 14.0)], [(5, 15.0)]]
    assert data(n.wire()) == [CODEC.encode(SENSOR, sensor(k), k) for k in range(6)]
    assert [(m.timestamp, m.data[1] & 0x0F) for m in n.tapped] == [(t_of(k + 2), k) for k in range(6)]
    assert n.tx.frames_delayed == 8 and n.tx.frames_tx == 6 and n.tx.frames_dropped == 0
    assert n.tx.faults.hits == {"tx:BENCH_Sensor:delay": 8}
    assert n.rx.arrivals == {SENSOR: 6} and n.rx.supervisor.inputs[SENSOR].fault == Fault.NONE
    # stop: the two frames still held (counters 6 and 7) are discarded, the next frame goes out at once
    n.tx.faults.stop(delay)
    assert n.tx.faults.idle
    assert n.tx.send(SENSOR, sensor(8), timestamp=t_of(8)) == 8
    n.rx.receive(t_of(8))
    assert data(n.wire()) == [CODEC.encode(SENSOR, sensor(8), 8)]
    assert n.tx.frames_tx == 7 and n.tx.frames_delayed == 8 and n.rx.latest[SENSOR].counter == 8
    assert n.counts() == QUIET  # a counter step of 3 (5 -> 8) is within max_counter_delta


@pytest.mark.parametrize(("delay_s", "lag"), [(0.01, 1), (0.015, 2), (0.02, 2), (0.025, 3), (0.03, 3)])
def test_tx_delay_rounds_up_to_whole_cycles_of_the_message(nodes, delay_s, lag):
    n = nodes()
    n.tx.faults.start(FrameFault(SENSOR, "delay", delay_s=delay_s))
    returned = [n.tx.send(SENSOR, sensor(i), timestamp=t_of(i)) for i in range(40)]
    # 0.01 * k is not exact: a frame within 1e-9 of its due time is due
    assert returned == [None] * lag + [k % 16 for k in range(40 - lag)]
    assert n.tx.frames_delayed == 40 and n.tx.frames_tx == 40 - lag


def test_tx_delay_releases_every_due_frame_in_order_and_returns_the_last_ones_counter(nodes):
    n = nodes()
    n.tx.faults.start(FrameFault(SENSOR, "delay", delay_s=0.02))
    assert [n.tx.send(SENSOR, sensor(i), timestamp=0.005 * i) for i in range(3)] == [None, None, None]
    assert n.wire() == []
    assert n.tx.send(SENSOR, sensor(3), timestamp=0.05) == 2  # 0, 1 and 2 are due; 3 is held
    assert data(n.wire()) == [CODEC.encode(SENSOR, sensor(k), k) for k in range(3)]
    assert [m.timestamp for m in n.tapped] == [0.05] * 3
    assert n.tx.frames_tx == 3 and n.tx.frames_delayed == 4 and n.tx.faults.hits["tx:BENCH_Sensor:delay"] == 4


def test_tx_delay_holds_only_its_message_and_with_every_only_the_frames_it_selects(nodes):
    n = nodes()
    n.tx.faults.start(FrameFault(SENSOR, "delay", delay_s=0.01, every=2))
    assert n.tx.send(VEHICLE, VEHICLE_VALUES, timestamp=0.0) == 0  # another message: not held
    returned = [n.tx.send(SENSOR, sensor(i), timestamp=t_of(i)) for i in range(6)]
    # the 2nd, 4th, 6th frame are held one cycle; the one after a held frame goes out right behind it
    assert returned == [0, None, 2, None, 4, None]
    assert data(n.wire()) == [CODEC.encode(VEHICLE, VEHICLE_VALUES, 0)] + [
        CODEC.encode(SENSOR, sensor(k), k) for k in range(5)
    ]
    assert n.tx.frames_delayed == 3 and n.tx.frames_tx == 6


# -- rx delay -------------------------------------------------------------------------------------------


def test_rx_delay_counts_the_arrival_at_once_and_takes_the_frame_at_arrival_plus_delay(nodes):
    n = nodes()
    delay = FrameFault(SENSOR, "delay", direction="rx", delay_s=0.02)
    n.rx.faults.start(delay)
    seen = []
    for i in range(6):
        assert n.tx.send(SENSOR, sensor(i), timestamp=t_of(i)) == i
        got = n.rx.receive(t_of(i))
        latest = n.rx.latest.get(SENSOR)
        seen.append(
            (
                n.rx.arrivals[SENSOR],
                n.rx.last_arrival[SENSOR] == CODEC.encode(SENSOR, sensor(i), i),
                [d.counter for d in got],
                None if latest is None else latest.counter,
                n.rx.supervisor.inputs[SENSOR].last_ok_s,
            )
        )
    assert seen == [
        (1, True, [], None, None),
        (2, True, [], None, None),
        (3, True, [0], 0, t_of(2)),  # taken at the node's time 0.02, supervised with it
        (4, True, [1], 1, t_of(3)),
        (5, True, [2], 2, t_of(4)),
        (6, True, [3], 3, t_of(5)),
    ]
    assert n.rx.frames_rx == 4 and n.rx.faults.hits == {"rx:BENCH_Sensor:delay": 6}
    assert len(n.rx.faults.held_rx) == 2
    # a call with no frame on the bus still takes the frames that have come due, with its own time
    assert [d.counter for d in n.rx.receive(t_of(6))] == [4]
    assert n.rx.supervisor.inputs[SENSOR].last_ok_s == t_of(6)
    # stop: the frame still held (counter 5) is discarded
    n.rx.faults.stop(delay)
    assert n.rx.faults.idle and n.rx.faults.held_rx == []
    assert n.rx.receive(t_of(10)) == [] and n.rx.latest[SENSOR].counter == 4
    n.tx.send(SENSOR, sensor(6), timestamp=t_of(11))
    assert [d.counter for d in n.rx.receive(t_of(11))] == [6]  # taken on arrival again
    assert n.rx.arrivals[SENSOR] == 7 and n.rx.frames_rx == 6 and n.counts() == QUIET


def test_rx_delay_longer_than_the_timeout_is_a_timeout_at_the_delayed_time(nodes):
    n = nodes()
    faulted = []
    for i in range(12):
        if i == 3:  # after three good frames (counters 0..2), 60 ms of delay: past the 50 ms timeout
            n.rx.faults.start(FrameFault(SENSOR, "delay", direction="rx", delay_s=0.06))
        n.tx.send(SENSOR, sensor(i), timestamp=t_of(i))
        n.rx.receive(t_of(i))
        n.rx.supervisor.poll(t_of(i) + 0.005)  # half a cycle later: no poll sits on the timeout's edge
        faulted.append(n.rx.supervisor.inputs[SENSOR].fault != Fault.NONE)
    # the last frame taken on arrival is at 0.02, the first delayed one (sent at 0.03) is taken at 0.09:
    # stale from the poll at 0.075; good again after two good frames (0.09 and 0.10)
    assert faulted == [True, False, False, False, False, False, False, True, True, True, False, False]
    assert n.counts() == {**QUIET, "timeout": 1, "episodes": 1}
    assert n.rx.arrivals[SENSOR] == 12 and n.rx.latest[SENSOR].counter == 5


def test_rx_delay_takes_due_frames_of_several_messages_in_arrival_order(nodes):
    n = nodes()
    n.rx.faults.start(FrameFault(SENSOR, "delay", direction="rx", delay_s=0.02))
    n.rx.faults.start(FrameFault(VEHICLE, "delay", direction="rx", delay_s=0.01))
    n.tx.send(SENSOR, sensor(0), timestamp=0.0)
    assert n.rx.receive(0.0) == []
    n.tx.send(VEHICLE, VEHICLE_VALUES, timestamp=0.01)
    assert n.rx.receive(0.01) == []
    got = n.rx.receive(0.02)  # both due now: the sensor frame came first
    assert [(d.name, d.counter) for d in got] == [(SENSOR, 0), (VEHICLE, 0)]
    assert n.rx.arrivals == {SENSOR: 1, VEHICLE: 1} and n.rx.frames_rx == 2


def test_rx_delay_until_returns_on_the_arrival_of_a_held_frame(nodes):
    n = nodes()
    n.rx.faults.start(FrameFault(SENSOR, "delay", direction="rx", delay_s=0.02))
    n.tx.send(SENSOR, sensor(0), timestamp=0.0)
    t0 = time.monotonic()
    assert n.rx.receive(0.0, timeout_s=2.0, until=SENSOR) == []  # the arrival answers the lockstep cycle
    assert time.monotonic() - t0 < 1.0 and n.rx.arrivals == {SENSOR: 1} and SENSOR not in n.rx.latest
    assert [d.counter for d in n.rx.receive(0.02)] == [0]


# -- silence --------------------------------------------------------------------------------------------


def test_tx_silence_keeps_every_frame_of_the_port_off_the_wire_over_the_message_faults(nodes):
    n = nodes()
    silence = FrameFault("*", "silence")
    crc = FrameFault(SENSOR, "corrupt_crc")
    n.tx.faults.start(crc)
    n.tx.faults.start(silence)
    n.tx.faults.start(FrameFault(VEHICLE, "babble", burst=3))
    returned = []
    for i in range(4):
        returned.append(n.tx.send(SENSOR, sensor(i), timestamp=t_of(i)))
        returned.append(n.tx.send(VEHICLE, VEHICLE_VALUES, timestamp=t_of(i)))
        n.tx.tick(t_of(i))
        n.rx.receive(t_of(i))
    assert returned == [None] * 8
    assert n.wire() == [] and n.tapped == [] and n.tx.frames_tx == 0
    assert n.tx.frames_dropped == 8 + 4 * 3  # the sends and the babble
    assert n.tx.faults.hits == {"tx:BENCH_Sensor:corrupt_crc": 0, "tx:*:silence": 20, "tx:BENCH_Vehicle:babble": 0}
    assert n.rx.arrivals == {} and n.rx.frames_rx == 0
    # silence over: the per-message fault acts again; the counters went on while silent
    n.tx.faults.stop(silence)
    assert n.tx.send(SENSOR, sensor(4), timestamp=t_of(4)) == 4
    (wire,) = data(n.wire())
    good = CODEC.encode(SENSOR, sensor(4), 4)
    assert wire == bytes((good[0] ^ 0xFF,)) + good[1:]
    assert n.tx.faults.hits["tx:BENCH_Sensor:corrupt_crc"] == 1 and n.tx.faults.hits["tx:*:silence"] == 20


def test_tx_silence_does_not_touch_cyclic_tasks(nodes):
    n = nodes()
    n.tx.faults.start(FrameFault("*", "silence"))
    n.tx.start_cyclic(SENSOR, {"master_cylinder_bar": 12.0})  # python-can's timer thread sends it
    time.sleep(0.2)  # 20 cycles of 10 ms
    n.tx.stop_cyclic()
    wire = data(n.wire())
    assert len(wire) >= 1 and wire[0] == CODEC.encode(SENSOR, {"MasterCylPressure": 12.0}, 0)
    assert n.tx.frames_dropped == 0 and n.tx.faults.hits["tx:*:silence"] == 0


def test_rx_silence_counts_every_arrival_and_drops_it_over_an_rx_delay(nodes):
    n = nodes()
    silence = FrameFault("*", "silence", direction="rx")
    n.rx.faults.start(FrameFault(SENSOR, "delay", direction="rx", delay_s=0.01))
    n.rx.faults.start(silence)
    for i in range(3):
        n.tx.send(SENSOR, sensor(i), timestamp=t_of(i))
        n.tx.send(VEHICLE, VEHICLE_VALUES, timestamp=t_of(i))
        assert n.rx.receive(t_of(i)) == []
    assert len(n.wire()) == 6 and n.tx.frames_tx == 6  # all of it went on the wire
    assert n.rx.arrivals == {SENSOR: 3, VEHICLE: 3}
    assert n.rx.last_arrival[SENSOR] == CODEC.encode(SENSOR, sensor(2), 2)
    assert n.rx.latest == {} and n.rx.frames_rx == 0 and n.rx.e2e_errors == 0 and n.rx.faults.held_rx == []
    assert n.rx.faults.hits == {"rx:BENCH_Sensor:delay": 0, "rx:*:silence": 6}
    n.rx.faults.stop(silence)
    n.tx.send(VEHICLE, VEHICLE_VALUES, timestamp=t_of(3))
    assert [(d.name, d.counter) for d in n.rx.receive(t_of(3))] == [(VEHICLE, 3)]


# -- babble ---------------------------------------------------------------------------------------------


def babble_bytes(seed: int, ticks: int = 3, burst: int = 4) -> list[bytes]:
    n = Nodes()
    try:
        n.tx.faults.start(FrameFault(SENSOR, "babble", burst=burst, seed=seed))
        for i in range(ticks):
            n.tx.tick(t_of(i))
        return data(n.wire())
    finally:
        n.close()


def test_babble_sends_exactly_burst_frames_per_tick_of_the_message_id_and_dlc(nodes):
    n = nodes()
    for i in range(3):  # three good frames: the receiver's input is healthy
        n.tx.send(SENSOR, sensor(i), timestamp=t_of(i))
        n.rx.receive(t_of(i))
    n.wire()
    n.tapped.clear()
    assert n.rx.supervisor.healthy is False and n.rx.supervisor.inputs[SENSOR].fault == Fault.NONE  # VEHICLE waits
    n.tx.faults.start(FrameFault(SENSOR, "babble", burst=5, seed=1))
    for i in range(3, 6):
        n.tx.tick(t_of(i))
        wire = n.wire()
        assert len(wire) == 5
        assert {(m.arbitration_id, m.dlc, len(m.data), m.is_extended_id) for m in wire} == {(0xB0, 4, 4, False)}
        n.rx.receive(t_of(i))
    assert n.tx.frames_tx == 3 + 15 and n.tx.faults.hits == {"tx:BENCH_Sensor:babble": 15}
    assert [m.timestamp for m in n.tapped] == [t_of(i) for i in range(3, 6) for _ in range(5)]
    # the receiver takes them as BENCH_Sensor frames: the random bytes fail the E2E CRC, one episode
    assert n.rx.arrivals == {SENSOR: 18} and n.rx.e2e_errors == 15 and n.rx.latest[SENSOR].counter == 2
    assert n.counts() == {**QUIET, "crc": 15, "episodes": 1}
    assert n.rx.supervisor.inputs[SENSOR].fault == Fault.CRC


def test_babble_bytes_are_reproducible_for_a_seed_and_differ_for_another():
    first = babble_bytes(7)
    assert len(first) == 12 and len(set(first)) == 12
    assert babble_bytes(7) == first
    assert babble_bytes(8) != first
    for b in first:  # the CRC of these twelve is wrong
        with pytest.raises(FrameError) as e:
            CODEC.decode(0xB0, b)
        assert e.value.kind == "crc"


def test_babble_leaves_the_real_frames_of_the_message_alone(nodes):
    n = nodes()
    n.tx.faults.start(FrameFault(SENSOR, "babble", burst=2))
    n.tx.faults.start(FrameFault(SENSOR, "drop", every=2))  # babble does not take the message's tx slot
    assert [n.tx.send(SENSOR, sensor(i), timestamp=t_of(i)) for i in range(4)] == [0, None, 2, None]
    assert data(n.wire()) == [CODEC.encode(SENSOR, sensor(k), k) for k in (0, 2)]
    n.tx.tick(t_of(4))
    assert len(n.wire()) == 2 and n.tx.frames_tx == 4 and n.tx.frames_dropped == 2
    assert n.tx.faults.hits == {"tx:BENCH_Sensor:babble": 2, "tx:BENCH_Sensor:drop": 2}


def test_tick_is_a_no_op_without_babble(nodes):
    n = nodes()
    n.tx.tick(0.0)
    n.tx.faults.start(FrameFault(SENSOR, "drop"))  # other faults active: still nothing to babble
    n.tx.tick(0.01)
    babble = FrameFault(VEHICLE, "babble", burst=1)
    n.tx.faults.start(babble)
    n.tx.tick(0.02)
    n.tx.faults.stop(babble)
    n.tx.tick(0.03)
    assert [m.arbitration_id for m in n.wire()] == [0xB1] and n.tx.frames_tx == 1 and n.tapped[0].timestamp == 0.02


# -- the records and their control ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"message": "*", "kind": "drop"}, r"message '\*' \(any message\) is only for silence"),
        ({"message": "*", "kind": "delay", "delay_s": 0.01}, "only for silence"),
        ({"kind": "drop", "delay_s": 0.01}, "delay_s is only given to delay"),
        ({"kind": "delay", "delay_s": -0.01}, "delay_s must be a finite number of seconds >= 0"),
        ({"kind": "delay", "delay_s": math.nan}, "delay_s must be"),
        ({"kind": "delay", "delay_s": math.inf}, "delay_s must be"),
        ({"kind": "delay", "delay_s": True}, "delay_s must be"),
        ({"kind": "drop", "burst": 3}, "burst is only given to babble"),
        ({"kind": "babble", "burst": 0}, "burst must be a whole number >= 1"),
        ({"kind": "babble", "burst": 2.5}, "burst must be"),
        ({"kind": "babble", "burst": True}, "burst must be"),
        ({"kind": "babble", "direction": "rx"}, "rx kind 'babble' is not one of"),
        ({"kind": "babble", "every": 2}, "every and probability do not apply to babble"),
        ({"kind": "babble", "probability": 0.5}, "every and probability do not apply to babble"),
    ],
)
def test_fault_record_checks(kw, match):
    with pytest.raises(ValueError, match=match):
        FrameFault(**{"message": SENSOR, **kw})


def test_start_errors():
    faults = FrameFaults(CODEC)
    with pytest.raises(ValueError, match="a delay needs delay_s > 0, not 0.0"):
        faults.start(FrameFault(SENSOR, "delay"))
    with pytest.raises(ValueError, match="a delay needs delay_s > 0"):
        faults.start(FrameFault(SENSOR, "delay", direction="rx"))
    with pytest.raises(ValueError, match=r"silence is on every message: its message is '\*'"):
        faults.start(FrameFault(SENSOR, "silence"))
    with pytest.raises(DbcError, match="NO_SUCH_MESSAGE"):
        faults.start(FrameFault("NO_SUCH_MESSAGE", "babble"))
    assert faults.idle and faults.hits == {}
    silence = FrameFault("*", "silence")
    faults.start(silence)
    with pytest.raises(ValueError, match="already active on tx"):
        faults.start(FrameFault("*", "silence", every=2))
    babble = FrameFault(SENSOR, "babble")
    faults.start(babble)
    with pytest.raises(ValueError, match="already active"):
        faults.start(FrameFault(SENSOR, "babble", seed=1))
    assert faults.active() == (babble, silence)


def test_start_stop_idle_and_active_of_the_new_kinds():
    faults = FrameFaults(CODEC)
    tx_delay = FrameFault(SENSOR, "delay", delay_s=0.02)
    rx_delay = FrameFault(SENSOR, "delay", direction="rx", delay_s=0.01)
    babble = FrameFault(VEHICLE, "babble", burst=3, seed=4)
    tx_silence = FrameFault("*", "silence")
    rx_silence = FrameFault("*", "silence", direction="rx")
    for f in (tx_silence, rx_silence, babble, rx_delay, tx_delay):
        faults.start(f)
        assert not faults.idle
    assert faults.active() == (tx_delay, rx_delay, babble, tx_silence, rx_silence)
    assert [f.key for f in faults.active()] == [
        "tx:BENCH_Sensor:delay",
        "rx:BENCH_Sensor:delay",
        "tx:BENCH_Vehicle:babble",
        "tx:*:silence",
        "rx:*:silence",
    ]
    faults.stop(FrameFault("*", "silence", every=2))  # not the active one: a no-op
    faults.stop(FrameFault(VEHICLE, "babble"))  # another seed and burst: not the active one
    assert len(faults.active()) == 5
    for f in (tx_silence, rx_silence, babble, rx_delay):
        faults.stop(f)
        assert not faults.idle
    faults.stop(tx_delay)
    assert faults.idle and faults.active() == ()
