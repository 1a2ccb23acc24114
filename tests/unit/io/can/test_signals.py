"""The signal map and send schedule of dbc/hil_bench.dbc: every payload signal has one field, conversions are
exact inverses where the two sides need them, a DBC without the bench's messages is refused at load."""

from __future__ import annotations

import math
import shutil

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.errors import DbcError
from hil.io.can.codec import DEFAULT_DBC, Codec
from hil.io.can.signals import FIELDS, INLINE, SendSchedule, SignalMap
from hil.units import RPM

CODEC = Codec()
SIGNALS = SignalMap(CODEC)


def test_every_payload_signal_of_the_dbc_has_exactly_one_field():
    for spec in CODEC.specs:
        fields = FIELDS[spec.name]
        assert sorted(f.signal for f in fields) == sorted(spec.payload)
        names = [f.name for f in fields]
        assert len(set(names)) == len(names)


def test_fields_convert_to_the_dbc_units_and_back():
    m = SIGNALS["BENCH_Vehicle"]
    wire = m.to_wire({"clutch_locked": True, "speed_kmh": 36.0, "motor_speed_rad_s": 300.0, "ratio": 0.8})
    assert wire == {"ClutchLocked": True, "VehicleSpeed": 36.0, "MotorSpeed": 300.0 / RPM, "CvtRatio": 0.8}
    back = m.from_wire({"ClutchLocked": 1.0, "VehicleSpeed": 36.0, "MotorSpeed": 2864.75, "CvtRatio": 0.8})
    assert back["clutch_locked"] is True and back["motor_speed_rad_s"] == 2864.75 * RPM
    b = SIGNALS["BENCH_Battery"]
    assert b.to_wire({"soc_pct": 60.0, "charge_limit_w": 12_345.0}) == {"BatterySoc": 60.0, "ChargePowerLimit": 12.345}
    assert b.from_wire({"BatterySoc": 60.0, "ChargePowerLimit": 12.34})["charge_limit_w"] == 12.34 * 1e3


def test_through_the_codec_a_value_comes_back_within_the_dbc_resolution():
    m = SIGNALS["BENCH_Vehicle"]
    fields = {"clutch_locked": False, "speed_kmh": 47.123, "motor_speed_rad_s": 250.0, "ratio": 1.234}
    d = CODEC.decode(m.spec.frame_id, CODEC.encode("BENCH_Vehicle", m.to_wire(fields), 7))
    back = m.from_wire(d.values)
    assert back["clutch_locked"] is False
    assert back["speed_kmh"] == pytest.approx(47.123, abs=0.005)  # 0.01 km/h per bit
    assert back["motor_speed_rad_s"] == pytest.approx(250.0, abs=0.125 * RPM)  # 0.25 rpm per bit
    assert back["ratio"] == pytest.approx(1.234, abs=0.0005)


def test_not_available_stays_nan_both_ways():
    m = SIGNALS["BENCH_Sensor"]
    wire = m.to_wire({"master_cylinder_bar": math.nan})
    d = CODEC.decode(m.spec.frame_id, CODEC.encode("BENCH_Sensor", wire, 0))
    assert math.isnan(m.from_wire(d.values)["master_cylinder_bar"]) and not d.in_range


def test_the_command_echo_is_an_int_and_the_valve_mode_a_bool():
    m = SIGNALS["BCU_BrakeCmd"]
    got = m.from_wire({"EchoCounter": 11.0, "RegenTorqueRequest": 12.5, "FrontPressureRequest": 3.1, "ValveMode": 1.0})
    assert got == {"echo_counter": 11, "regen_torque_nm": 12.5, "front_pressure_bar": 3.1, "regulate": True}
    assert type(got["echo_counter"]) is int


def test_send_schedule_follows_gen_msg_cycle_time():
    names = ("BENCH_Vehicle", "BENCH_Battery", "BENCH_Hydraulics", "BENCH_Sensor")
    s = SendSchedule((CODEC.spec(n) for n in names), 0.01)
    assert s.due(0) == names and s.due(2) == names and s.due(1000) == names
    assert s.due(1) == ("BENCH_Vehicle", "BENCH_Sensor") == s.due(999)
    status = SendSchedule([CODEC.spec("BCU_BrakeCmd"), CODEC.spec("BCU_Status")], 0.01)
    assert [k for k in range(20) if "BCU_Status" in status.due(k)] == [0, 5, 10, 15]


def test_a_cycle_time_that_is_no_multiple_of_the_base_cycle_is_refused():
    with pytest.raises(DbcError, match="BENCH_Battery: its cycle time 20 ms is not a whole number"):
        SendSchedule([CODEC.spec("BENCH_Battery")], 0.015)


def _dbc_without(tmp_path, text_out: str, text_in: str = "") -> Codec:
    path = tmp_path / "user.dbc"
    shutil.copy(DEFAULT_DBC, path)
    text = path.read_text()
    assert text_out in text
    path.write_text(text.replace(text_out, text_in))
    return Codec(path)


def test_a_dbc_without_a_message_the_bench_exchanges_is_refused_naming_it(tmp_path):
    text = DEFAULT_DBC.read_text()
    start = text.index("BO_ 208 BCU_Status")
    text = text[:start] + text[text.index("\n\n", start) + 2 :]  # the message and its signals
    path = tmp_path / "user.dbc"
    path.write_text("\n".join(line for line in text.splitlines() if " 208 " not in line))  # and its attributes
    with pytest.raises(DbcError, match=r"user\.dbc: no message BCU_Status"):
        SignalMap(Codec(path))


def test_a_dbc_whose_message_lacks_a_signal_is_refused_naming_both(tmp_path):
    codec = _dbc_without(tmp_path, ' SG_ RearPressure : 40|12@1+ (0.1,0) [0|250] "bar" BCU\n')
    with pytest.raises(DbcError, match=r"BENCH_Hydraulics has signals .*; the bench expects .*RearPressure"):
        SignalMap(codec)


@settings(max_examples=300, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True) | st.integers(-(2**40), 2**40) | st.booleans())
def test_inlined_conversions_are_their_functions(x):
    """The compiled mappings write these conversions out (signals.INLINE): the same value, to the bit."""
    for fn, expression in INLINE.items():
        try:
            want = fn(x)
        except (ValueError, OverflowError) as e:  # int(nan), int(inf)
            with pytest.raises(type(e)):
                eval(expression.format(x="x"), {}, {"x": x})
            continue
        got = eval(expression.format(x="x"), {}, {"x": x})
        assert type(got) is type(want) and repr(got) == repr(want), (fn.__name__, x, got, want)
