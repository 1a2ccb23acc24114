"""The daemon's memory is bounded (issue 13 item 6): `hil-bench daemon` on the embedded bench (bench and BCU in
one process) drives UDDS in real time for 3 minutes while its RSS is sampled from /proc; the growth after
the warm-up stays below a bound, and SIGTERM stops it with exit 0. The 30-minute version, with the goal of
5 MB, is scripts/bench_daemon_memory.py, whose functions this test runs."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "bench_daemon_memory.py"

RUN_S = 180.0
EVERY_S = 2.0
WARMUP_S = 30.0  # imports, the record's files, the BCU's start-up and the scenario's first seconds: RSS
# settles within ~10 s (108 MB here), the rest is margin for a loaded machine
# The bound over the 150 s measured: the per-step lateness list this replaced grew 8 KB/s, 1.2 MB over
# those 150 s at the least (2.45 MB measured, its reallocations copying it); the goal of 5 MB per 30 min
# is 0.42 MB pro rata, but RSS moves in steps of what malloc takes from the system at once (its 128 KiB
# top pad, a thread's arena touched as it grows), so the bound is 1 MB: above those steps, below the list.
BOUND_MB = 1.0


def _script():
    """scripts/ is no package: the benchmark's module by its path (registered first: dataclasses look it up)."""
    spec = importlib.util.spec_from_file_location("bench_daemon_memory", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_the_daemons_rss_stays_flat_over_three_minutes_of_udds(tmp_path):
    mem = _script()
    r = mem.run_daemon(RUN_S, EVERY_S, tmp_path, "udds")
    assert r.alive_to_the_end, f"the daemon exited before the stop:\n{r.log[-3000:]}"
    assert r.exit_code == 0, f"exit {r.exit_code} after SIGTERM (expected 0):\n{r.log[-3000:]}"
    g = mem.growth(r.samples, WARMUP_S)
    print(
        f"daemon udds, {RUN_S:g} s: RSS start {g.start_mb:.2f} MB, end {g.end_mb:.2f} MB, growth "
        f"{g.growth_mb:+.2f} MB over {g.span_s:.0f} s, slope {g.slope_mb_h:+.2f} MB/h; {mem.timing_line(r.out_dir)}"
    )
    assert g.samples >= (RUN_S - WARMUP_S) / EVERY_S - 2  # sampled throughout, not a few points
    assert g.growth_mb < BOUND_MB, f"RSS grew {g.growth_mb:.2f} MB in {g.span_s:.0f} s: {r.samples}"
    assert (r.out_dir / "summary.json").is_file()  # the record is complete after the stop
