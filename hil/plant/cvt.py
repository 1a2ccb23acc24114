"""Metal-belt CVT: shift dynamics di/dt = b(i) w_p (F_p - F_p*) of eq. (10) tracking the desired ratio of eq. (11)."""

from __future__ import annotations

from dataclasses import dataclass, field

from hil.params import param, require, require_table
from hil.plant.table import Table


@dataclass(frozen=True)
class CvtParams:
    ratio_min: float = param("overdrive end of the speed ratio range (Table 1: 0.455)", gt=0)
    ratio_max: float = param("low end of the speed ratio range (Table 1: 2.47)", gt=0)
    shift_ratio: tuple[float, ...] = param("ratio breakpoints of b(i)", gt=0)
    shift_coefficient_per_n_rad: tuple[float, ...] = param("b(i) of eq. (10), after Ide et al.", gt=0)
    thrust_gain_n: float = param("primary thrust offset F_p - F_p* per unit ratio error", gt=0)
    thrust_limit_n: float = param("largest primary thrust offset the ratio valve can give", gt=0)
    b: Table = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        require(
            self.ratio_max > self.ratio_min,
            "ratio_max",
            f"must be above ratio_min ({self.ratio_min:g}): the range is upside down",
        )
        require_table(self.shift_ratio, self.shift_coefficient_per_n_rad, "shift_ratio", "shift_coefficient_per_n_rad")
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
    if (ratio >= p.ratio_max and rate > 0.0) or (ratio <= p.ratio_min and rate < 0.0):
        return 0.0
    return rate
