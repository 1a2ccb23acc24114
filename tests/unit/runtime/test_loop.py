"""The bench's clocks and loops (hil/runtime/loop.py) in-process: the Ticker's absolute deadlines, the
lockstep start and run with our real BCU embedded (and without any), a short realtime run with our BCU on
its thread, and Timing's report. Real time is only ever checked with wide margins: machines are shared."""

from __future__ import annotations

import math
import os
import threading
import time

import numpy as np
import pytest

from hil.io.files.schedule import load_schedule
from hil.io.record.schema import COLUMNS
from hil.runtime import links, loop
from hil.runtime.bench import BenchCore

PERIOD_S = 2.0**-10  # ~1 ms, a binary fraction: start + k * period is exact in floating point


@pytest.fixture
def rig(car10, bench_cfg, codec):
    """make(clock, schedule, bcu=True): a BenchCore on a fresh virtual channel, with our BCU embedded as
    bench_cfg says for that clock (lockstep: its cycle is link.peer; realtime: its own thread), or none.
    Every bus and BCU is stopped after the test."""
    opened = []

    def make(clock="lockstep", schedule=None, bcu=True):
        settings = links.embedded_settings()
        port = links.bench_port(settings, codec, bench_cfg.bcu.timeout_cycles)
        link = None
        try:
            if bcu:
                link = links.open_link(
                    links.LinkRequest(settings, car10, "yeo2002_10kw", "I", "closed", clock, bench_cfg, codec)
                )
        finally:
            opened.append((port, link))
        return BenchCore(car10, bench_cfg, port, schedule, 60.0), link

    yield make
    for port, link in opened:
        if link is not None:
            link.stop()
        port.close()


# -- Ticker ---------------------------------------------------------------------------------------------


def test_ticker_deadlines_are_absolute_and_never_early():
    t = loop.Ticker(PERIOD_S, max_catchup=10**6)  # no period given up, however late a wake-up
    n = 50
    for _ in range(n):
        wake, behind = t.wait()
        assert behind >= 0.0 and wake >= t.deadline  # the spin ends at the deadline, not before
        t.advance()
    assert abs(t.deadline - (t.start + n * PERIOD_S)) < 1e-9  # next += period: no drift, whatever the lateness
    assert t.skipped == 0


def test_ticker_gives_up_the_periods_of_a_stall_beyond_max_catchup():
    period, catchup = 0.001, 2
    t = loop.Ticker(period, max_catchup=catchup)
    t.wait()
    time.sleep(0.06)  # the period's work stalls 60 periods
    assert t.advance()  # it overran the next deadline
    wake, behind = t.wait()
    assert behind >= 0.058  # at least the stall, less the one period advanced (and float slack)
    assert t.catchups == 1
    assert t.skipped >= 40  # ~57 given up (generous: int() of a float ratio)
    # what is left to run back-to-back is max_catchup periods and a fraction, not the whole stall
    left = wake - t.deadline
    assert catchup * period - 1e-9 <= left < (catchup + 1) * period + 1e-9
    t.advance()
    assert t.deadline < time.monotonic()  # still behind: the next wait() has nothing to sleep
    t0 = time.monotonic()
    t.wait()
    assert time.monotonic() - t0 < 1.0  # returns at once (1 s: any machine, however loaded)


def test_ticker_wait_ends_at_once_when_stopped():
    stop = threading.Event()
    stop.set()
    t = loop.Ticker(10.0, spin_s=0.001, stop=stop)
    t.advance()  # the next deadline is 10 s away
    t0 = time.monotonic()
    _, behind = t.wait()
    assert time.monotonic() - t0 < 2.0
    assert behind < -5.0  # woken by the stop, far ahead of its deadline


def test_ticker_wait_ends_when_stopped_from_another_thread():
    stop = threading.Event()
    t = loop.Ticker(10.0, stop=stop)
    t.advance()
    timer = threading.Timer(0.05, stop.set)
    t0 = time.monotonic()  # before the timer starts: the stop cannot come sooner than 50 ms after this
    timer.start()
    try:
        _, behind = t.wait()
        elapsed = time.monotonic() - t0
    finally:
        timer.cancel()
    assert 0.04 <= elapsed < 5.0  # not before the stop, and long before the 10 s deadline
    assert behind < -5.0


# -- lockstep -------------------------------------------------------------------------------------------


def _lockstep_run(rig, schedule_name, steps, rolling_kmh=None):
    core, link = rig("lockstep", load_schedule(schedule_name))
    if rolling_kmh is not None:
        core.state = core.plant.initial_state(60.0, speed_mps=rolling_kmh / 3.6, ratio=1.0)
    loop.handshake(core, 10.0, peer=link.peer)
    assert core.bcu_healthy and core.cycles == 0  # handshake restarted the cycle count
    rows = []
    timing = loop.run_lockstep(core, steps, 2.0, record=rows.append, record_every=10, peer=link.peer)
    return core, timing, rows


def test_lockstep_with_the_embedded_bcu_counts_steps_cycles_and_rows(rig):
    steps = 2000  # 2 s of UDDS at 1 kHz
    core, timing, rows = _lockstep_run(rig, "udds", steps)
    assert timing.clock == "lockstep"
    assert timing.steps == steps == core.k
    assert timing.cycles == steps // core.steps_per_cycle == 200 == core.cycles
    assert len(rows) == steps // 10
    assert all(len(r) == len(COLUMNS) for r in rows)
    t = COLUMNS.index("t_s")
    assert [r[t] for r in rows] == pytest.approx([(k + 1) * 0.01 for k in range(200)], abs=1e-9)
    assert all(r[COLUMNS.index("bcu_healthy")] == 1.0 for r in rows)  # the BCU answered every cycle
    assert core.port.e2e_errors == 0
    assert timing.wall_s > 0.0 and len(timing.lateness_us) == 0  # lockstep has no deadlines


def test_lockstep_runs_are_deterministic(rig):
    """Two runs of the same 2 s, braking from 40 km/h against the 'paper' schedule's standstill (the BCU
    commands regen): the same rows, bit for bit, whatever the wall clock did."""
    _, _, a = _lockstep_run(rig, "paper", 2000, rolling_kmh=40.0)
    _, _, b = _lockstep_run(rig, "paper", 2000, rolling_kmh=40.0)
    regen = COLUMNS.index("regen_request_nm")
    assert max(r[regen] for r in a) > 5.0  # the BCU's commands are in the rows being compared
    assert [tuple(r) for r in a] == [tuple(r) for r in b]


def test_a_row_taken_while_the_bcu_answers_is_the_row_after_the_steps(rig):
    """The loop takes a row due at a CAN cycle's start inside that cycle, between its frames and the BCU's
    answer: the rows are those of the plain order (cycle, steps, row), bit for bit, also for a run that
    stops. Braking from 40 km/h, so the answer changes the valve, the regen and the health columns."""
    _, _, got = _lockstep_run(rig, "paper", 1000, rolling_kmh=40.0)
    core, link = rig("lockstep", load_schedule("paper"))
    core.state = core.plant.initial_state(60.0, speed_mps=40.0 / 3.6, ratio=1.0)
    loop.handshake(core, 10.0, peer=link.peer)
    want = []
    for _ in range(100):  # the plain order, one cycle and its ten steps at a time
        assert core.cycle(core.t, 2.0, link.peer)
        core.advance(10)
        want.append(core.record_row())
    regen = COLUMNS.index("regen_request_nm")
    assert max(r[regen] for r in want) > 5.0 and want[0] != want[1]
    assert got == want

    core, link = rig("lockstep", load_schedule("paper"))
    core.state = core.plant.initial_state(60.0, speed_mps=40.0 / 3.6, ratio=1.0)
    loop.handshake(core, 10.0, peer=link.peer)
    stop, rows = threading.Event(), []

    def record(row):
        rows.append(row)
        if len(rows) == 37:
            stop.set()  # seen at the next cycle's start: the row due there is still taken

    timing = loop.run_lockstep(core, 1000, 2.0, record=record, record_every=10, stop=stop, peer=link.peer)
    assert timing.steps == 380 and rows == want[:38]


def test_lockstep_without_a_bcu_raises_bcu_no_reply(rig):
    core, _ = rig(bcu=False)
    with pytest.raises(loop.BcuNoReply, match="cycle 0"):
        loop.run_lockstep(core, 100, 0.05)
    assert core.k == 0  # no plant step ran without the BCU's answer


def test_lockstep_raises_when_the_bcu_stops_answering(rig):
    core, link = rig("lockstep", load_schedule("udds"))
    loop.handshake(core, 10.0, peer=link.peer)
    loop.run_lockstep(core, 100, 2.0, peer=link.peer)
    link.stop()  # the BCU's bus closes: it answers no more
    with pytest.raises(loop.BcuNoReply, match=r"cycle 10 \(t = 0\.10 s\)"):
        loop.run_lockstep(core, 100, 0.05)  # nobody answers the next cycle
    assert core.k == 100


def test_handshake_without_a_bcu_times_out(rig):
    core, _ = rig(bcu=False)
    t0 = time.monotonic()
    with pytest.raises(loop.BcuNoReply, match="0.3 s"):
        loop.handshake(core, 0.3, reply_s=0.05)
    assert time.monotonic() - t0 >= 0.3  # it tried for the whole timeout
    assert core.cycles >= 1 and core.port.frames_tx >= 4  # it sent the bench's frames (a cycle is 4)


def test_handshake_returns_at_once_when_stopped(rig):
    core, _ = rig(bcu=False)
    stop = threading.Event()
    stop.set()
    loop.handshake(core, 0.3, stop=stop)  # no BcuNoReply
    assert core.port.frames_tx == 0 and core.cycles == 0
    assert loop.run_lockstep(core, 100, 0.05, stop=stop).steps == 0  # and the run sees the stop too


# -- realtime -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("speed", [0.0, 0.005, 100.5, -1.0, math.nan, math.inf])
def test_realtime_speed_out_of_range_raises(rig, bench_cfg, speed):
    core, _ = rig(bcu=False)
    with pytest.raises(ValueError, match="speed"):
        loop.run_realtime(core, 10, bench_cfg.realtime, speed=speed)
    assert core.k == 0


def test_short_realtime_run_with_the_bcu_on_its_thread(rig, bench_cfg):
    core, link = rig("realtime")
    assert link.kind == "embedded-thread"
    loop.wait_for_bcu(core, 30.0)
    assert core.bcu_healthy and core.cycles == 0
    rows = []
    timing = loop.run_realtime(core, 100, bench_cfg.realtime, record=rows.append, record_every=10, speed=10.0)
    assert timing.clock == "realtime"
    # stalls skip deadlines, never steps: the counts are exact however loaded the machine
    assert timing.steps == 100 == core.k and timing.cycles == 10 == core.cycles
    assert len(rows) == 10 and len(timing.lateness_us) == 100
    # the 100th step waits for start + 99 periods of 0.1 ms (1 ms at speed 10): never sooner
    assert timing.wall_s >= 99 * core.dt / 10.0 - 1e-9


def test_stop_from_on_second_ends_an_endless_realtime_run(rig, bench_cfg):
    core, _ = rig(bcu=False)
    stop = threading.Event()
    seconds = []

    def on_second(c):
        seconds.append(c.t)
        stop.set()

    timing = loop.run_realtime(core, None, bench_cfg.realtime, stop=stop, on_second=on_second, speed=10.0)
    assert seconds == pytest.approx([1.0])  # called once per simulated second, at its end
    assert timing.steps == 1000 and timing.cycles == 100  # the stop ends the run before the next step


def test_stop_from_a_timer_ends_an_endless_realtime_run(rig, bench_cfg):
    core, _ = rig(bcu=False)
    stop = threading.Event()
    result = {}
    worker = threading.Thread(
        target=lambda: result.update(timing=loop.run_realtime(core, None, bench_cfg.realtime, stop=stop, speed=10.0)),
        daemon=True,
    )
    timer = threading.Timer(0.1, stop.set)
    worker.start()
    timer.start()
    try:
        worker.join(20.0)  # generous: the stop is checked every plant step
        assert not worker.is_alive(), "the run did not end when stop was set"
    finally:
        stop.set()
        timer.cancel()
        worker.join(5.0)
    timing = result["timing"]
    assert timing.steps == core.k > 0
    assert timing.cycles == math.ceil(timing.steps / core.steps_per_cycle)


# -- Timing.report --------------------------------------------------------------------------------------


def test_report_quantiles_of_a_known_lateness():
    values = [float(k) for k in range(1001)]  # 0..1000 us
    shuffled = values[500:] + values[:500][::-1]  # the order is not kept: a histogram
    timing = loop.Timing(
        "realtime",
        steps=1001,
        cycles=101,
        wall_s=2.0,
        lateness_us=loop.Lateness.of(shuffled),
        overruns=3,
        catchup_steps=2,
        skipped_steps=7,
    )
    r = timing.report(4.0)
    # nearest rank on 1001 values: the 501st, 991st and 1000th smallest, as the upper edge of their
    # histogram bucket (0.4 us wide at 500 us, 0.8 us at 990 us: within 0.1 %); the max is exact
    assert (r["lateness_median_us"], r["lateness_p99_us"], r["lateness_p999_us"], r["lateness_max_us"]) == (
        500.3,
        990.3,
        999.1,
        1000.0,
    )
    assert (r["lateness_min_us"], r["lateness_mean_us"]) == (0.0, 500.0)  # exact counters
    assert r["real_time_factor"] == 2.0  # 4 s simulated in 2 s
    assert (r["steps"], r["can_cycles"], r["overruns"], r["catchup_steps"], r["skipped_steps"]) == (1001, 101, 3, 2, 7)


def test_report_rounds_to_a_tenth_and_handles_no_samples():
    r = loop.Timing("realtime", wall_s=1.0, lateness_us=loop.Lateness.of([12.34, 3.06, 7.26])).report(1.0)
    assert (r["lateness_median_us"], r["lateness_max_us"]) == (7.3, 12.3)  # sorted 3.06, 7.26, 12.34
    assert r["lateness_p99_us"] == 12.3  # the round(0.99 * 3) = 3rd smallest
    empty = loop.Timing("lockstep").report(2.0)
    assert empty["lateness_median_us"] == empty["lateness_max_us"] == 0.0
    assert empty["real_time_factor"] == 0.0  # no wall time measured: no factor, no division by zero


def test_lateness_quantiles_follow_the_exact_ones_within_the_histograms_precision():
    """200 000 lateness values of a heavy-tailed spread (log-normal around 20 us, tail into tens of ms):
    each quantile within 0.1 % (+0.05 us of rounding to tenths) of the exact nearest rank, the counters
    exact, and the memory the same as for one value."""
    rng = np.random.default_rng(7)
    values = rng.lognormal(math.log(20.0), 1.5, 200_000)
    late = loop.Lateness.of(values.tolist())
    ranked = np.sort(values)
    for p in (0.5, 0.9, 0.99, 0.999, 0.9999):
        exact = ranked[max(1, round(p * len(ranked))) - 1]
        assert exact - 0.05 <= late.quantile(p) <= exact * 1.001 + 0.05, p
    assert late.quantile(1.0) == late.max_us == ranked[-1] and late.min_us == ranked[0]
    assert len(late) == late.count == 200_000 and late.mean_us == pytest.approx(values.mean(), rel=1e-12)
    assert late._hist.counts_len == loop.Lateness()._hist.counts_len  # fixed size, however many steps


def test_lateness_outside_the_histograms_range_keeps_exact_extremes():
    """An early wake-up (a stop cuts the spin short: negative) and a stall longer than the histogram's top
    are counted at its floor and top; min and max stay exact and bound every quantile."""
    late = loop.Lateness.of([-3.0, 5.0, 2.0 * loop.LATENESS_TOP / loop.LATENESS_PER_US])
    assert (late.min_us, late.max_us) == (-3.0, 2.0 * loop.LATENESS_TOP / loop.LATENESS_PER_US)
    assert late.quantile(1 / 3) == 0.0 and late.quantile(0.5) == 5.0
    assert late.quantile(0.99) <= late.max_us


def test_the_processes_other_threads_run_one_step_below_a_fifo_loop():
    """A thread of normal priority that holds the GIL when the loop wakes stalls it for as long as the
    host's other processes keep that thread off its CPU: prepare_realtime puts every other thread one step
    below the loop. In a process of its own, so that this test's worker keeps its own scheduling."""
    import subprocess
    import sys

    code = """
import os, threading
from hil.config import RealtimeConfig
from hil.runtime.loop import prepare_realtime
go = threading.Event()
t = threading.Thread(target=go.wait, name="companion")
t.start()
cfg = RealtimeConfig(sched_fifo_priority=10, cpu=None, mlockall=False, gc_freeze=False, spin_s=0.0, max_catchup_steps=0)
print(prepare_realtime(cfg))
print(os.sched_getscheduler(0) == os.SCHED_FIFO, os.sched_getparam(0).sched_priority)
print(os.sched_getscheduler(t.native_id) == os.SCHED_FIFO, os.sched_getparam(t.native_id).sched_priority)
go.set()
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    warnings, loop_thread, companion = out.stdout.splitlines()
    if "not applied" in warnings:
        pytest.skip(f"SCHED_FIFO is not permitted here: {warnings}")
    assert (warnings, loop_thread, companion) == ("[]", "True 10", "True 9")


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two CPUs to run on")
def test_the_lockstep_poll_is_off_for_a_process_on_one_cpu():
    """On one CPU the peer a lockstep wait polls for cannot run meanwhile: no poll there. In a process of its
    own, whose affinity it sets."""
    import subprocess
    import sys

    code = """
import os
from hil.runtime.loop import lockstep_spin
print(lockstep_spin(0.00015))
os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
print(lockstep_spin(0.00015))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.split() == ["0.00015", "0.0"]
