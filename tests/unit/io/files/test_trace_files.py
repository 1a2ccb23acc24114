"""Replay traces: CSV files and CAN logs (written here by python-can's own writers), units, validation
errors that name file and line or frame, the window and resampling."""

import dataclasses
import importlib.util
import math
import sys

import can
import cantools
import numpy as np
import pytest

from hil.io.can.codec import Codec
from hil.io.files.trace import Trace, TraceError, load_trace, resample
from hil.io.record.schema import COLUMNS

CODEC = Codec()
# MasterCylPressure is 16 bits of 0.01 bar: a decoded value is within half a step of the one encoded
PRESSURE_LSB_BAR = CODEC.spec("BENCH_Sensor").message.get_signal_by_name("MasterCylPressure").scale
PRESSURES_BAR = [0.0, 1.234, 12.345, 55.555, 99.994, 120.0, 80.5, 3.0]
T0 = 1_700_000_000.0  # epoch-like absolute timestamps, as a live log has them
DT = 0.01
HAS_ASAMMDF = importlib.util.find_spec("asammdf") is not None
WRITERS = {"candump": ("log", can.CanutilsLogWriter), "asc": ("asc", can.ASCWriter), "blf": ("blf", can.BLFWriter)}
LOG_TIME_TOL_S = 2e-6  # candump and asc print microseconds; epoch floats carry ~0.2 us


def _write(tmp_path, name: str, text: str):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _sensor(p_bar: float, k: int, t: float) -> can.Message:
    return can.Message(
        timestamp=t,
        arbitration_id=0x0B0,
        is_extended_id=False,
        data=CODEC.encode("BENCH_Sensor", {"MasterCylPressure": p_bar}, k),
    )


def _vehicle(t: float) -> can.Message:
    """A frame of another message: the loader must skip it."""
    data = CODEC.encode(
        "BENCH_Vehicle", {"ClutchLocked": 1, "VehicleSpeed": 50.0, "MotorSpeed": 2000.0, "CvtRatio": 1.0}, 0
    )
    return can.Message(timestamp=t, arbitration_id=0x0B1, is_extended_id=False, data=data)


def _bus(pressures=PRESSURES_BAR, dt=DT) -> list[can.Message]:
    """Sensor frames every dt, a vehicle frame before each: sensor k is frame 2k + 1 of the log."""
    out = []
    for k, p in enumerate(pressures):
        out += [_vehicle(T0 + k * dt - 0.002), _sensor(p, k, T0 + k * dt)]
    return out


def _log(tmp_path, fmt: str, messages, name: str = "bus"):
    ext, writer = WRITERS[fmt]
    path = tmp_path / f"{name}.{ext}"
    w = writer(str(path))
    for m in messages:
        w.on_message_received(m)
    w.stop()
    return path


def _error(path, blame=None, **kwargs) -> str:
    """The TraceError of loading `path`; it must name the file at fault (the trace, or `blame`) first."""
    with pytest.raises(TraceError) as info:
        load_trace(path, **kwargs)
    message = str(info.value)
    assert message.startswith(f"{blame or path}: "), message
    return message


# --- CSV -----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("column", "kind", "factor"),
    [
        ("master_cylinder_bar", "pressure_bar", 1.0),
        ("master_cylinder_kpa", "pressure_bar", 0.01),
        ("pedal_force_n", "pedal_force_n", 1.0),
        ("brake_travel_mm", "pedal_travel_mm", 1.0),
        ("brake_travel_fraction", "pedal_travel_fraction", 1.0),
    ],
)
def test_csv_brake_columns_give_their_kind_in_its_unit(tmp_path, column, kind, factor):
    values = [0.0, 0.25, 0.5, 1.0]
    path = _write(
        tmp_path, "t.csv", f"time_s,{column}\n" + "".join(f"{2 + 0.1 * k!r},{v!r}\n" for k, v in enumerate(values))
    )
    trace = load_trace(path)
    assert trace.kind == kind and trace.source == str(path)
    np.testing.assert_allclose(trace.t_s, [0.0, 0.1, 0.2, 0.3], atol=1e-12)  # from the first sample
    np.testing.assert_allclose(trace.brake, np.array(values) * factor)
    assert trace.accelerator is None and trace.target_speed_mps is None
    assert trace.duration_s == pytest.approx(0.3)


def test_csv_time_in_ms_accelerator_and_target_speed(tmp_path):
    path = _write(
        tmp_path,
        "t.csv",
        "# a comment\n\nTime_ms , Pedal_Force_N,accelerator,target_speed_kmh\n"
        "0,0,0.5,36\n250,100,0,18\n500,150.5,0,0\n",
    )
    trace = load_trace(path)
    np.testing.assert_allclose(trace.t_s, [0.0, 0.25, 0.5])
    np.testing.assert_allclose(trace.brake, [0.0, 100.0, 150.5])
    np.testing.assert_allclose(trace.accelerator, [0.5, 0.0, 0.0])
    np.testing.assert_allclose(trace.target_speed_mps, [10.0, 5.0, 0.0])


def test_a_bench_records_signals_csv_replays_its_pedal_force(tmp_path):
    # the record's own header; its pressures (master_cylinder_bar, sensor_bar) are outputs of the run
    rows = []
    for k in range(4):
        row = dict.fromkeys(COLUMNS, 1.0)
        row.update(
            t_s=0.01 * (k + 1),
            brake_pedal_force_n=10.0 * k,
            master_cylinder_bar=99.0,
            sensor_bar=math.nan,
            accelerator=0.1 * k,
            target_speed_kmh=3.6 * k,
        )
        rows.append(",".join(repr(row[c]) for c in COLUMNS))
    path = _write(tmp_path, "signals.csv", ",".join(COLUMNS) + "\n" + "\n".join(rows) + "\n")
    trace = load_trace(path)
    assert trace.kind == "pedal_force_n"
    np.testing.assert_allclose(trace.t_s, [0.0, 0.01, 0.02, 0.03], atol=1e-12)
    np.testing.assert_allclose(trace.brake, [0.0, 10.0, 20.0, 30.0])
    np.testing.assert_allclose(trace.accelerator, [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(trace.target_speed_mps, [0.0, 1.0, 2.0, 3.0])


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", "empty file"),
        ("# only a comment\n", "line 1: empty file"),
        ("time_s,master_cylinder_bar\n", "line 1: header row but no data rows"),
        ("time_s,pressure\n0,1\n1,2\n", "line 1: column 'pressure' looks like a brake column but has no unit"),
        ("time_s,pressure_psi\n0,1\n1,2\n", "line 1: column 'pressure_psi' looks like a brake column"),
        ("time,master_cylinder_bar\n0,1\n1,2\n", "line 1: column 'time' looks like a time column"),
        ("time_s,pedal_force_n,accelerator_pct\n0,1,0\n1,2,0\n", "line 1: column 'accelerator_pct' looks like"),
        ("time_s,speed_kmh\n0,1\n1,2\n", "line 1: no brake column; accepted: brake_travel_mm"),
        ("time_s,pedal_force_n,master_cylinder_bar\n0,1,2\n", "line 1: several brake columns"),
        ("time_s,pedal_force_n\n0,1\n0.2,2\n0.1,3\n", "line 4: time is before the previous sample's (line 3)"),
        ("time_s,pedal_force_n\n0,1\n# gap\n0,2\n", "line 4: time repeats the previous sample's (line 2)"),
        ("time_s,pedal_force_n\n0,1\n0.1,nan\n", "line 3: pedal_force_n is nan (not a finite number)"),
        ("time_s,pedal_force_n\n0,1\ninf,2\n", "line 3: time is inf"),
        ("time_s,master_cylinder_bar\n0,1\n0.1,-0.5\n", "line 3: master_cylinder_bar -0.5 must be within 0..250"),
        ("time_s,pedal_force_n\n0,-1\n0.1,0\n", "line 2: pedal_force_n -1 must be within 0..2000"),
        ("time_s,brake_travel_mm\n0,0\n0.1,-2\n", "line 3: brake_travel_mm -2 must be within 0..300"),
        ("time_s,brake_travel_fraction\n0,0\n0.1,1.01\n", "line 3: brake_travel_fraction 1.01 must be within 0..1"),
        ("time_s,pedal_force_n,accelerator\n0,0,0\n0.1,0,1.5\n", "line 3: accelerator 1.5 must be within 0..1"),
        ("time_s,pedal_force_n,accelerator\n0,0,-0.1\n0.1,0,0\n", "line 2: accelerator -0.1 must be within 0..1"),
        ("time_s,pedal_force_n\n0,0\n0.5,1\n1.2,1\n", "line 4: 0.7 s after the previous sample (line 3), longer"),
        ("time_s,pedal_force_n\n0,0\n0.1,one\n", "line 3: 'pedal_force_n' cell 'one' is not a number"),
        ("time_s,pedal_force_n\n0,0\n0.1\n", "line 3: missing 'pedal_force_n' cell"),
        ("time_s,pedal_force_n\n0,0\n", "line 2: a single sample"),
    ],
)
def test_csv_errors_name_file_and_line(tmp_path, text, expected):
    assert expected in _error(_write(tmp_path, "bad.csv", text))


def test_csv_unknown_unit_lists_what_is_accepted(tmp_path):
    message = _error(_write(tmp_path, "bad.csv", "time_s,pressure_psi\n0,1\n1,2\n"))
    for accepted in (
        "brake_travel_mm",
        "brake_travel_fraction",
        "pedal_force_n",
        "master_cylinder_bar",
        "master_cylinder_kpa",
    ):
        assert accepted in message


def test_max_gap_is_a_parameter(tmp_path):
    path = _write(tmp_path, "t.csv", "time_s,pedal_force_n\n0,0\n0.5,1\n1.2,1\n")
    assert load_trace(path, max_gap_s=1.0).duration_s == pytest.approx(1.2)


# --- format detection ----------------------------------------------------------------------------


def test_unknown_format_and_extension_content_mismatch(tmp_path):
    assert "unknown format" in _error(_write(tmp_path, "trace.xyz", "just some words\n"))
    assert "unknown format 'excel'" in _error(
        _write(tmp_path, "t.csv", "time_s,pedal_force_n\n0,0\n0.1,0\n"), fmt="excel"
    )
    csv_as_log = _write(tmp_path, "trace.log", "time_s,pedal_force_n\n0,0\n0.1,0\n")
    assert "extension '.log' means candump but the content looks like csv" in _error(csv_as_log)
    assert load_trace(csv_as_log, fmt="csv").kind == "pedal_force_n"  # the override wins


def test_content_decides_when_the_extension_says_nothing(tmp_path):
    blf = _log(tmp_path, "blf", _bus())
    renamed = blf.rename(tmp_path / "capture.bin")
    assert load_trace(renamed).kind == "pressure_bar"
    txt = _write(tmp_path, "t.txt", "time_s,master_cylinder_bar\n0,1\n0.1,2\n")
    assert load_trace(txt).kind == "pressure_bar"


# --- CAN logs ------------------------------------------------------------------------------------


@pytest.mark.parametrize("fmt", ["candump", "asc", "blf"])
def test_can_logs_give_the_sensor_pressure_at_the_frames_timestamps(tmp_path, fmt):
    path = _log(tmp_path, fmt, _bus())
    trace = load_trace(path)
    assert trace.kind == "pressure_bar" and trace.source == str(path)
    np.testing.assert_allclose(trace.brake, PRESSURES_BAR, atol=PRESSURE_LSB_BAR / 2 + 1e-9)
    np.testing.assert_allclose(trace.t_s, np.arange(len(PRESSURES_BAR)) * DT, atol=LOG_TIME_TOL_S)
    assert trace.accelerator is None and trace.target_speed_mps is None


def test_mf4_log(tmp_path):
    if not HAS_ASAMMDF:
        pytest.skip("asammdf is not installed (optional extra hil-bench[mf4]): python-can cannot write MF4")
    path = tmp_path / "bus.mf4"
    w = can.MF4Writer(str(path))
    for m in _bus():
        w.on_message_received(m)
    w.stop()
    trace = load_trace(path)
    np.testing.assert_allclose(trace.brake, PRESSURES_BAR, atol=PRESSURE_LSB_BAR / 2 + 1e-9)
    np.testing.assert_allclose(trace.t_s, np.arange(len(PRESSURES_BAR)) * DT, atol=LOG_TIME_TOL_S)


def test_mf4_without_asammdf_says_to_install_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "asammdf", None)  # as on a machine without the extra: find_spec is None
    path = tmp_path / "bus.mf4"
    path.write_bytes(b"MDF     4.10    " + bytes(48))
    assert "hil-bench[mf4]" in _error(path)


USER_DBC = """VERSION ""

NS_ :

BS_:

BU_: ECU

BO_ 291 BrakeStatus: 2 ECU
 SG_ BrakePressure : 0|16@1+ (0.1,0) [0|6000] "kPa" ECU

VAL_ 291 BrakePressure 65535 "SNA" ;
"""
USER_KPA_LSB = 0.1


def _user_dbc(tmp_path, text=USER_DBC):
    path = tmp_path / "car.dbc"
    path.write_text(text, encoding="utf-8")
    return path, cantools.database.load_file(str(path))


def _user_frames(db, kpa, raw=None) -> list[can.Message]:
    msg = db.get_message_by_name("BrakeStatus")
    out = [_sensor(1.0, 0, T0 - 0.005)]  # the project's sensor frame: another id for this DBC
    for k, x in enumerate(kpa):
        data = msg.encode({"BrakePressure": x}) if raw is None or k != raw[0] else raw[1]
        out.append(can.Message(timestamp=T0 + k * DT, arbitration_id=291, is_extended_id=False, data=data))
    return out


@pytest.mark.parametrize("signal", ["BrakeStatus.BrakePressure", "BrakePressure"])
def test_a_user_dbc_signal_in_kpa_becomes_bar(tmp_path, signal):
    dbc, db = _user_dbc(tmp_path)
    kpa = [0.0, 150.3, 4999.9, 1234.5]
    path = _log(tmp_path, "candump", _user_frames(db, kpa))
    trace = load_trace(path, dbc=dbc, signal=signal)
    assert trace.kind == "pressure_bar"
    np.testing.assert_allclose(trace.brake, np.array(kpa) * 0.01, atol=USER_KPA_LSB * 0.01 / 2 + 1e-12)


def test_a_user_dbc_signal_that_does_not_exist_lists_some_that_do(tmp_path):
    dbc, db = _user_dbc(tmp_path)
    path = _log(tmp_path, "candump", _user_frames(db, [1.0, 2.0]))
    message = _error(path, blame=dbc, dbc=dbc, signal="MasterCylPressure")
    assert "no signal 'MasterCylPressure'" in message
    assert "BrakeStatus.BrakePressure" in message


@pytest.mark.parametrize(
    ("unit", "expected"),
    [('""', "no unit; accepted: bar, kPa"), ('"psi"', "unit 'psi' is not a pressure unit we accept")],
)
def test_a_user_dbc_signal_without_a_pressure_unit_is_an_error(tmp_path, unit, expected):
    dbc, db = _user_dbc(tmp_path, USER_DBC.replace('"kPa"', unit))
    path = _log(tmp_path, "candump", _user_frames(db, [1.0, 2.0]))
    assert f"BrakeStatus.BrakePressure: {expected}" in _error(path, blame=dbc, dbc=dbc, signal="BrakePressure")


def test_a_dbc_without_a_signal_is_an_error(tmp_path):
    dbc, _ = _user_dbc(tmp_path)
    path = _log(tmp_path, "blf", _bus())
    assert "give both dbc and signal" in _error(path, dbc=dbc)


def test_user_dbc_sna_names_the_frame(tmp_path):
    dbc, db = _user_dbc(tmp_path)
    path = _log(tmp_path, "blf", _user_frames(db, [1.0, 2.0, 3.0], raw=(2, b"\xff\xff")))
    assert "frame 3: BrakeStatus.BrakePressure is SNA" in _error(path, dbc=dbc, signal="BrakePressure")


def _corrupt(messages, index: int, data: bytes) -> list[can.Message]:
    """The messages with frame `index` carrying other bytes."""
    out = list(messages)
    out[index] = can.Message(
        timestamp=out[index].timestamp, arbitration_id=out[index].arbitration_id, is_extended_id=False, data=data
    )
    return out


@pytest.mark.parametrize("fmt", ["candump", "blf"])
def test_bad_dlc_names_the_frame(tmp_path, fmt):
    bus = _bus()
    bus = _corrupt(bus, 5, bytes(bus[5].data)[:3])  # sensor frame 2 of the log's frames 0..15
    message = _error(_log(tmp_path, fmt, bus))
    assert "frame 5" in message and "3 data bytes, the DBC says 4" in message
    if fmt == "candump":
        assert "line 6 (frame 5)" in message


def test_bad_e2e_crc_names_the_frame(tmp_path):
    bus = _bus()
    data = bytearray(bus[7].data)
    data[2] ^= 0x01  # one pressure bit flipped in transit: the CRC no longer matches
    message = _error(_log(tmp_path, "blf", _corrupt(bus, 7, bytes(data))))
    assert "frame 7: BENCH_Sensor.MasterCylPressure frame cannot be used" in message and "CRC" in message


def test_sna_names_the_frame(tmp_path):
    bus = _bus()
    bus[9] = _sensor(math.nan, 4, bus[9].timestamp)  # the codec encodes "not available" as the SNA value
    assert "line 10 (frame 9): BENCH_Sensor.MasterCylPressure is SNA" in _error(_log(tmp_path, "candump", bus))


def test_duplicate_log_timestamps_name_the_frame(tmp_path):
    bus = _bus()
    bus[5] = _sensor(PRESSURES_BAR[2], 2, bus[3].timestamp)  # the sensor frame repeats the previous one's time
    bus[4] = _vehicle(bus[3].timestamp)  # keep the file's own order monotonic (writers clamp backwards times)
    message = _error(_log(tmp_path, "blf", bus))
    assert "frame 5: time repeats the previous sample's (frame 3)" in message


def test_a_gap_in_a_log_names_the_frame(tmp_path):
    bus = _bus() + [_sensor(5.0, 8, T0 + 7 * DT + 0.8)]
    message = _error(_log(tmp_path, "asc", bus))
    assert "(frame 16): 0.8 s after the previous sample" in message


def test_a_candump_line_that_does_not_parse_names_its_line(tmp_path):
    path = _log(tmp_path, "candump", _bus())
    lines = path.read_text().splitlines()
    lines[3] = "(1700000000.03) vcan0 0B0#zz"
    path.write_text("\n".join(lines) + "\n")
    assert "line 4: not a candump frame" in _error(path)


def test_a_log_without_the_pressure_message(tmp_path):
    path = _log(tmp_path, "candump", [_vehicle(T0 + k * DT) for k in range(5)])
    assert "no BENCH_Sensor.MasterCylPressure frames (no samples; 5 frames of other messages)" in _error(path)


def test_python_can_reads_a_cut_blf_without_an_error(tmp_path):
    # what python-can 4.x does: a cut inside a compressed container ends the iteration silently
    bus = _bus(pressures=[float(k % 200) for k in range(3000)])
    path = _log(tmp_path, "blf", bus)
    cut = tmp_path / "cut.blf"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    read = list(can.BLFReader(str(cut)))
    assert 0 < len(read) < len(bus)


@pytest.mark.parametrize("fraction", [0.5, 0.999])
def test_a_truncated_blf_names_the_last_good_frame(tmp_path, fraction):
    bus = _bus(pressures=[float(k % 200) for k in range(3000)])
    path = _log(tmp_path, "blf", bus)
    data = path.read_bytes()
    cut = tmp_path / "cut.blf"
    cut.write_bytes(data[: int(len(data) * fraction)])
    good = sum(1 for _ in can.BLFReader(str(cut)))
    message = _error(cut)
    assert "truncated BLF" in message and f"the last good frame is frame {good - 1}" in message


def test_a_blf_cut_inside_an_object_header_is_an_error_too(tmp_path):
    path = _log(tmp_path, "blf", _bus())
    cut = tmp_path / "cut.blf"
    cut.write_bytes(path.read_bytes()[:150])  # the file header (144 bytes) and part of the first object's
    assert "not one complete frame" in _error(cut)


def test_an_empty_log_is_an_error(tmp_path):
    assert "empty file" in _error(_write(tmp_path, "bus.log", ""))


# --- window --------------------------------------------------------------------------------------


def _ramp(tmp_path):
    return _write(tmp_path, "t.csv", "time_s,pedal_force_n\n" + "".join(f"{10 + 0.1 * k!r},{k}\n" for k in range(11)))


def test_window_selects_and_rebases(tmp_path):
    trace = load_trace(_ramp(tmp_path), start_s=0.25, end_s=0.7)
    np.testing.assert_allclose(trace.brake, [3, 4, 5, 6, 7])
    np.testing.assert_allclose(trace.t_s, [0.0, 0.1, 0.2, 0.3, 0.4], atol=1e-9)


@pytest.mark.parametrize(
    ("start", "end", "expected"),
    [
        (-0.1, None, "window start -0.1 s is outside the trace (0 to 1 s)"),
        (1.0, None, "window start 1 s is outside the trace"),
        (None, 1.5, "window end 1.5 s is outside the trace"),
        (0.6, 0.4, "window start 0.6 s is not before its end 0.4 s"),
        (0.41, 0.49, "holds fewer than two samples"),
    ],
)
def test_window_errors(tmp_path, start, end, expected):
    assert expected in _error(_ramp(tmp_path), start_s=start, end_s=end)


# --- resampling and the Trace value --------------------------------------------------------------


def _trace() -> Trace:
    return Trace(
        "x.csv",
        "pedal_force_n",
        np.array([0.0, 0.3, 1.05]),
        np.array([1.0, 2.0, 3.0]),
        np.array([0.0, 0.5, 1.0]),
        np.array([10.0, 5.0, 0.0]),
    )


def test_zero_order_hold_takes_the_newest_sample_at_or_before_each_point():
    out = resample(_trace(), 0.1)
    np.testing.assert_allclose(out.t_s, np.arange(11) * 0.1)  # up to the last sample, not past it
    np.testing.assert_array_equal(out.brake, [1, 1, 1, 2, 2, 2, 2, 2, 2, 2, 2])
    np.testing.assert_array_equal(out.accelerator, [0, 0, 0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    assert out.kind == "pedal_force_n" and out.source == "x.csv"


def test_linear_resampling_interpolates():
    tr = _trace()
    out = resample(tr, 0.15, method="linear")
    np.testing.assert_allclose(out.t_s, np.arange(8) * 0.15)
    np.testing.assert_allclose(out.brake, np.interp(out.t_s, tr.t_s, tr.brake))
    np.testing.assert_allclose(out.target_speed_mps, np.interp(out.t_s, tr.t_s, tr.target_speed_mps))
    assert out.brake[-1] == pytest.approx(3.0)


@pytest.mark.parametrize(("dt", "method"), [(0.0, "zoh"), (-1.0, "zoh"), (math.nan, "linear"), (0.1, "cubic")])
def test_bad_resampling_arguments(dt, method):
    with pytest.raises(ValueError):
        resample(_trace(), dt, method)


def test_a_trace_is_a_value():
    tr = _trace()
    with pytest.raises(dataclasses.FrozenInstanceError):
        tr.kind = "pressure_bar"  # type: ignore[misc]
    with pytest.raises(ValueError):
        tr.brake[0] = 5.0
    with pytest.raises(ValueError, match="unknown trace kind"):
        Trace("x", "pressure_psi", np.zeros(2), np.zeros(2))
