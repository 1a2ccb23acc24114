"""What the README table scripts share: run scenarios on the embedded bench (lockstep), in parallel, and put
a table between two markers of README.md. Imported by scripts/cycle_table.py and scripts/fault_matrix.py."""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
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


def main(doc: str, folder: Path, table: Callable[[dict[str, dict]], str], begin: str, end: str) -> None:
    """The command line of a table script: run every scenario of `folder` (or read earlier records), print
    the table made of their summaries, and put it into README.md between the markers."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs at a time (default: %(default)s)")
    ap.add_argument("--runs", type=Path, help="keep the run records here")
    ap.add_argument("--print-only", action="store_true", help="print the table, leave README.md alone")
    ap.add_argument("--from-records", type=Path, metavar="DIR", help="the records of an earlier --runs DIR")
    args = ap.parse_args()
    text = table(run_all(sorted(folder.glob("*.yaml")), args.jobs, args.runs, args.from_records))
    print(text)
    if not args.print_only:
        write_between(begin, end, text)
