"""Vehicle dynamics (eq. 6) against closed forms: coast-down, and wheel energy over UDDS."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hil.io.files.schedule import load_schedule
from hil.plant import vehicle
from hil.plant.plant import Plant, PlantInputs
from hil.simulate import drive


def _declutched(cfg):
    """The car with nothing dragging on the shaft: no engine friction, no accessory torque, no shaft
    inertia (so neither engine braking nor the ratio-rate term of eq. 6 act), as on a coast-down rig
    in neutral."""
    p = cfg.plant
    engine = dataclasses.replace(
        p.engine,
        friction_mep_bar=0.0,
        friction_mep_per_krpm_bar=0.0,
        friction_mep_per_krpm2_bar=0.0,
        aux_loss_nm=0.0,
        inertia_kg_m2=1e-12,
    )
    motor = dataclasses.replace(p.motor, inertia_kg_m2=0.0)
    return dataclasses.replace(p, engine=engine, motor=motor)


def test_coast_down_from_100_kmh_matches_the_closed_form(car10):
    params = _declutched(car10)
    vp = params.vehicle
    plant = Plant(params)
    v0 = 100 / 3.6
    s = plant.initial_state(60.0, speed_mps=v0, ratio=0.455)
    # m dv/dt = -(a + c v^2), m including the wheels' rotating inertia:
    # v(t) = sqrt(a/c) tan(atan(v0 sqrt(c/a)) - sqrt(a c) t / m)
    m = vp.mass_kg + vp.wheel_inertia_kg_m2 / vp.tyre_radius_m**2
    a = vp.mass_kg * vp.gravity_m_s2 * vp.rolling_resistance_coefficient
    c = 0.5 * vp.air_density_kg_m3 * vp.drag_coefficient * vp.frontal_area_m2
    worst = 0.0
    for k in range(1, 60_001):
        s = plant.step(s, PlantInputs())
        if k % 1000 == 0:
            t = k * 1e-3
            exact = math.sqrt(a / c) * math.tan(math.atan(v0 * math.sqrt(c / a)) - math.sqrt(a * c) * t / m)
            worst = max(worst, abs(s.speed_mps - exact))
    assert 10.0 < s.speed_mps * 3.6 < 80.0  # it really slowed, through the aero- and rolling-dominated range
    assert worst < 1e-6  # m/s: a 2nd-order method on a smooth 1-state ODE at 1 ms


def test_road_load_terms():
    from hil.io.files.config import load_vehicle

    vp = load_vehicle("yeo2002_10kw").plant.vehicle
    assert vehicle.road_load_n(vp, 0.0, 0.0) == 0.0  # at rest, rolling resistance is static
    aero_100 = 0.5 * 1.2 * 0.346 * 1.964 * (100 / 3.6) ** 2
    assert vehicle.road_load_n(vp, 100 / 3.6, 0.0) == pytest.approx(1380 * 9.81 * 0.010 + aero_100, rel=1e-12)
    grade = math.atan(0.05)  # 5 %
    assert vehicle.road_load_n(vp, 10.0, grade) - vehicle.road_load_n(vp, 10.0, 0.0) == pytest.approx(
        1380 * 9.81 * (math.sin(grade) + 0.010 * (math.cos(grade) - 1)), rel=1e-9
    )


@pytest.mark.slow
def test_udds_wheel_energy_matches_closed_form_integral(car10, udds10):
    sched = load_schedule("udds")
    trace = udds10
    vp = car10.plant.vehicle
    # independent closed form: P = (m a + F_road(v)) v on the schedule itself, 1 ms resolution
    t = np.arange(0.0, sched.duration_s, 1e-3)
    v = np.interp(t, sched.time_s, sched.speed_mps)
    acc = np.gradient(v, t)
    m = vp.mass_kg + vp.wheel_inertia_kg_m2 / vp.tyre_radius_m**2
    f_road = (
        np.where(v > 0, vp.mass_kg * vp.gravity_m_s2 * vp.rolling_resistance_coefficient, 0.0)
        + 0.5 * vp.air_density_kg_m3 * vp.drag_coefficient * vp.frontal_area_m2 * v**2
    )
    power = (m * acc + f_road) * v
    traction = np.trapezoid(np.clip(power, 0, None), t)
    braking = np.trapezoid(np.clip(-power, 0, None), t)
    f = trace.final
    assert f.traction_j == pytest.approx(traction, rel=0.02)
    assert f.friction_braking_j + f.powertrain_braking_j == pytest.approx(braking, rel=0.02)
    assert f.regen_battery_j == 0.0  # no BCU in the loop: no regen request
    assert f.distance_m / 1e3 == pytest.approx(11.99, abs=0.06)


@pytest.mark.slow
def test_driver_follows_udds_within_2_kmh(car10, car30, udds10):
    for cfg in (car10, car30):
        trace = udds10 if cfg is car10 else drive(cfg, load_schedule("udds"))
        err_kmh = np.abs(trace["target_speed_mps"] - trace["speed_mps"]) * 3.6
        # UDDS never asks more than these cars can give (the accelerator never saturates), so no
        # samples are excused
        assert trace["accelerator"].max() < 1.0
        assert err_kmh.max() < 2.0, f"{cfg.name}: max error {err_kmh.max():.2f} km/h"
        assert np.sqrt(np.mean(err_kmh**2)) < 1.0
