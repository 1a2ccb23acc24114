"""CanPort.receive's lockstep poll (spin_s): a frame that comes while it polls, or after it, is taken, and
the timeout stays the whole wait; on python-can's virtual bus, the sender on a thread of its own."""

from __future__ import annotations

import threading
import time
from itertools import count

import can
import pytest

from hil.io.can.codec import Codec
from hil.io.can.port import CanPort

CODEC = Codec()
_channels = count()


@pytest.fixture
def pair():
    channel = f"test-spin-{next(_channels)}"
    tx = CanPort(can.Bus(interface="virtual", channel=channel), CODEC, (), "TX")
    rx = CanPort(can.Bus(interface="virtual", channel=channel), CODEC, ["BENCH_Sensor"], "RX")
    yield tx, rx
    tx.close()
    rx.close()


def send_later(tx: CanPort, delay_s: float, bar: float) -> threading.Timer:
    timer = threading.Timer(delay_s, tx.send_fields, ("BENCH_Sensor", {"master_cylinder_bar": bar}))
    timer.start()
    return timer


@pytest.mark.parametrize(
    ("spin_s", "delay_s"),
    [(0.5, 0.01), (0.002, 0.05)],  # comes while it polls; comes after, while it blocks
    ids=["during-the-poll", "after-the-poll"],
)
def test_a_frame_that_comes_during_or_after_the_poll_is_taken(pair, spin_s, delay_s):
    tx, rx = pair
    timer = send_later(tx, delay_s, 12.5)
    got = rx.receive(0.0, timeout_s=2.0, until="BENCH_Sensor", spin_s=spin_s)
    timer.join()
    assert [d.values["MasterCylPressure"] for d in got] == [pytest.approx(12.5, abs=0.1)]
    assert rx.arrivals["BENCH_Sensor"] == 1


@pytest.mark.parametrize("spin_s", [0.02, 1.0])  # shorter than the timeout, and longer
def test_the_timeout_is_the_whole_wait_poll_included(pair, spin_s):
    _, rx = pair
    t0 = time.monotonic()
    got = rx.receive(0.0, timeout_s=0.05, until="BENCH_Sensor", spin_s=spin_s)
    waited = time.monotonic() - t0
    assert got == [] and rx.arrivals == {}
    assert waited >= 0.05  # not cut short by the poll
    if spin_s > 0.05:
        assert waited < spin_s  # the poll stopped at the timeout (0.05 s), not at its own end


def test_frames_already_waiting_are_all_taken_up_to_the_cycles_frame(pair):
    tx, rx = pair
    for bar in (1.0, 2.0, 3.0):
        tx.send_fields("BENCH_Sensor", {"master_cylinder_bar": bar})
    got = rx.receive(0.0, timeout_s=1.0, spin_s=0.01)  # no `until`: everything waiting
    assert [round(d.values["MasterCylPressure"]) for d in got] == [1, 2, 3]
