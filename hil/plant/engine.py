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
    displacement_l: float = param("swept volume (Table 1: 1600 cm3)", gt=0, lt=10)
    inertia_kg_m2: float = param("engine and clutch inertia J_e", gt=0)
    idle_speed_rpm: float = param("idle speed held by the idle governor", gt=0)
    max_speed_rpm: float = param("rev limit", gt=0)
    torque_curve_speed_rpm: tuple[float, ...] = param("breakpoints of the full-load curve", ge=0)
    torque_curve_nm: tuple[float, ...] = param("full-load brake torque (Table 1: 140 N m max)", ge=0)
    friction_mep_bar: float = param("friction mean effective pressure, constant term", ge=0)
    friction_mep_per_krpm_bar: float = param("friction MEP per 1000 r/min", ge=0)
    friction_mep_per_krpm2_bar: float = param("friction MEP per (1000 r/min)^2", ge=0)
    indicated_efficiency: float = param("Willans line slope: indicated work per fuel energy", gt=0, lt=0.6)
    fuel_lhv_mj_kg: float = param("fuel lower heating value", gt=0)
    aux_loss_nm: float = param("auxiliary device loss T_LOSS of eq. (7)", ge=0)
    ool_torque_fraction: float = param("optimal operating line as a fraction of full-load torque", gt=0, le=1)
    ool_min_speed_rpm: float = param("lowest engine speed the operating line uses", gt=0)
    ool_max_speed_rpm: float = param("highest engine speed the operating line uses (below the rev limit)", gt=0)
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


def fuel_rate_g_s(p: EngineParams, torque_nm: float, w_rad_s: float, friction_nm: float) -> float:
    """Willans line: fuel power = (brake power + friction power) / indicated efficiency; zero when cut.
    friction_nm is friction_torque_nm(p, w_rad_s), which the caller has at hand."""
    indicated_w = (torque_nm + friction_nm) * w_rad_s
    if indicated_w <= 0.0:
        return 0.0
    return indicated_w / p.indicated_efficiency / (p.fuel_lhv_mj_kg * 1e3)


def brake_torque_nm(
    p: EngineParams, requested_nm: float, w_rad_s: float, full_load_nm: float, friction_nm: float, fuelled: bool
) -> float:
    """Brake torque the engine gives at speed w: the request within full_load_nm = curve(w), or the
    friction drag friction_nm of fuel cut (closed throttle above idle). Fuel is also cut above the
    rev limit."""
    if not fuelled or w_rad_s >= p.max_speed_rpm * RPM:
        return -friction_nm
    return full_load_nm if requested_nm > full_load_nm else requested_nm
