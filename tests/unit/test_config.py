"""Vehicle parameter sets from YAML: the shipped sets load, and every class of bad input is a ConfigError
whose message names the file, the dotted key and what is wrong ("<file>: <dotted.key>: <problem>")."""

import copy
import dataclasses
import os
from pathlib import Path

import pytest
import yaml

from hil.config import VehicleConfig
from hil.io.files.config import CONFIG_DIR, load_vehicle
from hil.params import ConfigError

VEHICLE_DIR = CONFIG_DIR / "vehicle"
BASE_YAML = VEHICLE_DIR / "yeo2002_10kw.yaml"
BASE_TEXT = BASE_YAML.read_text(encoding="utf-8")
BASE_DATA = yaml.safe_load(BASE_TEXT)


# ---------------------------------------------------------------- helpers


def _walk(data: dict, dotted: str) -> tuple[dict, str]:
    """The mapping that holds the last part of `dotted`, and that last part."""
    *parents, leaf = dotted.split(".")
    for part in parents:
        data = data[part]
    return data, leaf


def get_key(data: dict, dotted: str) -> object:
    parent, leaf = _walk(data, dotted)
    return parent[leaf]


def set_key(data: dict, dotted: str, value: object) -> None:
    parent, leaf = _walk(data, dotted)
    parent[leaf] = value


def del_key(data: dict, dotted: str) -> None:
    parent, leaf = _walk(data, dotted)
    del parent[leaf]


@pytest.fixture
def base() -> dict:
    """A fresh, mutable copy of the parsed 10 kW parameter set."""
    return copy.deepcopy(BASE_DATA)


@pytest.fixture
def write_yaml(tmp_path):
    """Dump a (modified) mapping to a YAML file under tmp_path; returns its path."""

    def write(data: object, name: str = "bad.yaml") -> Path:
        path = tmp_path / name
        path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
        return path

    return write


@pytest.fixture
def write_text(tmp_path):
    """Write raw text to a file under tmp_path; returns its path."""

    def write(text: str, name: str = "bad.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return write


@pytest.fixture
def write_replaced(write_text):
    """The real 10 kW YAML text with one exact, unique substring replaced."""

    def write(old: str, new: str, name: str = "bad.yaml") -> Path:
        assert BASE_TEXT.count(old) == 1, f"{old!r} must occur exactly once in {BASE_YAML.name}"
        return write_text(BASE_TEXT.replace(old, new), name)

    return write


def load_error(path: Path | str) -> str:
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    return str(info.value)


def assert_rejected(path: Path, key: str, *words: str) -> str:
    """Loading `path` fails naming the file and `key` in the documented format, and the problem `words`."""
    message = load_error(path)
    assert str(path) in message
    assert message.startswith(f"{path}: {key}: "), message
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"
    return message


# ---------------------------------------------------------------- the shipped sets


def test_shipped_sets_load_with_paper_values():
    small = load_vehicle("yeo2002_10kw")
    large = load_vehicle(VEHICLE_DIR / "yeo2002_30kw.yaml")
    assert isinstance(small, VehicleConfig) and isinstance(large, VehicleConfig)
    assert (small.name, large.name) == ("yeo2002_10kw", "yeo2002_30kw")

    for cfg in (small, large):
        v = cfg.plant.vehicle
        assert v.mass_kg == pytest.approx(1380.0)
        assert v.final_drive_ratio == pytest.approx(5.763)
        assert v.tyre_radius_m == pytest.approx(0.279)
        assert (cfg.plant.cvt.ratio_min, cfg.plant.cvt.ratio_max) == pytest.approx((0.455, 2.47))
        assert (cfg.regen.v1_kmh, cfg.regen.v2_kmh) == pytest.approx((10.0, 20.0))
        assert max(cfg.plant.engine.torque_curve_nm) == pytest.approx(140.0)
        assert isinstance(cfg.plant.engine.torque_curve_nm, tuple)
    assert (small.plant.motor.max_power_kw, small.plant.motor.max_torque_nm) == pytest.approx((10.0, 50.0))
    assert (large.plant.motor.max_power_kw, large.plant.motor.max_torque_nm) == pytest.approx((30.0, 150.0))

    # by name and by path give the same record, and it is frozen
    assert load_vehicle(BASE_YAML) == small
    assert load_vehicle(str(BASE_YAML)) == small
    with pytest.raises(dataclasses.FrozenInstanceError):
        small.plant.vehicle.mass_kg = 1.0  # type: ignore[misc]


def test_unmodified_copy_loads(base, write_yaml):
    """The round trip the other tests rely on: a dumped, unmodified copy loads."""
    assert load_vehicle(write_yaml(base, "copy.yaml")) == load_vehicle(BASE_YAML)


# ---------------------------------------------------------------- keys


@pytest.mark.parametrize(
    ("parent", "bad", "known"),
    [
        ("", "colour", ("name", "plant", "regen", "driver")),
        ("plant", "gearbox", ("vehicle", "engine", "motor", "battery", "cvt")),
        ("plant.motor", "max_powr_kw", ("max_power_kw", "max_torque_nm")),
        ("regen", "v3_kmh", ("v1_kmh", "v2_kmh")),
    ],
)
def test_unknown_key_is_named_with_known_keys(base, write_yaml, parent, bad, known):
    section = get_key(base, parent) if parent else base
    if bad == "max_powr_kw":  # a typo: the key is renamed, not added
        section[bad] = section.pop("max_power_kw")
    else:
        section[bad] = 1.0
    key = f"{parent}.{bad}" if parent else bad
    message = assert_rejected(write_yaml(base), key, "unknown", "known")
    for name in known:
        assert name in message


@pytest.mark.parametrize(
    "key",
    ["plant.battery.capacity_kwh", "plant.vehicle.mass_kg", "plant.cvt", "regen.v2_kmh", "soc_initial_pct"],
)
def test_missing_key_is_named(base, write_yaml, key):
    del_key(base, key)
    assert_rejected(write_yaml(base), key, "missing")


# ---------------------------------------------------------------- types


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("plant.vehicle.mass_kg", "heavy", ("expected a number", "str", "heavy")),
        ("plant.vehicle.mass_kg", True, ("expected a number", "bool")),  # bool is not a number
        ("plant.vehicle.mass_kg", None, ("expected a number",)),
        ("plant.vehicle.mass_kg", [1380.0], ("expected a number", "list")),
        ("plant.vehicle", 3, ("expected a mapping", "int")),
        ("regen", [10.0, 20.0], ("expected a mapping", "list")),
        ("plant.engine.torque_curve_nm", 140, ("expected a", "list", "int")),
        ("plant.engine.torque_curve_nm", [], ("non-empty list",)),
        ("plant.wheel_brakes.ideal_distribution", "no", ("expected true or false",)),
        ("plant.wheel_brakes.ideal_distribution", 0, ("expected true or false",)),
        ("name", 10, ("expected a string", "int")),
    ],
)
def test_wrong_type_is_named(base, write_yaml, key, value, words):
    set_key(base, key, value)
    assert_rejected(write_yaml(base), key, *words)


def test_wrong_type_inside_a_table_names_the_element(base, write_yaml):
    base["plant"]["engine"]["torque_curve_nm"][3] = "lots"
    assert_rejected(write_yaml(base), "plant.engine.torque_curve_nm[3]", "expected a number", "lots")


def test_bool_in_yaml_text_is_not_a_number(write_replaced):
    path = write_replaced("mass_kg: 1380.0", "mass_kg: true")
    assert_rejected(path, "plant.vehicle.mass_kg", "expected a number", "bool")


# ---------------------------------------------------------------- non-physical values


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("plant.vehicle.mass_kg", -5.0, ("must be > 0", "got -5")),
        ("plant.vehicle.mass_kg", 0, ("must be > 0", "got 0")),
        ("plant.vehicle.tyre_radius_m", 0.0, ("must be >", "got 0")),
        ("plant.battery.capacity_kwh", -1.5, ("must be > 0",)),
        ("plant.vehicle.final_drive_efficiency", 1.2, ("must be <= 1",)),
        (
            "plant.battery.ocv_v",
            [252.0, 270.0, 278.0, 283.0, -286.0, 289.0, 292.0, 295.0, 299.0, 306.0, 320.0],
            ("must be > 0",),
        ),
    ],
)
def test_out_of_bounds_value_is_named(base, write_yaml, key, value, words):
    set_key(base, key, value)
    expected_key = "plant.battery.ocv_v[4]" if key.endswith("ocv_v") else key
    assert_rejected(write_yaml(base), expected_key, *words)


@pytest.mark.parametrize("literal", [".nan", ".NaN", ".inf", "-.inf"])
def test_nan_and_inf_are_not_finite(write_replaced, literal):
    path = write_replaced("mass_kg: 1380.0", f"mass_kg: {literal}")
    assert_rejected(path, "plant.vehicle.mass_kg", "finite")


def test_nan_in_a_table_is_not_finite(base, write_yaml):
    base["plant"]["battery"]["ocv_v"][2] = float("nan")
    assert_rejected(write_yaml(base), "plant.battery.ocv_v[2]", "finite")


# ---------------------------------------------------------------- cross-field rules


def test_cvt_ratio_range_upside_down(base, write_yaml):
    base["plant"]["cvt"].update(ratio_min=2.47, ratio_max=0.455)
    assert_rejected(write_yaml(base), "plant.cvt.ratio_max", "must be above ratio_min", "upside down")


@pytest.mark.parametrize(("v1", "v2"), [(20.0, 10.0), (15.0, 15.0)])
def test_v2_must_be_above_v1(base, write_yaml, v1, v2):
    base["regen"].update(v1_kmh=v1, v2_kmh=v2)
    assert_rejected(write_yaml(base), "regen.v2_kmh", "must be above v1_kmh")


@pytest.mark.parametrize(
    ("changes", "key", "words"),
    [
        ({"soc_max_pct": 120.0}, "plant.battery.soc_max_pct", ("must be <= 100", "got 120")),
        ({"soc_min_pct": -5.0}, "plant.battery.soc_min_pct", ("must be >= 0", "got -5")),
        ({"soc_min_pct": 95.0, "soc_max_pct": 20.0}, "plant.battery.soc_max_pct", ("must be above soc_min_pct",)),
        ({"soc_min_pct": 50.0, "soc_max_pct": 50.0}, "plant.battery.soc_max_pct", ("must be above soc_min_pct",)),
    ],
)
def test_battery_soc_limits(base, write_yaml, changes, key, words):
    base["plant"]["battery"].update(changes)
    assert_rejected(write_yaml(base), key, *words)


@pytest.mark.parametrize("soc_initial", [10.0, 19.9, 95.1, 99.0])
def test_initial_soc_outside_usable_range(base, write_yaml, soc_initial):
    base["soc_initial_pct"] = soc_initial  # battery usable range is 20-95 %
    assert_rejected(write_yaml(base), "soc_initial_pct", "usable range", "20-95")


@pytest.mark.parametrize("soc_initial", [20.0, 95.0])
def test_initial_soc_at_the_limits_is_accepted(base, write_yaml, soc_initial):
    base["soc_initial_pct"] = soc_initial
    assert load_vehicle(write_yaml(base, "ok.yaml")).soc_initial_pct == soc_initial


def test_table_length_mismatch(base, write_yaml):
    base["plant"]["battery"]["ocv_v"].pop()
    assert_rejected(write_yaml(base), "plant.battery.ocv_v", "10 values", "soc_table_pct has 11")


@pytest.mark.parametrize(
    ("table", "index", "value"),
    [
        ("plant.engine.torque_curve_speed_rpm", 3, 1500),  # repeats the previous breakpoint
        ("plant.engine.torque_curve_speed_rpm", 5, 2000),  # goes back down
        ("plant.battery.soc_table_pct", 4, 25),
        ("plant.cvt.shift_ratio", 1, 0.4),
    ],
)
def test_breakpoints_must_increase(base, write_yaml, table, index, value):
    get_key(base, table)[index] = value
    assert_rejected(write_yaml(base), table, "increase", f"[{index}]")


@pytest.mark.parametrize(("full", "zero"), [(90.0, 80.0), (85.0, 85.0)])
def test_w1_zero_weight_must_be_above_full_weight(base, write_yaml, full, zero):
    base["regen"].update(soc_full_weight_pct=full, soc_zero_weight_pct=zero)
    assert_rejected(write_yaml(base), "regen.soc_zero_weight_pct", "must be above soc_full_weight_pct")


# ---------------------------------------------------------------- files


def test_malformed_yaml_names_file_and_line(write_replaced):
    path = write_replaced("mass_kg: 1380.0", "mass_kg: [1380")
    message = load_error(path)
    assert message.startswith(f"{path}: ")
    assert "not valid YAML" in message
    assert "line" in message
    # the unclosed bracket is on mass_kg's line; the parser notices it at the next token (next line)
    mass_line = BASE_TEXT.splitlines().index(next(line for line in BASE_TEXT.splitlines() if "mass_kg:" in line)) + 1
    assert f"line {mass_line}:" in message or f"line {mass_line + 1}:" in message


def test_malformed_yaml_reports_the_right_line(write_text):
    path = write_text("name: x\nsource: y\nplant: {vehicle: [1380\n")
    message = load_error(path)
    assert message.startswith(f"{path}: not valid YAML at line ")
    line = int(message.split("at line ")[1].split(":")[0])
    assert 3 <= line <= 4  # the unclosed bracket is on line 3; the parser notices by line 4 (end of file)


def test_missing_file(tmp_path):
    path = tmp_path / "does_not_exist.yaml"
    message = load_error(path)
    assert str(path) in message
    assert "cannot read" in message


def test_unknown_vehicle_name_lists_known_sets():
    message = load_error("no_such_car")
    assert message.startswith("no_such_car: ")
    assert "no such" in message
    assert "known" in message
    for known in ("yeo2002_10kw", "yeo2002_30kw"):
        assert known in message


@pytest.mark.parametrize("text", ["", "\n", "# only a comment\n", "---\n"])
def test_empty_file_is_not_a_mapping(write_text, text):
    path = write_text(text, "empty.yaml")
    message = load_error(path)
    assert message.startswith(f"{path}: ")
    assert "expected a mapping" in message


@pytest.mark.parametrize("text", ["- 1\n- 2\n", "just a string\n", "42\n"])
def test_top_level_not_a_mapping(write_text, text):
    path = write_text(text, "scalar.yaml")
    message = load_error(path)
    assert message.startswith(f"{path}: ")
    assert "expected a mapping" in message


@pytest.mark.parametrize("where", ["whole file", "as a value"])
def test_python_tags_are_refused_never_executed(tmp_path, write_text, write_replaced, monkeypatch, where):
    marker = tmp_path / "executed"
    calls = []
    monkeypatch.setattr(os, "system", lambda cmd: calls.append(cmd) or 0)
    tag = f'!!python/object/apply:os.system ["echo hi > {marker}"]'
    if where == "whole file":
        path = write_text(tag + "\n")
    else:
        path = write_replaced("mass_kg: 1380.0", f"mass_kg: {tag}")
    message = load_error(path)
    assert message.startswith(f"{path}: ")
    assert "not valid YAML" in message
    assert calls == []
    assert not marker.exists()


def test_scientific_notation_without_a_dot_is_a_number(tmp_path):
    path = tmp_path / "sci.yaml"
    text = (CONFIG_DIR / "vehicle" / "yeo2002_10kw.yaml").read_text().replace("mass_kg: 1380.0", "mass_kg: 1.38e3")
    path.write_text(text)
    assert load_vehicle(path).plant.vehicle.mass_kg == 1380.0


def test_duplicate_key_is_an_error(tmp_path):
    path = tmp_path / "dup.yaml"
    text = (
        (CONFIG_DIR / "vehicle" / "yeo2002_10kw.yaml")
        .read_text()
        .replace("    mass_kg: 1380.0", "    mass_kg: 1380.0\n    mass_kg: 13800.0")
    )
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"dup\.yaml: not valid YAML at line \d+: duplicate key 'mass_kg'"):
        load_vehicle(path)


def test_huge_integer_is_a_config_error(tmp_path):
    path = tmp_path / "huge.yaml"
    text = (
        (CONFIG_DIR / "vehicle" / "yeo2002_10kw.yaml").read_text().replace("mass_kg: 1380.0", "mass_kg: 1" + "0" * 400)
    )
    path.write_text(text)
    with pytest.raises(ConfigError, match="plant.vehicle.mass_kg: is too large"):
        load_vehicle(path)
