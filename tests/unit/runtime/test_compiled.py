"""The compiled plant steps (hil/runtime/compiled.py) against the pure-Python reference: bit for bit on the
bench's whole state and every recorded signal, over drives that take each branch the kernel has (driver and
replayed pedals, valve regulating and passing through, pump, regen, grade, standstill)."""

from __future__ import annotations

import dataclasses
import math
import random

import pytest

from hil.plant.driving_schedule import Schedule
from hil.runtime import links
from hil.runtime.bench import BenchCore, Pedals


@pytest.fixture
def pair(car10, bench_cfg, codec):
    """make(...) -> a reference and a compiled bench on ports of their own, built alike."""
    ports = []

    def make(schedule=None, pedals=None, soc_pct=60.0, grade_rad=0.0, vehicle=car10, bench=bench_cfg):
        cores = []
        for plant in ("reference", "compiled"):
            port = links.bench_port(links.embedded_settings(), codec, bench.bcu.timeout_cycles)
            ports.append(port)
            cfg = dataclasses.replace(bench, plant=plant)
            cores.append(BenchCore(vehicle, cfg, port, schedule, soc_pct, grade_rad=grade_rad, pedals=pedals))
        assert [c.plant_code for c in cores] == ["reference", "compiled"]
        return cores

    yield make
    for p in ports:
        p.close()


def bench_view(core: BenchCore) -> tuple:
    """Everything a step changes that anyone reads: plant state and inputs, the driver, the sensor, the
    integrity check and the tracking, and the record's row."""
    ig, tr, sn = core.integrity, core.tracking, core.sensor
    return (
        tuple(core.state),
        tuple(core.inputs),
        tuple(core.driver_state),
        core.k,
        core.target_mps,
        core.braking_demand_nm,
        core.braking_deficit_nm,
        (ig.max_pct, ig.deficit_s, ig.episodes, ig._since, ig._counted),
        (tr.n, tr.sum_sq_kmh2, tr.max_kmh),
        (sn._filtered_bar, sn._analog_bar, sn.steps),
        core.record_row(),
    )


def same(a: tuple, b: tuple) -> bool:
    """Equal to the bit; NaN (the sensor's "not available") equals NaN."""
    if isinstance(a, tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return type(a) is type(b) and a == b


def drive(ref: BenchCore, fast: BenchCore, cycles: int, commands, batch: int = 10) -> int:
    """Step both alike, `batch` steps per call of the compiled one, the same BCU-like command written into
    both mailboxes each cycle; returns the cycles compared."""
    for n in range(cycles):
        for core in (ref, fast):
            core.inputs = core.inputs._replace(**commands(n, core))
        for _ in range(batch):
            ref.step()
        fast.advance(batch)
        assert same(bench_view(ref), bench_view(fast)), f"cycle {n}: {bench_view(ref)} != {bench_view(fast)}"
    return cycles


def bcu_like(seed: int):
    """Commands as a BCU gives them, random but alike for both benches: regen within the motor, the front
    valve regulating part of the time, the pump on and off."""
    rng = random.Random(seed)
    draws: dict[int, dict] = {}

    def commands(n: int, core: BenchCore) -> dict:
        if n not in draws:
            regulating = rng.random() < 0.5
            draws[n] = {
                "regen_torque_request_nm": rng.uniform(0.0, 60.0) if rng.random() < 0.7 else 0.0,
                "front_valve_active": regulating,
                "front_pressure_command_bar": rng.uniform(0.0, 30.0) if regulating else 0.0,
                "pump_on": rng.random() < 0.3,
            }
        return draws[n]

    return commands


def no_commands(n: int, core: BenchCore) -> dict:
    return {}


@pytest.mark.parametrize("schedule", ["udds", "us06"])
def test_driver_and_plant_agree_to_the_bit_with_bcu_like_commands(pair, schedule):
    from hil.io.files.schedule import load_schedule

    ref, fast = pair(load_schedule(schedule))
    assert drive(ref, fast, 3000, bcu_like(7)) == 3000  # 30 s: launches, braking, stops
    assert ref.state.distance_m > 50.0 and ref.tracking.n == 30_000


def test_the_options_agree_coast_regen_and_the_engine_decoupled_in_fuel_cut(pair, car10):
    from hil.io.files.schedule import load_schedule

    strategy = dataclasses.replace(car10.plant.strategy, coast_regen_nm=8.0, decouple_engine_in_fuel_cut=True)
    car = dataclasses.replace(car10, plant=dataclasses.replace(car10.plant, strategy=strategy))
    ref, fast = pair(load_schedule("udds"), vehicle=car)
    drive(ref, fast, 3000, bcu_like(13))


def test_one_step_calls_agree_with_batches(pair):
    from hil.io.files.schedule import load_schedule

    ref, fast = pair(load_schedule("udds"))
    drive(ref, fast, 300, bcu_like(3), batch=1)
    drive(ref, fast, 300, bcu_like(4), batch=7)  # a batch that does not divide the CAN cycle
    for _ in range(13):
        fast.step()
        ref.step()
    assert same(bench_view(ref), bench_view(fast))


def test_on_a_grade_rolling_with_the_valve_regulating(pair):
    """Uphill from rolling: sin/cos of the grade, the clutch locked, the valve filling from the accumulator."""
    sched = Schedule.from_samples("hill", (0.0, 20.0, 40.0), (12.0, 15.0, 0.0), "test", where="test")
    ref, fast = pair(sched, grade_rad=math.atan(0.06))
    for core in (ref, fast):
        core.state = core.plant.initial_state(55.0, speed_mps=12.0, ratio=1.2)
    drive(ref, fast, 4000, bcu_like(11))


@pytest.mark.parametrize("pressure", [True, False])
def test_replayed_pedals_agree(pair, pressure):
    """A replayed trace owns the brake (as a pressure or a pedal force), with and without its accelerator,
    past its end (its last value held)."""
    rng = random.Random(5)
    n = 12_000
    brake = [max(0.0, 40.0 * math.sin(k / 900.0)) + rng.gauss(0.0, 0.3) for k in range(n // 2)]
    brake += [30.0 if (k // 1500) % 2 == 0 else 0.0 for k in range(n - len(brake))]  # released to the tail's end
    if not pressure:
        brake = [b * 12.0 for b in brake]
    accel = [max(0.0, 0.4 * math.cos(k / 700.0)) for k in range(n)]
    for accelerator in (accel, None):
        ref, fast = pair(None, pedals=Pedals(pressure, brake, accelerator))
        drive(ref, fast, 1500, no_commands)


def test_a_schedule_with_a_trace_of_brake_only_keeps_the_driver_on_the_accelerator(pair):
    from hil.io.files.schedule import load_schedule

    brake = [0.0] * 5000 + [15.0] * 5000
    ref, fast = pair(load_schedule("udds"), pedals=Pedals(True, brake, None))
    drive(ref, fast, 2000, bcu_like(2))


def test_coming_to_rest_mid_run_agrees(pair):
    """A daemon idling after its scenario: the schedule replaced between calls, the trace dropped."""
    from hil.io.files.schedule import load_schedule

    ref, fast = pair(load_schedule("udds"))
    drive(ref, fast, 2500, bcu_like(9))
    for core in (ref, fast):
        core.come_to_rest()
    drive(ref, fast, 1500, bcu_like(10))
    assert ref.state.speed_mps == 0.0


def test_a_bench_that_asks_for_the_reference_or_runs_faults_steps_the_reference(car10, bench_cfg, codec):
    from hil.faults import parse_faults
    from hil.io.files.config import bus_info
    from hil.io.record.schema import COLUMNS

    port = links.bench_port(links.embedded_settings(), codec, bench_cfg.bcu.timeout_cycles)
    try:
        core = BenchCore(car10, dataclasses.replace(bench_cfg, plant="reference"), port, None, 60.0)
        assert core.plant_code == "reference" and "plant: reference" in core.plant_note
        faults = parse_faults(
            [{"target": "pressure_sensor", "kind": "offset", "bar": 5.0, "at_s": 1.0, "for_s": 1.0}],
            "test",
            COLUMNS,
            bus_info(),
        )
        core = BenchCore(car10, bench_cfg, port, None, 60.0, faults=faults)
        assert core.plant_code == "reference" and "faults" in core.plant_note
    finally:
        port.close()
