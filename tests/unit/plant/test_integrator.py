"""The fixed-step integrators against scipy's solve_ivp on the same right-hand side and the same held inputs."""

from __future__ import annotations

import random

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hil.io.files.schedule import load_schedule
from hil.plant import driver
from hil.plant.plant import INTEGRATORS, MechInputs, Plant, PlantInputs, compiled_derivatives, reference_derivatives

BLOCK = 100  # steps per held block: 100 ms, so scipy has 600 smooth pieces to integrate, not 60 000


def _closed_loop_with_blocks(cfg, method: str, seconds: float = 60.0):
    """UDDS with the driver; the integrator is given the held inputs of each block's first step for the
    whole block (a plant whose ECUs update every 100 ms), and records them for scipy."""
    held: list[MechInputs] = []
    start: list[tuple[float, float, float, float]] = []
    base = INTEGRATORS[method]
    count = [0]

    def blocked(f, v, ratio, soc, x, h, dt, lo, hi):
        if count[0] % BLOCK == 0:
            held.append(MechInputs(*h))
            start.append((v, ratio, soc, x))
        count[0] += 1
        return base(f, v, ratio, soc, x, held[-1], dt, lo, hi)

    plant = Plant(cfg.plant, 1e-3, blocked)
    sched = load_schedule("udds")
    state = plant.initial_state(cfg.soc_initial_pct)
    ds = driver.DriverState()
    ends = []
    for k in range(int(seconds * 1000)):
        t = k * 1e-3
        ds, pedals = driver.step(
            cfg.driver,
            ds,
            sched.preview(t, cfg.driver.preview_s),
            sched.accel_at(t + cfg.driver.preview_s),
            state.speed_mps,
            1e-3,
        )
        state = plant.step(state, PlantInputs(pedals.accelerator, pedals.brake_force_n))
        if (k + 1) % BLOCK == 0:
            ends.append((state.speed_mps, state.ratio, state.soc, state.distance_m))
    return plant, held, start, np.array(ends)


@pytest.mark.parametrize("method", ["heun", "rk4"])
def test_sixty_seconds_of_udds_match_solve_ivp(car10, method):
    plant, held, start, fixed = _closed_loop_with_blocks(car10, method)
    f = plant.derivatives
    y = list(start[0])
    ref = []
    for h in held:
        sol = solve_ivp(
            lambda _t, s, h=h: f(s[0], s[1], s[2], h),
            (0.0, BLOCK * 1e-3),
            y,
            method="RK45",
            rtol=1e-9,
            atol=[1e-9, 1e-10, 1e-12, 1e-9],
        )
        y = list(sol.y[:, -1])
        y[0] = max(y[0], 0.0)
        ref.append(y)
    ref = np.array(ref)
    speed, soc = fixed[:, 0], fixed[:, 2]
    assert speed.max() > 10.0, "the window must include real driving"
    # issue bound: speed and SOC errors < 0.1 %; speed relative to the top speed of the window
    assert np.max(np.abs(speed - ref[:, 0])) / ref[:, 0].max() < 1e-3
    assert np.max(np.abs(soc - ref[:, 2]) / ref[:, 2]) < 1e-3
    # and the fixed step is far better than the bound (a regression guard on the method itself)
    assert np.max(np.abs(speed - ref[:, 0])) < 1e-4


def test_compiled_rhs_equals_the_block_modules(car10, car30):
    rng = random.Random(7)
    for cfg in (car10, car30):
        fast = compiled_derivatives(cfg.plant)
        for _ in range(2000):
            locked = rng.random() < 0.8
            h = MechInputs(
                rng.uniform(-80, 200),
                rng.choice([0.0, 0.18]) if locked else 0.0,
                rng.choice([0.0, rng.uniform(-150, 150)]),
                None if locked else 83.8,
                rng.uniform(0, 3000),
                rng.uniform(0.3, 2.6),
                *(lambda g: (np.sin(g), np.cos(g)))(rng.uniform(-0.1, 0.1)),
                rng.uniform(260, 310),
                rng.uniform(0.3, 0.6),
                rng.uniform(0, 500),
            )
            args = (rng.choice([0.0, rng.uniform(0, 40)]), rng.uniform(0.455, 2.47), rng.uniform(0.2, 0.9))
            got = fast(*args, h)
            want = reference_derivatives(cfg.plant, *args, h)
            assert got == pytest.approx(want, rel=1e-12, abs=1e-12)
