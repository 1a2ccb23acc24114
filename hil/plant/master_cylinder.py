"""Brake pedal, vacuum booster and tandem master cylinder of the hydraulic module (Fig. 5)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.params import param


@dataclass(frozen=True)
class MasterCylinderParams:
    pedal_ratio: float = param(
        "pedal lever ratio, pushrod force per pedal force",
        gt=0,
        within=(1, 10),
        unit="",
        why="brake pedal levers are 3-6",
    )
    booster_assist_ratio: float = param(
        "vacuum booster output per input force below run-out",
        ge=1,
        within=(1, 15),
        unit="",
        why="1: no booster; vacuum boosters assist 2-10 times",
    )
    booster_runout_input_n: float = param(
        "booster input force at which the vacuum assist is used up",
        gt=0,
        within=(50, 5000),
        unit="N",
        why="run-out at a few hundred to a few thousand N of pushrod force",
    )
    bore_mm: float = param(
        "master cylinder bore",
        gt=0,
        within=(10, 40),
        unit="mm",
        why="master cylinders are 3/4 to 1 1/4 in (19-32 mm)",
    )
    return_spring_n: float = param(
        "return spring preload the pushrod must overcome",
        ge=0,
        within=(0, 500),
        unit="N",
        why="0: none; tens of N in a car",
    )
    pressure_lag_s: float = param(
        "first-order lag of master cylinder pressure (fluid displacement)",
        gt=0,
        within=(1e-4, 1),
        unit="s",
        why="the fluid settles in 5-50 ms; 0.1 ms is below a plant step, 1 s a blocked port",
    )
    free_travel_mm: float = param(
        "pedal travel before the master cylinder ports close",
        ge=0,
        within=(0, 20),
        unit="mm",
        why="0: none; a car's is 1-5 mm",
    )

    @property
    def area_m2(self) -> float:
        return math.pi * (self.bore_mm * 1e-3) ** 2 / 4.0


def static_pressure_bar(p: MasterCylinderParams, pedal_force_n: float) -> float:
    """Master cylinder pressure the pedal force settles to: booster assist up to run-out, then 1:1."""
    f_in = pedal_force_n * p.pedal_ratio
    if f_in <= p.booster_runout_input_n:
        f_out = f_in * p.booster_assist_ratio
    else:
        f_out = p.booster_runout_input_n * p.booster_assist_ratio + (f_in - p.booster_runout_input_n)
    f_net = f_out - p.return_spring_n
    return f_net / p.area_m2 * 1e-5 if f_net > 0.0 else 0.0


def pedal_travel_mm(p: MasterCylinderParams, displaced_cm3: float) -> float:
    """Pedal travel from the fluid the master cylinder has pushed out (wheel cylinders, stroke simulator)."""
    return (p.free_travel_mm + displaced_cm3 * 1e3 / (p.area_m2 * 1e6)) * p.pedal_ratio
