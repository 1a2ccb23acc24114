"""The fault schedule on a real bench (embedded lockstep BCU on a virtual bus): faults start at their time or
trigger, end after for_s or at until_s, and their record says when they were seen."""

from __future__ import annotations

import pytest

from hil.faults import parse_faults
from hil.io.can.codec import Codec
from hil.io.files.config import bus_info, load_vehicle
from hil.io.files.schedule import load_schedule
from hil.io.record.schema import COLUMNS
from hil.runtime import links, loop
from hil.runtime.bench import BenchCore


def faults(*items):
    return parse_faults(list(items), "test", COLUMNS, bus_info())


@pytest.fixture
def bench_with(bench_cfg):
    made = []

    def make(fs, schedule="paper"):
        codec = Codec()
        vehicle = load_vehicle("yeo2002_10kw")
        settings = links.embedded_settings()
        port = links.bench_port(settings, codec, bench_cfg.bcu.timeout_cycles)
        link = links.open_link(
            links.LinkRequest(settings, vehicle, "yeo2002_10kw", "I", "closed", "lockstep", bench_cfg, codec)
        )
        core = BenchCore(vehicle, bench_cfg, port, load_schedule(schedule), 60.0, faults=fs)
        made.append((port, link))
        loop.handshake(core, 5.0, peer=link.peer)
        return core, link

    yield make
    for port, link in made:
        link.stop()
        port.close()


def test_a_timed_fault_starts_and_ends_on_its_target(bench_with):
    core, link = bench_with(faults({"target": "pressure_sensor", "kind": "open_circuit", "at_s": 0.5, "for_s": 0.3}))
    loop.run_lockstep(core, 499, 2.0, peer=link.peer)
    assert core.sensor.fault is None
    loop.run_lockstep(core, 2, 2.0, peer=link.peer)
    assert core.sensor.fault_name == "open_circuit"
    loop.run_lockstep(core, 300, 2.0, peer=link.peer)
    assert core.sensor.fault is None and core.t == pytest.approx(0.801)
    (f,) = core.faults.report(core.t)
    assert (f["start_s"], f["end_s"]) == pytest.approx((0.5, 0.8))
    assert 0.0 < f["reaction_s"] <= 0.06  # the BCU's fail-safe, in its next status frame


def test_a_triggered_fault_starts_when_its_condition_first_holds(bench_with):
    # the paper schedule accelerates from rest: the fault waits until the car passes 10 km/h
    core, link = bench_with(
        faults(
            {
                "target": "can",
                "kind": "drop",
                "message": "BCU_BrakeCmd",
                "when": {"signal": "speed_kmh", "gt": 10.0},
                "for_s": 0.2,
            }
        )
    )
    speed_at_start = None
    for _ in range(20000):
        loop.run_lockstep(core, 10, 2.0, peer=link.peer)
        if speed_at_start is None and core.port.faults.active():
            speed_at_start = core.state.speed_mps * 3.6
        if core.faults.report(core.t)[0]["end_s"] is not None and core.port.faults.idle:
            break
    (f,) = core.faults.report(core.t)
    assert speed_at_start is not None and 10.0 < speed_at_start < 10.5  # within a CAN cycle of the crossing
    assert f["end_s"] - f["start_s"] == pytest.approx(0.2, abs=1e-9)
    assert f["reaction_s"] == pytest.approx(0.05, abs=0.011)  # the bench's supervision: 5 cycle times


def test_a_fault_that_never_starts_is_reported_so(bench_with):
    core, link = bench_with(
        faults({"target": "pressure_sensor", "kind": "stuck", "when": {"signal": "speed_kmh", "gt": 500.0}})
    )
    loop.run_lockstep(core, 100, 2.0, peer=link.peer)
    (f,) = core.faults.report(core.t)
    assert f["start_s"] is None and f["end_s"] is None and f["detected_s"] is None


def test_the_bcus_start_up_is_not_taken_for_a_faults_detection(bench_with):
    # a BCU reports fail-safe until its inputs first pass supervision (BCU_Status every 50 ms): a fault from
    # t = 0 that nothing on the bus can see stays undetected, not "seen after 1 ms"
    core, link = bench_with(faults({"target": "pump", "kind": "fails_to_start", "at_s": 0.0}))
    assert core.bcu_mode == 2  # what the handshake's last status said
    loop.run_lockstep(core, 500, 2.0, peer=link.peer)
    assert core.bcu_mode == 1 and core.bcu_healthy
    (f,) = core.faults.report(core.t)
    assert f["start_s"] == 0.0 and f["detected_s"] is None


def test_a_plant_fault_is_injected_and_taken_back_at_its_end(bench_with):
    core, link = bench_with(faults({"target": "motor", "kind": "derate", "max_nm": 5.0, "at_s": 0.2, "for_s": 0.3}))
    loop.run_lockstep(core, 201, 2.0, peer=link.peer)
    assert core.plant.injected.motor_max_nm == 5.0 and core.plant.faults is not None
    loop.run_lockstep(core, 300, 2.0, peer=link.peer)
    assert core.plant.faults is None  # healthy again: the plant's fast path
