"""Bench and scenario configuration files: the shipped ones load, bad ones fail naming file and key."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hil.io.files.config import CONFIG_DIR, load_bench, load_scenario
from hil.params import ConfigError

BENCHES = sorted((CONFIG_DIR / "bench").glob("*.yaml"))
SCENARIOS = sorted((CONFIG_DIR / "scenarios").rglob("*.yaml"))


@pytest.mark.parametrize("path", BENCHES, ids=lambda p: p.stem)
def test_shipped_bench_configs_load(path):
    b = load_bench(path)
    assert b.plant_rate_hz == 1000 and b.rig.pump_on_below_bar == 100.0
    assert (b.bus is None) == (b.bcu.mode == "embedded")


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_scenarios_load(path):
    assert load_scenario(path).name == path.stem


def write(tmp_path: Path, change) -> Path:
    data = yaml.safe_load((CONFIG_DIR / "bench" / "vcan0.yaml").read_text())
    change(data)
    path = tmp_path / "bench.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    "change, key, word",
    [
        (lambda d: d.update(clock="fast"), "clock", "realtime or lockstep"),
        (lambda d: d["bcu"].update(mode="remote"), "bcu.mode", "one of"),
        (lambda d: d.update(can_period_s=0.01), "can_period_s", "no longer a setting: the CAN cycle is the DBC's"),
        (lambda d: d.update(bus=None), "bcu.mode", "spawn needs a bus"),
        (lambda d: d["bus"].update(interface="virtual"), "bus.interface", "does not leave its process"),
        (lambda d: d["bcu"].update(algorithm="III"), "bcu.algorithm", "I or II"),
        (lambda d: d["rig"].update(pump_off_above_bar=90.0), "rig.pump_off_above_bar", "above"),
        (lambda d: d["record"].update(can_log="mf4"), "record.can_log", "blf or log"),
        (lambda d: d["bus"].update(options={"port": [1, 2]}), "bus.options.port", "expected a number"),
        (lambda d: d["bus"].update(baud=5), "bus.baud", "unknown key"),
        (lambda d: d["bus"].update(interface="bogus"), "bus.interface", "unknown CAN interface 'bogus'"),
        (lambda d: d.update(vehicle="nosuch"), "vehicle", "nosuch: no such file or vehicle parameter set"),
    ],
)
def test_bad_bench_config_names_the_key(tmp_path, change, key, word):
    path = write(tmp_path, change)
    with pytest.raises(ConfigError) as e:
        load_bench(path)
    assert str(e.value).startswith(f"{path}: {key}: ") and word in str(e.value)


@pytest.mark.parametrize(
    "criterion, word",
    [
        ({"name": "v", "summary": "verdict", "max": 1}, "unknown summary key 'verdict'"),  # text, not a number
        ({"name": "s", "signal": "soc", "stat": "max", "max": 1}, "unknown signal 'soc'"),
    ],
)
def test_a_scenario_criterion_on_a_name_the_run_has_no_number_for_fails_at_load(tmp_path, criterion, word):
    data = yaml.safe_load((CONFIG_DIR / "scenarios" / "paper_10kw.yaml").read_text())
    data["criteria"] = [criterion]
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=word):
        load_scenario(path)


def test_a_scenario_needs_only_a_name_and_what_drives_it(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: s\nschedule: paper\n")
    s = load_scenario(path)
    assert (s.vehicle, s.algorithm, s.soc_initial_pct, s.duration_s) == (None, None, None, None)
    assert (s.grade_pct, s.max_speed_error_kmh, s.description, s.criteria) == (0.0, 3.0, "", ())


@pytest.mark.parametrize(
    "text, word",
    [
        ("name: s\nschedule: nosuch\n", "s.yaml: schedule: 'nosuch' is neither a builtin"),
        ("name: s\nschedule: paper\nvehicle: nosuch\n", "s.yaml: vehicle: nosuch: no such file or vehicle"),
    ],
)
def test_names_a_scenario_resolves_at_run_time_are_checked_at_load(tmp_path, text, word):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=word):
        load_scenario(path)


def test_a_binary_file_is_named(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_bytes(b"name: s\n\xff\xfe")
    with pytest.raises(ConfigError, match=r"s\.yaml: not a text \(UTF-8\) file: byte 8 is 0xff"):
        load_scenario(path)
