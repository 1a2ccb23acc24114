"""What the README table scripts share: run scenarios on the embedded bench (lockstep), in parallel (a folder's
scenarios, or a campaign: `hil-bench campaign`), and put a table between two markers of README.md. Imported
by scripts/cycle_table.py and scripts/fault_matrix.py."""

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


def campaign_summaries(campaign: Path, out: Path, workers: int | None, scheduler: str | None) -> dict[str, dict]:
    """`hil-bench campaign` of `campaign` into `out` (a campaign directory: finished runs there are not run
    again), its progress on this terminal; each run's row of the results table by its scenario's name. A
    failed verdict is a row; a bad campaign file, or a run that raised, ends the script."""
    from hil.io.record.campaign import RESULTS_PARQUET

    options = [*(["--workers", str(workers)] if workers else []), *(["--scheduler", scheduler] if scheduler else [])]
    cmd = [sys.executable, "-m", "hil.cli", "campaign", str(campaign.resolve()), "--out", str(out.resolve()), *options]
    r = subprocess.run(cmd, cwd=ROOT)
    if r.returncode not in (0, 1) or not (out / RESULTS_PARQUET).exists():
        raise SystemExit(f"{campaign}: the campaign failed ({r.returncode}); its output is above")
    return campaign_rows(out)


def campaign_rows(out: Path) -> dict[str, dict]:
    """A campaign directory's results table, a row by scenario (a run that raised, or two runs of one
    scenario, end the script: the table has a row a scenario)."""
    from hil.io.record.campaign import RESULTS_PARQUET, read_table

    rows: dict[str, dict] = {}
    for row in read_table(out / RESULTS_PARQUET):
        if row["status"] == "error":
            raise SystemExit(f"{out}: run {row['run']} did not finish: {row['error']}")
        if row["scenario"] in rows:
            raise SystemExit(f"{out}: two runs of scenario {row['scenario']}: a table has a row a scenario")
        rows[row["scenario"]] = row
    return rows


def campaign_main(doc: str, campaign: Path, table: Callable[[dict[str, dict]], str], begin: str, end: str) -> None:
    """The command line of a table script made by a campaign: run it (or read an earlier one's results), print
    the table made of its rows, and put it into README.md between the markers."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--campaign", type=Path, default=campaign, help="the campaign file (default: %(default)s)")
    ap.add_argument(
        "--runs", type=Path, help="the campaign directory, kept; the same one again resumes (default: a temporary one)"
    )
    ap.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    ap.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask cluster")
    ap.add_argument("--print-only", action="store_true", help="print the table, leave README.md alone")
    ap.add_argument("--from-records", type=Path, metavar="DIR", help="the campaign directory of an earlier --runs DIR")
    args = ap.parse_args()
    if args.from_records is not None:
        rows = campaign_rows(args.from_records)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            rows = campaign_summaries(args.campaign, args.runs or Path(tmp) / "campaign", args.workers, args.scheduler)
    text = table(rows)
    print(text)
    if not args.print_only:
        write_between(begin, end, text)
