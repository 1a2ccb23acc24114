"""Input supervision without a bus: time is what the test says it is."""

from __future__ import annotations

import logging

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.io.can.codec import Codec
from hil.io.can.supervision import Fault, Supervisor

CODEC = Codec()
CYCLE = 0.01  # BENCH_Sensor's GenMsgCycleTime


def sup(**kw) -> Supervisor:
    return Supervisor([CODEC.spec("BENCH_Sensor")], "TEST", **kw)


def feed(s: Supervisor, start_cycle: int, n: int, counter0: int = 0, step: int = 1) -> list[bool]:
    used = []
    for k in range(n):
        t = (start_cycle + k) * CYCLE
        used.append(s.frame_ok(t, "BENCH_Sensor", (counter0 + k * step) % 16))
        s.poll(t)
    return used


def test_waiting_for_the_first_frame_is_faulted_but_not_an_episode():
    s = sup()
    s.poll(1.0)
    assert not s.healthy and s.faults == Fault.TIMEOUT
    assert s.counts()["episodes"] == 0 and s.counts()["timeout"] == 0
    feed(s, 100, 1)
    assert not s.healthy  # one good frame is not enough
    feed(s, 101, 1, counter0=1)
    assert s.healthy  # recovery_frames = 2


def test_timeout_after_five_cycles_and_recovery(caplog):
    s = sup()
    feed(s, 0, 10)
    assert s.healthy
    last = 9 * CYCLE
    s.poll(last + 5 * CYCLE - 1e-9)  # just inside the timeout: still fresh
    assert s.healthy
    with caplog.at_level(logging.WARNING):
        s.poll(last + 5 * CYCLE + 1e-6)
        s.poll(last + 20 * CYCLE)  # the same episode: logged once
    assert s.faults == Fault.TIMEOUT and s.counts()["timeout"] == 1 and s.counts()["episodes"] == 1
    assert len([r for r in caplog.records if "faulted" in r.message]) == 1
    feed(s, 30, 2, counter0=10)
    assert s.healthy


def test_isolated_counter_repeats_are_tolerated_a_frozen_counter_is_not():
    s = sup(max_repeats=2)
    feed(s, 0, 5)
    assert s.frame_ok(5 * CYCLE, "BENCH_Sensor", 4) is False  # a repeat is not used...
    assert s.healthy  # ...but one is not a fault
    assert s.frame_ok(6 * CYCLE, "BENCH_Sensor", 5) is True
    for k in range(3):  # counter 5 three more times: the sender's application froze
        s.frame_ok((7 + k) * CYCLE, "BENCH_Sensor", 5)
    assert s.faults == Fault.STALE and s.counts()["stale"] == 1 and s.counts()["counter"] == 0
    feed(s, 10, 2, counter0=6)
    assert s.healthy


def test_counter_jump_beyond_max_delta_is_a_fault_small_losses_are_not():
    s = sup(max_counter_delta=5)
    feed(s, 0, 3)
    assert s.frame_ok(3 * CYCLE, "BENCH_Sensor", 7)  # 2 -> 7: four frames lost, accepted
    assert s.healthy
    assert not s.frame_ok(4 * CYCLE, "BENCH_Sensor", 14)  # 7 -> 14: a jump of 7
    assert s.faults == Fault.COUNTER


@pytest.mark.parametrize("kind, fault", [("crc", Fault.CRC), ("dlc", Fault.DLC)])
def test_bad_frames_fault_until_good_frames_return(kind, fault):
    s = sup()
    feed(s, 0, 3)
    s.frame_bad(3 * CYCLE, "BENCH_Sensor", kind)
    assert s.faults == fault and s.counts()[kind] == 1 and s.counts()["episodes"] == 1
    feed(s, 4, 1, counter0=3)
    assert not s.healthy
    feed(s, 5, 1, counter0=4)
    assert s.healthy


def test_invalid_values_fault():
    s = sup()
    feed(s, 0, 3)
    assert not s.frame_ok(3 * CYCLE, "BENCH_Sensor", 3, valid=False)
    assert s.faults == Fault.INVALID


def test_bad_settings_are_rejected():
    with pytest.raises(ValueError):
        sup(timeout_cycles=1)
    with pytest.raises(ValueError):
        sup(max_counter_delta=16)


def test_a_frozen_counter_stays_faulted_however_long_it_goes_on():
    # the matrix case sensor_frame_frozen: once the timeout had passed since the last good frame, the frozen
    # frame used to count as fresh again, so the BCU left fail-safe every ~60 ms with a hung sender
    s = sup()
    feed(s, 0, 5)  # healthy, last counter 4
    used = feed(s, 5, 200, counter0=4, step=0)  # the sender's application hangs for 2 s
    assert not any(used) and not s.healthy and s.faults & Fault.STALE
    assert s.counts()["episodes"] == 1
    # every frame beyond the tolerated repeats is one stale frame, none a counter (E2E) error
    assert s.counts()["stale"] == 200 - s.max_repeats and s.counts()["counter"] == 0
    assert feed(s, 205, 2, counter0=5) == [True, True] and s.healthy  # it comes back: two new counters


_EVENT = st.one_of(
    st.tuples(st.just("ok"), st.integers(0, 3), st.integers(0, 15) | st.none(), st.booleans(), st.floats(0, 0.05)),
    st.tuples(st.just("bad"), st.integers(0, 3), st.sampled_from(["crc", "dlc"]), st.just(True), st.floats(0, 0.05)),
    st.tuples(st.just("poll"), st.just(0), st.none(), st.just(True), st.floats(0, 0.2)),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(_EVENT, max_size=60))
def test_what_the_supervisor_keeps_for_speed_is_what_its_inputs_say(events):
    """healthy (an attribute kept up to date), faults and active_faults() (on the flags' bits) are what
    the inputs' own faults make of them, after any sequence of frames, bad frames and polls."""
    specs = [CODEC.spec(n) for n in ("BENCH_Sensor", "BENCH_Vehicle", "BENCH_Motor", "BENCH_Battery")]
    s = Supervisor(specs, "T")
    now = 0.0
    for kind, i, counter, valid, dt in events:
        now += dt
        name = specs[i].name
        if kind == "ok":
            s.frame_ok(now, name, counter, valid)
        elif kind == "bad":
            s.frame_bad(now, name, counter)
        else:
            s.poll(now)
        faults = [st.fault for st in s.inputs.values()]
        assert s.healthy is all(f == Fault.NONE for f in faults)
        union = Fault.NONE
        for f in faults:
            union |= f
        assert s.faults == union
        assert s.active_faults() == frozenset(str(k.name).lower() for k in Fault if k and k in union)
        assert s.counts()["episodes"] == s.episodes == sum(st.episodes for st in s.inputs.values())
