"""A run's numbers: the energy summary, and the one judge of criteria that the CLI and the pytest plugin
share (a compare criterion is judged once, when the other run is at hand)."""

from __future__ import annotations

import numpy as np
import pytest

from hil.criteria import RunData, parse_criteria
from hil.io.record.schema import COLUMNS, SUMMARY_KEYS
from hil.plant.plant import Plant
from hil.runtime.summary import energy, judge, scenario_rows, soc_corrected

CRITERIA = parse_criteria(
    [
        {"name": "soc_higher", "summary": "soc_end", "compare": {"run": "other", "relation": "gt"}},
        {"name": "regen_small", "signal": "regen_torque_nm", "stat": "max", "max": 5.0},
    ],
    "test.yaml",
    COLUMNS,
    SUMMARY_KEYS,
)


def _signals(regen_max: float) -> dict[str, np.ndarray]:
    t = np.arange(0.0, 1.0, 0.01)
    return {"t_s": t, "regen_torque_nm": np.linspace(0.0, regen_max, len(t))}


def test_energy_of_a_plant_state_in_its_units(car10):
    s = (
        Plant(car10.plant)
        .initial_state(60.0)
        ._replace(
            distance_m=1500.0,
            traction_j=7200.0,
            friction_braking_j=1800.0,
            powertrain_braking_j=1800.0,
            regen_battery_j=900.0,
            fuel_g=12.5,
            soc=0.61,
        )
    )
    assert energy(s) == pytest.approx(
        {
            "distance_km": 1.5,
            "traction_energy_wh": 2.0,
            "braking_energy_wh": 1.0,
            "regen_energy_wh": 0.25,
            "friction_energy_wh": 0.5,
            "fuel_g": 12.5,
            "soc_end": 61.0,
        }
    )


def test_soc_corrected_fuel_values_the_battery_change_as_fuel(car10):
    """10 Wh stored in the cells cost 0.25 g/kWh-engine fuel through the motor (0.90) and the cells (0.95):
    2.92 g; 100 g of gasoline (43 MJ/kg) hold 1194 Wh, so the net energy change is 0.84 % (SAE J1711)."""
    s = Plant(car10.plant).initial_state(60.0)._replace(fuel_g=100.0, battery_cell_j=-36_000.0)
    got = soc_corrected(s, 43.0)
    assert got["battery_energy_change_wh"] == pytest.approx(10.0)
    assert got["fuel_soc_corrected_g"] == pytest.approx(100.0 - 10.0 * 0.25 / (0.90 * 0.95))
    assert got["net_energy_change_pct"] == pytest.approx(100.0 * 10.0 / (100.0 * 43e3 / 3600.0))
    drawn = soc_corrected(s._replace(battery_cell_j=36_000.0), 43.0)  # drawn from the cells: more fuel
    assert drawn["fuel_soc_corrected_g"] == pytest.approx(100.0 + 10.0 * 0.25 / (0.90 * 0.95))
    assert soc_corrected(s._replace(fuel_g=0.0), 43.0)["net_energy_change_pct"] == 0.0


def test_without_the_other_run_a_compare_is_left_open_and_the_rest_judged():
    summary = {"soc_end": 60.0, "failed_checks": [], "verdict": "pass"}
    results = judge(summary, CRITERIA, _signals(6.0))
    assert [r.passed for r in results] == [None, False]
    assert summary["verdict"] == "fail" and len(summary["failed_checks"]) == 1
    assert "regen_small" in summary["failed_checks"][0]


def test_with_the_other_run_only_the_compare_is_added_once():
    summary = {"soc_end": 60.0, "failed_checks": [], "verdict": "pass"}
    judge(summary, CRITERIA, _signals(6.0))  # as the CLI does
    others = {"other": RunData(_signals(1.0), {"soc_end": 61.0})}
    results = judge(summary, CRITERIA, _signals(6.0), others=others)  # as the plugin does
    assert [r.passed for r in results] == [False, False]
    assert len(summary["failed_checks"]) == 2  # regen_small once, soc_higher once
    assert sum("soc_higher" in m for m in summary["failed_checks"]) == 1


def test_a_passing_compare_keeps_a_passing_verdict():
    summary = {"soc_end": 62.0, "failed_checks": [], "verdict": "pass"}
    judge(summary, CRITERIA, _signals(1.0))
    judge(summary, CRITERIA, _signals(1.0), others={"other": RunData(_signals(1.0), {"soc_end": 61.0})})
    assert summary["verdict"] == "pass" and summary["failed_checks"] == []
    assert [c["passed"] for c in summary["criteria"]] == [True, True]


def test_a_daemon_is_judged_on_its_scenario_rows_alone():
    signals = {"t_s": np.arange(0.0, 3.0, 0.01), "speed_kmh": np.zeros(300)}
    rows = scenario_rows(signals, 1.0, 1e-3)
    assert rows["t_s"][-1] == pytest.approx(1.0) and len(rows["speed_kmh"]) == 101
