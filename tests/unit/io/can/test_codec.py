"""The CAN contract (dbc/hil_bench.dbc) and its codec: round trips, ranges, E2E, bus load."""

from __future__ import annotations

import math
import random

import pytest
from cantools.autosar import compute_profile2_crc
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.io.can.codec import Codec, FrameError, profile2_crc

CODEC = Codec()


def test_contract_shape():
    names = {s.name for s in CODEC.specs}
    assert names == {
        "BCU_BrakeCmd",
        "BCU_Status",
        "BENCH_Sensor",
        "BENCH_Vehicle",
        "BENCH_Motor",
        "BENCH_Battery",
        "BENCH_Hydraulics",
    }
    assert CODEC.bitrate == 500_000
    for spec in CODEC.specs:
        assert spec.frame_id < 0x800 and not spec.message.is_extended_frame  # standard IDs
        assert spec.e2e, f"{spec.name} carries no alive counter and CRC"
        assert len(set(spec.data_ids)) == 16
        for sig in spec.message.signals:
            assert sig.minimum is not None and sig.maximum is not None, f"{spec.name}.{sig.name}: no range"
        for sig in spec.payload:
            s = spec.message.get_signal_by_name(sig)
            assert s.unit or s.length <= 2 or sig in ("CvtRatio", "FaultCount", "EchoCounter"), (
                f"{spec.name}.{sig} has no unit"
            )
    cycle = {s.name: s.cycle_time_s for s in CODEC.specs}
    assert cycle["BCU_BrakeCmd"] == cycle["BENCH_Sensor"] == cycle["BENCH_Vehicle"] == 0.01
    assert 0.02 <= cycle["BCU_Status"] <= 0.1
    # data IDs distinct across messages: a frame cannot pass for another one
    all_ids = [i for s in CODEC.specs for i in s.data_ids]
    assert len(all_ids) == len(set(all_ids))


def worst_case_bits(dlc: int) -> int:
    """Standard-ID frame with worst-case bit stuffing and the 3-bit interframe space
    (Davis et al. 2007): 8n + 47 + floor((34 + 8n - 1) / 4)."""
    return 8 * dlc + 47 + (34 + 8 * dlc - 1) // 4


def test_worst_case_bus_load_is_at_most_15_percent():
    assert worst_case_bits(8) == 135
    load = sum(worst_case_bits(s.length) / s.cycle_time_s for s in CODEC.specs) / CODEC.bitrate
    assert load <= 0.15, f"worst-case bus load {load:.1%}"
    assert load > 0.05  # the sum really covers the frames


def _values(spec, pick):
    return {sig: pick(*spec.limits[sig], spec.message.get_signal_by_name(sig)) for sig in spec.payload}


@pytest.mark.parametrize("name", [s.name for s in CODEC.specs])
def test_round_trip_at_range_limits_and_random_values(name):
    spec = CODEC.spec(name)
    rng = random.Random(name)
    cases = [_values(spec, lambda lo, hi, s: lo), _values(spec, lambda lo, hi, s: hi)]
    cases += [_values(spec, lambda lo, hi, s: lo + (hi - lo) * rng.random()) for _ in range(200)]
    for k, values in enumerate(cases):
        counter = k % 16
        data = CODEC.encode(name, values, counter)
        assert len(data) == spec.length
        got = CODEC.decode(spec.frame_id, data)
        assert got.name == name and got.counter == counter and got.in_range
        for sig, x in values.items():
            scale = spec.message.get_signal_by_name(sig).scale
            assert got.values[sig] == pytest.approx(x, abs=scale / 2 + 1e-9), sig  # nearest raw step


@pytest.mark.parametrize("name", [s.name for s in CODEC.specs])
def test_out_of_range_is_clamped_never_wrapped(name):
    spec = CODEC.spec(name)
    for side, pick in (("low", lambda lo, hi, s: lo - 1000.0), ("high", lambda lo, hi, s: hi + 1e6)):
        got = CODEC.decode(spec.frame_id, CODEC.encode(name, _values(spec, pick), 3))
        for sig in spec.payload:
            lo, hi = spec.limits[sig]
            want = lo if side == "low" else hi
            scale = spec.message.get_signal_by_name(sig).scale
            assert got.values[sig] == pytest.approx(want, abs=scale / 2 + 1e-9), (side, sig)


def test_nan_is_sna_where_the_dbc_has_one_and_an_error_elsewhere():
    got = CODEC.decode(0xB0, CODEC.encode("BENCH_Sensor", {"MasterCylPressure": math.nan}, 1))
    assert math.isnan(got.values["MasterCylPressure"]) and not got.in_range
    with pytest.raises(ValueError, match="VehicleSpeed is NaN"):
        CODEC.encode("BENCH_Vehicle", {"ClutchLocked": 1, "VehicleSpeed": math.nan, "MotorSpeed": 0, "CvtRatio": 1}, 0)
    with pytest.raises(ValueError, match="signal CvtRatio missing"):
        CODEC.encode("BENCH_Vehicle", {"ClutchLocked": 1, "VehicleSpeed": 1, "MotorSpeed": 0}, 0)


def test_a_raw_code_past_the_dbc_range_decodes_out_of_range():
    """Another sender (a real BCU) may put any raw code on the bus: 12 bits reach 204.75 N m, past the
    DBC's 200 N m; the value is kept as sent, and the frame is marked for supervision to refuse."""
    spec = CODEC.spec("BCU_BrakeCmd")
    raw = {
        "BCU_BrakeCmd_CRC": 0,
        "BCU_BrakeCmd_Counter": 2,
        "EchoCounter": 0,
        "RegenTorqueRequest": 4095,
        "FrontPressureRequest": 0,
        "ValveMode": 0,
    }
    data = bytearray(spec.message.encode(raw, scaling=False, strict=False))
    data[0] = profile2_crc(data, spec.data_ids[2])
    got = CODEC.decode(spec.frame_id, bytes(data))
    assert got.values["RegenTorqueRequest"] == pytest.approx(204.75) and not got.in_range


@settings(max_examples=300, deadline=None)
@given(st.binary(min_size=2, max_size=8), st.integers(0, 255))
def test_profile2_crc_is_cantools_profile2_crc(payload, data_id):
    assert profile2_crc(payload, data_id) == compute_profile2_crc(payload, data_id)


def test_e2e_profile2_crc_and_counter_layout():
    spec = CODEC.spec("BCU_BrakeCmd")
    values = {"EchoCounter": 4, "RegenTorqueRequest": 25.0, "FrontPressureRequest": 4.2, "ValveMode": 1}
    for counter in range(16):
        data = CODEC.encode("BCU_BrakeCmd", values, counter)
        assert data[1] & 0x0F == counter  # profile 2: counter in the low nibble of byte 1
        assert data[0] == compute_profile2_crc(data, spec.data_ids[counter])  # CRC in byte 0
    data = bytearray(CODEC.encode("BCU_BrakeCmd", values, 5))
    for byte in range(len(data)):
        for bit in range(8):
            corrupt = bytearray(data)
            corrupt[byte] ^= 1 << bit
            with pytest.raises(FrameError) as e:
                CODEC.decode(spec.frame_id, corrupt)
            assert e.value.kind == "crc"  # every single-bit error is caught
    with pytest.raises(FrameError) as e:
        CODEC.decode(spec.frame_id, bytes(data[:-1]))
    assert e.value.kind == "dlc"
    with pytest.raises(FrameError) as e:
        CODEC.decode(0x7FF, bytes(data))
    assert e.value.kind == "unknown"
    # the same payload under another message's data IDs fails: frames cannot be confused
    sensor = CODEC.encode("BENCH_Sensor", {"MasterCylPressure": 8.0}, 2)
    status_like = bytes(sensor)  # same length as BCU_Status (4 bytes)
    with pytest.raises(FrameError):
        CODEC.decode(CODEC.spec("BCU_Status").frame_id, status_like)
