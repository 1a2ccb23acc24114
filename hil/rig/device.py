"""The emulated rig parts' shared base (template method: fault injection and counting around a physics
hook) and the faults a part can be given."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, Generic, ParamSpec, TypeVar

from hil.params import require

P = ParamSpec("P")  # a device's step inputs (the last one is always dt_s, the device's own period)
Out = TypeVar("Out")


@dataclass(frozen=True)
class Stuck:
    """The output freezes at the last value the device gave (the first one, if injected before any step)."""


@dataclass(frozen=True)
class Offset:
    """`amount_bar` is added to a pressure output (a calibration or reference-voltage error)."""

    amount_bar: float

    def __post_init__(self) -> None:
        require(math.isfinite(self.amount_bar), "amount_bar", f"amount_bar must be finite, got {self.amount_bar!r}")


@dataclass(frozen=True)
class OpenCircuit:
    """A broken wire: a sensor reads no signal (NaN), an actuator is not driven (its safe state)."""


Fault = Stuck | Offset | OpenCircuit


class RigDevice(ABC, Generic[P, Out]):
    """An emulated rig part stepped by the bench loop: the public step() owns fault injection and counting,
    a subclass supplies the hooks (template method, as python-can's BusABC.recv over _recv_internal).

    The physics hook runs on every step, faulted or not, so a device's internal state keeps following its
    inputs and removing a fault gives exactly what a never-faulted twin would give. No clock, bus or file:
    time enters only as the dt_s the loop passes.

    Subclasses set their parameters before calling super().__init__(), which calls _reset().
    """

    supports_offset: ClassVar[bool] = True

    def __init__(self) -> None:
        self._power_on()

    def _power_on(self) -> None:
        self._fault: Fault | None = None
        self._steps = 0
        self._fault_steps = 0
        self._last: Out | None = None
        self._has_last = False
        self._reset()

    # public API

    def step(self, *inputs: P.args, **named: P.kwargs) -> Out:
        """One loop step: the device's healthy output, then the injected fault applied to it."""
        out = self._sample(*inputs, **named)
        fault = self._fault
        if fault is not None:
            self._fault_steps += 1
            if isinstance(fault, Stuck):
                if self._has_last:
                    out = self._last  # type: ignore[assignment]
            elif isinstance(fault, Offset):
                out = self._offset(out, fault.amount_bar)
            else:
                out = self._open_circuit(*inputs, **named)
        self._steps += 1
        self._count(out, *inputs, **named)
        self._last = out
        self._has_last = True
        return out

    def inject(self, fault: Fault | None) -> None:
        """Apply `fault` from the next step on (None removes it). Raises TypeError for anything but a Fault
        instance and ValueError for an Offset on a device whose output is not a pressure."""
        if fault is not None and not isinstance(fault, (Stuck, Offset, OpenCircuit)):
            hint = f" (pass an instance: {fault.__name__}())" if fault in (Stuck, OpenCircuit) else ""
            raise TypeError(
                f"{type(self).__name__}.inject: expected Stuck(), Offset(bar), OpenCircuit() or None,"
                f" got {fault!r}{hint}"
            )
        if isinstance(fault, Offset) and not self.supports_offset:
            raise ValueError(f"{type(self).__name__}: Offset does not apply, its output is not a pressure")
        self._fault = fault

    def reset(self) -> None:
        """Back to the power-on state of a fresh instance: no fault, zero stats, internal state and noise
        generator as constructed."""
        self._power_on()

    @property
    def fault(self) -> Fault | None:
        return self._fault

    @property
    def steps(self) -> int:
        """Steps taken since power-on or reset()."""
        return self._steps

    @property
    def fault_steps(self) -> int:
        """Steps taken with a fault injected."""
        return self._fault_steps

    @property
    def stats(self) -> dict[str, int]:
        """All counters by name, for the run record (a copy)."""
        return {"steps": self._steps, "fault_steps": self._fault_steps, **self._extra_stats()}

    # hooks

    @abstractmethod
    def _sample(self, *inputs: P.args, **named: P.kwargs) -> Out:
        """The healthy output for this step; advances the internal state."""

    @abstractmethod
    def _open_circuit(self, *inputs: P.args, **named: P.kwargs) -> Out:
        """The output with the wire broken: 'not available' for a sensor, the undriven state for an actuator."""

    @abstractmethod
    def _reset(self) -> None:
        """Set the device's own state and counters to power-on (called at construction and by reset())."""

    def _offset(self, out: Out, amount_bar: float) -> Out:
        raise NotImplementedError  # only reached when supports_offset is True and a subclass forgot this hook

    def _count(self, out: Out, *inputs: P.args, **named: P.kwargs) -> None:
        """Update the device's own counters from the output actually given."""

    def _extra_stats(self) -> dict[str, int]:
        return {}


def clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x
