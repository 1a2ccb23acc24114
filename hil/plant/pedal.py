"""Pedal force from pedal travel: the static pedal, booster and master cylinder characteristic, inverted."""

from __future__ import annotations

import numpy as np

from hil.plant.master_cylinder import pedal_travel_mm, static_pressure_bar
from hil.plant.plant import PlantParams
from hil.plant.stroke_simulator import StrokeSimulatorParams
from hil.plant.stroke_simulator import volume_cm3 as simulator_volume_cm3
from hil.plant.table import Table

__all__ = [
    "pedal_force_from_travel_n",
    "travel_at_pressure_mm",
    "full_travel_mm",
    "travel_from_fraction_mm",
    "simulator_end_stop_bar",
]

_POINTS = 2001  # grid samples per characteristic, on top of its known breakpoints


def simulator_end_stop_bar(p: StrokeSimulatorParams) -> float:
    """Pressure at which the stroke simulator's piston reaches its end stop (inverse of its two slopes)."""
    return _simulator_bar(p, p.max_travel_mm)


def _simulator_bar(p: StrokeSimulatorParams, x_mm: float) -> float:
    """Pressure that holds the simulator's piston at x_mm (below the end stop)."""
    spring = (
        p.spring1_n_mm * x_mm
        if x_mm <= p.spring2_gap_mm
        else (p.spring1_n_mm * p.spring2_gap_mm + (p.spring1_n_mm + p.spring2_n_mm) * (x_mm - p.spring2_gap_mm))
    )
    return (p.preload_n + spring) / (0.1 * p.area_mm2)  # 1 bar = 0.1 N/mm^2


def travel_at_pressure_mm(params: PlantParams, pressure_bar: float, valve_active: bool = False) -> float:
    """Static pedal travel at a master cylinder pressure, as plant.signals() computes pedal_travel_mm:
    master_cylinder.pedal_travel_mm of the fluid displaced into the rear calipers (at the rear share of
    the pressure) and the front calipers, or the stroke simulator instead of the front calipers while
    the front valve isolates them (the simulator stands in for them; both are never filled at once)."""
    wb = params.wheel_brakes
    front = (
        simulator_volume_cm3(params.stroke_simulator, pressure_bar) if valve_active else wb.front_volume(pressure_bar)
    )
    return pedal_travel_mm(params.master_cylinder, front + wb.rear_volume(pressure_bar * wb.rear_pressure_ratio))


def full_travel_mm(params: PlantParams, valve_active: bool = False) -> float:
    """The travel a fraction of 1.0 means: the pedal travel at the pressure that puts the stroke
    simulator on its end stop."""
    return travel_at_pressure_mm(params, simulator_end_stop_bar(params.stroke_simulator), valve_active)


def travel_from_fraction_mm(params: PlantParams, fraction: np.ndarray, valve_active: bool = False) -> np.ndarray:
    """Pedal travel of a travel fraction: 0 is the pedal at rest, 1.0 the travel at the stroke
    simulator's end stop (full_travel_mm)."""
    return np.asarray(fraction, dtype=float) * full_travel_mm(params, valve_active)


def _table_grid(table: Table) -> np.ndarray:
    """The uniform grid a Table resamples onto: between its points it is linear."""
    return np.linspace(table.x0, table.x1, table.last + 1)


def _travel_curve(params: PlantParams, valve_active: bool) -> tuple[np.ndarray, np.ndarray]:
    """(travel, pressure) of the static characteristic, travel strictly increasing from the pedal at rest."""
    wb, sim = params.wheel_brakes, params.stroke_simulator
    ratio = wb.rear_pressure_ratio
    # every breakpoint of the piecewise-linear volumes is on the grid, so np.interp reproduces them exactly
    kinks = [_table_grid(wb.rear_volume) / ratio]
    if valve_active:
        kinks.append(
            np.array(
                [
                    _simulator_bar(sim, 0.0),
                    _simulator_bar(sim, min(sim.spring2_gap_mm, sim.max_travel_mm)),
                    simulator_end_stop_bar(sim),
                ]
            )
        )
    else:
        kinks.append(_table_grid(wb.front_volume))
    kinks_bar = np.concatenate(kinks)
    top = float(kinks_bar.max())  # beyond it no volume grows: the characteristic is flat
    grid = np.unique(np.concatenate([np.linspace(0.0, top, _POINTS), kinks_bar[kinks_bar >= 0.0]]))
    travel = np.array([travel_at_pressure_mm(params, float(x), valve_active) for x in grid])
    # flat stretches (a constant volume over a pressure range) invert to their lowest pressure
    travel, first = np.unique(travel, return_index=True)
    return travel, grid[first]


def _force_curve(params: PlantParams, top_bar: float) -> tuple[np.ndarray, np.ndarray]:
    """(pressure, pedal force) of static_pressure_bar from the force that starts to build pressure up to
    the force giving top_bar, pressure strictly increasing."""
    mc = params.master_cylinder
    assisted = mc.booster_runout_input_n * mc.booster_assist_ratio
    # the two kinks of the booster characteristic: ports close (return spring overcome) and run-out
    closing_input = (
        mc.return_spring_n / mc.booster_assist_ratio
        if mc.return_spring_n <= assisted
        else mc.booster_runout_input_n + mc.return_spring_n - assisted
    )
    f_close, f_runout = closing_input / mc.pedal_ratio, mc.booster_runout_input_n / mc.pedal_ratio
    f_top = max(f_close, 1.0) * 2.0
    while static_pressure_bar(mc, f_top) < top_bar:  # pressure grows without bound: doubling ends
        f_top *= 2.0
    grid = np.linspace(f_close, f_top, _POINTS)
    if f_close < f_runout < f_top:
        grid = np.unique(np.append(grid, f_runout))
    pressure = np.array([static_pressure_bar(mc, float(f)) for f in grid])
    pressure, first = np.unique(pressure, return_index=True)
    return pressure, grid[first]


def pedal_force_from_travel_n(params: PlantParams, travel_mm: np.ndarray, valve_active: bool = False) -> np.ndarray:
    """Pedal force that holds each pedal travel in steady state, inverting the two static maps of the
    plant: travel(pressure) of travel_at_pressure_mm (master_cylinder.pedal_travel_mm of the caliper
    P-V volumes, or the stroke simulator's while valve_active) and pressure(force) of
    master_cylinder.static_pressure_bar (booster assist, run-out, return spring); np.interp on grids
    of both (they are monotone).

    Inside the free travel the ports are open and the model has no force: the force ramps linearly
    from 0 at rest to the force at which pressure starts to rise, so 0 mm is 0 N and the map is
    continuous. Raises ValueError for a negative or non-finite travel, or one beyond the travel at
    which every volume is full (no pressure reaches it). For a travel fraction, apply
    travel_from_fraction_mm first: 1.0 is the pedal travel at the stroke simulator's end stop.
    """
    travel = np.asarray(travel_mm, dtype=float)
    if not np.all(np.isfinite(travel)) or np.any(travel < 0.0):
        raise ValueError("pedal travel must be finite and >= 0 mm")
    curve_travel, curve_bar = _travel_curve(params, valve_active)
    if np.any(travel > curve_travel[-1]):
        raise ValueError(
            f"pedal travel {float(travel.max()):.6g} mm is beyond the model's full travel "
            f"{curve_travel[-1]:.6g} mm (calipers and simulator full)"
        )
    force_bar, force_n = _force_curve(params, float(curve_bar[-1]))
    # the pedal at rest (travel at zero pressure) holds the force that just closes the ports
    curve_force = np.interp(curve_bar, force_bar, force_n)
    if curve_travel[0] > 0.0:
        curve_travel = np.insert(curve_travel, 0, 0.0)
        curve_force = np.insert(curve_force, 0, 0.0)
    return np.interp(travel, curve_travel, curve_force)
