#!/usr/bin/env python3
"""Record the driver's pedals of the 30 kW car on the paper's schedule under algorithm I, as the trace
that configs/scenarios/paper_30kw_{I,II}.yaml replay.

Fig. 13 compares two BCU algorithms under one driver. A closed-loop driver model answers algorithm
II's over-braking by releasing the pedal, which hides the effect the figure shows; the same recorded
pedal under both algorithms keeps it, as a human repeating the schedule roughly does.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
from pathlib import Path

from hil.io.record.writer import read_signals

ROOT = Path(__file__).resolve().parents[1]

OUT = ROOT / "configs" / "scenarios" / "traces" / "paper_30kw_pedals.csv"
COLUMNS = (
    ("t_s", "time_s"),
    ("brake_pedal_force_n", "pedal_force_n"),
    ("accelerator", "accelerator"),
    ("target_speed_kmh", "target_speed_kmh"),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=OUT, help="trace CSV to write (default: %(default)s)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        scenario = Path(tmp) / "paper_30kw_driver.yaml"
        scenario.write_text(
            "name: paper_30kw_driver\ndescription: the driver model on the 30 kW car\n"
            "schedule: paper\nvehicle: yeo2002_30kw\nalgorithm: I\nsoc_initial_pct: 60.0\n"
            "duration_s: null\ngrade_pct: 0.0\nmax_speed_error_kmh: 3.0\n"
        )
        subprocess.run(
            [
                sys.executable,
                "-m",
                "hil.cli",
                "run",
                str(scenario),
                "--config",
                str(ROOT / "configs/bench/embedded.yaml"),
                "--out",
                str(run),
            ],
            check=True,
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
        )
        signals = read_signals(run / "signals.csv")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(name for _, name in COLUMNS)
        for row in zip(*(signals[col] for col, _ in COLUMNS)):
            w.writerow(f"{x:.6g}" for x in row)
    print(f"{args.out}: {len(signals['t_s'])} samples, {signals['t_s'][-1]:.2f} s")


if __name__ == "__main__":
    main()
