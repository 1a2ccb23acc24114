"""Stimuli onto a writable variable, as ASAM XIL's SignalGenerator: step, ramp, sine and table, each a pure
function of the time since it started; parsed and checked against the variable's range before it runs."""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from hil.control.variables import BadRequest, Writable, number

MAX_TIME_S = 1e7  # as a fault's times (hil.faults)
MAX_POINTS = 10_000
MAX_FREQUENCY_HZ = 50.0  # a stimulus is applied once per 10 ms CAN cycle: 50 Hz is its Nyquist frequency
THEN = ("hold", "release")

# kind: (required, optional with defaults)
SHAPES: dict[str, tuple[tuple[str, ...], dict[str, object]]] = {
    "step": (("value",), {"at_s": 0.0, "before": None}),
    "ramp": (("from", "to", "ramp_s"), {"at_s": 0.0}),
    "sine": (("offset", "amplitude", "frequency_hz"), {"phase_deg": 0.0}),
    "table": (("points",), {"interpolation": "linear"}),
}
COMMON = ("variable", "kind", "duration_s", "then")


@dataclass(frozen=True)
class Stimulus:
    """One stimulus: value(t) for t >= 0 seconds since its start, None where it leaves the variable alone
    (a step's time before `at_s` without `before`). It ends after duration_s, or with its shape (a step at
    at_s, a ramp at its top, a table at its last point; a sine never): then its last value is held, or
    the variable released (`then`)."""

    variable: str
    kind: str
    params: Mapping[str, object]
    duration_s: float | None
    then: str
    _times: tuple[float, ...] = field(default=(), repr=False, compare=False)
    _values: tuple[float, ...] = field(default=(), repr=False, compare=False)

    @property
    def end_s(self) -> float | None:
        if self.duration_s is not None:
            return self.duration_s
        p = self.params
        if self.kind == "step":
            return _f(p["at_s"])
        if self.kind == "ramp":
            return _f(p["at_s"]) + _f(p["ramp_s"])
        if self.kind == "table":
            return self._times[-1]
        return None

    def value(self, t: float) -> float | None:
        p = self.params
        if self.kind == "step":
            if t >= _f(p["at_s"]):
                return _f(p["value"])
            return None if p["before"] is None else _f(p["before"])
        if self.kind == "ramp":
            a, b, t0, span = _f(p["from"]), _f(p["to"]), _f(p["at_s"]), _f(p["ramp_s"])
            u = min(max((t - t0) / span, 0.0), 1.0)
            return a + (b - a) * u
        if self.kind == "sine":
            phase = math.radians(_f(p["phase_deg"]))
            return _f(p["offset"]) + _f(p["amplitude"]) * math.sin(2.0 * math.pi * _f(p["frequency_hz"]) * t + phase)
        ts, vs = self._times, self._values
        i = bisect.bisect_right(ts, t) - 1
        if i < 0:
            return vs[0]
        if i >= len(ts) - 1 or p["interpolation"] == "hold":
            return vs[i]
        return vs[i] + (vs[i + 1] - vs[i]) * (t - ts[i]) / (ts[i + 1] - ts[i])

    def describe(self) -> dict[str, object]:
        return {
            "variable": self.variable,
            "kind": self.kind,
            **self.params,
            "duration_s": self.duration_s,
            "then": self.then,
        }


def _f(x: object) -> float:
    assert isinstance(x, (int, float))
    return float(x)


def _time(key: str, value: object, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise BadRequest(400, f"stimulus: {key}: expected a time in s, got {value!r}")
    x = float(value)
    if x < 0.0 or x > MAX_TIME_S or (positive and x == 0.0):
        raise BadRequest(
            400, f"stimulus: {key}: must be {'>' if positive else '>='} 0 and at most {MAX_TIME_S:g} s, got {x:g}"
        )
    return x


def parse(data: Mapping[str, object], w: Writable) -> Stimulus:
    """A stimulus from a request (the variable already resolved to `w`); BadRequest naming the key."""
    kind = data.get("kind")
    if kind not in SHAPES:
        raise BadRequest(400, f"stimulus: kind: expected one of {', '.join(SHAPES)}, got {kind!r}")
    assert isinstance(kind, str)
    required, optional = SHAPES[kind]
    for key in data:
        if key not in (*COMMON, *required, *optional):
            raise BadRequest(
                400, f"stimulus ({kind}): {key}: unknown key (known: {', '.join((*COMMON, *required, *optional))})"
            )
    for key in required:
        if key not in data:
            raise BadRequest(400, f"stimulus ({kind}): {key}: missing")
    params: dict[str, object] = {**optional, **{k: data[k] for k in (*required, *optional) if k in data}}
    times: tuple[float, ...] = ()
    values: tuple[float, ...] = ()
    if kind == "step":
        params["at_s"] = _time("at_s", params["at_s"])
        params["value"] = number(w, params["value"], "value")
        if params["before"] is not None:
            params["before"] = number(w, params["before"], "before")
    elif kind == "ramp":
        params["at_s"] = _time("at_s", params["at_s"])
        params["ramp_s"] = _time("ramp_s", params["ramp_s"], positive=True)
        params["from"] = number(w, params["from"], "from")
        params["to"] = number(w, params["to"], "to")
    elif kind == "sine":
        for key in ("offset", "amplitude", "frequency_hz", "phase_deg"):
            x = params[key]
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(float(x)):
                raise BadRequest(400, f"stimulus (sine): {key}: expected a number, got {x!r}")
            params[key] = float(x)
        f = _f(params["frequency_hz"])
        if not 0.0 < f <= MAX_FREQUENCY_HZ:
            raise BadRequest(
                400,
                f"stimulus (sine): frequency_hz: must be within 0..{MAX_FREQUENCY_HZ:g} Hz "
                f"(applied every 10 ms), got {f:g}",
            )
        offset, amplitude = _f(params["offset"]), abs(_f(params["amplitude"]))
        number(w, offset - amplitude, "offset - amplitude")
        number(w, offset + amplitude, "offset + amplitude")
    else:
        points = params["points"]
        if not isinstance(points, list) or not 1 <= len(points) <= MAX_POINTS:
            raise BadRequest(400, f"stimulus (table): points: expected a list of 1 to {MAX_POINTS} [t_s, value] pairs")
        ts: list[float] = []
        vs: list[float] = []
        for i, pt in enumerate(points):
            if not isinstance(pt, (list, tuple)) or len(pt) != 2:
                raise BadRequest(400, f"stimulus (table): points[{i}]: expected [t_s, value], got {pt!r}")
            t = _time(f"points[{i}] time", pt[0])
            if ts and t <= ts[-1]:
                raise BadRequest(400, f"stimulus (table): points[{i}]: time {t:g} s is not after {ts[-1]:g} s")
            ts.append(t)
            vs.append(number(w, pt[1], f"points[{i}] value"))
        if params["interpolation"] not in ("linear", "hold"):
            raise BadRequest(
                400, f"stimulus (table): interpolation: expected linear or hold, got {params['interpolation']!r}"
            )
        times, values = tuple(ts), tuple(vs)
        params["points"] = [list(p) for p in zip(ts, vs)]
    duration = data.get("duration_s")
    duration_s = None if duration is None else _time("duration_s", duration, positive=True)
    then = data.get("then", "hold")
    if then not in THEN:
        raise BadRequest(400, f"stimulus: then: expected hold or release, got {then!r}")
    if not w.held and then == "release":
        raise BadRequest(400, f"stimulus: then: {w.name} is set, not held: there is nothing to release")
    assert isinstance(then, str)
    return Stimulus(w.name, kind, params, duration_s, then, times, values)
