"""The regenerative braking algorithm of Fig. 4 with the weight factors of Fig. 3, eqs. (1)-(5): pure functions.

Blending, how the front pressure is lowered for the regen torque: "open" is the paper's form, by the
torque the BCU requests (eqs. (2)-(4) on T_REG); "closed" uses the torque the motor actually applied,
as the bench reports it (BENCH_Motor), so a motor that applies less than it was asked (clutch open,
derated, slow) is made up for with front friction within a CAN cycle plus the valve's lag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from hil.params import param, require


@dataclass(frozen=True)
class RegenParams:
    v1_kmh: float = param(
        "W2(v) = 0 below V1, Fig. 3b (assumption: 10 km/h)",
        ge=0,
        within=(0, 100),
        unit="km/h",
        why="0: regen down to standstill; above 100 km/h regen would never work in town",
    )
    v2_kmh: float = param(
        "W2(v) = 1 above V2, Fig. 3b (assumption: 20 km/h)",
        gt=0,
        within=(1, 150),
        unit="km/h",
        why="just above V1 to a motorway speed (checked above V1)",
    )
    soc_full_weight_pct: float = param(
        "W1(SOC) = 1 up to here, Fig. 3a (paper: 80 %)",
        ge=0,
        le=100,
        within=(0, 100),
        unit="%",
        why="a state of charge: 0 empty, 100 full",
    )
    soc_zero_weight_pct: float = param(
        "W1(SOC) = 0 from here on, Fig. 3a (paper: 90 %)",
        ge=0,
        le=100,
        within=(0, 100),
        unit="%",
        why="a state of charge: 0 empty, 100 full",
    )
    torque_fraction_of_max: float = param(
        "regen torque limit as a share of max motor torque (paper: 0.5)",
        gt=0,
        le=1,
        within=(0.05, 1),
        unit="",
        why="a twentieth of the motor's torque to all of it",
    )
    brake_detect_bar: float = param(
        "master cylinder pressure below which the driver is not braking (above the sensor's noise)",
        ge=0,
        within=(0, 20),
        unit="bar",
        why="0: any pressure; 20 bar is a firm stop, not the onset of braking",
    )

    def __post_init__(self) -> None:
        require(self.v2_kmh > self.v1_kmh, "v2_kmh", f"must be above v1_kmh ({self.v1_kmh:g} km/h)")
        require(
            self.soc_zero_weight_pct > self.soc_full_weight_pct,
            "soc_zero_weight_pct",
            f"must be above soc_full_weight_pct ({self.soc_full_weight_pct:g} %)",
        )


class Measurements(NamedTuple):
    """What the BCU knows from the bench frames."""

    master_cylinder_bar: float  # P_m, from the pressure sensor
    vehicle_speed_kmh: float
    motor_speed_rad_s: float
    cvt_ratio: float  # i
    soc_pct: float
    charge_limit_w: float  # battery charge-power limit
    regen_actual_nm: float = 0.0  # braking torque the motor applied (BENCH_Motor), for closed-loop blending


class BrakeGeometry(NamedTuple):
    """Brake and driveline numbers the algorithm needs (from the vehicle parameter set)."""

    front_cylinder_area_m2: float  # A
    rear_cylinder_area_m2: float
    pad_friction_coefficient: float  # mu
    effective_radius_m: float  # r
    final_drive_ratio: float  # N
    motor_max_torque_nm: float
    motor_max_power_w: float
    motor_max_speed_rad_s: float


class Command(NamedTuple):
    regen_torque_nm: float  # T_REG at the motor, >= 0 (braking)
    front_pressure_bar: float  # P_F for the reducing valve
    regulate: bool  # True: the valve regulates P_F; False: pass-through
    wheel_regen_torque_nm: float  # T_R at the front wheels, eq. (2)
    front_demand_nm: float  # T_F demanded at the front axle


PASS_THROUGH = Command(0.0, 0.0, False, 0.0, 0.0)
_new = tuple.__new__
ALGORITHMS = ("I", "II")
BLENDINGS = ("closed", "open")


def w1_soc(p: RegenParams, soc_pct: float) -> float:
    """Fig. 3a: 1 up to soc_full_weight_pct, linear to 0 at soc_zero_weight_pct."""
    if soc_pct <= p.soc_full_weight_pct:
        return 1.0
    if soc_pct >= p.soc_zero_weight_pct:
        return 0.0
    return (p.soc_zero_weight_pct - soc_pct) / (p.soc_zero_weight_pct - p.soc_full_weight_pct)


def w2_speed(p: RegenParams, speed_kmh: float) -> float:
    """Fig. 3b: 0 below V1, linear to 1 at V2."""
    if speed_kmh <= p.v1_kmh:
        return 0.0
    if speed_kmh >= p.v2_kmh:
        return 1.0
    return (speed_kmh - p.v1_kmh) / (p.v2_kmh - p.v1_kmh)


def axle_nm_per_bar(area_m2: float, g: BrakeGeometry) -> float:
    """Friction torque of one axle per bar: A mu 2 r per wheel, two wheels."""
    return 2.0 * 1e5 * area_m2 * g.pad_friction_coefficient * 2.0 * g.effective_radius_m


def motor_regen_capability_nm(p: RegenParams, g: BrakeGeometry, motor_speed_rad_s: float) -> float:
    """Fig. 2: the motor's torque at its speed (constant torque, then constant power), limited to
    torque_fraction_of_max of the maximum torque (the paper: half)."""
    w = motor_speed_rad_s
    if w >= g.motor_max_speed_rad_s:
        return 0.0
    envelope = g.motor_max_torque_nm if w * g.motor_max_torque_nm <= g.motor_max_power_w else g.motor_max_power_w / w
    cap = p.torque_fraction_of_max * g.motor_max_torque_nm
    return envelope if envelope < cap else cap


def command(p: RegenParams, g: BrakeGeometry, m: Measurements, algorithm: str, blending: str = "closed") -> Command:
    """Fig. 4. Algorithm "I" limits the wheel regen torque to the demanded front braking torque, so
    regen plus front friction equals the demand; "II" does not (it over-brakes with a large motor).

    Demand: the master cylinder pressure applied evenly front and rear (paper's assumption), so the
    front demand is T_F = P_m A mu 2 r x 2 wheels. T_REG = W1 W2 T_m (1), also within the battery's
    charge-power limit at the motor speed; T_R = i N T_REG (2); dP = T_R / (A mu 2 r) with T_R shared
    by the two front wheels (3); P_F = max(0, P_m - dP) (4). Closed-loop blending takes T_R of (3) from
    the torque the motor applied, i N T_actual, instead of the request (never above it).
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be 'I' or 'II', got {algorithm!r}")
    if blending not in BLENDINGS:
        raise ValueError(f"blending must be 'closed' or 'open', got {blending!r}")
    # the measurements once, as locals; all seven checked in turn (all() over a generator cost as much as Fig. 4)
    master_bar, speed_kmh, motor_rad_s, cvt_ratio, soc_pct, charge_limit_w, regen_actual_nm = m
    isfinite = math.isfinite
    if not (
        isfinite(master_bar)
        and isfinite(speed_kmh)
        and isfinite(motor_rad_s)
        and isfinite(cvt_ratio)
        and isfinite(soc_pct)
        and isfinite(charge_limit_w)
        and isfinite(regen_actual_nm)
    ):
        # NaN slips through every comparison below; a measurement that is not a number is no basis for regen
        return PASS_THROUGH._replace(
            front_pressure_bar=master_bar if isfinite(master_bar) and master_bar > 0.0 else 0.0
        )
    p_m = master_bar if master_bar > 0.0 else 0.0
    front_per_bar = axle_nm_per_bar(g.front_cylinder_area_m2, g)
    t_front = p_m * front_per_bar
    if p_m < p.brake_detect_bar:
        return _new(Command, (0.0, p_m, True, 0.0, t_front))  # Command(...) without its Python-level __new__
    t_m = motor_regen_capability_nm(p, g, motor_rad_s)
    t_reg = w1_soc(p, soc_pct) * w2_speed(p, speed_kmh) * t_m
    if motor_rad_s > 0.0:
        battery_nm = (charge_limit_w if charge_limit_w > 0.0 else 0.0) / motor_rad_s
        t_reg = t_reg if t_reg < battery_nm else battery_nm
    else:
        t_reg = 0.0
    gear = cvt_ratio * g.final_drive_ratio
    t_r = gear * t_reg
    if algorithm == "I" and t_r > t_front:
        t_r = t_front
        t_reg = t_r / gear
    applied = t_r
    if blending == "closed":  # what the wheels got last cycle, and never more than is asked now
        actual = gear * regen_actual_nm
        applied = actual if actual < t_r else t_r
        applied = applied if applied > 0.0 else 0.0
    dp = applied / front_per_bar  # eq. (3): (T_R / 2) / (A mu 2 r)
    p_f = p_m - dp
    return _new(Command, (t_reg, p_f if p_f > 0.0 else 0.0, True, t_r, t_front))
