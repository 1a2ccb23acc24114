#!/usr/bin/env python3
"""Benchmark: the period of every cyclic frame as an independent listener sees it on the wire, the bench's
against a minimal sender's.

In a private network namespace (needs root) on udp_multicast, one run of this script measures, back to back:

  (a) the reference: a minimal sender process (sleep until its deadline minus a margin, then spin; one
      frame every 10 ms), and
  (b) `hil-bench daemon` in realtime with a spawned BCU (configs/bench/udp_multicast.yaml) for --seconds,

each with the same independent python-can listener process, which keeps every frame's kernel receive
timestamp. For every cyclic frame id (the bench's and the BCU's) it prints how far each period between
two consecutive frames deviated from the DBC's GenMsgCycleTime (median and p99, us), the reference's, the
ratio of each p99 to twice the reference's p99 (<= 1 meets issue 14's target), and the loop's overruns
and skipped steps per minute from the daemon's timing.json.

The first --warmup seconds after the BCU's first frame (the bench waiting for its BCU, start-up) are left
out, and so is everything after the daemon's stop. Not a test: the figures are printed, never asserted
(shared, noisy machines: run it again when another load came and went during a run).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "bench" / "udp_multicast.yaml"
REFERENCE_ID = 0x7F0  # not in the DBC: the reference sender's frames are told apart by it
REFERENCE_PERIOD_S = 0.010
READY = "ready"  # the listener's first line: its socket has joined the group
FIRST = "first"  # then one line per frame id, at its first frame
POLL_S = 0.02  # the listener drains its socket this often (a few dozen frames; the socket holds hundreds)
STOP_WAIT_S = 60.0  # after SIGTERM: the daemon writes its record first


# -- the figures (no process, no clock) -----------------------------------------------------------------


@dataclass(frozen=True)
class Deviation:
    """|period - cycle time| of a frame's consecutive arrivals, us."""

    periods: int
    median_us: float
    p99_us: float
    max_us: float


def nearest_rank(sorted_values: np.ndarray, p: float) -> float:
    """The k-th smallest value, k = round(p * n) (at least 1): Timing.report's quantiles."""
    k = max(1, round(p * len(sorted_values)))
    return float(sorted_values[k - 1])


def deviation(arrivals_s: np.ndarray, cycle_s: float) -> Deviation | None:
    """The deviation of every period between consecutive arrivals from cycle_s; None with fewer than two."""
    if len(arrivals_s) < 2:
        return None
    dev = np.sort(np.abs(np.diff(np.sort(arrivals_s)) - cycle_s)) * 1e6
    return Deviation(len(dev), nearest_rank(dev, 0.5), nearest_rank(dev, 0.99), float(dev[-1]))


def window(t: np.ndarray, ids: np.ndarray, start_s: float, end_s: float) -> tuple[np.ndarray, np.ndarray]:
    keep = (t >= start_s) & (t < end_s)
    return t[keep], ids[keep]


def per_minute(count: float, wall_s: float) -> float:
    return 60.0 * count / wall_s if wall_s > 0 else float("nan")


# -- the processes ------------------------------------------------------------------------------------


def listen(channel: str, out: Path, blocking: bool) -> None:
    """The independent listener: every frame's kernel receive timestamp and id, until SIGTERM, then saved.

    It drains the socket every POLL_S rather than blocking on each frame: a blocked receiver is woken
    by every frame and, on a busy host, may run on the sender's CPU between two frames of one cycle,
    which then shows as the sender's jitter. The timestamps are the kernel's either way."""
    import can

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    bus = can.Bus(interface="udp_multicast", channel=channel, ignore_config=True)
    times: list[float] = []
    ids: list[int] = []
    seen: set[int] = set()
    print(READY, flush=True)
    try:
        while not stop.is_set():
            msg = bus.recv(0.2 if blocking else 0.0)
            if msg is None:
                if not blocking:
                    stop.wait(POLL_S)
                continue
            times.append(msg.timestamp)  # SO_TIMESTAMPNS: when the kernel had it, whenever we got to it
            ids.append(msg.arbitration_id)
            if msg.arbitration_id not in seen:
                seen.add(msg.arbitration_id)
                print(f"{FIRST} {msg.arbitration_id} {msg.timestamp!r}", flush=True)
    finally:
        bus.shutdown()
        np.savez(out, t=np.array(times, dtype=np.float64), id=np.array(ids, dtype=np.int64))


def reference(channel: str, seconds: float, margin_s: float) -> None:
    """The minimal sender: absolute deadlines every 10 ms, sleep to the deadline minus margin_s, then spin."""
    import can

    bus = can.Bus(interface="udp_multicast", channel=channel, ignore_config=True)
    msg = can.Message(arbitration_id=REFERENCE_ID, is_extended_id=False, data=bytes(8))
    clock = time.monotonic
    deadline = clock() + REFERENCE_PERIOD_S
    try:
        for _ in range(int(round(seconds / REFERENCE_PERIOD_S))):
            left = deadline - clock()
            if left > margin_s:
                time.sleep(left - margin_s)
            while clock() < deadline:
                pass
            bus.send(msg)
            deadline += REFERENCE_PERIOD_S
    finally:
        bus.shutdown()


@dataclass(frozen=True)
class Setup:
    """Where and how the processes run: the namespace (and niceness) for all, the senders' scheduling."""

    prefix: list[str]  # every process: `ip netns exec NAME`, then `nice -n N`
    sender: list[str]  # the reference and the bench on top: `chrt -f PRIO`, or nothing
    channel: str
    work: Path
    blocking: bool  # the listener blocks on each frame

    def script(self, *args: str, sender: bool = False) -> list[str]:
        """This script's own command line (a listener, or the reference: a sender) inside the namespace."""
        return [*self.prefix, *(self.sender if sender else ()), sys.executable, str(Path(__file__).resolve()), *args]


class Listener:
    """The listener process inside the namespace; its lines read on a thread (first frame per id)."""

    def __init__(self, setup: Setup, name: str) -> None:
        self.out = setup.work / f"{name}.npz"
        self.first: dict[int, float] = {}  # frame id -> its first kernel timestamp (s, CLOCK_REALTIME)
        self._changed = threading.Condition()
        mode = "blocking" if setup.blocking else "polling"
        self.proc = subprocess.Popen(
            setup.script("_listen", setup.channel, str(self.out), mode), stdout=subprocess.PIPE, text=True
        )
        self._ready = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        if not self._ready.wait(30.0):
            self.stop()
            raise SystemExit("the listener did not start within 30 s")

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            word, *rest = line.split()
            if word == READY:
                self._ready.set()
            elif word == FIRST:
                with self._changed:
                    self.first[int(rest[0])] = float(rest[1])
                    self._changed.notify_all()

    def wait_first(self, frame_id: int, timeout_s: float) -> float | None:
        """The first timestamp of frame_id, waiting for it up to timeout_s."""
        with self._changed:
            self._changed.wait_for(lambda: frame_id in self.first, timeout_s)
            return self.first.get(frame_id)

    def stop(self) -> tuple[np.ndarray, np.ndarray]:
        """SIGTERM, reaped; its arrivals (timestamps, ids)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(30)
        self._reader.join(5)
        data = np.load(self.out)
        return data["t"], data["id"]


@dataclass(frozen=True)
class BenchRun:
    t: np.ndarray
    ids: np.ndarray
    start_s: float  # the window measured, CLOCK_REALTIME
    end_s: float
    timing: dict
    exit_code: int | None
    log: str


def load() -> str:
    """The host's 1-minute load average: how busy the rest of the machine was (the figures' noise)."""
    return f"{os.getloadavg()[0]:.2f}"


def run_reference(setup: Setup, seconds: float, margin_s: float) -> np.ndarray:
    listener = Listener(setup, "reference")
    try:
        subprocess.run(setup.script("_reference", setup.channel, str(seconds), str(margin_s), sender=True), check=True)
    finally:
        t, ids = listener.stop()
    return t[ids == REFERENCE_ID]


def run_bench(setup: Setup, config: Path, scenario: str | None, seconds: float, warmup_s: float) -> BenchRun:
    """The daemon and its spawned BCU for warmup_s + seconds after the BCU's first frame, stopped by SIGTERM."""
    from hil.io.can.codec import Codec

    command_id = Codec().spec("BCU_BrakeCmd").frame_id
    work = setup.work
    out = work / "record"
    listener = Listener(setup, "bench")
    cmd = [*setup.prefix, *setup.sender, sys.executable, "-m", "hil.cli", "daemon", "--config", str(config)]
    cmd += ["--out", str(out)]
    if scenario:
        cmd += ["--scenario", scenario]
    log_path = work / "daemon.log"
    code: int | None = None
    start = end = float("nan")
    try:
        with open(log_path, "w", encoding="utf-8") as log:  # a file, not a pipe: nobody reading never blocks it
            proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
            try:
                first = listener.wait_first(command_id, 120.0)
                if first is None or proc.poll() is not None:
                    raise SystemExit(f"no BCU frame within 120 s:\n{log_path.read_text()[-3000:]}")
                start = first + warmup_s
                time.sleep(max(0.0, start + seconds - time.time()))
                end = time.time()
                proc.send_signal(signal.SIGTERM)
                try:
                    code = proc.wait(STOP_WAIT_S)
                except subprocess.TimeoutExpired:
                    code = None
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait(10)
    finally:
        t, ids = listener.stop()
    timing_path = out / "timing.json"
    timing = json.loads(timing_path.read_text()) if timing_path.is_file() else {}
    return BenchRun(t, ids, start, end, timing, code, log_path.read_text(encoding="utf-8", errors="replace"))


# -- the report ---------------------------------------------------------------------------------------


def cyclic_frames() -> list[tuple[str, int, float]]:
    """(name, frame id, cycle time s) of every cyclic message of the DBC: the bench's, then the BCU's."""
    from hil.io.can.codec import Codec

    specs = [s for s in Codec().specs if s.cycle_time_s > 0]
    return [
        (s.name, s.frame_id, s.cycle_time_s)
        for s in sorted(specs, key=lambda s: (not s.name.startswith("BENCH"), s.frame_id))
    ]


def report(ref: Deviation, run: BenchRun, frames: Sequence[tuple[str, int, float]], args: argparse.Namespace) -> None:
    limit = 2.0 * ref.p99_us
    how = [f"listener {'blocking' if args.blocking_listener else f'draining every {POLL_S * 1e3:g} ms'}"]
    how += [f"nice {args.nice}"] if args.nice else []
    how += [f"senders SCHED_FIFO {args.fifo}"] if args.fifo else []
    print(f"in a private network namespace on udp_multicast; {', '.join(how)}")
    print(
        f"reference sender ({args.reference_seconds:g} s: sleep, then spin the last {args.margin * 1e6:.0f} us, one "
        f"frame every 10 ms): {ref.periods} periods, deviation median {ref.median_us:.1f} us, p99 {ref.p99_us:.1f} us, "
        f"max {ref.max_us:.1f} us"
    )
    what = f"scenario {args.scenario}" if args.scenario else "at rest"
    print(
        f"hil-bench daemon ({what}, spawned BCU, {args.config.name}), {run.end_s - run.start_s:.1f} s after a "
        f"{args.warmup:g} s warm-up, exit {run.exit_code}:"
    )
    print(
        f"  {'frame':18s} {'cycle':>7s} {'periods':>8s} {'median us':>10s} {'p99 us':>9s} {'max us':>9s} "
        f"{'p99 / (2 x ref p99)':>20s}"
    )
    t, ids = window(run.t, run.ids, run.start_s, run.end_s)
    worst = 0.0
    for name, frame_id, cycle_s in frames:
        d = deviation(t[ids == frame_id], cycle_s)
        if d is None:
            print(f"  {name:18s} {cycle_s * 1e3:5.0f} ms  no frames")
            worst = float("inf")
            continue
        ratio = d.p99_us / limit if limit > 0 else float("inf")
        worst = max(worst, ratio)
        print(
            f"  {name:18s} {cycle_s * 1e3:5.0f} ms {d.periods:8d} {d.median_us:10.1f} {d.p99_us:9.1f} {d.max_us:9.1f} "
            f"{ratio:20.2f}"
        )
    print(
        f"  {'reference':18s} {REFERENCE_PERIOD_S * 1e3:5.0f} ms {ref.periods:8d} {ref.median_us:10.1f} "
        f"{ref.p99_us:9.1f} {ref.max_us:9.1f} {ref.p99_us / limit if limit > 0 else 0.0:20.2f}"
    )
    tm = run.timing
    if tm:
        wall = tm["wall_s"]
        print(
            f"loop (timing.json, {wall:.1f} s of wall time, start-up included): overruns {tm['overruns']} "
            f"({per_minute(tm['overruns'], wall):.1f}/min), skipped steps {tm['skipped_steps']} "
            f"({per_minute(tm['skipped_steps'], wall):.1f}/min), catch-up steps {tm['catchup_steps']}; lateness "
            f"median {tm['lateness_median_us']} p99 {tm['lateness_p99_us']} max {tm['lateness_max_us']} us"
        )
    else:
        print(f"loop: no timing.json (the daemon's record is missing); its log:\n{run.log[-3000:]}")
    verdict = "met" if worst <= 1.0 else "not met"
    print(f"target (every frame's p99 <= 2 x the reference's p99 = {limit:.1f} us): {verdict}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--seconds", type=float, default=60.0, help="how long the daemon is measured (default: %(default)s)"
    )
    ap.add_argument(
        "--reference-seconds", type=float, default=None, help="how long the reference sends (default: --seconds)"
    )
    ap.add_argument(
        "--warmup",
        type=float,
        default=2.0,
        help="seconds after the BCU's first frame not measured (default: %(default)s)",
    )
    ap.add_argument(
        "--scenario", default="udds", help="the daemon's scenario; '' for the bench at rest (default: %(default)s)"
    )
    ap.add_argument(
        "--config", type=Path, default=CONFIG, help="bench config, a udp_multicast bus (default: %(default)s)"
    )
    ap.add_argument(
        "--margin",
        type=float,
        default=None,
        help="the reference's spin before each deadline, s (default: the config's realtime.spin_s)",
    )
    ap.add_argument(
        "--blocking-listener",
        action="store_true",
        help="the listener blocks on each frame (as python-can's recv() does) instead of draining its socket "
        f"every {POLL_S * 1e3:g} ms: its wake-up on every frame then shows in the senders' figures",
    )
    ap.add_argument(
        "--nice",
        type=int,
        default=0,
        help="run the listener, the reference and the bench (its BCU too) at this niceness, e.g. -10 on a host "
        "shared with other work, which then disturbs both less (default: %(default)s, as they would run)",
    )
    ap.add_argument(
        "--fifo",
        type=int,
        default=0,
        help="run the reference and the bench (its BCU too; not the listener) SCHED_FIFO at this priority "
        "(chrt -f), as on a tuned rig: other work on the host then hardly disturbs them (default: not)",
    )
    ap.add_argument("--keep", type=Path, default=None, help="keep the arrivals, the daemon's record and log here")
    args = ap.parse_args()
    from hil.io.files.config import load_bench
    from hil.testing import netns

    bench = load_bench(args.config)
    if bench.bus is None or bench.bus.interface != "udp_multicast":
        raise SystemExit(f"{args.config}: not a udp_multicast bench")
    channel = str(bench.bus.channel)
    if args.margin is None:
        args.margin = bench.realtime.spin_s
    if args.reference_seconds is None:
        args.reference_seconds = args.seconds
    why = netns.unavailable_reason()
    if why is not None:
        raise SystemExit(f"cannot measure: {why} (udp_multicast never runs outside a private namespace)")
    name = f"hil-wire-{os.getpid()}"
    netns.create(name)
    prefix = netns.exec_prefix(name) + (["nice", "-n", str(args.nice)] if args.nice else [])
    sender = ["chrt", "-f", str(args.fifo)] if args.fifo else []
    try:
        with tempfile.TemporaryDirectory(prefix="hil-wire-") as tmp:
            work = args.keep or Path(tmp)
            work.mkdir(parents=True, exist_ok=True)
            loads = [load()]
            setup = Setup(prefix, sender, channel, work, args.blocking_listener)
            ref_t = run_reference(setup, args.reference_seconds, args.margin)
            loads.append(load())
            ref = deviation(ref_t, REFERENCE_PERIOD_S)
            if ref is None:
                raise SystemExit("the listener heard no reference frame")
            run = run_bench(setup, args.config, args.scenario or None, args.seconds, args.warmup)
            loads.append(load())
            report(ref, run, cyclic_frames(), args)
            print(f"host load average (1 min) before the reference, after it, after the bench: {', '.join(loads)}")
    finally:
        netns.delete(name)
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "_listen":  # the listener process, inside the namespace
        listen(sys.argv[2], Path(sys.argv[3]), sys.argv[4] == "blocking")
    elif len(sys.argv) > 1 and sys.argv[1] == "_reference":  # the reference sender, inside the namespace
        reference(sys.argv[2], float(sys.argv[3]), float(sys.argv[4]))
    else:
        sys.exit(main())
