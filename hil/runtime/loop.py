"""The clocks: fixed-rate deadlines (Ticker), and the bench's loops that decide when a plant step and a CAN
cycle happen (the bench does them); the only code that knows time."""

from __future__ import annotations

import gc
import logging
import math
import os
import sys
import threading
import time
from array import array
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

from hdrh.histogram import HdrHistogram

from hil.config import RealtimeConfig
from hil.runtime.bench import BenchCore, Peer

if TYPE_CHECKING:
    import can

log = logging.getLogger("hil.loop")


class BcuNoReply(RuntimeError):
    """Lockstep: the BCU did not answer a CAN cycle in time; the run cannot go on deterministically."""


# The lateness histogram counts tenths of a microsecond (the report's rounding) up to an hour (a longer
# stall lands in the top bucket; max stays exact); 3 significant digits: a quantile within 0.1 % (1 us at
# 1 ms) above 204.8 us, exact to 0.1 us below. Its counts take 232 KiB, however long the run.
LATENESS_PER_US = 10
LATENESS_TOP = 3600 * 10**6 * LATENESS_PER_US
LATENESS_DIGITS = 3
LATENESS_LOW = 2048  # below 204.8 us the histogram's buckets are one count wide: a plain array is the same


class Lateness:
    """A realtime loop's lateness (wake-up minus deadline, us) in fixed memory, whatever the run's length:
    exact count, min, max and sum, and an HDR histogram for the quantiles (a daemon kept every step's
    value before: 8 KB/s, and sorting them at stop doubled it)."""

    __slots__ = ("count", "min_us", "max_us", "sum_us", "_low", "_hist")

    def __init__(self) -> None:
        self.count = 0
        self.min_us = math.inf
        self.max_us = -math.inf
        self.sum_us = 0.0
        # the common case counted in place (~0.5 us a step); HdrHistogram.record_value, pure Python, takes
        # ~2-5 us: only the tail goes there
        self._low = array("q", bytes(8 * LATENESS_LOW))
        self._hist = HdrHistogram(1, LATENESS_TOP, LATENESS_DIGITS)

    @classmethod
    def of(cls, values_us: Iterable[float]) -> Lateness:
        late = cls()
        for v in values_us:
            late.add(v)
        return late

    def add(self, us: float) -> None:
        """One step's lateness: the loop's hot path."""
        self.count += 1
        self.sum_us += us
        if us > self.max_us:
            self.max_us = us
        if us < self.min_us:
            self.min_us = us
        n = int(us * LATENESS_PER_US + 0.5)
        if 0 <= n < LATENESS_LOW:
            self._low[n] += 1
        else:  # a wake-up a stop cut short is early (< 0): the histogram's floor; one past an hour, its top
            self._hist.record_value(min(max(n, 0), LATENESS_TOP))

    def __len__(self) -> int:
        return self.count

    def histogram(self) -> HdrHistogram:
        """Every value in one HDR histogram (a new one: this one's tail plus its low counts)."""
        h = HdrHistogram(1, LATENESS_TOP, LATENESS_DIGITS)
        h.add(self._hist)
        for n, c in enumerate(self._low):
            if c:
                h.record_value(n, c)
        return h

    def quantiles(self, ps: Iterable[float]) -> list[float]:
        """The p-quantiles (0 < p <= 1) in us, 0.0 with no samples: the k-th smallest value, k = round(p *
        count) (nearest rank), as the upper edge of its histogram bucket, clamped to the exact min and
        max; p = 1 is the exact max."""
        if not self.count:
            return [0.0 for _ in ps]
        h = self.histogram()

        def q(p: float) -> float:
            if p >= 1.0:
                return self.max_us
            return min(max(h.get_value_at_percentile(100.0 * p) / LATENESS_PER_US, self.min_us), self.max_us)

        return [q(p) for p in ps]

    def quantile(self, p: float) -> float:
        return self.quantiles([p])[0]

    @property
    def mean_us(self) -> float:
        return self.sum_us / self.count if self.count else 0.0


@dataclass
class Timing:
    clock: str
    steps: int = 0
    cycles: int = 0
    wall_s: float = 0.0
    lateness_us: Lateness = field(default_factory=Lateness)  # realtime: wake-up minus deadline, per step
    overruns: int = 0  # steps that ended after the next step's deadline
    catchup_steps: int = 0  # steps run back-to-back to make up for lateness
    skipped_steps: int = 0  # missed steps beyond max_catchup_steps: the run's clock slipped by these

    def report(self, sim_s: float) -> dict[str, Any]:
        late = self.lateness_us
        median, p99, p999, top = (round(q, 1) for q in late.quantiles((0.5, 0.99, 0.999, 1.0)))
        return {
            "clock": self.clock,
            "steps": self.steps,
            "can_cycles": self.cycles,
            "wall_s": round(self.wall_s, 3),
            "real_time_factor": round(sim_s / self.wall_s, 2) if self.wall_s > 0 else 0.0,
            "lateness_median_us": median,
            "lateness_p99_us": p99,
            "lateness_p999_us": p999,
            "lateness_max_us": top,
            "lateness_min_us": round(late.min_us, 1) if late.count else 0.0,
            "lateness_mean_us": round(late.mean_us, 1),
            "overruns": self.overruns,
            "catchup_steps": self.catchup_steps,
            "skipped_steps": self.skipped_steps,
        }


MIN_SPEED, MAX_SPEED = 0.01, 100.0  # realtime clock scaling a run may ask for

Recorder = Callable[[tuple[float, ...]], None]


class Ticker:
    """Absolute monotonic deadlines at a fixed period (next += period: no drift), for the bench's loop
    and a realtime BCU alike.

    wait() sleeps to the deadline, spinning its last spin_s; a wake-up more than max_catchup periods
    late gives up the periods beyond that (counted in `skipped`) instead of bursting through them.
    With `stop`, the sleep is stop.wait(): a stop ends the wait at once.
    """

    def __init__(
        self, period_s: float, spin_s: float = 0.0, max_catchup: int = 0, stop: threading.Event | None = None
    ) -> None:
        self.period_s = period_s
        self.spin_s = spin_s
        self.max_catchup = max_catchup
        self._sleep = time.sleep if stop is None else stop.wait
        self._stop = stop
        self.start = self.deadline = time.monotonic()
        self.catchups = 0  # wake-ups later than one period
        self.skipped = 0  # periods given up

    def wait(self) -> tuple[float, float]:
        """Until the deadline; returns the wake-up time and how late it is (s)."""
        clock = time.monotonic
        deadline = self.deadline
        now = clock()
        if now < deadline:
            if deadline - now > self.spin_s:
                self._sleep(deadline - now - self.spin_s)
            stop = self._stop
            while clock() < deadline and not (stop is not None and stop.is_set()):
                pass
        wake = clock()
        behind = wake - deadline
        period = self.period_s
        if behind > period:
            missed = int(behind / period)
            if missed > self.max_catchup:
                self.skipped += missed - self.max_catchup
                self.deadline += (missed - self.max_catchup) * period
            self.catchups += 1
        return wake, behind

    def advance(self) -> bool:
        """The next deadline; True if it has already passed (the period's work overran it)."""
        self.deadline += self.period_s
        return time.monotonic() > self.deadline


def handshake(
    core: BenchCore,
    timeout_s: float,
    reply_s: float = 0.2,
    needed: int = 3,
    peer: Peer | None = None,
    stop: threading.Event | None = None,
) -> None:
    """Lockstep start: at rest, send cycles until the BCU has answered `needed` in a row, so it is up,
    past its start-up supervision, and every run starts from the same state."""
    end = time.monotonic() + timeout_s
    in_a_row = 0
    while in_a_row < needed:
        if stop is not None and stop.is_set():
            return  # the run loop sees the stop too and runs no step
        if time.monotonic() > end:
            raise BcuNoReply(
                f"no BCU answered the bench's frames within {timeout_s:g} s "
                "(is it running, on the same interface and channel?)"
            )
        counter = core.write()
        if peer is not None:
            peer()
        in_a_row = in_a_row + 1 if core.read(0.0, counter, reply_s) else 0
    core.restart_cycles()
    core.update(0.0)


def wait_for_bcu(core: BenchCore, timeout_s: float, stop: threading.Event | None = None) -> None:
    """Realtime start: at rest, send the bench's frames every CAN period until the BCU's commands pass
    supervision, so a scenario's clock starts with a live BCU (a spawned one may take seconds to start)."""
    # on a Ticker, not paced by read()'s timeout: a bus that hands the bench its own frames back
    # (udp_multicast) ends that wait at once, and the bench would flood it until the BCU is up
    ticker = Ticker(core.can_period_s, stop=stop)
    t0 = ticker.start
    while not core.bcu_healthy:
        now = time.monotonic() - t0
        if now > timeout_s:
            raise BcuNoReply(
                f"no valid BCU command within {timeout_s:g} s (is the BCU running, on the same interface and channel?)"
            )
        if stop is not None and stop.is_set():
            return
        core.write()
        core.read(now)
        core.update(now)
        ticker.advance()
        ticker.wait()
    core.restart_cycles(time.monotonic() - t0)  # the run's clock starts now


# A lockstep loop allocates a container or two per frame and per row, so CPython's default collector ran its
# youngest generation every 700 of them, each time scanning the record's pending rows again (about 3 % of
# a UDDS run's time). Its garbage is freed by reference counting; cycles wait for this many.
LOCKSTEP_GC_THRESHOLD = (50_000, 20, 20)


class _Collector:
    """The loops inside lockstep_collector, and the collector's thresholds before the first of them."""

    lock = threading.Lock()
    users = 0
    before = gc.get_threshold()


@contextmanager
def lockstep_collector() -> Iterator[None]:
    """Start-up objects frozen (never scanned again) and a lazier collector while inside; as before once the
    last loop inside has left (a worker with threads may run two runs at once)."""
    c = _Collector
    with c.lock:
        if c.users == 0:
            c.before = gc.get_threshold()
            gc.collect()
            gc.freeze()
            gc.set_threshold(*LOCKSTEP_GC_THRESHOLD)
        c.users += 1
    try:
        yield
    finally:
        with c.lock:
            c.users -= 1
            if c.users == 0:
                gc.set_threshold(*c.before)
                gc.unfreeze()


def lockstep_spin(spin_s: float) -> float:
    """The poll before each lockstep wait blocks (BcuConfig.spin_s), or 0 where this process may run on one
    CPU only: there the peer it waits for cannot run while it spins."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        cpus = os.cpu_count() or 1
    return spin_s if cpus > 1 else 0.0


def run_lockstep(
    core: BenchCore,
    steps: int,
    reply_timeout_s: float,
    record: Recorder | None = None,
    record_every: int = 10,
    stop: threading.Event | None = None,
    peer: Peer | None = None,
    spin_s: float = 0.0,
) -> Timing:
    """As fast as possible; each CAN cycle waits for the BCU's answer to that cycle's sensor frame, polling
    for spin_s of it before it blocks where this process has more than one CPU (lockstep_spin)."""
    timing = Timing("lockstep")
    with lockstep_collector():
        _lockstep(core, steps, reply_timeout_s, timing, record, record_every, stop, peer, lockstep_spin(spin_s))
    return timing


def _lockstep(
    core: BenchCore,
    steps: int,
    reply_timeout_s: float,
    timing: Timing,
    record: Recorder | None,
    record_every: int,
    stop: threading.Event | None,
    peer: Peer | None,
    spin_s: float,
) -> None:
    n = core.steps_per_cycle
    wall0 = time.perf_counter()
    k = 0
    # a row due where a CAN cycle starts is taken inside that cycle, once its frames are out and before the
    # BCU's answer is read: a spawned BCU computes meanwhile (the cycle's write and the row read the same
    # state; only the answer changes it)
    row: Callable[[], None] | None = None if record is None else lambda: record(core.record_row())
    pending: Callable[[], None] | None = None
    try:
        while k < steps:
            if stop is not None and stop.is_set():
                break
            if k % n == 0:
                now = core.t
                due, pending = pending, None
                if not core.cycle(now, reply_timeout_s, peer, spin_s, due):
                    raise BcuNoReply(
                        f"the BCU did not answer CAN cycle {core.cycles - 1} (t = {now:.2f} s) within "
                        f"{reply_timeout_s:g} s"
                    )
                timing.cycles += 1
            # the steps up to the next CAN cycle, record row or the end, in one call (the compiled plant's batch)
            m = min(n - k % n, steps - k, record_every - core.k % record_every if record is not None else n)
            core.advance(m)
            k += m
            timing.steps += m
            if row is not None and core.k % record_every == 0:
                if k % n == 0 and k < steps:
                    pending = row
                else:
                    row()
    finally:
        if pending is not None:  # stopped before the cycle that was to take it
            pending()
    timing.wall_s = time.perf_counter() - wall0


def prepare_realtime(cfg: RealtimeConfig) -> list[str]:
    """Apply what the realtime options ask and this process is permitted; return warnings for the rest."""
    warnings = []
    if cfg.cpu is not None:
        try:
            os.sched_setaffinity(0, {cfg.cpu})
        except (OSError, ValueError) as e:
            warnings.append(f"CPU affinity {cfg.cpu} not applied: {e}")
    if cfg.sched_fifo_priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(cfg.sched_fifo_priority))
        except (OSError, AttributeError) as e:
            warnings.append(f"SCHED_FIFO {cfg.sched_fifo_priority} not applied: {e}")
        else:
            warnings += _companions_below(cfg.sched_fifo_priority)
    if cfg.mlockall:
        try:
            import ctypes

            if ctypes.CDLL("libc.so.6", use_errno=True).mlockall(3) != 0:  # MCL_CURRENT | MCL_FUTURE
                warnings.append(f"mlockall refused (errno {ctypes.get_errno()})")
        except OSError as e:
            warnings.append(f"mlockall not available: {e}")
    if cfg.gc_freeze:
        gc.collect()
        gc.freeze()  # start-up objects never scanned again: no 5-12 ms collector pauses in the loop
    for w in warnings:
        log.warning("realtime: %s; going on without it", w)
    return warnings


def _companions_below(priority: int) -> list[str]:
    """Every other thread of this process at SCHED_FIFO one step below the loop. The loop waits for the
    GIL whoever holds it: a thread of normal priority (the record's writer, an embedded BCU) preempted
    by the host's other processes while it holds the GIL stalls the loop for as long (priority inversion:
    beside six busy processes a 10 s run's latest wake-up was 7.9-8.0 ms late, 2.1-4.1 ms with this). One
    step below, only the loop preempts them. Threads started later inherit their starter's policy."""
    warnings = []
    below, me = max(1, priority - 1), threading.get_ident()
    for t in threading.enumerate():
        if t.ident == me or t.native_id is None or not t.is_alive():
            continue
        try:
            os.sched_setscheduler(t.native_id, os.SCHED_FIFO, os.sched_param(below))
        except OSError as e:
            if t.is_alive():  # one that ended meanwhile needs nothing
                warnings.append(f"SCHED_FIFO {below} for thread {t.name} not applied: {e}")
    return warnings


# While the realtime loop runs, a thread that holds the GIL when the loop wakes (the record's writer, an
# embedded BCU) gives it up within this, not CPython's default 5 ms: well within the spin before a deadline.
REALTIME_SWITCH_INTERVAL_S = 100e-6


@contextmanager
def switch_interval(interval_s: float) -> Iterator[None]:
    """The GIL's switch interval at most interval_s while inside; the process's own again after."""
    old = sys.getswitchinterval()
    sys.setswitchinterval(min(old, interval_s))
    try:
        yield
    finally:
        sys.setswitchinterval(old)


# A cycle's frames leave this far apart, each on its own time from the deadline as a minimal sender's one
# frame: a send's time varies (udp_multicast here: 13 us at the median, 50 us at p99), and back to back every
# frame after the first would carry the variation of all the sends before it. A real bus spaces them more
# (a frame takes 100-270 us on the wire at 500 kbit/s): there this only queues them.
FRAME_SPACING_S = 50e-6


class CycleFrames:
    """A CAN cycle's frames written ahead of its deadline and put on the wire at it.

    write() runs BenchCore.write() with the port's bus and tap standing in here: the frames are encoded,
    counted and passed through the port's frame faults as ever, and kept, in CAN-id order (stable), the
    order a controller's arbitration sends frames queued together (BENCH_Sensor first); release() sends
    them on the real bus, FRAME_SPACING_S apart from the deadline, and hands each to the port's tap (the
    CAN log, in the order on the wire). So at the deadline only the sends are left, and every frame
    leaves at the same offset in each cycle it is due in, whatever the encoding took and whichever slower
    frames are due too. Lockstep keeps the bench's own order: there the sensor frame closes the cycle."""

    def __init__(self, core: BenchCore) -> None:
        self._core = core
        self._port = core.port
        self._bus = core.port.bus
        self._tap: Callable[[can.Message], None] | None = None
        self._frames: list[can.Message] = []

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """The port's bus.send() while write() runs."""
        self._frames.append(msg)

    def write(self) -> None:
        port = self._port
        self._tap, port.tap = port.tap, None
        port.bus = cast("can.BusABC", self)
        try:
            self._core.write()
        finally:
            port.bus, port.tap = self._bus, self._tap
        self._frames.sort(key=_frame_id)

    def release(self, deadline: float | None = None) -> None:
        """Send the frames written, the i-th of them no sooner than deadline + i * FRAME_SPACING_S (spinning to
        it), or all at once without a deadline."""
        send, tap = self._bus.send, self._tap
        clock = time.monotonic
        for i, msg in enumerate(self._frames):
            if deadline is not None:
                at = deadline + i * FRAME_SPACING_S
                while clock() < at:
                    pass
            send(msg)
            if tap is not None:
                tap(msg)
        self._frames.clear()


def _frame_id(msg: can.Message) -> int:
    return msg.arbitration_id


class HeldForRecord:
    """The record's rows and the CAN log's frames (the port's tap) of a CAN cycle, held by the realtime loop
    and handed over by flush() once the cycle's frames are out: a hand-over can wake the record's writer
    thread, which then takes the GIL at the loop's next sleep or socket call; it must not be among the
    cycle's frames or in the sleep before its deadline. Nothing is changed or reordered, only delayed."""

    def __init__(self, core: BenchCore, record: Recorder | None) -> None:
        self._port = core.port
        self._record = record
        self._tap = core.port.tap
        self.rows: list[tuple[float, ...]] = []
        self._frames: list[can.Message] = []
        if self._tap is not None:
            self._port.tap = self._frames.append

    def flush(self) -> None:
        tap, record = self._tap, self._record
        if tap is not None and self._frames:
            for msg in self._frames:
                tap(msg)
            self._frames.clear()
        if record is not None and self.rows:
            for row in self.rows:
                record(row)
            self.rows.clear()

    def close(self) -> None:
        """Everything held handed over, and the port's own tap back."""
        self.flush()
        if self._tap is not None:
            self._port.tap = self._tap


def run_realtime(
    core: BenchCore,
    steps: int | None,
    cfg: RealtimeConfig,
    record: Recorder | None = None,
    record_every: int = 10,
    stop: threading.Event | None = None,
    on_second: Callable[[BenchCore], None] | None = None,
    speed: float = 1.0,
) -> Timing:
    """Absolute monotonic deadlines, sleep then spin; the BCU's newest frames are applied each CAN cycle
    without waiting for them. steps None runs until stop is set. speed > 1 runs the simulated clock
    faster than the wall clock (a replay at --speed 2), < 1 slower; lateness is in wall time.

    A CAN cycle's frames are written when the previous cycle's last step is done (their values are
    that step's, as they would be at the deadline) and put on the wire at the cycle's deadline in CAN-id
    order, before anything else of the cycle (CycleFrames); then the BCU's frames are read and applied,
    the cycle's first plant step runs, and the record gets the cycle's rows and frames (HeldForRecord)."""
    if not MIN_SPEED <= speed <= MAX_SPEED:  # NaN fails too; below the minimum a step sleeps for minutes
        raise ValueError(f"speed must be within {MIN_SPEED:g}..{MAX_SPEED:g}, got {speed!r}")
    timing = Timing("realtime")
    n = core.steps_per_cycle
    per_second = int(round(1.0 / core.dt))
    ticker = Ticker(core.dt / speed, cfg.spin_s, cfg.max_catchup_steps)  # one plant step of wall time
    k = 0
    late = timing.lateness_us.add
    frames = CycleFrames(core)
    held = HeldForRecord(core, record)
    rows = held.rows

    def going() -> bool:
        return (steps is None or k < steps) and not (stop is not None and stop.is_set())

    try:
        with switch_interval(REALTIME_SWITCH_INTERVAL_S):
            if going():
                frames.write()
            while going():
                wake, behind = ticker.wait()
                late(behind * 1e6)
                cycle = k % n == 0
                if cycle:
                    frames.release(ticker.deadline)
                    now = wake - ticker.start
                    core.read(now)
                    core.update(now)
                    timing.cycles += 1
                core.step()
                k += 1
                if record is not None and core.k % record_every == 0:
                    rows.append(core.record_row())  # sampled now, handed over after the next cycle's frames
                if cycle:
                    held.flush()  # the writer has until the next cycle's deadline
                if on_second is not None and k % per_second == 0:
                    on_second(core)
                if k % n == 0 and going():
                    frames.write()  # the next cycle's, in this step's slack
                if ticker.advance():
                    timing.overruns += 1
        frames.release()  # written, then a stop came before their deadline: out now, as the CAN log has them
    finally:
        held.close()
    timing.steps = k
    timing.catchup_steps, timing.skipped_steps = ticker.catchups, ticker.skipped
    timing.wall_s = time.monotonic() - ticker.start
    return timing
