"""The master cylinder pressure sensor and its ADC of Fig. 5, emulated: lag, noise, quantisation, faults."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

import numpy as np

from hil.params import check_fields, param, require
from hil.rig.device import (
    Drift,
    Fault,
    Gain,
    Noise,
    Offset,
    OpenCircuit,
    RigDevice,
    Saturation,
    Stuck,
    clip,
)

NOISE_BLOCK = 4096  # noise drawn ahead at a time: one numpy call per 4 s of 1 kHz steps


@dataclass(frozen=True)
class PressureSensorParams:
    range_min_bar: float = param(
        default=0.0,
        doc="pressure at ADC code 0",
        within=(-500, 0),
        unit="bar",
        why="0 for a gauge sensor; below 0 for a bipolar (differential) one",
    )
    range_max_bar: float = param(
        default=250.0,
        doc="pressure at the ADC's full-scale code",
        within=(1, 500),
        unit="bar",
        why="brake pressure transducers are made for 10-500 bar",
    )
    adc_bits: int = param(
        default=12, doc="ADC resolution", ge=1, le=24, within=(8, 24), unit="bit", why="rig ADCs have 8-24 bits"
    )
    lag_s: float = param(
        default=0.002,
        doc="first-order lag of the sensor element (0: none)",
        ge=0,
        within=(0, 0.1),
        unit="s",
        why="0: none; a transducer responds in 0.1-5 ms",
    )
    noise_std_bar: float = param(
        default=0.05,
        doc="standard deviation of the Gaussian noise ahead of the ADC",
        ge=0,
        within=(0, 5),
        unit="bar",
        why="0: none; 5 bar is 2 % of a 250 bar range, a broken sensor",
    )

    def __post_init__(self) -> None:
        check_fields(self)
        require(
            self.range_max_bar > self.range_min_bar,
            "range_max_bar",
            f"range_max_bar ({self.range_max_bar:g}) must be above range_min_bar ({self.range_min_bar:g})",
        )

    @property
    def resolution_bar(self) -> float:
        """Pressure per ADC code: the range over 2^bits - 1 steps."""
        return (self.range_max_bar - self.range_min_bar) / (2**self.adc_bits - 1)


class PressureSensor(RigDevice[[float, float], float]):
    """A pressure transducer and its ADC: step(true_pressure_bar, dt_s) -> reading in bar; NaN ("not
    available") on an open circuit.

    Per step: first-order lag (exact discrete form for an input held over the step), Gaussian noise from a
    generator seeded with `seed`, clip to the range, round to the nearest ADC code. The lag starts settled
    at the first input: a sensor powered up on a pressurised line reads it without a start-up transient
    (which would otherwise make the pump driver see a low accumulator and start spuriously).

    Takes every fault kind. Gain, Noise and Drift act on the analog value (after lag and noise, ahead of the
    ADC), so the reading stays on a code and within the range; Saturation caps the reading at the highest
    code not above max_bar. The healthy chain runs under every fault (its noise generator included), so
    removing one gives the never-faulted sequence.
    """

    supported_faults = frozenset({Stuck, Offset, OpenCircuit, Gain, Noise, Drift, Saturation})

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
        self._rng = np.random.default_rng(self.seed)
        self._noise_bar = np.zeros(0)  # drawn ahead, NOISE_BLOCK at a time, used in turn (noise())
        self._noise_at = 0
        self._filtered_bar: float | None = None
        self._alpha_dt_s = math.nan  # dt the cached alpha belongs to (the loop's dt is fixed, exp() once)
        self._alpha = 1.0
        self._analog_bar = math.nan  # this step's value ahead of the ADC, for the analog faults
        self._fault_rng: random.Random | None = None  # a Noise fault's own generator
        self._drift_s = 0.0  # time a Drift has been active

    def noise(self, n: int) -> np.ndarray:
        """The next n steps' noise [bar], in turn: step() by step() or n at a time (the compiled plant's
        batch), the same sequence."""
        at = self._noise_at
        if at + n > self._noise_bar.shape[0]:
            fresh = self._rng.standard_normal(max(NOISE_BLOCK, n)) * self.params.noise_std_bar
            self._noise_bar = np.concatenate((self._noise_bar[at:], fresh))
            at = 0
        self._noise_at = at + n
        return self._noise_bar[at : at + n]

    def _quantise(self, x_bar: float) -> float:
        p = self.params
        x = clip(x_bar, p.range_min_bar, p.range_max_bar)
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
            x += float(self.noise(1)[0])
        self._analog_bar = x
        return self._quantise(x)

    def _offset(self, out: float, amount_bar: float) -> float:
        # The offset is analog, ahead of the ADC: the reading stays on a code and within the range.
        return out if math.isnan(out) else self._quantise(out + amount_bar)

    def _open_circuit(self, true_pressure_bar: float, dt_s: float) -> float:
        return math.nan

    def _on_inject(self, fault: Fault | None) -> None:
        if isinstance(fault, Saturation):
            p = self.params
            require(
                p.range_min_bar <= fault.max_bar <= p.range_max_bar,
                "max_bar",
                f"max_bar ({fault.max_bar:g}) must be within the sensor's range"
                f" [{p.range_min_bar:g}, {p.range_max_bar:g}] bar",
            )
        self._fault_rng = random.Random(fault.seed) if isinstance(fault, Noise) else None
        self._drift_s = 0.0

    def _apply_fault(self, out: float, fault: Fault, true_pressure_bar: float, dt_s: float) -> float:
        x = self._analog_bar
        if isinstance(fault, Gain):
            return self._quantise(fault.factor * x)
        if isinstance(fault, Noise):
            assert self._fault_rng is not None  # set by _on_inject
            return self._quantise(x + self._fault_rng.gauss(0.0, fault.std_bar))
        if isinstance(fault, Drift):
            self._drift_s += dt_s
            return self._quantise(x + fault.bar_per_s * self._drift_s)
        if isinstance(fault, Saturation):
            return min(out, self._code_at_or_below(fault.max_bar))
        return super()._apply_fault(out, fault, true_pressure_bar, dt_s)

    def _code_at_or_below(self, x_bar: float) -> float:
        """The pressure of the highest ADC code not above x_bar (x_bar within the range), computed as
        _quantise() computes a code's pressure, so the two agree to the bit."""
        lo, res = self.params.range_min_bar, self._resolution_bar
        code = math.floor((x_bar - lo) / res)
        if lo + (code + 1) * res <= x_bar:  # the division rounded down across a code
            code += 1
        elif lo + code * res > x_bar:  # ... or up
            code -= 1
        return lo + code * res
