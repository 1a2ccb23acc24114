"""Emulated rig I/O of Fig. 5: pressure sensor and ADC, reducing-valve driver and pump driver, with fault injection."""

from __future__ import annotations

import math
import random
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, Generic, NamedTuple, ParamSpec, TypeVar

from hil.params import check_fields, param, require

P = ParamSpec("P")  # a device's step inputs (the last one is always dt_s)
Out = TypeVar("Out")


# --- faults ---------------------------------------------------------------------------------------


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
    """A broken wire: a sensor reads no signal (None), an actuator is not driven (its safe state)."""


Fault = Stuck | Offset | OpenCircuit


# --- parameters -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class PressureSensorParams:
    range_min_bar: float = param(default=0.0, doc="pressure at ADC code 0")
    range_max_bar: float = param(default=250.0, doc="pressure at the ADC's full-scale code")
    adc_bits: int = param(default=12, doc="ADC resolution", ge=1, le=24)
    lag_s: float = param(default=0.002, doc="first-order lag of the sensor element (0: none)", ge=0)
    noise_std_bar: float = param(default=0.05, doc="standard deviation of the Gaussian noise ahead of the ADC",
                                 ge=0)

    def __post_init__(self) -> None:
        check_fields(self)
        require(self.range_max_bar > self.range_min_bar, "range_max_bar",
                f"range_max_bar ({self.range_max_bar:g}) must be above range_min_bar ({self.range_min_bar:g})")

    @property
    def resolution_bar(self) -> float:
        """Pressure per ADC code: the range over 2^bits - 1 steps."""
        return (self.range_max_bar - self.range_min_bar) / (2 ** self.adc_bits - 1)


@dataclass(frozen=True)
class ReducingValveDriverParams:
    max_command_bar: float = param(default=250.0, doc="highest front pressure the driver will command", gt=0)

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class PumpDriverParams:
    on_below_bar: float = param(default=100.0, ge=0,
                                doc="pump starts when the accumulator reads below this (paper: 100 bar)")
    off_above_bar: float = param(default=120.0, gt=0,
                                 doc="pump stops when the accumulator reads above this (paper: 120 bar)")

    def __post_init__(self) -> None:
        check_fields(self)
        require(self.on_below_bar < self.off_above_bar, "on_below_bar",
                f"on_below_bar ({self.on_below_bar:g}) must be below off_above_bar ({self.off_above_bar:g}),"
                " or the hysteresis band is empty")


# --- the shared base ------------------------------------------------------------------------------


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
            raise TypeError(f"{type(self).__name__}.inject: expected Stuck(), Offset(bar), OpenCircuit() or None,"
                            f" got {fault!r}{hint}")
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


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


# --- pressure sensor ------------------------------------------------------------------------------


class PressureSensor(RigDevice[[float, float], float | None]):
    """A pressure transducer and its ADC: step(true_pressure_bar, dt_s) -> reading in bar, None if open circuit.

    Per step: first-order lag (exact discrete form for an input held over the step), Gaussian noise from a
    generator seeded with `seed`, clip to the range, round to the nearest ADC code. The lag starts settled
    at the first input: a sensor powered up on a pressurised line reads it without a start-up transient
    (which would otherwise make the pump driver see a low accumulator and start spuriously).
    """

    def __init__(self, params: PressureSensorParams | None = None, seed: int = 0) -> None:
        self.params = params if params is not None else PressureSensorParams()
        self.seed = seed
        self._resolution_bar = self.params.resolution_bar
        super().__init__()

    @property
    def resolution_bar(self) -> float:
        """Pressure per ADC code [bar]."""
        return self._resolution_bar

    def _reset(self) -> None:
        self._rng = random.Random(self.seed)
        self._filtered_bar: float | None = None
        self._alpha_dt_s = math.nan  # dt the cached alpha belongs to (the loop's dt is fixed, exp() once)
        self._alpha = 1.0

    def _quantise(self, x_bar: float) -> float:
        p = self.params
        x = _clip(x_bar, p.range_min_bar, p.range_max_bar)
        return p.range_min_bar + math.floor((x - p.range_min_bar) / self._resolution_bar + 0.5) * self._resolution_bar

    def _sample(self, true_pressure_bar: float, dt_s: float) -> float:
        if not dt_s > 0.0:
            raise ValueError(f"PressureSensor.step: dt_s must be > 0, got {dt_s!r}")
        if not math.isfinite(true_pressure_bar):
            raise ValueError(f"PressureSensor.step: true_pressure_bar must be finite, got {true_pressure_bar!r}")
        p = self.params
        if self._filtered_bar is None:
            self._filtered_bar = true_pressure_bar
        else:
            if dt_s != self._alpha_dt_s:
                self._alpha = 1.0 - math.exp(-dt_s / p.lag_s) if p.lag_s > 0.0 else 1.0
                self._alpha_dt_s = dt_s
            self._filtered_bar += self._alpha * (true_pressure_bar - self._filtered_bar)
        x = self._filtered_bar
        if p.noise_std_bar > 0.0:
            x += self._rng.gauss(0.0, p.noise_std_bar)
        return self._quantise(x)

    def _offset(self, out: float | None, amount_bar: float) -> float | None:
        # The offset is analog, ahead of the ADC: the reading stays on a code and within the range.
        return None if out is None else self._quantise(out + amount_bar)

    def _open_circuit(self, true_pressure_bar: float, dt_s: float) -> None:
        return None


# --- reducing-valve driver ------------------------------------------------------------------------


class ValveCommand(NamedTuple):
    """What the driver gives the reducing valve: PlantInputs.front_valve_active, front_pressure_command_bar."""

    active: bool  # False: isolation valve open, front pressure follows the master cylinder
    pressure_bar: float  # set point while active; the master cylinder pressure, for information, while not


class ReducingValveDriver(RigDevice[[float, bool, bool, float, float], ValveCommand]):
    """The valve driver between the BCU's front-pressure request and the plant's reducing valve:
    step(request_bar, regulate, bcu_healthy, master_cylinder_bar, dt_s) -> ValveCommand.

    Regulates only while the BCU is healthy (the caller's verdict on timeouts and E2E) and asks to; anything
    else, including a non-finite request or an open circuit, is pass-through, so braking is never lost.
    `fallbacks` counts episodes of pass-through while regulation was asked (once per episode, not per step).
    """

    def __init__(self, params: ReducingValveDriverParams | None = None) -> None:
        self.params = params if params is not None else ReducingValveDriverParams()
        super().__init__()

    def _reset(self) -> None:
        self._fallbacks = 0
        self._in_fallback = False

    @property
    def fallbacks(self) -> int:
        return self._fallbacks

    def _sample(self, request_bar: float, regulate: bool, bcu_healthy: bool, master_cylinder_bar: float,
                dt_s: float) -> ValveCommand:
        if regulate and bcu_healthy and math.isfinite(request_bar):
            return ValveCommand(True, _clip(request_bar, 0.0, self.params.max_command_bar))
        return ValveCommand(False, master_cylinder_bar)

    def _offset(self, out: ValveCommand, amount_bar: float) -> ValveCommand:
        # A driver-current error shifts the regulated pressure only; in pass-through the valve is not driven.
        if not out.active:
            return out
        return ValveCommand(True, _clip(out.pressure_bar + amount_bar, 0.0, self.params.max_command_bar))

    def _open_circuit(self, request_bar: float, regulate: bool, bcu_healthy: bool, master_cylinder_bar: float,
                      dt_s: float) -> ValveCommand:
        return ValveCommand(False, master_cylinder_bar)  # undriven: the normally-open isolation valve opens

    def _count(self, out: ValveCommand, request_bar: float, regulate: bool, bcu_healthy: bool,
               master_cylinder_bar: float, dt_s: float) -> None:
        fallback = regulate and not out.active
        if fallback and not self._in_fallback:
            self._fallbacks += 1
        self._in_fallback = fallback

    def _extra_stats(self) -> dict[str, int]:
        return {"fallbacks": self._fallbacks}


# --- pump driver ----------------------------------------------------------------------------------


class PumpDriver(RigDevice[[float | None, float], bool]):
    """The accumulator pump's on/off driver: step(accumulator_bar, dt_s) -> pump on.

    On when the reading is below on_below_bar, off above off_above_bar, unchanged in between (at exactly a
    threshold it holds). At power-on the pump runs if the first reading is below off_above_bar, so a
    partly charged accumulator is topped up. A lost reading (None or NaN: sensor open circuit) stops the
    pump: the relief valve would protect the circuit, but the pump must not run blind. The hysteresis state
    is then forgotten, and the next good reading follows the power-on rule. Offset does not apply (on/off
    output). `starts` counts off -> on transitions of the driven output.
    """

    supports_offset = False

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

    def _sample(self, accumulator_bar: float | None, dt_s: float) -> bool:
        if accumulator_bar is None or accumulator_bar != accumulator_bar:  # None or NaN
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

    def _open_circuit(self, accumulator_bar: float | None, dt_s: float) -> bool:
        return False

    def _count(self, out: bool, accumulator_bar: float | None, dt_s: float) -> None:
        if out and not self._driven:
            self._starts += 1
        self._driven = out

    def _extra_stats(self) -> dict[str, int]:
        return {"starts": self._starts}
