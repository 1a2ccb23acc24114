"""Physical ranges of every parameter (docs/model.md#parameter-ranges): each numeric parameter has two finite
bounds with a unit and a reason, every shipped configuration lies inside them, and a value outside them, or two
values that contradict each other, is a ConfigError at load naming the file and the dotted key."""

from __future__ import annotations

import copy
import dataclasses
import importlib
import importlib.util
import math
import pkgutil
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
import yaml

import hil.plant
import hil.rig
from hil.config import (
    MASTER_CYLINDER_MAX_BAR,
    BenchConfig,
    RigConfig,
    ScenarioConfig,
    VehicleConfig,
    bench_from_mapping,
    check_bench_fits_vehicle,
    master_cylinder_max_bar,
    scenario_from_mapping,
    vehicle_from_mapping,
)
from hil.criteria import PRESSURE_MAX_BAR
from hil.io.files.config import CONFIG_DIR, load_bench, load_scenario, load_vehicle
from hil.params import ConfigError, ParamInfo, describe, fmt, in_domain
from hil.rig.pressure_sensor import PressureSensorParams
from hil.rig.pump_driver import PumpDriverParams
from hil.rig.valve_driver import ReducingValveDriverParams

ROOT = Path(__file__).resolve().parents[2]
VEHICLES = sorted((CONFIG_DIR / "vehicle").glob("*.yaml"))
BENCHES = sorted((CONFIG_DIR / "bench").glob("*.yaml"))
SCENARIOS = sorted((CONFIG_DIR / "scenarios").rglob("*.yaml"))
VEHICLE = yaml.safe_load((CONFIG_DIR / "vehicle" / "yeo2002_10kw.yaml").read_text(encoding="utf-8"))
BENCH = yaml.safe_load((CONFIG_DIR / "bench" / "vcan0.yaml").read_text(encoding="utf-8"))  # has a bus: bitrate
SCENARIO = {
    "name": "ranges",
    "schedule": "paper",
    "soc_initial_pct": 60.0,
    "duration_s": 30.0,
    "driver": {"replay": "trace.csv", "start_s": 1.0, "end_s": 20.0},
}
CODE_RECORDS = (PressureSensorParams, PumpDriverParams, ReducingValveDriverParams)


def all_params() -> list[ParamInfo]:
    infos = describe(VehicleConfig) + describe(BenchConfig) + describe(ScenarioConfig)
    return infos + [i for cls in CODE_RECORDS for i in describe(cls, cls.__name__)]


def _walk(data: dict, dotted: str) -> tuple[dict, str | int]:
    """The container holding the last part of `dotted` (a key, or a table's [n]) and that part."""
    parts = re.findall(r"[^.\[\]]+|\[\d+\]", dotted)
    node: object = data
    for part in parts[:-1]:
        node = node[int(part[1:-1])] if part.startswith("[") else node[part]  # type: ignore[index]
    last = parts[-1]
    return node, (int(last[1:-1]) if last.startswith("[") else last)  # type: ignore[return-value]


def changed(base: dict, dotted: str, value: object) -> dict:
    data = copy.deepcopy(base)
    node, leaf = _walk(data, dotted)
    node[leaf] = value  # type: ignore[index]
    return data


def write(tmp_path: Path, data: dict, name: str) -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def refused(load, path: Path, key: str) -> str:
    """Loading `path` is a ConfigError in the documented form "<file>: <dotted.key>: <problem>"."""
    with pytest.raises(ConfigError) as info:
        load(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {key}: "), message
    assert "\n" not in message
    return message


# ---------------------------------------------------------------- the declarations


def test_every_numeric_parameter_has_two_finite_bounds_a_unit_and_a_why():
    infos = all_params()
    assert len(infos) > 120
    for i in infos:
        assert i.within is not None, f"{i.key} ({i.owner.__name__}) has no physical range"
        lo, hi = i.within
        assert math.isfinite(lo) and math.isfinite(hi) and lo < hi, i.key
        assert in_domain(lo, i.domain) and in_domain(hi, i.domain), f"{i.key}: range outside its domain"
        assert i.why.strip(), f"{i.key} has no reason for its range"
        assert isinstance(i.unit, str), i.key
    assert {i.key for i in all_params() if i.unit == "" and i.within is not None} >= {"plant.vehicle.drag_coefficient"}


def _records(package: ModuleType) -> set[type]:
    """Every record of a package whose fields are param()s."""
    found = set()
    for m in pkgutil.iter_modules(package.__path__, package.__name__ + "."):
        module = importlib.import_module(m.name)
        for obj in vars(module).values():
            if dataclasses.is_dataclass(obj) and isinstance(obj, type) and obj.__module__ == module.__name__:
                if any("doc" in f.metadata for f in dataclasses.fields(obj)):
                    found.add(obj)
    return found


def test_every_record_of_the_plant_the_rig_and_the_config_is_covered():
    covered = {i.owner for i in all_params()}
    config = importlib.import_module("hil.config")
    records = _records(hil.plant) | _records(hil.rig)
    records |= {obj for obj in vars(config).values() if dataclasses.is_dataclass(obj) and isinstance(obj, type)}
    numeric = {cls for cls in records if describe(cls)}
    assert numeric - covered == set()


def test_the_rig_keys_lie_within_the_devices_built_from_them():
    """hil/runtime/bench.py builds the sensor and pump driver from rig:, so a rig value that loads must build."""
    rig = {i.key: i.within for i in describe(RigConfig)}
    sensor = {i.key: i.within for i in describe(PressureSensorParams)}
    pump = {i.key: i.within for i in describe(PumpDriverParams)}
    pairs = {
        "sensor_range_max_bar": sensor["range_max_bar"],
        "sensor_adc_bits": sensor["adc_bits"],
        "sensor_lag_s": sensor["lag_s"],
        "sensor_noise_bar": sensor["noise_std_bar"],
        "pump_on_below_bar": pump["on_below_bar"],
        "pump_off_above_bar": pump["off_above_bar"],
    }
    for key, device in pairs.items():
        ours = rig[key]
        assert ours is not None and device is not None
        assert device[0] <= ours[0] and ours[1] <= device[1], key
    for record in CODE_RECORDS:
        record()  # its defaults lie inside its ranges (check_fields), or this raises


def test_the_master_cylinder_s_highest_pressure_is_the_bench_s_full_scale():
    assert MASTER_CYLINDER_MAX_BAR == PRESSURE_MAX_BAR == PressureSensorParams().range_max_bar
    for bench in BENCHES:
        assert load_bench(bench).rig.sensor_range_max_bar == MASTER_CYLINDER_MAX_BAR, bench


# ---------------------------------------------------------------- the shipped configurations


@pytest.mark.parametrize("vehicle", VEHICLES, ids=lambda p: p.stem)
@pytest.mark.parametrize("bench", BENCHES, ids=lambda p: p.stem)
def test_every_shipped_bench_and_vehicle_are_inside_and_fit_each_other(bench, vehicle):
    car = load_vehicle(vehicle)
    check_bench_fits_vehicle(load_bench(bench), car, str(vehicle))
    assert master_cylinder_max_bar(car) < 40.0  # 60 N of pedal: 31.5 bar (docs/model.md#driver)


def test_every_shipped_scenario_is_inside():
    assert len(SCENARIOS) > 20
    for path in SCENARIOS:
        load_scenario(path)


@pytest.mark.parametrize(
    ("base", "build"),
    [(VEHICLE, vehicle_from_mapping), (BENCH, bench_from_mapping), (SCENARIO, scenario_from_mapping)],
    ids=["vehicle", "bench", "scenario"],
)
def test_every_numeric_key_outside_its_range_is_refused_naming_it(base, build):
    """Both ends of every range of a file's keys, just beyond: a ConfigError naming that key (or element)."""
    root = {id(VEHICLE): VehicleConfig, id(BENCH): BenchConfig, id(SCENARIO): ScenarioConfig}[id(base)]
    build(base, "ok.yaml")
    checked = 0
    for info in describe(root):
        assert info.within is not None
        key = f"{info.key}[0]" if info.table else info.key
        for value in (info.within[0] - max(1.0, abs(info.within[0])) * 1e-6, info.within[1] * (1 + 1e-6) + 1e-9):
            v = int(math.floor(value) if value < info.within[0] else math.ceil(value)) if info.integer else value
            with pytest.raises(ConfigError) as e:
                build(changed(base, key, v), "bad.yaml")
            assert str(e.value).startswith(f"bad.yaml: {key}: "), str(e.value)
            checked += 1
    assert checked >= 2 * len(describe(root))


@pytest.mark.parametrize("literal", [float("nan"), float("inf"), float("-inf")], ids=["nan", "inf", "-inf"])
def test_non_finite_values_are_refused_everywhere(literal):
    for base, build, root in [
        (VEHICLE, vehicle_from_mapping, VehicleConfig),
        (BENCH, bench_from_mapping, BenchConfig),
        (SCENARIO, scenario_from_mapping, ScenarioConfig),
    ]:
        for info in describe(root):
            key = f"{info.key}[0]" if info.table else info.key
            with pytest.raises(ConfigError, match=re.escape(f"x.yaml: {key}: ")):
                build(changed(base, key, literal), "x.yaml")


# ---------------------------------------------------------------- real files, the message


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("plant.vehicle.mass_kg", 1e30, "1e+30 kg is outside 100..100000 kg (a light quadricycle"),
        ("plant.vehicle.mass_kg", 50.0, "50 kg is outside 100..100000 kg"),
        ("plant.wheel_brakes.pad_friction_coefficient", 1e-300, "1e-300 is outside 0.1..0.9 (organic"),
        ("plant.engine.torque_curve_nm[7]", 14000.0, "14000 N m is outside 0..3000 N m"),
        ("plant.accumulator.relief_bar", 5000.0, "5000 bar is outside 1..300 bar"),
        ("plant.reducing_valve.lag_s", 30.0, "30 s is outside 0.0001..1 s"),
        ("driver.hold_brake_force_n", 9e6, "9000000 N is outside 0..2000 N"),
        ("soc_initial_pct", 101.0, "must be <= 100"),
    ],
)
def test_a_vehicle_file_with_a_value_outside_its_range(tmp_path, key, value, words):
    message = refused(load_vehicle, write(tmp_path, changed(VEHICLE, key, value), "car.yaml"), key)
    assert words in message, message


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("rig.sensor_noise_bar", 50.0, "50 bar is outside 0..5 bar"),
        ("rig.sensor_seed", 2**32, "4294967296 is outside 0..4294967295 (an unsigned 32-bit seed"),
        ("bcu.reply_timeout_s", 1e9, "1000000000 s is outside 0.01..600 s"),
        ("bus.bitrate", 10**9, "1000000000 bit/s is outside 5000..1000000 bit/s"),
        ("record.decimation", 10**9, "is outside 1..10000"),
        ("plant_rate_hz", 50.0, "50 Hz is outside 100..10000 Hz"),
    ],
)
def test_a_bench_file_with_a_value_outside_its_range(tmp_path, key, value, words):
    message = refused(load_bench, write(tmp_path, changed(BENCH, key, value), "bench.yaml"), key)
    assert words in message, message


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("duration_s", 1e12, "1e+12 s is outside 0.001..604800 s"),
        ("max_speed_error_kmh", 1e6, "1000000 km/h is outside 0.1..250 km/h"),
        ("driver.max_gap_s", 3600.0, "3600 s is outside 0.001..60 s"),
    ],
)
def test_a_scenario_file_with_a_value_outside_its_range(tmp_path, key, value, words):
    message = refused(load_scenario, write(tmp_path, changed(SCENARIO, key, value), "scenario.yaml"), key)
    assert words in message, message


def test_nan_in_a_real_file_is_refused(tmp_path):
    path = tmp_path / "car.yaml"
    text = (CONFIG_DIR / "vehicle" / "yeo2002_10kw.yaml").read_text(encoding="utf-8")
    path.write_text(text.replace("pad_friction_coefficient: 0.38", "pad_friction_coefficient: .nan"), encoding="utf-8")
    assert "must be finite" in refused(load_vehicle, path, "plant.wheel_brakes.pad_friction_coefficient")


# ---------------------------------------------------------------- values that contradict each other


@pytest.mark.parametrize(
    ("changes", "key", "words"),
    [
        ({"driver.hold_brake_force_n": 100.0}, "driver.hold_brake_force_n", "100 N is above brake_force_max_n (60 N)"),
        (  # within 0..2000 N, but through this booster and bore beyond what a brake circuit carries
            {"driver.brake_force_max_n": 2000.0, "driver.hold_brake_force_n": 2000.0},
            "driver.brake_force_max_n",
            "2000 N gives 373.6 bar in the master cylinder",
        ),
        ({"plant.motor.max_speed_rpm": 5000.0}, "plant.motor.max_speed_rpm", "engine.max_speed_rpm (6000 r/min)"),
        ({"plant.motor.max_power_kw": 60.0}, "plant.motor.max_speed_rpm", "base speed"),
        ({"plant.strategy.target_soc_pct": 96.0}, "plant.strategy.target_soc_pct", "usable range (20-95 %)"),
        ({"plant.wheel_brakes.effective_radius_m": 0.3}, "plant.wheel_brakes.effective_radius_m", "inside the wheel"),
        ({"plant.accumulator.leakage_cm3_s": 4.0}, "plant.accumulator.leakage_cm3_s", "could never charge"),
        ({"plant.battery.voltage_max_v": 300.0}, "plant.battery.voltage_max_v", "could not charge"),
        ({"plant.battery.voltage_min_v": 280.0}, "plant.battery.voltage_min_v", "could not discharge"),
        ({"plant.engine.idle_speed_rpm": 700.0}, "plant.engine.torque_curve_speed_rpm", "must span idle_speed_rpm"),
        ({"plant.cvt.ratio_max": 2.6}, "plant.cvt.shift_ratio", "must span ratio_min to ratio_max"),
    ],
)
def test_a_vehicle_file_with_values_that_contradict_each_other(tmp_path, changes, key, words):
    data = VEHICLE
    for k, v in changes.items():
        data = changed(data, k, v)
    message = refused(load_vehicle, write(tmp_path, data, "car.yaml"), key)
    assert words in message, message


def test_a_driver_hold_force_above_the_pedal_s_maximum_never_reaches_a_run(tmp_path):
    """The measured case: a hold force far above the full-brake force was accepted and ran (9e7 bar)."""
    data = changed(VEHICLE, "driver.hold_brake_force_n", 1500.0)  # inside 0..2000 N, above the 60 N maximum
    message = refused(load_vehicle, write(tmp_path, data, "car.yaml"), "driver.hold_brake_force_n")
    assert "1500 N is above brake_force_max_n (60 N)" in message


def test_the_bench_spin_must_be_shorter_than_a_plant_step(tmp_path):
    data = changed(changed(BENCH, "plant_rate_hz", 200.0), "realtime.spin_s", 0.006)
    assert "below the plant step (5 ms" in refused(load_bench, write(tmp_path, data, "bench.yaml"), "realtime.spin_s")


@pytest.mark.parametrize(
    ("rig", "vehicle", "key", "words"),
    [
        ({"sensor_range_max_bar": 20.0}, {}, "driver.brake_force_max_n", "rig.sensor_range_max_bar: 20 bar"),
        ({}, {"plant.accumulator.precharge_bar": 100.0}, "plant.accumulator.precharge_bar", "rig.pump_on_below_bar"),
        ({}, {"plant.accumulator.relief_bar": 120.0}, "plant.accumulator.relief_bar", "never stop"),
        ({"sensor_noise_bar": 0.5}, {}, "regen.brake_detect_bar", "rig.sensor_noise_bar: 0.5 bar"),
    ],
)
def test_a_bench_that_does_not_fit_the_vehicle(tmp_path, rig, vehicle, key, words):
    bench = load_bench(write(tmp_path, {**BENCH, "rig": {**BENCH["rig"], **rig}}, "bench.yaml"))
    data = VEHICLE
    for k, v in vehicle.items():
        data = changed(data, k, v)
    path = write(tmp_path, data, "car.yaml")
    with pytest.raises(ConfigError) as e:
        check_bench_fits_vehicle(bench, load_vehicle(path), str(path))
    assert str(e.value).startswith(f"{path}: {key}: ") and words in str(e.value), str(e.value)


# ---------------------------------------------------------------- the command line


def test_a_run_with_a_non_physical_vehicle_exits_2_with_one_line(tmp_path):
    car = write(tmp_path, changed(VEHICLE, "plant.vehicle.mass_kg", 1e30), "heavy.yaml")
    bench = yaml.safe_load((CONFIG_DIR / "bench" / "embedded.yaml").read_text(encoding="utf-8"))
    config = write(tmp_path, {**bench, "vehicle": str(car)}, "bench.yaml")
    r = subprocess.run(
        [sys.executable, "-m", "hil.cli", "run", "paper", "--config", str(config), "--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr + r.stdout
    assert r.stderr.splitlines() == [
        f"hil-bench: {car}: plant.vehicle.mass_kg: 1e+30 kg is outside 100..100000 kg "
        "(a light quadricycle to a loaded heavy truck)"
    ]
    assert not (tmp_path / "run").exists()


# ---------------------------------------------------------------- the document


def test_the_document_s_tables_are_the_script_s():
    spec = importlib.util.spec_from_file_location("param_ranges", ROOT / "scripts" / "param_ranges.py")
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    text = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
    begin, end = text.index(script.BEGIN) + len(script.BEGIN) + 1, text.index(script.END)
    assert text[begin:end] == script.markdown(), "run: .venv/bin/python scripts/param_ranges.py --write"
    section = text[text.index("## Parameter ranges") : begin]
    assert "1e+30 kg is outside 100..100000 kg" in section


@pytest.mark.parametrize(
    ("x", "text"), [(1e30, "1e+30"), (1e-300, "1e-300"), (1e-5, "1e-5"), (2**32 - 1, "4294967295"), (0.38, "0.38")]
)
def test_numbers_in_messages(x, text):
    assert fmt(x) == text
