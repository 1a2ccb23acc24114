"""What the README table scripts share: run scenarios on the embedded bench (lockstep), in parallel, and put
a table between two markers of README.md. Imported by scripts/cycle_table.py and scripts/fault_matrix.py."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def run(scenario: Path, runs: Path) -> dict:
    """One `hil-bench run` of `scenario` into runs/<its stem>; its summary.json (a failed verdict is a row,
    bad input or no record ends the script)."""
    out = runs / scenario.stem
    cmd = [sys.executable, "-m", "hil.cli", "run", str(scenario), "--config", str(ROOT / "configs/bench/embedded.yaml")]
    r = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True, cwd=ROOT)
    if r.returncode == 2 or not (out / "summary.json").exists():
        raise SystemExit(f"{scenario.name}: run failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return json.loads((out / "summary.json").read_text())


def run_all(scenarios: Sequence[Path], jobs: int, keep: Path | None, from_records: Path | None) -> dict[str, dict]:
    """Every scenario's summary by stem: run `jobs` at a time (records in `keep`, else a temporary
    directory), or read from the records of an earlier run."""
    if from_records is not None:
        return {s.stem: json.loads((from_records / s.stem / "summary.json").read_text()) for s in scenarios}
    with tempfile.TemporaryDirectory() as tmp:
        runs = keep or Path(tmp)
        runs.mkdir(parents=True, exist_ok=True)
        with ThreadPoolExecutor(jobs) as pool:
            return dict(zip((s.stem for s in scenarios), pool.map(lambda s: run(s, runs), scenarios)))


def write_between(begin: str, end: str, text: str) -> None:
    """Replace what README.md holds between the two markers with `text`."""
    readme = README.read_text(encoding="utf-8")
    if begin not in readme or end not in readme:
        raise SystemExit(f"{README}: no {begin} ... {end} markers to put the table between")
    block = f"{begin}\n{text}\n{end}"
    README.write_text(
        re.sub(re.escape(begin) + ".*?" + re.escape(end), lambda _: block, readme, flags=re.S), encoding="utf-8"
    )
    print(f"{README}: table updated")
