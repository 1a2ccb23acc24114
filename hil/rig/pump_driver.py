"""The accumulator pump's on/off driver of Fig. 5, emulated: hysteresis between two pressures, off when blind."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.params import check_fields, param, require
from hil.rig.device import OpenCircuit, RigDevice, Stuck


@dataclass(frozen=True)
class PumpDriverParams:
    on_below_bar: float = param(
        default=100.0,
        ge=0,
        within=(1, 300),
        unit="bar",
        why="a gauge pressure up to the DBC's AccumulatorPressure range (300 bar)",
        doc="pump starts when the accumulator reads below this (paper: 100 bar)",
    )
    off_above_bar: float = param(
        default=120.0,
        gt=0,
        within=(1, 300),
        unit="bar",
        why="a gauge pressure up to the DBC's AccumulatorPressure range (300 bar)",
        doc="pump stops when the accumulator reads above this (paper: 120 bar)",
    )

    def __post_init__(self) -> None:
        check_fields(self)
        require(
            self.on_below_bar < self.off_above_bar,
            "on_below_bar",
            f"on_below_bar ({self.on_below_bar:g}) must be below off_above_bar ({self.off_above_bar:g}),"
            " or the hysteresis band is empty",
        )


class PumpDriver(RigDevice[[float, float], bool]):
    """The accumulator pump's on/off driver: step(accumulator_bar, dt_s) -> pump on.

    On when the reading is below on_below_bar, off above off_above_bar, unchanged in between (at exactly a
    threshold it holds). At power-on the pump runs if the first reading is below off_above_bar, so a
    partly charged accumulator is topped up. A lost reading (NaN: sensor open circuit) stops the
    pump: the relief valve would protect the circuit, but the pump must not run blind. The hysteresis state
    is then forgotten, and the next good reading follows the power-on rule. Offset does not apply (on/off
    output). `starts` counts off -> on transitions of the driven output.
    """

    supported_faults = frozenset({Stuck, OpenCircuit})  # on/off: no pressure to offset

    def __init__(self, params: PumpDriverParams | None = None) -> None:
        self.params = params if params is not None else PumpDriverParams()
        super().__init__()

    def _reset(self) -> None:
        self._on: bool | None = None  # None: no good reading yet (power-on, or after a lost one)
        self._driven = False
        self._starts = 0

    @property
    def starts(self) -> int:
        return self._starts

    def _sample(self, accumulator_bar: float, dt_s: float) -> bool:
        if math.isnan(accumulator_bar):
            self._on = None
            return False
        p = self.params
        if self._on is None:
            self._on = accumulator_bar < p.off_above_bar
        elif accumulator_bar < p.on_below_bar:
            self._on = True
        elif accumulator_bar > p.off_above_bar:
            self._on = False
        return self._on

    def _open_circuit(self, accumulator_bar: float, dt_s: float) -> bool:
        return False

    def _count(self, out: bool, accumulator_bar: float, dt_s: float) -> None:
        if out and not self._driven:
            self._starts += 1
        self._driven = out

    def _extra_stats(self) -> dict[str, int]:
        return {"starts": self._starts}
