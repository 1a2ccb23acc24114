"""A logged pedal trace made into the bench's inputs: resampled to the plant rate, travel turned into force."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from hil.config import ReplayConfig
from hil.io.files.trace import Trace, TraceError, load_trace, resample
from hil.plant.driving_schedule import Schedule
from hil.plant.pedal import pedal_force_from_travel_n, travel_from_fraction_mm
from hil.plant.plant import PlantParams
from hil.runtime.bench import Pedals


class Replay(NamedTuple):
    pedals: Pedals
    target: Schedule | None  # the trace's own target speed, when it has one
    duration_s: float  # from the first sample to one sample period after the last


def pedals(trace: Trace, params: PlantParams, dt_s: float, method: str) -> Pedals:
    """The trace on the plant grid: pressure drives the master cylinder directly; pedal travel becomes
    the force that holds it (the pedal's static characteristic), then goes through the pedal model."""
    on_grid = resample(trace, dt_s, method)
    brake = on_grid.brake
    try:
        if trace.kind == "pedal_travel_fraction":
            brake = pedal_force_from_travel_n(params, travel_from_fraction_mm(params, brake))
        elif trace.kind == "pedal_travel_mm":
            brake = pedal_force_from_travel_n(params, brake)
    except ValueError as e:
        raise TraceError(f"{trace.source}: {e}") from None
    accel = on_grid.accelerator
    # tolist(): plain floats, so the plant computes and the record prints exactly as with the driver model
    return Pedals(trace.kind == "pressure_bar", brake.tolist(), None if accel is None else accel.tolist())


def load(cfg: ReplayConfig, base_dir: Path | None, params: PlantParams, dt_s: float) -> Replay:
    """Read, check and resample the trace of a scenario's `driver: {replay: ...}`; raises TraceError."""
    path, dbc = Path(cfg.replay), Path(cfg.dbc) if cfg.dbc else None
    if base_dir is not None:  # a scenario's trace and DBC sit beside it
        path = path if path.is_absolute() else base_dir / path
        dbc = dbc if dbc is None or dbc.is_absolute() else base_dir / dbc
    trace = load_trace(path, cfg.format, dbc, cfg.signal, cfg.start_s, cfg.end_s, cfg.max_gap_s)
    target = None
    if trace.target_speed_mps is not None:
        target = Schedule.from_samples(
            path.stem, trace.t_s.tolist(), trace.target_speed_mps.tolist(), f"replayed trace {path}", str(path)
        )
    # the last sample holds for one sample period, as every other one does
    period = float(np.median(np.diff(trace.t_s))) if len(trace.t_s) > 1 else dt_s
    return Replay(pedals(trace, params, dt_s, cfg.resample), target, trace.duration_s + period)
