"""Resolving a run: scenario names and paths (one resolution for the CLI and the pytest plugin), the
vehicle, the schedule or trace, the SOC and the number of steps."""

from __future__ import annotations

import dataclasses

import pytest

from hil.errors import ConfigError
from hil.io.files.config import CONFIG_DIR, load_bench
from hil.runtime.plan import SCENARIO_DIR, load_scenario_ref, plan, scenario_path

BENCH = load_bench(CONFIG_DIR / "bench" / "embedded.yaml")


@pytest.mark.parametrize(
    "ref, expected",
    [
        ("udds", "udds.yaml"),
        ("paper.yaml", "paper.yaml"),
        ("cycles/us06_30kw_I", "cycles/us06_30kw_I.yaml"),
        ("cycles/us06_30kw_I.yaml", "cycles/us06_30kw_I.yaml"),
    ],
)
def test_names_resolve_under_configs_scenarios_from_any_directory(ref, expected, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert scenario_path(ref) == SCENARIO_DIR / expected


def test_a_file_in_the_working_directory_wins_over_a_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "udds.yaml").write_text("name: mine\nschedule: udds\n")
    assert scenario_path("udds.yaml").resolve() == (tmp_path / "udds.yaml").resolve()
    scenario, where = load_scenario_ref("udds.yaml")
    assert scenario.name == "mine" and where.resolve() == tmp_path.resolve()


def test_an_unknown_name_is_left_for_its_load_to_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert str(scenario_path("no_such_scenario")) == "no_such_scenario"
    with pytest.raises(ConfigError, match="no_such_scenario"):
        load_scenario_ref("no_such_scenario")


def test_a_scenario_plan_has_its_vehicle_schedule_soc_and_steps():
    scenario, where = load_scenario_ref("udds")
    p = plan(BENCH, dataclasses.replace(scenario, duration_s=2.5, grade_pct=10.0), where)
    assert p.vehicle_path.name == "yeo2002_10kw.yaml" and p.schedule is not None and p.trace is None
    assert p.steps == 2500 and p.soc_pct == p.vehicle.soc_initial_pct
    assert p.grade_rad == pytest.approx(0.0996687, abs=1e-6)  # atan(0.1)
    whole = plan(BENCH, scenario, where)
    assert whole.steps == round(whole.schedule.duration_s * 1000) == 1_369_000


def test_the_bench_at_rest_has_no_end():
    p = plan(BENCH, None, None)
    assert p.steps is None and p.schedule is None and p.grade_rad == 0.0 and p.algorithm == BENCH.bcu.algorithm


def test_a_replayed_trace_sets_the_duration(tmp_path):
    trace = tmp_path / "pedal.csv"
    trace.write_text("time_s,master_cylinder_bar\n0.0,0.0\n0.5,10.0\n1.0,0.0\n")
    scenario, where = load_scenario_ref("paper_10kw")
    from hil.config import ReplayConfig

    p = plan(BENCH, dataclasses.replace(scenario, driver=ReplayConfig(str(trace)), criteria=()), where)
    assert p.trace is not None and p.steps == 1500  # first sample to one sample period after the last


def test_an_soc_outside_the_battery_range_is_an_error_before_the_run():
    scenario, where = load_scenario_ref("udds")
    with pytest.raises(ConfigError, match=r"soc_initial_pct 99 is outside the usable range"):
        plan(BENCH, dataclasses.replace(scenario, soc_initial_pct=99.0), where)
