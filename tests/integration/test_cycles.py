"""Standard cycles as bench regressions: one scenario of each cycle, with its tracking and energy criteria.

scripts/cycle_table.py runs all twenty (5 cycles x 2 cars x 2 algorithms) for the README table; CI
runs one per cycle, both cars and both algorithms among them, each a test of its own (and a process of
its own), so that pytest-xdist spreads them over the CPUs.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SUBSET = ("udds_10kw_I", "hwfet_30kw_I", "us06_10kw_II", "wltc3b_30kw_II", "nedc_10kw_I")


@pytest.mark.slow
@pytest.mark.parametrize("name", SUBSET)
def test_cycle_meets_its_criteria(name, tmp_path):
    out = tmp_path / name
    r = subprocess.run(
        [sys.executable, "-m", "hil.cli", "run", str(ROOT / f"configs/scenarios/cycles/{name}.yaml")]
        + ["--config", str(ROOT / "configs/bench/embedded.yaml"), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=1800,
        cwd=ROOT,
    )
    assert (out / "summary.json").exists(), r.stdout + r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["verdict"] == "pass", "\n".join(s["failed_checks"])
    results = {c["name"]: c for c in s["criteria"]}
    assert {"distance", "tracking", "regen_energy", "soc_end"} <= set(results)
    assert s["regen_energy_wh"] > 0 and s["bcu_timeouts"] == 0 and s["e2e_errors"] == 0
    # regen is part of the braking at the wheels, never more (energy bookkeeping across plant and BCU)
    assert 0 < s["regen_energy_wh"] < s["braking_energy_wh"]
