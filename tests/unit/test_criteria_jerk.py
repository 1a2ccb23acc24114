"""The jerk criterion (docs/energy.md#jerk): jerk from the recorded speed, judged where the pedal is steady."""

from __future__ import annotations

import numpy as np
import pytest

from hil.criteria import evaluate, jerk_mps3, parse_criteria, pedal_steady
from hil.io.record.schema import COLUMNS, SUMMARY_KEYS

DT = 0.01  # the record's 100 Hz
JERK_CRITERION = [
    {
        "name": "smooth_with_a_steady_pedal",
        "signal": "jerk_mps3",
        "stat": "absmax",
        "when": [{"signal": "speed_kmh", "gt": 2.0}, {"signal": "pedal_steady", "ge": 1}],
        "max": 5.0,
    }
]


def stop(step_at_s: float | None = None, step_mps2: float = 0.0, pedal_bar: float = 10.0) -> dict[str, np.ndarray]:
    """A 2 m/s^2 stop from 50 km/h at a steady pedal; with step_at_s, the deceleration steps by step_mps2
    there (what an instantly opening clutch does when the shaft's inertia leaves the wheels)."""
    t = DT * np.arange(0, 700)
    decel = np.full(t.shape, 2.0)
    if step_at_s is not None:
        decel[t >= step_at_s] += step_mps2
    v = np.maximum(50 / 3.6 - np.concatenate([[0.0], np.cumsum(decel[:-1] * DT)]), 0.0)
    return {"t_s": t, "speed_kmh": 3.6 * v, "master_cylinder_bar": np.full(t.shape, pedal_bar)}


def judge(signals: dict[str, np.ndarray]):
    (c,) = parse_criteria(JERK_CRITERION, "test.yaml", COLUMNS, SUMMARY_KEYS)
    (r,) = evaluate([c], signals, {})
    return r


def test_a_constant_deceleration_has_no_jerk():
    r = judge(stop())
    assert r.passed and r.value == pytest.approx(0.0, abs=1e-9)


def test_a_step_in_deceleration_is_its_size_over_one_sample():
    """0.5 m/s^2 from one 10 ms interval to the next: 50 m/s^3, which fails the 5 m/s^3 bound."""
    r = judge(stop(step_at_s=2.0, step_mps2=0.5))
    assert r.passed is False and r.value == pytest.approx(50.0, rel=1e-6)


def test_a_moving_pedal_is_not_judged():
    """The same step while the driver presses the pedal further: not a steady pedal, so not judged."""
    s = stop(step_at_s=2.0, step_mps2=0.5)
    s["master_cylinder_bar"] = np.where(s["t_s"] < 2.0, 10.0, 14.0)  # 4 bar more at the step
    steady = pedal_steady(s["t_s"], s["master_cylinder_bar"])
    assert steady[int(1.5 / DT)] == 1.0 and steady[int(2.0 / DT)] == 0.0 and steady[int(2.4 / DT)] == 1.0
    r = judge(s)
    assert r.passed and r.value == pytest.approx(0.0, abs=1e-9)


def test_jerk_is_the_second_difference_of_the_speed():
    t = DT * np.arange(10)
    v = 0.5 * 3.0 * t**3 / 3.0  # jerk j(t) = 3 t: the second difference samples its mean over 2 intervals
    j = jerk_mps3(t, 3.6 * v)
    assert np.isnan(j[:2]).all()
    # (a_k - a_{k-1}) / dt of v = t^3 / 2 is 3 t_{k-1} exactly (a cubic's centred second difference)
    assert j[2:] == pytest.approx(3.0 * t[1:-1], rel=1e-9, abs=1e-9)
