"""Reducing valve of the regen hydraulic module (Fig. 5): front pressure follows its command from the accumulator."""

from __future__ import annotations

from dataclasses import dataclass

from hil.params import param


@dataclass(frozen=True)
class ReducingValveParams:
    lag_s: float = param(
        "first-order lag of front pressure behind the command (assumption: 20 ms)",
        gt=0,
        within=(1e-4, 1),
        unit="s",
        why="a proportional valve settles in 10-100 ms; 0.1 ms is below a plant step, 1 s a stuck spool",
    )
    rate_limit_bar_s: float = param(
        "fastest rise or fall of the regulated pressure",
        gt=0,
        within=(1, 1e4),
        unit="bar/s",
        why="ABS and ESC valves move pressure at up to a few thousand bar/s",
    )


def regulated_pressure_bar(
    p_front_bar: float, command_bar: float, accumulator_bar: float, lag_alpha: float, max_step_bar: float
) -> float:
    """Front pressure after one step: the lag toward the command, clipped by the rate limit, never above
    the accumulator (a reducing valve only lowers its supply pressure).

    lag_alpha = 1 - exp(-dt / lag_s) is exact for a command held over the step; max_step_bar = rate * dt.
    """
    target = command_bar if command_bar < accumulator_bar else accumulator_bar
    if target < 0.0:
        target = 0.0
    delta = (target - p_front_bar) * lag_alpha
    if delta > max_step_bar:
        delta = max_step_bar
    elif delta < -max_step_bar:
        delta = -max_step_bar
    out = p_front_bar + delta
    return out if out < accumulator_bar else (accumulator_bar if accumulator_bar > 0.0 else 0.0)
