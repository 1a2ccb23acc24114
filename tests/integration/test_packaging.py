"""A wheel of the project carries what a run needs: installed from it, away from the source tree, a
scenario runs with the configs, vehicle sets, schedules and DBC the wheel brought."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_a_wheel_install_runs_a_scenario_away_from_the_source_tree(tmp_path):
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path / "dist"), str(ROOT)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert build.returncode == 0, build.stderr[-2000:]
    (wheel,) = (tmp_path / "dist").glob("hil_bench-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tracked = subprocess.run(
        ["git", "ls-files", "configs", "dbc"], capture_output=True, text=True, cwd=ROOT, check=True
    ).stdout.split()
    assert tracked and {f"hil/data/{name}" for name in tracked} <= set(names)  # every config, trace and the DBC
    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(wheel)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    env = {**os.environ, "PYTHONPATH": str(site)}  # ahead of this checkout's editable install
    where = subprocess.run(
        [sys.executable, "-c", "import hil.data; print(hil.data.project_dir('configs'))"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        check=True,
    ).stdout.strip()
    assert Path(where) == site / "hil" / "data" / "configs"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "hil.cli",
            "run",
            "paper",
            "--config",
            str(site / "hil/data/configs/bench/embedded.yaml"),
            "--out",
            str(tmp_path / "run"),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=600,
    )
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["verdict"] == "pass" and summary["regen_energy_wh"] > 0.0
