"""The run record, written off the hot path: the rows' text and the CAN log each made by a process of its own,
fed in batches (in realtime by a writer thread through a bounded queue, in lockstep by the loop itself, without
blocking); nothing lost on a clean stop, nor of what was handed over on a kill."""

from __future__ import annotations

import json
import logging
import os
import pickle
import queue
import select
import shutil
import struct
import subprocess
import sys
import threading
import warnings
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import can
import numpy as np
import yaml

import hil
from hil.errors import HilError
from hil.io.record import canlog

log = logging.getLogger("hil.record")

SIGNALS_CSV = "signals.csv"
SUMMARY_JSON = "summary.json"
CONFIG_YAML = "config.yaml"
TIMING_JSON = "timing.json"
LEDGER_CSV = "ledger.csv"  # the energy ledger, one row per stop (hil/ledger.py)
LEDGER_STOPS = "ledger_stops"  # the summary's key for those rows: written to LEDGER_CSV, not to summary.json
CAN_LOG = {"blf": "can.blf", "log": "can.log"}
BATCH = 64  # items handed to the writer at a time: a list append per item instead of a locked queue put
# a lockstep run's batches (wait=True), which the loop's own thread packs and writes to the pipes: 94 kB of
# 46-column rows, in a write or two to a pipe (64 kB) whose process keeps up
BATCH_WAITING = 256
_STOP = object()
_ROWS, _FRAMES = 0, 1  # what a batch holds

# The rows' text, made in a process of its own: a float's shortest repr (what round-trips it exactly, so
# two identical runs give identical files) costs about 0.5 us, 25 us a 46-column row, and in a thread it
# held the GIL for a fifth of the loop's time. The bench packs each row as C doubles (exact) into this
# process's stdin (n columns), or, with n = 0, sends the rows' text made already (RunRecorder's text_rows);
# it appends the rows to signals.csv as they come and finishes at end of input, also when the bench is
# killed. It ignores SIGINT and SIGTERM, which reach the whole process group: the bench ends it by closing
# the pipe, once everything is written. -I -S: it imports nothing of ours or of site-packages, so it starts
# in a few ms.
_ROW_TEXT = r"""
import signal, struct, sys
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
path, n = sys.argv[1], int(sys.argv[2])
rec = struct.Struct(f"{n}d") if n else None
read, rest = sys.stdin.buffer.read1, b""
try:
    with open(path, "ab") as out:
        while chunk := read(1 << 20):
            rest += chunk
            if rec is None:  # the rows' text: whole lines
                whole = rest.rfind(b"\n") + 1
                out.write(rest[:whole])
            else:
                whole = len(rest) - len(rest) % rec.size
                rows = rec.iter_unpack(rest[:whole])
                out.write("".join([",".join(map(repr, r)) + "\n" for r in rows]).encode())
            rest = rest[whole:]
except OSError as e:
    sys.stderr.write(f"{path}: {e.strerror or e}\n")
    sys.exit(1)
if rest:
    whole = f"of {rec.size} bytes" if rec else "bytes without its line's end"
    sys.stderr.write(f"{path}: the last row came torn ({len(rest)} {whole})\n")
    sys.exit(1)
"""
# The CAN log's process (hil/io/record/canlog.py main()), with this checkout's hil first on its path
_CAN_LOG = (
    "import sys; sys.path.insert(0, sys.argv.pop(1)); "
    "from hil.io.record.canlog import main; sys.exit(main(sys.argv[1:]))"
)
_HIL_ROOT = str(Path(hil.__file__).resolve().parents[1])
CHILD_WAIT_S = 60.0  # for the row-text or CAN-log process to write what it was sent, after the bench's last item


class RecordError(HilError, RuntimeError):
    """The record directory cannot be made or written."""


class _Pipe:
    """A record process's stdin, written by the lockstep loop without blocking: what the pipe does not take
    at once waits here, in order, and goes at the next write (or wait). Raises OSError (a broken pipe: the
    process has gone, its own error is _end's to report)."""

    def __init__(self, proc: subprocess.Popen[bytes]) -> None:
        assert proc.stdin is not None
        self.fd = proc.stdin.fileno()
        os.set_blocking(self.fd, False)
        self._waiting: deque[list[Any]] = deque()  # [bytes not yet written, the items they hold]
        self.items = 0  # items waiting

    def write(self, data: bytes, items: int) -> None:
        self._waiting.append([memoryview(data), items])
        self.items += items
        self.flush()

    def flush(self) -> None:
        """Write what the pipe takes now."""
        waiting = self._waiting
        while waiting:
            head = waiting[0]
            try:
                n = os.write(self.fd, head[0])
            except BlockingIOError:
                return
            if n < len(head[0]):
                head[0] = head[0][n:]
            else:
                waiting.popleft()
                self.items -= head[1]

    def finish(self) -> None:
        """Everything waiting written, blocking (the run is over)."""
        os.set_blocking(self.fd, True)
        self.flush()


class RunRecorder:
    """Writes <out>.partial/ while the run goes, renamed to <out>/ by finish(); a crashed run leaves
    only the .partial directory, never a record that looks complete.

    row() and can() hand items over in batches of BATCH (BATCH_WAITING with `wait`). In realtime (`wait`
    False) a writer thread takes them through a queue, and they never block: when the queue is full the
    batch is dropped and its items counted. A lockstep run (`wait` True) has no clock to keep: it packs each
    batch and writes it to the process's pipe itself (a thread would take the GIL from it for longer than the
    work: 20 us a cycle against 3), and waits while more than queue_size items wait for the pipes; it
    loses nothing however fast it runs.
    """

    def __init__(
        self,
        out_dir: str | os.PathLike[str],
        columns: Sequence[str],
        can_log: str = "blf",
        queue_size: int = 100_000,
        unique: bool = False,
        wait: bool = False,
        text_rows: bool = False,
    ) -> None:
        """unique: a name already taken gets -2, -3, ... (default names, which two runs started in the
        same second share); otherwise it is an error. text_rows (with `wait`): row() makes the row's text
        itself (22 us), for a lockstep bench that records its rows while its BCU, in a process of its own,
        computes its answer (time it would spend polling); the row-text process then only writes it."""
        if text_rows and not wait:
            raise ValueError("text_rows: for a lockstep record (wait=True) only")
        self.out, self.partial = self._claim(Path(out_dir), unique)
        self.columns = tuple(columns)
        self.dropped = 0
        self._wait = wait
        self._batch = BATCH_WAITING if wait else BATCH
        self.rows = 0
        self.frames = 0
        self._queue: queue.Queue = queue.Queue(maxsize=max(1, queue_size // self._batch))
        self._rows: list[tuple[float, ...]] = []
        self._frames: list[can.Message] = []
        self._closed = False
        (self.partial / SIGNALS_CSV).write_text(",".join(self.columns) + "\n", encoding="utf-8")
        self._pack = struct.Struct(f"{len(self.columns)}d").pack
        self._text_rows = text_rows
        n = 0 if text_rows else len(self.columns)
        self._text = _start("-S", "-c", _ROW_TEXT, str(self.partial / SIGNALS_CSV), str(n))
        self._can_name = CAN_LOG[can_log]
        self._can = _start("-c", _CAN_LOG, _HIL_ROOT, str(self.partial / self._can_name))
        self._error: BaseException | None = None
        # lockstep: the two processes use only the CPU time the bench and its BCU leave, until they fall behind
        self._yielding = wait and _yield_cpu(self._text, self._can)
        self._limit = max(queue_size, self._batch)
        self._pipes = {_ROWS: _Pipe(self._text), _FRAMES: _Pipe(self._can)} if wait else {}
        self._behind = False  # data waits for a pipe (lockstep)
        self._thread: threading.Thread | None = None
        if not wait:
            self._thread = threading.Thread(target=self._write, name="hil-record", daemon=True)
            self._thread.start()

    @staticmethod
    def _claim(out: Path, unique: bool) -> tuple[Path, Path]:
        """Create <out>.partial/ exclusively (mkdir is atomic: of two runs, one wins), never reusing a
        directory another run is writing or a crashed one left for inspection."""
        for k in range(1, 1000):
            path = out if k == 1 else out.with_name(f"{out.name}-{k}")
            partial = path.with_name(path.name + ".partial")
            if path.exists() and not path.is_dir():
                raise RecordError(f"{path}: is a file, not a record directory (choose another --out)")
            if path.exists() and any(path.iterdir()):
                if unique:
                    continue
                raise RecordError(f"{path}: exists and is not empty (choose another --out)")
            try:
                partial.mkdir(parents=True)
            except FileExistsError:
                if unique:
                    continue
                raise RecordError(
                    f"{partial}: exists: a run is writing there, or one crashed there (look at it, "
                    "remove it, or choose another --out)"
                ) from None
            except OSError as e:
                raise RecordError(f"{partial}: cannot create: {e.strerror}") from None
            return path, partial
        raise RecordError(f"{out}: 999 records of this name already")

    # -- the loop's side: never blocks in realtime ---------------------------------------------------

    def row(self, values: tuple[float, ...]) -> None:
        rows = self._rows
        rows.append(",".join(map(repr, values)) + "\n" if self._text_rows else values)  # type: ignore[arg-type]
        if len(rows) >= self._batch:
            self._rows = []
            self._hand_over((_ROWS, rows))
        elif self._behind:  # lockstep: what a pipe did not take goes as soon as it does
            self._catch_up()

    def can(self, msg: can.Message) -> None:
        frames = self._frames
        frames.append(msg)
        if len(frames) >= self._batch:
            self._frames = []
            self._hand_over((_FRAMES, frames))

    def _hand_over(self, batch: tuple[int, list[Any]]) -> None:
        if self._wait:
            self._pipe_out(*batch)
            return
        try:
            self._queue.put_nowait(batch)
        except queue.Full:
            self.dropped += len(batch[1])

    def _pack_batch(self, kind: int, items: list[Any]) -> bytes:
        """A batch as its process reads it: rows as C doubles, frames as a pickled list of `fields` tuples."""
        if kind == _FRAMES:
            fields = canlog.fields
            return pickle.dumps([fields(m) for m in items], pickle.HIGHEST_PROTOCOL)
        if self._text_rows:
            return "".join(items).encode()
        pack = self._pack
        return b"".join([pack(*row) for row in items])

    def _pipe_out(self, kind: int, items: list[Any]) -> None:
        """Lockstep: the batch packed and written to its process's pipe, without blocking while at most
        _limit items wait for the two pipes; past that, waiting for them (the processes' CPU time back once
        neither has taken anything for STARVED_S: other work leaves them none)."""
        if self._error is not None:
            self.dropped += len(items)
            return
        pipes = self._pipes.values()
        try:
            self._pipes[kind].write(self._pack_batch(kind, items), len(items))
            while sum(p.items for p in pipes) > self._limit:
                ready = select.select([], [p.fd for p in pipes if p.items], [], STARVED_S if self._yielding else None)
                if not ready[1]:
                    self._take_cpu_back()
                for p in pipes:
                    p.flush()
        except OSError as e:  # the process has gone (a full disk); finish() reports its own error
            self._stopped(e)
            return
        self._behind = any(p.items for p in self._pipes.values())
        if kind == _FRAMES:
            self.frames += len(items)
        else:
            self.rows += len(items)

    def _catch_up(self) -> None:
        try:
            for pipe in self._pipes.values():
                pipe.flush()
        except OSError as e:
            self._stopped(e)
        self._behind = self._error is None and any(p.items for p in self._pipes.values())

    def _stopped(self, e: OSError) -> None:
        self._error = e
        self._behind = False
        log.error("record writer stopped: %s", e)

    # -- the writer thread -----------------------------------------------------------------------------

    def _write(self) -> None:
        get, stdin = self._queue.get, {_ROWS: self._text.stdin, _FRAMES: self._can.stdin}
        try:
            while True:
                batch = get()
                if batch is _STOP:
                    return
                kind, items = batch
                stdin[kind].write(self._pack_batch(kind, items))  # type: ignore[union-attr]
                if kind == _FRAMES:
                    self.frames += len(items)
                else:
                    self.rows += len(items)
        except BaseException as e:  # the loop must not die of a full disk; finish() reports it
            self._error = e
            log.error("record writer stopped: %s", e)
            while (batch := get()) is not _STOP:  # keep draining so the loop's puts never fill up and block
                self.dropped += len(batch[1])

    def _close(self) -> None:
        """Hand over what is pending (blocking: the run is over), stop the writer, close the files; a
        failure to write what the files still buffer (a full disk) is the record's error, once."""
        self._closed = True
        if self._yielding:  # what they have left to write is now all that runs
            self._take_cpu_back()
        for batch in ((_ROWS, self._rows), (_FRAMES, self._frames)):
            if batch[1]:
                if self._wait:
                    self._pipe_out(*batch)
                else:
                    self._queue.put(batch)
        self._rows, self._frames = [], []
        if self._thread is not None:
            self._queue.put(_STOP)
            self._thread.join()
        for pipe in self._pipes.values():
            if self._error is None:
                try:
                    pipe.finish()
                except OSError as e:
                    self._error = e
        text, frames = _end(self._text, "row-text"), _end(self._can, "CAN-log")
        self._error = text or frames or self._error

    # -- the end -------------------------------------------------------------------------------------

    def flush(self) -> Path:
        """Write out everything queued and close the files; returns signals.csv (still in .partial/),
        for what is computed from the whole record (a scenario's criteria) before finish()."""
        if not self._closed:
            self._close()
        if self._error is not None:
            raise RecordError(f"{self.partial}: writing the record failed: {self._error}")
        return self.partial / SIGNALS_CSV

    def begin(self, config: dict[str, Any], summary: dict[str, Any]) -> None:
        """The run starts: its configuration and a summary that says it has not finished, so a record
        left by a crash or a SIGKILL says what ran and that it did not end; finish() replaces both."""
        try:
            (self.partial / CONFIG_YAML).write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
            (self.partial / SUMMARY_JSON).write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        except OSError as e:
            raise RecordError(f"{self.partial}: writing the record failed: {e.strerror}") from None

    def finish(self, summary: dict[str, Any], config: dict[str, Any], timing: dict[str, Any]) -> Path:
        """Flush everything queued, write summary, config and timing, and publish the directory."""
        summary = {**summary, "dropped_records": self.dropped}
        stops = summary.pop(LEDGER_STOPS, None)
        failed: RecordError | None = None
        try:
            self.flush()
        except RecordError as e:
            failed = e  # the summary is still written (the record stays in .partial/, never published)
        try:
            if stops is not None:
                write_ledger(self.partial / LEDGER_CSV, stops)
            (self.partial / SUMMARY_JSON).write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
            (self.partial / CONFIG_YAML).write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
            (self.partial / TIMING_JSON).write_text(json.dumps(timing, indent=2) + "\n", encoding="utf-8")
        except OSError as e:
            # the first failure is the one to report: it names the file (a full disk fails these too)
            raise failed or RecordError(f"{self.partial}: writing the record failed: {e.strerror}") from None
        if failed is not None:
            raise failed
        if self.out.exists():
            self.out.rmdir()  # empty: checked at start
        self.partial.rename(self.out)
        return self.out

    def abandon(self) -> None:
        """The run failed: a record with nothing in it is removed, one with rows or frames is left in
        .partial/ for a look at what happened (never published as complete)."""
        if not self._closed:
            self._close()
        if self.rows or self.frames:
            log.warning("the run failed; what it recorded is in %s", self.partial)
        else:
            shutil.rmtree(self.partial, ignore_errors=True)

    @property
    def can_log_name(self) -> str:
        return self._can_name

    def _take_cpu_back(self) -> None:
        self._yielding = False
        for proc in (self._text, self._can):
            try:
                os.sched_setscheduler(proc.pid, os.SCHED_OTHER, os.sched_param(0))
            except OSError as e:  # gone already (its error is _end's to report)
                log.debug("record process %d keeps SCHED_IDLE: %s", proc.pid, e)


# A lockstep bench and its spawned BCU answer each other within tens of us, each sleeping in between. A record
# process formatting a batch (25 ms of CPU for the rows of 1024 cycles) at normal priority holds its CPU past
# their wake-ups, so the two take turns on the other CPU: measured on 2 CPUs, UDDS cross-process 34.5-38.9x
# with the processes at normal priority, 41.3-42.9x at SCHED_IDLE, which a waking process always preempts,
# and 44.9-50.5x with the lockstep poll as well (BcuConfig.spin_s, which gains nothing beside them at normal
# priority). Only where the bench may take that back (root, CAP_SYS_NICE or RLIMIT_NICE: leaving SCHED_IDLE is
# privileged). The loop waits for them while more than queue_size items wait for their pipes, which gives them
# the CPUs; if that wait lasts STARVED_S (other work takes the CPUs), and for the last of their work, they get
# their full share.
CAP_SYS_NICE = 23
STARVED_S = 1.0


def _may_take_back() -> bool:
    try:
        import resource  # POSIX only

        soft = resource.getrlimit(resource.RLIMIT_NICE)[0]
        if soft == resource.RLIM_INFINITY or soft >= 20:  # 20 - soft is the lowest nice value allowed
            return True
        with open("/proc/self/status", encoding="ascii") as f:
            caps = next(line for line in f if line.startswith("CapEff:"))
        return bool(int(caps.split()[1], 16) >> CAP_SYS_NICE & 1)
    except (ImportError, OSError, StopIteration, ValueError, AttributeError):
        return False


def _yield_cpu(*procs: subprocess.Popen[bytes]) -> bool:
    """The record's processes at SCHED_IDLE, where the bench may take that back; whether they are."""
    if not hasattr(os, "SCHED_IDLE") or not _may_take_back():
        return False
    try:
        for proc in procs:
            os.sched_setscheduler(proc.pid, os.SCHED_IDLE, os.sched_param(0))
    except OSError as e:  # one gone at once: its error is _end's to report
        log.debug("record processes at normal priority: %s", e)
        return False
    return True


def _start(*args: str) -> subprocess.Popen[bytes]:
    """One of a record's processes: this Python, isolated (-I), fed through its stdin, its errors on stderr."""
    return subprocess.Popen(
        [sys.executable, "-I", *args], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )


def _end(proc: subprocess.Popen[bytes], what: str) -> OSError | None:
    """End of input for a record's process (`what` it makes); what it could not write, if anything (its own
    error rather than the broken pipe the writer thread saw)."""
    try:
        proc.stdin.close()  # type: ignore[union-attr]
    except OSError:
        pass
    try:
        proc.wait(CHILD_WAIT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return OSError(f"the {what} process did not finish in {CHILD_WAIT_S:g} s")
    with proc.stderr:  # type: ignore[union-attr]
        err = proc.stderr.read()  # type: ignore[union-attr]  # a line or two: it cannot fill the pipe
    if proc.returncode != 0:
        return OSError(err.decode(errors="replace").strip() or f"the {what} process exited {proc.returncode}")
    return None


def read_signal_arrays(path: str | os.PathLike[str], max_rows: int | None = None) -> dict[str, np.ndarray]:
    """signals.csv as numpy columns (numpy's C parser: a full UDDS record in well under a second); its first
    max_rows rows only, if given (a long-running daemon's record past its scenario is not read)."""
    with open(path, encoding="utf-8") as f, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # a record with no rows yet is no warning, just empty
        header = f.readline().strip().split(",")
        data = np.loadtxt(f, delimiter=",", ndmin=2, max_rows=max_rows)
    if data.size == 0:
        return {name: np.empty(0) for name in header}
    return {name: data[:, k] for k, name in enumerate(header)}


def read_signals(path: str | os.PathLike[str]) -> dict[str, list[float]]:
    """signals.csv as columns of plain floats (for tests and tools); every value exactly as recorded."""
    return {name: column.tolist() for name, column in read_signal_arrays(path).items()}


def write_ledger(path: str | os.PathLike[str], stops: Sequence[dict[str, float]]) -> None:
    """The stops' ledger rows as CSV (hil.ledger's columns; a header only for a run without stops)."""
    from hil.ledger import stop_columns

    columns = stop_columns()
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(",".join(columns) + "\n")
        for row in stops:
            f.write(",".join(repr(float(row[c])) if c != "stop" else str(int(row[c])) for c in columns) + "\n")
