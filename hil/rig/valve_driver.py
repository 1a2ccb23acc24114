"""The reducing-valve driver of Fig. 5, emulated: the BCU's front pressure request to the valve; pass-through
when that is not safe."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from hil.params import check_fields, param
from hil.rig.device import RigDevice, clip


@dataclass(frozen=True)
class ReducingValveDriverParams:
    max_command_bar: float = param(
        default=250.0,
        doc="highest front pressure the driver will command",
        gt=0,
        within=(1, 500),
        unit="bar",
        why="brake circuits are built for at most a few hundred bar",
    )

    def __post_init__(self) -> None:
        check_fields(self)


class ValveCommand(NamedTuple):
    """What the driver gives the reducing valve: PlantInputs.front_valve_active, front_pressure_command_bar."""

    active: bool  # False: isolation valve open, front pressure follows the master cylinder
    pressure_bar: float  # set point while active; the master cylinder pressure, for information, while not


class ReducingValveDriver(RigDevice[[float, bool, bool, float, float], ValveCommand]):
    """The valve driver between the BCU's front-pressure request and the plant's reducing valve:
    step(request_bar, regulate, bcu_healthy, master_cylinder_bar, dt_s) -> ValveCommand.

    Regulates only while the BCU is healthy (the caller's verdict on timeouts and E2E) and asks to; anything
    else, including a non-finite request or an open circuit, is pass-through, so braking is never lost.
    `fallbacks` counts episodes of pass-through while regulation was asked (once per episode, not per step).
    """

    def __init__(self, params: ReducingValveDriverParams | None = None) -> None:
        self.params = params if params is not None else ReducingValveDriverParams()
        super().__init__()

    def _reset(self) -> None:
        self._fallbacks = 0
        self._in_fallback = False

    @property
    def fallbacks(self) -> int:
        return self._fallbacks

    def _sample(
        self, request_bar: float, regulate: bool, bcu_healthy: bool, master_cylinder_bar: float, dt_s: float
    ) -> ValveCommand:
        if regulate and bcu_healthy and math.isfinite(request_bar):
            return ValveCommand(True, clip(request_bar, 0.0, self.params.max_command_bar))
        return ValveCommand(False, master_cylinder_bar)

    def _offset(self, out: ValveCommand, amount_bar: float) -> ValveCommand:
        # A driver-current error shifts the regulated pressure only; in pass-through the valve is not driven.
        if not out.active:
            return out
        return ValveCommand(True, clip(out.pressure_bar + amount_bar, 0.0, self.params.max_command_bar))

    def _open_circuit(
        self, request_bar: float, regulate: bool, bcu_healthy: bool, master_cylinder_bar: float, dt_s: float
    ) -> ValveCommand:
        return ValveCommand(False, master_cylinder_bar)  # undriven: the normally-open isolation valve opens

    def _count(
        self,
        out: ValveCommand,
        request_bar: float,
        regulate: bool,
        bcu_healthy: bool,
        master_cylinder_bar: float,
        dt_s: float,
    ) -> None:
        fallback = regulate and not out.active
        if fallback and not self._in_fallback:
            self._fallbacks += 1
        self._in_fallback = fallback

    def _extra_stats(self) -> dict[str, int]:
        return {"fallbacks": self._fallbacks}
