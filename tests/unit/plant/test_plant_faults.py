"""The plant's part faults (PlantFaults, Plant.inject), pure: no bus, no bench.

Each fault is judged against the healthy plant from the same state with the same inputs, and its effect
against a number derived by hand from the parameter set (configs/vehicle/yeo2002_10kw.yaml and
yeo2002_30kw.yaml). Hydraulic runs keep the car at standstill (no motion, nothing else moves); the
powertrain runs roll at 15 m/s with the CVT at ratio 1, where the shaft turns at
1.0 x 5.763 / 0.279 m x 15 m/s = 309.84 rad/s (above the motors' 200 rad/s base speed: the 10 kW motor
has 10 kW / 309.84 rad/s = 32.27 N m, the 30 kW one 96.82 N m).
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from hil.plant import accumulator
from hil.plant.plant import HEALTHY, Plant, PlantFaults, PlantInputs, PlantState
from tests.support.plant import run_steps

DT = 1e-3  # plant step [s]
SOC_PCT = 60.0  # the strategy's target: full assist, no charge-sustaining share
ROLL_MPS = 15.0


@pytest.fixture(scope="module")
def params(car10):  # car10, car30: tests/conftest.py, load_vehicle("yeo2002_10kw") / ("yeo2002_30kw")
    return car10.plant


# --- helpers ------------------------------------------------------------------------------------


def _faulted(params, faults: PlantFaults) -> Plant:
    plant = Plant(params, DT)
    plant.inject(faults)
    return plant


def _pressurised_front(params) -> PlantState:
    """At rest, the valve regulating the front to 20 bar for 300 ms: the 500 bar/s rate limit binds while
    0.0488 (20 - p) > 0.5 bar, i.e. for 20 ms up to 10 bar; then 280 ms = 14 lags of 20 ms close the
    remaining 10 bar to 10 e^-14 = 8.3e-6 bar."""
    bar = 20.0
    plant = Plant(params, DT)
    inputs = PlantInputs(front_valve_active=True, front_pressure_command_bar=bar)
    state = run_steps(plant, plant.initial_state(SOC_PCT), inputs, 300)[-1]
    assert state.front_bar == pytest.approx(bar, abs=1e-5)
    return state


def _rolling(plant: Plant, speed_mps: float = ROLL_MPS) -> PlantState:
    return plant.initial_state(SOC_PCT, speed_mps=speed_mps, ratio=1.0)


def _shaft_rad_s(params, speed_mps: float = ROLL_MPS, ratio: float = 1.0) -> float:
    return ratio * params.vehicle.final_drive_ratio / params.vehicle.tyre_radius_m * speed_mps


# --- reducing valve -----------------------------------------------------------------------------


@pytest.mark.parametrize("command", [5.0, 20.0, 40.0])
def test_valve_stuck_closed_holds_the_front_pressure_exactly(params, command):
    start = _pressurised_front(params)
    inputs = PlantInputs(front_valve_active=True, front_pressure_command_bar=command)
    healthy = run_steps(Plant(params, DT), start, inputs, 200)
    stuck = run_steps(_faulted(params, PlantFaults(valve="stuck_closed")), start, inputs, 200)
    # it neither fills from the accumulator nor dumps to the reservoir: the front is the start's, bit for bit
    assert all(s.front_bar == start.front_bar for s in stuck)
    # and it draws nothing: only the accumulator's 0.2 cm3/s steady leakage over 200 ms, 0.04 cm3
    leak = params.accumulator.leakage_cm3_s * 200 * DT
    assert stuck[-1].accumulator_fluid_cm3 == pytest.approx(start.accumulator_fluid_cm3 - leak, rel=1e-12)
    # the healthy valve goes where it is told: rate-limited to within 0.5 / 0.0488 = 10.25 bar of the
    # command (at most 20 ms for the 20 bar step to 40), then >= 9 lags: within 10.25 e^-9 = 1.3e-3 bar
    assert healthy[-1].front_bar == pytest.approx(command, abs=2e-3)


def test_valve_faults_act_only_while_it_regulates(params):
    # isolation valve open (valve inactive): the front follows the master cylinder, whatever the valve has
    inputs = PlantInputs(brake_pedal_force_n=40.0)
    plant = Plant(params, DT)
    healthy = run_steps(plant, plant.initial_state(SOC_PCT), inputs, 300)
    for f in (
        PlantFaults(valve="stuck_closed"),
        PlantFaults(valve="stuck_at", valve_stuck_bar=50.0),
        PlantFaults(valve_lag_factor=5.0),
        PlantFaults(valve_leak_bar_s=100.0),
    ):
        faulted = run_steps(_faulted(params, f), plant.initial_state(SOC_PCT), inputs, 300)
        assert faulted == healthy, f


def _rate_limited_lag(start: float, target: float, alpha: float, max_step: float, steps: int) -> list[float]:
    """The valve's law by hand: each step closes alpha of the gap, at most max_step bar."""
    out, p = [], start
    for _ in range(steps):
        delta = (target - p) * alpha
        p += max(-max_step, min(max_step, delta))
        out.append(p)
    return out


@pytest.mark.parametrize("command", [0.0, 5.0, 60.0])
def test_valve_stuck_at_goes_to_its_pressure_whatever_the_command(params, command):
    rv = params.reducing_valve
    stuck_bar = 30.0
    plant = _faulted(params, PlantFaults(valve="stuck_at", valve_stuck_bar=stuck_bar))
    states = run_steps(
        plant,
        plant.initial_state(SOC_PCT),
        PlantInputs(front_valve_active=True, front_pressure_command_bar=command),
        400,
    )
    fronts = [s.front_bar for s in states]
    # The valve's own dynamics toward 30 bar, whatever it is told: alpha = 1 - e^(-1 ms / 20 ms) = 0.04877,
    # at most 500 bar/s x 1 ms = 0.5 bar a step. The limit binds while 0.04877 (30 - p) > 0.5, i.e. below
    # p = 19.75 bar: 40 steps of exactly 0.5 bar (20 bar at 40 ms), then a pure lag,
    # p_k = 30 - 10 e^(-(k - 40) ms / 20 ms).
    alpha = 1.0 - math.exp(-DT / rv.lag_s)
    assert alpha == pytest.approx(0.04877, abs=1e-5)
    assert fronts[39] == pytest.approx(20.0, abs=1e-12)
    assert all(b - a == pytest.approx(rv.rate_limit_bar_s * DT, abs=1e-12) for a, b in zip(fronts[:39], fronts[1:40]))
    for k in (60, 100, 200, 400):
        assert fronts[k - 1] == pytest.approx(stuck_bar - 10.0 * (1.0 - alpha) ** (k - 40), rel=1e-9), k
    assert fronts == pytest.approx(_rate_limited_lag(0.0, stuck_bar, alpha, rv.rate_limit_bar_s * DT, 400), rel=1e-12)
    # the accumulator (110 bar, losing a 2.5 cm3 caliper fill: ~109 bar) is never the limit here
    assert all(s.front_bar < s.accumulator_bar for s in states)


def test_valve_stuck_at_never_delivers_above_the_accumulator(params):
    # stuck at 150 bar from a 90 bar accumulator (pump off): the front rises at the rate limit until it
    # meets the accumulator, which has given up a caliper fill (33.3 cm3 at 90 bar, ~4.3 cm3 out: ~88.5 bar)
    plant = _faulted(params, PlantFaults(valve="stuck_at", valve_stuck_bar=150.0))
    start = plant.initial_state(SOC_PCT, accumulator_bar=90.0)
    states = run_steps(plant, start, PlantInputs(front_valve_active=True, front_pressure_command_bar=10.0), 2000)
    supplies = [start.accumulator_bar] + [s.accumulator_bar for s in states[:-1]]
    assert all(s.front_bar <= supply for s, supply in zip(states, supplies))
    assert all(s.front_bar <= s.accumulator_bar for s in states)
    end = states[-1]
    assert 88.0 < end.accumulator_bar < 89.0
    assert end.front_bar == pytest.approx(end.accumulator_bar, abs=1e-3)
    assert end.front_bar > 10.0 + 75.0  # far beyond what it was told


@pytest.mark.parametrize("factor", [2.0, 5.0])
def test_valve_slow_is_its_lag_times_the_factor(params, factor):
    rv = params.reducing_valve
    # 5 bar: the first step asks 5 x 0.0488 = 0.24 bar < the 0.5 bar rate limit, and every later step less,
    # so the limit never binds and the front is the exact discrete lag 5 (1 - e^(-t / tau))
    command = 5.0
    inputs = PlantInputs(front_valve_active=True, front_pressure_command_bar=command)
    plant = Plant(params, DT)
    healthy = run_steps(plant, plant.initial_state(SOC_PCT), inputs, 600)
    slow = run_steps(_faulted(params, PlantFaults(valve_lag_factor=factor)), plant.initial_state(SOC_PCT), inputs, 600)
    for k in (1, 10, 20, 60, 100, 300, 600):
        t = k * DT
        assert healthy[k - 1].front_bar == pytest.approx(command * (1.0 - math.exp(-t / rv.lag_s)), rel=1e-9)
        assert slow[k - 1].front_bar == pytest.approx(command * (1.0 - math.exp(-t / (rv.lag_s * factor))), rel=1e-9)

    # 63.2 % reached at tau (1 - 1/e = 0.63212 at tau, 0.6284 a step before for the slowest): 20 ms healthy,
    # factor x 20 ms slow
    def crossing(states):
        return next(k + 1 for k, s in enumerate(states) if s.front_bar >= 0.632 * command) * DT

    assert crossing(healthy) == pytest.approx(rv.lag_s, abs=DT / 2)
    assert crossing(slow) == pytest.approx(rv.lag_s * factor, abs=DT / 2)


@pytest.mark.parametrize("leak_bar_s", [20.0, 50.0])
def test_valve_leak_leaves_a_steady_error_of_leak_times_lag(params, leak_bar_s):
    rv = params.reducing_valve
    command = 20.0
    inputs = PlantInputs(front_valve_active=True, front_pressure_command_bar=command)
    plant = _faulted(params, PlantFaults(valve_leak_bar_s=leak_bar_s))
    states = run_steps(plant, plant.initial_state(SOC_PCT), inputs, 600)
    # Steady state of p' = p + alpha (c - p) - L dt: alpha (c - p) = L dt, so c - p = L dt / alpha, which is
    # L tau (1 + dt / (2 tau) + ...) = L x 20 ms x 1.025: 0.41 bar at 20 bar/s, 1.03 bar at 50 bar/s.
    # 600 ms: the 20 ms rate-limited ramp to 10 bar, then 29 lags: 10 e^-29 = 3e-12 bar of the transient left.
    alpha = 1.0 - math.exp(-DT / rv.lag_s)
    error = command - states[-1].front_bar
    assert error == pytest.approx(leak_bar_s * DT / alpha, rel=1e-6)
    assert error == pytest.approx(leak_bar_s * rv.lag_s, rel=0.03)
    # the healthy valve has none
    healthy = run_steps(Plant(params, DT), plant.initial_state(SOC_PCT), inputs, 600)
    assert healthy[-1].front_bar == pytest.approx(command, abs=1e-9)
    # told 0 bar, a leaking valve cannot go below the reservoir
    zero = run_steps(plant, plant.initial_state(SOC_PCT), PlantInputs(front_valve_active=True), 50)
    assert all(s.front_bar == 0.0 for s in zero)


# --- pump and accumulator -----------------------------------------------------------------------


def test_pump_dead_delivers_nothing(params):
    acc = params.accumulator
    steps = 1000
    inputs = PlantInputs(pump_on=True)  # 110 bar: below the 150 bar relief, a healthy pump delivers
    plant = Plant(params, DT)
    start = plant.initial_state(SOC_PCT)
    healthy = run_steps(plant, start, inputs, steps)[-1]
    dead = run_steps(_faulted(params, PlantFaults(pump_dead=True)), start, inputs, steps)[-1]
    # 1 s: healthy (4 - 0.2) cm3/s in; dead only the 0.2 cm3/s leakage out
    assert healthy.accumulator_fluid_cm3 - start.accumulator_fluid_cm3 == pytest.approx(
        (acc.pump_flow_cm3_s - acc.leakage_cm3_s) * steps * DT, rel=1e-9
    )
    assert dead.accumulator_fluid_cm3 - start.accumulator_fluid_cm3 == pytest.approx(
        -acc.leakage_cm3_s * steps * DT, rel=1e-9
    )
    assert dead.accumulator_bar < start.accumulator_bar < healthy.accumulator_bar


@pytest.mark.parametrize("leak_cm3_s", [0.5, 2.0])
def test_accumulator_leak_adds_to_the_steady_leakage(params, leak_cm3_s):
    acc = params.accumulator
    steps = 2000
    plant = Plant(params, DT)
    start = plant.initial_state(SOC_PCT)
    healthy = run_steps(plant, start, PlantInputs(), steps)
    leaking = run_steps(_faulted(params, PlantFaults(accumulator_leak_cm3_s=leak_cm3_s)), start, PlantInputs(), steps)
    # pump off, valve idle: the stored fluid falls linearly, 0.2 cm3/s healthy, 0.2 + leak faulted
    for k in (1, 500, 2000):
        t = k * DT
        assert healthy[k - 1].accumulator_fluid_cm3 == pytest.approx(
            start.accumulator_fluid_cm3 - acc.leakage_cm3_s * t, rel=1e-9
        )
        assert leaking[k - 1].accumulator_fluid_cm3 == pytest.approx(
            start.accumulator_fluid_cm3 - (acc.leakage_cm3_s + leak_cm3_s) * t, rel=1e-9
        )
    # and the pressure is the gas law's for that fluid (isothermal, p0 V0 = 80 bar x 300 cm3)
    end = leaking[-1]
    assert end.accumulator_bar == pytest.approx(80.0 * 300.0 / (300.0 - end.accumulator_fluid_cm3), rel=1e-12)
    # 2 s at 2.2 cm3/s from 81.8 cm3 (110 bar): 77.4 cm3 -> 80 x 300 / 222.6 = 107.8 bar
    if leak_cm3_s == 2.0:
        assert end.accumulator_bar == pytest.approx(107.8, abs=0.05)


@pytest.mark.parametrize("precharge_bar", [60.0, 40.0])
def test_precharge_loss_lowers_the_pressure_of_the_same_fluid(params, precharge_bar):
    acc = params.accumulator
    plant = Plant(params, DT)
    start = plant.initial_state(SOC_PCT)  # 110 bar: 300 (1 - 80 / 110) = 81.8 cm3 stored
    assert start.accumulator_fluid_cm3 == pytest.approx(300.0 * (1.0 - 80.0 / 110.0), rel=1e-12)
    healthy = plant.step(start, PlantInputs())
    lost = _faulted(params, PlantFaults(precharge_bar=precharge_bar)).step(start, PlantInputs())
    # the fluid is the same (it is the gas that was lost): the step's leakage alone
    assert lost.accumulator_fluid_cm3 == healthy.accumulator_fluid_cm3
    # the gas law with the lower pre-charge: p = p0' V0 / (V0 - fluid), 60 bar -> 82.5 bar, 40 -> 55.0 bar
    fluid = lost.accumulator_fluid_cm3
    assert lost.accumulator_bar == pytest.approx(precharge_bar * 300.0 / (300.0 - fluid), rel=1e-12)
    assert lost.accumulator_bar == pytest.approx(
        accumulator.pressure_bar(dataclasses.replace(acc, precharge_bar=precharge_bar), fluid), rel=1e-15
    )
    assert lost.accumulator_bar == pytest.approx(healthy.accumulator_bar * precharge_bar / acc.precharge_bar, rel=1e-12)
    # the valve then has less to give: told 100 bar, the front stops at the accumulator (below 82.5 bar)
    faulted = _faulted(params, PlantFaults(precharge_bar=precharge_bar))
    states = run_steps(faulted, start, PlantInputs(front_valve_active=True, front_pressure_command_bar=100.0), 1000)
    assert all(s.front_bar <= s.accumulator_bar for s in states)
    assert states[-1].front_bar < precharge_bar * 300.0 / (300.0 - start.accumulator_fluid_cm3)


def test_precharge_loss_never_raises_it(params):
    # a "loss" to 100 bar above the 80 bar pre-charge changes nothing: bit for bit the healthy plant
    plant = Plant(params, DT)
    start = plant.initial_state(SOC_PCT)
    inputs = PlantInputs(front_valve_active=True, front_pressure_command_bar=30.0, pump_on=True)
    healthy = run_steps(plant, start, inputs, 300)
    higher = run_steps(_faulted(params, PlantFaults(precharge_bar=100.0)), start, inputs, 300)
    assert higher == healthy


# --- motor, clutch, battery ---------------------------------------------------------------------


@pytest.mark.parametrize("car, max_nm", [("car10", 10.0), ("car10", 25.0), ("car30", 40.0)])
def test_motor_derate_limits_regen_and_drive_torque(request, car, max_nm):
    params = request.getfixturevalue(car).plant
    w = _shaft_rad_s(params)
    envelope = params.motor.max_power_kw * 1e3 / w  # constant power above base speed: 32.3 or 96.8 N m
    assert envelope > max_nm  # the derate is what binds
    plant = Plant(params, DT)
    derated = _faulted(params, PlantFaults(motor_max_nm=max_nm))
    start = _rolling(plant)
    # regen: a huge request gets the envelope (the 32.4 kW charge limit / w = 104.6 N m is higher) ...
    regen = PlantInputs(regen_torque_request_nm=1e4)
    h, d = plant.step(start, regen), derated.step(start, regen)
    assert h.regen_torque_nm == pytest.approx(envelope, rel=1e-3)  # tabulated envelope: < 1e-3 N m off
    assert d.regen_torque_nm == max_nm and d.motor_torque_nm == -max_nm and d.regen_available_nm == max_nm
    # ... drive: full accelerator asks for assist beyond the 20 kW threshold, up to the motor's torque
    drive = PlantInputs(accelerator=1.0)
    h, d = plant.step(start, drive), derated.step(start, drive)
    assert h.motor_torque_nm > max_nm
    assert 0.0 < d.motor_torque_nm <= max_nm
    # a request within the derated torque is applied as asked
    small = PlantInputs(regen_torque_request_nm=0.5 * max_nm)
    assert derated.step(start, small).regen_torque_nm == 0.5 * max_nm


@pytest.mark.parametrize("car", ["car10", "car30"])
def test_motor_dead_gives_no_torque_though_regen_is_requested(request, car):
    params = request.getfixturevalue(car).plant
    plant = Plant(params, DT)
    dead = _faulted(params, PlantFaults(motor_dead=True))
    start = _rolling(plant)
    for inputs in (
        PlantInputs(regen_torque_request_nm=20.0),
        PlantInputs(regen_torque_request_nm=20.0, brake_pedal_force_n=30.0),
        PlantInputs(accelerator=1.0),  # above the 20 kW assist threshold: the healthy motor drives
    ):
        healthy = plant.step(start, inputs)
        assert abs(healthy.motor_torque_nm) >= 20.0  # the healthy motor brakes or drives
        states = run_steps(dead, start, inputs, 50)
        for s in states:
            assert (s.regen_torque_nm, s.motor_torque_nm, s.regen_available_nm) == (0.0, 0.0, 0.0)
            assert s.motor_power_w == 0.0  # the inverter draws nothing without torque
    # the requested 20 N m regen is healthy's: within the envelope and the battery's limit
    assert plant.step(start, PlantInputs(regen_torque_request_nm=20.0)).regen_torque_nm == 20.0


@pytest.mark.parametrize("lag_s", [0.02, 0.1])
def test_motor_lag_is_a_first_order_lag_of_the_regen_step(params, lag_s):
    plant = Plant(params, DT)
    slow = _faulted(params, PlantFaults(motor_lag_s=lag_s))
    start = _rolling(plant)
    request = 20.0  # below the 32.3 N m envelope throughout (the car slows, the shaft with it: more envelope)
    inputs = PlantInputs(regen_torque_request_nm=request)
    healthy = run_steps(plant, start, inputs, 300)
    lagged = run_steps(slow, start, inputs, 300)
    assert all(s.regen_torque_nm == request for s in healthy)  # a step from the first plant step
    # the exact discrete lag from 0: T_k = 20 (1 - e^(-k dt / lag))
    for k in (1, 5, 20, 50, 100, 300):
        assert lagged[k - 1].regen_torque_nm == pytest.approx(request * (1.0 - math.exp(-k * DT / lag_s)), rel=1e-9)
    assert lagged[round(lag_s / DT) - 1].regen_torque_nm == pytest.approx(request * (1.0 - math.exp(-1.0)), rel=1e-9)
    # and back down when the request goes: a lag too
    released = run_steps(slow, lagged[-1], PlantInputs(), 50)
    t0 = lagged[-1].regen_torque_nm
    assert released[-1].regen_torque_nm == pytest.approx(t0 * math.exp(-50 * DT / lag_s), rel=1e-9)


@pytest.mark.parametrize("car", ["car10", "car30"])
def test_clutch_opens_below_its_speed_and_not_above(request, car):
    params = request.getfixturevalue(car).plant
    opens_kmh = 30.0
    plant = Plant(params, DT)
    faulted = _faulted(params, PlantFaults(clutch_open_kmh=opens_kmh))
    idle = params.engine.idle_speed_rpm * math.pi / 30.0  # 83.8 rad/s
    inputs = PlantInputs(regen_torque_request_nm=20.0)
    # 25 km/h at ratio 1: the shaft at 5.763 / 0.279 x 6.94 = 143.5 rad/s, above idle: healthy it is locked
    below = plant.initial_state(SOC_PCT, speed_mps=25.0 / 3.6, ratio=1.0)
    assert _shaft_rad_s(params, below.speed_mps) > idle
    h, f = plant.step(below, inputs), faulted.step(below, inputs)
    assert h.clutch_locked and h.regen_torque_nm == 20.0 and h.regen_available_nm > 20.0
    assert not f.clutch_locked
    assert (f.regen_torque_nm, f.regen_available_nm, f.motor_torque_nm) == (0.0, 0.0, 0.0)
    assert f.engine_speed_rad_s == pytest.approx(idle, rel=1e-12)  # the shaft held at idle, off the wheels
    # 31 km/h: above it, the faulted plant is the healthy one, bit for bit, step after step
    above = plant.initial_state(SOC_PCT, speed_mps=31.0 / 3.6, ratio=1.0)
    healthy = run_steps(plant, above, inputs, 200)
    same = run_steps(faulted, above, inputs, 200)
    assert healthy[-1].speed_mps > opens_kmh / 3.6  # still above it after 200 ms of 20 N m regen
    assert same == healthy


@pytest.mark.parametrize("limit_w", [3000.0, 6000.0])
def test_charge_limit_caps_regen_at_limit_over_speed(params, limit_w):
    w = _shaft_rad_s(params)
    plant = Plant(params, DT)
    limited = _faulted(params, PlantFaults(charge_limit_w=limit_w))
    start = _rolling(plant)
    inputs = PlantInputs(regen_torque_request_nm=1e4)
    h, f = plant.step(start, inputs), limited.step(start, inputs)
    # healthy: the motor's 32.3 N m envelope (the pack's own limit 32.4 kW / 309.8 rad/s = 104.6 N m)
    assert h.regen_torque_nm == pytest.approx(params.motor.max_power_kw * 1e3 / w, rel=1e-3)
    # limited: 3 kW / 309.84 rad/s = 9.68 N m, 6 kW: 19.37 N m
    assert f.charge_limit_w == limit_w
    assert f.engine_speed_rad_s == pytest.approx(w, rel=1e-12)
    assert f.regen_torque_nm == pytest.approx(limit_w / w, rel=1e-12)
    assert f.regen_torque_nm < h.regen_torque_nm
    # the pack gets the shaft power less the motor's losses: below the limit
    assert 0.0 < -f.motor_power_w < limit_w
    # a limit above the pack's own changes nothing
    assert _faulted(params, PlantFaults(charge_limit_w=1e6)).step(start, inputs) == h


# --- healthy again ------------------------------------------------------------------------------


def _mixed_inputs(k: int) -> PlantInputs:
    """A few hundred steps that touch every path: drive, brake with the valve regulating and regen, pump."""
    if k < 100:
        return PlantInputs(accelerator=0.6, pump_on=True)
    if k < 250:
        return PlantInputs(
            brake_pedal_force_n=35.0,
            regen_torque_request_nm=18.0,
            front_valve_active=True,
            front_pressure_command_bar=8.0,
            pump_on=k % 2 == 0,
        )
    return PlantInputs(brake_pedal_force_n=20.0)


def _mixedrun_steps(plant: Plant, start: PlantState, steps: int = 400) -> list[PlantState]:
    out, s = [], start
    for k in range(steps):
        s = plant.step(s, _mixed_inputs(k))
        out.append(s)
    return out


ALL_FAULTS = PlantFaults(
    valve="stuck_at",
    valve_stuck_bar=3.0,
    valve_lag_factor=4.0,
    valve_leak_bar_s=10.0,
    pump_dead=True,
    accumulator_leak_cm3_s=1.0,
    precharge_bar=60.0,
    motor_max_nm=5.0,
    motor_dead=True,
    motor_lag_s=0.05,
    clutch_open_kmh=100.0,
    charge_limit_w=1000.0,
)


def test_injecting_healthy_again_restores_the_healthy_step_exactly(params):
    fresh = Plant(params, DT)
    start = _rolling(fresh)
    want = _mixedrun_steps(fresh, start)
    plant = Plant(params, DT)
    plant.inject(ALL_FAULTS)
    assert _mixedrun_steps(plant, start)[-1] != want[-1]  # the faults did change the run
    plant.inject(HEALTHY)
    assert plant.injected == HEALTHY and plant.faults is None
    assert _mixedrun_steps(plant, start) == want  # every field of every state, bit for bit


@pytest.mark.parametrize("car", ["car10", "car30"])
def test_a_plant_with_healthy_injected_steps_as_a_fresh_one(request, car):
    params = request.getfixturevalue(car).plant
    fresh = Plant(params, DT)
    start = _rolling(fresh)
    want = _mixedrun_steps(fresh, start)
    for healthy in (HEALTHY, PlantFaults()):
        plant = Plant(params, DT)
        plant.inject(healthy)
        assert _mixedrun_steps(plant, start) == want


def test_a_fault_with_no_effect_takes_the_fault_path_to_the_same_states(params):
    # every field healthy but a derate far above the motor's torque: the plant leaves its fast path
    # (faults is not None) and must still give the healthy states bit for bit
    fresh = Plant(params, DT)
    start = _rolling(fresh)
    want = _mixedrun_steps(fresh, start)
    plant = Plant(params, DT)
    plant.inject(PlantFaults(motor_max_nm=1e6))
    assert plant.faults is not None
    assert _mixedrun_steps(plant, start) == want
