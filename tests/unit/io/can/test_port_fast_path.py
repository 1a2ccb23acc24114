"""The port's fast path (send_fields without faults: the fields straight into the frame; reader()) against
the way it went before, through to_wire(), codec.encode() and fields(): the same frames, the same errors
with the same side effects, the same values."""

from __future__ import annotations

import math
from itertools import count

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.bcu.node import MEASURED
from hil.bcu.regen import Measurements
from hil.io.can.bus import BusSettings, open_bus
from hil.io.can.codec import Codec
from hil.io.can.faults import FrameFault
from hil.io.can.port import CanPort
from hil.io.can.signals import FIELDS

CODEC = Codec()
_channels = count()


class Wire:
    """Two ports on one in-process channel, the sender's frames tapped."""

    def __init__(self) -> None:
        channel = f"test-port-{next(_channels)}"
        self.frames: list[tuple[int, bytes]] = []
        self.tx = CanPort(
            open_bus(BusSettings("hil_handover", channel)),
            CODEC,
            (),
            "TX",
            tap=lambda m: self.frames.append((m.arbitration_id, bytes(m.data))),
        )
        self.rx = CanPort(open_bus(BusSettings("hil_handover", channel)), CODEC, [n for n, _ in MEASURED], "RX")

    def close(self) -> None:
        self.tx.close()
        self.rx.close()


@pytest.fixture
def wire():
    w = Wire()
    yield w
    w.close()


def _field_values(name: str) -> st.SearchStrategy[dict[str, object]]:
    value = st.floats(allow_nan=True, allow_infinity=True) | st.floats(-10.0, 400.0) | st.booleans()
    return st.fixed_dictionaries({f.name: value for f in FIELDS[name]})


@st.composite
def _sends(draw: st.DrawFn) -> list[tuple[str, dict[str, object]]]:
    names = sorted(FIELDS)
    return [(n, draw(_field_values(n))) for n in draw(st.lists(st.sampled_from(names), min_size=1, max_size=12))]


def _outcome(call):  # type: ignore[no-untyped-def]
    try:
        return ("ok", call())
    except (KeyError, ValueError, TypeError) as e:
        return ("raised", type(e), str(e))


@settings(max_examples=200, deadline=None)
@given(sends=_sends())
def test_send_fields_puts_out_what_to_wire_and_send_did(sends):
    fast, slow = Wire(), Wire()
    try:
        for name, fields in sends:
            a = _outcome(lambda name=name, fields=fields: fast.tx.send_fields(name, fields))
            b = _outcome(lambda name=name, fields=fields: slow.tx.send(name, slow.tx.signals[name].to_wire(fields)))
            assert a == b, (name, fields)
        assert fast.frames == slow.frames
        assert fast.tx.frames_tx == slow.tx.frames_tx
        assert all(fast.tx.next_counter(n) == slow.tx.next_counter(n) for n in FIELDS)
    finally:
        fast.close()
        slow.close()


def test_a_field_missing_or_nan_fails_as_before_the_counter_with_it(wire):
    """A missing field fails before the alive counter moves (to_wire() raised first); NaN where the DBC
    has no SNA value fails in the encoder, after it moved (send() took the counter first)."""
    tx = wire.tx
    with pytest.raises(KeyError, match="speed_kmh"):
        tx.send_fields("BENCH_Vehicle", {"clutch_locked": True, "motor_speed_rad_s": 1.0, "ratio": 1.0})
    assert tx.next_counter("BENCH_Vehicle") == 0
    with pytest.raises(ValueError, match="VehicleSpeed is NaN"):
        fields = {"clutch_locked": True, "speed_kmh": math.nan, "motor_speed_rad_s": 1.0, "ratio": 1.0}
        tx.send_fields("BENCH_Vehicle", fields)
    assert tx.next_counter("BENCH_Vehicle") == 2 and wire.frames == []


def test_with_a_fault_active_send_fields_goes_the_faults_way(wire):
    tx = wire.tx
    tx.faults.start(FrameFault("BENCH_Sensor", "drop", every=2))
    for k in range(4):
        tx.send_fields("BENCH_Sensor", {"master_cylinder_bar": float(k)})
    assert len(wire.frames) == 2 and tx.frames_dropped == 2


@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_reader_reads_what_fields_would(data):
    w = Wire()
    try:
        assert w.rx.reader(MEASURED)() is None  # no frame yet
        for k in range(3):
            for name in ("BENCH_Sensor", "BENCH_Vehicle", "BENCH_Battery", "BENCH_Motor"):
                fields = data.draw(_field_values(name).filter(lambda f: all(not _is_nan(x) for x in f.values())))
                if name == "BENCH_Sensor" and data.draw(st.booleans()):
                    fields["master_cylinder_bar"] = math.nan  # SNA: NaN comes back
                w.tx.send_fields(name, fields)
            w.rx.receive(k * 0.01)
        fields = w.rx.fields
        read = w.rx.reader(MEASURED)()
        if all(w.rx.fields(n) is not None for n, _ in MEASURED):
            want = tuple(fields(n)[f] for n, f in MEASURED)  # type: ignore[index]
            assert read is not None and repr(Measurements(*read)) == repr(Measurements(*want))
        else:
            assert read is None
    finally:
        w.close()


def _is_nan(x: object) -> bool:
    return isinstance(x, float) and math.isnan(x)


def test_last_arrival_is_the_frame_as_it_came(wire):
    wire.tx.send_fields("BENCH_Sensor", {"master_cylinder_bar": 12.0})
    wire.rx.receive(0.0)
    sent = wire.frames[-1][1]
    raw = wire.rx.last_arrival["BENCH_Sensor"]
    assert raw == sent and bytes(raw) == sent and isinstance(raw, bytes | bytearray)
    assert isinstance(can.Message(data=raw).data, bytearray)
