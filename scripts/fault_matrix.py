#!/usr/bin/env python3
"""Run the fault matrix (configs/scenarios/faults/: one fault each, during the paper schedule's gentle stop,
10 kW car, algorithm I) in lockstep on the embedded bench and write it into README.md between its markers:
the fault, the safe reaction its scenario expects, when the bench or the BCU saw it, how long and how much
braking the car lost, and the verdict of its criteria.

--jobs N runs N at a time (default: the number of CPUs); records go to --runs (default: a temporary
directory, removed afterwards).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from readme_table import ROOT, run_all, write_between

FAULTS = ROOT / "configs" / "scenarios" / "faults"
BEGIN, END = "<!-- fault-matrix:begin (scripts/fault_matrix.py) -->", "<!-- fault-matrix:end -->"


def table(summaries: dict[str, dict], descriptions: dict[str, str]) -> str:
    rows = [
        "| scenario | fault | expected | seen after [ms] | braking lost [s] | largest deficit [%] | BCU fail-safe [s] "
        "| verdict |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for name in sorted(summaries):
        s = summaries[name]
        (fault,) = s["faults"]
        seen = "-" if fault["reaction_s"] is None else f"{fault['reaction_s'] * 1e3:.0f}"
        lost = s["braking_deficit_s"]
        rows.append(
            f"| `{name}` | {fault['name']} | {descriptions[name]} | {seen} | {lost:.2f} "
            f"| {s['braking_deficit_max_pct'] if lost else 0.0:.0f} | {s['bcu_failsafe_s']:.2f} | {s['verdict']} |"
        )
    return "\n".join(rows)


def main() -> None:
    import yaml

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs at a time (default: %(default)s)")
    ap.add_argument("--runs", type=Path, help="keep the run records here")
    ap.add_argument("--print-only", action="store_true", help="print the table, leave README.md alone")
    ap.add_argument("--from-records", type=Path, metavar="DIR", help="the records of an earlier --runs DIR")
    args = ap.parse_args()
    scenarios = sorted(FAULTS.glob("*.yaml"))
    descriptions = {s.stem: yaml.safe_load(s.read_text(encoding="utf-8"))["description"] for s in scenarios}
    text = table(run_all(scenarios, args.jobs, args.runs, args.from_records), descriptions)
    print(text)
    if not args.print_only:
        write_between(BEGIN, END, text)


if __name__ == "__main__":
    main()
