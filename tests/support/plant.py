"""Stepping the pure plant in tests."""

from __future__ import annotations

from hil.plant.plant import Plant, PlantInputs, PlantState


def run_steps(plant: Plant, state: PlantState, inputs: PlantInputs, steps: int) -> list[PlantState]:
    """The states after each of `steps` steps with the inputs held (element k is at t = (k + 1) dt)."""
    out = []
    for _ in range(steps):
        state = plant.step(state, inputs)
        out.append(state)
    return out
