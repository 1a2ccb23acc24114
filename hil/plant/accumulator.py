"""Hydraulic power unit: gas-charged accumulator (polytropic gas law, pre-charge) and an on/off pump."""

from __future__ import annotations

from dataclasses import dataclass

from hil.params import param, require


@dataclass(frozen=True)
class AccumulatorParams:
    gas_volume_l: float = param(
        "gas volume at pre-charge (accumulator size)",
        gt=0,
        within=(0.01, 10),
        unit="l",
        why="brake accumulators hold 0.1-1 l of gas",
    )
    precharge_bar: float = param(
        "gas pre-charge pressure (assumption: 80 bar)",
        gt=0,
        within=(1, 300),
        unit="bar",
        why="gauge pressure below the relief valve; 300 bar is the DBC's AccumulatorPressure range",
    )
    polytropic_index: float = param(
        "gas law exponent n of p V^n = const (1 isothermal, 1.4 adiabatic)",
        ge=1,
        le=1.4,
        within=(1, 1.4),
        unit="",
        why="isothermal (1) to adiabatic nitrogen (1.4)",
    )
    pump_flow_cm3_s: float = param(
        "pump delivery while on",
        gt=0,
        within=(0.1, 200),
        unit="cm3/s",
        why="a brake system's electric pump delivers a few cm3/s",
    )
    relief_bar: float = param(
        "pump relief valve setting",
        gt=0,
        within=(1, 300),
        unit="bar",
        why="gauge pressure; 300 bar is the DBC's AccumulatorPressure range",
    )
    leakage_cm3_s: float = param(
        "steady internal leakage of valves back to the reservoir",
        ge=0,
        within=(0, 50),
        unit="cm3/s",
        why="0: tight; checked to be below the pump's delivery",
    )
    initial_bar: float = param(
        "accumulator pressure at power-on",
        ge=0,
        within=(0, 300),
        unit="bar",
        why="gauge pressure, at most the relief setting",
    )

    def __post_init__(self) -> None:
        require(self.relief_bar > self.precharge_bar, "relief_bar", "must be above precharge_bar")
        require(self.initial_bar <= self.relief_bar, "initial_bar", "must not exceed relief_bar")


def pressure_bar(p: AccumulatorParams, fluid_cm3: float) -> float:
    """Gas law p V_gas^n = p0 V0^n with V_gas = V0 - fluid; with no fluid the outlet sees reservoir pressure."""
    if fluid_cm3 <= 0.0:
        return 0.0
    v0 = p.gas_volume_l * 1e3
    return p.precharge_bar * (v0 / (v0 - fluid_cm3)) ** p.polytropic_index


def fluid_cm3(p: AccumulatorParams, pressure: float) -> float:
    """Inverse of pressure_bar: fluid stored at a pressure (0 at or below pre-charge)."""
    if pressure <= p.precharge_bar:
        return 0.0
    return p.gas_volume_l * 1e3 * (1.0 - (p.precharge_bar / pressure) ** (1.0 / p.polytropic_index))


def fluid_step_cm3(
    p: AccumulatorParams, fluid: float, pressure: float, pump_on: bool, drawn_cm3: float, dt_s: float
) -> float:
    """Stored fluid after one step: pump in (while on and below relief), leakage and the valve's draw out."""
    inflow = p.pump_flow_cm3_s * dt_s if pump_on and pressure < p.relief_bar else 0.0
    out = fluid + inflow - (p.leakage_cm3_s * dt_s if fluid > 0.0 else 0.0) - drawn_cm3
    return out if out > 0.0 else 0.0
