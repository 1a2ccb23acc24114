#!/usr/bin/env python3
"""Benchmark: the daemon's memory stays bounded. Runs `hil-bench daemon` (the embedded bench: bench and BCU in
one process, so one RSS holds both) with a scenario and `--then idle` for N minutes, samples the process's
RSS from /proc/PID/status, fits a line after a warm-up, stops it with SIGTERM and checks it exits 0.

Exit 1 when the RSS grew by more than the goal (5 MB) between the warm-up and the end, or the daemon did
not run or stop cleanly. The 3-minute version is tests/integration/test_daemon_memory.py.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EMBEDDED = ROOT / "configs" / "bench" / "embedded.yaml"
GOAL_MB = 5.0  # issue 13 item 6: a daemon's RSS grows by less than this over a 30-minute run
MB = 1e6
EDGE = 5  # samples at each end whose median stands for that end: one sample's noise moves no figure
STOP_WAIT_S = 300.0  # after SIGTERM: the record's criteria read all of signals.csv (30 min: ~150 MB) first


@dataclasses.dataclass(frozen=True)
class Sample:
    t_s: float  # since the daemon was started
    rss_mb: float


@dataclasses.dataclass(frozen=True)
class Growth:
    """What the samples after the warm-up say (the functional core: no process, no clock)."""

    first_mb: float  # the first sample, start-up included
    start_mb: float  # at the warm-up's end (median of its first EDGE samples)
    end_mb: float  # at the run's end (median of the last EDGE samples)
    growth_mb: float  # end - start
    slope_mb_h: float  # least-squares line through every sample after the warm-up
    samples: int  # after the warm-up
    span_s: float  # from the warm-up's end to the last sample


@dataclasses.dataclass(frozen=True)
class DaemonRun:
    samples: list[Sample]
    exit_code: int | None  # None: it did not exit within STOP_WAIT_S of SIGTERM (then killed)
    alive_to_the_end: bool  # False: it exited by itself before the stop
    out_dir: Path  # the daemon's record
    log: str  # its stdout and stderr


def rss_bytes(pid: int) -> int:
    """VmRSS of a live process (kB in /proc are KiB)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise ValueError(f"/proc/{pid}/status: no VmRSS (a zombie?)")


def growth(samples: Sequence[Sample], warmup_s: float) -> Growth:
    """Growth between the warm-up's end and the last sample; raises ValueError with too few samples."""
    after = [s for s in samples if s.t_s >= warmup_s]
    if len(after) < 2 * EDGE:
        raise ValueError(f"{len(after)} samples after a {warmup_s:g} s warm-up: need {2 * EDGE}")
    t = np.array([s.t_s for s in after])
    rss = np.array([s.rss_mb for s in after])
    slope_mb_s = float(np.polyfit(t, rss, 1)[0])
    start = statistics.median(rss[:EDGE])
    end = statistics.median(rss[-EDGE:])
    return Growth(samples[0].rss_mb, start, end, end - start, slope_mb_s * 3600.0, len(after), float(t[-1] - t[0]))


def daemon_cmd(out_dir: Path, scenario: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "hil.cli",
        "daemon",
        "--config",
        str(EMBEDDED),
        "--scenario",
        scenario,
        "--then",
        "idle",
        "--out",
        str(out_dir),
    ]


def run_daemon(
    seconds: float,
    every_s: float,
    work_dir: Path,
    scenario: str = "udds",
    on_sample: Callable[[Sample], None] | None = None,
) -> DaemonRun:
    """Start the daemon, sample its RSS every every_s for `seconds`, SIGTERM it and reap it."""
    out_dir = work_dir / "record"
    log_path = work_dir / "daemon.log"
    samples: list[Sample] = []
    with open(log_path, "w", encoding="utf-8") as log:  # a file, not a pipe: nobody reading never blocks it
        proc = subprocess.Popen(daemon_cmd(out_dir, scenario), stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
        t0 = time.monotonic()
        alive = True
        try:
            for k in range(1, int(seconds / every_s) + 1):
                time.sleep(max(0.0, t0 + k * every_s - time.monotonic()))  # on a grid: no drift
                if proc.poll() is not None:
                    alive = False
                    break
                s = Sample(time.monotonic() - t0, rss_bytes(proc.pid) / MB)
                samples.append(s)
                if on_sample is not None:
                    on_sample(s)
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
            try:
                code: int | None = proc.wait(STOP_WAIT_S)
            except subprocess.TimeoutExpired:
                code = None
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
    return DaemonRun(samples, code, alive, out_dir, log_path.read_text(encoding="utf-8", errors="replace"))


def timing_line(out_dir: Path) -> str:
    """The loop's own figures from the record's timing.json, when it was written."""
    path = out_dir / "timing.json"
    if not path.is_file():
        return f"no {path.name} in {out_dir}"
    t = json.loads(path.read_text())
    idle = t.get("idle", {})
    line = (
        f"scenario: {t['steps']} steps, lateness median {t['lateness_median_us']} p99 {t['lateness_p99_us']} "
        f"p99.9 {t['lateness_p999_us']} max {t['lateness_max_us']} us"
    )
    if idle:
        line += f"; idle {idle['steps']} steps, lateness p99 {idle['lateness_p99_us']} max {idle['lateness_max_us']} us"
    return line


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--minutes", type=float, default=30.0, help="how long the daemon runs (default: %(default)s)")
    ap.add_argument("--every", type=float, default=5.0, help="seconds between RSS samples (default: %(default)s)")
    ap.add_argument("--warmup", type=float, default=60.0, help="seconds not fitted (default: %(default)s)")
    ap.add_argument("--scenario", default="udds", help="the daemon's scenario, then idle (default: %(default)s)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="hil-daemon-memory-") as tmp:
        r = run_daemon(
            args.minutes * 60.0,
            args.every,
            Path(tmp),
            args.scenario,
            lambda s: print(f"  t {s.t_s:7.1f} s  RSS {s.rss_mb:7.2f} MB", flush=True),
        )
        print(timing_line(r.out_dir))
        problems = []
        if not r.alive_to_the_end:
            problems.append("the daemon exited before the stop")
        if r.exit_code != 0:
            problems.append(f"the daemon exited {r.exit_code} after SIGTERM (expected 0)")
        try:
            g = growth(r.samples, args.warmup)
        except ValueError as e:
            print(f"FAIL: {e}\n{r.log[-3000:]}")
            return 1
    print(
        f"daemon {args.scenario} --then idle, {args.minutes:g} min, {g.samples} samples after a {args.warmup:g} s "
        f"warm-up: RSS first {g.first_mb:.2f} MB, start {g.start_mb:.2f} MB, end {g.end_mb:.2f} MB, growth "
        f"{g.growth_mb:+.2f} MB over {g.span_s:.0f} s, slope {g.slope_mb_h:+.2f} MB/h; exit {r.exit_code} after SIGTERM"
    )
    if g.growth_mb > GOAL_MB:
        problems.append(f"RSS grew {g.growth_mb:.2f} MB, above the goal of {GOAL_MB:g} MB")
    for p in problems:
        print(f"FAIL: {p}")
    if problems:
        print(r.log[-3000:])
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
