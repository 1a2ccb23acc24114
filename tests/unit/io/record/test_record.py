"""The run record: complete on a clean stop, never blocking the loop, counting what it drops."""

from __future__ import annotations

import json
import subprocess
import time

import can
import pytest
import yaml

from hil.io.record.writer import RecordError, RunRecorder, read_signals


class SlowRepr(float):
    """A value whose formatting takes a while: holds the writer thread so the queue fills."""

    def __repr__(self) -> str:
        time.sleep(0.5)
        return float.__repr__(self)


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
    rec.row((SlowRepr(0.0),))
    time.sleep(0.05)  # the writer is now formatting the slow row
    t0 = time.perf_counter()
    for k in range(1000):
        rec.row((float(k),))
    assert time.perf_counter() - t0 < 0.4  # never waited for the writer (it sleeps 0.5 s)
    rec.finish({}, {}, {})
    rows = len(read_signals(tmp_path / "run" / "signals.csv")["t_s"])
    assert rec.dropped > 0 and rows + rec.dropped == 1001
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["dropped_records"] == rec.dropped


def test_a_lockstep_recorder_waits_for_its_writer_and_loses_nothing(tmp_path):
    """A lockstep run has no clock to keep: with the queue full it waits (a compiled lockstep UDDS ran
    at 72x real time and dropped 177 344 rows before it did)."""
    rec = RunRecorder(tmp_path / "run", ("t_s",), "blf", 100, wait=True)
    rec.row((SlowRepr(0.0),))
    time.sleep(0.05)  # the writer is now formatting the slow row
    for k in range(1000):
        rec.row((float(k),))
    rec.finish({}, {}, {})
    t = read_signals(tmp_path / "run" / "signals.csv")["t_s"]
    assert rec.dropped == 0 and len(t) == 1001 and list(t[1:]) == [float(k) for k in range(1000)]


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
