"""The BCU's forms beyond the paper (hil/bcu/regen.py, docs/model.md#regen-algorithm): the pressure filter,
the regen request's rate limit, algorithm I with the driveline's efficiency and the engine's drag, and
eq. (3)'s literal form; and the errors a vehicle file gets for bad values of them.

Numbers shared by the hand cases (both shipped cars have the same brakes and driveline):
  front axle torque per bar k = 2 wheels x A mu 2 r x 1e5 Pa/bar = 36.48 N m/bar
  N = 5.763; the BCU's eta = 0.873 (0.90 x 0.97), so at i = 1 a shaft torque reaches the wheels x 5.763 / 0.873
  = 6.6014 (the wheels drive the shaft)
  engine drag estimate at 300 rad/s = 2864.8 r/min, n = 2.8648: 8.639 + n (1.528 + 0.382 n) = 16.151 N m
"""

from __future__ import annotations

import dataclasses
import functools
import math
import random

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.bcu.regen import (
    BrakeGeometry,
    Measurements,
    RegenParams,
    command,
    engine_drag_nm,
    filter_gain,
    filter_pressure,
    rise_step_nm,
)
from hil.config import vehicle_from_mapping
from hil.io.files.config import CONFIG_DIR, load_vehicle
from hil.params import ConfigError

K = 36.48  # N m/bar, front axle
GEAR_DL = 5.763 / 0.873  # wheel torque per shaft torque at i = 1, driveline form
N_300 = 300.0 * 30.0 / math.pi / 1000.0  # 300 rad/s in 1000 r/min
DRAG_300 = 8.639 + N_300 * (1.528 + 0.382 * N_300)  # N m, the BCU's drag estimate there
CYCLE_S = 0.010  # the BCU's cycle (BCU_BrakeCmd's GenMsgCycleTime)


@functools.cache
def car(name: str) -> tuple[RegenParams, BrakeGeometry]:
    cfg = load_vehicle(name)
    p = cfg.plant
    g = BrakeGeometry(
        p.wheel_brakes.front_cylinder_area_m2,
        p.wheel_brakes.rear_cylinder_area_m2,
        p.wheel_brakes.pad_friction_coefficient,
        p.wheel_brakes.effective_radius_m,
        p.vehicle.final_drive_ratio,
        p.motor.max_torque_nm,
        p.motor.max_power_kw * 1e3,
        p.motor.max_speed_rpm * math.pi / 30.0,
    )
    return cfg.regen, g


def meas(p_m=8.0, v=50.0, w=300.0, i=1.0, soc=60.0, charge_w=30e3, actual=0.0, locked=True) -> Measurements:
    return Measurements(p_m, v, w, i, soc, charge_w, actual, locked)


def forms(p: RegenParams, **kw) -> RegenParams:
    return dataclasses.replace(p, **kw)


# -- the pressure filter ---------------------------------------------------------------------------


def test_filter_is_the_exact_first_order_lag_at_the_bcu_cycle():
    p, _ = car("yeo2002_10kw")
    assert p.pressure_filter_s == 0.03  # the default the numbers below assume
    a = filter_gain(p, CYCLE_S)
    y = filter_pressure(a, math.nan, 0.0)  # starts settled at its first reading
    assert y == 0.0
    for _ in range(3):  # three cycles of a unit step: one time constant
        y = filter_pressure(a, y, 1.0)
    assert y == pytest.approx(1.0 - math.exp(-1.0), abs=1e-12)


def test_no_filter_passes_the_reading_bit_for_bit_and_nan_restarts_it():
    p, _ = car("yeo2002_10kw")
    a0 = filter_gain(forms(p, pressure_filter_s=0.0), CYCLE_S)
    assert a0 == 1.0 and filter_pressure(a0, 0.1, 0.3) == 0.3  # not 0.1 + (0.3 - 0.1) (1 ulp off)
    a = filter_gain(p, CYCLE_S)
    assert math.isnan(filter_pressure(a, 5.0, math.nan))  # a reading that is no number: no filtered value
    assert filter_pressure(a, math.nan, 7.0) == 7.0  # and the next good one starts it again


def test_filter_takes_sensor_noise_down_as_its_gain_says():
    # white noise through y += a (u - y) has variance sigma^2 a / (2 - a); 20000 cycles with the lag's
    # correlation (rho = 1 - a = 0.717) are about 6400 independent ones: the standard deviation's estimate
    # is good to 0.9 %, so 3 % is more than three of its standard errors
    p, _ = car("yeo2002_10kw")
    a = filter_gain(p, CYCLE_S)
    rng = random.Random(16)
    y, out = math.nan, []
    for _ in range(20000):
        y = filter_pressure(a, y, 8.0 + rng.gauss(0.0, 0.05))
        out.append(y)
    out = out[100:]  # past the start
    mean = sum(out) / len(out)
    std = math.sqrt(sum((x - mean) ** 2 for x in out) / len(out))
    assert std == pytest.approx(0.05 * math.sqrt(a / (2.0 - a)), rel=0.03)
    assert std < 0.45 * 0.05  # 0.05 bar of noise comes out as 0.0203 bar


def test_filtered_demand_bounds_only_algorithm_i_the_friction_follows_the_reading():
    p, g = car("yeo2002_30kw")  # 75 N m available: the demand limits the regen
    m = meas(p_m=4.0)
    cmd = command(p, g, m, "I", "open", demand_bar=3.0)
    assert cmd.wheel_regen_torque_nm == pytest.approx(3.0 * K)  # algorithm I on the filtered 3 bar
    # eq. (4) on the reading itself: the 1 bar the filter has not yet seen goes to the front friction
    assert cmd.front_pressure_bar == pytest.approx(1.0, abs=1e-12)
    assert command(p, g, m, "I", "open", demand_bar=None) == command(p, g, m, "I", "open", demand_bar=4.0)


# -- the regen request's rate limit ----------------------------------------------------------------


def test_rate_limit_bounds_the_request_and_eq3_lowers_the_front_only_by_what_is_asked():
    p, g = car("yeo2002_10kw")
    step = rise_step_nm(p, CYCLE_S)
    assert step == pytest.approx(1.0)  # 100 N m/s over a 10 ms cycle
    free = command(p, g, meas(), "I", "open")
    assert free.regen_torque_nm == 25.0  # the half-torque cap of this point
    held = command(p, g, meas(), "I", "open", regen_ceiling_nm=10.0 + step)
    assert held.regen_torque_nm == 11.0
    # open blending: P_F = P_m - i N T_REG / k with the limited T_REG (8 - 5.763 x 11 / 36.48 = 6.262 bar),
    # so friction + regen = the demand while the regen rises
    assert held.front_pressure_bar == pytest.approx(8.0 - 5.763 * 11.0 / K, abs=1e-12)
    assert held.front_pressure_bar * K + 5.763 * held.regen_torque_nm == pytest.approx(8.0 * K, abs=1e-9)


def test_rate_limit_never_holds_regen_up_when_it_must_go():
    # falling is not limited: the ceiling bounds the request from above only, so below V1, with the
    # pedal released, with no charge power or in fail-safe the request is 0 at once, whatever came before
    p, g = car("yeo2002_10kw")
    high = 25.0 + rise_step_nm(p, CYCLE_S)
    assert command(p, g, meas(v=9.0), "I", "open", regen_ceiling_nm=high).regen_torque_nm == 0.0
    assert command(p, g, meas(p_m=0.1), "I", "open", regen_ceiling_nm=high).regen_torque_nm == 0.0
    assert command(p, g, meas(charge_w=0.0), "I", "open", regen_ceiling_nm=high).regen_torque_nm == 0.0
    assert rise_step_nm(forms(p, regen_rise_nm_s=None), CYCLE_S) == math.inf  # null: no limit


# -- algorithm I with the driveline -----------------------------------------------------------------


def test_engine_drag_estimate_is_the_shipped_engine_s_friction_and_accessories():
    from hil.plant.engine import friction_torque_nm

    cfg = load_vehicle("yeo2002_10kw")
    p = cfg.regen
    assert engine_drag_nm(p, 300.0) == pytest.approx(DRAG_300, abs=1e-12)
    # the plant's fuel-cut drag (Chen-Flynn friction) plus the accessories' 1 N m, to within the
    # defaults' rounding to three decimals (at most 0.001 + 0.001 n + 0.001 n^2 N m)
    for rpm in (980.0, 1500.0, 3000.0, 6000.0):
        w = rpm * math.pi / 30.0
        plant = friction_torque_nm(cfg.plant.engine, w) + cfg.plant.engine.aux_loss_nm
        assert engine_drag_nm(p, w) == pytest.approx(plant, abs=0.05), rpm
    # at and below 880 r/min none: the plant refuels the engine below 840 (1.05 x idle), and the BCU's
    # estimate must be gone before the drag is (too much estimated drag is braking lost)
    assert engine_drag_nm(p, 879.99 * math.pi / 30.0) == 0.0
    # between, a share in proportion over the 100 r/min fade (under the drag: the front over-brakes a
    # little rather than step by the whole share in one cycle): half at 930 r/min
    w = 930.0 * math.pi / 30.0
    full = friction_torque_nm(cfg.plant.engine, w) + cfg.plant.engine.aux_loss_nm
    assert engine_drag_nm(p, w) == pytest.approx(0.5 * full, abs=0.03)
    assert engine_drag_nm(forms(p, engine_drag_fade_rpm=0.0), 880.1 * math.pi / 30.0) > 9.0  # 0: a step


def test_driveline_form_counts_efficiency_and_drag_10kw():
    p, g = car("yeo2002_10kw")
    p = forms(p, front_axle_form="driveline")
    cmd = command(p, g, meas(), "I", "open")
    # 25 N m at the wheels over eta: 6.6014 x 25 = 165.03 N m; drag 6.6014 x 16.151 = 106.62 N m; the
    # demand 8 x 36.48 = 291.84 leaves 185.22 for regen, so the cap binds: T_REG 25 N m
    assert cmd.regen_torque_nm == 25.0
    assert cmd.wheel_regen_torque_nm == pytest.approx(GEAR_DL * 25.0)
    friction = cmd.front_pressure_bar * K
    assert friction + cmd.wheel_regen_torque_nm + GEAR_DL * DRAG_300 == pytest.approx(8.0 * K, abs=1e-9)  # eq. (5)
    assert cmd.front_pressure_bar == pytest.approx(0.5533, abs=1e-4)  # (291.84 - 165.03 - 106.62) / 36.48


def test_driveline_form_limits_a_large_motor_to_the_demand_less_the_drag_30kw():
    p, g = car("yeo2002_30kw")
    p = forms(p, front_axle_form="driveline")
    cmd = command(p, g, meas(), "I", "open")
    # 75 N m would give 495 N m at the wheels: algorithm I keeps 291.84 - 106.62 = 185.22 N m of it
    assert cmd.wheel_regen_torque_nm == pytest.approx(8.0 * K - GEAR_DL * DRAG_300, abs=1e-9)
    assert cmd.regen_torque_nm == pytest.approx((8.0 * K - GEAR_DL * DRAG_300) / GEAR_DL, abs=1e-9)  # 28.06 N m
    assert cmd.front_pressure_bar == 0.0


def test_driveline_form_no_drag_with_the_clutch_open_and_no_regen_when_drag_covers_the_demand():
    p, g = car("yeo2002_30kw")
    p = forms(p, front_axle_form="driveline")
    open_clutch = command(p, g, meas(locked=False, actual=0.0), "I", "open")
    assert open_clutch.wheel_regen_torque_nm == pytest.approx(8.0 * K)  # all of the demand is regen's
    light = command(p, g, meas(p_m=2.0), "I", "open")  # 72.96 N m asked, 106.62 N m of drag already
    assert light.regen_torque_nm == 0.0 and light.front_pressure_bar == 0.0


@settings(max_examples=300, deadline=None)
@given(
    p_m=st.floats(0.0, 60.0),
    v=st.floats(0.0, 150.0),
    w=st.floats(0.0, 700.0),
    i=st.floats(0.455, 2.47),
    soc=st.floats(20.0, 95.0),
    actual=st.floats(0.0, 75.0),
    locked=st.booleans(),
    blending=st.sampled_from(("open", "closed")),
    name=st.sampled_from(("yeo2002_10kw", "yeo2002_30kw")),
)
def test_driveline_form_front_total_is_the_demand(p_m, v, w, i, soc, actual, locked, blending, name):
    """Eq. (5) with the driveline: friction + regen at the wheels + drag at the wheels = T_F whenever the
    drag does not exceed it by itself (then no regen and no friction: the drag alone brakes the front)."""
    p, g = car(name)
    p = forms(p, front_axle_form="driveline")
    m = meas(p_m=p_m, v=v, w=w, i=i, soc=soc, actual=actual, locked=locked)
    cmd = command(p, g, m, "I", blending)
    gear = i * 5.763 / 0.873
    drag = gear * engine_drag_nm(p, w) if locked and w > 0.0 else 0.0
    regen = cmd.wheel_regen_torque_nm if blending == "open" else min(gear * actual, cmd.wheel_regen_torque_nm)
    demand = p_m * K
    assert 0.0 <= cmd.front_pressure_bar <= p_m
    if p_m >= p.brake_detect_bar and demand >= drag:
        assert cmd.front_pressure_bar * K + regen + drag == pytest.approx(demand, abs=1e-9)
    elif p_m >= p.brake_detect_bar:
        assert cmd.regen_torque_nm == 0.0 and cmd.front_pressure_bar == 0.0


# -- eq. (3) as printed -----------------------------------------------------------------------------


def test_literal_eq3_lowers_the_front_by_twice_the_split():
    p, g = car("yeo2002_10kw")
    split = command(p, g, meas(i=0.5), "I", "open")
    literal = command(forms(p, eq3_form="literal"), g, meas(i=0.5), "I", "open")
    # 25 N m in overdrive: i N T_REG = 0.5 x 5.763 x 25 = 72.04 N m; split 72.04 / 36.48 = 1.975 bar (the
    # scenarios' 1.8-2.2), literal on one caliper's A mu 2r = 18.24 N m/bar: 3.95 bar (the paper's 3-5)
    assert 8.0 - split.front_pressure_bar == pytest.approx(0.5 * 5.763 * 25.0 / K, abs=1e-12)
    assert 8.0 - literal.front_pressure_bar == pytest.approx(0.5 * 5.763 * 25.0 / (K / 2.0), abs=1e-12)
    assert literal.regen_torque_nm == split.regen_torque_nm


# -- the vehicle file's errors ----------------------------------------------------------------------


def vehicle_with(**regen) -> dict:
    data = yaml.safe_load((CONFIG_DIR / "vehicle" / "yeo2002_10kw.yaml").read_text())
    data["regen"].update(regen)
    return data


@pytest.mark.parametrize(
    ("regen", "message"),
    [
        ({"front_axle_form": "wheels"}, "regen.front_axle_form: must be paper or driveline, got 'wheels'"),
        ({"eq3_form": "printed"}, "regen.eq3_form: must be split or literal, got 'printed'"),
        (
            {"eq3_form": "literal", "front_axle_form": "driveline"},
            "regen.eq3_form: literal is the paper's print, for the paper's front_axle_form",
        ),
        ({"pressure_filter_s": 0.5}, "regen.pressure_filter_s: 0.5 s is outside 0..0.2 s"),
        ({"pressure_filter_s": -0.01}, "regen.pressure_filter_s: must be >= 0"),
        ({"regen_rise_nm_s": 0.0}, "regen.regen_rise_nm_s: must be > 0"),
        ({"regen_rise_nm_s": 0.5}, "regen.regen_rise_nm_s: 0.5 N m/s is outside 1..10000 N m/s"),
        ({"driveline_efficiency": 1.2}, "regen.driveline_efficiency: must be <= 1"),
        ({"engine_drag_nm": 400.0}, "regen.engine_drag_nm: 400 N m is outside 0..300 N m"),
        ({"engine_drag_above_rpm": -1.0}, "regen.engine_drag_above_rpm: must be >= 0"),
    ],
)
def test_bad_forms_are_config_errors_naming_the_key(regen, message):
    with pytest.raises(ConfigError) as e:
        vehicle_from_mapping(vehicle_with(**regen), "my_car.yaml")
    assert str(e.value).startswith("my_car.yaml: regen.") and message in str(e.value), str(e.value)


def test_forms_default_to_the_paper_and_are_taken_from_the_file():
    cfg = vehicle_from_mapping(vehicle_with(), "my_car.yaml")
    assert (cfg.regen.front_axle_form, cfg.regen.eq3_form) == ("paper", "split")
    cfg = vehicle_from_mapping(
        vehicle_with(front_axle_form="driveline", regen_rise_nm_s=None, pressure_filter_s=0.0), "my_car.yaml"
    )
    assert cfg.regen.front_axle_form == "driveline" and cfg.regen.regen_rise_nm_s is None
    assert cfg.regen.pressure_filter_s == 0.0
