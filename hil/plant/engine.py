"""Engine: max-torque curve, friction, idle and fuel cut, Willans-line fuel; its shaft (eq. 7) is part of eq. (6)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hil.params import param, require, require_table
from hil.plant.table import Table
from hil.units import RPM


@dataclass(frozen=True)
class EngineParams:
    displacement_l: float = param(
        "swept volume (Table 1: 1600 cm3)",
        gt=0,
        lt=10,
        within=(0.1, 8),
        unit="l",
        why="a scooter's single cylinder (0.1 l) to a big car V8 (8 l)",
    )
    inertia_kg_m2: float = param(
        "engine and clutch inertia J_e",
        gt=0,
        within=(0.02, 5),
        unit="kg m2",
        why="a small engine with its flywheel (about 0.05) to a truck diesel (about 3)",
    )
    idle_speed_rpm: float = param(
        "idle speed held by the idle governor",
        gt=0,
        within=(400, 1500),
        unit="r/min",
        why="a truck diesel idles at about 500, a small petrol engine at 700-1000",
    )
    max_speed_rpm: float = param(
        "rev limit",
        gt=0,
        within=(1500, 10_000),
        unit="r/min",
        why="a truck diesel's governor (about 2200) to a sports engine's limiter (about 9000)",
    )
    torque_curve_speed_rpm: tuple[float, ...] = param(
        "breakpoints of the full-load curve",
        ge=0,
        within=(0, 10_000),
        unit="r/min",
        why="standstill to the highest rev limit above",
    )
    torque_curve_nm: tuple[float, ...] = param(
        "full-load brake torque (Table 1: 140 N m max)",
        ge=0,
        within=(0, 3000),
        unit="N m",
        why="no torque to a heavy truck diesel's (car engines 100-600 N m)",
    )
    friction_mep_bar: float = param(
        "friction mean effective pressure, constant term",
        ge=0,
        within=(0, 3),
        unit="bar",
        why="Chen-Flynn constant terms of car engines are 0.2-1 bar",
    )
    friction_mep_per_krpm_bar: float = param(
        "friction MEP per 1000 r/min",
        ge=0,
        within=(0, 1),
        unit="bar",
        why="0.05-0.3 bar per 1000 r/min for car engines",
    )
    friction_mep_per_krpm2_bar: float = param(
        "friction MEP per (1000 r/min)^2",
        ge=0,
        within=(0, 0.5),
        unit="bar",
        why="0.01-0.1 bar per (1000 r/min)^2; 0.5 would give 50 bar of friction at 10000 r/min",
    )
    indicated_efficiency: float = param(
        "Willans line slope: indicated work per fuel energy",
        gt=0,
        lt=0.6,
        within=(0.2, 0.55),
        unit="",
        why="a spark-ignition engine 0.35-0.40, a diesel up to 0.5",
    )
    pumping_mep_closed_bar: float = param(
        "pumping mean effective pressure with the throttle closed (no load)",
        ge=0,
        within=(0, 1.2),
        unit="bar",
        why="0: none (a diesel, no throttle); a throttled petrol engine at idle pumps against 0.6-1 bar of "
        "manifold vacuum, never more than the atmosphere's 1 bar",
    )
    pumping_mep_open_bar: float = param(
        "pumping mean effective pressure at full load (throttle wide open: exhaust back pressure only)",
        ge=0,
        within=(0, 0.5),
        unit="bar",
        why="0: none; 0.1-0.3 bar of exhaust back pressure at wide-open throttle",
    )
    light_load_efficiency_loss: float = param(
        "fall of the indicated efficiency at no load, as a share of indicated_efficiency (quadratic in "
        "the unused load)",
        ge=0,
        lt=1,
        within=(0, 0.5),
        unit="",
        why="0: flat; at light load heat loss and slow combustion take 15-35 % of a petrol engine's "
        "indicated efficiency",
    )
    fuel_lhv_mj_kg: float = param(
        "fuel lower heating value",
        gt=0,
        within=(15, 125),
        unit="MJ/kg",
        why="methanol (20) to hydrogen (120); gasoline 43, diesel 43",
    )
    aux_loss_nm: float = param(
        "auxiliary device loss T_LOSS of eq. (7)",
        ge=0,
        within=(0, 50),
        unit="N m",
        why="belt-driven accessories take a few N m; 50 N m is a big truck's",
    )
    fuel_resume_rate_nm_s: float = param(
        "rate at which the brake torque rises when fuel returns at idle after a fuel cut (drive pedal released)",
        gt=0,
        within=(10, 10_000),
        unit="N m/s",
        why="injection resumes cylinder by cylinder with the ignition retarded, then advanced back, over "
        "0.1-0.5 s for the 5-15 N m of fuel-cut drag (10-150 N m/s); 10000 N m/s is a step within 1 ms",
    )
    ool_torque_fraction: float = param(
        "optimal operating line as a fraction of full-load torque",
        gt=0,
        le=1,
        within=(0.3, 1),
        unit="",
        why="below a third of full load the line would throttle the engine into its worst efficiency; 1 is full load",
    )
    ool_min_speed_rpm: float = param(
        "lowest engine speed the operating line uses",
        gt=0,
        within=(400, 10_000),
        unit="r/min",
        why="between idle and the rev limit (checked against both)",
    )
    ool_max_speed_rpm: float = param(
        "highest engine speed the operating line uses (below the rev limit)",
        gt=0,
        within=(400, 10_000),
        unit="r/min",
        why="between idle and the rev limit (checked against both)",
    )
    curve: Table = field(init=False, repr=False, compare=False)
    ool: Table = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        require_table(self.torque_curve_speed_rpm, self.torque_curve_nm, "torque_curve_speed_rpm", "torque_curve_nm")
        require(
            self.max_speed_rpm > self.idle_speed_rpm,
            "max_speed_rpm",
            f"must be above idle_speed_rpm ({self.idle_speed_rpm:g})",
        )
        require(
            self.idle_speed_rpm <= self.ool_min_speed_rpm < self.max_speed_rpm,
            "ool_min_speed_rpm",
            "must lie between idle and max speed",
        )
        require(
            self.ool_min_speed_rpm < self.ool_max_speed_rpm < self.max_speed_rpm,
            "ool_max_speed_rpm",
            "must lie between ool_min_speed_rpm and max_speed_rpm (the rev limiter cuts fuel there)",
        )
        require(
            self.pumping_mep_open_bar <= self.pumping_mep_closed_bar,
            "pumping_mep_open_bar",
            f"must not exceed pumping_mep_closed_bar ({self.pumping_mep_closed_bar:g} bar): opening the throttle "
            "lowers the pumping work",
        )
        speeds = self.torque_curve_speed_rpm
        require(
            speeds[0] <= self.idle_speed_rpm and speeds[-1] >= self.max_speed_rpm,
            "torque_curve_speed_rpm",
            f"must span idle_speed_rpm to max_speed_rpm ({self.idle_speed_rpm:g}-{self.max_speed_rpm:g}), "
            f"but spans {speeds[0]:g}-{speeds[-1]:g}: the engine would run where its full load is made up",
        )
        w = np.asarray(self.torque_curve_speed_rpm) * RPM
        object.__setattr__(self, "curve", Table(w, self.torque_curve_nm))
        object.__setattr__(self, "ool", _operating_line(self))


def _operating_line(p: EngineParams) -> Table:
    """Engine power -> desired speed w_d: the lowest speed (most efficient on a Willans line) at which
    the power needs at most ool_torque_fraction of full-load torque."""
    w = np.linspace(p.ool_min_speed_rpm * RPM, p.ool_max_speed_rpm * RPM, 2000)
    p_avail = (
        p.ool_torque_fraction
        * np.interp(w, np.asarray(p.torque_curve_speed_rpm) * RPM, np.asarray(p.torque_curve_nm))
        * w
    )
    p_avail = np.maximum.accumulate(p_avail)  # a curve that dips must not send the speed back down
    powers = np.linspace(0.0, float(p_avail[-1]), 500)
    return Table(powers, np.interp(powers, p_avail, w))


def max_power_w(p: EngineParams) -> float:
    """Full-load power at the best speed."""
    w = np.asarray(p.torque_curve_speed_rpm) * RPM
    return float(np.max(w * np.asarray(p.torque_curve_nm)))


def friction_torque_nm(p: EngineParams, w_rad_s: float) -> float:
    """Friction and pumping torque from a Chen-Flynn style FMEP(speed)."""
    krpm = w_rad_s / RPM * 1e-3
    fmep_pa = 1e5 * (p.friction_mep_bar + krpm * (p.friction_mep_per_krpm_bar + krpm * p.friction_mep_per_krpm2_bar))
    return fmep_pa * p.displacement_l * 1e-3 / (4.0 * math.pi)


def fuel_rate_g_s(p: EngineParams, torque_nm: float, w_rad_s: float, friction_nm: float, full_load_nm: float) -> float:
    """Fuel by the indicated work it takes: brake, friction and pumping torque over the indicated
    efficiency at this load (docs/model.md#engine); zero in fuel cut (brake torque -friction_nm).

    The load L is the share of the full-load indicated torque in use, (T + T_fric) / (T_full + T_fric):
    the throttle's opening. Pumping falls linearly from pumping_mep_closed_bar at L = 0 to
    pumping_mep_open_bar at L = 1; the indicated efficiency falls by light_load_efficiency_loss (1 - L)^2.
    friction_nm and full_load_nm are friction_torque_nm(p, w) and curve(w), which the caller has at hand.
    """
    if torque_nm <= -friction_nm:
        return 0.0
    gross = torque_nm + friction_nm
    load = gross / (full_load_nm + friction_nm)
    load = 1.0 if load > 1.0 else load
    pmep_pa = 1e5 * (p.pumping_mep_open_bar + (p.pumping_mep_closed_bar - p.pumping_mep_open_bar) * (1.0 - load))
    unused = 1.0 - load
    eta = p.indicated_efficiency * (1.0 - p.light_load_efficiency_loss * unused * unused)
    indicated_w = (gross + pmep_pa * p.displacement_l * 1e-3 / (4.0 * math.pi)) * w_rad_s
    return indicated_w / eta / (p.fuel_lhv_mj_kg * 1e3)


def brake_torque_nm(
    p: EngineParams, requested_nm: float, w_rad_s: float, full_load_nm: float, friction_nm: float, fuelled: bool
) -> float:
    """Brake torque the engine gives at speed w: the request within full_load_nm = curve(w), or the
    friction drag friction_nm of fuel cut (closed throttle above idle). Fuel is also cut above the
    rev limit."""
    if not fuelled or w_rad_s >= p.max_speed_rpm * RPM:
        return -friction_nm
    return full_load_nm if requested_nm > full_load_nm else requested_nm
