"""Captures, as ASAM XIL's Capture: chosen variables sampled every CAN cycle into a ring while armed, a
trigger condition, and the pre- and post-trigger time kept around it. Plain state, stepped by the loop's
side (hil/control/live.py); the API thread writes the finished capture into the record."""

from __future__ import annotations

import math
import operator
import re
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from hil.control.variables import BadRequest, readable

MAX_PRE_S = 60.0
MAX_POST_S = 300.0
MAX_TIMEOUT_S = 24 * 3600.0
DEFAULT_TIMEOUT_S = 600.0  # a trigger that has not fired by then ends the capture (state "timeout")
MAX_ACTIVE = 8

OPERATORS: dict[str, Callable[[float, float], bool]] = {
    ">=": operator.ge,
    "<=": operator.le,
    ">": operator.gt,
    "<": operator.lt,
}
_TRIGGER = re.compile(r"^\s*(?P<name>[A-Za-z_]\w*)\s*(?P<op>>=|<=|>|<)\s*(?P<value>[-+0-9.eE]+)\s*$")


@dataclass(frozen=True)
class Trigger:
    """`variable op threshold`: fires at the first CAN cycle it holds, once armed."""

    variable: str
    op: str
    threshold: float
    index: int  # the variable's cell in a snapshot row

    def holds(self, row: Sequence[float]) -> bool:
        x = row[self.index]
        return not math.isnan(x) and OPERATORS[self.op](x, self.threshold)

    def __str__(self) -> str:
        return f"{self.variable} {self.op} {self.threshold:g}"


def parse_trigger(text: object) -> Trigger | None:
    """'front_bar > 5' (>, <, >=, <=); None or '' for none (the capture starts at once)."""
    if text is None or text == "":
        return None
    if not isinstance(text, str):
        raise BadRequest(400, f"trigger: expected a condition such as 'front_bar > 5', got {text!r}")
    m = _TRIGGER.match(text)
    if m is None:
        raise BadRequest(
            400, f"trigger: {text[:80]!r}: expected VARIABLE OP VALUE with OP one of > < >= <=, e.g. 'front_bar > 5'"
        )
    try:
        value = float(m["value"])
    except ValueError:
        raise BadRequest(400, f"trigger: {m['value']!r} is not a number") from None
    if not math.isfinite(value):
        raise BadRequest(400, f"trigger: the threshold must be finite, got {m['value']!r}")
    return Trigger(m["name"], m["op"], value, readable(m["name"]))


def _seconds(key: str, value: object, hi: float, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise BadRequest(400, f"capture: {key}: expected seconds, got {value!r}")
    x = float(value)
    if x < 0.0 or x > hi or (positive and x == 0.0):
        raise BadRequest(400, f"capture: {key}: must be within {'(0' if positive else '[0'}, {hi:g}] s, got {x:g}")
    return x


@dataclass(frozen=True)
class CaptureSpec:
    variables: tuple[str, ...]
    indices: tuple[int, ...]
    trigger: Trigger | None
    pre_s: float
    post_s: float
    timeout_s: float

    def describe(self) -> dict[str, object]:
        return {
            "variables": list(self.variables),
            "trigger": None if self.trigger is None else str(self.trigger),
            "pre_s": self.pre_s,
            "post_s": self.post_s,
            "timeout_s": self.timeout_s,
        }


KEYS = ("variables", "trigger", "pre_s", "post_s", "timeout_s")


def parse(data: dict[str, object]) -> CaptureSpec:
    for key in data:
        if key not in KEYS:
            raise BadRequest(400, f"capture: {key}: unknown key (known: {', '.join(KEYS)})")
    names = data.get("variables")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise BadRequest(400, "capture: variables: expected a list of variable names, e.g. ['speed_kmh', 'front_bar']")
    if "t_s" in names:
        names = [n for n in names if n != "t_s"]  # always the first column
    indices = tuple(readable(n) for n in names)
    if len(set(names)) != len(names):
        raise BadRequest(400, "capture: variables: a name is given twice")
    return CaptureSpec(
        tuple(str(n) for n in names),
        indices,
        parse_trigger(data.get("trigger")),
        _seconds("pre_s", data.get("pre_s", 0.0), MAX_PRE_S),
        _seconds("post_s", data.get("post_s", 1.0), MAX_POST_S, positive=True),
        _seconds("timeout_s", data.get("timeout_s", DEFAULT_TIMEOUT_S), MAX_TIMEOUT_S, positive=True),
    )


@dataclass
class Capture:
    """A capture being taken (the loop's side): rows are whole snapshot rows (shared, not copied)."""

    id: int
    spec: CaptureSpec
    period_s: float
    armed_s: float
    state: str = "armed"  # armed, triggered; then done, timeout or aborted (in its Result)
    trigger_s: float | None = None
    ring: deque[tuple[float, ...]] = field(default_factory=deque)
    post: list[tuple[float, ...]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.ring = deque(maxlen=int(math.ceil(self.spec.pre_s / self.period_s - 1e-9)))

    def sample(self, t: float, row: tuple[float, ...]) -> Result | None:
        """One CAN cycle's row (t its time); the Result when the capture has ended."""
        spec = self.spec
        if self.state == "armed":
            if spec.trigger is None or spec.trigger.holds(row):
                self.state, self.trigger_s = "triggered", t
                self.post.append(row)
            else:
                self.ring.append(row)
                if t - self.armed_s >= spec.timeout_s:
                    return self.result("timeout")
            return None
        self.post.append(row)
        assert self.trigger_s is not None
        if t - self.trigger_s >= spec.post_s - 1e-9:
            return self.result("done")
        return None

    def result(self, state: str) -> Result:
        rows = tuple(self.ring) + tuple(self.post) if self.trigger_s is not None else ()
        return Result(self.id, self.spec, state, self.armed_s, self.trigger_s, rows)


@dataclass(frozen=True)
class Result:
    id: int
    spec: CaptureSpec
    state: str  # done, timeout, aborted (the run ended first: what was taken)
    armed_s: float
    trigger_s: float | None
    rows: tuple[tuple[float, ...], ...]

    def columns(self) -> dict[str, list[float]]:
        out = {"t_s": [row[0] for row in self.rows]}
        for name, i in zip(self.spec.variables, self.spec.indices):
            out[name] = [row[i] for row in self.rows]
        return out
