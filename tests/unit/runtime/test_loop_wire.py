"""When the realtime loop puts a CAN cycle's frames on the wire (hil/runtime/loop.py, run_realtime): written
ahead from the previous steps' values, sent one after another from the cycle's deadline, each on its own time,
before anything else of the cycle, in CAN-id order; the record gets them after. Only the order of events and their
relation to the loop's own deadlines are checked, never how long anything took: machines are shared."""

from __future__ import annotations

import threading
import time

import pytest

from hil.io.can.bus import BusSettings, open_bus
from hil.io.files.schedule import load_schedule
from hil.runtime import links, loop
from hil.runtime.bench import BenchCore

CYCLES = 12


@pytest.fixture
def traced(car10, bench_cfg, codec, monkeypatch):
    """A realtime run of CYCLES CAN cycles on a fresh virtual channel, no BCU, every event in one log:
    ("encode", name), ("wire", frame id, time), ("read",), ("step", k), ("tap", frame id), ("row",); and
    the run's Ticker, for its deadlines."""
    port = links.bench_port(links.embedded_settings(), codec, bench_cfg.bcu.timeout_cycles)
    core = BenchCore(car10, bench_cfg, port, load_schedule("udds"), 60.0)
    events: list[tuple] = []
    tickers: list[loop.Ticker] = []

    class Traced(loop.Ticker):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            tickers.append(self)

    monkeypatch.setattr(loop, "Ticker", Traced)
    bus_send, send_fields, read, step = port.bus.send, port.send_fields, core.read, core.step

    def on_wire(msg, timeout=None):
        events.append(("wire", msg.arbitration_id, time.monotonic()))
        bus_send(msg, timeout)

    def encode(name, fields, counter=None, timestamp=0.0):
        events.append(("encode", name))
        return send_fields(name, fields, counter, timestamp)

    def traced_read(*args, **kwargs):
        events.append(("read",))
        return read(*args, **kwargs)

    def traced_step():
        events.append(("step", core.k))
        step()

    monkeypatch.setattr(port.bus, "send", on_wire)
    monkeypatch.setattr(port, "send_fields", encode)
    monkeypatch.setattr(core, "read", traced_read)
    monkeypatch.setattr(core, "step", traced_step)
    port.tap = lambda msg: events.append(("tap", msg.arbitration_id))
    timing = loop.run_realtime(
        core, CYCLES * core.steps_per_cycle, bench_cfg.realtime, lambda row: events.append(("row",)), 10
    )
    yield core, timing, events, tickers[-1]
    port.close()


def _cycles(events, n):
    """The log cut at each cycle's first plant step: [events up to cycle 0's first step, cycle 0's, ...]."""
    cuts = [i for i, e in enumerate(events) if e[0] == "step" and e[1] % n == 0]
    return [events[a:b] for a, b in zip([0, *cuts], [*cuts, len(events)])]


def test_a_cycles_frames_go_out_one_after_another_from_its_deadline_before_its_read_and_steps(traced):
    core, timing, events, ticker = traced
    n = core.steps_per_cycle
    assert timing.cycles == CYCLES and timing.steps == CYCLES * n
    parts = _cycles(events, n)
    assert len(parts) == CYCLES + 1
    for c, part in enumerate(parts[:-1]):  # the events before cycle c's first step: its frames
        kinds = [e[0] for e in part]
        wire = [i for i, kind in enumerate(kinds) if kind == "wire"]
        assert wire, c
        # written ahead (encoded, tapped into the loop's hold) ... then on the wire, one after another,
        # nothing in between; then the BCU's frames are read, then the cycle's steps
        first, last = wire[0], wire[-1]
        assert wire == list(range(first, last + 1)), (c, kinds)
        assert "encode" in kinds[:first] and "encode" not in kinds[first:], (c, kinds)
        assert kinds[last + 1 :] == ["read"], (c, kinds)
        # each on its own time: the i-th never before the cycle's deadline (its first plant step's) + i spacings
        deadline = ticker.start + c * n * ticker.period_s
        for i, e in enumerate(part[first : last + 1]):
            assert e[2] >= deadline + i * loop.FRAME_SPACING_S, (c, i)


def test_a_cycles_frames_leave_in_can_id_order_each_at_the_same_place_in_every_cycle(traced, codec):
    """As arbitration sends frames queued together: lowest id first, so the sensor frame leads every cycle
    and the 20 ms frames, due every other cycle, come after the ones due in every cycle."""
    core, _, events, _ = traced
    parts = _cycles(events, core.steps_per_cycle)
    places: dict[int, set[int]] = {}
    for c, part in enumerate(parts[:-1]):
        written = [codec.spec(e[1]).frame_id for e in part if e[0] == "encode"]
        wire = [e[1] for e in part if e[0] == "wire"]
        assert wire == sorted(written), c  # every frame written, none other, in id order
        for place, frame_id in enumerate(wire):
            places.setdefault(frame_id, set()).add(place)
    assert all(len(p) == 1 for p in places.values()), places
    assert places[codec.spec("BENCH_Sensor").frame_id] == {0}
    assert len(places) == 5  # the bench's five messages, the 20 ms ones among them


def test_the_record_gets_a_cycles_frames_and_rows_after_its_frames_are_out(traced):
    core, _, events, _ = traced
    n = core.steps_per_cycle
    taps = [e[1] for e in events if e[0] == "tap"]
    assert taps == [e[1] for e in events if e[0] == "wire"]  # the CAN log has every frame, in the order on the wire
    assert sum(1 for e in events if e[0] == "row") == CYCLES * n // 10  # every row too
    parts = _cycles(events, n)
    assert not [e for e in parts[0] if e[0] in ("tap", "row")]
    for c, part in enumerate(parts[1:], 1):  # cycle c-1's steps, then cycle c's frames (none after the last)
        kinds = [e[0] for e in part]
        held = [i for i, kind in enumerate(kinds) if kind in ("tap", "row")]
        steps = [i for i, kind in enumerate(kinds) if kind == "step"]
        # handed over right after the cycle's first step, the writer then has the rest of the cycle; never
        # between writing the next cycle's frames and their deadline (the last row: at the run's end)
        assert held and steps[0] < held[0], (c, kinds)
        if c < CYCLES:
            assert held[-1] < steps[1] and "encode" not in kinds[: held[-1]], (c, kinds)


def test_a_stop_after_a_cycle_was_written_ahead_still_sends_it(car10, bench_cfg, codec):
    """Stopped after the next cycle's frames were written and before their deadline: they go out at the
    stop, as the CAN log has them; the cycle is not counted as one run."""
    settings = links.embedded_settings()
    port = links.bench_port(settings, codec, bench_cfg.bcu.timeout_cycles)
    heard = open_bus(settings)  # another node on the channel
    core = BenchCore(car10, bench_cfg, port, None, 60.0)
    tapped: list = []
    port.tap = tapped.append
    stop = threading.Event()
    send_fields = port.send_fields

    def encode(name, fields, counter=None, timestamp=0.0):
        if core.cycles == 3:  # writing the fourth cycle ahead, at the end of the third's last step
            stop.set()
        return send_fields(name, fields, counter, timestamp)

    port.send_fields = encode  # type: ignore[method-assign]
    try:
        timing = loop.run_realtime(core, None, bench_cfg.realtime, stop=stop, speed=10.0)
        assert timing.cycles == 3 and timing.steps == 3 * core.steps_per_cycle and core.cycles == 4
        assert port.frames_tx == len(tapped) > 0
        got = []
        while (msg := heard.recv(0.5)) is not None:
            got.append(msg.arbitration_id)
        assert got == [m.arbitration_id for m in tapped]  # the fourth cycle's frames too
    finally:
        heard.shutdown()
        port.close()


def test_wait_for_bcu_sends_a_cycle_per_can_period_on_a_bus_that_echoes_the_benchs_frames(car10, bench_cfg, codec):
    """udp_multicast hands a node its own frames back, so read() returns at once: the pace is the loop's own
    clock, so no more cycles go out than CAN periods have begun."""
    fresh = links.embedded_settings()
    settings = BusSettings(fresh.interface, fresh.channel, options={"receive_own_messages": True})
    port = links.bench_port(settings, codec, bench_cfg.bcu.timeout_cycles)
    core = BenchCore(car10, bench_cfg, port, None, 60.0)
    try:
        t0 = time.monotonic()
        with pytest.raises(loop.BcuNoReply):
            loop.wait_for_bcu(core, 0.2)
        elapsed = time.monotonic() - t0
    finally:
        port.close()
    assert core.cycles >= 2  # it kept sending for the whole wait
    assert core.cycles <= elapsed / core.can_period_s + 1  # a cycle per period begun, never more
