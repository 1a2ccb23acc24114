"""Brake hydraulics of the rig (Fig. 5, Fig. 6): accumulator and pump, reducing valve, master cylinder,
stroke simulator, wheel brakes, alone and stepped inside the Plant.

Every hydraulics run keeps the vehicle at standstill (speed 0, no accelerator): the brake pressures do
not depend on speed, and a braked car at rest stays at rest, so nothing else moves.
"""

import dataclasses
import math

import pytest

from hil.io.files.config import load_vehicle
from hil.plant import accumulator, master_cylinder, stroke_simulator, wheel_brakes
from hil.plant.plant import Plant, PlantInputs, PlantState, signals
from tests.support.plant import run_steps

DT = 1e-3  # plant step [s]
SOC_PCT = 60.0


@pytest.fixture(scope="module")
def params():
    return load_vehicle("yeo2002_10kw").plant


# --- helpers ------------------------------------------------------------------------------------


def _with(params, block: str, **changes):
    """PlantParams with some fields of one block replaced (e.g. _with(p, "reducing_valve", lag_s=...))."""
    return dataclasses.replace(params, **{block: dataclasses.replace(getattr(params, block), **changes)})


def _gas_bar_per_cm3(acc, p_bar: float) -> float:
    """dp/dV of the isothermal gas (p V_gas = p0 V0): p^2 / (p0 V0), in bar per cm3 of stored fluid."""
    return p_bar**2 / (acc.precharge_bar * acc.gas_volume_l * 1e3)


def _first_crossing_s(states: list[PlantState], field: str, level: float) -> float:
    """Time of the first state whose `field` reaches `level` (by step count: t_s accumulates rounding)."""
    for k, s in enumerate(states):
        if getattr(s, field) >= level:
            return (k + 1) * DT
    raise AssertionError(f"{field} never reached {level}")


class HysteresisPump:
    """The rig's pump driver: on below `low`, off above `high`, unchanged in between."""

    def __init__(self, low_bar: float, high_bar: float, on: bool = False) -> None:
        self.low, self.high, self.on = low_bar, high_bar, on
        self.switches_on = self.switches_off = 0

    def __call__(self, accumulator_bar: float) -> bool:
        if accumulator_bar < self.low and not self.on:
            self.on, self.switches_on = True, self.switches_on + 1
        elif accumulator_bar > self.high and self.on:
            self.on, self.switches_off = False, self.switches_off + 1
        return self.on


# --- 1. accumulator held by a hysteresis pump while the valve cycles ----------------------------


@pytest.mark.slow
def test_pump_hysteresis_holds_accumulator_band_while_valve_cycles(params):
    acc, wb = params.accumulator, params.wheel_brakes
    plant = Plant(params, DT)
    low, high, command, half_period_s, duration_s = 100.0, 120.0, 40.0, 2.0, 600.0
    pump = HysteresisPump(low, high)  # starts off: 110 bar is inside the band

    # High side: the pump is switched on the state at the start of a step, so it can add at most one
    # step's delivery past 120 bar: 4 cm3/s * 1 ms = 0.004 cm3 -> 0.6 bar/cm3 at 120 bar -> 0.0024 bar.
    eps_high = accumulator.pressure_bar(acc, accumulator.fluid_cm3(acc, high) + acc.pump_flow_cm3_s * DT) - high
    assert eps_high == pytest.approx(acc.pump_flow_cm3_s * DT * _gas_bar_per_cm3(acc, high), rel=1e-2)
    # Low side: one step's leakage would be 0.0002 cm3, but a rise of the front pressure 0 -> 40 bar
    # draws a caliper fill (3.1 cm3) in ~80 ms, far faster than the pump's 4 cm3/s can restore it.
    # The pump is on from the first step below 100 bar and outruns the leakage, so the deepest dip is
    # one fill plus one step's leakage below 100 bar: 3.1 cm3 * 0.42 bar/cm3 = 1.3 bar.
    fill_cm3 = wb.front_volume(command)
    dip_cm3 = fill_cm3 + acc.leakage_cm3_s * DT
    eps_low = low - accumulator.pressure_bar(acc, accumulator.fluid_cm3(acc, low) - dip_cm3)
    assert 1.0 < eps_low < 1.5

    state = plant.initial_state(SOC_PCT, accumulator_bar=acc.initial_bar)
    assert state.accumulator_bar == pytest.approx(110.0)
    lowest = highest = state.accumulator_bar
    steps_per_half = round(half_period_s / DT)
    for k in range(round(duration_s / DT)):
        supply = state.accumulator_bar
        on = (k // steps_per_half) % 2 == 1  # 0 bar for 2 s, then 40 bar for 2 s, ...
        state = plant.step(
            state,
            PlantInputs(
                front_valve_active=True, front_pressure_command_bar=command if on else 0.0, pump_on=pump(supply)
            ),
        )
        # the valve output never above its supply over the step, nor above the accumulator it leaves
        assert state.front_bar <= supply, (k, state.front_bar, supply)
        assert state.front_bar <= state.accumulator_bar, (k, state.front_bar, state.accumulator_bar)
        lowest = min(lowest, state.accumulator_bar)
        highest = max(highest, state.accumulator_bar)
    assert state.speed_mps == 0.0
    assert low - eps_low <= lowest and highest <= high + eps_high, (lowest, highest)
    assert lowest < low and highest > high  # both switching thresholds were actually crossed

    # Expected cycling: the valve takes a fill every 4 s plus the leakage, 3.1/4 + 0.2 = 0.98 cm3/s
    # on average; the 100 -> 120 bar band holds 100 - 60 = 40 cm3, so off ~41 s and on
    # 40 / (4 - 0.98) ~ 13 s: a 54 s cycle. After the first 19 s fall from 110 bar that gives ~10.7
    # on-switches in 600 s; allow 2 either way for the average being only an average.
    mean_draw = fill_cm3 / (2 * half_period_s) + acc.leakage_cm3_s
    band_cm3 = accumulator.fluid_cm3(acc, high) - accumulator.fluid_cm3(acc, low)
    cycle_s = band_cm3 / mean_draw + band_cm3 / (acc.pump_flow_cm3_s - mean_draw)
    first_fall_s = (accumulator.fluid_cm3(acc, 110.0) - accumulator.fluid_cm3(acc, low)) / mean_draw
    expected_on = (duration_s - first_fall_s) / cycle_s
    assert 9.5 < expected_on < 11.5
    assert expected_on - 2 <= pump.switches_on <= expected_on + 2, pump.switches_on
    assert pump.switches_off in (pump.switches_on - 1, pump.switches_on)


# --- 2. the valve cannot raise the front pressure above its supply ------------------------------


def _valve_from_low_accumulator(params, steps: int) -> tuple[PlantState, list[PlantState]]:
    plant = Plant(params, DT)
    start = plant.initial_state(SOC_PCT, accumulator_bar=90.0)
    inputs = PlantInputs(front_valve_active=True, front_pressure_command_bar=150.0, pump_on=False)
    return start, run_steps(plant, start, inputs, steps)


def test_valve_output_limited_by_accumulator_supply(params):
    acc, wb = params.accumulator, params.wheel_brakes
    start, states = _valve_from_low_accumulator(params, 2000)
    supplies = [start.accumulator_bar] + [s.accumulator_bar for s in states[:-1]]
    for k, (s, supply) in enumerate(zip(states, supplies)):
        # within the step the valve sees the accumulator as it was at the step's start
        assert s.front_bar <= supply, (k, s.front_bar, supply)
    # fluid drawn: the accumulator falls monotonically (pump off) while the calipers fill
    acc_bars = [start.accumulator_bar] + [s.accumulator_bar for s in states]
    assert all(b <= a for a, b in zip(acc_bars, acc_bars[1:]))
    # The front and accumulator meet where the gas has given up a caliper fill at that pressure:
    # 33.3 cm3 stored at 90 bar, ~4.3 cm3 out -> about 88.5 bar (minus 0.4 cm3 of leakage over 2 s).
    end = states[-1]
    assert 88.0 < end.accumulator_bar < 89.0
    assert end.front_bar == pytest.approx(end.accumulator_bar, abs=1e-3)
    stored = accumulator.fluid_cm3(acc, 90.0)
    leaked = acc.leakage_cm3_s * len(states) * DT
    drawn = stored - end.accumulator_fluid_cm3 - leaked
    # what left the gas went into the calipers: their fill at the peak front pressure reached
    assert drawn == pytest.approx(wb.front_volume(max(s.front_bar for s in states)), rel=1e-6)
    assert end.speed_mps == 0.0


def test_valve_output_not_above_accumulator_of_same_state(params):
    _, states = _valve_from_low_accumulator(params, 2000)
    assert all(s.front_bar <= s.accumulator_bar for s in states)


# --- 3. step responses: configured lags ---------------------------------------------------------


def test_reducing_valve_pure_lag_is_exact_discrete_solution(params):
    # rate limit out of the way (1e9 bar/s = 1e6 bar per step): the lag alone
    fast = _with(params, "reducing_valve", rate_limit_bar_s=1e9)
    tau, target = params.reducing_valve.lag_s, 10.0
    plant = Plant(fast, DT)
    states = run_steps(
        plant,
        plant.initial_state(SOC_PCT),
        PlantInputs(front_valve_active=True, front_pressure_command_bar=target),
        200,
    )
    # the lag is the exact solution of a held input, so p_k = 10 (1 - exp(-k dt / tau)) up to rounding
    for k, s in enumerate(states, start=1):
        assert s.front_bar == pytest.approx(target * (1.0 - math.exp(-k * DT / tau)), rel=1e-9), k
    # 63.2 % = 1 - 1/e at t = tau: at step 20 (1 - e^-1 = 0.63212), step 19 gives 0.613
    assert _first_crossing_s(states, "front_bar", 0.632 * target) == pytest.approx(tau, abs=DT)


def test_reducing_valve_rate_limit_then_lag(params):
    plant = Plant(params, DT)
    rate, tau, target = params.reducing_valve.rate_limit_bar_s, params.reducing_valve.lag_s, 50.0
    states = run_steps(
        plant,
        plant.initial_state(SOC_PCT),
        PlantInputs(front_valve_active=True, front_pressure_command_bar=target),
        500,
    )
    # The lag alone would ask 50 * (1 - e^-0.05) = 2.4 bar in the first step; the limit allows
    # 500 bar/s * 1 ms = 0.5 bar. The limit binds while (50 - p) * 0.049 > 0.5, i.e. up to p = 39.75,
    # so at 10 ms the pressure is exactly 10 * 0.5 = 5 bar (the lag alone: 50 (1 - e^-0.5) = 19.7 bar).
    at_10ms = states[9].front_bar
    assert at_10ms <= rate * 0.010 + 1e-9
    assert at_10ms == pytest.approx(rate * 0.010, rel=1e-9)
    assert target * (1.0 - math.exp(-0.010 / tau)) > 3 * at_10ms
    steps = [b.front_bar - a.front_bar for a, b in zip(states, states[1:])]
    assert max(steps) <= rate * DT * (1 + 1e-12)
    # after the limited ramp (~80 ms) the lag closes the remaining 10 bar: 10 e^-(420/20) = 8e-9 bar
    assert states[-1].front_bar == pytest.approx(target, abs=1e-6)


def test_master_cylinder_follows_its_lag_to_static_pressure(params):
    plant = Plant(params, DT)
    force, tau = 50.0, params.master_cylinder.pressure_lag_s
    static = master_cylinder.static_pressure_bar(params.master_cylinder, force)
    assert 20.0 < static < 30.0  # (50 N * 3.5 * 6 - 40 N) / 3.87 cm2 = 26.1 bar
    states = run_steps(plant, plant.initial_state(SOC_PCT), PlantInputs(brake_pedal_force_n=force), 300)
    for k, s in enumerate(states, start=1):
        assert s.master_cylinder_bar == pytest.approx(static * (1.0 - math.exp(-k * DT / tau)), rel=1e-9), k
    assert _first_crossing_s(states, "master_cylinder_bar", 0.632 * static) == pytest.approx(tau, abs=DT)
    assert states[-1].speed_mps == 0.0


def test_rear_pressure_cascades_behind_master_cylinder(params):
    plant = Plant(params, DT)
    force = 50.0
    static = master_cylinder.static_pressure_bar(params.master_cylinder, force)
    assert params.wheel_brakes.rear_pressure_ratio == 1.0  # evenly distributed (paper)
    states = run_steps(plant, plant.initial_state(SOC_PCT), PlantInputs(brake_pedal_force_n=force), 500)
    # two lags in series (15 ms, 12 ms): the rear is behind the master cylinder while it rises
    at_15ms = states[14]
    assert 0.0 < at_15ms.rear_bar < at_15ms.master_cylinder_bar
    assert all(s.rear_bar <= s.master_cylinder_bar for s in states)
    assert _first_crossing_s(states, "rear_bar", 0.632 * static) > _first_crossing_s(
        states, "master_cylinder_bar", 0.632 * static
    )
    # after 0.5 s = 33 tau of the slower lag the residue is ~1e-14: 0.1 % is just the test's margin
    assert states[-1].rear_bar == pytest.approx(static, rel=1e-3)


# --- 4. front pressure: isolation valve open vs regen (valve active, command 0) ----------------


@pytest.mark.parametrize("force", [20.0, 40.0, 60.0])
def test_front_pass_through_and_stroke_simulator(params, force):
    plant = Plant(params, DT)
    start = plant.initial_state(SOC_PCT)
    static = master_cylinder.static_pressure_bar(params.master_cylinder, force)

    # valve inactive: the front follows the master cylinder like the rear (lags 10 and 12 ms)
    open_run = run_steps(plant, start, PlantInputs(brake_pedal_force_n=force), 500)
    for s in open_run:
        assert signals(params, s)["simulator_cm3"] == 0.0
    open_end = open_run[-1]
    assert open_end.front_bar == pytest.approx(open_end.rear_bar, rel=1e-9)
    assert open_end.front_bar == pytest.approx(static, rel=1e-9)

    # valve active, command 0 (the paper's "front pressure zero"): the front stays at zero while the
    # master cylinder and rear build up and the stroke simulator takes the master cylinder's fluid
    regen_run = run_steps(
        plant,
        start,
        PlantInputs(brake_pedal_force_n=force, front_valve_active=True, front_pressure_command_bar=0.0),
        500,
    )
    for s in regen_run:
        assert s.front_bar == 0.0 and s.front_brake_torque_nm == 0.0
        assert signals(params, s)["simulator_cm3"] > 0.0
    regen_end = regen_run[-1]
    assert regen_end.master_cylinder_bar == pytest.approx(static, rel=1e-9)
    assert regen_end.rear_bar == pytest.approx(static, rel=1e-9)

    # The simulator's springs are sized to mimic the front calipers' P-V curve (Fig. 6): at 26 bar it
    # holds 2.3 cm3 against the calipers' 2.5 cm3, so the pedal travel differs by a few percent; the
    # 30 % margin leaves room for a retuned simulator while still catching a missing or absurd one.
    travel_open = signals(params, open_end)["pedal_travel_mm"]
    travel_regen = signals(params, regen_end)["pedal_travel_mm"]
    assert travel_regen == pytest.approx(travel_open, rel=0.30)
    assert travel_open > params.master_cylinder.free_travel_mm * params.master_cylinder.pedal_ratio
    assert open_end.speed_mps == regen_end.speed_mps == 0.0


# --- 5. friction torque --------------------------------------------------------------------------


def test_axle_torque_by_hand(params):
    wb = params.wheel_brakes
    area, mu, radius = 2.4e-3, 0.38, 0.10  # configs/vehicle/yeo2002_10kw.yaml
    assert (
        wb.front_cylinder_area_m2,
        wb.rear_cylinder_area_m2,
        wb.pad_friction_coefficient,
        wb.effective_radius_m,
    ) == (area, area, mu, radius)
    # 2 wheels x P A mu x 2 faces x r: 10 bar = 1e6 Pa -> 2 * 1e6 * 2.4e-3 * 0.38 * 2 * 0.10 = 364.8 N m
    assert wheel_brakes.axle_torque_nm(wb, 10.0, front=True) == pytest.approx(364.8, rel=1e-12)
    for p_bar in (0.0, 1.0, 10.0, 37.5, 150.0):
        by_hand = 2 * p_bar * 1e5 * area * mu * 2 * radius
        assert wheel_brakes.axle_torque_nm(wb, p_bar, front=True) == pytest.approx(by_hand, rel=1e-12)
        assert wheel_brakes.axle_torque_nm(wb, p_bar, front=False) == pytest.approx(by_hand, rel=1e-12)


def test_plant_brake_torque_at_settled_pressure(params):
    wb = params.wheel_brakes
    plant = Plant(params, DT)
    # front held at 10 bar by the valve, rear from a 40 N pedal; 0.5 s is 25 valve and 40 line lags,
    # so the two ends of the step's trapezoid agree to ~1e-10 and the torque is that of the pressure
    states = run_steps(
        plant,
        plant.initial_state(SOC_PCT),
        PlantInputs(brake_pedal_force_n=40.0, front_valve_active=True, front_pressure_command_bar=10.0),
        500,
    )
    end = states[-1]
    assert end.front_bar == pytest.approx(10.0, rel=1e-9)
    assert end.front_brake_torque_nm == pytest.approx(364.8, rel=1e-9)
    assert end.front_brake_torque_nm == pytest.approx(wheel_brakes.axle_torque_nm(wb, end.front_bar, True), rel=1e-9)
    assert end.rear_brake_torque_nm == pytest.approx(wheel_brakes.axle_torque_nm(wb, end.rear_bar, False), rel=1e-9)
    assert end.speed_mps == 0.0 and end.friction_braking_j == 0.0  # no motion, no work


# --- 6. master cylinder static map --------------------------------------------------------------


def test_master_cylinder_static_map(params):
    mc = params.master_cylinder
    area = math.pi * 0.0222**2 / 4  # 22.2 mm bore: 3.871 cm2
    assert mc.area_m2 == pytest.approx(area, rel=1e-12)
    runout_pedal = mc.booster_runout_input_n / mc.pedal_ratio  # 1500 N / 3.5 = 428.6 N at the pedal
    preload_pedal = mc.return_spring_n / (mc.pedal_ratio * mc.booster_assist_ratio)  # 40 / 21 = 1.905 N

    def static(force):
        return master_cylinder.static_pressure_bar(mc, force)

    def slope(force, h=1.0):
        return (static(force + h) - static(force - h)) / (2 * h)

    # zero up to the return spring preload, positive just above it
    for force in (0.0, 1.0, preload_pedal * 0.999):
        assert static(force) == 0.0
    assert static(preload_pedal * 1.01) > 0.0
    # by hand: 50 N -> (50 * 3.5 * 6 - 40) N / 3.871 cm2 = 26.09 bar
    assert static(50.0) == pytest.approx((50 * 3.5 * 6 - 40) / area * 1e-5, rel=1e-12)
    # slope: pedal ratio x assist per area below run-out, pedal ratio per area above (1:1 booster)
    assisted = mc.pedal_ratio * mc.booster_assist_ratio / area * 1e-5  # 0.543 bar/N
    direct = mc.pedal_ratio / area * 1e-5  # 0.0904 bar/N
    for force in (50.0, 200.0, runout_pedal - 10.0):
        assert slope(force) == pytest.approx(assisted, rel=1e-9)
    for force in (runout_pedal + 10.0, 600.0, 1000.0):
        assert slope(force) == pytest.approx(direct, rel=1e-9)
    assert slope(runout_pedal - 10.0) / slope(runout_pedal + 10.0) == pytest.approx(mc.booster_assist_ratio)
    # continuous at run-out
    assert static(runout_pedal + 1e-6) - static(runout_pedal - 1e-6) == pytest.approx(0.0, abs=1e-5)


# --- 7. stroke simulator ------------------------------------------------------------------------


def test_stroke_simulator_two_springs_and_stop(params):
    sp = params.stroke_simulator
    area_mm2 = math.pi * 20.0**2 / 4  # 20 mm piston: 314.16 mm2
    assert sp.preload_n == 0.0

    def volume(p_bar):
        return stroke_simulator.volume_cm3(sp, p_bar)

    def slope(p_bar, h=0.01):
        return (volume(p_bar + h) - volume(p_bar - h)) / (2 * h)

    # second spring engages at spring1 x gap / area: 55 N/mm * 5.7 mm / 314.16 mm2 = 0.998 N/mm2 = 9.98 bar
    engage_bar = sp.spring1_n_mm * sp.spring2_gap_mm / area_mm2 * 10.0
    assert engage_bar == pytest.approx(9.979, abs=1e-3)
    # dV/dP = A^2 / k per N/mm2 -> A^2 / k * 0.1 mm3/bar: 0.179 cm3/bar on spring 1, 0.0333 on both
    soft = area_mm2**2 / sp.spring1_n_mm * 0.1 * 1e-3
    stiff = area_mm2**2 / (sp.spring1_n_mm + sp.spring2_n_mm) * 0.1 * 1e-3
    # end stop at 20 mm: 6.28 cm3, reached at (55 * 5.7 + 296 * 14.3) N / 314.16 mm2 = 144.7 bar
    cap_cm3 = sp.max_travel_mm * area_mm2 * 1e-3
    stop_bar = (
        (
            sp.spring1_n_mm * sp.spring2_gap_mm
            + (sp.spring1_n_mm + sp.spring2_n_mm) * (sp.max_travel_mm - sp.spring2_gap_mm)
        )
        / area_mm2
        * 10.0
    )
    assert stop_bar == pytest.approx(144.71, abs=0.01)

    assert volume(0.0) == 0.0
    assert volume(-5.0) == 0.0
    pressures = [0.1 * k for k in range(2001)]  # 0 .. 200 bar
    volumes = [volume(p) for p in pressures]
    assert all(b >= a for a, b in zip(volumes, volumes[1:]))
    assert all(b > a for p, a, b in zip(pressures, volumes, volumes[1:]) if p < stop_bar - 0.1)
    for p_bar in (1.0, 5.0, engage_bar - 0.5):
        assert slope(p_bar) == pytest.approx(soft, rel=1e-6)
    for p_bar in (engage_bar + 0.5, 50.0, 140.0):
        assert slope(p_bar) == pytest.approx(stiff, rel=1e-6)
    assert volume(engage_bar) == pytest.approx(sp.spring2_gap_mm * area_mm2 * 1e-3, rel=1e-9)
    for p_bar in (stop_bar, 150.0, 200.0, 1000.0):
        assert volume(p_bar) == pytest.approx(cap_cm3, rel=1e-9)
    assert volume(stop_bar - 1.0) < cap_cm3


# --- 8. accumulator gas law ---------------------------------------------------------------------


def test_accumulator_gas_law(params):
    acc = params.accumulator
    assert (acc.gas_volume_l, acc.precharge_bar, acc.polytropic_index) == (0.30, 80.0, 1.0)
    v0, p0 = 300.0, 80.0  # cm3, bar
    for p_bar in range(85, 151):
        fluid = accumulator.fluid_cm3(acc, float(p_bar))
        assert accumulator.pressure_bar(acc, fluid) == pytest.approx(p_bar, rel=1e-12)
    # isothermal p (V0 - V) = p0 V0: V = V0 (1 - p0 / p): 100 bar -> 60 cm3, 120 bar -> 100 cm3
    assert accumulator.fluid_cm3(acc, 100.0) == pytest.approx(v0 * (1 - p0 / 100.0), rel=1e-12)
    assert accumulator.fluid_cm3(acc, 100.0) == pytest.approx(60.0, rel=1e-12)
    assert accumulator.fluid_cm3(acc, 120.0) == pytest.approx(v0 * (1 - p0 / 120.0), rel=1e-12)
    assert accumulator.fluid_cm3(acc, 120.0) == pytest.approx(100.0, rel=1e-12)
    # at or below pre-charge no fluid is stored; empty, the outlet sees the reservoir
    assert accumulator.fluid_cm3(acc, p0) == 0.0
    assert accumulator.fluid_cm3(acc, 50.0) == 0.0
    assert accumulator.pressure_bar(acc, 0.0) == 0.0
    # one pump step at 120 bar: 0.004 cm3 * p^2 / (p0 V0) = 0.004 * 0.6 = 0.0024 bar
    rise = accumulator.pressure_bar(acc, 100.0 + acc.pump_flow_cm3_s * DT) - 120.0
    assert rise == pytest.approx(0.0024, rel=1e-3)
