"""Metal-belt CVT: shift dynamics di/dt = b(i) w_p (F_p - F_p*) of eq. (10) tracking the desired ratio of eq. (11)."""

from __future__ import annotations

from dataclasses import dataclass, field

from hil.params import param, require, require_table
from hil.plant.table import Table


@dataclass(frozen=True)
class CvtParams:
    ratio_min: float = param(
        "overdrive end of the speed ratio range (Table 1: 0.455)",
        gt=0,
        within=(0.2, 5),
        unit="",
        why="transmission ratios run from an overdrive of about 0.4 to a first gear of about 4-5",
    )
    ratio_max: float = param(
        "low end of the speed ratio range (Table 1: 2.47)",
        gt=0,
        within=(0.2, 5),
        unit="",
        why="transmission ratios run from an overdrive of about 0.4 to a first gear of about 4-5",
    )
    shift_ratio: tuple[float, ...] = param(
        "ratio breakpoints of b(i)", gt=0, within=(0.2, 5), unit="", why="as ratio_min and ratio_max"
    )
    shift_coefficient_per_n_rad: tuple[float, ...] = param(
        "b(i) of eq. (10), after Ide et al.",
        gt=0,
        within=(1e-8, 1e-4),
        unit="1/(N rad)",
        why="Ide et al. measured about 1e-6; two decades either side",
    )
    thrust_gain_n: float = param(
        "primary thrust offset F_p - F_p* per unit ratio error",
        gt=0,
        within=(10, 1e6),
        unit="N",
        why="a belt CVT's primary thrust is 10-50 kN; the gain sets a shift time constant of ms to minutes",
    )
    thrust_limit_n: float = param(
        "largest primary thrust offset the ratio valve can give",
        gt=0,
        within=(10, 1e5),
        unit="N",
        why="a fraction of the 10-50 kN a belt CVT's primary pulley is clamped with",
    )
    max_ratio_rate_per_s: float = param(
        "fastest ratio change the pulleys' hydraulics allow, either way (docs/model.md#cvt)",
        gt=0,
        within=(0.1, 20),
        unit="1/s",
        why="a slow tractor drive's 0.1 to a racing shift's 20; production belt CVTs shift their whole "
        "range (about 5:1) in one to two seconds, 1-3 per second",
    )
    b: Table = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        require(
            self.ratio_max > self.ratio_min,
            "ratio_max",
            f"must be above ratio_min ({self.ratio_min:g}): the range is upside down",
        )
        require_table(self.shift_ratio, self.shift_coefficient_per_n_rad, "shift_ratio", "shift_coefficient_per_n_rad")
        require(
            self.shift_ratio[0] <= self.ratio_min and self.shift_ratio[-1] >= self.ratio_max,
            "shift_ratio",
            f"must span ratio_min to ratio_max ({self.ratio_min:g}-{self.ratio_max:g}), but spans "
            f"{self.shift_ratio[0]:g}-{self.shift_ratio[-1]:g}: b(i) would be made up at the ends",
        )
        object.__setattr__(self, "b", Table(self.shift_ratio, self.shift_coefficient_per_n_rad))


def desired_ratio(
    p: CvtParams, w_desired_rad_s: float, v_mps: float, tyre_radius_m: float, final_drive_ratio: float
) -> float:
    """i_d = R_t w_d / (N V) of eq. (11), within the ratio range (the low end at standstill)."""
    if v_mps * p.ratio_max * final_drive_ratio <= tyre_radius_m * w_desired_rad_s:
        return p.ratio_max
    i = tyre_radius_m * w_desired_rad_s / (final_drive_ratio * v_mps)
    return p.ratio_min if i < p.ratio_min else i


def ratio_rate_per_s(p: CvtParams, ratio: float, ratio_desired: float, w_primary_rad_s: float) -> float:
    """di/dt of eq. (10). i is primary over secondary speed; the ratio controller sets the thrust offset
    F_p - F_p* proportional to the ratio error, within the valve's limit. A belt shifts only while the
    pulleys turn (the w_p factor), so the ratio must reach the low end before the car stops; the ends
    of the range are hard stops."""
    offset = p.thrust_gain_n * (ratio - ratio_desired)  # more primary thrust upshifts (lowers i)
    lim = p.thrust_limit_n
    offset = lim if offset > lim else (-lim if offset < -lim else offset)
    rate = -p.b(ratio) * w_primary_rad_s * offset
    top = p.max_ratio_rate_per_s  # the oil flow into the primary pulley bounds the shift speed
    rate = top if rate > top else (-top if rate < -top else rate)
    if (ratio >= p.ratio_max and rate > 0.0) or (ratio <= p.ratio_min and rate < 0.0):
        return 0.0
    return rate
