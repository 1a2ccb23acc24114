"""The lockstep loops' collector (hil/runtime/loop.py): lazier inside, the process's own again after, also
when two runs' loops overlap in one process (a Dask worker with threads)."""

from __future__ import annotations

import gc
import threading

from hil.runtime.loop import LOCKSTEP_GC_THRESHOLD, lockstep_collector


def test_inside_it_is_lazier_and_after_it_is_as_before():
    before = gc.get_threshold()
    with lockstep_collector():
        assert gc.get_threshold() == LOCKSTEP_GC_THRESHOLD
        assert gc.get_freeze_count() > 0  # the start-up's objects are never scanned again
    assert gc.get_threshold() == before and gc.get_freeze_count() == 0


def test_overlapping_loops_restore_the_process_s_own_once_the_last_has_left():
    before = gc.get_threshold()
    inside, leave = threading.Event(), threading.Event()

    def other_run() -> None:
        with lockstep_collector():
            inside.set()
            leave.wait(10.0)

    t = threading.Thread(target=other_run)
    with lockstep_collector():
        t.start()
        assert inside.wait(10.0)
    assert gc.get_threshold() == LOCKSTEP_GC_THRESHOLD  # the other run is still inside
    leave.set()
    t.join(10.0)
    assert gc.get_threshold() == before and gc.get_freeze_count() == 0
