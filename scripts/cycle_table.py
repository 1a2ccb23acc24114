#!/usr/bin/env python3
"""Run every standard-cycle scenario (configs/scenarios/cycles/: 5 cycles x 2 cars x 2 algorithms) in
lockstep on the embedded bench and write the energy table into README.md between its markers.

The runs are independent: --jobs N runs N at a time (default: the number of CPUs). Records go to
--runs (default: a temporary directory, removed afterwards).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CYCLES = ROOT / "configs" / "scenarios" / "cycles"
README = ROOT / "README.md"
BEGIN, END = "<!-- cycle-table:begin (scripts/cycle_table.py) -->", "<!-- cycle-table:end -->"
ORDER = ("udds", "hwfet", "us06", "wltc3b", "nedc")


def run(scenario: Path, runs: Path) -> dict:
    out = runs / scenario.stem
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "hil.cli",
            "run",
            str(scenario),
            "--config",
            str(ROOT / "configs/bench/embedded.yaml"),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    if r.returncode == 2 or not (out / "summary.json").exists():
        raise SystemExit(f"{scenario.name}: run failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return json.loads((out / "summary.json").read_text())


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
    if args.from_records:
        summaries = {s.stem: json.loads((args.from_records / s.stem / "summary.json").read_text()) for s in scenarios}
    else:
        with tempfile.TemporaryDirectory() as tmp:
            runs = args.runs or Path(tmp)
            runs.mkdir(parents=True, exist_ok=True)
            with ThreadPoolExecutor(args.jobs) as pool:
                summaries = dict(zip((s.stem for s in scenarios), pool.map(lambda s: run(s, runs), scenarios)))
    text = table(summaries)
    print(text)
    if not args.print_only:
        readme = README.read_text(encoding="utf-8")
        if BEGIN not in readme or END not in readme:
            raise SystemExit(f"{README}: no {BEGIN} ... {END} markers to put the table between")
        block = f"{BEGIN}\n{text}\n{END}"
        README.write_text(
            re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: block, readme, flags=re.S), encoding="utf-8"
        )
        print(f"{README}: table updated")


if __name__ == "__main__":
    main()
