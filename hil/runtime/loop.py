"""The fixed-rate loop: plant steps at the plant rate, a CAN cycle every N steps; the only code that knows time."""

from __future__ import annotations

import gc
import logging
import os
import threading
import time
from array import array
from dataclasses import dataclass, field
from typing import Callable

from hil.config import RealtimeConfig
from hil.runtime.bench import BenchCore

log = logging.getLogger("hil.loop")


class BcuNoReply(RuntimeError):
    """Lockstep: the BCU did not answer a CAN cycle in time; the run cannot go on deterministically."""


@dataclass
class Timing:
    clock: str
    steps: int = 0
    cycles: int = 0
    wall_s: float = 0.0
    lateness_us: array = field(default_factory=lambda: array("d"))  # realtime: wake-up minus deadline
    overruns: int = 0  # steps that ended after the next step's deadline
    catchup_steps: int = 0  # steps run back-to-back to make up for lateness
    skipped_steps: int = 0  # missed steps beyond max_catchup_steps: the run's clock slipped by these

    def report(self, sim_s: float) -> dict[str, float | int | str]:
        late = sorted(self.lateness_us)

        def q(p: float) -> float:
            return round(late[min(len(late) - 1, int(p * (len(late) - 1) + 0.5))], 1) if late else 0.0

        return {"clock": self.clock, "steps": self.steps, "can_cycles": self.cycles, "wall_s": round(self.wall_s, 3),
                "real_time_factor": round(sim_s / self.wall_s, 2) if self.wall_s > 0 else 0.0,
                "lateness_median_us": q(0.5), "lateness_p99_us": q(0.99), "lateness_p999_us": q(0.999),
                "lateness_max_us": q(1.0), "overruns": self.overruns, "catchup_steps": self.catchup_steps,
                "skipped_steps": self.skipped_steps}


MIN_SPEED, MAX_SPEED = 0.01, 100.0  # realtime clock scaling a run may ask for

Recorder = Callable[[tuple[float, ...]], None]
# lockstep with the BCU in this process: its cycle, run in the loop's thread right after the bench's
# frames (the two strictly alternate, so a thread would add only its hand-over, ~50 us a cycle)
Peer = Callable[[], object]


def _record(core: BenchCore, record: Recorder | None, every: int) -> None:
    if record is not None and core.k % every == 0:
        record(core.record_row())


def handshake(core: BenchCore, timeout_s: float, reply_s: float = 0.2, needed: int = 3,
              peer: Peer | None = None, stop: threading.Event | None = None) -> None:
    """Lockstep start: at rest, send cycles until the BCU has answered `needed` in a row, so it is up,
    past its start-up supervision, and every run starts from the same state."""
    end = time.monotonic() + timeout_s
    in_a_row = 0
    while in_a_row < needed:
        if stop is not None and stop.is_set():
            return  # the run loop sees the stop too and runs no step
        if time.monotonic() > end:
            raise BcuNoReply(f"no BCU answered the bench's frames within {timeout_s:g} s "
                             "(is it running, on the same interface and channel?)")
        counter = core.send_frames()
        if peer is not None:
            peer()
        in_a_row = in_a_row + 1 if _await_reply(core, counter, 0.0, reply_s) else 0
    core.cycles = 0  # the 20 ms frames keep the same phase whatever the handshake took
    core.apply_commands(0.0)


def wait_for_bcu(core: BenchCore, timeout_s: float, stop: threading.Event | None = None) -> None:
    """Realtime start: at rest, send the bench's frames every CAN period until the BCU's commands pass
    supervision, so a scenario's clock starts with a live BCU (a spawned one may take seconds to start)."""
    period = core.steps_per_cycle * core.dt
    t0 = time.monotonic()
    while not core.bcu_healthy:
        now = time.monotonic() - t0
        if now > timeout_s:
            raise BcuNoReply(f"no valid BCU command within {timeout_s:g} s "
                             "(is the BCU running, on the same interface and channel?)")
        if stop is not None and stop.is_set():
            return
        core.send_frames()
        core.port.receive(now, timeout_s=period)
        core.apply_commands(now)
    core.port.supervisor.rebase(time.monotonic() - t0)  # the run's clock starts now
    core.cycles = 0


def _await_reply(core: BenchCore, counter: int, now: float, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while True:
        remaining = end - time.monotonic()
        if remaining <= 0.0:
            return False
        for d in core.port.receive(now, timeout_s=remaining, until="BCU_BrakeCmd"):
            if d.name == "BCU_BrakeCmd" and d.values["EchoCounter"] == counter:
                return True


def run_lockstep(core: BenchCore, steps: int, reply_timeout_s: float, record: Recorder | None = None,
                 record_every: int = 10, stop: threading.Event | None = None, peer: Peer | None = None) -> Timing:
    """As fast as possible; each CAN cycle waits for the BCU's answer to that cycle's sensor frame."""
    timing = Timing("lockstep")
    n = core.steps_per_cycle
    wall0 = time.perf_counter()
    for k in range(steps):
        if stop is not None and stop.is_set():
            break
        if k % n == 0:
            now = core.t
            counter = core.send_frames()
            if peer is not None:
                peer()
            if not _await_reply(core, counter, now, reply_timeout_s):
                raise BcuNoReply(f"the BCU did not answer CAN cycle {core.cycles - 1} (t = {now:.2f} s) "
                                 f"within {reply_timeout_s:g} s")
            core.apply_commands(now)
            timing.cycles += 1
        core.step()
        timing.steps += 1
        _record(core, record, record_every)
    timing.wall_s = time.perf_counter() - wall0
    return timing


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


def run_realtime(core: BenchCore, steps: int | None, cfg: RealtimeConfig, record: Recorder | None = None,
                 record_every: int = 10, stop: threading.Event | None = None,
                 on_second: Callable[[BenchCore], None] | None = None, speed: float = 1.0) -> Timing:
    """Absolute monotonic deadlines, sleep then spin; the BCU's newest frames are applied each CAN cycle
    without waiting for them. steps None runs until stop is set. speed > 1 runs the simulated clock
    faster than the wall clock (a replay at --speed 2), < 1 slower; lateness is in wall time."""
    if not MIN_SPEED <= speed <= MAX_SPEED:  # NaN fails too; below the minimum a step sleeps for minutes
        raise ValueError(f"speed must be within {MIN_SPEED:g}..{MAX_SPEED:g}, got {speed!r}")
    timing = Timing("realtime")
    dt = core.dt / speed  # the wall-clock period of one plant step
    n = core.steps_per_cycle
    clock = time.monotonic
    spin = cfg.spin_s
    per_second = int(round(1.0 / core.dt))
    t0 = clock()
    deadline = t0
    k = 0
    late = timing.lateness_us
    while (steps is None or k < steps) and not (stop is not None and stop.is_set()):
        now = clock()
        if now < deadline:
            if deadline - now > spin:
                time.sleep(deadline - now - spin)
            while clock() < deadline:
                pass
        wake = clock()
        behind = wake - deadline
        late.append(behind * 1e6)
        if behind > dt:
            missed = int(behind / dt)
            if missed > cfg.max_catchup_steps:
                timing.skipped_steps += missed - cfg.max_catchup_steps
                deadline += (missed - cfg.max_catchup_steps) * dt
            timing.catchup_steps += 1
        if k % n == 0:
            rel = wake - t0
            core.send_frames()
            core.port.receive(rel)
            core.apply_commands(rel)
            timing.cycles += 1
        core.step()
        k += 1
        _record(core, record, record_every)
        if on_second is not None and k % per_second == 0:
            on_second(core)
        deadline += dt
        if clock() > deadline:
            timing.overruns += 1
    timing.steps = k
    timing.wall_s = clock() - t0
    return timing
