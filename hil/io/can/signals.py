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
from hil.io.can import generated
from hil.io.can.codec import Codec, Decoded, MessageSpec


def _same(x: float) -> float:
    return x


def _flag_from_wire(x: float) -> bool:
    return x == 1.0


def _int_from_wire(x: float) -> int:
    return int(x)


# the compiled mappings and encoders write these out rather than call them (a call per field of every
# frame); each expression is its function's body (tests/unit/io/can/test_signals.py holds them equal)
INLINE: dict[Callable[[Any], Any], str] = {
    _flag_from_wire: "({x} == 1.0)",
    _int_from_wire: "int({x})",
    units.rad_s_to_rpm: f"({{x}} / {units.RPM!r})",
    units.rpm_to_rad_s: f"({{x}} * {units.RPM!r})",
    units.w_to_kw: "({x} * 1e-3)",
    units.kw_to_w: "({x} * 1e3)",
}
for _fn, _expression in INLINE.items():
    generated.inline(_fn, _expression)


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
    """One message's fields: named values to the DBC's signals and back, and the fields straight into a
    frame (`encode`). All three are compiled once from the fields (hil/io/can/generated.py): on every
    frame the identity conversions are skipped, not called, and no loop or dict is built in between."""

    __slots__ = ("name", "spec", "frame_id", "length", "fields", "to_wire", "from_wire", "encode")

    def __init__(self, spec: MessageSpec, fields: tuple[Field, ...], codec: Codec) -> None:
        self.name = spec.name
        self.spec = spec
        self.frame_id = spec.frame_id
        self.length = spec.length  # of every frame encode() makes
        self.fields = fields
        to = tuple((f.name, f.signal, None if f.to_wire is _same else f.to_wire) for f in fields)
        back = tuple((f.signal, f.name, None if f.from_wire is _same else f.from_wire) for f in fields)
        # to_wire(values): named values (every field of the message) as the DBC's physical values
        self.to_wire: Callable[[Mapping[str, Any]], dict[str, float]] = generated.mapping(
            to, False, f"{spec.name} to_wire"
        )
        # from_wire(values): a decoded frame's values as named fields; NaN ("not available") stays NaN
        self.from_wire: Callable[[Mapping[str, float]], dict[str, Any]] = generated.mapping(
            back, True, f"{spec.name} from_wire"
        )
        # encode(fields, counter): codec.encode(name, to_wire(fields), counter), in one compiled step
        inputs = {signal: (name, convert) for name, signal, convert in to}
        self.encode: generated.Encoder = codec.encoder(spec.name, inputs)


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
            self.maps[name] = MessageMap(spec, message_fields, codec)

    def __getitem__(self, name: str) -> MessageMap:
        return self.maps[name]

    def reader(
        self, items: Iterable[tuple[str, str]], latest: Mapping[str, Decoded]
    ) -> Callable[[], tuple[Any, ...] | None]:
        """A compiled read() of named fields, (message, field) items, out of the newest decoded frames
        in `latest` (a port's, read at each call): the tuple of what each message's from_wire() would give
        for them, or None while a message has no frame. One call where a field dict a message was built."""
        compiled = []
        for message, name in items:
            f = next((f for f in self.maps[message].fields if f.name == name), None)
            if f is None:
                raise KeyError(f"{message} has no field {name}")
            compiled.append((message, f.signal, None if f.from_wire is _same else f.from_wire))
        return generated.reader(tuple(compiled), latest, "reader")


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
        self._period = period

    def due(self, cycle: int) -> tuple[str, ...]:
        """The names of the messages sent in base cycle `cycle` (counted from 0)."""
        return self._due[cycle % self._period]
