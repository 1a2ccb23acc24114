"""The regenerative braking algorithm of Fig. 4 with the weight factors of Fig. 3, eqs. (1)-(5): pure functions.

Blending, how the front pressure is lowered for the regen torque: "open" is the paper's form, by the
torque the BCU requests (eqs. (2)-(4) on T_REG); "closed" uses the torque the motor actually applied,
as the bench reports it (BENCH_Motor), so a motor that applies less than it was asked (clutch open,
derated, slow) is made up for with front friction within a CAN cycle plus the valve's lag.

Forms beyond the paper's, each a RegenParams key (docs/model.md#regen-algorithm):
- front_axle_form "driveline": eq. (2) with the driveline's efficiency, T_R = i N T_REG / eta, and the
  engine's drag at the wheels counted as front braking (algorithm I's limit and eq. (3)); "paper": T_R = i N T_REG.
- eq3_form "literal": eq. (3) with T_R on one caliper, dP = T_R / (A mu 2r) (the paper's 3-5 bar);
  "split": T_R shared by the two front calipers, dP = T_R / (2 A mu 2r).
- pressure_filter_s, regen_rise_nm_s: a first-order filter on the master-cylinder reading the regen
  request is computed from, and a limit on how fast the request rises (not how fast it falls); their
  state is the BCU node's (BcuNode.filtered_bar, .regen_request_nm), carried between cycles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from hil.errors import shown
from hil.params import param, require

FRONT_AXLE_FORMS = ("paper", "driveline")
EQ3_FORMS = ("split", "literal")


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

    # -- beyond the paper; each optional: a vehicle file without them gets the reference BCU's (the paper's
    # forms, with the filter and the rate limit on) --------------------------------------------------------
    pressure_filter_s: float = param(
        "time constant of the first-order filter on the master-cylinder reading the regen request is computed "
        "from (0: none); the front friction follows the reading unfiltered",
        ge=0,
        within=(0, 0.2),
        unit="s",
        why="0: none; a driver modulates the pedal below about 3 Hz, a lag beyond 0.2 s (0.8 Hz) would follow it late",
        default=0.03,
        optional=True,
    )
    regen_rise_nm_s: float | None = param(
        "the regen torque request rises at most this fast (null: no limit); it falls at once",
        gt=0,
        within=(1, 10_000),
        unit="N m/s",
        why="1 N m/s takes half a minute to bring in a small motor's regen; 10000 N m/s is a 50 N m step within "
        "a 10 ms CAN cycle, no limit",
        default=100.0,
        optional=True,
    )
    front_axle_form: str = param(
        "paper: eq. (2) T_R = i N T_REG is the regen's front braking; driveline: T_R = i N T_REG / eta with the "
        "engine's drag at the wheels added, for algorithm I's limit and eq. (3)",
        default="paper",
        optional=True,
    )
    driveline_efficiency: float = param(
        "the BCU's estimate of eta = eta_CVT eta_FD, the wheels driving the shaft (front_axle_form driveline)",
        gt=0,
        le=1,
        within=(0.5, 1),
        unit="",
        why="a belt CVT and a final drive at part load lose 5-25 % (0.9 x 0.97 = 0.873 here); 1 is lossless",
        default=0.873,
        optional=True,
    )
    # the engine's drag on the shaft in fuel cut, as the BCU estimates it (the DBC carries no engine torque):
    # c0 + c1 n + c2 n^2 with n in 1000 r/min, above the speed where fuel is cut, none below it
    engine_drag_nm: float = param(
        "constant term of the BCU's engine drag estimate, accessories included (front_axle_form driveline)",
        ge=0,
        within=(0, 300),
        unit="N m",
        why="0: an engine off the shaft; a car engine's motoring torque is 5-40 N m, a big diesel's with its "
        "exhaust brake a few hundred",
        default=8.639,
        optional=True,
    )
    engine_drag_per_krpm_nm: float = param(
        "the drag estimate's term in the shaft speed, per 1000 r/min",
        ge=0,
        within=(0, 50),
        unit="N m",
        why="0: none; Chen-Flynn speed terms of car engines are 0.05-0.3 bar per 1000 r/min, 0.6-3.8 N m for 1.6 l",
        default=1.528,
        optional=True,
    )
    engine_drag_per_krpm2_nm: float = param(
        "the drag estimate's term in the shaft speed squared, per (1000 r/min)^2",
        ge=0,
        within=(0, 10),
        unit="N m",
        why="0: none; 0.01-0.1 bar per (1000 r/min)^2 is 0.1-1.3 N m for 1.6 l; 10 N m would be 360 N m at 6000 r/min",
        default=0.382,
        optional=True,
    )
    engine_drag_above_rpm: float = param(
        "the engine drags (fuel cut) only above this shaft speed; below it the estimate is 0",
        ge=0,
        within=(0, 10_000),
        unit="r/min",
        why="0: always; an engine is refuelled a little above its idle (400-1500 r/min), at most its rev limit",
        default=880.0,
        optional=True,
    )
    engine_drag_fade_rpm: float = param(
        "the estimate rises from 0 at engine_drag_above_rpm to its full value this many r/min above it (0: a step)",
        ge=0,
        within=(0, 2000),
        unit="r/min",
        why="0: a step, the front's whole drag share in one cycle (6.5 m/s^3 of jerk in the paper's hard stop); "
        "a few hundred r/min spread it over a few tenths of a second of a stop",
        default=100.0,
        optional=True,
    )
    eq3_form: str = param(
        "split: eq. (3) with T_R shared by the two front calipers, dP = T_R / (2 A mu 2r); literal: the paper's "
        "print with T_R on one caliper, dP = T_R / (A mu 2r), which lowers the front by twice the regen",
        default="split",
        optional=True,
    )

    def __post_init__(self) -> None:
        require(
            self.front_axle_form in FRONT_AXLE_FORMS,
            "front_axle_form",
            f"must be {' or '.join(FRONT_AXLE_FORMS)}, got {shown(self.front_axle_form)}",
        )
        require(self.eq3_form in EQ3_FORMS, "eq3_form", f"must be {' or '.join(EQ3_FORMS)}, got {shown(self.eq3_form)}")
        require(
            not (self.eq3_form == "literal" and self.front_axle_form == "driveline"),
            "eq3_form",
            "literal is the paper's print, for the paper's front_axle_form; with driveline it would take twice "
            "the drag off the front too (use split)",
        )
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
    clutch_locked: bool = True  # BENCH_Vehicle: the engine's drag reaches the wheels only through a locked clutch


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


def filter_gain(p: RegenParams, period_s: float) -> float:
    """The pressure filter's step gain at the BCU's cycle: the exact discrete first-order lag,
    y += (u - y)(1 - exp(-T/tau)); 1 (the reading itself) without a filter."""
    return 1.0 if p.pressure_filter_s <= 0.0 else 1.0 - math.exp(-period_s / p.pressure_filter_s)


def filter_pressure(gain: float, filtered_bar: float, reading_bar: float) -> float:
    """One cycle of the pressure filter. A filter that has no value yet (NaN: just started, or after
    fail-safe) or a reading that is not a number starts again settled at the reading."""
    if gain >= 1.0 or filtered_bar != filtered_bar or reading_bar != reading_bar:  # no filter, or NaN
        return reading_bar
    return filtered_bar + (reading_bar - filtered_bar) * gain


def rise_step_nm(p: RegenParams, period_s: float) -> float:
    """How far the regen request may rise in one BCU cycle (inf: no limit)."""
    return math.inf if p.regen_rise_nm_s is None else p.regen_rise_nm_s * period_s


def engine_drag_nm(p: RegenParams, speed_rad_s: float) -> float:
    """The BCU's estimate of the engine's drag on the shaft, accelerator released, at its speed:
    c0 + c1 n + c2 n^2 (n in 1000 r/min) above engine_drag_above_rpm + engine_drag_fade_rpm, 0 at and below
    engine_drag_above_rpm, in proportion between (the front takes the drag's share back over a band, not
    in one cycle)."""
    rpm = speed_rad_s * (30.0 / math.pi)
    over = rpm - p.engine_drag_above_rpm
    if over <= 0.0:
        return 0.0
    n = rpm * 1e-3
    full = p.engine_drag_nm + n * (p.engine_drag_per_krpm_nm + n * p.engine_drag_per_krpm2_nm)
    return full if over >= p.engine_drag_fade_rpm else full * over / p.engine_drag_fade_rpm


def command(
    p: RegenParams,
    g: BrakeGeometry,
    m: Measurements,
    algorithm: str,
    blending: str = "closed",
    demand_bar: float | None = None,
    regen_ceiling_nm: float = math.inf,
) -> Command:
    """Fig. 4. Algorithm "I" limits the wheel regen torque to the demanded front braking torque, so
    regen plus front friction equals the demand; "II" does not (it over-brakes with a large motor).

    Demand: the master cylinder pressure applied evenly front and rear (paper's assumption), so the
    front demand is T_F = P_m A mu 2 r x 2 wheels. T_REG = W1 W2 T_m (1), also within the battery's
    charge-power limit at the motor speed; T_R = i N T_REG (2); dP = T_R / (A mu 2 r) with T_R shared
    by the two front wheels (3); P_F = max(0, P_m - dP) (4). Closed-loop blending takes T_R of (3) from
    the torque the motor applied, i N T_actual, instead of the request (never above it).

    The forms of p (module docstring): with front_axle_form "driveline", T_R = i N T_REG / eta and the
    engine's drag at the wheels D = i N T_drag / eta (clutch locked) is front braking too: algorithm I
    keeps T_R <= T_F - D, and dP = (T_R + D) / (2 A mu 2r), so friction + regen + drag = T_F (eq. 5).
    eq3_form "literal" divides by A mu 2r instead (one caliper). demand_bar: the filtered reading that
    T_F of algorithm I's limit comes from (None: P_m itself); brake detection and eq. (4) take P_m, so
    the friction follows the pedal without the filter's lag. regen_ceiling_nm: the rate limit's bound on
    T_REG this cycle, applied before eq. (3), so the front is lowered only by the regen actually asked.
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be 'I' or 'II', got {algorithm!r}")
    if blending not in BLENDINGS:
        raise ValueError(f"blending must be 'closed' or 'open', got {blending!r}")
    # the measurements once, as locals; all seven checked in turn (all() over a generator cost as much as Fig. 4)
    master_bar, speed_kmh, motor_rad_s, cvt_ratio, soc_pct, charge_limit_w, regen_actual_nm, locked = m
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
    t_limit = t_front
    if demand_bar is not None and demand_bar == demand_bar:  # the filtered demand, for algorithm I's limit
        t_limit = (demand_bar if demand_bar > 0.0 else 0.0) * front_per_bar
    t_m = motor_regen_capability_nm(p, g, motor_rad_s)
    t_reg = w1_soc(p, soc_pct) * w2_speed(p, speed_kmh) * t_m
    if motor_rad_s > 0.0:
        battery_nm = (charge_limit_w if charge_limit_w > 0.0 else 0.0) / motor_rad_s
        t_reg = t_reg if t_reg < battery_nm else battery_nm
    else:
        t_reg = 0.0
    gear = cvt_ratio * g.final_drive_ratio
    drag = 0.0
    if p.front_axle_form == "driveline":  # the wheels drive the shaft: its torques reach them over eta
        eta = p.driveline_efficiency
        gear = gear / eta
        if locked and motor_rad_s > 0.0:
            drag = gear * engine_drag_nm(p, motor_rad_s)
            t_limit = t_limit - drag if t_limit > drag else 0.0
    t_r = gear * t_reg
    if algorithm == "I" and t_r > t_limit:
        t_r = t_limit
        t_reg = t_r / gear
    if t_reg > regen_ceiling_nm:  # rising faster than allowed: the request, and so eq. (3), wait for it
        t_reg = regen_ceiling_nm
        t_r = gear * t_reg
    applied = t_r
    if blending == "closed":  # what the wheels got last cycle, and never more than is asked now
        actual = gear * regen_actual_nm
        applied = actual if actual < t_r else t_r
        applied = applied if applied > 0.0 else 0.0
    if drag > 0.0:
        applied = applied + drag
    # eq. (3): (T_R / 2) / (A mu 2r) split over the two calipers; literal: T_R / (A mu 2r)
    dp = applied / front_per_bar if p.eq3_form == "split" else 2.0 * applied / front_per_bar
    p_f = p_m - dp
    return _new(Command, (t_reg, p_f if p_f > 0.0 else 0.0, True, t_r, t_front))
