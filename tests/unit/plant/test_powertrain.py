"""Battery (eq. 9, Fig. 9), motor (eq. 8, Fig. 2), engine (eq. 7) and CVT (eqs. 10-11) blocks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hil.io.files.schedule import load_schedule
from hil.plant import battery, cvt, engine, motor
from hil.plant.plant import Plant, PlantInputs, signals
from hil.simulate import drive


@pytest.mark.slow
def test_battery_energy_balance_closes_over_udds(car10):
    # a fixed 20 N m regen request while braking makes the pack charge as well as discharge
    tr = drive(car10, load_schedule("udds"), record_every=1, regen_while_braking_nm=20.0)
    dt = 1e-3
    # independent of the SOC integration: terminal power and I^2 R loss from the recorded signals
    terminal = np.sum(tr["battery_power_w"]) * dt
    loss = np.sum(tr["battery_current_a"] ** 2 * tr["battery_r_ohm"]) * dt
    cells = (car10.soc_initial_pct / 100.0 - tr.final.soc) * car10.plant.battery.capacity_kwh * 3.6e6
    throughput = np.sum(np.abs(tr["battery_power_w"])) * dt
    charged = -np.sum(np.clip(tr["battery_power_w"], None, 0.0)) * dt
    assert throughput > 5e5 and charged > 1e5  # J: the pack really worked, both ways
    assert abs(cells - (terminal + loss)) < 0.005 * throughput
    assert loss > 0.0


def test_battery_current_and_efficiency(car10):
    bp = car10.plant.battery
    ocv, r = bp.ocv(0.6), bp.r_dis(0.6)
    i = battery.current_a(ocv, r, 10_000.0)
    assert (ocv - i * r) * i == pytest.approx(10_000.0, rel=1e-12)
    assert battery.efficiency(ocv, r, i) == pytest.approx((ocv - i * r) / ocv)
    rc = bp.r_chg(0.6)
    ic = battery.current_a(ocv, rc, -10_000.0)
    assert ic < 0 and battery.efficiency(ocv, rc, ic) < 1.0
    # Fig. 9: charging gets less efficient toward full charge (R_charge rises)
    eff = [
        battery.efficiency(bp.ocv(s), bp.r_chg(s), battery.current_a(bp.ocv(s), bp.r_chg(s), -10e3))
        for s in (0.5, 0.8, 0.9)
    ]
    assert eff[0] > eff[1] > eff[2]
    # eq. (9): SOC rate is cell power over full-charge energy
    assert battery.soc_rate_per_s(bp, ocv, i) == pytest.approx(-ocv * i / (1.5 * 3.6e6))


def test_battery_limits(car10):
    bp = car10.plant.battery
    assert battery.charge_limit_w(bp, 0.95) == 0.0 and battery.charge_limit_w(bp, 0.949) > 0.0
    assert battery.discharge_limit_w(bp, 0.20) == 0.0 and battery.discharge_limit_w(bp, 0.21) > 0.0
    # current limit binds at mid SOC: P = (OCV - I_max R) I_max
    ocv, r = bp.ocv(0.6), bp.r_dis(0.6)
    assert battery.discharge_limit_w(bp, 0.6) == pytest.approx((ocv - 100 * r) * 100)
    ocv_c, rc = bp.ocv(0.6), bp.r_chg(0.6)
    assert battery.charge_limit_w(bp, 0.6) == pytest.approx((ocv_c + 100 * rc) * 100)


def test_plant_battery_table_agrees_with_the_module(car10):
    plant = Plant(car10.plant)
    bp = car10.plant.battery
    for soc in np.linspace(0.0, 1.0, 397):
        got = plant._battery_at(float(soc))
        want = (
            bp.ocv(soc),
            bp.r_dis(soc),
            bp.r_chg(soc),
            battery.charge_limit_w(bp, soc),
            battery.discharge_limit_w(bp, soc),
        )
        assert got[:3] == pytest.approx(want[:3], rel=1e-9)
        assert got[3:] == pytest.approx(want[3:], rel=2e-3, abs=1.0)  # W, tabulated at 0.05 % SOC


def test_motor_envelope_fig2(car10, car30):
    for cfg, t_max in ((car10, 50.0), (car30, 150.0)):
        mp = cfg.plant.motor
        assert mp.base_speed_rad_s == pytest.approx(200.0)
        assert motor.available_torque_nm(mp, 0.0) == t_max
        assert motor.available_torque_nm(mp, 199.0) == t_max
        for w in (250.0, 400.0, 600.0):
            assert motor.available_torque_nm(mp, w) * w == pytest.approx(mp.max_power_kw * 1e3)
        assert motor.available_torque_nm(mp, 6600 * math.pi / 30) == 0.0
    mp = car10.plant.motor
    # loss map: motoring draws more than the shaft power, generating returns less
    assert motor.electrical_power_w(mp, 25.0, 300.0) > 25 * 300
    assert 0 > motor.electrical_power_w(mp, -25.0, 300.0) > -25 * 300
    assert 0.85 < motor.efficiency(mp, 25.0, 300.0) < 0.97
    assert 0.85 < motor.efficiency(mp, -25.0, 300.0) < 0.97
    assert motor.electrical_power_w(mp, 0.0, 300.0) == 0.0
    assert motor.current_a(mp, 35.0) == pytest.approx(100.0)  # eq. (8): T = K_t I, K_t 0.35


def test_regen_request_is_limited_by_motor_and_battery(car10, car30):
    for cfg in (car10, car30):
        plant = Plant(cfg.plant)
        s = plant.initial_state(60.0, speed_mps=15.0, ratio=1.0)
        w = 1.0 * cfg.plant.vehicle.final_drive_ratio / cfg.plant.vehicle.tyre_radius_m * 15.0
        s1 = plant.step(s, PlantInputs(regen_torque_request_nm=1e4))
        assert s1.regen_torque_nm == pytest.approx(
            min(motor.available_torque_nm(cfg.plant.motor, w), s1.charge_limit_w / w), rel=1e-3
        )
        assert s1.motor_torque_nm == pytest.approx(-s1.regen_torque_nm)
        assert s1.battery_power_w < 0  # charging
        assert -s1.battery_power_w <= s1.charge_limit_w
        # a full battery takes nothing
        full = plant.initial_state(95.0, speed_mps=15.0, ratio=1.0)
        assert plant.step(full, PlantInputs(regen_torque_request_nm=30.0)).regen_torque_nm == 0.0
        # below the clutch's engagement (shaft under idle) the motor is off the wheels
        slow = plant.initial_state(60.0, speed_mps=1.0, ratio=2.47)
        assert plant.step(slow, PlantInputs(regen_torque_request_nm=30.0)).regen_torque_nm == 0.0


def test_engine_maps(car10):
    ep = car10.plant.engine
    assert max(ep.torque_curve_nm) == 140.0  # Table 1
    w2000 = 2000 * engine.RPM
    # fuel cut: the engine drags with its friction torque and burns nothing
    t_f = engine.friction_torque_nm(ep, w2000)
    assert 5.0 < t_f < 25.0
    assert engine.brake_torque_nm(ep, 50.0, w2000, ep.curve(w2000), t_f, fuelled=False) == -t_f
    full = ep.curve(w2000)
    assert engine.fuel_rate_g_s(ep, -t_f, w2000, t_f, full) == 0.0
    # at full load the throttle is wide open: brake, friction and exhaust back pressure over eta_i
    pump_wot = 0.15e5 * 1.6e-3 / (4 * math.pi)
    fuel = engine.fuel_rate_g_s(ep, full, w2000, t_f, full)
    assert fuel == pytest.approx((full + t_f + pump_wot) * w2000 / 0.38 / 43e3)
    # the figures a warm 1.6 l port-injected petrol engine of the era shows (docs/model.md#engine)
    w_idle = ep.idle_speed_rpm * engine.RPM
    idle = engine.fuel_rate_g_s(ep, 0.0, w_idle, engine.friction_torque_nm(ep, w_idle), ep.curve(w_idle))
    assert 0.5 < idle * 3600 / 745 < 0.8  # l/h of gasoline (745 g/l)

    def bsfc(rpm: float, bmep_bar: float) -> float:  # g/kWh
        w = rpm * engine.RPM
        t = bmep_bar * 1e5 * 1.6e-3 / (4 * math.pi)
        return engine.fuel_rate_g_s(ep, t, w, engine.friction_torque_nm(ep, w), ep.curve(w)) / (t * w / 3.6e6)

    grid = [(r, b / 4) for r in range(1000, 6001, 250) for b in range(4, 48)]
    best = min(bsfc(r, b) for r, b in grid if b * 1e5 * 1.6e-3 / (4 * math.pi) <= ep.curve(r * engine.RPM))
    assert 240.0 <= best <= 260.0
    assert 400.0 < bsfc(1200, 1.9) < 480.0  # light load: throttled, slow combustion
    assert bsfc(2000, 1.0) > bsfc(2000, 4.0) > bsfc(2000, 8.0)  # better as the throttle opens
    # full-load limit and rev limiter
    # (the curve is resampled onto a uniform grid: corners of the table are cut by < 0.01 N m)
    assert engine.brake_torque_nm(ep, 500.0, w2000, ep.curve(w2000), t_f, True) == pytest.approx(126.0, abs=0.01)
    w_top = 6000 * engine.RPM
    assert engine.brake_torque_nm(ep, 50.0, w_top, ep.curve(w_top), 30.0, True) == -30.0
    # the operating line rises with power, within its speed range
    speeds = [ep.ool(p) for p in (0.0, 10e3, 30e3, 50e3)]
    assert speeds == sorted(speeds)
    assert speeds[0] == pytest.approx(1200 * engine.RPM, rel=1e-3)
    assert ep.ool(1e6) <= 5600 * engine.RPM + 1e-6


def test_cvt_desired_ratio_eq11_and_shift_dynamics(car10):
    cp, vp = car10.plant.cvt, car10.plant.vehicle
    w_d = 2000 * engine.RPM
    assert cvt.desired_ratio(cp, w_d, 15.0, vp.tyre_radius_m, vp.final_drive_ratio) == pytest.approx(
        0.279 * w_d / (5.763 * 15.0)
    )
    assert cvt.desired_ratio(cp, w_d, 0.0, 0.279, 5.763) == 2.47  # standstill: low end
    assert cvt.desired_ratio(cp, w_d, 60.0, 0.279, 5.763) == 0.455  # clipped to overdrive
    # eq. (10): the shift rate scales with primary speed, and a belt does not shift at standstill
    r1 = cvt.ratio_rate_per_s(cp, 1.5, 1.0, 50.0)
    assert r1 < 0 and cvt.ratio_rate_per_s(cp, 1.5, 1.0, 75.0) == pytest.approx(1.5 * r1)
    assert cvt.ratio_rate_per_s(cp, 1.5, 1.0, 0.0) == 0.0
    # ... up to the pulleys' hydraulics' limit, either way (docs/model.md#cvt)
    assert cvt.ratio_rate_per_s(cp, 1.5, 1.0, 400.0) == -cp.max_ratio_rate_per_s == -1.5
    assert cvt.ratio_rate_per_s(cp, 0.5, 2.47, 400.0) == 1.5
    assert cvt.ratio_rate_per_s(cp, 2.47, 3.0, 300.0) == 0.0  # at the stop


@pytest.mark.slow
def test_udds_powertrain_signals_stay_physical(car10, udds10):
    tr = udds10
    assert tr["ratio"].min() >= 0.455 and tr["ratio"].max() <= 2.47
    assert tr["ratio"].min() < 0.6 and tr["ratio"].max() == 2.47  # it uses the range (Fig. 12e)
    rpm = tr["engine_speed_rad_s"] * 30 / math.pi
    assert rpm.min() >= 800 - 1e-9 and rpm.max() < 6000
    assert tr["engine_torque_nm"].max() <= 140.0
    assert np.abs(tr["motor_torque_nm"]).max() <= 50.0 + 1e-9
    assert tr.final.fuel_g > 0
    # fuel of a 1.6 l HEV on UDDS: 3-8 l/100 km (gasoline 745 g/l)
    l_per_100km = tr.final.fuel_g / 745 / (tr.final.distance_m / 1e5)
    assert 3.0 < l_per_100km < 8.0
    # charge-sustaining: SOC ends within 3 % of the start
    assert abs(tr.final.soc * 100 - car10.soc_initial_pct) < 3.0
    sig = signals(car10.plant, tr.final)
    assert sig["battery_voltage_v"] == pytest.approx(
        tr.final.battery_ocv_v - tr.final.battery_current_a * tr.final.battery_r_ohm
    )


def test_plant_rejects_bad_step_and_integrator(car10):
    with pytest.raises(ValueError, match="plant step"):
        Plant(car10.plant, 0.0)
    with pytest.raises(ValueError, match="unknown integrator"):
        Plant(car10.plant, 1e-3, "euler")
    # params rebuild their derived tables on replace, so a variant never keeps the old table
    stiffer = dataclasses.replace(car10.plant.cvt, shift_coefficient_per_n_rad=(6e-6, 5e-6, 4e-6))
    assert stiffer.b(1.0) == pytest.approx(2 * car10.plant.cvt.b(1.0))


def test_coast_regen_and_decoupling_the_engine_in_fuel_cut(car10):
    """Off both pedals at 50 km/h in overdrive, clutch locked: coast regen charges the battery with its
    torque; decoupled in fuel cut, the engine's drag leaves the shaft (the car slows less) and it burns
    its idle fuel."""

    def coasting(**strategy):
        st = dataclasses.replace(car10.plant.strategy, **strategy)
        plant = Plant(dataclasses.replace(car10.plant, strategy=st))
        s = plant.initial_state(60.0, speed_mps=50 / 3.6, ratio=0.455)  # the coasting ratio: no shift
        for _ in range(200):
            s = plant.step(s, PlantInputs())
        return s, plant

    paper, _ = coasting()
    assert paper.regen_torque_nm == 0.0 and paper.fuel_rate_g_s == 0.0 and paper.engine_torque_nm < -5.0
    coast, _ = coasting(coast_regen_nm=8.0)
    assert coast.regen_torque_nm == 8.0 and coast.battery_power_w < 0.0 and coast.speed_mps < paper.speed_mps
    free, plant = coasting(decouple_engine_in_fuel_cut=True)
    assert free.engine_torque_nm == 0.0 and free.speed_mps > paper.speed_mps
    assert free.fuel_rate_g_s == pytest.approx(plant._idle_fuel_g_s) and 0.1 < free.fuel_rate_g_s < 0.2
    # braking with the pedal: the BCU decides, coast regen stays out
    braking = Plant(
        dataclasses.replace(car10.plant, strategy=dataclasses.replace(car10.plant.strategy, coast_regen_nm=8.0))
    )
    s = braking.initial_state(60.0, speed_mps=50 / 3.6, ratio=1.0)
    for _ in range(50):
        s = braking.step(s, PlantInputs(brake_pedal_force_n=40.0))
    assert s.regen_torque_nm == 0.0
