"""The run record: complete on a clean stop, never blocking the loop, counting what it drops."""

from __future__ import annotations

import json
import os
import signal
import struct
import subprocess
import sys
import textwrap
import threading
import time

import can
import pytest
import yaml

from hil.io.record.writer import BATCH_WAITING, RecordError, RunRecorder, read_signals

PIPE_ROWS = 3 * 65536 // 8  # 1-column rows (8 bytes packed) well beyond a pipe's 64 KiB


def hold_row_text(rec: RunRecorder) -> threading.Timer:
    """Stop the record's row-text process (a writer that cannot keep up: a slow disk) until the returned
    timer, started by the caller, continues it: once the pipe to it is full the writer thread waits."""
    os.kill(rec._text.pid, signal.SIGSTOP)
    return threading.Timer(0.5, os.kill, (rec._text.pid, signal.SIGCONT))


@pytest.mark.parametrize("fmt", ["blf", "log"])
def test_clean_finish_writes_every_part_and_publishes_the_directory(tmp_path, fmt):
    out = tmp_path / "run"
    rec = RunRecorder(out, ("t_s", "speed_kmh"), fmt, 1000)
    assert rec.partial.exists() and not out.exists()  # a run in progress never looks complete
    for k in range(500):
        rec.row((k * 0.01, 0.1 * k))
        rec.can(
            can.Message(timestamp=k * 0.01, arbitration_id=0xB0, is_extended_id=False, data=bytes([k % 256, 1, 2, 3]))
        )
    rec.finish({"verdict": "pass"}, {"a": 1}, {"steps": 500})
    assert out.exists() and not rec.partial.exists()
    sig = read_signals(out / "signals.csv")
    assert sig["t_s"][-1] == pytest.approx(4.99) and len(sig["speed_kmh"]) == 500
    frames = list(can.LogReader(str(out / rec.can_log_name)))
    assert len(frames) == 500 and frames[7].data[0] == 7 and frames[7].arbitration_id == 0xB0
    assert frames[10].timestamp == pytest.approx(0.1, abs=1e-6)
    assert json.loads((out / "summary.json").read_text()) == {"verdict": "pass", "dropped_records": 0}
    assert yaml.safe_load((out / "config.yaml").read_text()) == {"a": 1}


def test_a_full_queue_drops_and_counts_instead_of_blocking(tmp_path):
    rec = RunRecorder(tmp_path / "run", ("t_s",), "blf", 100)
    resume = hold_row_text(rec)
    t0 = time.perf_counter()
    for k in range(PIPE_ROWS):
        rec.row((float(k),))
    assert time.perf_counter() - t0 < 0.4  # never waited for the writer (held for 0.5 s)
    resume.start()
    rec.finish({}, {}, {})
    rows = len(read_signals(tmp_path / "run" / "signals.csv")["t_s"])
    assert rec.dropped > 0 and rows + rec.dropped == PIPE_ROWS
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["dropped_records"] == rec.dropped


def test_a_lockstep_recorder_waits_for_its_writer_and_loses_nothing(tmp_path):
    """A lockstep run has no clock to keep: with the queue full it waits (a compiled lockstep UDDS ran
    at 72x real time and dropped 177 344 rows before it did)."""
    rec = RunRecorder(tmp_path / "run", ("t_s",), "blf", 100, wait=True)
    resume = hold_row_text(rec)
    resume.start()  # from its own thread: this one waits
    t0 = time.perf_counter()
    for k in range(PIPE_ROWS):
        rec.row((float(k),))
    rec.finish({}, {}, {})
    assert time.perf_counter() - t0 > 0.4  # it did wait
    t = read_signals(tmp_path / "run" / "signals.csv")["t_s"]
    assert rec.dropped == 0 and list(t) == [float(k) for k in range(PIPE_ROWS)]


@pytest.mark.parametrize(
    "kind", [{}, {"wait": True}, {"wait": True, "text_rows": True}], ids=["realtime", "lockstep", "text-rows"]
)
def test_rows_are_written_as_their_floats_exact_repr(tmp_path, kind):
    """The rows' text comes from another process, through the floats' bytes, or made by row() itself
    (text_rows): every value is written as Python's repr of it, whatever it is."""
    values = (0.1, -0.0, 1e-300, 5e-324, 1e16, 123456789.125, float("inf"), float("-inf"), float("nan"), 2.0 / 3.0)
    rec = RunRecorder(tmp_path / "run", [f"c{k}" for k in range(len(values))], "log", **kind)
    rec.row(values)
    rec.row(tuple(-v for v in values))
    out = rec.flush()
    lines = out.read_text().splitlines()
    assert lines[1:] == [",".join(repr(v) for v in row) for row in (values, tuple(-v for v in values))]
    rec.finish({}, {}, {})


@pytest.mark.parametrize("text_rows", [False, True])
def test_a_killed_bench_leaves_the_rows_it_handed_over(tmp_path, text_rows):
    """SIGKILL ends the bench at once; the row-text process, left with the pipe's end, writes out every
    row it was handed before it goes: each whole batch, which a lockstep loop writes to the pipe itself
    (1500 rows, of 16 bytes as C doubles or about 24 as text: all of them fit in it)."""
    bench = textwrap.dedent(f"""
        import os, signal, time
        from hil.io.record.writer import RunRecorder
        rec = RunRecorder({str(tmp_path / "run")!r}, ("t_s", "v"), "log", wait=True, text_rows={text_rows})
        for k in range(1500):
            rec.row((k * 0.01, k / 3.0))
        time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", bench], capture_output=True, text=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    partial = tmp_path / "run.partial" / "signals.csv"
    whole = 1500 // BATCH_WAITING * BATCH_WAITING
    for _ in range(100):  # the row-text process finishes on its own, after its parent
        lines = partial.read_text().splitlines()
        if len(lines) == 1 + whole:
            break
        time.sleep(0.05)
    assert len(lines) == 1 + whole
    assert lines[-1] == f"{(whole - 1) * 0.01!r},{(whole - 1) / 3.0!r}"


def test_abandon_leaves_nothing_of_an_empty_record_and_a_used_directory_is_refused(tmp_path):
    rec = RunRecorder(tmp_path / "run", ("t_s",))
    rec.abandon()
    assert not (tmp_path / "run").exists() and not (tmp_path / "run.partial").exists()
    rec = RunRecorder(tmp_path / "crashed", ("t_s",))
    rec.row((1.0,))
    rec.abandon()  # what a failed run recorded stays, unpublished, for a look at what happened
    assert (tmp_path / "crashed.partial" / "signals.csv").read_text() == "t_s\n1.0\n"
    assert not (tmp_path / "crashed").exists()
    used = tmp_path / "used"
    used.mkdir()
    (used / "x").write_text("keep me")
    with pytest.raises(RecordError, match="not empty"):
        RunRecorder(used, ("t_s",))
    assert (used / "x").read_text() == "keep me"


def test_a_partial_directory_is_never_taken_over(tmp_path):
    """Another run writing there, or a crashed one left for inspection: either way it is not ours."""
    live = RunRecorder(tmp_path / "run", ("t_s",))
    with pytest.raises(RecordError, match=r"run\.partial: exists"):
        RunRecorder(tmp_path / "run", ("t_s",))
    live.row((1.0,))
    assert live.finish({}, {}, {}) == tmp_path / "run"
    assert (tmp_path / "run" / "signals.csv").read_text() == "t_s\n1.0\n"
    (tmp_path / "afile").write_text("")
    with pytest.raises(RecordError, match="is a file"):
        RunRecorder(tmp_path / "afile", ("t_s",))


def test_unique_names_take_the_next_free_suffix(tmp_path):
    first = RunRecorder(tmp_path / "udds-20261214-101010", ("t_s",), unique=True)
    second = RunRecorder(tmp_path / "udds-20261214-101010", ("t_s",), unique=True)  # the same second
    assert second.out.name == "udds-20261214-101010-2"
    first.finish({}, {}, {})
    third = RunRecorder(tmp_path / "udds-20261214-101010", ("t_s",), unique=True)
    assert third.out.name == "udds-20261214-101010-3"
    for rec in (second, third):
        rec.finish({}, {}, {})
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"udds-20261214-101010{s}" for s in ("", "-2", "-3")]


@pytest.mark.parametrize("fmt", ["blf", "log"])
def test_a_killed_bench_leaves_a_whole_can_log_of_the_frames_it_handed_over(tmp_path, fmt):
    """The CAN log is written by a process of its own too: after a SIGKILL of the bench it closes the log
    (BLF's last container and its header with the object count), and every frame handed over is in it
    (1500 frames: all of them fit in the pipe)."""
    bench = textwrap.dedent(f"""
        import os, signal, time
        import can
        from hil.io.record.writer import RunRecorder
        rec = RunRecorder({str(tmp_path / "run")!r}, ("t_s",), {fmt!r}, wait=True)
        for k in range(1500):
            rec.can(can.Message(timestamp=k * 0.01, arbitration_id=0xB0, is_extended_id=False, data=bytes([k % 256])))
        time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", bench], capture_output=True, text=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    log = tmp_path / "run.partial" / ("can." + fmt)
    frames: list[can.Message] = []
    for _ in range(100):  # the CAN-log process finishes on its own, after its parent
        try:
            frames = list(can.LogReader(str(log)))
        except Exception:  # noqa: BLE001 -- not closed yet: a BLF without its header
            frames = []
        if len(frames) == 1500 // BATCH_WAITING * BATCH_WAITING:
            break
        time.sleep(0.05)
    whole = 1500 // BATCH_WAITING * BATCH_WAITING
    assert len(frames) == whole
    last = whole - 1
    assert frames[-1].data[0] == last % 256 and frames[-1].timestamp == pytest.approx(last * 0.01, abs=1e-6)


@pytest.fixture
def full_disk(tmp_path):
    """A 64 KiB tmpfs: a real file system that fills up (needs root, as CI has)."""
    mount = tmp_path / "small"
    mount.mkdir()
    if (
        subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)], capture_output=True).returncode
        != 0
    ):
        pytest.skip("cannot mount a tmpfs here (needs root)")
    yield mount
    subprocess.run(["umount", str(mount)], check=True)


def test_a_full_disk_is_a_record_error_and_the_partial_record_stays(full_disk):
    rec = RunRecorder(full_disk / "run", ("t_s", "speed_kmh"), "log")
    for k in range(20_000):  # about 600 kB of rows
        rec.row((k * 0.01, 1.0 / 3.0))
    with pytest.raises(RecordError, match="writing the record failed.*No space left"):
        rec.finish({"verdict": "pass"}, {}, {})
    assert (full_disk / "run.partial" / "signals.csv").exists()
    assert not (full_disk / "run").exists()  # never published as complete


def test_a_can_log_that_fills_the_disk_is_a_record_error(full_disk):
    """The CAN-log process's own error, not the broken pipe its parent's thread saw."""
    rec = RunRecorder(full_disk / "run", ("t_s",), "log")
    for k in range(20_000):  # about 700 kB of candump lines
        rec.can(can.Message(timestamp=k * 0.01, arbitration_id=0xB0, is_extended_id=False, data=bytes(8)))
    with pytest.raises(RecordError, match="can.log: No space left"):
        rec.finish({"verdict": "pass"}, {}, {})


def policy(proc: subprocess.Popen) -> int:
    return os.sched_getscheduler(proc.pid) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)


@pytest.mark.skipif(os.geteuid() != 0, reason="leaving SCHED_IDLE needs root or CAP_SYS_NICE")
def test_a_lockstep_records_processes_yield_the_cpu_and_a_realtime_ones_do_not(tmp_path):
    lockstep = RunRecorder(tmp_path / "lockstep", ("t_s",), "log", wait=True)
    realtime = RunRecorder(tmp_path / "realtime", ("t_s",), "log")
    try:
        assert [policy(p) for p in (lockstep._text, lockstep._can)] == [os.SCHED_IDLE] * 2
        assert [policy(p) for p in (realtime._text, realtime._can)] == [os.SCHED_OTHER] * 2
    finally:
        lockstep.finish({}, {}, {})
        realtime.finish({}, {}, {})


@pytest.mark.skipif(os.geteuid() != 0, reason="leaving SCHED_IDLE needs root or CAP_SYS_NICE")
def test_a_lockstep_records_processes_left_no_cpu_get_their_share_and_lose_nothing(tmp_path):
    """Other work taking the CPUs starves SCHED_IDLE processes: here the row-text process is stopped, so
    the loop's queue stays full for STARVED_S; then both get normal priority, and every row is written."""
    rec = RunRecorder(tmp_path / "run", ("t_s",), "log", 100, wait=True)
    os.kill(rec._text.pid, signal.SIGSTOP)
    seen: list[list[int]] = []

    def resume() -> None:  # once the loop has waited STARVED_S and taken the CPU back, or after 10 s
        end = time.monotonic() + 10.0
        while time.monotonic() < end and policy(rec._text) == os.SCHED_IDLE:
            time.sleep(0.05)
        seen.append([policy(p) for p in (rec._text, rec._can)])
        os.kill(rec._text.pid, signal.SIGCONT)

    watcher = threading.Thread(target=resume)
    watcher.start()
    for k in range(PIPE_ROWS):
        rec.row((float(k),))
    rec.finish({}, {}, {})
    watcher.join()
    assert seen == [[os.SCHED_OTHER, os.SCHED_OTHER]]
    t = read_signals(tmp_path / "run" / "signals.csv")["t_s"]
    assert rec.dropped == 0 and list(t) == [float(k) for k in range(PIPE_ROWS)]


def test_lockstep_rows_that_waited_for_a_full_pipe_go_on_while_the_loop_runs(tmp_path):
    """A lockstep loop writes its batches to the pipe itself: what the pipe could not take (its process was
    stopped) goes as soon as it can, at the loop's next rows, not only with the next batch or at the end."""
    rec = RunRecorder(tmp_path / "run", ("t_s",), "log", wait=True)
    os.kill(rec._text.pid, signal.SIGSTOP)
    handed = PIPE_ROWS // BATCH_WAITING * BATCH_WAITING  # 8-byte rows: three pipes' worth
    for k in range(handed):
        rec.row((float(k),))
    os.kill(rec._text.pid, signal.SIGCONT)
    csv = tmp_path / "run.partial" / "signals.csv"
    end = time.monotonic() + 30.0
    k = handed
    while len(csv.read_text().splitlines()) < 1 + handed and time.monotonic() < end:
        rec.row((float(k),))  # fewer than a batch: no new hand-over
        k += 1
        time.sleep(0.01)
    assert k - handed < BATCH_WAITING
    assert len(csv.read_text().splitlines()) >= 1 + handed
    rec.finish({}, {}, {})
    assert read_signals(tmp_path / "run" / "signals.csv")["t_s"] == [float(j) for j in range(k)]


def test_text_rows_are_for_a_lockstep_record_only(tmp_path):
    with pytest.raises(ValueError, match="text_rows"):
        RunRecorder(tmp_path / "run", ("t_s",), text_rows=True)
    assert not (tmp_path / "run.partial").exists()


def test_a_row_cut_short_is_reported_and_the_whole_ones_kept(tmp_path):
    """A pipe left as a bench killed in mid-write leaves it (text rows, and C doubles): the row-text process
    writes the whole rows, and the torn one is the record's error, named."""
    rec = RunRecorder(tmp_path / "text", ("t_s", "v"), "log", wait=True, text_rows=True)
    doubles = RunRecorder(tmp_path / "doubles", ("t_s", "v"), "log", wait=True)
    for r, torn in (
        (rec, b"1.0,2.0\n3.0,4"),
        (doubles, struct.pack("2d", 1.0, 2.0) + struct.pack("2d", 3.0, 4.0)[:11]),
    ):
        assert r._text.stdin is not None
        os.write(r._text.stdin.fileno(), torn)  # as a bench killed in mid-write leaves the pipe
        with pytest.raises(RecordError, match="the last row came torn"):
            r.flush()
        assert (r.partial / "signals.csv").read_text() == "t_s,v\n1.0,2.0\n"
        r.abandon()
