"""The plant's energy-ledger accumulators (docs/energy.md), on the plant alone: a braked roll down a grade
with regen, where every joule the car and its shaft lose must reappear in one of them."""

from __future__ import annotations

import math

import pytest

from hil.plant.plant import Plant, PlantInputs, PlantState


def roll(car10, grade_pct: float, seconds: float, regen_nm: float = 10.0) -> tuple[Plant, PlantState, PlantState]:
    """From 60 km/h at overdrive, clutch closed, accelerator released, a light pedal and regen asked."""
    plant = Plant(car10.plant, 1e-3)
    s0 = plant.initial_state(60.0, speed_mps=60 / 3.6, ratio=0.6)
    u = PlantInputs(brake_pedal_force_n=20.0, regen_torque_request_nm=regen_nm, grade_rad=math.atan(grade_pct / 100))
    s = s0
    for _ in range(int(round(seconds / plant.dt_s))):
        s = plant.step(s, u)
    return plant, s0, s


def test_what_the_car_and_shaft_lose_is_what_the_accumulators_hold(car10):
    plant, a, b = roll(car10, -3.0, 4.0)
    assert b.clutch_locked and b.regen_torque_nm == pytest.approx(10.0) and b.speed_mps > 5.0
    vp, p = car10.plant.vehicle, car10.plant
    m = vp.mass_kg + vp.wheel_inertia_kg_m2 / vp.tyre_radius_m**2
    j = p.engine.inertia_kg_m2 + p.motor.inertia_kg_m2
    kinetic = 0.5 * m * (a.speed_mps**2 - b.speed_mps**2)
    # the shaft's speed at the start is the one the first step ran at (the state's is of the step before)
    w0 = a.ratio * vp.final_drive_ratio / vp.tyre_radius_m * a.speed_mps
    kinetic += 0.5 * j * (w0**2 - b.engine_speed_rad_s**2)
    source = kinetic - b.climb_j
    sinks = b.road_load_j + b.friction_braking_j + b.engine_drag_j + b.driveline_loss_j + b.regen_shaft_j
    # Heun with forces held over 1 ms steps: the books close to well below the ledger's 0.5 %
    assert sinks == pytest.approx(source, rel=1e-3)
    # with no drive torque the wheels still get work while the CVT upshifts and the shaft spins down
    # (traction_j > 0): the shaft's kinetic energy, which the balance above already counts at its source
    assert 0.0 < b.traction_j < 0.5 * (0.5 * j * (w0**2 - b.engine_speed_rad_s**2))


def test_the_grade_s_work_is_m_g_sin_theta_times_the_distance(car10):
    _, _, b = roll(car10, -3.0, 2.0)
    vp = car10.plant.vehicle
    theta = math.atan(-0.03)
    assert b.climb_j == pytest.approx(vp.mass_kg * vp.gravity_m_s2 * math.sin(theta) * b.distance_m, rel=1e-9)


def test_regen_at_the_wheels_is_the_shaft_s_through_the_driveline_efficiency(car10):
    _, _, b = roll(car10, 0.0, 2.0)
    vp = car10.plant.vehicle
    assert b.regen_shaft_j > 0.0
    assert b.regen_wheel_j == pytest.approx(
        b.regen_shaft_j / (vp.cvt_efficiency * vp.final_drive_efficiency), rel=1e-12
    )
    # the loss map (motor.py) takes its share between the shaft and the DC bus
    assert 0.8 * b.regen_shaft_j < b.regen_battery_j < b.regen_shaft_j


def test_front_and_rear_share_friction_as_their_lines_do(car10):
    """Equal calipers, the rear at P_m (paper §2): the two axles brake alike but for the lines' lags."""
    _, _, b = roll(car10, 0.0, 2.0)
    share = b.front_friction_j / b.friction_braking_j
    assert 0.49 < share < 0.52  # the front line's 10 ms lag is shorter than the rear's 12 ms
