"""The variables of the control API: every recorded signal (readable), and the bench's writable inputs
with unit and range (write, override, stimulate)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from hil.config import VehicleConfig, master_cylinder_max_bar
from hil.io.record.schema import COLUMNS_SPEC

GRADE_MAX_PCT = 30.0  # as a scenario's grade_pct: the steepest public roads climb about 30 %


class BadRequest(Exception):
    """A request the API refuses before anything changes: status (400, 404, 409, ...) and a message."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


@dataclass(frozen=True)
class Readable:
    name: str
    unit: str
    doc: str


@dataclass(frozen=True)
class Writable:
    """An input of the bench: held (an override until released) or set once (a state that then evolves)."""

    name: str
    unit: str
    doc: str
    lo: float
    hi: float
    held: bool = True
    boolean: bool = False

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "unit": self.unit,
            "doc": self.doc,
            "min": self.lo,
            "max": self.hi,
            "held": self.held,
            "boolean": self.boolean,
        }


# what the snapshot carries besides the record's columns (hil/control/live.py appends them in this order)
EXTRA = (
    Readable("grade_pct", "%", "road grade (the scenario's, or written)"),
    Readable("regen_enable", "1", "1: the BCU's regen is applied; 0: gated off, friction brakes only"),
    Readable("bcu_mode", "1", "what the BCU says of itself in BCU_Status (0 start-up, 1 active, 2 fail-safe)"),
)
READABLE: tuple[Readable, ...] = tuple(Readable(c.name, c.unit, c.doc) for c in COLUMNS_SPEC) + EXTRA
INDEX = {r.name: i for i, r in enumerate(READABLE)}  # a snapshot row's cell of each readable


def writables(vehicle: VehicleConfig) -> dict[str, Writable]:
    """The writable inputs, with the ranges of this vehicle (the driver model's and the battery's)."""
    battery = vehicle.plant.battery
    items = (
        Writable("accelerator", "1", "drive pedal opening; the driver model is out while it is held", 0.0, 1.0),
        Writable(
            "brake_force_n",
            "N",
            "brake pedal force, through pedal, booster and master cylinder",
            0.0,
            vehicle.driver.brake_force_max_n,
        ),
        Writable(
            "brake_pressure_bar",
            "bar",
            "master cylinder pressure, instead of the pedal",
            0.0,
            round(master_cylinder_max_bar(vehicle), 3),
        ),
        Writable("grade_pct", "%", "road grade", -GRADE_MAX_PCT, GRADE_MAX_PCT),
        Writable(
            "soc_pct",
            "%",
            "battery state of charge, set once (it evolves from there)",
            battery.soc_min_pct,
            battery.soc_max_pct,
            held=False,
        ),
        Writable("regen_enable", "1", "0: no regen, the valve in pass-through", 0.0, 1.0, boolean=True),
    )
    return {w.name: w for w in items}


def number(w: Writable, value: object, what: str = "value") -> float:
    """A value for `w` from a request, checked (BadRequest 400 naming the variable, else the float)."""
    if w.boolean and isinstance(value, bool):
        return 1.0 if value else 0.0
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise BadRequest(400, f"{w.name}: {what}: expected a number ({w.lo:g}..{w.hi:g}), got {_shown(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise BadRequest(400, f"{w.name}: {what}: must be finite, got {value!r}")
    if w.boolean and x not in (0.0, 1.0):
        raise BadRequest(400, f"{w.name}: {what}: expected 0 or 1 (or true/false), got {x:g}")
    if not w.lo <= x <= w.hi:
        unit = "" if w.unit == "1" else f" {w.unit}"
        raise BadRequest(400, f"{w.name}: {what}: {x:g} is outside {w.lo:g}..{w.hi:g}{unit}")
    return x


def writable(table: dict[str, Writable], name: object) -> Writable:
    if not isinstance(name, str):
        raise BadRequest(400, f"variable: expected a name, got {_shown(name)}")
    w = table.get(name)
    if w is None:
        known = ", ".join(table)
        if name in INDEX:
            raise BadRequest(400, f"{name}: a recorded signal, not an input (writable: {known})")
        raise BadRequest(404, f"{_shown(name)}: no such writable variable (writable: {known})")
    return w


def readable(name: object) -> int:
    """A readable's cell in the snapshot row (BadRequest 404 for an unknown name)."""
    if not isinstance(name, str) or name not in INDEX:
        raise BadRequest(404, f"{_shown(name)}: no such variable (GET /api/variables lists them)")
    return INDEX[name]


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
