#!/usr/bin/env python3
"""Run the fault matrix (configs/scenarios/faults/: a fault or two each, in the paper schedule's gentle or hard
stop, 10 kW car, algorithm I) in lockstep on the embedded bench and write it into README.md between its markers:
the fault, the safe reaction its scenario expects, when the bench or the BCU saw it, how long and how much
braking the car lost, and the verdict of its criteria.

--jobs N runs N at a time (default: the number of CPUs); records go to --runs (default: a temporary
directory, removed afterwards).
"""

from __future__ import annotations

import readme_table
import yaml

FAULTS = readme_table.ROOT / "configs" / "scenarios" / "faults"
BEGIN, END = "<!-- fault-matrix:begin (scripts/fault_matrix.py) -->", "<!-- fault-matrix:end -->"


def table(summaries: dict[str, dict]) -> str:
    rows = [
        "| scenario | fault | expected | seen after [ms] | braking lost [s] | largest deficit [%] | BCU fail-safe [s] "
        "| verdict |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for name in sorted(summaries):
        s = summaries[name]
        expected = yaml.safe_load((FAULTS / f"{name}.yaml").read_text(encoding="utf-8"))["description"]
        faults = s["faults"]
        reactions = [f["reaction_s"] for f in faults if f["reaction_s"] is not None]
        seen = f"{min(reactions) * 1e3:.0f}" if reactions else "-"
        lost = s["braking_deficit_s"]
        rows.append(
            f"| `{name}` | {' + '.join(f['name'] for f in faults)} | {expected} | {seen} | {lost:.2f} "
            f"| {s['braking_deficit_max_pct'] if lost else 0.0:.0f} | {s['bcu_failsafe_s']:.2f} | {s['verdict']} |"
        )
    return "\n".join(rows)


def main() -> None:
    readme_table.main(__doc__ or "", FAULTS, table, BEGIN, END)


if __name__ == "__main__":
    main()
