#!/usr/bin/env python3
"""Run every standard-cycle scenario (configs/scenarios/cycles/: 5 cycles x 2 cars x 2 algorithms) in
lockstep on the embedded bench and write the energy table into README.md between its markers.

The runs are independent: --jobs N runs N at a time (default: the number of CPUs). Records go to
--runs (default: a temporary directory, removed afterwards).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from readme_table import ROOT, run_all, write_between

CYCLES = ROOT / "configs" / "scenarios" / "cycles"
BEGIN, END = "<!-- cycle-table:begin (scripts/cycle_table.py) -->", "<!-- cycle-table:end -->"
ORDER = ("udds", "hwfet", "us06", "wltc3b", "nedc")


def table(summaries: dict[str, dict]) -> str:
    rows = [
        "| cycle | motor | algorithm | distance [km] | braking at the wheels [Wh] | regen into the battery [Wh] "
        "| recovered [%] | SOC change [%] | fuel [g] | fuel [l/100 km] | speed error RMS / max [km/h] | verdict |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for name in sorted(summaries, key=lambda n: (ORDER.index(n.split("_")[0]), n)):
        s = summaries[name]
        cycle, car, alg = name.split("_")
        share = 100.0 * s["regen_energy_wh"] / s["braking_energy_wh"] if s["braking_energy_wh"] > 0 else 0.0
        litres = s["fuel_g"] / 745.0 / (s["distance_km"] / 100.0)  # gasoline, 745 g/l
        rows.append(
            f"| {cycle.upper()} | {car[:2]} kW | {alg} | {s['distance_km']:.2f} | {s['braking_energy_wh']:.0f} "
            f"| {s['regen_energy_wh']:.0f} | {share:.1f} | {s['soc_end'] - s['soc_start']:+.2f} "
            f"| {s['fuel_g']:.0f} | {litres:.2f} | {s['speed_error_rms_kmh']:.2f} / "
            f"{s['speed_error_max_kmh']:.2f} | {s['verdict']} |"
        )
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs at a time (default: %(default)s)")
    ap.add_argument("--runs", type=Path, help="keep the run records here")
    ap.add_argument("--print-only", action="store_true", help="print the table, leave README.md alone")
    ap.add_argument(
        "--from-records",
        type=Path,
        metavar="DIR",
        help="make the table from the records of an earlier --runs DIR instead of running",
    )
    args = ap.parse_args()
    scenarios = sorted(CYCLES.glob("*.yaml"))
    text = table(run_all(scenarios, args.jobs, args.runs, args.from_records))
    print(text)
    if not args.print_only:
        write_between(BEGIN, END, text)


if __name__ == "__main__":
    main()
