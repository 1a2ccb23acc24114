"""Faults as data: what a scenario (or `--fault`) injects, into which part, when and for how long; parsed and
checked before the run, so a misspelt kind or an impossible window is an error naming the fault.

A fault has a target (the emulated pressure sensor, a part of the plant, the bench's CAN frames, the BCU's
process or the host's loop), a kind with its parameters, a start (`at_s`, or a trigger `when: {signal,
gt|lt}` on a recorded signal) and an end (`for_s`, `until_s`, or none: to the run's end). `hil-bench
faults` prints the table below.
"""

from __future__ import annotations

import math
import re
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from hil.criteria import Condition
from hil.errors import ConfigError, excerpt, shown


class FaultError(ConfigError):
    """A fault that cannot be injected as written (a ConfigError: exit 2, naming the fault and the key)."""


class Param(NamedTuple):
    unit: str  # "" for a count or a name
    doc: str
    lo: float | None = None  # bounds, inclusive
    hi: float | None = None
    default: Any = None  # None: required
    kind: type = float  # float, int or str
    nonzero: bool = False


_MESSAGE = Param("", "the DBC message (BENCH_* frames the bench sends, BCU_* frames it receives)", kind=str)
_EVERY = Param("", "every n-th frame of the message, counted from the fault's start (1: all)", 1, 1_000_000, 1, int)
_PROBABILITY = Param("", "each selected frame is hit with this probability (seeded)", 1e-9, 1.0, 1.0)
_SEED = Param("", "seed of the fault's random generator (same seed, same run)", 0, 1_000_000_000, 0, int)
_SIGNAL = Param("", "the signal (default: the message's first payload signal)", default="", kind=str)

# target -> kind -> what it does, and its parameters
KINDS: dict[str, dict[str, tuple[str, dict[str, Param]]]] = {
    "pressure_sensor": {
        "stuck": ("the reading freezes at its last value", {}),
        "offset": (
            "a constant error ahead of the ADC",
            {"bar": Param("bar", "the error", -250.0, 250.0, nonzero=True)},
        ),
        "gain": ("the reading is a factor times the true pressure", {"factor": Param("", "the factor", 0.01, 10.0)}),
        "noise": (
            "extra Gaussian noise ahead of the ADC",
            {"std_bar": Param("bar", "its standard deviation", 1e-6, 100.0), "seed": _SEED},
        ),
        "drift": (
            "an error growing from 0 at the fault's start",
            {"bar_per_s": Param("bar/s", "its rate", -100.0, 100.0, nonzero=True)},
        ),
        "open_circuit": ("a broken wire: the reading is not available (SNA on the bus)", {}),
        "saturation": ("the reading never exceeds a pressure", {"max_bar": Param("bar", "the ceiling", 0.0, 250.0)}),
    },
    "reducing_valve": {
        "stuck_closed": ("while it regulates, the front pressure neither rises nor falls", {}),
        "stuck_at": (
            "while it regulates, the front pressure goes to a fixed pressure whatever the command",
            {"bar": Param("bar", "the pressure", 0.0, 250.0)},
        ),
        "slow": ("its lag is a factor longer", {"factor": Param("", "the factor", 1.5, 100.0)}),
        "leak": (
            "while it regulates, the front pressure leaks away",
            {"bar_per_s": Param("bar/s", "how fast", 0.1, 1000.0)},
        ),
    },
    "pump": {"fails_to_start": ("the pump is driven but delivers nothing", {})},
    "accumulator": {
        "leak": ("fluid leaks from the accumulator", {"cm3_per_s": Param("cm3/s", "how fast", 0.01, 100.0)}),
        "precharge_loss": (
            "the gas pre-charge is lost down to a pressure",
            {"bar": Param("bar", "the pre-charge left", 1.0, 1000.0)},
        ),
    },
    "motor": {
        "derate": (
            "the motor's torque is limited (driving and braking)",
            {"max_nm": Param("N m", "the limit", 0.0, 10_000.0)},
        ),
        "no_response": ("the motor applies no torque whatever it is asked", {}),
        "delay": (
            "the motor's braking torque follows its request with a first-order lag",
            {"lag_ms": Param("ms", "the lag's time constant", 1.0, 10_000.0)},
        ),
    },
    "clutch": {
        "opens_early": (
            "the clutch opens early: below a vehicle speed (above V1, where regen should still work)",
            {"speed_kmh": Param("km/h", "the speed", 1.0, 200.0)},
        ),
    },
    "battery": {
        "charge_limit": (
            "the battery's charge-power limit drops (default: to 0, no regen)",
            {"limit_w": Param("W", "the limit", 0.0, 1e6, 0.0)},
        ),
    },
    "can": {
        "drop": (
            "frames of the message are lost",
            {"message": _MESSAGE, "every": _EVERY, "probability": _PROBABILITY, "seed": _SEED},
        ),
        "corrupt_crc": (
            "the E2E CRC of frames of the message is wrong",
            {"message": _MESSAGE, "every": _EVERY, "probability": _PROBABILITY, "seed": _SEED},
        ),
        "wrong_dlc": (
            "frames of the message have a wrong length",
            {"message": _MESSAGE, "every": _EVERY, "probability": _PROBABILITY, "seed": _SEED},
        ),
        "freeze_counter": ("the message's alive counter stops (sent frames only)", {"message": _MESSAGE}),
        "sna": (
            "a signal of the message says 'not available' (sent frames only)",
            {"message": _MESSAGE, "signal": _SIGNAL},
        ),
        "out_of_range": (
            "a signal's raw code lies beyond its DBC range (sent frames only)",
            {"message": _MESSAGE, "signal": _SIGNAL},
        ),
        "repeat": ("the previous frame of the message is sent again (sent frames only)", {"message": _MESSAGE}),
        "delay": (
            "frames of the message reach the wire (sent) or the bench (received) late, in whole cycles",
            {"message": _MESSAGE, "delay_ms": Param("ms", "the delay", 1.0, 10_000.0)},
        ),
        "silence": ("the bus is silent for the bench: nothing it sends leaves, nothing sent to it arrives", {}),
        "babble": (
            "a babbling node floods the message's identifier with random payloads (sent frames only)",
            {
                "message": _MESSAGE,
                "frames": Param("", "frames per CAN cycle", 1, 1000, 10, int),
                "seed": _SEED,
            },
        ),
    },
}
KINDS["bcu"] = {
    "kill": ("the BCU process is killed (SIGKILL): its frames stop for good (spawned BCU)", {}),
    "stall": ("the BCU process is stopped (SIGSTOP) and continued (SIGCONT) at the fault's end (spawned BCU)", {}),
    "restart": ("the BCU process is killed and started again (spawned BCU)", {}),
}
KINDS["host"] = {
    "stall": (
        "the bench's loop stops for a while, as a host that does not schedule it (realtime)",
        {"ms": Param("ms", "how long", 1.0, 10_000.0)},
    ),
}
PROCESS_TARGETS = ("bcu", "host")  # faults outside the bench's models and port: the session injects them
RX_KINDS = ("drop", "corrupt_crc", "wrong_dlc", "delay")  # what can happen to the frames the bench receives
_TIMING = ("at_s", "when", "for_s", "until_s")


@dataclass(frozen=True)
class Fault:
    target: str
    kind: str
    params: Mapping[str, Any] = field(default_factory=dict)
    at_s: float | None = None  # start at this time, or
    when: Condition | None = None  # when this first holds (a criterion's condition: gt or lt)
    for_s: float | None = None  # end after this long, or
    until_s: float | None = None  # at this time (neither: the run's end)

    @property
    def name(self) -> str:
        where = f"[{self.params['message']}]" if "message" in self.params else ""
        return f"{self.target}.{self.kind}{where}"

    def describe(self) -> dict[str, Any]:
        """For the run record."""
        return {
            "name": self.name,
            "target": self.target,
            "kind": self.kind,
            "params": dict(self.params),
            "at_s": self.at_s,
            "when": str(self.when) if self.when else None,
            "for_s": self.for_s,
            "until_s": self.until_s,
        }


class BusInfo(NamedTuple):
    """What the fault parser needs of the DBC: per message, whether the bench sends it, its payload
    signals and those with an SNA value."""

    bench_sends: bool
    signals: tuple[str, ...]
    sna: frozenset[str]


def parse_faults(
    data: object, where: str, signals: Collection[str], bus: Mapping[str, BusInfo], duration_s: float | None = None
) -> tuple[Fault, ...]:
    """Validate a scenario's `faults:` list; raises FaultError naming `where`, the fault's index and the key.
    With duration_s, a fault that would start after the run's end is an error too."""
    if data is None:
        return ()
    if not isinstance(data, list):
        raise FaultError(f"{where}: faults: expected a list of faults, got {type(data).__name__}")
    faults = tuple(_parse_one(item, f"{where}: faults[{i}]", signals, bus) for i, item in enumerate(data))
    check_faults(faults, where, duration_s)
    return faults


def check_faults(faults: tuple[Fault, ...], where: str, duration_s: float | None) -> None:
    """Window checks across faults: none starts after the run's end, two on one target never overlap."""
    for i, f in enumerate(faults):
        at = f"{where}: faults[{i}] ({f.name})"
        if duration_s is not None and f.at_s is not None and f.at_s >= duration_s:
            raise FaultError(f"{at}: at_s: {f.at_s:g} s is not within the run ({duration_s:g} s)")
        for j in range(i):
            g = faults[j]
            if _same_target(f, g) and _overlap(f, g):
                raise FaultError(
                    f"{at}: two faults on {_target_of(f)} at one time: it overlaps faults[{j}] ({g.name}); give them "
                    "windows that do not overlap (a triggered fault's start is not known before the run)"
                )


def _target_of(f: Fault) -> str:
    return f"the {f.params['message']} frames" if "message" in f.params else f"the {f.target}"


def _same_target(f: Fault, g: Fault) -> bool:
    # bus silence is on every frame; a babbling node is another node than the bench's frames it floods
    if f.target != g.target:
        return False
    if f.target != "can" or "silence" in (f.kind, g.kind):
        return True
    return f.params.get("message") == g.params.get("message") and (f.kind == "babble") == (g.kind == "babble")


def _window(f: Fault) -> tuple[float, float]:
    start = f.at_s if f.at_s is not None else -math.inf  # a trigger may fire at any time
    if f.for_s is not None:
        end = start + f.for_s
    elif f.until_s is not None:
        end = f.until_s
    else:
        end = math.inf
    return start, end


def _overlap(f: Fault, g: Fault) -> bool:
    (a0, a1), (b0, b1) = _window(f), _window(g)
    return a0 < b1 and b0 < a1


def _number(at: str, key: str, value: object, p: Param) -> float | int | str:
    if p.kind is str:
        if not isinstance(value, str) or not value:
            raise FaultError(f"{at}: {key}: expected a name, got {shown(value)}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FaultError(f"{at}: {key}: expected a number{f' in {p.unit}' if p.unit else ''}, got {shown(value)}")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond any float: 10**400
        raise FaultError(f"{at}: {key}: {shown(value)} is too large to be a physical value") from None
    if p.kind is int and not x.is_integer():
        raise FaultError(f"{at}: {key}: expected a whole number, got {shown(value)}")
    if not math.isfinite(x):
        raise FaultError(f"{at}: {key}: must be finite, got {shown(value)}")
    if (p.lo is not None and x < p.lo) or (p.hi is not None and x > p.hi):
        raise FaultError(f"{at}: {key}: must be within {p.lo:g}..{p.hi:g}{' ' + p.unit if p.unit else ''}, got {x:g}")
    if p.nonzero and x == 0.0:
        raise FaultError(f"{at}: {key}: must not be 0 (that is no fault)")
    return int(x) if p.kind is int else x


def _parse_one(item: object, at: str, signals: Collection[str], bus: Mapping[str, BusInfo]) -> Fault:
    if not isinstance(item, dict):
        raise FaultError(f"{at}: expected a mapping with target, kind and a start, got {item!r}")
    target, kind = item.get("target"), item.get("kind")
    if target not in KINDS:
        raise FaultError(f"{at}: target: {target!r} is not one of {', '.join(KINDS)}")
    if kind not in KINDS[target]:
        raise FaultError(f"{at}: kind: {kind!r} is not a {target} fault (known: {', '.join(KINDS[target])})")
    at = f"{at} ({target}.{kind})"
    spec = KINDS[target][kind][1]
    for key in item:
        if key not in ("target", "kind", *_TIMING, *spec):
            raise FaultError(f"{at}: {key}: unknown key (known: target, kind, {', '.join((*_TIMING, *spec))})")
    params: dict[str, Any] = {}
    for key, p in spec.items():
        if key in item:
            params[key] = _number(at, key, item[key], p)
        elif p.default is None:
            raise FaultError(f"{at}: {key}: missing ({p.doc})")
        else:
            params[key] = p.default
    if "message" in params:
        _check_message(at, kind, params, bus)
    at_s = _time(at, "at_s", item.get("at_s"))
    when = _trigger(at, item.get("when"), signals)
    if (at_s is None) == (when is None):
        raise FaultError(f"{at}: needs exactly one start: at_s: SECONDS or when: {{signal: NAME, gt|lt: VALUE}}")
    for_s, until_s = _time(at, "for_s", item.get("for_s")), _time(at, "until_s", item.get("until_s"))
    if for_s is not None and until_s is not None:
        raise FaultError(f"{at}: for_s and until_s: give one end, not both")
    if for_s is not None and for_s <= 0.0:
        raise FaultError(f"{at}: for_s: must be > 0, got {for_s:g}")
    if until_s is not None and at_s is not None and until_s <= at_s:
        raise FaultError(f"{at}: until_s: {until_s:g} s is not after at_s ({at_s:g} s)")
    return Fault(target, kind, params, at_s, when, for_s, until_s)


def _check_message(at: str, kind: str, params: dict[str, Any], bus: Mapping[str, BusInfo]) -> None:
    name = params["message"]
    info = bus.get(name)
    if info is None:
        raise FaultError(f"{at}: message: {name!r} is not a message of the DBC (known: {', '.join(bus)})")
    if not info.bench_sends and kind not in RX_KINDS:
        raise FaultError(
            f"{at}: kind: {kind} applies to frames the bench sends; {name} is received (there: {', '.join(RX_KINDS)})"
        )
    if "signal" in params:
        if not params["signal"]:
            params["signal"] = info.signals[0]
        if params["signal"] not in info.signals:
            raise FaultError(f"{at}: signal: {params['signal']!r} is not in {name} (it has {', '.join(info.signals)})")
        if kind == "sna" and params["signal"] not in info.sna:
            raise FaultError(
                f"{at}: signal: {name}.{params['signal']} has no 'not available' value in the DBC "
                f"(those that have: {', '.join(sorted(info.sna)) or 'none'})"
            )


def _time(at: str, key: str, value: object) -> float | None:
    if value is None:
        return None
    x = _number(at, key, value, Param("s", key, 0.0, 1e7))
    assert isinstance(x, float)
    return x


def _trigger(at: str, value: object, signals: Collection[str]) -> Condition | None:
    if value is None:
        return None
    if not isinstance(value, dict) or "signal" not in value or len(value) != 2 or not ({"gt", "lt"} & set(value)):
        raise FaultError(
            f"{at}: when: expected {{signal: NAME, gt: VALUE}} or {{signal: NAME, lt: VALUE}}, got {value!r}"
        )
    signal = value["signal"]
    if signal not in signals:
        raise FaultError(f"{at}: when.signal: unknown signal {signal!r} (known: {', '.join(sorted(signals))})")
    op = "gt" if "gt" in value else "lt"
    x = _number(at, f"when.{op}", value[op], Param("", "threshold", -1e12, 1e12))
    return Condition(signal, op, float(x))


# --fault TARGET.KIND[:KEY=VALUE,...]@START[+FOR|..UNTIL]; START is seconds or SIGNAL<VALUE / SIGNAL>VALUE
FAULT_GRAMMAR = "TARGET.KIND[:KEY=VALUE,...]@START[+FOR_S|..UNTIL_S], START = seconds or SIGNAL<VALUE or SIGNAL>VALUE"
_SPEC = re.compile(
    r"^(?P<target>\w+)\.(?P<kind>\w+)(?::(?P<params>[^@]*))?@(?P<start>[^+]+?)(?:\+(?P<for>[^+]+)|\.\.(?P<until>.+))?$"
)
_START_TRIGGER = re.compile(r"^(?P<signal>\w+)(?P<op>[<>])(?P<value>.+)$")


def fault_from_spec(text: str) -> dict[str, Any]:
    """A `--fault` option as the mapping a scenario's faults: entry would be (parse_faults checks it);
    raises FaultError naming the option for text that does not follow FAULT_GRAMMAR."""
    m = _SPEC.match(text.strip())
    if m is None:
        raise FaultError(f"--fault {excerpt(text)}: expected {FAULT_GRAMMAR}, e.g. pressure_sensor.open_circuit@30+2")
    out: dict[str, Any] = {"target": m["target"], "kind": m["kind"]}
    for pair in filter(None, (m["params"] or "").split(",")):
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise FaultError(f"--fault {text!r}: parameter {pair!r}: expected KEY=VALUE")
        out[key.strip()] = _value(value.strip())
    start = m["start"].strip()
    trig = _START_TRIGGER.match(start)
    if trig is not None and not _is_number(start):
        out["when"] = {"signal": trig["signal"], "gt" if trig["op"] == ">" else "lt": _value(trig["value"])}
    else:
        out["at_s"] = _value(start)
    if m["for"] is not None:
        out["for_s"] = _value(m["for"].strip())
    if m["until"] is not None:
        out["until_s"] = _value(m["until"].strip())
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _value(text: str) -> Any:
    if _is_number(text):
        x = float(text)
        return int(x) if x.is_integer() and "." not in text and "e" not in text.lower() else x
    return text


def table() -> list[tuple[str, str, str]]:
    """(target.kind, what it does, its parameters with units, ranges and defaults) for `hil-bench faults`."""
    rows = []
    for target, kinds in KINDS.items():
        for kind, (doc, spec) in kinds.items():
            params = []
            for key, p in spec.items():
                text = key
                if p.lo is not None and p.hi is not None:
                    lo, hi = (str(int(p.lo)), str(int(p.hi))) if p.kind is int else (f"{p.lo:g}", f"{p.hi:g}")
                    text += f" {lo}..{hi}{' ' + p.unit if p.unit else ''}"
                if p.default == "":
                    text += " (default: the message's first signal)"
                elif p.default is not None:
                    text += f" (default {p.default:g})"
                params.append(text)
            rows.append((f"{target}.{kind}", doc, "; ".join(params) or "none"))
    return rows
