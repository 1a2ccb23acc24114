"""Named checks of a scenario over recorded signals and summary values: parsed before a run, evaluated after."""

from __future__ import annotations

import dataclasses
import difflib
import math
import operator
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple, NoReturn

import numpy as np

from hil.config import MASTER_CYLINDER_MAX_BAR
from hil.errors import one_line, shown
from hil.params import ConfigError
from hil.plant.driving_schedule import MAX_SPEED_KMH

STATS: dict[str, Callable[[np.ndarray], float]] = {
    "max": lambda x: float(np.max(x)),
    "min": lambda x: float(np.min(x)),
    "mean": lambda x: float(np.mean(x)),
    "rms": lambda x: float(np.sqrt(np.mean(x**2))),
    "absmax": lambda x: float(np.max(np.abs(x))),
    "first": lambda x: float(x[0]),
    "last": lambda x: float(x[-1]),
    "change": lambda x: float(x[-1] - x[0]),
}
_CONDITION_STATS = ("duration_s", "fraction")  # these count where `when` holds, not a signal's values
STAT_NAMES = (*STATS, *_CONDITION_STATS)
RELATIONS: dict[str, tuple[Callable[[Any, Any], Any], str]] = {
    "gt": (operator.gt, ">"),
    "ge": (operator.ge, ">="),
    "lt": (operator.lt, "<"),
    "le": (operator.le, "<="),
}
_KEYS = ("name", "description", "summary", "signal", "minus", "stat", "window_s", "when", "min", "max", "compare")
_SIGNAL_ONLY = ("minus", "stat", "window_s", "when")
# the unit is the last part of a recorded name (speed_kmh, regen_torque_nm); unknown suffixes have none
UNITS = {
    "kmh": "km/h",
    "mps": "m/s",
    "mps3": "m/s3",
    "nm": "N m",
    "n": "N",
    "bar": "bar",
    "s": "s",
    "m": "m",
    "km": "km",
    "rpm": "rpm",
    "pct": "%",
    "w": "W",
    "wh": "Wh",
    "j": "J",
    "g": "g",
    "us": "us",
}
TIME = "t_s"


class CriteriaError(ConfigError):
    """A criterion is malformed or names an unknown signal or summary key (a ConfigError, so a ValueError)."""


class Range(NamedTuple):
    """What a subject can physically be: a criterion whose bound lies beyond it can never pass."""

    lo: float
    hi: float
    unit: str
    why: str
    integer: bool = False  # a count: only whole numbers
    in_run: bool = False  # a time within the run: at most its duration, where that is known


INF = math.inf
PRESSURE_MAX_BAR = MASTER_CYLINDER_MAX_BAR  # the rig's full scale: the sensor's range, the valve driver's, the DBC's
# BENCH_Hydraulics.AccumulatorPressure's range (relief valves sit below it); the DBC is not read here, so
# tests/unit/test_criteria_ranges.py holds this to it
ACCUMULATOR_MAX_BAR = 300.0
TARGET_SPEED_MAX_KMH = MAX_SPEED_KMH  # a schedule above it is refused
_FLAG = "a 0/1 flag (its mean is the share of the time it was 1)"
_PRESSURE = f"a gauge pressure, at most the rig's full scale of {PRESSURE_MAX_BAR:g} bar"
_COUNT = "a count of events"
_POSITIVE_WORK = "energy summed from positive work only"
# Every subject a criterion may name, signals.csv's columns and summary.json's numbers (hil/io/record/schema.py).
# Wide on purpose: a range is where the value lies on any bench (pressures: up to the rig's full scale), so
# what is refused is a criterion that can never pass, not one that is merely loose.
RANGES: dict[str, Range] = {
    # -- signals.csv
    "t_s": Range(0, INF, "s", "simulated time from the run's start", in_run=True),
    "target_speed_kmh": Range(0, TARGET_SPEED_MAX_KMH, "km/h", "a schedule's speed, refused above 250 km/h"),
    "speed_kmh": Range(0, INF, "km/h", "the car does not roll backwards (the plant holds it at 0)"),
    "distance_m": Range(0, INF, "m", "travelled, never negative"),
    "accelerator": Range(0, 1, "", "a pedal opening 0..1"),
    "brake_pedal_force_n": Range(0, INF, "N", "a pedal is pushed, never pulled"),
    "master_cylinder_bar": Range(0, PRESSURE_MAX_BAR, "bar", _PRESSURE),
    "sensor_bar": Range(0, PRESSURE_MAX_BAR, "bar", "the sensor's reading, clipped to its 0..250 bar range"),
    "front_bar": Range(0, PRESSURE_MAX_BAR, "bar", _PRESSURE),
    "rear_bar": Range(0, PRESSURE_MAX_BAR, "bar", _PRESSURE),
    "accumulator_bar": Range(0, ACCUMULATOR_MAX_BAR, "bar", "a gauge pressure below the DBC's 300 bar"),
    "pump_on": Range(0, 1, "", _FLAG),
    "valve_active": Range(0, 1, "", _FLAG),
    "front_command_bar": Range(0, PRESSURE_MAX_BAR, "bar", "the valve driver clips its set point to 0..250 bar"),
    "regen_request_nm": Range(0, INF, "N m", "a braking torque, never negative"),
    "regen_torque_nm": Range(0, INF, "N m", "a braking torque, never negative"),
    "motor_torque_nm": Range(-INF, INF, "N m", "signed: driving or regenerating"),
    "engine_torque_nm": Range(-INF, INF, "N m", "signed: friction makes it negative"),
    "engine_speed_rpm": Range(0, INF, "rpm", "the shaft does not turn backwards"),
    "ratio": Range(0, INF, "", "a CVT speed ratio, positive"),
    "soc_pct": Range(0, 100, "%", "a state of charge"),
    "battery_power_w": Range(-INF, INF, "W", "signed: discharging or charging"),
    "fuel_g": Range(0, INF, "g", "fuel used, never negative"),
    "front_brake_torque_nm": Range(0, INF, "N m", "friction brakes, never negative"),
    "rear_brake_torque_nm": Range(0, INF, "N m", "friction brakes, never negative"),
    "bcu_healthy": Range(0, 1, "", _FLAG),
    "braking_demand_nm": Range(0, INF, "N m", "the driver's braking, never negative"),
    "braking_deficit_nm": Range(-INF, INF, "N m", "signed: the car may get more than the demand"),
    "clutch_locked": Range(0, 1, "", _FLAG),
    "charge_limit_w": Range(0, INF, "W", "a power limit, never negative"),
    # the energy ledger's cumulative energies (docs/energy.md)
    "traction_j": Range(0, INF, "J", _POSITIVE_WORK),
    "powertrain_braking_j": Range(0, INF, "J", _POSITIVE_WORK),
    "friction_j": Range(0, INF, "J", _POSITIVE_WORK),
    "front_friction_j": Range(0, INF, "J", _POSITIVE_WORK),
    "road_load_j": Range(0, INF, "J", "rolling and air resistance only take energy"),
    "climb_j": Range(-INF, INF, "J", "signed: up (> 0) or down the grade"),
    "engine_drag_j": Range(0, INF, "J", _POSITIVE_WORK),
    "driveline_loss_j": Range(-INF, INF, "J", "signed: eq. (6)'s 1/eta on the shaft's inertia can give a little back"),
    "regen_shaft_j": Range(0, INF, "J", _POSITIVE_WORK),
    "regen_wheel_j": Range(0, INF, "J", _POSITIVE_WORK),
    "clutch_torque_nm": Range(0, INF, "N m", "slipping, only the idling engine's drive; locked, the shaft's"),
    "clutch_in_j": Range(0, INF, "J", _POSITIVE_WORK),
    "clutch_slip_j": Range(0, INF, "J", "heat, never negative"),
    "battery_terminal_j": Range(-INF, INF, "J", "signed: drawn (> 0) or charged"),
    "battery_loss_j": Range(0, INF, "J", "a resistive loss, never negative"),
    "battery_cell_j": Range(-INF, INF, "J", "signed: drawn (> 0) or stored"),
    # -- summary.json (fuel_g is both: the same quantity)
    "recoverable_energy_wh": Range(0, INF, "Wh", "what the motor could have taken, never negative"),
    "ledger_closure_pct": Range(-INF, INF, "%", "signed: the ledger's out less its in, of its in"),
    "jerk_braking_p99_mps3": Range(0, INF, "m/s3", "of the jerk's magnitude"),
    "fuel_soc_corrected_g": Range(-INF, INF, "g", "signed: a battery charged from fuel can correct it below 0"),
    "battery_energy_change_wh": Range(-INF, INF, "Wh", "signed: stored (> 0) or drawn from the cells"),
    "net_energy_change_pct": Range(-INF, INF, "%", "signed, of the fuel's energy (SAE J1711)"),
    "duration_s": Range(0, INF, "s", "the simulated time the scenario ran", in_run=True),
    "distance_km": Range(0, INF, "km", "travelled, never negative"),
    "traction_energy_wh": Range(0, INF, "Wh", "energy summed from positive work only"),
    "braking_energy_wh": Range(0, INF, "Wh", "energy summed from positive work only"),
    "regen_energy_wh": Range(0, INF, "Wh", "energy summed from positive work only"),
    "friction_energy_wh": Range(0, INF, "Wh", "energy summed from positive work only"),
    "soc_start": Range(0, 100, "%", "a state of charge"),
    "soc_end": Range(0, 100, "%", "a state of charge"),
    "speed_error_rms_kmh": Range(0, INF, "km/h", "of the error's magnitude"),
    "speed_error_max_kmh": Range(0, INF, "km/h", "of the error's magnitude"),
    "lateness_p99_us": Range(0, INF, "us", "a wake-up after its deadline (0 in lockstep)"),
    "overruns": Range(0, INF, "", _COUNT, integer=True),
    "real_time_factor": Range(0, INF, "", "simulated over wall time"),
    "can_tx": Range(0, INF, "", _COUNT, integer=True),
    "can_rx": Range(0, INF, "", _COUNT, integer=True),
    "e2e_errors": Range(0, INF, "", _COUNT, integer=True),
    "stale_frames": Range(0, INF, "", _COUNT, integer=True),
    "bcu_timeouts": Range(0, INF, "", _COUNT, integer=True),
    "valve_fallbacks": Range(0, INF, "", _COUNT, integer=True),
    "implausible_commands": Range(0, INF, "", _COUNT, integer=True),
    "pump_starts": Range(0, INF, "", _COUNT, integer=True),
    "dropped_records": Range(0, INF, "", _COUNT, integer=True),
    "braking_deficit_max_pct": Range(0, 100, "%", "a share of the demand (what the car got is never negative)"),
    "braking_deficit_s": Range(0, INF, "s", "a time, never negative"),
    "braking_deficit_episodes": Range(0, INF, "", _COUNT, integer=True),
    "braking_deficit_tolerance_s": Range(0, INF, "s", "a time, never negative"),
    "bcu_failsafe_s": Range(0, INF, "s", "a time, never negative"),
    "bcu_fault_episodes": Range(0, INF, "", _COUNT, integer=True),
    "can_frames_dropped": Range(0, INF, "", _COUNT, integer=True),
    "fault_reaction_max_s": Range(0, INF, "s", "a time, never negative"),
    "faults_undetected": Range(0, INF, "", _COUNT, integer=True),
}
_UNBOUNDED = Range(-INF, INF, "", "no range known")

# -- derived signals: computed from the record's columns when a criterion names them (docs/energy.md#jerk)
STEADY_PEDAL_BAR = 1.0  # the driver brakes: the master cylinder above 1 bar (the braking-integrity check's)
STEADY_BAND_BAR = 0.5  # and holds the pedal: within 0.5 bar (a PID hold wanders by tenths; 0.5 bar is 18 N m an axle)
STEADY_HALF_WINDOW_S = 0.25  # over the half second around the sample (a pedal moved within it is not held)


def jerk_mps3(t_s: np.ndarray, speed_kmh: np.ndarray) -> np.ndarray:
    """Jerk at each sample: the change of the mean acceleration over the two intervals before it, per
    interval (no filter beyond that: at 100 Hz the CAN cycle's own steps show); NaN at the first two."""
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(speed_kmh, dtype=float) / 3.6
    out = np.full(t.shape, np.nan)
    if t.size >= 3:
        dt = np.diff(t)
        with np.errstate(divide="ignore", invalid="ignore"):
            a = np.diff(v) / dt
            out[2:] = np.diff(a) / dt[1:]
    return out


def pedal_steady(t_s: np.ndarray, master_cylinder_bar: np.ndarray) -> np.ndarray:
    """1 where the driver brakes with a steady pedal: the master cylinder above STEADY_PEDAL_BAR and within
    STEADY_BAND_BAR over STEADY_HALF_WINDOW_S either side of the sample; else 0."""
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(master_cylinder_bar, dtype=float)
    if t.size < 2:
        return np.zeros(t.shape)
    half = max(1, int(round(STEADY_HALF_WINDOW_S / float(np.median(np.diff(t))))))
    window = np.lib.stride_tricks.sliding_window_view(np.pad(p, half, mode="edge"), 2 * half + 1)
    steady = (p > STEADY_PEDAL_BAR) & (window.max(axis=1) - window.min(axis=1) <= STEADY_BAND_BAR)
    return steady.astype(float)


DERIVED: dict[str, tuple[tuple[str, ...], Callable[..., np.ndarray]]] = {
    "jerk_mps3": (("t_s", "speed_kmh"), jerk_mps3),
    "pedal_steady": (("t_s", "master_cylinder_bar"), pedal_steady),
}
DERIVED_RANGES = {
    "jerk_mps3": Range(-INF, INF, "m/s3", "signed: the change of the car's acceleration"),
    "pedal_steady": Range(0, 1, "", _FLAG),
}


def _with_derived(signals: Collection[str]) -> set[str]:
    """The signal names a criterion may use: the recorded ones and the derived ones they allow."""
    known = set(signals)
    return known | {n for n, (needs, _) in DERIVED.items() if set(needs) <= known}


KNOWN_SHOWN = 12  # names an error lists of a longer set: its message stays one short line


def _known(name: object, known: Collection[str], where: str) -> str:
    """What an error about an unknown name says of the known ones: the closest, else the first few."""
    close = difflib.get_close_matches(str(name), known, n=3)
    if close:
        return f"did you mean {' or '.join(close)}?"
    names = sorted(known)
    more = f", ... ({len(names)} in all, the names in a {where})" if len(names) > KNOWN_SHOWN else ""
    return f"known: {', '.join(names[:KNOWN_SHOWN])}{more}"


# a run ends on the plant step nearest its duration_s, up to half a step later: 10 ms covers 100 Hz and up
RUN_END_SLACK_S = 0.01


def unit_of(name: str) -> str:
    return UNITS.get(name.rsplit("_", 1)[-1], "") if "_" in name else ""


@dataclass(frozen=True)
class Condition:
    signal: str
    relation: str  # gt, ge, lt, le
    threshold: float

    def __str__(self) -> str:
        return f"{self.signal} {RELATIONS[self.relation][1]} {self.threshold:g}"


@dataclass(frozen=True)
class Compare:
    run: str
    relation: str
    margin: float = 0.0


@dataclass(frozen=True)
class Criterion:
    name: str
    description: str | None = None
    summary: str | None = None  # exactly one of summary and signal
    signal: str | None = None
    minus: str | None = None
    stat: str | None = None
    window_s: tuple[float, float] | None = None
    when: tuple[Condition, ...] = ()
    min: float | None = None
    max: float | None = None
    compare: Compare | None = None

    @property
    def unit(self) -> str:
        if self.summary is not None:
            return unit_of(self.summary)
        return {"duration_s": "s", "fraction": ""}.get(self.stat or "", unit_of(self.signal or ""))

    @property
    def subject(self) -> str:
        if self.summary is not None:
            return self.summary
        text = f"{self.stat} {self.signal}" + (f" - {self.minus}" if self.minus else "")
        if self.stat in _CONDITION_STATS:
            text = f"{self.stat} of {self.signal}"
        if self.window_s is not None:
            text += f" in t [{self.window_s[0]:g}, {self.window_s[1]:g}] s"
        if self.when:
            text += " where " + " and ".join(map(str, self.when))
        return text


class RunData(NamedTuple):
    signals: Mapping[str, Any]  # arrays (or lists) of samples by column name
    summary: Mapping[str, Any]


@dataclass(frozen=True)
class Result:
    name: str
    passed: bool | None  # None: not evaluated (a compare whose other run was not given)
    value: float | None  # None when nothing could be measured; never NaN
    bound: str
    message: str
    unit: str = ""
    description: str | None = None

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)  # all plain values; value is None rather than NaN


# ------------------------------------------------------------------------------------------- parsing


def _kind(value: object) -> str:
    return (
        "a list"
        if isinstance(value, list)
        else "a mapping"
        if isinstance(value, dict)
        else f"{type(value).__name__} {value!r}"
    )


def parse_criteria(
    data: object,
    where: str,
    signals: Collection[str],
    summary_keys: Collection[str],
    duration_s: float | None = None,
) -> tuple[Criterion, ...]:
    """Validate the `criteria:` list of a scenario; raises CriteriaError naming `where`, the index and name.
    A bound outside its subject's physical range (RANGES) or a window outside [0, duration_s] (when the
    scenario gives its duration) is an error too: such a criterion could only fail after the run."""
    if data is None:
        return ()
    if not isinstance(data, list):
        raise CriteriaError(f"{where}: criteria: expected a list of mappings, got {_kind(data)}")
    out: list[Criterion] = []
    seen: dict[str, int] = {}
    for i, item in enumerate(data):
        c = _parse_one(item, f"{where}: criteria[{i}]", _with_derived(signals), set(summary_keys), duration_s)
        if c.name in seen:
            raise CriteriaError(f"{where}: criteria[{i}] ({c.name}): name already used by criteria[{seen[c.name]}]")
        seen[c.name] = i
        out.append(c)
    return tuple(out)


def _parse_one(raw: object, at: str, signals: set[str], summary_keys: set[str], duration_s: float | None) -> Criterion:
    name = raw.get("name") if isinstance(raw, dict) else None
    if isinstance(name, str) and name:
        at = f"{at} ({one_line(name, 60)})"  # a name from a file: no escape sequence reaches the terminal

    def fail(message: str) -> NoReturn:
        raise CriteriaError(f"{at}: {message}")

    def text(key: str, required: bool = False) -> str | None:
        v = item.get(key)
        if (v is not None or required) and not (isinstance(v, str) and v):
            fail(f"{key}: expected a non-empty string, got {_kind(v)}")
        return v

    def number(key: str, v: object) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            fail(f"{key}: expected a number, got {_kind(v)}")
        try:
            x = float(v)
        except OverflowError:  # an integer beyond any float: 10**400
            fail(f"{key}: {shown(v)} is too large to be a physical value")
        if not math.isfinite(x):
            fail(f"{key}: must be finite, got {shown(v)}")
        return x

    def known_signal(key: str, v: object) -> str:
        if not isinstance(v, str):
            fail(f"{key}: expected a signal name, got {_kind(v)}")
        if v not in signals:
            fail(f"{'' if key == 'signal' else key + ': '}unknown signal {v!r} ({_known(v, signals, 'signals.csv')})")
        return v

    def keys(key: str, mapping: object, known: tuple[str, ...], required: tuple[str, ...], form: str) -> dict:
        if not isinstance(mapping, dict):
            fail(f"{key}expected {form}, got {_kind(mapping)}")
        for k in mapping:
            if k not in known:
                fail(f"{key}unknown key {k!r} (known: {', '.join(known)})")
        for k in required:
            if k not in mapping:
                fail(f"{key}missing key {k!r}")
        return mapping

    item: dict[str, Any] = keys("", raw, _KEYS, ("name",), "a mapping")
    text("name", required=True)
    description = text("description")
    summary = signal = minus = stat = None
    window: tuple[float, float] | None = None
    when: tuple[Condition, ...] = ()
    if ("summary" in item) == ("signal" in item):
        fail("needs exactly one subject: summary: KEY or signal: NAME")
    if "summary" in item:
        summary = text("summary")
        if summary not in summary_keys:
            fail(f"unknown summary key {summary!r} ({_known(summary, summary_keys, 'summary.json')})")
        for key in _SIGNAL_ONLY:
            if key in item:
                fail(f"{key}: applies to signal criteria only, not to summary: {summary}")
    else:
        signal = known_signal("signal", item["signal"])
        stat = item.get("stat")
        if stat not in STAT_NAMES:
            fail(f"stat: expected one of {', '.join(STAT_NAMES)}, got {_kind(stat) if 'stat' in item else 'nothing'}")
        if item.get("minus") is not None:
            minus = known_signal("minus", item["minus"])
            if unit_of(minus) != unit_of(signal):  # a difference of unlike quantities is a typo
                fail(f"minus: {minus} is not in the unit of {signal}")
            if stat in _CONDITION_STATS:
                fail(f"minus: has no effect with stat {stat}, which counts the `when` condition")
        if item.get("window_s") is not None:
            w = item["window_s"]
            if not isinstance(w, list) or len(w) != 2:
                fail(f"window_s: expected [t0, t1], got {_kind(w)}")
            window = (number("window_s[0]", w[0]), number("window_s[1]", w[1]))
            if window[0] > window[1]:
                fail(f"window_s: t0 {window[0]:g} is after t1 {window[1]:g}")
        if (window is not None or stat == "duration_s") and TIME not in signals:
            fail(f"needs the time signal {TIME!r}, which is not recorded")
        if "when" in item:
            conds = item["when"]
            if not isinstance(conds, list) or not conds:
                fail(f"when: expected a non-empty list of conditions, got {_kind(conds)}")
            parsed = []
            for j, cond in enumerate(conds):
                key = f"when[{j}]"
                keys(f"{key}: ", cond, ("signal", *RELATIONS), ("signal",), "{signal: NAME, gt|ge|lt|le: number}")
                found = [k for k in RELATIONS if k in cond]
                if len(found) != 1:
                    fail(f"{key}: needs exactly one of {', '.join(RELATIONS)}, got {', '.join(found) or 'none'}")
                rel = found[0]
                parsed.append(
                    Condition(known_signal(f"{key}.signal", cond["signal"]), rel, number(f"{key}.{rel}", cond[rel]))
                )
            when = tuple(parsed)
        elif stat in _CONDITION_STATS:
            fail(f"stat {stat} needs a `when` condition to count")
    lo = number("min", item["min"]) if "min" in item else None
    hi = number("max", item["max"]) if "max" in item else None
    compare = None
    if "compare" in item:
        if lo is not None or hi is not None:
            fail("compare and min/max are mutually exclusive")
        cmp = keys(
            "compare: ",
            item["compare"],
            ("run", "relation", "margin"),
            ("run", "relation"),
            "{run: NAME, relation: gt|ge|lt|le, margin: number}",
        )
        if not isinstance(cmp["run"], str) or not cmp["run"]:
            fail(f"compare.run: expected a run name, got {_kind(cmp['run'])}")
        if not isinstance(cmp["relation"], str) or cmp["relation"] not in RELATIONS:
            fail(f"compare.relation: expected one of {', '.join(RELATIONS)}, got {_kind(cmp['relation'])}")
        compare = Compare(cmp["run"], cmp["relation"], number("compare.margin", cmp.get("margin", 0.0)))
    elif lo is None and hi is None:
        fail("needs a bound: min, max or both, or compare")
    if lo is not None and hi is not None and lo > hi:
        fail(f"min {lo:g} is above max {hi:g}")
    c = Criterion(str(name), description, summary, signal, minus, stat, window, when, lo, hi, compare)
    why = cannot_hold(c, duration_s)
    if why is not None:
        fail(why)
    return c


# ------------------------------------------------------------------------------- physical ranges


def _span(lo: float, hi: float, unit: str) -> str:
    u = f" {unit}" if unit else ""
    if hi == INF:
        return f">= {lo:g}{u}" if lo > -INF else f"any value{u}"
    return f"{lo:g}..{hi:g}{u}"


def reachable(c: Criterion, duration_s: float | None = None) -> tuple[Range, str]:
    """The values c's measurement can take on any run of `duration_s` (None: not known) and what is
    measured: the subject's range through the stat, the difference and the window."""
    if c.summary is not None:
        r = RANGES.get(c.summary, _UNBOUNDED)
        if r.in_run and duration_s is not None:
            r = r._replace(hi=duration_s + RUN_END_SLACK_S, why=f"{r.why}: at most the scenario's {duration_s:g} s")
        return r, c.summary
    assert c.signal is not None and c.stat is not None  # a signal criterion has both (parse checks)
    if c.stat == "fraction":
        return Range(0, 1, "", "a share of the selected samples"), f"fraction of {c.signal}"
    if c.stat == "duration_s":
        if c.window_s is not None:
            span, why = c.window_s[1] - c.window_s[0], "at most the window's length"
        elif duration_s is not None:
            span, why = duration_s, "at most the scenario's duration"
        else:
            span, why = INF, "a time, never negative"
        return Range(0, span + RUN_END_SLACK_S, "s", why), f"duration_s of {c.signal}"
    r = RANGES.get(c.signal) or DERIVED_RANGES.get(c.signal, _UNBOUNDED)
    if r.in_run and duration_s is not None:
        r = r._replace(hi=duration_s + RUN_END_SLACK_S)
    lo, hi, why, what = r.lo, r.hi, f"{c.signal}: {r.why}", c.signal
    if c.minus is not None:
        m = RANGES.get(c.minus) or DERIVED_RANGES.get(c.minus, _UNBOUNDED)
        lo, hi, what = lo - m.hi, hi - m.lo, f"{c.signal} - {c.minus}"
        why = f"{c.signal} {_span(r.lo, r.hi, r.unit)} less {c.minus} {_span(m.lo, m.hi, m.unit)}"
    if c.stat in ("rms", "absmax"):  # of the magnitude
        lo, hi = (0.0 if lo < 0 < hi else min(abs(lo), abs(hi))), max(abs(lo), abs(hi))
    elif c.stat == "change":  # last minus first of one quantity
        lo, hi = lo - hi, hi - lo
    return Range(lo, hi, r.unit, why), f"{c.stat} {what}"


def cannot_hold(c: Criterion, duration_s: float | None = None) -> str | None:
    """Why c can never pass, naming the key to blame ('min: ...'), or None. duration_s: the run's, if known."""
    if c.window_s is not None:
        t0, t1 = c.window_s
        if t0 < 0:
            return f"window_s[0]: {t0:g} s is before the run's start (t = 0 s)"
        if duration_s is not None:
            end = f"after the run's end ({duration_s:g} s)"
            if t0 > duration_s + RUN_END_SLACK_S:
                return f"window_s[0]: {t0:g} s is {end}"
            if t1 > duration_s + RUN_END_SLACK_S:
                return f"window_s[1]: {t1:g} s is {end}"
    if c.min is None and c.max is None:
        return None  # a compare: ordered against another run, not against a range
    r, what = reachable(c, duration_s)
    u = f" {r.unit}" if r.unit else ""
    can_be = f"{what} is {_span(r.lo, r.hi, r.unit)} ({r.why})"
    if c.min is not None and c.min > r.hi:
        return f"min: {c.min:g}{u} can never be reached: {can_be}"
    if c.max is not None and c.max < r.lo:
        return f"max: {c.max:g}{u} can never be met: {can_be}"
    if r.integer and c.min is not None and c.max is not None and math.ceil(c.min) > math.floor(c.max):
        return f"min: {c.min:g} and max {c.max:g} have no whole number between them, and {what} is {r.why}"
    return None


def check_criteria(criteria: Collection[Criterion], where: str, duration_s: float | None) -> None:
    """A run's criteria against its duration (where the scenario file did not give it, e.g. the whole
    schedule's): raises CriteriaError naming `where`, the index, the name and the key."""
    for i, c in enumerate(criteria):
        why = cannot_hold(c, duration_s)
        if why is not None:
            raise CriteriaError(f"{where}: criteria[{i}] ({c.name}): {why}")


# ---------------------------------------------------------------------------------------- evaluation


def _measure(c: Criterion, signals: Mapping[str, Any], summary: Mapping[str, Any]) -> tuple[float | None, str]:
    """The criterion's value on one run, or None and why not (a run's record is never an exception)."""
    if c.summary is not None:
        v = summary.get(c.summary)
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            return None, f"summary has no number for {c.summary} (got {v!r})"
        return (float(v), "") if math.isfinite(float(v)) else (None, f"{c.summary} is not finite")
    names = {n for n in (c.signal, c.minus, *(w.signal for w in c.when)) if n is not None}
    if c.window_s is not None or c.stat == "duration_s":
        names.add(TIME)
    derived = {n for n in names if n in DERIVED and n not in signals}
    needed = names - derived | {m for d in derived for m in DERIVED[d][0]}
    for n in sorted(needed):
        if n not in signals:
            return None, f"signal {n} not recorded"
    cols = {n: np.asarray(signals[n], dtype=float) for n in names - derived}
    for n in derived:
        needs, f = DERIVED[n]
        cols[n] = f(*(np.asarray(signals[m], dtype=float) for m in needs))
    if len({a.shape for a in cols.values()}) != 1 or next(iter(cols.values())).ndim != 1:
        return None, f"signals {', '.join(sorted(cols))} are not columns of equal length"
    x = cols[c.signal] - cols[c.minus] if c.minus else cols[c.signal]  # type: ignore[index]
    base = np.ones(x.shape, dtype=bool)
    if c.window_s is not None:
        base &= (cols[TIME] >= c.window_s[0]) & (cols[TIME] <= c.window_s[1])
    cond = np.ones(x.shape, dtype=bool)
    for w in c.when:
        cond &= RELATIONS[w.relation][0](cols[w.signal], w.threshold)
    for n in derived:  # a derived signal's undefined samples (the jerk's first two) are not selected
        cond &= np.isfinite(cols[n])
    if c.stat in _CONDITION_STATS:  # the window is the whole; `when` is what is counted in it
        if not base.any():
            return None, "no samples selected"
        k = int(np.count_nonzero(base & cond))
        if c.stat == "fraction":
            return k / int(np.count_nonzero(base)), ""
        if x.size < 2:
            return None, f"duration_s needs at least two samples of {TIME}"
        v = k * float(np.median(np.diff(cols[TIME])))
    else:
        sel = x[base & cond]
        if sel.size == 0:
            return None, "no samples selected"
        v = STATS[c.stat](sel)  # type: ignore[index]
    return (v, "") if math.isfinite(v) else (None, "the selected samples are not finite")


def _fmt(x: float) -> str:
    return f"{x:.0f}" if abs(x) >= 1e4 else f"{x:.4g}"


def evaluate(
    criteria: Collection[Criterion],
    signals: Mapping[str, Any],
    summary: Mapping[str, Any],
    others: Mapping[str, RunData] | None = None,
) -> tuple[Result, ...]:
    """Each criterion's value and verdict on this run; compares read the other runs in `others`."""
    results = []
    for c in criteria:
        unit = f" {c.unit}" if c.unit else ""
        value, why = _measure(c, signals, summary)
        passed: bool | None
        if c.compare is None:
            bound = (
                f"in [{c.min:g}, {c.max:g}]"
                if c.min is not None and c.max is not None
                else f">= {c.min:g}"
                if c.min is not None
                else f"<= {c.max:g}"
            )
            passed = value is not None and (c.min is None or value >= c.min) and (c.max is None or value <= c.max)
        else:
            op, sym = RELATIONS[c.compare.relation]
            run, m = c.compare.run, c.compare.margin
            margin = f" + {m:g}" if m > 0 else f" - {-m:g}" if m < 0 else ""
            other = (others or {}).get(run)
            other_value, other_why = (
                _measure(c, other.signals, other.summary)
                if other is not None
                else (None, f"not evaluated, needs run {run}")
            )
            bound = f"{sym} {run}'s {'value' if other_value is None else _fmt(other_value)}{margin}"
            if other is None and value is not None:  # a measurement that failed here fails, other run or not
                passed, why = None, other_why
            elif value is None or other_value is None:
                passed, why = False, why or f"{run}: {other_why}"
            else:
                passed = bool(op(value, other_value + m))
        measured = f"{c.subject} = {_fmt(value)}{unit}" if value is not None else c.subject
        if passed is None:
            message = f"{c.name}: {measured}, bound {bound}{unit}: {why}"
        else:
            detail = f": {why}" if why else ""
            message = f"{c.name}: {measured}{detail}, bound {bound}{unit}: {'passed' if passed else 'FAILED'}"
        results.append(Result(c.name, passed, value, bound, message, c.unit, c.description))
    return tuple(results)


def verdict(results: Collection[Result]) -> str:
    """'fail' if any criterion failed; not-evaluated ones (passed None) do not fail the run."""
    return "fail" if any(r.passed is False for r in results) else "pass"


def report(results: Collection[Result]) -> dict[str, Any]:
    """The summary.json part: the verdict, every result, and the names that were not evaluated."""
    return {
        "criteria_verdict": verdict(results),
        "criteria": [r.as_dict() for r in results],
        "criteria_not_evaluated": [r.name for r in results if r.passed is None],
    }
