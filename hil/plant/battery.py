"""Battery: SOC integration of eq. (9), OCV(SOC) and R_int(SOC) giving the efficiency map of Fig. 9, power limits."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hil.params import param, require, require_table
from hil.plant.table import Table


@dataclass(frozen=True)
class BatteryParams:
    capacity_kwh: float = param(
        "full-charge energy B_F of eq. (9) (assumption: 1.5 kWh NiMH)",
        gt=0,
        within=(0.1, 200),
        unit="kWh",
        why="a mild hybrid's pack (0.2 kWh) to a large electric car's",
    )
    soc_min_pct: float = param(
        "lowest usable SOC: discharge stops here",
        ge=0,
        le=100,
        within=(0, 100),
        unit="%",
        why="a state of charge: 0 empty, 100 full",
    )
    soc_max_pct: float = param(
        "highest usable SOC: charge stops here",
        ge=0,
        le=100,
        within=(0, 100),
        unit="%",
        why="a state of charge: 0 empty, 100 full",
    )
    soc_table_pct: tuple[float, ...] = param(
        "SOC breakpoints of the OCV and resistance tables",
        ge=0,
        le=100,
        within=(0, 100),
        unit="%",
        why="a state of charge: 0 empty, 100 full",
    )
    ocv_v: tuple[float, ...] = param(
        "open-circuit voltage of the pack",
        gt=0,
        within=(1, 1000),
        unit="V",
        why="one cell (1-4 V) to an 800 V-class pack",
    )
    r_discharge_ohm: tuple[float, ...] = param(
        "internal resistance while discharging",
        gt=0,
        within=(1e-4, 10),
        unit="ohm",
        why="a large low-voltage pack (about 1 mohm) to a small high-voltage NiMH pack (about 1 ohm)",
    )
    r_charge_ohm: tuple[float, ...] = param(
        "internal resistance while charging",
        gt=0,
        within=(1e-4, 10),
        unit="ohm",
        why="a large low-voltage pack (about 1 mohm) to a small high-voltage NiMH pack (about 1 ohm)",
    )
    voltage_min_v: float = param(
        "lowest terminal voltage allowed",
        gt=0,
        within=(1, 1000),
        unit="V",
        why="one cell's cut-off (about 1 V) to an 800 V-class pack's",
    )
    voltage_max_v: float = param(
        "highest terminal voltage allowed",
        gt=0,
        within=(1, 1000),
        unit="V",
        why="one cell's charge limit (1.5-4.2 V) to an 800 V-class pack's",
    )
    current_max_a: float = param(
        "current limit, both directions",
        gt=0,
        within=(1, 2000),
        unit="A",
        why="a small hybrid pack (about 100 A) to a large traction pack's peak",
    )
    ocv: Table = field(init=False, repr=False, compare=False)
    r_dis: Table = field(init=False, repr=False, compare=False)
    r_chg: Table = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        require(self.soc_max_pct > self.soc_min_pct, "soc_max_pct", f"must be above soc_min_pct ({self.soc_min_pct:g})")
        for key in ("ocv_v", "r_discharge_ohm", "r_charge_ohm"):
            require_table(self.soc_table_pct, getattr(self, key), "soc_table_pct", key)
        require(
            self.soc_table_pct[0] == 0.0 and self.soc_table_pct[-1] == 100.0, "soc_table_pct", "must span 0 to 100 %"
        )
        require(self.voltage_max_v > self.voltage_min_v, "voltage_max_v", "must be above voltage_min_v")
        soc = tuple(s / 100.0 for s in self.soc_table_pct)
        ocv = Table(soc, self.ocv_v)
        low, high = ocv(self.soc_min_pct / 100.0), ocv(self.soc_max_pct / 100.0)
        require(
            low > self.voltage_min_v,
            "voltage_min_v",
            f"must be below the open-circuit voltage at soc_min_pct ({low:g} V): the pack could not discharge there",
        )
        require(
            high < self.voltage_max_v,
            "voltage_max_v",
            f"must be above the open-circuit voltage at soc_max_pct ({high:g} V): the pack could not charge there",
        )
        object.__setattr__(self, "ocv", ocv)
        object.__setattr__(self, "r_dis", Table(soc, self.r_discharge_ohm))
        object.__setattr__(self, "r_chg", Table(soc, self.r_charge_ohm))


def current_a(ocv_v: float, r_ohm: float, terminal_power_w: float) -> float:
    """Cell current (positive discharging) that delivers terminal_power_w: P = (OCV - I R) I.

    Beyond the matched-load maximum OCV^2 / 4R no current can; it returns the current at that maximum.
    """
    disc = ocv_v * ocv_v - 4.0 * r_ohm * terminal_power_w
    return (ocv_v - math.sqrt(disc if disc > 0.0 else 0.0)) / (2.0 * r_ohm)


def soc_rate_per_s(p: BatteryParams, ocv_v: float, current: float) -> float:
    """dSOC/dt (fraction per second), eq. (9) with B_c = OCV I, the power taken from the cells."""
    return -ocv_v * current / (3.6e6 * p.capacity_kwh)


def resistance_ohm(p: BatteryParams, soc: float, terminal_power_w: float) -> float:
    return p.r_dis(soc) if terminal_power_w >= 0.0 else p.r_chg(soc)


def charge_limit_w(p: BatteryParams, soc: float) -> float:
    """Most terminal power the pack accepts now (W, >= 0): current and voltage limits, none above SOC max."""
    if soc * 100.0 >= p.soc_max_pct:
        return 0.0
    ocv, r = p.ocv(soc), p.r_chg(soc)
    i = min(p.current_max_a, (p.voltage_max_v - ocv) / r)
    return max(0.0, (ocv + i * r) * i)


def discharge_limit_w(p: BatteryParams, soc: float) -> float:
    """Most terminal power the pack delivers now (W, >= 0): current, voltage, matched load; none below SOC min."""
    if soc * 100.0 <= p.soc_min_pct:
        return 0.0
    ocv, r = p.ocv(soc), p.r_dis(soc)
    i = min(p.current_max_a, (ocv - p.voltage_min_v) / r, ocv / (2.0 * r))
    return max(0.0, (ocv - i * r) * i)


def efficiency(ocv_v: float, r_ohm: float, current: float) -> float:
    """Fig. 9: terminal/cell power discharging, cell/terminal power charging (0..1)."""
    terminal_v = ocv_v - current * r_ohm
    if current >= 0.0:
        return terminal_v / ocv_v
    return ocv_v / terminal_v
