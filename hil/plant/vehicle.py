"""Vehicle longitudinal dynamics with road load and brake force, the paper's eq. (6)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.params import param


@dataclass(frozen=True)
class VehicleParams:
    mass_kg: float = param(
        "vehicle test mass (Table 1)",
        gt=0,
        within=(100, 100_000),
        unit="kg",
        why="a light quadricycle to a loaded heavy truck",
    )
    frontal_area_m2: float = param(
        "front projected area (Table 1)",
        gt=0,
        within=(0.5, 15),
        unit="m2",
        why="a narrow single-seater to a bus or truck (about 10 m2)",
    )
    drag_coefficient: float = param(
        "aerodynamic drag coefficient Cd (Table 1)",
        gt=0,
        lt=2,
        within=(0.1, 1.5),
        unit="",
        why="a streamlined record car (0.15) to a truck without fairings (about 1)",
    )
    tyre_radius_m: float = param(
        "tyre rolling radius R_t (Table 1)",
        gt=0.1,
        lt=1,
        within=(0.15, 0.8),
        unit="m",
        why="a 10 in city-car wheel to a truck or tractor tyre",
    )
    rolling_resistance_coefficient: float = param(
        "rolling resistance f_r (chosen default, docs/model.md#vehicle)",
        ge=0,
        lt=0.1,
        within=(0.001, 0.05),
        unit="",
        why="a steel wheel on rail (0.001) to a car tyre on a poor road (about 0.03); car tyres on asphalt 0.007-0.015",
    )
    air_density_kg_m3: float = param(
        "air density (chosen default, docs/model.md#vehicle)",
        gt=0,
        lt=2,
        within=(0.7, 1.6),
        unit="kg/m3",
        why="a hot day 4500 m up (0.7) to -40 degC at sea level (1.5)",
    )
    gravity_m_s2: float = param(
        "gravitational acceleration",
        gt=9,
        lt=10.5,
        within=(9.76, 9.84),
        unit="m/s2",
        why="the Earth's surface: 9.78 at the equator (less on a mountain) to 9.83 at the poles",
    )
    wheel_inertia_kg_m2: float = param(
        "rotating inertia of all four wheels and brake discs J_w",
        ge=0,
        within=(0.1, 200),
        unit="kg m2",
        why="four small car wheels with discs (about 1) to a heavy truck's wheels",
    )
    final_drive_ratio: float = param(
        "final reduction gear ratio N (Table 1)",
        gt=0,
        within=(1, 20),
        unit="",
        why="car final drives are 2.5-6; a truck axle with hub reduction up to about 15",
    )
    final_drive_efficiency: float = param(
        "final reduction gear efficiency eta_D",
        gt=0,
        le=1,
        within=(0.8, 1),
        unit="",
        why="a gear stage loses 1-5 %; 1 is lossless",
    )
    cvt_efficiency: float = param(
        "CVT efficiency eta_T",
        gt=0,
        le=1,
        within=(0.6, 1),
        unit="",
        why="a metal V-belt CVT at part load 0.75-0.95, a geared box up to 0.98; 1 is lossless",
    )


def road_load_n(p: VehicleParams, v_mps: float, grade_rad: float) -> float:
    """F_L of eq. (6): rolling (only while moving), aerodynamic and grade resistance, in N."""
    m_g = p.mass_kg * p.gravity_m_s2
    rolling = m_g * p.rolling_resistance_coefficient * math.cos(grade_rad) if v_mps > 0.0 else 0.0
    return (
        rolling
        + 0.5 * p.air_density_kg_m3 * p.drag_coefficient * p.frontal_area_m2 * v_mps * v_mps
        + m_g * math.sin(grade_rad)
    )


def acceleration_mps2(
    p: VehicleParams,
    v_mps: float,
    ratio: float,
    ratio_rate_per_s: float,
    shaft_torque_nm: float,
    shaft_inertia_kg_m2: float,
    brake_torque_nm: float,
    grade_rad: float,
) -> float:
    """dv/dt of eq. (6) for a rigid drivetrain.

    shaft_torque_nm is T_e + T_m - T_LOSS as it enters the CVT (already net of the slip-clutch case:
    pass shaft_inertia_kg_m2 = 0 when the clutch is open or slipping). Losses go with the power flow:
    eta_T eta_D when the shaft drives the wheels, 1/(eta_T eta_D) when the wheels drive the shaft
    (regen, engine braking). brake_torque_nm is the friction torque of all four wheels, opposing
    motion. At standstill nothing reverses the car: a net rearward force holds it at rest.
    """
    eta = p.cvt_efficiency * p.final_drive_efficiency
    if shaft_torque_nm < 0.0:
        eta = 1.0 / eta
    r = p.tyre_radius_m
    gear = ratio * p.final_drive_ratio / r  # wheel speed to shaft speed, rad/m
    inertia = eta * gear * gear * shaft_inertia_kg_m2
    # the engine/motor shaft speeds up when the ratio grows: i N^2 (di/dt) J v / R^2 of eq. (6)
    ratio_force = eta * p.final_drive_ratio * gear * ratio_rate_per_s * shaft_inertia_kg_m2 * v_mps / r
    force = gear * shaft_torque_nm * eta - road_load_n(p, v_mps, grade_rad) - brake_torque_nm / r - ratio_force
    if v_mps <= 0.0 and force <= 0.0:
        return 0.0  # static friction (brakes, tyres) holds the car
    return force / (p.mass_kg + p.wheel_inertia_kg_m2 / (r * r) + inertia)
