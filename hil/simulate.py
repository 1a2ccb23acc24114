"""Offline closed loop of driver and plant on a schedule, in simulated time only (no bus, no clock)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hil.config import VehicleConfig
from hil.plant import driver
from hil.plant.driving_schedule import Schedule
from hil.plant.plant import Plant, PlantInputs, PlantState


@dataclass(frozen=True)
class Trace:
    """Recorded signals: each PlantState field as an array, plus the target speed."""

    signals: dict[str, np.ndarray]
    final: PlantState

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]


def drive(
    cfg: VehicleConfig,
    schedule: Schedule,
    dt_s: float = 1e-3,
    record_every: int = 10,
    duration_s: float | None = None,
    regen_while_braking_nm: float = 0.0,
) -> Trace:
    """Follow `schedule` with the driver model and conventional brakes, no BCU in the loop.

    regen_while_braking_nm asks the motor for a fixed braking torque whenever the driver brakes: a
    plant exercise (charging through the motor's loss map), not a brake controller.
    """
    plant = Plant(cfg.plant, dt_s)
    state = plant.initial_state(cfg.soc_initial_pct)
    dp = cfg.driver
    ds = driver.DriverState()
    steps = int(round((schedule.duration_s if duration_s is None else duration_s) / dt_s))
    rows: list[PlantState] = []
    targets: list[float] = []
    pedals_log: list[tuple[float, float]] = []
    step = plant.step
    for k in range(steps):
        t = k * dt_s
        ds, pedals = driver.step(
            dp, ds, schedule.preview(t, dp.preview_s), schedule.accel_at(t + dp.preview_s), state.speed_mps, dt_s
        )
        regen = regen_while_braking_nm if pedals.brake_force_n > 0.0 else 0.0
        state = step(state, PlantInputs(pedals.accelerator, pedals.brake_force_n, None, regen))
        if (k + 1) % record_every == 0:
            rows.append(state)
            targets.append(schedule.speed_at(t + dt_s))
            pedals_log.append((pedals.accelerator, pedals.brake_force_n))
    columns = {name: np.array(col) for name, col in zip(PlantState._fields, zip(*rows))} if rows else {}
    columns["target_speed_mps"] = np.array(targets)
    columns["accelerator"] = np.array([a for a, _ in pedals_log])
    columns["brake_pedal_force_n"] = np.array([b for _, b in pedals_log])
    return Trace(columns, state)
