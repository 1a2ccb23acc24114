"""Criteria against their subject's physical range and the scenario's duration: a bound that can never hold
or a window outside the run is a CriteriaError at load, naming the file, the criterion and the key."""

import subprocess
import sys
from pathlib import Path

import cantools
import pytest
import yaml

from hil.criteria import (
    ACCUMULATOR_MAX_BAR,
    PRESSURE_MAX_BAR,
    RANGES,
    TARGET_SPEED_MAX_KMH,
    CriteriaError,
    check_criteria,
    unit_of,
)
from hil.errors import HilError
from hil.io.files.config import load_scenario
from hil.io.record.schema import COLUMNS, COLUMNS_SPEC, SUMMARY_KEYS
from hil.plant.driving_schedule import MAX_SPEED_KMH
from hil.rig.pressure_sensor import PressureSensorParams
from hil.rig.valve_driver import ReducingValveDriverParams

ROOT = Path(__file__).resolve().parents[2]
EMBEDDED = ROOT / "configs" / "bench" / "embedded.yaml"
GOOD = {"name": "fine", "signal": "speed_kmh", "stat": "max", "max": 200}


def scenario(tmp_path: Path, *criteria: dict, **changes) -> Path:
    """A real scenario file: a short paper run with a criterion that holds and the ones given."""
    data = {"name": "ranges", "schedule": "paper", "duration_s": 60.0, "criteria": [GOOD, *criteria], **changes}
    path = tmp_path / "ranges.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


# ---------------------------------------------------------------- the table


def test_every_subject_has_a_range_with_its_unit_and_a_reason():
    subjects = {*COLUMNS, *SUMMARY_KEYS}
    assert subjects - RANGES.keys() == set(), "a new signal or summary key needs its range in hil/criteria.py"
    assert RANGES.keys() - subjects == set(), "a range for a name no criterion may use"
    units = {c.name: c.unit for c in COLUMNS_SPEC}
    for name, r in RANGES.items():
        assert r.lo < r.hi and r.why, name
        if name in units:  # the record's own unit, with "1" for a dimensionless column
            assert r.unit == ("" if units[name] == "1" else units[name]), name
        elif unit_of(name):
            assert r.unit == unit_of(name), name
        if r.integer:
            assert r.lo == 0 and r.unit == "", name


def test_the_table_s_limits_are_their_sources():
    dbc = cantools.database.load_file(str(ROOT / "dbc" / "hil_bench.dbc"))
    assert isinstance(dbc, cantools.database.can.Database)
    top = {s.name: s.maximum for m in dbc.messages for s in m.signals}
    assert PRESSURE_MAX_BAR == PressureSensorParams().range_max_bar == ReducingValveDriverParams().max_command_bar
    assert PRESSURE_MAX_BAR == top["MasterCylPressure"] == top["FrontPressure"] == top["RearPressure"]
    assert ACCUMULATOR_MAX_BAR == top["AccumulatorPressure"] and TARGET_SPEED_MAX_KMH == MAX_SPEED_KMH
    for bench in (ROOT / "configs" / "bench").glob("*.yaml"):
        assert yaml.safe_load(bench.read_text())["rig"]["sensor_range_max_bar"] == PRESSURE_MAX_BAR, bench


def test_every_shipped_scenario_still_loads():
    files = sorted((ROOT / "configs" / "scenarios").rglob("*.yaml"))
    assert len(files) > 20
    for path in files:
        load_scenario(path)


# ---------------------------------------------------------------- refused at load


@pytest.mark.parametrize(
    ("criterion", "key", "fragment"),
    [
        ({"signal": "soc_pct", "stat": "max", "min": 120}, "min", "max soc_pct is 0..100 %"),
        ({"summary": "soc_end", "max": -1}, "max", "soc_end is 0..100 %"),
        ({"summary": "soc_start", "min": 100.5}, "min", "0..100 %"),
        (
            {"signal": "valve_active", "stat": "fraction", "when": [{"signal": "speed_kmh", "gt": 1}], "min": 1.5},
            "min",
            "fraction of valve_active is 0..1",
        ),
        ({"signal": "accelerator", "stat": "mean", "min": 1.01}, "min", "accelerator: a pedal opening 0..1"),
        ({"signal": "rear_bar", "stat": "max", "min": 300}, "min", "max rear_bar is 0..250 bar"),
        ({"signal": "accumulator_bar", "stat": "min", "min": 301}, "min", "0..300 bar"),
        ({"signal": "rear_bar", "minus": "front_bar", "stat": "mean", "min": 251}, "min", "-250..250 bar"),
        ({"signal": "rear_bar", "stat": "absmax", "max": -0.5}, "max", "absmax rear_bar is 0..250 bar"),
        ({"signal": "regen_torque_nm", "stat": "rms", "max": -1}, "max", ">= 0 N m"),
        ({"signal": "soc_pct", "stat": "change", "min": 100.5}, "min", "change soc_pct is -100..100 %"),
        ({"signal": "speed_kmh", "stat": "min", "max": -1}, "max", "min speed_kmh is >= 0 km/h"),
        ({"signal": "target_speed_kmh", "stat": "max", "min": 251}, "min", "0..250 km/h"),
        ({"signal": "t_s", "stat": "last", "min": 61}, "min", "last t_s is 0..60.01 s"),
        ({"summary": "duration_s", "min": 61}, "min", "at most the scenario's 60 s"),
        ({"summary": "braking_deficit_s", "max": -0.1}, "max", "a time, never negative"),
        ({"summary": "lateness_p99_us", "max": -1}, "max", ">= 0 us"),
        ({"summary": "can_tx", "max": -1}, "max", "can_tx is >= 0"),
        ({"summary": "pump_starts", "min": 2.5, "max": 2.7}, "min", "no whole number between them"),
        ({"summary": "braking_deficit_max_pct", "min": 101}, "min", "a share of the demand"),
        (
            {
                "signal": "pump_on",
                "stat": "duration_s",
                "when": [{"signal": "pump_on", "gt": 0.5}],
                "window_s": [10, 15],
                "min": 6,
            },
            "min",
            "at most the window's length",
        ),
        (
            {"signal": "pump_on", "stat": "duration_s", "when": [{"signal": "pump_on", "gt": 0.5}], "min": 61},
            "min",
            "at most the scenario's duration",
        ),
        (
            {"signal": "speed_kmh", "stat": "max", "window_s": [-1, 5], "max": 100},
            "window_s[0]",
            "before the run's start",
        ),
        (
            {"signal": "speed_kmh", "stat": "max", "window_s": [70, 80], "max": 100},
            "window_s[0]",
            "after the run's end",
        ),
        (
            {"signal": "speed_kmh", "stat": "max", "window_s": [50, 60.5], "max": 100},
            "window_s[1]",
            "after the run's end (60 s)",
        ),
    ],
)
def test_a_criterion_that_cannot_hold_names_file_index_name_and_key(tmp_path, criterion, key, fragment):
    path = scenario(tmp_path, {"name": "impossible", **criterion})
    with pytest.raises(CriteriaError) as e:
        load_scenario(path)
    message = str(e.value)
    assert message.startswith(f"{path}: criteria[1] (impossible): {key}: "), message
    assert fragment in message, message
    assert isinstance(e.value, HilError) and "\n" not in message


@pytest.mark.parametrize(
    "criterion",
    [
        {"signal": "soc_pct", "stat": "max", "min": 100, "max": 100},  # at the edge: could hold
        {"signal": "soc_pct", "stat": "max", "max": 150},  # loose is not impossible
        {"signal": "regen_request_nm", "stat": "max", "max": 0.0},  # no regen at all
        {"signal": "valve_active", "stat": "fraction", "when": [{"signal": "speed_kmh", "gt": 1}], "min": 1},
        {"signal": "front_bar", "minus": "rear_bar", "stat": "max", "max": -0.5},  # a difference may be negative
        {"signal": "motor_torque_nm", "stat": "min", "max": -20},  # signed
        {"signal": "battery_power_w", "stat": "mean", "max": -1e4},
        {"signal": "soc_pct", "stat": "change", "max": -0.5},  # SOC may fall
        {"signal": "speed_kmh", "stat": "max", "window_s": [0, 60], "max": 100},  # the whole run
        {"signal": "speed_kmh", "stat": "last", "window_s": [60, 60], "max": 100},  # its last instant
        {"summary": "duration_s", "min": 60},  # ran to its end
        {"summary": "pump_starts", "min": 2, "max": 2},
        {"summary": "soc_end", "compare": {"run": "other", "relation": "gt", "margin": 500}},  # no range to hold
    ],
)
def test_a_criterion_that_can_hold_loads(tmp_path, criterion):
    (_, c) = load_scenario(scenario(tmp_path, {"name": "possible", **criterion})).criteria
    assert c.name == "possible"


def test_without_a_duration_windows_are_checked_against_the_run_s(tmp_path):
    """A whole-schedule run's duration is known only with its schedule: check_criteria takes it then."""
    late = {"name": "late", "signal": "speed_kmh", "stat": "max", "window_s": [90, 120], "max": 100}
    criteria = load_scenario(scenario(tmp_path, late, duration_s=None)).criteria
    check_criteria(criteria, "scenario ranges", 120.0)
    with pytest.raises(CriteriaError, match=r"^scenario ranges: criteria\[1\] \(late\): window_s\[1\]: 120 s is after"):
        check_criteria(criteria, "scenario ranges", 100.0)
    with pytest.raises(CriteriaError, match=r"window_s\[0\]: 90 s is after the run's end"):
        check_criteria(criteria, "scenario ranges", 80.0)
    with pytest.raises(CriteriaError, match=r"window_s\[0\]: -1 s is before the run's start"):
        load_scenario(scenario(tmp_path, {**late, "window_s": [-1, 2]}, duration_s=None))


# ---------------------------------------------------------------- through the command line


def test_hil_bench_run_refuses_it_before_the_run(tmp_path):
    path = scenario(tmp_path, {"name": "soc_over_full", "summary": "soc_end", "min": 120})
    r = subprocess.run(
        [sys.executable, "-m", "hil.cli", "run", str(path), "--config", str(EMBEDDED)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith(f"hil-bench: {path}: criteria[1] (soc_over_full): min: 120"), lines[0]
    assert not (tmp_path / "runs").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["ranges.yaml"]
