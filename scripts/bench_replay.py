#!/usr/bin/env python3
"""Benchmark: a realtime replay keeps the trace's timing. Writes a 60 s pedal-force trace (brake pulses
at 10 Hz), replays it on the embedded bench in realtime at --speed 1 and 2 and in lockstep, and prints
the loop's wall time against the trace's duration.

Not a test: the figures are printed, never asserted (shared, noisy machines).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def write_trace(path: Path, seconds: float) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write("time_s,pedal_force_n\n")
        for k in range(int(seconds * 100) + 1):  # 100 Hz, a brake application every 5 s
            t = k / 100
            f.write(f"{t:.2f},{max(0.0, 150.0 * math.sin(2 * math.pi * t / 5.0)):.3f}\n")


def replay(trace: Path, out: Path, clock: str, speed: float) -> dict:
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "hil.cli",
            "replay",
            str(trace),
            "--config",
            str(ROOT / "configs/bench/embedded.yaml"),
            "--clock",
            clock,
            "--speed",
            str(speed),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    if r.returncode == 2:
        raise SystemExit(f"replay failed:\n{r.stdout}\n{r.stderr}")
    return json.loads((out / "timing.json").read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=60.0, help="trace length (default: %(default)s)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        trace = Path(tmp) / "pedal.csv"
        write_trace(trace, args.seconds)
        duration = args.seconds + 0.01  # the last sample holds for one sample period
        for clock, speed in (("realtime", 1.0), ("realtime", 2.0), ("lockstep", 1.0)):
            t = replay(trace, Path(tmp) / f"{clock}{speed:g}", clock, speed)
            expected = duration / speed if clock == "realtime" else float("nan")
            error = f", {100 * (t['wall_s'] / expected - 1):+.3f} % off" if clock == "realtime" else ""
            print(
                f"replay {duration:.2f} s trace, {clock}"
                + (f" --speed {speed:g}" if clock == "realtime" else "")
                + f": loop wall time {t['wall_s']:.3f} s{error}; lateness p99 {t['lateness_p99_us']} us, "
                f"overruns {t['overruns']}, skipped steps {t['skipped_steps']}"
            )


if __name__ == "__main__":
    main()
