"""HEV operating strategy, which the paper omits (Fig. 11, "operating strategy of the HEV"): a documented rule set.

Rules, in order:
1. The accelerator opening A_p asks for that share of the shaft power engine and motor can give at
   the present shaft speed (full-load torque of both times speed), at most their rated powers: the
   power map of Fig. 11, which behaves as a torque pedal at low speed and a power pedal at high.
2. Below assist_threshold_kw the engine alone drives; above it the motor adds the excess, within its
   torque envelope and the battery's discharge limit, fading linearly to none as the SOC falls from
   the target to assist_soc_floor_pct (so aggressive cycles do not drain the pack).
3. Charge-sustaining: away from the target SOC the engine carries an extra charging load (or the motor
   a discharging share) proportional to the SOC error, capped at charge_power_max_kw.
4. The engine runs on its optimal operating line (OOL): the CVT is asked for the ratio that puts the
   engine at the OOL speed for its power share (eq. 11). Torque the engine cannot give at its present
   speed is filled by the motor where it can.
5. With the accelerator released the engine is fuel-cut above idle and the motor gives no drive
   torque; regen is the BCU's decision, not the strategy's, except coast regen (coast_regen_nm) with
   both pedals released. With decouple_engine_in_fuel_cut the engine leaves the shaft in fuel cut and
   idles on its own (its drag no longer takes braking energy, its idle fuel is burned).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from hil.params import param, require


@dataclass(frozen=True)
class StrategyParams:
    assist_threshold_kw: float = param(
        "shaft power demand above which the motor assists",
        ge=0,
        within=(0, 500),
        unit="kW",
        why="0: the motor always assists; 500 kW is beyond any road vehicle's engine",
    )
    target_soc_pct: float = param(
        "charge-sustaining target",
        gt=0,
        lt=100,
        within=(1, 99),
        unit="%",
        why="a state of charge strictly inside empty and full (checked against the battery's usable range)",
    )
    charge_gain_kw_per_pct: float = param(
        "charging power per % of SOC below target",
        ge=0,
        within=(0, 100),
        unit="kW/%",
        why="0: no charge sustaining; 100 kW per % would slam the cap at any error",
    )
    charge_power_max_kw: float = param(
        "cap of the charge-sustaining power",
        ge=0,
        within=(0, 500),
        unit="kW",
        why="0: none; at most a large motor's rating",
    )
    assist_soc_floor_pct: float = param(
        "SOC at which motor assist has faded to nothing",
        ge=0,
        lt=100,
        within=(0, 99),
        unit="%",
        why="a state of charge below full (checked against target_soc_pct)",
    )
    coast_regen_nm: float = param(
        "motor braking torque asked with both pedals released (coast regen; 0: none, the paper's form)",
        ge=0,
        within=(0, 200),
        unit="N m",
        why="0: none; a few N m mimic a conventional car's engine braking; beyond the motor's own maximum "
        "the motor caps it",
    )
    decouple_engine_in_fuel_cut: bool = param(
        "open a clutch between engine and motor in fuel cut: the engine idles on its own instead of dragging "
        "(false: one shaft, the paper's form)"
    )

    def __post_init__(self) -> None:
        require(
            self.assist_soc_floor_pct < self.target_soc_pct,
            "assist_soc_floor_pct",
            f"must be below target_soc_pct ({self.target_soc_pct:g} %)",
        )


class Split(NamedTuple):
    engine_torque_request_nm: float
    motor_torque_nm: float  # positive drives, negative charges
    engine_power_w: float  # the engine's share, sets the OOL speed
    fuelled: bool


COAST = Split(0.0, 0.0, 0.0, False)  # rule 5: accelerator released


def split(
    p: StrategyParams,
    accelerator: float,
    system_power_max_w: float,
    w_rad_s: float,
    soc_pct: float,
    engine_torque_max_nm: float,
    motor_torque_max_nm: float,
    discharge_limit_w: float,
    charge_limit_w: float,
) -> Split:
    """Engine and motor torque for an accelerator opening at shaft speed w_rad_s (> 0)."""
    if accelerator <= 0.0:
        return COAST
    at_speed = (engine_torque_max_nm + motor_torque_max_nm) * w_rad_s
    demand = accelerator * (at_speed if at_speed < system_power_max_w else system_power_max_w)
    motor_mech_max = motor_torque_max_nm * w_rad_s
    assist_max = motor_mech_max if motor_mech_max < discharge_limit_w else discharge_limit_w
    threshold = p.assist_threshold_kw * 1e3
    if demand > threshold:
        fade = (soc_pct - p.assist_soc_floor_pct) / (p.target_soc_pct - p.assist_soc_floor_pct)
        motor = (demand - threshold) * (1.0 if fade > 1.0 else (fade if fade > 0.0 else 0.0))
        motor = motor if motor < assist_max else assist_max
    else:
        sustain = p.charge_gain_kw_per_pct * 1e3 * (soc_pct - p.target_soc_pct)  # > 0 discharges
        cap = p.charge_power_max_kw * 1e3
        sustain = cap if sustain > cap else (-cap if sustain < -cap else sustain)
        charge_max = motor_mech_max if motor_mech_max < charge_limit_w else charge_limit_w
        if sustain < -charge_max:
            sustain = -charge_max
        motor = sustain if sustain < assist_max else assist_max
        if motor > demand:
            motor = demand  # never drive the engine backwards to sustain charge
    engine = demand - motor
    t_engine = engine / w_rad_s
    if t_engine > engine_torque_max_nm:
        # the engine is below its OOL speed (the CVT is still shifting): the motor fills in
        room = assist_max - motor
        extra = (t_engine - engine_torque_max_nm) * w_rad_s
        motor += extra if extra < room else (room if room > 0.0 else 0.0)
    return Split(t_engine, motor / w_rad_s, engine, True)
