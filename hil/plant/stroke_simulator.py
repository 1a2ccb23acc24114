"""Stroke simulator of Fig. 6a: a piston on two springs that takes the master cylinder's fluid during regen."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.params import param


@dataclass(frozen=True)
class StrokeSimulatorParams:
    piston_diameter_mm: float = param(
        "simulator piston diameter", gt=0, within=(5, 60), unit="mm", why="of the order of a master cylinder's bore"
    )
    preload_n: float = param(
        "preload of the first spring", ge=0, within=(0, 2000), unit="N", why="0: none; 2000 N is 64 bar on 20 mm"
    )
    spring1_n_mm: float = param(
        "rate of the soft first spring",
        gt=0,
        within=(1, 5000),
        unit="N/mm",
        why="sized to take a caliper's few cm3 over tens of bar",
    )
    spring2_n_mm: float = param(
        "rate of the stiff second spring, in parallel once engaged",
        gt=0,
        within=(1, 10_000),
        unit="N/mm",
        why="stiffer than the first, as a caliper stiffens with pressure",
    )
    spring2_gap_mm: float = param(
        "piston travel at which the second spring engages",
        ge=0,
        within=(0, 100),
        unit="mm",
        why="0: both springs from the start; at most the longest stroke below",
    )
    max_travel_mm: float = param(
        "piston travel to the end stop", gt=0, within=(1, 100), unit="mm", why="a pedal's worth of fluid: 1-100 mm"
    )

    @property
    def area_mm2(self) -> float:
        return math.pi * self.piston_diameter_mm**2 / 4.0


def travel_mm(p: StrokeSimulatorParams, pressure_bar: float) -> float:
    """Piston travel at a pressure: the soft spring first, then both springs (the two slopes of Fig. 6b)."""
    force = pressure_bar * 0.1 * p.area_mm2 - p.preload_n  # 1 bar = 0.1 N/mm^2
    if force <= 0.0:
        return 0.0
    x = force / p.spring1_n_mm
    if x > p.spring2_gap_mm:
        x = p.spring2_gap_mm + (force - p.spring1_n_mm * p.spring2_gap_mm) / (p.spring1_n_mm + p.spring2_n_mm)
    return x if x < p.max_travel_mm else p.max_travel_mm


def volume_cm3(p: StrokeSimulatorParams, pressure_bar: float) -> float:
    """Fluid held by the simulator at a pressure."""
    return travel_mm(p, pressure_bar) * p.area_mm2 * 1e-3
