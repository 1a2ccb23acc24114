"""Driver of Fig. 11: a PID with anti-windup on the speed error, working the accelerator and the brake pedal."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from hil.params import param, require

PEDAL_FORCE_MAX_N = 2000.0  # no driver pushes harder: a strong one's hardest is about 1500 N
GAIN_WHY = "0: none; 10 puts the pedal on its stop at a tenth of a unit of error, beyond any smooth driver"


@dataclass(frozen=True)
class DriverParams:
    kp_per_mps: float = param("pedal per m/s of speed error", ge=0, within=(0, 10), unit="s/m", why=GAIN_WHY)
    ki_per_m: float = param("pedal per m of integrated speed error", ge=0, within=(0, 10), unit="1/m", why=GAIN_WHY)
    kd_s_per_m: float = param(
        "pedal per m/s^2 of measured acceleration (derivative on measurement)",
        ge=0,
        within=(0, 10),
        unit="s2/m",
        why=GAIN_WHY,
    )
    feedforward_s2_per_m: float = param(
        "pedal per m/s^2 of target acceleration", ge=0, within=(0, 10), unit="s2/m", why=GAIN_WHY
    )
    preview_s: float = param(
        "how far ahead on the schedule the driver looks",
        ge=0,
        within=(0, 10),
        unit="s",
        why="0: none; a driver reads the road a few seconds ahead",
    )
    acceleration_filter_s: float = param(
        "time constant of the measured-acceleration filter",
        gt=0,
        within=(1e-5, 10),
        unit="s",
        why="below a plant step to far slower than any braking",
    )
    brake_force_max_n: float = param(
        "pedal force at full brake command",
        gt=0,
        within=(1, PEDAL_FORCE_MAX_N),
        unit="N",
        why="a light touch to the hardest push of a strong driver (about 1500 N)",
    )
    hold_brake_force_n: float = param(
        "pedal force kept on at standstill",
        ge=0,
        within=(0, PEDAL_FORCE_MAX_N),
        unit="N",
        why="0: none; at most brake_force_max_n (checked)",
    )

    def __post_init__(self) -> None:
        require(
            self.hold_brake_force_n <= self.brake_force_max_n,
            "hold_brake_force_n",
            f"{self.hold_brake_force_n:g} N is above brake_force_max_n ({self.brake_force_max_n:g} N), the pedal "
            "force of a full brake: holding the car at a stop takes no more",
        )


class DriverState(NamedTuple):
    integral_m: float = 0.0
    v_prev_mps: float = 0.0
    accel_filtered_mps2: float = 0.0


class Pedals(NamedTuple):
    accelerator: float  # 0..1
    brake_force_n: float


def step(
    p: DriverParams, s: DriverState, v_target_preview_mps: float, a_target_mps2: float, v_mps: float, dt_s: float
) -> tuple[DriverState, Pedals]:
    """One controller update. Positive effort is accelerator, negative effort brake pedal force.

    Anti-windup by conditional integration: the integral stops growing while the effort is saturated
    in the direction the error pushes it. At standstill with a zero target the driver holds the brake
    and the integral is cleared, as a driver does at a stop.
    """
    alpha = dt_s / (p.acceleration_filter_s + dt_s)
    accel = s.accel_filtered_mps2 + ((v_mps - s.v_prev_mps) / dt_s - s.accel_filtered_mps2) * alpha
    if v_target_preview_mps <= 0.0 and v_mps < 0.5:
        return DriverState(0.0, v_mps, accel), Pedals(0.0, p.hold_brake_force_n)
    error = v_target_preview_mps - v_mps
    unclamped = (
        p.kp_per_mps * error + p.ki_per_m * s.integral_m - p.kd_s_per_m * accel + p.feedforward_s2_per_m * a_target_mps2
    )
    integral = s.integral_m
    if not ((unclamped >= 1.0 and error > 0.0) or (unclamped <= -1.0 and error < 0.0)):
        integral += error * dt_s
    effort = 1.0 if unclamped > 1.0 else (-1.0 if unclamped < -1.0 else unclamped)
    state = DriverState(integral, v_mps, accel)
    if effort >= 0.0:
        return state, Pedals(effort, 0.0)
    return state, Pedals(0.0, -effort * p.brake_force_max_n)
