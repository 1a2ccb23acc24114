"""Reports of run records: a readable Fig. 12/13-like PNG, a Markdown table with the right numbers, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from hil.io.record.report import ReportError, write_report
from hil.io.record.schema import COLUMNS

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def synthetic_signals(n: int = 300, dt: float = 0.1, regen_nm: float = 25.0) -> dict[str, np.ndarray]:
    """Cruise at 50 km/h, then a 1 m/s^2 stop with regen; SOC rises while the motor generates."""
    t = dt * np.arange(1, n + 1)
    target = np.clip(50.0 - 3.6 * 1.0 * (t - 5.0), 0.0, 50.0)
    speed = np.clip(50.0 - 3.6 * 1.0 * (t - 5.3), 0.0, 50.0)  # the driver lags a little
    braking = (t > 5.0) & (speed > 0.0)
    regen = np.where(braking & (speed > 10.0), regen_nm, 0.0)
    master = np.where(braking | (speed == 0.0), 8.0, 0.0)
    s = {c: np.zeros(n) for c in COLUMNS}
    front = np.maximum(master - 0.12 * regen, 0.0)  # reduced by the pressure equivalent of the regen torque
    s.update(
        t_s=t,
        target_speed_kmh=target,
        speed_kmh=speed,
        distance_m=np.cumsum(speed / 3.6 * dt),
        master_cylinder_bar=master,
        sensor_bar=master,
        rear_bar=master,
        front_bar=front,
        front_command_bar=front,
        accumulator_bar=np.full(n, 110.0),
        valve_active=np.ones(n),
        regen_request_nm=regen,
        regen_torque_nm=regen,
        motor_torque_nm=np.where(braking, -regen, np.where(speed > 0.0, 8.0, 0.0)),
        engine_speed_rpm=np.full(n, 1500.0),
        ratio=np.interp(speed, [0.0, 50.0], [2.47, 0.455]),
        soc_pct=60.0 + np.cumsum(regen) * 1e-4,
        fuel_g=0.01 * t,
        bcu_healthy=np.ones(n),
    )
    return s


def make_run(
    root: Path,
    name: str,
    *,
    algorithm: str = "I",
    vehicle: str = "yeo2002_10kw",
    schedule: str = "paper",
    braking_wh: float = 40.0,
    regen_wh: float = 10.0,
    signals: dict | None = None,
    extra: dict | None = None,
) -> Path:
    """A run directory with the layout RunRecorder.finish() leaves."""
    run = root / name
    run.mkdir(parents=True)
    sig = signals if signals is not None else synthetic_signals()
    cols = list(sig)
    with open(run / "signals.csv", "w", encoding="utf-8") as f:
        f.write(",".join(cols) + "\n")
        for row in zip(*(sig[c] for c in cols)):
            f.write(",".join(map(repr, map(float, row))) + "\n")
    summary = {
        "scenario": "paper",
        "clock": "lockstep",
        "interface": "virtual",
        "channel": "x",
        "duration_s": 30.0,
        "distance_km": 0.1234,
        "traction_energy_wh": 20.0,
        "braking_energy_wh": braking_wh,
        "regen_energy_wh": regen_wh,
        "friction_energy_wh": braking_wh - regen_wh,
        "fuel_g": 3.0,
        "soc_start": 60.0,
        "soc_end": 60.1234,
        "speed_error_rms_kmh": 0.5,
        "speed_error_max_kmh": 1.2,
        "lateness_p99_us": 0.0,
        "overruns": 0,
        "real_time_factor": 10.0,
        "can_tx": 1,
        "can_rx": 1,
        "e2e_errors": 0,
        "bcu_timeouts": 0,
        "valve_fallbacks": 0,
        "pump_starts": 0,
        "verdict": "pass",
        "failed_checks": [],
        "dropped_records": 0,
        **(extra or {}),
    }
    (run / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    config = {
        "bench": {"clock": "lockstep"},
        "scenario": {"name": "paper", "schedule": schedule, "duration_s": None},
        "vehicle": f"/somewhere/configs/vehicle/{vehicle}.yaml",
        "algorithm": algorithm,
        "dbc": "x.dbc",
    }
    (run / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
    (run / "timing.json").write_text("{}", encoding="utf-8")
    return run


def table_rows(md: str) -> dict[str, list[str]]:
    rows = [line.strip("|").split("|") for line in md.splitlines() if line.startswith("| run_")]
    return {cells[0].strip(): [c.strip() for c in cells] for cells in rows}


def test_two_runs_give_a_readable_figure_and_a_table_with_the_right_numbers(tmp_path):
    image = pytest.importorskip("matplotlib.image")
    a = make_run(tmp_path, "run_I", algorithm="I", vehicle="yeo2002_30kw", braking_wh=40.0, regen_wh=10.0)
    b = make_run(
        tmp_path,
        "run_II",
        algorithm="II",
        vehicle="yeo2002_30kw",
        braking_wh=40.0,
        regen_wh=14.0,
        signals=synthetic_signals(regen_nm=75.0),
    )
    files = write_report([a, b], tmp_path / "report")
    fig, md_path = tmp_path / "report" / "fig_paper.png", tmp_path / "report" / "report.md"
    assert files == [fig, md_path]
    assert fig.read_bytes()[:8] == PNG_SIGNATURE
    pixels = image.imread(fig)
    assert pixels.shape[:2] == (1440, 1200)  # 10 x 12 inches at 120 dpi
    assert pixels[..., :3].var() > 0.0  # not blank
    md = md_path.read_text(encoding="utf-8")
    rows = table_rows(md)
    assert set(rows) == {"run_I", "run_II"}
    head = [
        c.strip() for c in next(line for line in md.splitlines() if line.startswith("| run |")).strip("|").split("|")
    ]
    row_i, row_ii = (dict(zip(head, rows[k])) for k in ("run_I", "run_II"))
    assert row_i["regen share [%]"] == "25.0" and row_ii["regen share [%]"] == "35.0"
    assert row_i["algorithm"] == "I" and row_ii["algorithm"] == "II" and row_i["vehicle"] == "yeo2002_30kw"
    assert row_i["regen_energy_wh"] == "10.00" and row_i["braking_energy_wh"] == "40.00"
    assert row_i["soc_end"] == "60.12" and row_i["distance_km"] == "0.123" and row_i["verdict"] == "pass"
    assert "![fig_paper](fig_paper.png)" in md


def test_criteria_are_listed_per_run_and_a_zero_braking_energy_has_no_share(tmp_path):
    pytest.importorskip("matplotlib")
    criteria = [
        {"name": "speed_error", "passed": True, "value": 1.2, "bound": 3.0, "message": ""},
        {"name": "regen_share", "passed": False, "value": 0.0, "unit": "%", "bound": ">= 10", "message": "no regen"},
        {"name": "vs_I", "passed": None, "value": None, "bound": "> run I", "message": "no other run"},
    ]
    run = make_run(
        tmp_path,
        "run_a",
        braking_wh=0.0,
        regen_wh=0.0,
        extra={"criteria": criteria, "verdict": "fail", "failed_checks": ["the BCU timed out 3 times"]},
    )
    write_report([run], tmp_path / "out", title="Check")
    md = (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    assert md.startswith("# Check\n")
    assert "- PASS speed_error: value 1.2, bound 3.0" in md
    assert "- FAIL regen_share: no regen" in md
    assert "- N/A vs_I: no other run" in md
    assert "- FAIL the BCU timed out 3 times" in md
    assert table_rows(md)["run_a"][8] == "n/a"


def test_missing_and_incomplete_run_directories_are_refused(tmp_path):
    with pytest.raises(ReportError, match="no such run directory"):
        write_report([tmp_path / "nothing"], tmp_path / "out")
    partial = make_run(tmp_path, "run_b.partial")
    with pytest.raises(ReportError, match="incomplete record"):
        write_report([partial], tmp_path / "out")
    with pytest.raises(ReportError, match=r"only run_b\.partial exists"):
        write_report([tmp_path / "run_b"], tmp_path / "out")
    (make_run(tmp_path, "run_c") / "summary.json").unlink()
    with pytest.raises(ReportError, match="summary.json missing"):
        write_report([tmp_path / "run_c"], tmp_path / "out")
    with pytest.raises(ReportError, match="no run directories"):
        write_report([], tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_a_missing_column_is_named(tmp_path):
    sig = synthetic_signals()
    del sig["rear_bar"]
    run = make_run(tmp_path, "run_d", signals=sig)
    with pytest.raises(ReportError, match="rear_bar missing"):
        write_report([run], tmp_path / "out")


def test_runs_of_different_schedules_are_not_overlaid(tmp_path):
    a = make_run(tmp_path, "run_e")
    b = make_run(tmp_path, "run_f", schedule="udds")
    with pytest.raises(ReportError, match="schedule 'udds'.*differs"):
        write_report([a, b], tmp_path / "out")
    other = synthetic_signals()
    other["target_speed_kmh"] = np.clip(other["target_speed_kmh"] + 10.0, 0, 60)  # same name, another CSV
    c = make_run(tmp_path, "run_g", signals=other)
    with pytest.raises(ReportError, match="target speed differs"):
        write_report([a, c], tmp_path / "out")
