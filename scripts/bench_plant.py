#!/usr/bin/env python3
"""Benchmark: microseconds per plant step (median, p99) on UDDS at 1 kHz, and simulated s per wall s.

Not a test: these machines are shared and noisy, so the figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import gc
import statistics
import time

from hil.io.files.config import load_vehicle
from hil.io.files.schedule import load_schedule
from hil.plant import driver
from hil.plant.plant import Plant, PlantInputs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--vehicle", default="yeo2002_10kw", help="parameter set name or YAML path")
    ap.add_argument("--schedule", default="udds", help="builtin schedule or CSV path")
    ap.add_argument("--integrator", default="heun", choices=("heun", "rk4"))
    ap.add_argument("--dt", type=float, default=1e-3, help="plant step [s]")
    args = ap.parse_args()

    cfg = load_vehicle(args.vehicle)
    sched = load_schedule(args.schedule)
    plant = Plant(cfg.plant, args.dt, args.integrator)
    state = plant.initial_state(cfg.soc_initial_pct)
    dp, ds = cfg.driver, driver.DriverState()
    steps = int(round(sched.duration_s / args.dt))
    cost_ns = [0] * steps
    step, clock = plant.step, time.perf_counter_ns
    gc.collect()
    gc.freeze()  # what the runtime loop does after start-up
    wall0 = time.perf_counter()
    for k in range(steps):
        t = k * args.dt
        ds, pedals = driver.step(
            dp, ds, sched.preview(t, dp.preview_s), sched.accel_at(t + dp.preview_s), state.speed_mps, args.dt
        )
        u = PlantInputs(pedals.accelerator, pedals.brake_force_n)
        t0 = clock()
        state = step(state, u)
        cost_ns[k] = clock() - t0
    wall = time.perf_counter() - wall0
    cost_us = sorted(c / 1e3 for c in cost_ns)
    p99 = cost_us[int(0.99 * (len(cost_us) - 1))]
    print(
        f"plant step ({args.integrator}, dt {args.dt * 1e3:g} ms, {args.vehicle}, {sched.name}, "
        f"{steps} steps): median {statistics.median(cost_us):.2f} us, p99 {p99:.2f} us, "
        f"max {cost_us[-1]:.1f} us"
    )
    print(
        f"closed loop (driver + plant + timing): {sched.duration_s / wall:.1f} simulated s per wall s "
        f"({wall:.1f} s wall for {sched.duration_s:.0f} s); distance {state.distance_m / 1e3:.3f} km"
    )


if __name__ == "__main__":
    main()
