"""The emulated rig parts' shared base (template method: fault injection and counting around a physics
hook) and the faults a part can be given."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from typing import ClassVar, Generic, ParamSpec, TypeVar, get_args

from hil.params import require

P = ParamSpec("P")  # a device's step inputs (the last one is always dt_s, the device's own period)
Out = TypeVar("Out")


@dataclass(frozen=True)
class Stuck:
    """The output freezes at the last value the device gave (the first one, if injected before any step)."""

    kind: ClassVar[str] = "stuck"


@dataclass(frozen=True)
class Offset:
    """`amount_bar` is added to a pressure output (a calibration or reference-voltage error)."""

    kind: ClassVar[str] = "offset"
    amount_bar: float

    def __post_init__(self) -> None:
        require(math.isfinite(self.amount_bar), "amount_bar", f"amount_bar must be finite, got {self.amount_bar!r}")


@dataclass(frozen=True)
class OpenCircuit:
    """A broken wire: a sensor reads no signal (NaN), an actuator is not driven (its safe state)."""

    kind: ClassVar[str] = "open_circuit"


@dataclass(frozen=True)
class Gain:
    """A pressure reading is `factor` x the healthy analog value, ahead of the ADC (a span error)."""

    kind: ClassVar[str] = "gain"
    factor: float

    def __post_init__(self) -> None:
        require(
            math.isfinite(self.factor) and self.factor > 0.0,
            "factor",
            f"factor must be finite and > 0, got {self.factor!r}",
        )


@dataclass(frozen=True)
class Noise:
    """Extra Gaussian noise of `std_bar` on a pressure reading, ahead of the ADC, from its own generator
    seeded with `seed` at injection (the device's own noise is untouched)."""

    kind: ClassVar[str] = "noise"
    std_bar: float
    seed: int = 0

    def __post_init__(self) -> None:
        require(
            math.isfinite(self.std_bar) and self.std_bar > 0.0,
            "std_bar",
            f"std_bar must be finite and > 0, got {self.std_bar!r}",
        )
        require(
            isinstance(self.seed, int) and not isinstance(self.seed, bool),
            "seed",
            f"seed must be an int, got {self.seed!r}",
        )


@dataclass(frozen=True)
class Drift:
    """An offset on a pressure reading growing by `bar_per_s` per second of the fault being active (the sum
    of the dt_s passed to step() since injection), ahead of the ADC."""

    kind: ClassVar[str] = "drift"
    bar_per_s: float

    def __post_init__(self) -> None:
        require(
            math.isfinite(self.bar_per_s) and self.bar_per_s != 0.0,
            "bar_per_s",
            f"bar_per_s must be finite and non-zero, got {self.bar_per_s!r}",
        )


@dataclass(frozen=True)
class Saturation:
    """A pressure reading never exceeds `max_bar` (a sensor saturating early); below it, the reading is
    unchanged. The device checks at injection that max_bar is within its range."""

    kind: ClassVar[str] = "saturation"
    max_bar: float

    def __post_init__(self) -> None:
        require(math.isfinite(self.max_bar), "max_bar", f"max_bar must be finite, got {self.max_bar!r}")


Fault = Stuck | Offset | OpenCircuit | Gain | Noise | Drift | Saturation
FAULT_TYPES: tuple[type[Fault], ...] = get_args(Fault)

# Why a device refuses a fault kind it does not list in supported_faults: "<Device>: <Kind> does not apply, its
# output is not <this>". Stuck and OpenCircuit apply to any output.
_APPLIES_TO: dict[type[Fault], str] = {
    Offset: "a pressure",
    Gain: "a pressure reading",
    Noise: "a pressure reading",
    Drift: "a pressure reading",
    Saturation: "a pressure reading",
}


def _spelling(kind: type[Fault]) -> str:
    """How to make one: Stuck(), Offset(amount_bar), Noise(std_bar, seed)."""
    return f"{kind.__name__}({', '.join(f.name for f in fields(kind))})"


class RigDevice(ABC, Generic[P, Out]):
    """An emulated rig part stepped by the bench loop: the public step() owns fault injection and counting,
    a subclass supplies the hooks (template method, as python-can's BusABC.recv over _recv_internal).

    The physics hook runs on every step, faulted or not, so a device's internal state keeps following its
    inputs and removing a fault gives exactly what a never-faulted twin would give. No clock, bus or file:
    time enters only as the dt_s the loop passes.

    `supported_faults` lists the fault kinds a device takes (inject() refuses the others with ValueError);
    Stuck and OpenCircuit are handled here, Offset by _offset(), any other kind by _apply_fault().

    Subclasses set their parameters before calling super().__init__(), which calls _reset().
    """

    supported_faults: ClassVar[frozenset[type[Fault]]] = frozenset({Stuck, Offset, OpenCircuit})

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
            elif isinstance(fault, OpenCircuit):
                out = self._open_circuit(*inputs, **named)
            else:
                out = self._apply_fault(out, fault, *inputs, **named)
        self._steps += 1
        self._count(out, *inputs, **named)
        self._last = out
        self._has_last = True
        return out

    def inject(self, fault: Fault | None) -> None:
        """Apply `fault` from the next step on (None removes it); each call starts a new episode (a Drift's
        time and a Noise's generator start again). Raises TypeError for anything but a Fault instance, and
        ValueError for a kind the device does not take (an Offset on a device whose output is not a
        pressure; Gain, Noise, Drift or Saturation on one whose output is not a pressure reading) or for
        parameters the device cannot take (a Saturation outside a sensor's range). A refused fault leaves
        the one injected before in place."""
        if fault is not None and not isinstance(fault, FAULT_TYPES):
            given: object = fault  # the annotation is what callers should pass, not what they do
            hint = next((f" (pass an instance: {_spelling(k)})" for k in FAULT_TYPES if given is k), "")
            raise TypeError(
                f"{type(self).__name__}.inject: expected {', '.join(_spelling(k) for k in FAULT_TYPES)} or None,"
                f" got {fault!r}{hint}"
            )
        if fault is not None and type(fault) not in self.supported_faults:
            kind = type(fault)
            needs = _APPLIES_TO.get(kind)
            why = f", its output is not {needs}" if needs is not None else f" to {type(self).__name__}"
            raise ValueError(f"{type(self).__name__}: {kind.__name__} does not apply{why}")
        self._on_inject(fault)
        self._fault = fault

    def reset(self) -> None:
        """Back to the power-on state of a fresh instance: no fault, zero stats, internal state and noise
        generator as constructed."""
        self._power_on()

    @property
    def fault(self) -> Fault | None:
        return self._fault

    @property
    def fault_name(self) -> str | None:
        """The injected fault's kind for the run record ("stuck", "offset", "open_circuit", "gain", "noise",
        "drift", "saturation"), None when healthy."""
        return None if self._fault is None else self._fault.kind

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
        raise NotImplementedError  # only reached when Offset is supported and a subclass forgot this hook

    def _apply_fault(self, out: Out, fault: Fault, *inputs: P.args, **named: P.kwargs) -> Out:
        """The output under a supported fault other than Stuck, Offset and OpenCircuit (after _sample)."""
        raise NotImplementedError(f"{type(self).__name__} lists {type(fault).__name__} but does not apply it")

    def _on_inject(self, fault: Fault | None) -> None:
        """Called by inject() for a supported fault (or None) before it takes effect: check parameters the
        device constrains (raise ValueError naming the parameter, changing nothing), then set the episode's
        own state."""

    def _count(self, out: Out, *inputs: P.args, **named: P.kwargs) -> None:
        """Update the device's own counters from the output actually given."""

    def _extra_stats(self) -> dict[str, int]:
        return {}


def clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x
