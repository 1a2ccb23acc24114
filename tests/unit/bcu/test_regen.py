"""The BCU's regenerative braking algorithm (Yeo & Kim 2002, Fig. 2-4, eqs. 1-5), hil/bcu/regen.py.

Hand-computed cases, one per branch of Fig. 4, then properties over the physical input ranges, then
the shapes of the weight factors W1(SOC) (Fig. 3a) and W2(v) (Fig. 3b).

Numbers shared by the hand cases (both shipped cars have the same brakes and driveline):
  front axle torque per bar = 2 wheels x A mu 2 r x 1e5 Pa/bar
                            = 2 x 2.4e-3 x 0.38 x 2 x 0.10 x 1e5 = 36.48 N m/bar
  N = 5.763; motor max speed 6500 r/min = 6500 pi/30 = 680.68 rad/s
  10 kW car: T_max 50 N m, base speed 10000/50 = 200 rad/s, regen cap 0.5 x 50 = 25 N m
  30 kW car: T_max 150 N m, base speed 30000/150 = 200 rad/s, regen cap 0.5 x 150 = 75 N m
"""

from __future__ import annotations

import functools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.bcu.regen import (
    BrakeGeometry,
    Command,
    Measurements,
    axle_nm_per_bar,
    command,
    motor_regen_capability_nm,
    w1_soc,
    w2_speed,
)
from hil.io.files.config import load_vehicle

CARS = ("yeo2002_10kw", "yeo2002_30kw")
ALGORITHMS = ("I", "II")
NM_PER_BAR = 36.48  # front axle, hand-computed above
N = 5.763


@functools.cache
def car(name: str):
    """(RegenParams, BrakeGeometry) of a shipped parameter set."""
    cfg = load_vehicle(name)
    p = cfg.plant
    g = BrakeGeometry(
        front_cylinder_area_m2=p.wheel_brakes.front_cylinder_area_m2,
        rear_cylinder_area_m2=p.wheel_brakes.rear_cylinder_area_m2,
        pad_friction_coefficient=p.wheel_brakes.pad_friction_coefficient,
        effective_radius_m=p.wheel_brakes.effective_radius_m,
        final_drive_ratio=p.vehicle.final_drive_ratio,
        motor_max_torque_nm=p.motor.max_torque_nm,
        motor_max_power_w=p.motor.max_power_kw * 1e3,
        motor_max_speed_rad_s=p.motor.max_speed_rpm * math.pi / 30.0,
    )
    return cfg.regen, g


def meas(p_m=8.0, v=50.0, w=300.0, i=1.0, soc=60.0, charge_w=30e3, actual=0.0) -> Measurements:
    """The base case of the hand computations, with the named fields changed."""
    return Measurements(
        master_cylinder_bar=p_m,
        vehicle_speed_kmh=v,
        motor_speed_rad_s=w,
        cvt_ratio=i,
        soc_pct=soc,
        charge_limit_w=charge_w,
        regen_actual_nm=actual,
    )


def assert_command(c: Command, *, t_reg, p_f, t_r, t_f, regulate=True):
    assert c.regulate is regulate
    assert c.regen_torque_nm == pytest.approx(t_reg, rel=1e-9, abs=1e-12)
    assert c.front_pressure_bar == pytest.approx(p_f, rel=1e-9, abs=1e-12)
    assert c.wheel_regen_torque_nm == pytest.approx(t_r, rel=1e-9, abs=1e-12)
    assert c.front_demand_nm == pytest.approx(t_f, rel=1e-9, abs=1e-12)


# --- the shipped parameters the hand cases rely on ------------------------------------------------


@pytest.mark.parametrize("name", CARS)
def test_parameters_are_the_ones_the_hand_cases_assume(name):
    p, g = car(name)
    assert (p.v1_kmh, p.v2_kmh) == (10.0, 20.0)
    assert (p.soc_full_weight_pct, p.soc_zero_weight_pct) == (80.0, 90.0)
    assert p.torque_fraction_of_max == 0.5
    assert p.brake_detect_bar == 0.3
    assert axle_nm_per_bar(g.front_cylinder_area_m2, g) == pytest.approx(NM_PER_BAR, rel=1e-12)
    assert axle_nm_per_bar(g.rear_cylinder_area_m2, g) == pytest.approx(NM_PER_BAR, rel=1e-12)
    assert g.final_drive_ratio == N
    assert g.motor_max_speed_rad_s == pytest.approx(680.678, abs=1e-3)


# --- hand-computed cases: one per branch of Fig. 4 --------------------------------------------------


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_regen_below_demand_friction_makes_up_the_rest(algorithm):
    # 10 kW, P_m 8 bar, 50 km/h (W2 = 1), SOC 60 % (W1 = 1), 300 rad/s, i = 1.0, 30 kW charge limit.
    # T_F   = 8 x 36.48 = 291.84 N m
    # T_m   = 25 N m: 300 rad/s is in the constant-power region (10000/300 = 33.3 N m), capped at 25
    # battery: 30000/300 = 100 N m, does not bind
    # T_REG = 1 x 1 x 25 = 25 N m;  T_R = 1.0 x 5.763 x 25 = 144.075 N m < T_F: both algorithms alike
    # dP    = 144.075 / 36.48 = 3.94942 bar (the paper's 3-5 bar with the 10 kW motor)
    # P_F   = 8 - 3.94942 = 4.05058 bar
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(), algorithm, "open")
    assert_command(c, t_reg=25.0, p_f=8.0 - 144.075 / 36.48, t_r=144.075, t_f=291.84)
    assert c.front_pressure_bar == pytest.approx(4.050576, abs=1e-6)
    assert 3.0 <= 8.0 - c.front_pressure_bar <= 5.0
    # eq. (5): T_F = T_R + T_f
    assert c.wheel_regen_torque_nm + c.front_pressure_bar * NM_PER_BAR == pytest.approx(291.84, rel=1e-12)


def test_b_regen_above_demand_algorithm_I_limits_it_to_the_demand():
    # 10 kW, P_m 2 bar, i = 2.47 (low gear), otherwise as in (a).
    # T_F = 2 x 36.48 = 72.96 N m;  iN = 2.47 x 5.763 = 14.23461
    # available T_R = 14.23461 x 25 = 355.86525 N m > T_F
    # algorithm I: T_R = T_F = 72.96, T_REG = 72.96 / 14.23461 = 5.12554 N m, P_F = 2 - 72.96/36.48 = 0
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(p_m=2.0, i=2.47), "I", "open")
    assert_command(c, t_reg=72.96 / (2.47 * 5.763), p_f=0.0, t_r=72.96, t_f=72.96)
    assert c.regen_torque_nm == pytest.approx(5.12554, abs=1e-5)


def test_b_regen_above_demand_algorithm_II_keeps_it_and_front_pressure_stays_at_zero():
    # as above; algorithm II: T_REG = 25, T_R = 355.86525 N m (over-brakes, Fig. 13)
    # dP = 355.86525 / 36.48 = 9.7551 bar > P_m, so P_F = max(0, 2 - 9.7551) = 0, never negative
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(p_m=2.0, i=2.47), "II", "open")
    assert_command(c, t_reg=25.0, p_f=0.0, t_r=355.86525, t_f=72.96)
    assert c.front_pressure_bar == 0.0


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("v", [0.0, 8.0, 10.0])
def test_c_at_or_below_v1_no_regen_and_front_pressure_is_the_master_cylinders(algorithm, v):
    # W2 = 0 at v <= V1 = 10 km/h: T_REG = 0, dP = 0, P_F = P_m = 8 bar, T_F = 291.84 N m
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(v=v), algorithm, "open")
    assert_command(c, t_reg=0.0, p_f=8.0, t_r=0.0, t_f=291.84)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_d_between_v1_and_v2_regen_fades_linearly(algorithm):
    # 15 km/h: W2 = (15 - 10)/(20 - 10) = 0.5; 100 rad/s, i = 1.0
    # T_m = 25 (constant-torque region: 50 N m, capped at 25); battery 30000/100 = 300 N m, no bind
    # T_REG = 0.5 x 25 = 12.5;  T_R = 5.763 x 12.5 = 72.0375;  dP = 72.0375/36.48 = 1.97471 bar
    # P_F = 8 - 1.97471 = 6.02529 bar
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(v=15.0, w=100.0), algorithm, "open")
    assert_command(c, t_reg=12.5, p_f=8.0 - 72.0375 / 36.48, t_r=72.0375, t_f=291.84)
    assert c.front_pressure_bar == pytest.approx(6.025288, abs=1e-6)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_e_soc_85_halves_the_regen(algorithm):
    # W1(85 %) = (90 - 85)/(90 - 80) = 0.5; as in (a) otherwise
    # T_REG = 0.5 x 25 = 12.5;  T_R = 72.0375;  P_F = 8 - 1.97471 = 6.02529 bar
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(soc=85.0), algorithm, "open")
    assert_command(c, t_reg=12.5, p_f=8.0 - 72.0375 / 36.48, t_r=72.0375, t_f=291.84)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("soc", [90.0, 95.0, 100.0])
def test_e_soc_at_or_above_90_no_regen(algorithm, soc):
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(soc=soc), algorithm, "open")
    assert_command(c, t_reg=0.0, p_f=8.0, t_r=0.0, t_f=291.84)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_f_battery_charge_limit_binds(algorithm):
    # 3 kW at 300 rad/s: 3000/300 = 10 N m < 25 N m available
    # T_REG = 10;  T_R = 57.63;  dP = 57.63/36.48 = 1.57977 bar;  P_F = 6.42023 bar
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(charge_w=3e3), algorithm, "open")
    assert_command(c, t_reg=10.0, p_f=8.0 - 57.63 / 36.48, t_r=57.63, t_f=291.84)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("charge_w", [0.0, -500.0])
def test_f_no_charge_power_no_regen(algorithm, charge_w):
    # a full / faulted battery (limit 0, or a negative limit read as 0): T_REG = 0, P_F = P_m
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(charge_w=charge_w), algorithm, "open")
    assert_command(c, t_reg=0.0, p_f=8.0, t_r=0.0, t_f=291.84)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("w", [0.0, 6500 * math.pi / 30, 700.0])
def test_g_motor_at_standstill_or_at_or_above_max_speed_no_regen(algorithm, w):
    # w = 0: no power to recover (and no charge_limit/w); w >= 680.68 rad/s: outside Fig. 2
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(w=w), algorithm, "open")
    assert_command(c, t_reg=0.0, p_f=8.0, t_r=0.0, t_f=291.84)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_h_below_brake_detect_no_regen_valve_passes_the_master_cylinder(algorithm):
    # 0.2 bar < 0.3 bar: the driver is not braking (sensor noise); P_F = P_m = 0.2 bar,
    # T_F = 0.2 x 36.48 = 7.296 N m, the valve keeps regulating
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(p_m=0.2), algorithm, "open")
    assert_command(c, t_reg=0.0, p_f=0.2, t_r=0.0, t_f=7.296, regulate=True)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_h_at_brake_detect_regen_starts(algorithm):
    # 0.3 bar: T_F = 10.944 N m; available T_R = 144.075 > T_F
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(p_m=0.3), algorithm, "open")
    assert c.regen_torque_nm > 0.0
    assert c.front_pressure_bar == 0.0


@pytest.mark.parametrize(
    "name, w, expected",
    [
        # 10 kW: cap 25 N m
        ("yeo2002_10kw", 0.0, 25.0),  # constant torque 50, capped
        ("yeo2002_10kw", 100.0, 25.0),  # constant torque 50 (100 x 50 = 5 kW <= 10 kW), capped
        ("yeo2002_10kw", 200.0, 25.0),  # base speed: 50, capped
        ("yeo2002_10kw", 300.0, 25.0),  # constant power 10000/300 = 33.3, capped
        ("yeo2002_10kw", 400.0, 25.0),  # constant power 10000/400 = 25 = cap
        ("yeo2002_10kw", 500.0, 20.0),  # constant power 10000/500 = 20 < cap: the envelope binds
        ("yeo2002_10kw", 680.0, 10000 / 680),
        ("yeo2002_10kw", 681.0, 0.0),  # above 6500 r/min
        # 30 kW: cap 75 N m
        ("yeo2002_30kw", 100.0, 75.0),  # constant torque 150, capped
        ("yeo2002_30kw", 300.0, 75.0),  # constant power 30000/300 = 100, capped
        ("yeo2002_30kw", 500.0, 60.0),  # constant power 30000/500 = 60 < cap
        ("yeo2002_30kw", 700.0, 0.0),
    ],
)
def test_i_motor_capability_constant_torque_then_constant_power(name, w, expected):
    p, g = car(name)
    assert motor_regen_capability_nm(p, g, w) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_i_constant_power_region_limits_the_regen(algorithm):
    # 10 kW at 500 rad/s: T_m = 10000/500 = 20 N m; battery 30000/500 = 60, no bind
    # T_R = 5.763 x 20 = 115.26;  dP = 115.26/36.48 = 3.15954;  P_F = 4.84046 bar
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(w=500.0), algorithm, "open")
    assert_command(c, t_reg=20.0, p_f=8.0 - 115.26 / 36.48, t_r=115.26, t_f=291.84)


def test_j_30kw_regen_above_demand_algorithm_I():
    # 30 kW, base case (P_m 8 bar, 300 rad/s, i = 1.0): T_m = min(30000/300 = 100, cap 75) = 75;
    # battery 30000/300 = 100, no bind.  Available T_R = 5.763 x 75 = 432.225 > T_F = 291.84
    # algorithm I: T_R = 291.84, T_REG = 291.84/5.763 = 50.6403 N m, P_F = 0 (Fig. 13, 1st stop)
    p, g = car("yeo2002_30kw")
    c = command(p, g, meas(), "I", "open")
    assert_command(c, t_reg=291.84 / 5.763, p_f=0.0, t_r=291.84, t_f=291.84)
    assert c.regen_torque_nm == pytest.approx(50.6403, abs=1e-4)


def test_j_30kw_regen_above_demand_algorithm_II_uses_the_full_cap():
    # algorithm II: T_REG = 75 N m (half the 150 N m, Fig. 13b), T_R = 432.225 N m, P_F = 0
    p, g = car("yeo2002_30kw")
    c = command(p, g, meas(), "II", "open")
    assert_command(c, t_reg=75.0, p_f=0.0, t_r=432.225, t_f=291.84)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_j_30kw_demand_above_regen_both_algorithms_blend(algorithm):
    # P_m 20 bar: T_F = 20 x 36.48 = 729.6 N m > 432.225 (Fig. 13, 2nd stop)
    # dP = 432.225/36.48 = 11.84827 bar;  P_F = 20 - 11.84827 = 8.15173 bar
    p, g = car("yeo2002_30kw")
    c = command(p, g, meas(p_m=20.0), algorithm, "open")
    assert_command(c, t_reg=75.0, p_f=20.0 - 432.225 / 36.48, t_r=432.225, t_f=729.6)


@pytest.mark.parametrize("algorithm", ["", "i", "III", "1", None])
def test_k_unknown_algorithm_raises(algorithm):
    p, g = car("yeo2002_10kw")
    with pytest.raises(ValueError, match="algorithm"):
        command(p, g, meas(), algorithm, "open")


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("p_m", [-0.05, -5.0])
def test_l_negative_master_cylinder_pressure_reads_as_zero(algorithm, p_m):
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(p_m=p_m), algorithm, "open")
    assert_command(c, t_reg=0.0, p_f=0.0, t_r=0.0, t_f=0.0)


# --- closed-loop blending: the front is lowered by what the motor applied -----------------------------


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_m_closed_loop_with_the_requested_torque_applied_is_the_open_loop_command(algorithm):
    # case a: 25 N m asked and applied, i = 1: dP = 144.075 / 36.48 bar either way
    p, g = car("yeo2002_10kw")
    assert command(p, g, meas(actual=25.0), algorithm, "closed") == command(p, g, meas(), algorithm, "open")


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("actual", [0.0, -3.0, 10.0])
def test_m_closed_loop_lowers_the_front_only_by_the_torque_applied(algorithm, actual):
    # a motor that applies nothing (clutch open, no response) or 10 of 25 N m: friction makes up the rest;
    # the request is unchanged (the motor may still follow it) and a negative reading counts as none
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(actual=actual), algorithm, "closed")
    applied = max(actual, 0.0) * N
    assert_command(c, t_reg=25.0, p_f=8.0 - applied / NM_PER_BAR, t_r=144.075, t_f=291.84)


def test_m_closed_loop_never_lowers_the_front_by_more_than_is_asked_now():
    # regen fading (V2 -> V1): last cycle's 25 N m applied, 12.5 N m asked now: the front is lowered by 12.5
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(v=15.0, w=100.0, actual=25.0), "I", "closed")
    assert_command(c, t_reg=12.5, p_f=8.0 - 72.0375 / NM_PER_BAR, t_r=72.0375, t_f=291.84)


def test_m_closed_loop_algorithm_I_above_the_demand_keeps_the_front_at_zero():
    # case b (p_m 2 bar, i = 2.47): the request is limited to the 72.96 N m demand; 20 N m applied is more
    p, g = car("yeo2002_10kw")
    c = command(p, g, meas(p_m=2.0, i=2.47, actual=20.0), "I", "closed")
    assert_command(c, t_reg=72.96 / (2.47 * 5.763), p_f=0.0, t_r=72.96, t_f=72.96)


@pytest.mark.parametrize("blending", ["", "Closed", "loop", None])
def test_m_unknown_blending_raises(blending):
    p, g = car("yeo2002_10kw")
    with pytest.raises(ValueError, match="blending"):
        command(p, g, meas(), "I", blending)


@settings(max_examples=300)
@given(
    st.sampled_from(CARS),
    st.sampled_from(ALGORITHMS),
    st.floats(0.0, 150.0),
    st.floats(0.0, 700.0),
    st.floats(0.455, 2.47),
)
def test_m_closed_loop_front_friction_plus_applied_regen_covers_the_demand(name, algorithm, p_m, w, i):
    # whatever the motor applied: front friction + the regen the wheels got >= the front demand (algorithm I
    # equal to it), so a motor that falls short never costs braking
    p, g = car(name)
    request = command(p, g, meas(p_m=p_m, w=w, i=i), algorithm, "open").regen_torque_nm
    for actual in (0.0, 0.5 * request, request):
        c = command(p, g, meas(p_m=p_m, w=w, i=i, actual=actual), algorithm, "closed")
        got = c.front_pressure_bar * NM_PER_BAR + i * N * actual
        assert got >= c.front_demand_nm * (1 - 1e-9) - 1e-9


# --- properties over the physical ranges -------------------------------------------------------

measurements = st.builds(
    Measurements,
    master_cylinder_bar=st.floats(0.0, 150.0),
    vehicle_speed_kmh=st.floats(0.0, 200.0),
    motor_speed_rad_s=st.floats(0.0, 700.0),
    cvt_ratio=st.floats(0.455, 2.47),
    soc_pct=st.floats(0.0, 100.0),
    charge_limit_w=st.floats(0.0, 40e3),
    regen_actual_nm=st.floats(0.0, 200.0),
)
cars = st.sampled_from(CARS)
algorithms = st.sampled_from(ALGORITHMS)
REL = 1e-12  # a rounding's worth of slack on the inequalities


@settings(max_examples=500)
@given(cars, algorithms, measurements)
def test_regen_torque_within_motor_battery_and_sign(name, algorithm, m):
    p, g = car(name)
    c = command(p, g, m, algorithm, "open")
    available = motor_regen_capability_nm(p, g, m.motor_speed_rad_s)
    assert 0.0 <= available <= p.torque_fraction_of_max * g.motor_max_torque_nm
    assert 0.0 <= c.regen_torque_nm <= available * (1 + REL)
    if m.motor_speed_rad_s > 0.0:
        assert c.regen_torque_nm <= m.charge_limit_w / m.motor_speed_rad_s * (1 + REL)
    else:
        assert c.regen_torque_nm == 0.0
    assert c.wheel_regen_torque_nm >= 0.0
    assert c.regulate is True


@given(cars, algorithms, measurements)
def test_no_regen_at_or_below_v1_or_at_or_above_90_pct_soc(name, algorithm, m):
    p, g = car(name)
    slow = m._replace(vehicle_speed_kmh=m.vehicle_speed_kmh * p.v1_kmh / 200.0)  # 0..V1
    full = m._replace(soc_pct=p.soc_zero_weight_pct + m.soc_pct / 10.0)  # 90..100 %
    for case in (slow, full):
        c = command(p, g, case, algorithm)
        assert c.regen_torque_nm == 0.0
        assert c.wheel_regen_torque_nm == 0.0
        assert c.front_pressure_bar == case.master_cylinder_bar


@settings(max_examples=500)
@given(cars, algorithms, measurements)
def test_front_pressure_between_zero_and_master_cylinder(name, algorithm, m):
    p, g = car(name)
    c = command(p, g, m, algorithm, "open")
    assert 0.0 <= c.front_pressure_bar <= m.master_cylinder_bar
    assert c.front_demand_nm == pytest.approx(
        m.master_cylinder_bar * axle_nm_per_bar(g.front_cylinder_area_m2, g), rel=1e-12, abs=0.0
    )


@settings(max_examples=500)
@given(cars, measurements)
def test_algorithm_I_regen_plus_friction_equals_the_demand(name, m):
    # eq. (5) with T_F the driver's demand: braking is neither lost nor added (docs/model.md#braking-is-never-lost)
    p, g = car(name)
    c = command(p, g, m, "I", "open")
    per_bar = axle_nm_per_bar(g.front_cylinder_area_m2, g)
    total = c.wheel_regen_torque_nm + c.front_pressure_bar * per_bar
    if m.master_cylinder_bar >= p.brake_detect_bar:
        assert total == pytest.approx(c.front_demand_nm, rel=1e-9, abs=0.0)
    assert c.wheel_regen_torque_nm <= c.front_demand_nm * (1 + REL)


@settings(max_examples=500)
@given(cars, measurements)
def test_algorithm_II_regen_at_least_algorithm_I_and_equal_when_demand_is_larger(name, m):
    p, g = car(name)
    one = command(p, g, m, "I", "open")
    two = command(p, g, m, "II", "open")
    assert two.wheel_regen_torque_nm >= one.wheel_regen_torque_nm
    assert two.regen_torque_nm >= one.regen_torque_nm * (1 - REL)
    assert two.front_demand_nm == one.front_demand_nm
    if two.front_demand_nm >= two.wheel_regen_torque_nm:
        assert one == two


@settings(max_examples=500)
@given(cars, algorithms, measurements)
def test_wheel_regen_is_i_N_times_motor_regen(name, algorithm, m):
    # eq. (2): T_R = i N T_REG
    p, g = car(name)
    c = command(p, g, m, algorithm, "open")
    assert c.wheel_regen_torque_nm == pytest.approx(
        m.cvt_ratio * g.final_drive_ratio * c.regen_torque_nm, rel=1e-12, abs=1e-300
    )


@given(cars, measurements)
def test_algorithm_II_regen_is_eq_1_within_the_battery_limit(name, m):
    # eq. (1) T_REG = W1 W2 T_m, and no more than the battery takes at this motor speed
    p, g = car(name)
    m = m._replace(master_cylinder_bar=max(m.master_cylinder_bar, p.brake_detect_bar))
    c = command(p, g, m, "II", "open")
    expected = (
        w1_soc(p, m.soc_pct) * w2_speed(p, m.vehicle_speed_kmh) * motor_regen_capability_nm(p, g, m.motor_speed_rad_s)
    )
    if m.motor_speed_rad_s > 0.0:
        expected = min(expected, m.charge_limit_w / m.motor_speed_rad_s)
    else:
        expected = 0.0
    assert c.regen_torque_nm == pytest.approx(expected, rel=1e-12, abs=0.0)


@given(cars, algorithms, measurements, st.floats(0.0, 150.0))
def test_front_braking_does_not_fall_when_the_driver_presses_harder(name, algorithm, m, more_bar):
    # regen plus friction at the front wheels; the pressure alone may fall where regen takes over (at the
    # brake-detection threshold, from pass-through to a front fully braked by the motor)
    p, g = car(name)
    harder = m._replace(master_cylinder_bar=m.master_cylinder_bar + more_bar)
    per_bar = axle_nm_per_bar(g.front_cylinder_area_m2, g)

    def front_nm(c):
        return c.wheel_regen_torque_nm + c.front_pressure_bar * per_bar

    assert front_nm(command(p, g, harder, algorithm, "open")) >= front_nm(command(p, g, m, algorithm, "open")) * (
        1 - 1e-12
    )


# --- the weight factors of Fig. 3 -----------------------------------------------------------------

P = car("yeo2002_10kw")[0]


@given(st.floats(-10.0, 110.0), st.floats(-10.0, 110.0))
def test_w1_is_non_increasing_in_soc_and_within_0_1(a, b):
    lo, hi = sorted((a, b))
    assert 0.0 <= w1_soc(P, hi) <= w1_soc(P, lo) <= 1.0


@given(st.floats(-10.0, 250.0), st.floats(-10.0, 250.0))
def test_w2_is_non_decreasing_in_speed_and_within_0_1(a, b):
    lo, hi = sorted((a, b))
    assert 0.0 <= w2_speed(P, lo) <= w2_speed(P, hi) <= 1.0


@pytest.mark.parametrize(
    "soc, expected",
    [
        (0.0, 1.0),
        (60.0, 1.0),
        (80.0, 1.0),
        (82.5, 0.75),
        (85.0, 0.5),
        (87.5, 0.25),
        (90.0, 0.0),
        (100.0, 0.0),
    ],
)
def test_w1_values(soc, expected):
    assert w1_soc(P, soc) == pytest.approx(expected, rel=1e-12, abs=0.0)


@pytest.mark.parametrize(
    "speed, expected",
    [
        (0.0, 0.0),
        (5.0, 0.0),
        (10.0, 0.0),
        (12.5, 0.25),
        (15.0, 0.5),
        (17.5, 0.75),
        (20.0, 1.0),
        (120.0, 1.0),
    ],
)
def test_w2_values(speed, expected):
    assert w2_speed(P, speed) == pytest.approx(expected, rel=1e-12, abs=0.0)


@pytest.mark.parametrize(
    "weight, breakpoint",
    [
        (w1_soc, 80.0),
        (w1_soc, 90.0),
        (w2_speed, 10.0),
        (w2_speed, 20.0),
    ],
)
def test_weights_are_continuous_at_the_breakpoints(weight, breakpoint):
    # the slope is 1/10 per unit, so 1e-9 away the weight moves by 1e-10
    at = weight(P, breakpoint)
    assert at in (0.0, 1.0)  # exact at the breakpoints
    for x in (breakpoint - 1e-9, breakpoint + 1e-9):
        assert weight(P, x) == pytest.approx(at, abs=1e-9)


@pytest.mark.parametrize(
    "field", ["master_cylinder_bar", "vehicle_speed_kmh", "motor_speed_rad_s", "cvt_ratio", "soc_pct", "charge_limit_w"]
)
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_measurement_gives_no_regen_and_keeps_friction(field, bad):
    params, geom = car("yeo2002_10kw")
    for algorithm in ALGORITHMS:
        cmd = command(params, geom, meas()._replace(**{field: bad}), algorithm)
        assert cmd.regen_torque_nm == 0.0 and not cmd.regulate
        if field != "master_cylinder_bar":
            assert cmd.front_pressure_bar == 8.0  # the front keeps the driver's pressure
