#!/usr/bin/env python3
"""Benchmark: lateness of the realtime loop with plant + CAN (embedded BCU on a virtual bus) next to an
idle reference loop that only sleeps to the same 1 ms deadlines (the platform's floor), and RSS.

Not a test: the figures are printed, never asserted (shared, noisy machines).
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import tempfile
import time
from pathlib import Path

from hil.io.files.config import load_bench, load_scenario
from hil.runtime import session

ROOT = Path(__file__).resolve().parents[1]


def rss_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def quantiles(us: list[float]) -> str:
    s = sorted(us)

    def q(p: float) -> float:
        return s[min(len(s) - 1, int(p * (len(s) - 1) + 0.5))]

    return f"median {q(0.5):7.1f}  p99 {q(0.99):7.1f}  p99.9 {q(0.999):8.1f}  max {s[-1]:8.1f} us"


def idle_reference(seconds: float, dt: float, spin: float) -> list[float]:
    """The same sleep-then-spin wait as the bench loop, with no work."""
    late = []
    clock = time.monotonic
    deadline = clock()
    for _ in range(int(seconds / dt)):
        now = clock()
        if deadline - now > spin:
            time.sleep(deadline - now - spin)
        while clock() < deadline:
            pass
        late.append((clock() - deadline) * 1e6)
        deadline += dt
    return late


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=60.0, help="length of each loop (default: %(default)s)")
    args = ap.parse_args()
    bench = dataclasses.replace(load_bench(ROOT / "configs/bench/embedded.yaml"), clock="realtime")
    scenario = dataclasses.replace(
        load_scenario(ROOT / "configs/scenarios/udds.yaml"), duration_s=args.seconds, max_speed_error_kmh=100.0
    )
    rss0 = rss_mib()
    gc.collect()
    gc.freeze()
    ref = idle_reference(args.seconds, 1.0 / bench.plant_rate_hz, bench.realtime.spin_s)
    with tempfile.TemporaryDirectory() as tmp:
        s = session.run(bench, scenario, Path(tmp) / "rt")
        timing = json.loads((Path(tmp) / "rt" / "timing.json").read_text())
    rss1 = rss_mib()
    print(f"idle reference loop ({args.seconds:g} s, 1 kHz): {quantiles(ref)}")
    print(
        f"bench loop, plant + CAN  ({args.seconds:g} s, 1 kHz): median {timing['lateness_median_us']:7.1f}  "
        f"p99 {timing['lateness_p99_us']:7.1f}  p99.9 {timing['lateness_p999_us']:8.1f}  "
        f"max {timing['lateness_max_us']:8.1f} us"
    )
    print(
        f"bench: overruns {timing['overruns']}, catch-up steps {timing['catchup_steps']}, skipped steps "
        f"{timing['skipped_steps']}, BCU timeouts {s['bcu_timeouts']}, dropped records {s['dropped_records']}"
    )
    print(f"RSS: {rss0:.1f} MiB at start, {rss1:.1f} MiB at end")


if __name__ == "__main__":
    main()
