"""Frame faults injected in a CanPort, on real python-can `virtual` buses: what goes on the wire (seen by
a plain sniffer bus), what the receiving port's supervision makes of it, the rx faults, `until` on the
arrival of a bad frame, and the errors of a fault that cannot be started."""

from __future__ import annotations

import itertools
import math
import time

import can
import pytest

from hil.errors import DbcError
from hil.io.can.bus import BusSettings, open_bus
from hil.io.can.codec import Codec, FrameError
from hil.io.can.faults import RX_KINDS, TX_KINDS, FrameFault, FrameFaults, wrong_length
from hil.io.can.port import CanPort
from hil.io.can.supervision import Fault

CODEC = Codec()
_channels = itertools.count()
STEP_S = 0.005  # the receiver's time between frames: half a 10 ms cycle, so no test sits on a timeout edge

VALUES = {  # DBC physical values, one frame of each message
    "BENCH_Sensor": {"MasterCylPressure": 8.0},
    "BENCH_Vehicle": {"ClutchLocked": 1, "VehicleSpeed": 50.0, "MotorSpeed": 2864.75, "CvtRatio": 1.0},
    "BENCH_Battery": {"BatterySoc": 60.0, "ChargePowerLimit": 30.0},
    "BENCH_Hydraulics": {
        "PumpOn": 0,
        "ValveActive": 1,
        "AccumulatorPressure": 110.0,
        "FrontPressure": 4.0,
        "RearPressure": 8.0,
    },
    "BCU_BrakeCmd": {"EchoCounter": 3, "RegenTorqueRequest": 37.25, "FrontPressureRequest": 12.3, "ValveMode": 1},
    "BCU_Status": {
        "Mode": 1,
        "Algorithm": 0,
        "InputTimeout": 0,
        "CrcError": 0,
        "CounterError": 0,
        "DlcError": 0,
        "SensorInvalid": 0,
        "RegenActive": 1,
        "FaultCount": 2,
    },
}
BENCH_OUT = ("BENCH_Sensor", "BENCH_Vehicle", "BENCH_Battery", "BENCH_Hydraulics")


class Rig:
    """A sending port, a receiving port supervising the bench's four messages, and a raw sniffer, all on
    one fresh virtual channel."""

    def __init__(
        self,
        tap: list[can.Message] | None = None,
        inputs: tuple[str, ...] = BENCH_OUT,
        monitor: tuple[str, ...] = (),
    ) -> None:
        channel = f"test_faults_{next(_channels)}"
        self.buses: list[can.BusABC] = []
        self.tx = CanPort(self._bus(channel), CODEC, (), "TX", tap=None if tap is None else tap.append)
        self.rx = CanPort(self._bus(channel), CODEC, inputs, "RX", monitor=monitor)
        self.sniffer = self._bus(channel)
        self.t = 0.0

    def _bus(self, channel: str) -> can.BusABC:
        bus = open_bus(BusSettings("virtual", channel))
        self.buses.append(bus)
        return bus

    def send(self, name: str, n: int, values: dict[str, float] | None = None) -> list[int | None]:
        """n frames of `name`, each received by rx (at STEP_S intervals); the counters send() returned."""
        out = []
        for _ in range(n):
            out.append(self.tx.send(name, VALUES[name] if values is None else values))
            self.rx.receive(self.t)
            self.t += STEP_S
        return out

    def warm(self, name: str, n: int = 3) -> None:
        """n good frames of `name` (counters 0..n-1): the receiver's input is past its start-up fault."""
        self.send(name, n)
        self.wire()
        assert self.rx.supervisor.inputs[name].fault == Fault.NONE

    def wire(self) -> list[bytes]:
        """The data of every frame the sniffer has seen since the last call."""
        out = []
        while (msg := self.sniffer.recv(0.0)) is not None:
            out.append(bytes(msg.data))
        return out

    def counts(self) -> dict[str, int]:
        return self.rx.supervisor.counts()

    def close(self) -> None:
        self.tx.stop_cyclic()
        self.rx.stop_cyclic()
        for bus in self.buses:
            bus.shutdown()


@pytest.fixture
def rigs():
    """make(...) -> a Rig; every rig made is closed after the test."""
    made: list[Rig] = []

    def make(**kw) -> Rig:
        r = Rig(**kw)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()


def encoded(name: str, counters) -> list[bytes]:
    return [CODEC.encode(name, VALUES[name], k) for k in counters]


# -- no fault: the fast path ----------------------------------------------------------------------------


def test_without_a_fault_the_wire_carries_exactly_what_the_codec_encodes(rigs):
    tapped: list[can.Message] = []
    r = rigs(tap=tapped)
    assert r.tx.faults.idle and r.tx.faults.active() == ()
    for name in VALUES:
        counters = r.send(name, 20)
        assert counters == [k % 16 for k in range(20)]
        assert r.wire() == encoded(name, counters)
    assert r.tx.frames_tx == 20 * len(VALUES) and r.tx.frames_dropped == 0 and len(tapped) == 20 * len(VALUES)
    assert r.rx.arrivals == dict.fromkeys(BENCH_OUT, 20)
    assert r.rx.last_arrival["BENCH_Sensor"] == CODEC.encode("BENCH_Sensor", VALUES["BENCH_Sensor"], 19)
    assert r.rx.supervisor.healthy and r.rx.e2e_errors == 0 and r.rx.frames_rx == 80
    assert r.counts() == {"timeout": 0, "crc": 0, "counter": 0, "stale": 0, "dlc": 0, "invalid": 0, "episodes": 0}


def test_an_active_fault_on_another_message_leaves_this_one_as_the_codec_encodes_it(rigs):
    r = rigs()
    r.tx.faults.start(FrameFault("BENCH_Vehicle", "drop"))
    r.tx.faults.start(FrameFault("BENCH_Sensor", "drop", direction="rx"))  # rx faults do not touch what we send
    assert not r.tx.faults.idle
    counters = r.send("BENCH_Sensor", 5)
    assert counters == [0, 1, 2, 3, 4] and r.wire() == encoded("BENCH_Sensor", counters)
    assert r.tx.faults.outgoing("BENCH_Sensor", VALUES["BENCH_Sensor"], 7) == (
        CODEC.encode("BENCH_Sensor", VALUES["BENCH_Sensor"], 7),
        7,
    )


# -- tx faults ------------------------------------------------------------------------------------------


def test_tx_drop_keeps_the_frame_off_the_wire_out_of_the_tap_and_out_of_frames_tx(rigs):
    tapped: list[can.Message] = []
    r = rigs(tap=tapped)
    r.tx.faults.start(FrameFault("BENCH_Sensor", "drop"))
    assert r.send("BENCH_Sensor", 10) == [None] * 10
    assert r.wire() == [] and tapped == []
    assert r.tx.frames_tx == 0 and r.tx.frames_dropped == 10
    assert r.tx.faults.hits == {"tx:BENCH_Sensor:drop": 10}
    assert r.rx.arrivals == {} and r.rx.frames_rx == 0


def test_tx_drop_every_third_frame_counted_from_the_start(rigs):
    r = rigs()
    r.send("BENCH_Sensor", 4)  # before the fault: counters 0..3
    r.wire()
    r.tx.faults.start(FrameFault("BENCH_Sensor", "drop", every=3))
    counters = r.send("BENCH_Sensor", 12)
    # the 3rd, 6th, 9th, 12th frame after the start are dropped; the counter still advances for them
    assert counters == [4, 5, None, 7, 8, None, 10, 11, None, 13, 14, None]
    assert r.wire() == encoded("BENCH_Sensor", [k for k in counters if k is not None])
    assert r.tx.frames_dropped == 4 and r.tx.frames_tx == 12 and r.tx.faults.hits["tx:BENCH_Sensor:drop"] == 4
    # a lost frame is a counter step of 2: within max_counter_delta, no counter fault
    assert r.rx.arrivals["BENCH_Sensor"] == 12 and r.counts()["counter"] == 0
    assert r.rx.supervisor.inputs["BENCH_Sensor"].fault == Fault.NONE


def _drop_pattern(seed: int, n: int = 1000) -> list[bool]:
    faults = FrameFaults(CODEC)
    faults.start(FrameFault("BENCH_Sensor", "drop", probability=0.5, seed=seed))
    return [faults.outgoing("BENCH_Sensor", VALUES["BENCH_Sensor"], k % 16) is None for k in range(n)]


def test_tx_drop_with_probability_is_seeded_and_takes_its_share(rigs):
    first, again, other = _drop_pattern(7), _drop_pattern(7), _drop_pattern(8)
    assert first == again and first != other
    # binomial(1000, 0.5): sd 15.8, so 400..600 is more than 6 sd either side
    assert 400 <= sum(first) <= 600 and 400 <= sum(other) <= 600
    # through a port: the same seed drops the same frames
    r = rigs()
    r.tx.faults.start(FrameFault("BENCH_Sensor", "drop", probability=0.5, seed=7))
    dropped = [k is None for k in r.send("BENCH_Sensor", 1000)]
    assert dropped == first and r.tx.frames_dropped == sum(first) and r.rx.arrivals["BENCH_Sensor"] == 1000 - sum(first)


def test_every_and_probability_together_hit_only_selected_frames():
    faults = FrameFaults(CODEC)
    faults.start(FrameFault("BENCH_Sensor", "drop", every=2, probability=0.5, seed=3))
    dropped = [faults.outgoing("BENCH_Sensor", VALUES["BENCH_Sensor"], 0) is None for _ in range(1000)]
    assert not any(dropped[0::2])  # the odd-numbered frames are never selected
    assert 200 <= sum(dropped[1::2]) <= 300  # binomial(500, 0.5): sd 11.2


def test_tx_corrupt_crc_is_caught_by_the_crc_check_only(rigs):
    r = rigs()
    r.warm("BENCH_Sensor")
    r.tx.faults.start(FrameFault("BENCH_Sensor", "corrupt_crc"))
    counters = r.send("BENCH_Sensor", 6)
    assert counters == [3, 4, 5, 6, 7, 8]
    good = encoded("BENCH_Sensor", counters)
    wire = r.wire()
    assert [w[0] ^ g[0] for w, g in zip(wire, good)] == [0xFF] * 6 and [w[1:] for w in wire] == [g[1:] for g in good]
    assert r.rx.arrivals["BENCH_Sensor"] == 9 and r.rx.e2e_errors == 6 and r.rx.latest["BENCH_Sensor"].counter == 2
    assert r.counts() == {"timeout": 0, "crc": 6, "counter": 0, "stale": 0, "dlc": 0, "invalid": 0, "episodes": 1}
    assert r.tx.faults.hits == {"tx:BENCH_Sensor:corrupt_crc": 6}


def test_tx_freeze_counter_is_caught_as_stale_frames_only(rigs):
    r = rigs()
    r.warm("BENCH_Sensor")  # counters 0, 1, 2
    r.tx.faults.start(FrameFault("BENCH_Sensor", "freeze_counter"))
    counters = r.send("BENCH_Sensor", 8)
    assert counters == [3] * 8
    wire = r.wire()
    assert wire == encoded("BENCH_Sensor", [3] * 8)  # a good CRC for the frozen counter
    assert [raw_counter(w) for w in wire] == [3] * 8
    # the first frozen frame is new (3 after 2), the next 7 repeat it: more than max_repeats = 4 is a stale-frame fault,
    # counted on the 5th, 6th and 7th repeat
    assert r.rx.e2e_errors == 0 and r.rx.arrivals["BENCH_Sensor"] == 11
    assert r.counts() == {"timeout": 0, "crc": 0, "counter": 0, "stale": 3, "dlc": 0, "invalid": 0, "episodes": 1}
    assert r.tx.faults.hits["tx:BENCH_Sensor:freeze_counter"] == 8


def test_tx_freeze_counter_every_other_frame(rigs):
    r = rigs()
    r.tx.faults.start(FrameFault("BENCH_Sensor", "freeze_counter", every=2))
    assert r.send("BENCH_Sensor", 6) == [0, 0, 2, 0, 4, 0]
    assert r.tx.faults.hits["tx:BENCH_Sensor:freeze_counter"] == 3


@pytest.mark.parametrize(("name", "length"), [("BENCH_Sensor", 5), ("BENCH_Battery", 7), ("BENCH_Vehicle", 7)])
def test_tx_wrong_dlc_is_caught_by_the_length_check_only(rigs, name, length):
    r = rigs()
    r.warm(name)
    r.tx.faults.start(FrameFault(name, "wrong_dlc"))
    counters = r.send(name, 4)
    assert counters == [3, 4, 5, 6]
    dbc_length = CODEC.spec(name).length
    for w, g in zip(r.wire(), encoded(name, counters)):
        assert len(w) == length
        if length > dbc_length:
            assert w == g + b"\x00"
        else:
            assert w == g[:length]
        assert w[:2] == g[:2]  # CRC and counter bytes still there
    assert r.rx.e2e_errors == 4 and r.rx.arrivals[name] == 7
    assert r.counts() == {"timeout": 0, "crc": 0, "counter": 0, "stale": 0, "dlc": 4, "invalid": 0, "episodes": 1}


def test_wrong_length():
    assert [wrong_length(n) for n in (0, 2, 4, 6, 7, 8)] == [1, 3, 5, 7, 8, 7]


def test_tx_sna_is_caught_by_the_range_check_only(rigs):
    r = rigs(inputs=("BENCH_Vehicle",), monitor=("BENCH_Sensor",))
    r.tx.faults.start(FrameFault("BENCH_Sensor", "sna"))  # its first payload signal: MasterCylPressure
    r.send("BENCH_Sensor", 3)
    wire = r.wire()
    assert [int.from_bytes(w[2:4], "little") for w in wire] == [65535] * 3
    d = CODEC.decode(0xB0, wire[0])  # the CRC is good
    assert math.isnan(d.values["MasterCylPressure"]) and d.in_range is False
    assert math.isnan(r.rx.latest["BENCH_Sensor"].values["MasterCylPressure"])  # monitored: NaN kept
    # supervised: invalid, nothing else; the last good reading stays
    s = rigs()
    s.warm("BENCH_Sensor")
    s.tx.faults.start(FrameFault("BENCH_Sensor", "sna", signal="MasterCylPressure"))
    s.send("BENCH_Sensor", 3)
    assert s.rx.e2e_errors == 0 and s.rx.latest["BENCH_Sensor"].values["MasterCylPressure"] == 8.0
    assert s.counts() == {"timeout": 0, "crc": 0, "counter": 0, "stale": 0, "dlc": 0, "invalid": 3, "episodes": 1}


@pytest.mark.parametrize(
    ("name", "signal", "raw", "physical"),
    [
        ("BENCH_Sensor", "MasterCylPressure", 25001, 250.01),  # 16 bits of 0.01 bar, max 250
        ("BENCH_Vehicle", "CvtRatio", 3001, 3.001),  # 12 bits of 0.001, max 3
        ("BCU_BrakeCmd", "ValveMode", 2, 2.0),  # 2 bits, max 1
        ("BENCH_Hydraulics", "AccumulatorPressure", 3001, 300.1),  # 12 bits of 0.1 bar, max 300
    ],
)
def test_tx_out_of_range_is_caught_by_the_range_check_only(rigs, name, signal, raw, physical):
    r = rigs(inputs=(name,))
    r.warm(name)
    r.tx.faults.start(FrameFault(name, "out_of_range", signal=signal))
    counters = r.send(name, 3)
    assert counters == [3, 4, 5]
    wire = r.wire()
    spec = CODEC.spec(name)
    for w, k in zip(wire, counters):
        codes = spec.message.decode(w, decode_choices=False, scaling=False)
        assert codes[signal] == raw
        good = spec.message.decode(CODEC.encode(name, VALUES[name], k), decode_choices=False, scaling=False)
        assert {s: v for s, v in codes.items() if s not in (signal, f"{name}_CRC")} == {
            s: v for s, v in good.items() if s not in (signal, f"{name}_CRC")
        }
        d = CODEC.decode(spec.frame_id, w)  # the CRC was recomputed: it decodes
        assert d.values[signal] == pytest.approx(physical) and d.in_range is False and d.counter == k
    assert r.rx.e2e_errors == 0 and r.rx.latest[name].counter == 2  # the last good frame stays
    assert r.counts() == {"timeout": 0, "crc": 0, "counter": 0, "stale": 0, "dlc": 0, "invalid": 3, "episodes": 1}


def test_tx_repeat_sends_the_previous_frame_again(rigs):
    r = rigs()
    r.tx.faults.start(FrameFault("BENCH_Sensor", "repeat", every=2))
    sent = []
    for k in range(6):
        sent.append(r.tx.send("BENCH_Sensor", {"MasterCylPressure": 10.0 + k}))
        r.rx.receive(r.t)
        r.t += STEP_S
    wire = r.wire()
    assert sent == [0, 0, 2, 2, 4, 4]
    assert wire[1] == wire[0] and wire[3] == wire[2] and wire[5] == wire[4]
    assert wire[0] == CODEC.encode("BENCH_Sensor", {"MasterCylPressure": 10.0}, 0)
    assert wire[2] == CODEC.encode("BENCH_Sensor", {"MasterCylPressure": 12.0}, 2)
    # isolated repeats are tolerated and not used: the receiver kept the frames it used
    assert r.rx.e2e_errors == 0 and r.counts()["counter"] == 0 and r.rx.arrivals["BENCH_Sensor"] == 6
    assert r.rx.latest["BENCH_Sensor"].values["MasterCylPressure"] == pytest.approx(14.0)
    assert r.tx.faults.hits["tx:BENCH_Sensor:repeat"] == 3


def test_tx_repeat_every_frame_sends_the_first_one_forever(rigs):
    r = rigs()
    r.send("BENCH_Sensor", 2)
    r.wire()
    r.tx.faults.start(FrameFault("BENCH_Sensor", "repeat"))
    sent = []
    for k in range(8):
        sent.append(r.tx.send("BENCH_Sensor", {"MasterCylPressure": 20.0 + k}))
        r.rx.receive(r.t)
        r.t += STEP_S
    wire = r.wire()
    assert sent == [2] * 8  # the first frame after the start goes out as it is, with its own counter
    assert wire == [CODEC.encode("BENCH_Sensor", {"MasterCylPressure": 20.0}, 2)] * 8
    assert r.tx.faults.hits["tx:BENCH_Sensor:repeat"] == 7
    # 7 repeats after a new frame: the 5th, 6th and 7th exceed max_repeats = 4
    assert r.counts() == {"timeout": 0, "crc": 0, "counter": 0, "stale": 3, "dlc": 0, "invalid": 0, "episodes": 1}


# -- rx faults ------------------------------------------------------------------------------------------


def test_rx_drop_the_frame_arrives_but_is_not_taken(rigs):
    r = rigs()
    r.rx.faults.start(FrameFault("BENCH_Sensor", "drop", direction="rx", every=2))
    assert r.send("BENCH_Sensor", 10) == list(range(10))
    assert len(r.wire()) == 10  # all went on the wire
    assert r.rx.arrivals["BENCH_Sensor"] == 10 and r.rx.frames_rx == 5
    assert r.rx.last_arrival["BENCH_Sensor"] == CODEC.encode("BENCH_Sensor", VALUES["BENCH_Sensor"], 9)
    assert r.rx.latest["BENCH_Sensor"].counter == 8  # the last one taken
    assert r.rx.faults.hits == {"rx:BENCH_Sensor:drop": 5} and r.rx.e2e_errors == 0
    assert r.counts()["counter"] == 0  # counter steps of 2


def test_rx_corrupt_crc_and_wrong_dlc_on_the_received_data(rigs):
    r = rigs()
    r.rx.faults.start(FrameFault("BENCH_Sensor", "corrupt_crc", direction="rx"))
    r.rx.faults.start(FrameFault("BENCH_Vehicle", "wrong_dlc", direction="rx", every=2))
    r.send("BENCH_Sensor", 4)
    r.send("BENCH_Vehicle", 4)
    assert r.wire() == encoded("BENCH_Sensor", range(4)) + encoded("BENCH_Vehicle", range(4))
    # last_arrival is the data as it came off the bus, before the rx fault
    assert r.rx.last_arrival["BENCH_Sensor"] == CODEC.encode("BENCH_Sensor", VALUES["BENCH_Sensor"], 3)
    assert r.rx.arrivals == {"BENCH_Sensor": 4, "BENCH_Vehicle": 4} and r.rx.frames_rx == 8
    assert r.rx.supervisor.inputs["BENCH_Sensor"].counts["crc"] == 4
    assert r.rx.supervisor.inputs["BENCH_Vehicle"].counts["dlc"] == 2
    assert r.rx.e2e_errors == 6 and r.rx.latest["BENCH_Vehicle"].counter == 2
    assert r.rx.faults.hits == {"rx:BENCH_Sensor:corrupt_crc": 4, "rx:BENCH_Vehicle:wrong_dlc": 2}


def test_rx_faults_change_a_copy_not_the_frame_received():
    faults = FrameFaults(CODEC)
    faults.start(FrameFault("BENCH_Vehicle", "wrong_dlc", direction="rx"))
    data = CODEC.encode("BENCH_Vehicle", VALUES["BENCH_Vehicle"], 5)
    msg = can.Message(arbitration_id=0xB1, is_extended_id=False, data=data, timestamp=1.5)
    out = faults.incoming(msg)
    assert out is not None and out is not msg
    assert bytes(out.data) == data[:7] and out.dlc == 7 and out.arbitration_id == 0xB1 and out.timestamp == 1.5
    assert bytes(msg.data) == data and msg.dlc == 8
    with pytest.raises(FrameError) as e:
        CODEC.decode(out.arbitration_id, out.data)
    assert e.value.kind == "dlc"
    other = can.Message(arbitration_id=0xB0, is_extended_id=False, data=b"1234")
    assert faults.incoming(other) is other  # no fault on BENCH_Sensor


def test_rx_faults_on_a_monitored_message(rigs):
    r = rigs(inputs=("BENCH_Vehicle",), monitor=("BENCH_Sensor",))
    r.rx.faults.start(FrameFault("BENCH_Sensor", "drop", direction="rx"))
    r.send("BENCH_Sensor", 3)
    assert r.rx.arrivals["BENCH_Sensor"] == 3 and "BENCH_Sensor" not in r.rx.latest and r.rx.frames_rx == 0
    r.rx.faults.stop(FrameFault("BENCH_Sensor", "drop", direction="rx"))
    r.rx.faults.start(FrameFault("BENCH_Sensor", "corrupt_crc", direction="rx"))
    r.send("BENCH_Sensor", 2)
    assert r.rx.arrivals["BENCH_Sensor"] == 5 and r.rx.e2e_errors == 2 and "BENCH_Sensor" not in r.rx.latest


# -- receive(until=...): the arrival ends the wait ------------------------------------------------------


def _frame(name: str, counter: int, corrupt: bool = False) -> can.Message:
    data = bytearray(CODEC.encode(name, VALUES[name], counter))
    if corrupt:
        data[0] ^= 0xFF
    return can.Message(arbitration_id=CODEC.spec(name).frame_id, is_extended_id=False, data=data)


def test_until_returns_on_the_arrival_of_a_bad_frame(rigs):
    r = rigs()
    r.sniffer.send(_frame("BENCH_Vehicle", 0))
    r.sniffer.send(_frame("BENCH_Sensor", 0, corrupt=True))
    r.sniffer.send(_frame("BENCH_Vehicle", 1))
    t0 = time.monotonic()
    got = r.rx.receive(0.0, timeout_s=2.0, until="BENCH_Sensor")
    assert time.monotonic() - t0 < 1.0  # it did not wait for a good sensor frame
    assert [d.name for d in got] == ["BENCH_Vehicle"] and r.rx.arrivals == {"BENCH_Vehicle": 1, "BENCH_Sensor": 1}
    assert r.rx.supervisor.inputs["BENCH_Sensor"].counts["crc"] == 1
    assert raw_counter(r.rx.last_arrival["BENCH_Sensor"]) == 0
    got = r.rx.receive(0.0)  # the frame after it is still waiting
    assert [(d.name, d.counter) for d in got] == [("BENCH_Vehicle", 1)]


def test_until_returns_on_a_frame_an_rx_fault_drops_and_on_a_good_one(rigs):
    r = rigs()
    r.rx.faults.start(FrameFault("BENCH_Sensor", "drop", direction="rx", every=2))
    for k in range(2):
        r.sniffer.send(_frame("BENCH_Vehicle", k))
        r.sniffer.send(_frame("BENCH_Sensor", k))
    t0 = time.monotonic()
    got = r.rx.receive(0.0, timeout_s=2.0, until="BENCH_Sensor")  # the 1st sensor frame: taken
    assert [(d.name, d.counter) for d in got] == [("BENCH_Vehicle", 0), ("BENCH_Sensor", 0)]
    got = r.rx.receive(0.005, timeout_s=2.0, until="BENCH_Sensor")  # the 2nd: dropped on arrival
    assert [(d.name, d.counter) for d in got] == [("BENCH_Vehicle", 1)]
    assert time.monotonic() - t0 < 1.0
    assert r.rx.arrivals == {"BENCH_Vehicle": 2, "BENCH_Sensor": 2} and r.rx.frames_rx == 3
    t0 = time.monotonic()
    assert r.rx.receive(0.01, timeout_s=0.05, until="BENCH_Sensor") == []  # nothing came: waited its timeout
    assert time.monotonic() - t0 >= 0.04


# -- control and errors ---------------------------------------------------------------------------------


def test_start_stop_idle_and_active():
    faults = FrameFaults(CODEC)
    drop = FrameFault("BENCH_Sensor", "drop", every=3)
    rx = FrameFault("BENCH_Sensor", "corrupt_crc", direction="rx")
    assert faults.idle and faults.active() == ()
    faults.start(drop)
    faults.start(rx)  # tx and rx of one message are two slots
    assert not faults.idle and faults.active() == (drop, rx)
    faults.stop(FrameFault("BENCH_Sensor", "drop"))  # not the active one (every=1): a no-op
    faults.stop(FrameFault("BENCH_Vehicle", "drop"))
    faults.stop(FrameFault("NO_SUCH_MESSAGE", "drop"))
    assert faults.active() == (drop, rx)
    faults.stop(rx)
    faults.stop(rx)
    assert faults.active() == (drop,)
    values = VALUES["BENCH_Sensor"]
    assert [faults.outgoing("BENCH_Sensor", values, 0) is None for _ in range(4)] == [False, False, True, False]
    faults.stop(drop)
    faults.start(drop)  # a restart counts from its start again
    assert [faults.outgoing("BENCH_Sensor", values, 0) is None for _ in range(3)] == [False, False, True]
    assert faults.hits == {"tx:BENCH_Sensor:drop": 2, "rx:BENCH_Sensor:corrupt_crc": 0}
    faults.stop(drop)
    assert faults.idle


def test_a_restarted_probability_fault_replays_its_draws():
    faults = FrameFaults(CODEC)
    fault = FrameFault("BENCH_Sensor", "drop", probability=0.3, seed=11)
    runs = []
    for _ in range(2):
        faults.start(fault)
        runs.append([faults.outgoing("BENCH_Sensor", VALUES["BENCH_Sensor"], 0) is None for _ in range(200)])
        faults.stop(fault)
    assert runs[0] == runs[1] and 30 <= sum(runs[0]) <= 90  # binomial(200, 0.3): mean 60, sd 6.5


def test_start_errors():
    faults = FrameFaults(CODEC)
    with pytest.raises(DbcError, match="NO_SUCH_MESSAGE"):
        faults.start(FrameFault("NO_SUCH_MESSAGE", "drop"))
    with pytest.raises(ValueError, match="VehicleSpeed has no SNA"):
        faults.start(FrameFault("BENCH_Vehicle", "sna", signal="VehicleSpeed"))
    with pytest.raises(ValueError, match="ClutchLocked has no SNA"):  # the default: the first payload signal
        faults.start(FrameFault("BENCH_Vehicle", "sna"))
    with pytest.raises(DbcError, match="no payload signal 'Nope'"):
        faults.start(FrameFault("BENCH_Sensor", "sna", signal="Nope"))
    with pytest.raises(DbcError, match="no payload signal 'BENCH_Sensor_Counter'"):
        faults.start(FrameFault("BENCH_Sensor", "out_of_range", signal="BENCH_Sensor_Counter"))
    with pytest.raises(ValueError, match="EchoCounter has no raw code above its DBC maximum 15"):
        faults.start(FrameFault("BCU_BrakeCmd", "out_of_range"))  # 4 bits, [0|15]
    assert faults.idle and faults.hits == {}
    first = FrameFault("BENCH_Sensor", "drop", every=2)
    faults.start(first)
    second = FrameFault("BENCH_Sensor", "corrupt_crc")
    with pytest.raises(ValueError) as e:
        faults.start(second)
    assert repr(first) in str(e.value) and repr(second) in str(e.value)
    with pytest.raises(ValueError, match="already active"):
        faults.start(first)
    assert faults.active() == (first,)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"kind": "explode"}, "tx kind 'explode' is not one of"),
        ({"kind": "freeze_counter", "direction": "rx"}, "rx kind 'freeze_counter'"),
        ({"kind": "drop", "direction": "sideways"}, "direction 'sideways'"),
        ({"kind": "drop", "every": 0}, "every must be"),
        ({"kind": "drop", "every": 1.5}, "every must be"),
        ({"kind": "drop", "probability": 0.0}, r"probability must be in \(0, 1\]"),
        ({"kind": "drop", "probability": 1.5}, r"probability must be in \(0, 1\]"),
        ({"kind": "drop", "probability": -0.1}, r"probability must be in \(0, 1\]"),
        ({"kind": "drop", "signal": "MasterCylPressure"}, "only given to sna and out_of_range"),
    ],
)
def test_fault_record_checks(kw, match):
    with pytest.raises(ValueError, match=match):
        FrameFault("BENCH_Sensor", **kw)


def test_every_kind_of_each_direction_is_accepted():
    for kind in TX_KINDS:
        assert FrameFault("BENCH_Sensor", kind).key == f"tx:BENCH_Sensor:{kind}"
    for kind in RX_KINDS:
        assert FrameFault("BENCH_Sensor", kind, direction="rx").key == f"rx:BENCH_Sensor:{kind}"
    assert FrameFault("BENCH_Sensor", "drop", probability=1.0).probability == 1.0


def raw_counter(data: bytes) -> int:
    return data[1] & 0x0F  # the E2E profile 2 alive counter: low nibble of byte 1
