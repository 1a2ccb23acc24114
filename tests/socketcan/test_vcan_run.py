"""The bench and a spawned BCU over real SocketCAN (vcan0): lockstep and a short realtime run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]


def scenario(tmp_path: Path, seconds: float | None) -> Path:
    """paper_10kw (Fig. 12) whole with its criteria, or its first `seconds` without them."""
    path = ROOT / "configs/scenarios/paper_10kw.yaml"
    if seconds is None:
        return path
    data = yaml.safe_load(path.read_text())
    data.update(name=f"paper{seconds:g}", duration_s=seconds, max_speed_error_kmh=10.0, criteria=[])
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def run(tmp_path: Path, seconds: float | None, clock: str) -> tuple[subprocess.CompletedProcess, dict, Path]:
    out = tmp_path / clock
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "hil.cli",
            "run",
            str(scenario(tmp_path, seconds)),
            "--config",
            str(ROOT / "configs/bench/vcan0.yaml"),
            "--clock",
            clock,
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=1500,
    )
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else {}
    return r, summary, out


def test_paper_10kw_scenario_with_its_criteria_over_vcan0(tmp_path):
    """Fig. 12 end to end over the kernel's CAN stack: every claim of the scenario holds."""
    r, s, out = run(tmp_path, None, "lockstep")
    assert r.returncode == 0, r.stdout + r.stderr
    assert s["interface"] == "socketcan" and s["channel"] == "vcan0" and s["verdict"] == "pass"
    # every one of the scenario's criteria was evaluated, and passed
    scenario = yaml.safe_load((ROOT / "configs/scenarios/paper_10kw.yaml").read_text(encoding="utf-8"))
    assert s["criteria_verdict"] == "pass" and len(s["criteria"]) == len(scenario["criteria"]) >= 9
    assert s["regen_energy_wh"] > 0 and s["bcu_timeouts"] == 0 and s["dropped_records"] == 0
    assert s["can_rx"] >= 9350  # one BCU answer per 10 ms cycle


def test_short_realtime_run_over_vcan0(tmp_path):
    # under software emulation the loop cannot hold 1 kHz: behaviour only, lateness is just reported
    r, s, out = run(tmp_path, 5.0, "realtime")
    assert r.returncode in (0, 1), r.stdout + r.stderr
    assert s["clock"] == "realtime" and s["duration_s"] == pytest.approx(5.0)
    assert s["can_rx"] > 0 and s["dropped_records"] == 0
    timing = json.loads((out / "timing.json").read_text())
    print(
        f"realtime over vcan0 in the guest: lateness p99 {timing['lateness_p99_us']} us, "
        f"overruns {timing['overruns']}, skipped {timing['skipped_steps']}"
    )
