"""Driving schedules (target speed versus time) with an O(1) pure-Python lookup for the 1 kHz loop."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hil.errors import HilError
from hil.plant.table import Table

__all__ = [
    "BUILTIN",
    "GRID_RATE_HZ",
    "GRID_STEP_S",
    "MAX_SPEED_KMH",
    "Schedule",
    "ScheduleError",
    "nedc",
    "paper_two_decelerations",
    "validate",
]

BUILTIN: tuple[str, ...] = ("udds", "hwfet", "us06", "wltc3b", "nedc", "paper")

# The grid is defined by an integer rate so that grid time i / 20 is the
# correctly rounded value of every multiple of 0.05 s (integer knots are exact).
GRID_RATE_HZ: int = 20
GRID_STEP_S: float = 1.0 / GRID_RATE_HZ

MAX_SPEED_KMH: float = 250.0
_MAX_SPEED_MPS: float = MAX_SPEED_KMH / 3.6
_KMH_TO_MPS: float = 1.0 / 3.6


class ScheduleError(HilError, ValueError):
    """A driving schedule is malformed; the message names the source and the offending row or line."""


def _row_label(index: int, line_numbers: Sequence[int] | None) -> str:
    """Name a sample by its file line when known, else by its 1-based data row."""
    if line_numbers is not None:
        return f"line {line_numbers[index]}"
    return f"data row {index + 1}"


def validate(
    time_s: Sequence[float],
    speed_mps: Sequence[float],
    where: str,
    *,
    line_numbers: Sequence[int] | None = None,
) -> None:
    """Raise ScheduleError naming `where` and the first offending sample (1-based data row, or file line).

    `line_numbers[i]` is the file line of sample i; when given, messages cite it instead of the data row.
    """
    if len(time_s) != len(speed_mps):
        raise ScheduleError(f"{where}: {len(time_s)} times but {len(speed_mps)} speeds")
    if line_numbers is not None and len(line_numbers) != len(time_s):
        raise ScheduleError(f"{where}: {len(line_numbers)} line numbers for {len(time_s)} samples")
    if len(time_s) < 2:
        at = f" {_row_label(len(time_s) - 1, line_numbers)}:" if time_s else ""
        raise ScheduleError(f"{where}:{at} {len(time_s)} sample(s); a schedule needs at least 2")
    previous_t = -math.inf
    for i, (t, v) in enumerate(zip(time_s, speed_mps)):
        problem = _sample_problem(float(t), float(v), previous_t)
        if problem:
            raise ScheduleError(f"{where}: {_row_label(i, line_numbers)}: {problem}")
        previous_t = float(t)


def _sample_problem(t: float, v: float, previous_t: float) -> str:
    """Describe what is wrong with one sample, or return '' when it is fine."""
    if not math.isfinite(t):
        return f"time {t!r} is not finite"
    if not math.isfinite(v):
        return f"speed {v!r} is not finite"
    if t == previous_t:
        return f"time {t:g} s is a duplicate of the previous sample's time"
    if t < previous_t:
        return f"time {t:g} s is decreasing (previous sample at {previous_t:g} s)"
    if v < 0.0:
        return f"speed {v:g} m/s is negative"
    if v > _MAX_SPEED_MPS:
        return f"speed {v * 3.6:g} km/h is above {MAX_SPEED_KMH:g} km/h (non-physical)"
    return ""


@dataclass(frozen=True, slots=True)
class Schedule:
    """A piecewise-linear speed trace starting at t = 0, sampled into a 0.05 s grid for fast lookup.

    The lookup grid contains every knot that is a multiple of 0.05 s, so for such
    schedules (all 1 Hz regulatory cycles) `speed_at` reproduces numpy.interp of
    the samples to rounding error. A knot off the grid is approximated: its corner
    is cut within the one 0.05 s cell that contains it.
    """

    name: str
    time_s: tuple[float, ...]
    speed_mps: tuple[float, ...]
    source: str
    _speed: Table = field(init=False, repr=False, compare=False)
    _slope_mps2: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _x_end: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        time_s = tuple(float(t) for t in self.time_s)
        speed_mps = tuple(float(v) for v in self.speed_mps)
        validate(time_s, speed_mps, where=f"schedule {self.name!r}")
        if time_s[0] != 0.0:
            raise ScheduleError(
                f"schedule {self.name!r}: starts at {time_s[0]:g} s; use Schedule.from_samples to shift it to 0"
            )
        object.__setattr__(self, "time_s", time_s)
        object.__setattr__(self, "speed_mps", speed_mps)
        grid_mps, slope_mps2 = _resample(np.asarray(time_s), np.asarray(speed_mps))
        object.__setattr__(self, "_speed", Table.on_grid(0.0, GRID_RATE_HZ, grid_mps))
        object.__setattr__(self, "_slope_mps2", slope_mps2)
        object.__setattr__(self, "_x_end", time_s[-1] * GRID_RATE_HZ)

    @classmethod
    def from_samples(
        cls,
        name: str,
        time_s: Sequence[float],
        speed_mps: Sequence[float],
        source: str,
        where: str,
        *,
        line_numbers: Sequence[int] | None = None,
    ) -> Schedule:
        """Validate samples (errors name `where` and the row or file line), shift time to start at 0."""
        validate(time_s, speed_mps, where, line_numbers=line_numbers)
        t0_s = float(time_s[0])
        return cls(name, tuple(float(t) - t0_s for t in time_s), tuple(float(v) for v in speed_mps), source)

    @property
    def duration_s(self) -> float:
        return self.time_s[-1] - self.time_s[0]

    @property
    def distance_m(self) -> float:
        return float(np.trapezoid(self.speed_mps, self.time_s))

    @property
    def max_speed_mps(self) -> float:
        return max(self.speed_mps)

    @property
    def time_of_max_speed_s(self) -> float:
        """Time of the first sample at the maximum speed."""
        return self.time_s[self.speed_mps.index(self.max_speed_mps)]

    def speed_at(self, t: float) -> float:
        """Target speed [m/s] at time t [s]; clamped to the first/last sample outside the schedule."""
        if t * GRID_RATE_HZ >= self._x_end:
            return self.speed_mps[-1]  # the last sample, also where the grid's last cell reaches past it
        return self._speed(t)

    def accel_at(self, t: float) -> float:
        """Target acceleration [m/s^2]: slope of the segment at t (right-hand at a knot), 0 outside."""
        x = t * GRID_RATE_HZ
        if x < 0.0 or x >= self._x_end:
            return 0.0
        return self._slope_mps2[int(x)]

    def preview(self, t: float, horizon_s: float) -> float:
        """Target speed horizon_s ahead of t, for a driver model's look-ahead."""
        return self.speed_at(t + horizon_s)


def _resample(time_s: np.ndarray, speed_mps: np.ndarray) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Speed at every grid point, and per grid cell the slope of the original segment under the cell's middle."""
    n_cells = max(1, math.ceil(time_s[-1] * GRID_RATE_HZ))
    grid_t = np.arange(n_cells + 1) / GRID_RATE_HZ
    grid_v = np.interp(grid_t, time_s, speed_mps)
    segment_slope = np.diff(speed_mps) / np.diff(time_s)
    middle_t = (np.arange(n_cells) + 0.5) / GRID_RATE_HZ
    segment = np.clip(np.searchsorted(time_s, middle_t, side="right") - 1, 0, len(segment_slope) - 1)
    return tuple(grid_v.tolist()), tuple(segment_slope[segment].tolist())


# --- generated schedules -------------------------------------------------------------------------

# UNECE R83 Annex 4 (also R101) Table 1, elementary urban cycle (ECE-15), 195 s:
# (operation, duration [s], speed at the end of the operation [km/h]).
# Gear changes during an acceleration hold the speed; the one after the 35 km/h
# cruise lets the speed fall to 32 km/h, the start of operation 23 (32 -> 10 km/h at -0.86 m/s^2).
ECE15_TABLE: tuple[tuple[str, float, float], ...] = (
    ("idle", 11, 0),  # 1
    ("accel", 4, 15),  # 2: 1.04 m/s^2
    ("steady", 8, 15),  # 3
    ("decel", 2, 10),  # 4: -0.69 m/s^2
    ("decel, clutch disengaged", 3, 0),  # 5: -0.92 m/s^2
    ("idle", 21, 0),  # 6
    ("accel", 5, 15),  # 7: 0.83 m/s^2
    ("gear change", 2, 15),  # 8
    ("accel", 5, 32),  # 9: 0.94 m/s^2
    ("steady", 24, 32),  # 10
    ("decel", 8, 10),  # 11: -0.75 m/s^2
    ("decel, clutch disengaged", 3, 0),  # 12: -0.92 m/s^2
    ("idle", 21, 0),  # 13
    ("accel", 5, 15),  # 14: 0.83 m/s^2
    ("gear change", 2, 15),  # 15
    ("accel", 9, 35),  # 16: 0.62 m/s^2
    ("gear change", 2, 35),  # 17
    ("accel", 8, 50),  # 18: 0.52 m/s^2
    ("steady", 12, 50),  # 19
    ("decel", 8, 35),  # 20: -0.52 m/s^2
    ("steady", 13, 35),  # 21
    ("gear change", 2, 32),  # 22
    ("decel", 7, 10),  # 23: -0.86 m/s^2
    ("decel, clutch disengaged", 3, 0),  # 24: -0.92 m/s^2
    ("idle", 7, 0),  # 25
)

# UNECE R83 Annex 4 Table 2 (appendix 1), extra-urban cycle (EUDC), 400 s, same layout.
EUDC_TABLE: tuple[tuple[str, float, float], ...] = (
    ("idle", 20, 0),  # 1
    ("accel", 5, 15),  # 2: 0.83 m/s^2
    ("gear change", 2, 15),  # 3
    ("accel", 9, 35),  # 4: 0.62 m/s^2
    ("gear change", 2, 35),  # 5
    ("accel", 8, 50),  # 6: 0.52 m/s^2
    ("gear change", 2, 50),  # 7
    ("accel", 13, 70),  # 8: 0.43 m/s^2
    ("steady", 50, 70),  # 9
    ("decel", 8, 50),  # 10: -0.69 m/s^2
    ("steady", 69, 50),  # 11
    ("accel", 13, 70),  # 12: 0.43 m/s^2
    ("steady", 50, 70),  # 13
    ("accel", 35, 100),  # 14: 0.24 m/s^2
    ("steady", 30, 100),  # 15
    ("accel", 20, 120),  # 16: 0.28 m/s^2
    ("steady", 10, 120),  # 17
    ("decel", 16, 80),  # 18: -0.69 m/s^2
    ("decel", 8, 50),  # 19: -1.04 m/s^2
    ("decel, clutch disengaged", 10, 0),  # 20: -1.39 m/s^2
    ("idle", 20, 0),  # 21
)

NEDC_SOURCE = (
    "NEDC generated from the UNECE R83/R101 phase tables: 4 x ECE-15 (195 s) + EUDC (400 s), "
    "1180 s, piecewise linear, sampled at 1 Hz"
)
PAPER_SOURCE = (
    "Two-deceleration test schedule in the spirit of Yeo & Kim 2002 Fig. 12/13 "
    "(gentle 50->0 km/h at ~0.6 m/s^2, hard 60->0 km/h at ~2.6 m/s^2); generated in code"
)


def _knots_from_table(table: Sequence[tuple[str, float, float]], t0_s: float = 0.0) -> tuple[list[float], list[float]]:
    """Corner points (time [s], speed [km/h]) of a phase table; every phase starts where the last one ended."""
    times_s, speeds_kmh = [t0_s], [0.0]
    for _operation, duration_s, end_kmh in table:
        times_s.append(times_s[-1] + duration_s)
        speeds_kmh.append(float(end_kmh))
    return times_s, speeds_kmh


def nedc() -> Schedule:
    """The NEDC at 1 Hz: 4 x ECE-15 then EUDC, 1180 s, 120 km/h top speed.

    Distances of the piecewise-linear trace: ECE-15 1.0146 km (R83 quotes the
    "theoretical distance" as 1.013 km), EUDC 6.955 km, NEDC 11.013 km
    (R83: 4 x 1.013 + 6.955 = 11.007 km).
    """
    knot_t_s: list[float] = [0.0]
    knot_kmh: list[float] = [0.0]
    for table in (ECE15_TABLE,) * 4 + (EUDC_TABLE,):
        times_s, speeds_kmh = _knots_from_table(table, knot_t_s[-1])
        knot_t_s += times_s[1:]
        knot_kmh += speeds_kmh[1:]
    # All corners are whole seconds, so 1 Hz samples represent the polyline exactly.
    time_s = np.arange(int(knot_t_s[-1]) + 1, dtype=float)
    speed_mps = np.interp(time_s, knot_t_s, knot_kmh) * _KMH_TO_MPS
    return Schedule.from_samples("nedc", time_s.tolist(), speed_mps.tolist(), NEDC_SOURCE, where="nedc()")


def paper_two_decelerations() -> Schedule:
    """A 93.5 s schedule with two decelerations to standstill, like the paper's Fig. 12/13.

    The first stop (50 -> 0 km/h in 23 s, 0.60 m/s^2) asks for less braking than a
    30 kW motor can regenerate (about 2.2 kN at 50 km/h, roughly 1.4 m/s^2 for a
    1.5 t car), so algorithm II, which applies the motor's full regenerative torque,
    over-brakes. The second (60 -> 0 km/h in 6.5 s, 2.56 m/s^2) asks for more than
    the motor can give (about 1.8 kN at 60 km/h), so friction must add. Both run to
    standstill and so cross below V1 = 10 km/h, where regeneration is faded out.
    """
    knots = (
        (0.0, 0.0),
        (5.0, 0.0),  # standstill 5 s
        (17.0, 50.0),  # 0 -> 50 km/h in 12 s
        (30.0, 50.0),  # cruise to t = 30 s
        (53.0, 0.0),  # gentle stop: 13.9 m/s in 23 s = 0.60 m/s^2
        (59.0, 0.0),  # standstill 6 s
        (73.0, 60.0),  # 0 -> 60 km/h in 14 s
        (81.0, 60.0),  # cruise 8 s
        (87.5, 0.0),  # hard stop: 16.7 m/s in 6.5 s = 2.56 m/s^2
        (93.5, 0.0),  # standstill 6 s
    )
    time_s = [t for t, _ in knots]
    speed_mps = [kmh * _KMH_TO_MPS for _, kmh in knots]
    return Schedule.from_samples("paper", time_s, speed_mps, PAPER_SOURCE, where="paper_two_decelerations()")
