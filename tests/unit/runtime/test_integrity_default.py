"""The default braking-integrity criterion (hil/runtime/summary.py): a run in which the car got less
braking than the driver asked for, beyond the tolerance the BCU and the valve may take, fails, unless
its scenario judges the deficit itself.

The deficit is a real one: a BenchCore on a python-can virtual bus, the car rolling at 50 km/h with a
replayed master cylinder pressure of 20 bar, the reducing valve regulating the front to it, then the
valve stuck at 0 bar by Plant.inject. No BCU is on the bus: the valve command is set in the bench's
input mailbox as the valve driver would, and no CAN cycle runs, so supervision has nothing to report
and the verdict is the integrity criterion's alone.

Numbers (configs/vehicle/yeo2002_10kw.yaml): each axle gives 2 x 2.4e-3 m2 x 0.38 x 2 x 0.10 m x 1e5 Pa
= 36.48 N m/bar, so 20 bar front and rear is a demand of 1459.2 N m; the valve falls at its 500 bar/s
rate limit, 0.5 bar a plant step of 1 ms.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hil.config import ScenarioConfig
from hil.criteria import parse_criteria
from hil.io.record.schema import COLUMNS, SUMMARY_KEYS
from hil.plant.plant import HEALTHY, PlantFaults
from hil.runtime import links
from hil.runtime.bench import BenchCore, Pedals
from hil.runtime.loop import Timing
from hil.runtime.summary import INTEGRITY_SUBJECTS, judge, judges_integrity, summarize

DT = 1e-3  # the embedded bench's plant step (plant_rate_hz 1000)
MC_BAR = 20.0
SPEED_KMH = 50.0
STUCK_AT_ZERO = PlantFaults(valve="stuck_at", valve_stuck_bar=0.0)


class Cores:
    """BenchCores on fresh virtual channels (each its own), and their summaries as the session makes them."""

    def __init__(self, default_vehicle, bench, codec) -> None:
        self.default_vehicle, self.bench, self.codec = default_vehicle, bench, codec
        self.made: list[tuple[BenchCore, dict]] = []

    def __call__(self, vehicle=None) -> BenchCore:
        settings = links.embedded_settings()
        port = links.bench_port(settings, self.codec, self.bench.bcu.timeout_cycles)
        core = BenchCore(
            vehicle or self.default_vehicle, self.bench, port, None, 60.0, pedals=Pedals(pressure=True, brake=[MC_BAR])
        )
        self.made.append((core, settings.describe()))
        return core

    def summary(self, core: BenchCore, scenario: ScenarioConfig | None = None) -> dict:
        iface = next(i for c, i in self.made if c is core)
        return summarize(core, scenario, Timing("lockstep"), core.port, 60.0, iface, None)


@pytest.fixture
def make_core(car10, bench_cfg, codec):
    cores = Cores(car10, bench_cfg, codec)
    yield cores
    for core, _ in cores.made:
        core.port.close()


def _steps(core: BenchCore, n: int, rows: list | None = None) -> None:
    for _ in range(n):
        core.step()
        if rows is not None:
            rows.append(core.record_row())


def _braking(core: BenchCore, speed_kmh: float = SPEED_KMH) -> None:
    """The car at speed, the driver at 20 bar; 200 ms with the isolation valve open (the front follows
    the master cylinder like the bench's conventional reference line, both 10 ms lags: no deficit), then
    200 ms with the reducing valve regulating the front to the master cylinder (from 20 bar to 20 bar)."""
    core.state = core.plant.initial_state(60.0, speed_mps=speed_kmh / 3.6, ratio=1.0)
    _steps(core, 200)
    core.inputs = core.inputs._replace(front_valve_active=True, front_pressure_command_bar=MC_BAR)
    _steps(core, 200)
    assert core.state.front_bar == pytest.approx(MC_BAR, abs=1e-6)
    assert core.integrity.deficit_s == 0.0 and core.integrity.episodes == 0


def _records(rows: list) -> dict[str, np.ndarray]:
    table = np.array(rows)
    return {name: table[:, i] for i, name in enumerate(COLUMNS)}


def _scenario(*criteria: dict) -> ScenarioConfig:
    return ScenarioConfig(
        name="integrity", schedule="paper", criteria=parse_criteria(list(criteria), "test.yaml", COLUMNS, SUMMARY_KEYS)
    )


# --- the tolerance --------------------------------------------------------------------------------


def test_the_tolerance_is_two_can_cycles_and_three_valve_lags(make_core, car10, car30, codec):
    # the bench's CAN cycle is BENCH_Sensor's GenMsgCycleTime in the DBC, 10 ms; the valve's lag 20 ms:
    # 2 x 10 ms + 3 x 20 ms (a first-order lag within 5 % after three time constants) = 80 ms
    assert codec.spec("BENCH_Sensor").cycle_time_s == pytest.approx(0.010, abs=1e-12)
    assert car10.plant.reducing_valve.lag_s == car30.plant.reducing_valve.lag_s == 0.020
    for car in (car10, car30):
        core = make_core(car)
        assert core.can_period_s == pytest.approx(0.010, abs=1e-12)
        assert core.integrity.tolerance_s == pytest.approx(0.08, abs=1e-12)
        assert make_core.summary(core)["braking_deficit_tolerance_s"] == pytest.approx(0.08, abs=1e-12)
    # it follows the valve: a 50 ms valve gets 2 x 10 + 3 x 50 = 170 ms
    plant = dataclasses.replace(
        car10.plant, reducing_valve=dataclasses.replace(car10.plant.reducing_valve, lag_s=0.050)
    )
    slow = make_core(dataclasses.replace(car10, plant=plant))
    assert slow.integrity.tolerance_s == pytest.approx(0.17, abs=1e-12)


# --- the default criterion -------------------------------------------------------------------------


def test_healthy_braking_passes(make_core):
    core = make_core()
    _braking(core)
    _steps(core, 500)
    s = make_core.summary(core)
    assert (s["braking_deficit_s"], s["braking_deficit_episodes"], s["braking_deficit_max_pct"]) == (0.0, 0, 0.0)
    assert s["braking_integrity"] == "default"
    assert s["verdict"] == "pass" and s["failed_checks"] == []


def test_a_front_lost_while_braking_fails_the_run(make_core):
    core = make_core()
    _braking(core)
    core.plant.inject(STUCK_AT_ZERO)
    _steps(core, 500)
    # By hand: the engine is in fuel cut with the clutch locked, so it brakes the car through the shaft
    # too: the aux loss (1 N m) less its brake torque (-10.66 N m) at the CVT's 0.58 by then, times the
    # wheel per motor torque (6.60): 44.7 N m at the wheels, 3.06 % of the 1459.2 N m demand, falling to
    # 38.0 N m (2.60 %) as the car and the ratio slow. In step j (from 0) the front falls 20 - 0.5 j ->
    # 20 - 0.5 (j + 1), its trapezoid torque is (0.5 j + 0.25) x 36.48 N m short of the reference's,
    # (0.5 j + 0.25) / 40 of the 40 bar demand, less the drag's share: 3.8 % at j = 5, 5.1 % at j = 6, so
    # the episode starts at j = 6 and counts from j = 6 + 80 (the tolerance) on: 500 - 86 = 414 steps =
    # 0.414 s. The rate limit binds down to 0.5 / 0.0488 = 10.25 bar (20 steps to 10 bar), then the 20 ms
    # lag takes the front toward 0: 10 e^-24 = 4e-10 bar at the end, and the car has lost the front
    # axle's half of the demand less the drag: 50 - 2.60 = 47.4 %.
    i = core.integrity
    s = core.state
    drag_nm = (core.vehicle.plant.engine.aux_loss_nm - s.engine_torque_nm) * s.ratio * core._wheel_per_motor_nm
    assert s.clutch_locked and drag_nm == pytest.approx(38.0, abs=0.1)
    assert i.deficit_s == pytest.approx(414 * DT, abs=1e-9)
    assert i.episodes == 1
    assert i.max_pct == pytest.approx(50.0 - 100.0 * drag_nm / 1459.2, abs=1e-3)
    assert core.state.front_bar < 1e-9 and core.state.rear_bar == pytest.approx(MC_BAR, abs=1e-6)
    # 20 bar on the rear alone for 0.5 s from 13.9 m/s: still moving, so it was braking all along
    assert core.state.speed_mps > 10.0
    s = make_core.summary(core)
    assert s["braking_deficit_s"] == pytest.approx(0.414, abs=1e-9)
    assert s["braking_deficit_episodes"] == 1
    assert s["braking_integrity"] == "default"
    assert s["verdict"] == "fail"
    (check,) = s["failed_checks"]
    assert check.startswith("braking lost: the car got 47.4 % less than the driver's demand at worst, 0.414 s in 1 ")
    assert "beyond the 80 ms" in check


def test_a_deficit_within_the_tolerance_is_not_braking_lost(make_core):
    core = make_core()
    _braking(core)
    core.plant.inject(STUCK_AT_ZERO)
    rows: list = []
    _steps(core, 20, rows)  # 20 ms stuck: the front falls at the rate limit to 10 bar
    core.plant.inject(HEALTHY)
    _steps(core, 200, rows)
    # The valve recovers from 10 bar on its lag (0.0488 x 10 bar = 0.49 bar < the rate limit). The engine's
    # drag (44 N m at the wheels, as above) makes up part of the front's shortfall, so 5 % of the demand is
    # (72.96 + 44) / 36.48 = 3.2 bar short, reached after ln(10 / 3.2) / 0.0488 ~ 23 steps. The episode, from
    # step 6 of the fault to ~20 + 23, lasts ~37 ms < 80 ms: it peaked at (9.75 x 36.48 - 44) / 1459.2 =
    # 21.4 % but is not counted.
    deficit = _records(rows)["braking_deficit_nm"] / _records(rows)["braking_demand_nm"]
    assert deficit.max() == pytest.approx(0.214, abs=0.005)
    over = np.flatnonzero(deficit > 0.05)
    assert 32 <= len(over) <= 42 and np.all(np.diff(over) == 1)  # one episode of ~37 ms
    assert core.integrity.deficit_s == 0.0 and core.integrity.episodes == 0
    s = make_core.summary(core)
    assert s["verdict"] == "pass" and s["failed_checks"] == []


def test_a_deficit_at_a_standstill_changes_nothing(make_core):
    core = make_core()
    core.inputs = core.inputs._replace(front_valve_active=True, front_pressure_command_bar=MC_BAR)
    _steps(core, 400)  # at rest, 20 bar on both axles
    core.plant.inject(STUCK_AT_ZERO)
    _steps(core, 500)
    assert core.state.speed_mps == 0.0 and core.braking_deficit_nm == pytest.approx(0.5 * 1459.2, rel=1e-6)
    assert core.integrity.deficit_s == 0.0
    assert make_core.summary(core)["verdict"] == "pass"


def test_the_message_reports_the_integrity_numbers(make_core):
    # the Integrity of the bench, stepped with numbers: two episodes on a 1000 N m demand, 120 ms at 30 %
    # (counted 40 ms beyond the 80 ms) and 150 ms at 10 % (counted 70 ms): 0.110 s, 2 episodes, 30 %
    core = make_core()
    i = core.integrity
    k = 0
    for steps, share in ((100, 0.0), (120, 0.30), (50, 0.0), (150, 0.10), (100, 0.0)):
        for _ in range(steps):
            i.step(k * DT, DT, True, 1000.0, share * 1000.0)
            k += 1
    assert i.deficit_s == pytest.approx(0.110, abs=1e-9) and i.episodes == 2 and i.max_pct == pytest.approx(30.0)
    s = make_core.summary(core)
    assert (s["braking_deficit_s"], s["braking_deficit_episodes"]) == (pytest.approx(0.11, abs=1e-9), 2)
    (check,) = s["failed_checks"]
    assert check.startswith("braking lost: the car got 30.0 % less than the driver's demand at worst, 0.110 s in 2 ")


# --- a scenario that judges the deficit itself ------------------------------------------------------


JUDGING = [
    {"name": "bounded_loss", "summary": "braking_deficit_s", "max": 1.0},
    {"name": "bounded_pct", "summary": "braking_deficit_max_pct", "max": 60.0},
    {"name": "one_episode", "summary": "braking_deficit_episodes", "max": 1},
    {"name": "deficit_nm", "signal": "braking_deficit_nm", "stat": "max", "max": 1000.0},
    {"name": "got_nm", "signal": "braking_demand_nm", "minus": "braking_deficit_nm", "stat": "min", "min": 500.0},
]


def test_the_judging_criteria_cover_every_integrity_subject():
    named = {c.get("summary") or c.get("signal") for c in JUDGING} | {c.get("minus") for c in JUDGING}
    assert INTEGRITY_SUBJECTS <= named


@pytest.mark.parametrize("criterion", JUDGING, ids=lambda c: c["name"])
def test_a_scenario_criterion_on_the_deficit_replaces_the_default(make_core, criterion):
    scenario = _scenario(criterion)
    assert judges_integrity(scenario)
    core = make_core()
    _braking(core)
    core.plant.inject(STUCK_AT_ZERO)
    rows: list = []
    _steps(core, 500, rows)
    assert core.integrity.deficit_s == pytest.approx(0.414, abs=1e-9)  # the same loss as above
    s = make_core.summary(core, scenario)
    assert s["braking_integrity"] == "scenario"
    assert s["verdict"] == "pass" and s["failed_checks"] == []  # the bench leaves it to the criterion
    # which passes: 0.414 s <= 1 s, 47.4 % <= 60 %, 1 episode, the deficit at most 692 N m (the front's
    # 20 bar x 36.48 less the engine's drag) <= 1000 N m, what the car got at least the rear's 729.6 N m
    # and the drag, >= 500 N m
    results = judge(s, scenario.criteria, _records(rows))
    assert [r.passed for r in results] == [True]
    assert s["verdict"] == "pass"


def test_a_stricter_scenario_criterion_fails_the_run_in_its_own_name(make_core):
    scenario = _scenario({"name": "no_loss", "summary": "braking_deficit_s", "max": 0.1})
    core = make_core()
    _braking(core)
    core.plant.inject(STUCK_AT_ZERO)
    _steps(core, 500)
    s = make_core.summary(core, scenario)
    assert s["verdict"] == "pass"  # not the default's verdict ...
    judge(s, scenario.criteria, {})
    assert s["verdict"] == "fail"  # ... the criterion's: 0.414 s > 0.1 s
    (check,) = s["failed_checks"]
    assert "no_loss" in check and not check.startswith("braking lost")


def test_a_scenario_criterion_on_something_else_keeps_the_default(make_core):
    scenario = _scenario({"name": "soc", "summary": "soc_end", "min": 0.0})
    assert not judges_integrity(scenario) and not judges_integrity(None)
    core = make_core()
    _braking(core)
    core.plant.inject(STUCK_AT_ZERO)
    _steps(core, 500)
    s = make_core.summary(core, scenario)
    assert s["braking_integrity"] == "default"
    assert s["verdict"] == "fail" and s["failed_checks"][0].startswith("braking lost: ")
