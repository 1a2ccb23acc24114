"""One error path: a user's bad file is a HilError (exit 2) in one line naming the file and the key, line
or frame, its content shown only escaped and cut short; anything else is a bug. The measured cases of
issue 13 and those the fuzz tier (tests/fuzz/) found, each through the real loaders on real files (and
the real command line for a few)."""

from __future__ import annotations

import dataclasses
import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import can
import pytest

from hil.errors import DbcError, HilError, excerpt, one_line, shown
from hil.io import mf4
from hil.io.can.codec import DEFAULT_DBC, Codec
from hil.io.can.signals import SendSchedule, SignalMap
from hil.io.files.config import load_scenario, load_vehicle, read_yaml
from hil.io.files.schedule import MAX_DURATION_S, load_schedule
from hil.io.files.trace import Trace, TraceError, load_trace, resample
from hil.io.record.report import ReportError, load_run, write_report
from hil.plant.driving_schedule import ScheduleError
from tests.unit.io.record.test_report import make_run

ROOT = Path(__file__).resolve().parents[3]
EMBEDDED = ROOT / "configs" / "bench" / "embedded.yaml"
CODEC = Codec()


def _cli(*args: str | Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hil.cli", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1", "MPLBACKEND": "Agg"},
    )


def _user_error(result: subprocess.CompletedProcess[str], *named: str) -> str:
    """Exit 2 and one line of stderr, with no control character in it, naming what is given."""
    assert "Traceback" not in result.stderr, result.stderr
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = [line for line in result.stderr.splitlines() if line.startswith("hil-bench")]
    assert len(lines) == 1, result.stderr
    assert one_line(lines[0]) == lines[0] and len(lines[0]) < 500, lines[0]
    for text in named:
        assert text in lines[0], lines[0]
    return lines[0]


def _message(error: pytest.ExceptionInfo[BaseException]) -> str:
    message = str(error.value)
    assert one_line(message) == message and len(message) < 500, message
    return message


# -- escaping --------------------------------------------------------------------------------------------


def test_excerpt_escapes_control_characters_and_cuts_long_content():
    assert excerpt("abc") == "'abc'"
    assert excerpt("a\x1b[31m\nb\x00") == "'a\\x1b[31m\\nb\\x00'"
    assert excerpt(b"\xff\xfe\x00bad") == "'\\xff\\xfe\\x00bad'"  # not UTF-8: the bytes, escaped
    assert excerpt("y" * 500) == "'" + "y" * 60 + "'..."
    assert excerpt("\u202e") == "'\\u202e'"  # a right-to-left override would reorder the terminal line
    assert one_line("a\nb\x1b") == "a\\nb\\x1b" and one_line("é/ok") == "é/ok"


def test_shown_bounds_any_value_from_a_file():
    nested: list = [1] * 9
    for _ in range(30):  # what nine YAML aliases a level make of a small file: 9**30 elements
        nested = [nested] * 9
    assert len(shown(nested)) < 200
    assert shown("y" * 500) == excerpt("y" * 500) and len(shown(10**400)) < 100


# -- schedules -------------------------------------------------------------------------------------------


def _scenario_with_schedule(tmp_path: Path, csv: bytes) -> Path:
    (tmp_path / "big.csv").write_bytes(csv)
    (tmp_path / "big.yaml").write_text("name: big\nschedule: big.csv\n", encoding="utf-8")
    return tmp_path / "big.yaml"


def test_a_schedule_of_a_billion_seconds_is_refused_naming_file_and_line(tmp_path):
    # it took numpy 150 GB to resample before: a MemoryError and its traceback
    _scenario_with_schedule(tmp_path, b"time_s,speed_mps\n0,0\n1e9,1\n")
    result = _cli("run", "big.yaml", "--config", EMBEDDED, "--out", tmp_path / "run", cwd=tmp_path)
    line = _user_error(result, "big.csv: line 3:", f"at most {MAX_DURATION_S:g} s")
    assert "1e+09" in line
    assert not (tmp_path / "run").exists()  # refused before a record was begun


def test_the_longest_schedule_loads(tmp_path):
    (tmp_path / "long.csv").write_text(f"time_s,speed_mps\n0,0\n{MAX_DURATION_S:g},1\n", encoding="utf-8")
    assert load_schedule(tmp_path / "long.csv").duration_s == MAX_DURATION_S


def test_a_schedule_that_is_not_utf8_names_the_file(tmp_path):
    _scenario_with_schedule(tmp_path, b"\xff\xfe\x00bad")
    _user_error(_cli("run", "big.yaml", "--config", EMBEDDED, cwd=tmp_path), "big.csv: line 1:", "UTF-8")


def test_schedule_cells_are_shown_escaped_and_short(tmp_path):
    path = tmp_path / "s.csv"
    path.write_bytes(b"time_s,speed_kmh\n0,0\n1,\x1b[2J" + b"x" * 500 + b"\n")
    with pytest.raises(ScheduleError) as info:
        load_schedule(path)
    assert "line 3: 'speed_kmh' cell '\\x1b[2J" in _message(info)


@pytest.mark.parametrize("name", ["a\x00b.csv", "y" * 5000 + ".csv"])
def test_a_schedule_name_no_system_opens_is_a_schedule_error(tmp_path, name):
    with pytest.raises(ScheduleError) as info:  # stat() raised ValueError or OSError(ENAMETOOLONG) before
        load_schedule(name)
    assert "no such file" in _message(info)


# -- YAML ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("name: !!float abc\n", "at line 1: cannot read 'abc' as float"),
        ("name: x\nwhen: 2002-13-45\n", "at line 2: cannot read '2002-13-45' as timestamp"),
        ("name: !!timestamp x\n", "at line 1: cannot read 'x' as timestamp"),
        ("name: !!bool maybe\n", "cannot read 'maybe' as bool"),
        ("? [a, b]\n: 1\n", "at line 1: a key that is a list or a mapping"),
        ("name: x\n\x00: 1\n", "at line 2: character '\\x00' (U+0000) is not allowed"),
        ("a: " + "[" * 10000 + "\n", "nested too deeply"),
        ("name: *" + "y" * 300 + "\n", "found undefined alias 'yyyy"),
    ],
)
def test_yaml_a_loader_cannot_read_is_a_config_error_naming_file_and_line(tmp_path, text, expected):
    path = tmp_path / "s.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(HilError) as info:
        read_yaml(path)
    message = _message(info)
    assert message.startswith(f"{path}: not ") and expected in message, message


@pytest.mark.parametrize("vehicle", ["a\x00b", "y" * 5000, "\x1b[31mred"])
def test_a_vehicle_path_no_system_opens_is_a_config_error(tmp_path, vehicle):
    path = tmp_path / "s.yaml"
    path.write_text(json.dumps({"name": "s", "schedule": "paper", "vehicle": vehicle}), encoding="utf-8")
    with pytest.raises(HilError) as info:
        load_scenario(path)
    assert _message(info).startswith(f"{path}: vehicle: ")


def test_a_vehicle_file_path_with_a_nul_byte_is_a_config_error():
    with pytest.raises(HilError) as info:
        load_vehicle("a\x00b.yaml")
    assert "not a valid file name" in _message(info)


# -- DBC -------------------------------------------------------------------------------------------------


def _dbc(tmp_path: Path, old: str = "", new: str = "", text: str | None = None) -> Path:
    source = DEFAULT_DBC.read_text(encoding="utf-8") if text is None else text
    assert old in source
    path = tmp_path / "user.dbc"
    path.write_text(source.replace(old, new), encoding="utf-8")
    return path


def _without_message(tmp_path: Path, frame_id: int) -> Path:
    kept, skip = [], False
    for line in DEFAULT_DBC.read_text(encoding="utf-8").splitlines():
        if line.startswith(f"BO_ {frame_id} "):
            skip = True
            continue
        if skip and line.startswith(" SG_"):
            continue
        skip = False
        if f" {frame_id} " not in line:
            kept.append(line)
    return _dbc(tmp_path, text="\n".join(kept) + "\n")


def test_a_message_the_dbc_lacks_is_a_dbc_error_that_is_also_a_key_error(tmp_path):
    codec = Codec(_without_message(tmp_path, 208))
    with pytest.raises(DbcError) as info:
        codec.spec("BCU_Status")  # what BcuNode asks: a KeyError before, naming no file
    assert isinstance(info.value, KeyError)
    assert _message(info).startswith(f"{tmp_path / 'user.dbc'}: no message 'BCU_Status' (it has: BCU_BrakeCmd")


def test_the_bcu_on_a_dbc_without_its_status_message_exits_2_naming_both(tmp_path):
    _without_message(tmp_path, 208)
    result = _cli("bcu", "--dbc", "user.dbc", "--interface", "virtual", "--channel", "x", "--lockstep", cwd=tmp_path)
    _user_error(result, "user.dbc", "BCU_Status")


def test_a_binary_file_given_as_a_dbc_is_not_echoed(tmp_path):
    (tmp_path / "bin.dbc").write_bytes(bytes(range(256)) * 8 + b"\x1b[31mRED\x07")
    (tmp_path / "bus.log").write_text("(1.000000) vcan0 0B0#61000000 R\n", encoding="utf-8")
    line = _user_error(
        _cli("bcu", "--dbc", "bin.dbc", "--interface", "virtual", "--channel", "x", cwd=tmp_path), "bin.dbc: "
    )
    assert "binary" in line and "RED" not in line
    replay = _cli("replay", "bus.log", "--dbc", "bin.dbc", "--signal", "MasterCylPressure", cwd=tmp_path)
    assert "binary" in _user_error(replay, "bin.dbc: ")


def test_a_dbc_that_does_not_parse_shows_the_line_escaped_and_short(tmp_path):
    path = _dbc(tmp_path, "BO_ 176 BENCH_Sensor: 4 BENCH", "BO_ 176 BENCH_Sensor: \x1b[2J" + "x" * 300)
    with pytest.raises(DbcError) as info:
        Codec(path)
    message = _message(info)
    assert message.startswith(f"{path}: not a DBC file cantools can load: invalid syntax at line 22, column 23: ")
    assert "'\\x1b[2J" in message


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ('BA_ "GenMsgCycleTime" BO_ 176 10;', 'BA_ "GenMsgCycleTime" BO_ 176 0;', "BENCH_Sensor: no GenMsgCycleTime"),
        ('BA_ "GenMsgCycleTime" BO_ 176 10;', 'BA_ "GenMsgCycleTime" BO_ 176 -5;', "GenMsgCycleTime '-5' is not"),
        ("(0.01,0) [0|250]", "(0,0) [0|250]", "BENCH_Sensor.MasterCylPressure: scale 0"),
        ("16|16@1+ (0.01,0) [0|250]", "16|8@1+ (0.01,0) [0|250]", "its range [0|250] is not within what its 8 bits"),
        ("BO_ 177 BENCH_Vehicle", "BO_ 176 BENCH_Vehicle", "two messages with frame id 0xB0"),
        (
            "BENCH_Sensor_Counter : 8|4@1+ (1,0)",
            "BENCH_Sensor_Counter : 8|4@1+ (2,0)",
            "BENCH_Sensor: E2E profile 2 needs",
        ),
        ('BA_ "E2EDataID" BO_ 176 32;', 'BA_ "E2EDataID" BO_ 176 300;', "E2EDataID '300' is not a whole number"),
    ],
)
def test_a_dbc_the_bench_cannot_use_is_refused_naming_file_and_message(tmp_path, old, new, expected):
    path = _dbc(tmp_path, old, new)
    with pytest.raises(DbcError) as info:
        SignalMap(Codec(path))  # what every CAN port does with its DBC
    message = _message(info)
    assert message.startswith(f"{path}: ") and expected in message, message


def test_cycle_times_that_never_repeat_are_refused_not_tabled_for_ever():
    specs = [CODEC.spec(n) for n in ("BENCH_Vehicle", "BENCH_Battery", "BENCH_Sensor")]
    odd = [dataclasses.replace(s, cycle_time_s=t) for s, t in zip(specs, (0.01 * 997, 0.01 * 991, 0.01))]
    with pytest.raises(DbcError, match=r"repeat only every 988027 cycles"):
        SendSchedule(odd, 0.01)


# -- traces and CAN logs ---------------------------------------------------------------------------------


def test_a_trace_csv_that_is_not_utf8_names_the_line(tmp_path):
    path = tmp_path / "t.csv"
    path.write_bytes(b"time_s,master_cylinder_bar\n0,1\n\xff,2\n")
    with pytest.raises(TraceError) as info:
        load_trace(path)
    assert _message(info).startswith(f"{path}: line 3: not a text file")


def test_a_trace_of_days_is_refused_naming_the_line(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("time_s,master_cylinder_bar\n0,1\n1e9,2\n", encoding="utf-8")
    with pytest.raises(TraceError) as info:
        load_trace(path, max_gap_s=1e10)  # --max-gap 1e10: the gap check lets it through
    assert _message(info).startswith(f"{path}: line 3: 1e+09 s after the first sample; a trace lasts at most")


def test_a_trace_too_long_for_the_plant_rate_is_refused_before_it_fills_memory():
    trace = Trace("t.csv", "pressure_bar", [0.0, 3600.0 * 24], [0.0, 1.0])
    with pytest.raises(TraceError, match=r"t\.csv: 86400 s in steps of 0\.001 s is 86400001 samples"):
        resample(trace, 1e-3)


def test_a_candump_line_is_shown_escaped(tmp_path):
    path = tmp_path / "bus.log"
    path.write_bytes(b"(1.000000) vcan0 0B0#61000000 R\n(1.010000) vcan0 0B0#ZZ\x1b[2J\x07 R\n")
    with pytest.raises(TraceError) as info:
        load_trace(path)
    assert "line 2: not a candump frame: '(1.010000) vcan0 0B0#ZZ\\x1b[2J\\x07 R'" in _message(info)


def _mf4(tmp_path: Path) -> bytes:
    assert mf4()
    path = tmp_path / "bus.mf4"
    writer = can.MF4Writer(str(path))
    for k in range(20):
        writer.on_message_received(
            can.Message(
                timestamp=1.0 + k * 0.01,
                arbitration_id=0x0B0,
                data=CODEC.encode("BENCH_Sensor", {"MasterCylPressure": 1.0}, k),
            )
        )
    writer.stop()
    return path.read_bytes()


def test_an_mf4_whose_channel_group_list_loops_is_refused_not_followed_for_ever(tmp_path):
    data = bytearray(_mf4(tmp_path))
    dg = struct.unpack_from("<Q", data, 88)[0]  # the header's first data group
    cg = struct.unpack_from("<Q", data, dg + 32)[0]  # its first channel group
    struct.pack_into("<Q", data, cg + 24, cg)  # whose next is itself: asammdf counted forever
    path = tmp_path / "loop.mf4"
    path.write_bytes(bytes(data))
    with pytest.raises(TraceError) as info:
        load_trace(path)
    assert (
        _message(info)
        == f"{path}: corrupt MF4: the list of channel group blocks through byte {cg} leads back into itself"
    )


def test_a_corrupt_mf4_leaves_no_traceback_at_exit(tmp_path):
    data = _mf4(tmp_path)
    (tmp_path / "cut.mf4").write_bytes(data[:64] + b"\x00" * 40 + data[104:])
    result = _cli("replay", "cut.mf4", "--config", EMBEDDED, cwd=tmp_path)
    _user_error(result, "cut.mf4: ")  # asammdf's __del__ of its half-made object printed one before


# -- reports ---------------------------------------------------------------------------------------------


def test_a_summary_that_is_a_json_list_is_a_report_error_naming_it(tmp_path):
    run = make_run(tmp_path, "run")
    (run / "summary.json").write_text("[1, 2]", encoding="utf-8")
    result = _cli("report", run, "--out", tmp_path / "report", cwd=tmp_path)
    _user_error(result, f"{run / 'summary.json'}: expected a JSON object, got a list")


@pytest.mark.parametrize(
    ("name", "text", "expected"),
    [
        ("config.yaml", "scenario: [1]\n", "config.yaml: scenario: expected a mapping"),
        ("config.yaml", "a: !!timestamp x\n", "config.yaml: unreadable record: "),
        ("summary.json", '{"criteria": 5}', "summary.json: criteria: expected a list"),
        ("summary.json", "[" * 100000, "summary.json: unreadable record: nested too deeply"),
        ("signals.csv", "t_s,speed_kmh,x\n1,2\n", "signals.csv: unreadable record: "),
        ("signals.csv", "t_s,speed_kmh\n1,\x1b[2J\n", "signals.csv: unreadable record: "),
    ],
)
def test_a_record_file_the_report_cannot_read_is_a_report_error_naming_it(tmp_path, name, text, expected):
    run = make_run(tmp_path, "run")
    (run / name).write_text(text, encoding="utf-8")
    with pytest.raises(ReportError) as info:
        load_run(run)
    assert expected in _message(info)


def test_a_run_directory_name_no_system_opens_is_a_report_error():
    with pytest.raises(ReportError) as info:
        load_run(Path("y" * 5000))
    assert "no such run directory" in _message(info)


def test_numbers_no_float_holds_are_shown_as_not_available(tmp_path):
    run = make_run(tmp_path, "run", extra={"fuel_g": 10**400, "faults": [{"name": "f", "start_s": 10**400}]})
    _, md = write_report([run], tmp_path / "report")
    assert "| n/a |" in md.read_text(encoding="utf-8")


def test_a_scenario_name_is_no_path_and_no_mathtext(tmp_path):
    run = make_run(tmp_path, "run", extra={"scenario": "../../$\\frac{$"})
    fig, _ = write_report([run], tmp_path / "report")
    assert fig.parent == tmp_path / "report" and fig.is_file()  # not two directories up
    assert fig.name.startswith("fig_") and "/" not in fig.name and "$" not in fig.name


# -- found by the fuzz tier ------------------------------------------------------------------------------


def _scenario(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text("name: s\nschedule: paper\n" + text, encoding="utf-8")
    return path


def test_a_criterion_bound_no_float_holds_is_a_config_error(tmp_path):
    path = _scenario(tmp_path, f"criteria: [{{name: x, signal: speed_kmh, stat: max, max: {10**400}}}]\n")
    with pytest.raises(HilError):
        load_scenario(path)


def test_a_fault_time_no_float_holds_is_a_config_error(tmp_path):
    path = _scenario(tmp_path, f"faults: [{{target: pressure_sensor, kind: offset, bar: 1, at_s: {10**400}}}]\n")
    with pytest.raises(HilError):
        load_scenario(path)


def test_a_long_wrong_value_is_shown_short(tmp_path):
    with pytest.raises(HilError) as info:
        load_scenario(_scenario(tmp_path, f"algorithm: '{'y' * 3000}'\n"))
    assert len(str(info.value)) < 500


def test_a_criterion_name_with_control_characters_is_one_line_on_the_terminal(tmp_path):
    _scenario(tmp_path, 'criteria: [{name: "a\\e[2J\\nb", signal: nope, stat: max, max: 1}]\n')
    _user_error(_cli("run", "s.yaml", "--config", EMBEDDED, cwd=tmp_path), "s.yaml: criteria[0]")


def test_a_scenario_name_no_system_opens_is_a_user_error(tmp_path):
    _user_error(_cli("run", "y" * 5000, cwd=tmp_path), "yyyy")


@pytest.mark.parametrize(
    "column, value, limit",
    [
        ("master_cylinder_bar", "1e300", "0..250"),  # the 1e300 bar: the rig's full scale
        ("pedal_force_n", "2500", "0..2000"),  # beyond a driver's hardest push
        ("brake_travel_mm", "400", "0..300"),
    ],
)
def test_a_trace_value_beyond_its_physical_range_is_a_trace_error_naming_the_line(tmp_path, column, value, limit):
    path = tmp_path / "trace.csv"
    path.write_text(f"time_s,{column}\n0,0\n1,{value}\n")
    with pytest.raises(TraceError, match=rf"trace.csv: line 3: {column} .* must be within {limit}"):
        load_trace(path)


@pytest.mark.parametrize("spin", ["-0.001", "0.5"])
def test_a_bcu_lockstep_poll_out_of_range_exits_2_naming_the_option_and_its_range(tmp_path, spin):
    result = _cli("bcu", "--interface", "virtual", "--channel", "x", "--lockstep", "--spin-s", spin, cwd=tmp_path)
    line = _user_error(result, f"--spin-s {float(spin):g}: must be within 0 to 0.01 s")
    assert "CAN cycle" in line  # why the range is what it is
