"""The energy ledger (docs/energy.md) on real runs: the paper's 10 kW scenario and a UDDS with the BCU in the
loop. Every stop's terms sum to what went in, the shortfall's causes to recoverable minus recovered, a stop's
ledger is the difference of two signals.csv rows, and the report draws it."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hil.criteria import jerk_mps3
from hil.io.record.writer import read_signal_arrays
from hil.ledger import CAUSES, IN, OUT

ROOT = Path(__file__).resolve().parents[2]
EMBEDDED = ROOT / "configs" / "bench" / "embedded.yaml"
CLOSURE_PCT = 0.5  # the bound; the integration and the held forces stay far below it (docs/energy.md)


def hil(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hil.cli", *args], capture_output=True, text=True, timeout=900, cwd=ROOT
    )


def run(tmp_path_factory: pytest.TempPathFactory, scenario: str) -> Path:
    out = tmp_path_factory.mktemp(scenario) / "run"
    r = hil("run", scenario, "--config", str(EMBEDDED), "--out", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    return out


@pytest.fixture(scope="module")
def paper10(tmp_path_factory):
    return run(tmp_path_factory, "paper_10kw")


@pytest.fixture(scope="module")
def udds(tmp_path_factory):
    return run(tmp_path_factory, "udds")


def stops(record: Path) -> list[dict[str, float]]:
    with open(record / "ledger.csv", encoding="utf-8") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def ledger(record: Path) -> dict:
    return json.loads((record / "summary.json").read_text())["energy_ledger"]


@pytest.mark.parametrize("which", ["paper10", "udds"])
def test_every_stop_and_the_run_sum_to_what_went_in(which, request):
    record = request.getfixturevalue(which)
    rows, run_ledger = stops(record), ledger(record)
    assert rows and run_ledger["stops"] == len(rows)
    for row in [*rows, run_ledger]:
        total_in = sum(row[f"{n}_wh"] for n in IN)
        total_out = sum(row[f"{n}_wh"] for n in OUT)
        assert total_in > 0.0
        # the sinks are accumulated from forces and torques, the source from the speeds at the two ends:
        # they agree only if every joule is accounted for
        assert abs(total_out - total_in) <= CLOSURE_PCT / 100 * total_in, row
        # and the causes sum to the shortfall (a fixed-order attribution, exact up to rounding)
        short = sum(row[f"short_{c}_wh"] for c in CAUSES)
        assert short == pytest.approx(row["recoverable_wh"] - row["recovered_wh"], rel=1e-9, abs=1e-9)
        assert 0.0 <= row["recovered_wh"] <= row["recoverable_wh"] + 1e-6
    # the run is the sum of its stops
    for n in (*IN, *OUT, "recoverable", "recovered", *(f"short_{c}" for c in CAUSES)):
        assert run_ledger[f"{n}_wh"] == pytest.approx(sum(r[f"{n}_wh"] for r in rows), rel=1e-9, abs=1e-9)


def test_a_stop_is_the_difference_of_two_record_rows(udds):
    """Cumulative columns: a stop's terms are row(end) - row(start) of signals.csv, to rounding."""
    s = read_signal_arrays(udds / "signals.csv")
    for row in stops(udds):
        a, b = (int(np.argmin(np.abs(s["t_s"] - row[k]))) for k in ("start_s", "end_s"))
        # the record's clock is k dt, the plant's a sum of dt: they part by rounding only
        assert abs(s["t_s"][a] - row["start_s"]) < 1e-6 and abs(s["t_s"][b] - row["end_s"]) < 1e-6

        def d(col: str, a: int = a, b: int = b) -> float:
            return float(s[col][b] - s[col][a]) / 3600.0

        assert row["road_load_wh"] == pytest.approx(d("road_load_j"), abs=1e-9)
        assert row["front_friction_wh"] == pytest.approx(d("front_friction_j"), abs=1e-9)
        assert row["rear_friction_wh"] == pytest.approx(d("friction_j") - d("front_friction_j"), abs=1e-9)
        assert row["stored_wh"] == pytest.approx(-d("battery_cell_j"), abs=1e-9)
        # the stop ends at standstill or just before the drive pedal, never with it pressed
        assert row["speed_end_kmh"] == 0.0 or s["accelerator"][b] <= 0.0


def test_the_paper_10kw_stops_are_the_physics_of_fig_12(paper10, car10):
    """Two stops; the kinetic energy is the car's at the brake application; the 25 N m cap, not SOC or the
    charge limit, is what keeps the motor from more (docs/model.md, deviations 5 and 9)."""
    rows = stops(paper10)
    assert len(rows) == 2
    vp = car10.plant.vehicle
    m = vp.mass_kg + vp.wheel_inertia_kg_m2 / vp.tyre_radius_m**2
    for row in rows:
        car = 0.5 * m * (row["speed_start_kmh"] / 3.6) ** 2 / 3600.0
        shaft_share = row["kinetic_in_wh"] / car - 1.0  # the engine and rotor spinning down with the car
        assert row["speed_end_kmh"] == 0.0 and 0.0 < shaft_share < 0.03, row
        assert row["short_torque_cap_wh"] > 0.2 * (row["recoverable_wh"] - row["recovered_wh"])
        # SOC 60 %: W1 = 1; the charge limit 32 kW is above the 10 kW motor's rating
        assert row["short_soc_weight_wh"] == 0.0 and row["short_charge_power_limit_wh"] == 0.0
        # the lag (a CAN cycle, the sampling, the BCU's rise limit on its request) is small beside the rest:
        # 25 N m rising at the reference BCU's 100 N m/s takes 0.25 s of the hard stop's 6.5 s (4 %)
        assert abs(row["short_lag_wh"]) < 0.04 * row["recoverable_wh"]
    # the gentle stop: the rear does what the front's regen does not, the front nearly all regen
    gentle, hard = rows
    assert gentle["front_friction_wh"] < 0.1 * gentle["rear_friction_wh"]
    assert hard["front_friction_wh"] > 0.5 * hard["rear_friction_wh"]  # more than the motor can take


def test_the_report_draws_the_ledger(paper10, tmp_path):
    r = hil("report", str(paper10), "--out", str(tmp_path / "report"))
    assert r.returncode == 0, r.stdout + r.stderr
    png = tmp_path / "report" / "ledger_run.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (tmp_path / "report" / "report.md").read_text()
    assert "energy ledger" in md and "![ledger_run](ledger_run.png)" in md
    led = ledger(paper10)
    assert f"| {led['recoverable_wh']:.2f} | {led['recovered_wh']:.2f} | " in md  # the run's numbers, as recorded


def test_the_jerk_statistic_is_the_record_s(paper10, car10):
    """jerk_braking_p99_mps3, taken while the run goes, is the p99 of the record's jerk where the driver
    brakes above 2 km/h (docs/energy.md#jerk): within its 0.01 m/s^3 bin."""
    s = read_signal_arrays(paper10 / "signals.csv")
    j = jerk_mps3(s["t_s"], s["speed_kmh"])
    braking = (s["master_cylinder_bar"] > car10.regen.brake_detect_bar) & (s["speed_kmh"] > 2.0) & np.isfinite(j)
    x = np.sort(np.abs(j[braking]))
    kth = x[int(np.ceil(0.99 * x.size)) - 1]
    p99 = json.loads((paper10 / "summary.json").read_text())["jerk_braking_p99_mps3"]
    assert kth - 1e-6 <= p99 <= kth + 0.01 + 1e-6
