"""The one map between the DBC's signals and the named, unit-suffixed fields the bench and the BCU use.

A field's unit is its name's suffix: SI where the two sides compute in SI (rad/s, W), the DBC's own
where the BCU's algorithm works in it (km/h and % for V1/V2 and the SOC weights, as in the paper's
Fig. 3), bar, N m, a bool for a flag. The map converts between a field's unit and the DBC's with the
functions of hil.units, so no caller writes a signal name or `/ RPM`, and no field is converted to SI
and back (which would move a value by a rounding step before the DBC's resolution is applied). The
send schedule is derived from GenMsgCycleTime.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any, NamedTuple

from hil import units
from hil.errors import DbcError
from hil.io.can.codec import Codec, MessageSpec


def _same(x: float) -> float:
    return x


def _flag_from_wire(x: float) -> bool:
    return x == 1.0


def _int_from_wire(x: float) -> int:
    return int(x)


class Field(NamedTuple):
    signal: str  # the DBC's name
    name: str  # ours, its unit as suffix
    to_wire: Callable[[Any], float]
    from_wire: Callable[[float], Any]


def _f(
    signal: str, name: str, to_wire: Callable[[Any], float] = _same, from_wire: Callable[[float], Any] = _same
) -> Field:
    return Field(signal, name, to_wire, from_wire)


def _flag(signal: str, name: str) -> Field:
    return Field(signal, name, _same, _flag_from_wire)  # a bool goes out as it is: the codec takes float(True)


# every payload signal of dbc/hil_bench.dbc, by message (E2E counter and CRC are the codec's)
FIELDS: dict[str, tuple[Field, ...]] = {
    "BENCH_Sensor": (_f("MasterCylPressure", "master_cylinder_bar"),),  # NaN: not available (SNA)
    "BENCH_Vehicle": (
        _flag("ClutchLocked", "clutch_locked"),
        _f("VehicleSpeed", "speed_kmh"),
        _f("MotorSpeed", "motor_speed_rad_s", units.rad_s_to_rpm, units.rpm_to_rad_s),
        _f("CvtRatio", "ratio"),
    ),
    "BENCH_Motor": (_f("RegenTorqueActual", "regen_actual_nm"),),
    "BENCH_Battery": (
        _f("BatterySoc", "soc_pct"),
        _f("ChargePowerLimit", "charge_limit_w", units.w_to_kw, units.kw_to_w),
    ),
    "BENCH_Hydraulics": (
        _flag("PumpOn", "pump_on"),
        _flag("ValveActive", "valve_active"),
        _f("AccumulatorPressure", "accumulator_bar"),
        _f("FrontPressure", "front_bar"),
        _f("RearPressure", "rear_bar"),
    ),
    "BCU_BrakeCmd": (
        _f("EchoCounter", "echo_counter", from_wire=_int_from_wire),
        _f("RegenTorqueRequest", "regen_torque_nm"),
        _f("FrontPressureRequest", "front_pressure_bar"),
        _flag("ValveMode", "regulate"),
    ),
    "BCU_Status": (
        _f("Mode", "mode", from_wire=_int_from_wire),
        _f("Algorithm", "algorithm_ii", from_wire=_int_from_wire),
        _flag("InputTimeout", "input_timeout"),
        _flag("CrcError", "crc_error"),
        _flag("CounterError", "counter_error"),
        _flag("DlcError", "dlc_error"),
        _flag("SensorInvalid", "sensor_invalid"),
        _flag("RegenActive", "regen_active"),
        _f("FaultCount", "fault_count", from_wire=_int_from_wire),
    ),
}


class MessageMap:
    """One message's fields: named values to the DBC's signals and back (on every frame: the identity
    conversions are skipped, not called)."""

    __slots__ = ("name", "spec", "fields", "_to", "_from")

    def __init__(self, spec: MessageSpec, fields: tuple[Field, ...]) -> None:
        self.name = spec.name
        self.spec = spec
        self.fields = fields
        self._to = tuple((f.signal, f.name, None if f.to_wire is _same else f.to_wire) for f in fields)
        self._from = tuple((f.signal, f.name, None if f.from_wire is _same else f.from_wire) for f in fields)

    def to_wire(self, values: Mapping[str, Any]) -> dict[str, float]:
        """Named values (every field of the message) as the DBC's physical values."""
        out: dict[str, float] = {}
        for signal, name, convert in self._to:
            x = values[name]
            out[signal] = x if convert is None else convert(x)
        return out

    def from_wire(self, values: Mapping[str, float]) -> dict[str, Any]:
        """A decoded frame's values as named fields; NaN ("not available") stays NaN."""
        out: dict[str, Any] = {}
        for signal, name, convert in self._from:
            x = values[signal]
            out[name] = x if convert is None or x != x else convert(x)
        return out


class SignalMap:
    """FIELDS checked against a loaded DBC: every message the bench and the BCU exchange is there, and
    every payload signal of it has a field (a DBC that lacks one is an error naming it, at load)."""

    def __init__(self, codec: Codec, fields: Mapping[str, tuple[Field, ...]] = FIELDS) -> None:
        self.codec = codec
        self.maps: dict[str, MessageMap] = {}
        for name, message_fields in fields.items():
            try:
                spec = codec.spec(name)
            except KeyError:
                raise DbcError(f"{codec.path}: no message {name}, which the bench and the BCU exchange") from None
            mapped = {f.signal for f in message_fields}
            missing = [s for s in spec.payload if s not in mapped]
            unknown = sorted(mapped - set(spec.payload))
            if missing or unknown:
                raise DbcError(
                    f"{codec.path}: {name} has signals {', '.join(spec.payload)}; the bench expects "
                    f"{', '.join(f.signal for f in message_fields)}"
                )
            self.maps[name] = MessageMap(spec, message_fields)

    def __getitem__(self, name: str) -> MessageMap:
        return self.maps[name]


MAX_SEND_PERIOD = 100_000  # base cycles before a node's send pattern repeats (10 ms cycles: over 16 min)


class SendSchedule:
    """Which of a node's messages are due in each of its base cycles, from their GenMsgCycleTime: a
    20 ms message goes out every other 10 ms cycle, in phase with cycle 0. Within a cycle the messages
    keep the order given (the bench sends its sensor frame last: in lockstep it closes the cycle)."""

    def __init__(self, specs: Iterable[MessageSpec], base_period_s: float) -> None:
        self.specs = tuple(specs)
        self.base_period_s = base_period_s
        every = []
        for s in self.specs:
            n = s.cycle_time_s / base_period_s
            if abs(n - round(n)) > 1e-9 or round(n) < 1:
                raise DbcError(
                    f"{s.dbc + ': ' if s.dbc else ''}{s.name}: its cycle time {s.cycle_time_s * 1e3:g} ms is not "
                    f"a whole number of the node's {base_period_s * 1e3:g} ms cycle"
                )
            every.append(round(n))
        self.every = tuple(every)
        period = math.lcm(*self.every)
        if period > MAX_SEND_PERIOD:  # the table below has one entry per base cycle of the period
            dbc = self.specs[0].dbc + ": " if self.specs and self.specs[0].dbc else ""
            raise DbcError(
                f"{dbc}the cycle times of {', '.join(s.name for s in self.specs)} repeat only every {period} "
                f"cycles of {base_period_s * 1e3:g} ms (at most {MAX_SEND_PERIOD})"
            )
        self._due = tuple(tuple(s.name for s, n in zip(self.specs, self.every) if k % n == 0) for k in range(period))

    def due(self, cycle: int) -> tuple[str, ...]:
        """The names of the messages sent in base cycle `cycle` (counted from 0)."""
        return self._due[cycle % len(self._due)]
