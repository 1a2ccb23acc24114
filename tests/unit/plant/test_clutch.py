"""The start clutch (hil/plant/clutch.py): it slips with a torque ramp when a stop reaches idle and when a
launch leaves it, instead of opening and closing within one step."""

from __future__ import annotations

import pytest

from hil.plant.clutch import slip_torque_nm
from hil.plant.plant import Plant, PlantInputs, PlantState

DT = 1e-3


def test_the_slip_torque_moves_toward_its_target_by_the_ramp_and_never_below_zero():
    assert slip_torque_nm(10.0, 0.0, 0.1) == pytest.approx(9.9)
    assert slip_torque_nm(10.0, 50.0, 0.1) == pytest.approx(10.1)
    assert slip_torque_nm(10.0, 10.05, 0.1) == 10.05
    assert slip_torque_nm(0.05, 0.0, 0.1) == 0.0
    assert slip_torque_nm(-3.0, 0.0, 0.1) == 0.0  # the wheels never drive the idling engine through it


def brake_through_idle(car, pedal_n: float = 12.0) -> list[PlantState]:
    """From 12 km/h at the lowest gear, a steady pedal to standstill: the clutch releases on the way."""
    plant = Plant(car.plant, DT)
    s = plant.initial_state(60.0, speed_mps=12 / 3.6, ratio=car.plant.cvt.ratio_max)
    u = PlantInputs(brake_pedal_force_n=pedal_n)
    out = [s]
    for _ in range(6000):
        s = plant.step(s, u)
        out.append(s)
        if s.speed_mps == 0.0:
            break
    return out


def test_a_stop_releases_the_clutch_without_a_step_in_deceleration(car10):
    states = brake_through_idle(car10)
    assert states[1].clutch_locked  # 12 km/h at the lowest gear: the shaft above idle
    k = next(i for i, s in enumerate(states) if i > 1 and not s.clutch_locked)  # the first step slipping
    rate = car10.plant.clutch.torque_rate_nm_s
    passed = [s.clutch_torque_nm for s in states]
    assert passed[k - 1] > 1.0  # the decelerating shaft's inertia pushed the wheels more than the engine dragged
    # the wheels' force is continuous at the release: the deceleration moves as little as in the steps
    # before it (a clutch opened at once changed it by the shaft's 29 % share of the mass, 0.4 m/s^2)
    accel = [s.accel_mps2 for s in states]
    before = max(abs(accel[i] - accel[i - 1]) for i in range(k - 50, k - 1))
    vp = car10.plant.vehicle
    gear = states[k].ratio * vp.final_drive_ratio / vp.tyre_radius_m
    m_static = vp.mass_kg + vp.wheel_inertia_kg_m2 / vp.tyre_radius_m**2
    one_ramp_step = gear * vp.cvt_efficiency * vp.final_drive_efficiency * rate * DT / m_static  # 0.003 m/s^2
    assert abs(accel[k] - accel[k - 1]) < 1.5 * one_ramp_step + 3 * before
    # then the torque ramps out at the clutch's rate, to open
    for i in range(k, len(states)):
        assert passed[i - 1] - passed[i] <= rate * DT * (1 + 1e-9)
    opened = next(i for i in range(k, len(states)) if passed[i] == 0.0)
    assert (opened - k) * DT == pytest.approx(passed[k - 1] / rate, abs=2 * DT)
    # the slip turned some of the idling engine's work into heat; the rest went to the wheels
    end = states[-1]
    assert 0.0 < end.clutch_slip_j < end.clutch_in_j


def test_a_launch_engages_the_clutch_along_the_ramp(car10):
    plant = Plant(car10.plant, DT)
    s = plant.initial_state(60.0)
    u = PlantInputs(accelerator=0.3)
    rate = car10.plant.clutch.torque_rate_nm_s
    previous = 0.0
    for _ in range(3000):
        s = plant.step(s, u)
        if s.clutch_locked:
            break
        assert s.clutch_torque_nm - previous <= rate * DT * (1 + 1e-9)
        previous = s.clutch_torque_nm
    assert s.clutch_locked and previous > 0.1 * rate  # it engaged, over more than 0.1 s of ramp


def test_leaving_fuel_cut_at_idle_the_engine_torque_returns_along_its_ramp(car10):
    """At 1.05 x idle fuel returns; its torque rises from the fuel-cut drag at fuel_resume_rate_nm_s, not at
    once (a 9 N m step within 1 ms was the largest jerk left in a stop)."""
    states = brake_through_idle(car10)
    rate = car10.plant.engine.fuel_resume_rate_nm_s
    torque = [s.engine_torque_nm for s in states]
    k = next(i for i in range(2, len(states)) if torque[i] > torque[i - 1] + 0.5 * rate * DT)  # fuel is back
    assert torque[k - 1] < -5.0  # fuel cut's drag
    for i in range(k, len(states)):
        if not states[i].clutch_locked:
            break  # from here the idling engine gives what the releasing clutch passes
        assert torque[i] - torque[i - 1] <= rate * DT * (1 + 1e-9)
