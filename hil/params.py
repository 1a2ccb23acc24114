"""Typed, bounded parameter records built from plain mappings (the parsed YAML), with errors that name the key."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, TypeVar

from hil.errors import ConfigError, shown

__all__ = [
    "ConfigError",
    "ParamError",
    "ParamInfo",
    "check_fields",
    "describe",
    "fmt",
    "from_mapping",
    "in_domain",
    "param",
    "require",
    "require_table",
]

T = TypeVar("T")


class ParamError(ValueError):
    """Raised by a record's own cross-field check; `key` is the field it blames."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(message)
        self.key = key


_NO_DEFAULT: Any = dataclasses.MISSING


def param(
    doc: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    within: tuple[float, float] | None = None,
    unit: str = "",
    why: str = "",
    default: Any = _NO_DEFAULT,
    optional: bool = False,
) -> Any:
    """A dataclass field with its meaning and bounds (applied element-wise to tables).

    gt/ge/lt/le are the domain the model's equations need (a mass > 0, an efficiency <= 1); `within` is the
    closed physical range lo..hi of a road vehicle or a brake rig, inside that domain, in `unit` ("" for a
    dimensionless number), and `why` says where its two ends come from. A value outside either is refused.
    Records loaded from files have no defaults (every value is in the file); a default is for records
    built in code, which check_fields() then holds to the same bounds. optional=True: a file may leave
    the key out and get the default (for features a file opts into, like a scenario's pedal trace)."""
    if optional and default is _NO_DEFAULT:
        raise TypeError("an optional parameter needs a default")
    if within is not None:
        _check_within(doc, within, why, {"gt": gt, "ge": ge, "lt": lt, "le": le})
    return dataclasses.field(
        default=default,
        metadata={
            "doc": doc,
            "gt": gt,
            "ge": ge,
            "lt": lt,
            "le": le,
            "within": within,
            "unit": unit,
            "why": why,
            "optional": optional,
        },
    )


def _check_within(doc: str, within: tuple[float, float], why: str, domain: dict[str, float | None]) -> None:
    """A declaration's range: finite, lo < hi, with a reason, and inside the domain (a programming error)."""
    lo, hi = within
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi and why):
        raise TypeError(f"{doc}: a range needs finite lo < hi and a why, got {within!r} {why!r}")
    if not (in_domain(lo, domain) and in_domain(hi, domain)):
        raise TypeError(f"{doc}: range {within!r} reaches outside the domain {domain!r}")


def in_domain(x: float, domain: typing.Mapping[str, float | None]) -> bool:
    """x satisfies the gt/ge/lt/le bounds given (None: no bound)."""
    gt, ge, lt, le = (domain.get(b) for b in ("gt", "ge", "lt", "le"))
    return (gt is None or x > gt) and (ge is None or x >= ge) and (lt is None or x < lt) and (le is None or x <= le)


def fmt(x: float) -> str:
    """A bound or value in a message: whole numbers in full (a seed of 4294967295, 100000 kg), else %g
    with a short exponent."""
    if float(x).is_integer() and abs(x) < 1e12:
        return str(int(x))
    mantissa, e, exponent = f"{x:g}".partition("e")
    return f"{mantissa}e{int(exponent):+d}" if e else mantissa  # 1e-05 -> 1e-5, 1e+30 stays


def check_fields(record: object) -> None:
    """Type and bound checks of from_mapping for a record built in code (call from __post_init__);
    raises ParamError naming the field."""
    hints = typing.get_type_hints(type(record))
    for f in dataclasses.fields(record):  # type: ignore[arg-type]
        if f.init and not dataclasses.is_dataclass(hints[f.name]):
            try:
                _convert(getattr(record, f.name), hints[f.name], f.name, f.metadata, type(record).__name__)
            except ParamError as e:
                raise ParamError(e.key, f"{type(record).__name__}.{e.key}: {e}") from None


def _type_name(value: object) -> str:
    return "a list" if isinstance(value, list) else type(value).__name__


def _number(value: object, key: str, meta: typing.Mapping[str, Any]) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamError(key, f"expected a number, got {_type_name(value)} {shown(value)}")
    try:
        x = float(value)
    except OverflowError:
        raise ParamError(key, f"is too large to be a physical value: {value!r}") from None
    if not math.isfinite(x):
        raise ParamError(key, f"must be finite, got {shown(value)}")
    for bound, fails, word in (
        ("gt", lambda b: x <= b, ">"),
        ("ge", lambda b: x < b, ">="),
        ("lt", lambda b: x >= b, "<"),
        ("le", lambda b: x > b, "<="),
    ):
        b = meta.get(bound)
        if b is not None and fails(b):
            raise ParamError(key, f"must be {word} {b:g} ({meta.get('doc', '')}), got {x:g}")
    within = meta.get("within")
    if within is not None and not within[0] <= x <= within[1]:
        u = f" {meta['unit']}" if meta.get("unit") else ""
        raise ParamError(key, f"{fmt(x)}{u} is outside {fmt(within[0])}..{fmt(within[1])}{u} ({meta['why']})")
    return x


def _convert(value: object, hint: Any, key: str, meta: typing.Mapping[str, Any], where: str) -> Any:
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return from_mapping(hint, value, where, key)
    origin = typing.get_origin(hint)
    if origin is tuple:  # tables: tuple[float, ...]
        if not isinstance(value, list) or not value:
            raise ParamError(key, f"expected a non-empty list of numbers, got {_type_name(value)}")
        return tuple(_number(v, f"{key}[{n}]", meta) for n, v in enumerate(value))
    if origin is dict:  # free-form options handed to a library (e.g. python-can interface options)
        if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
            raise ParamError(key, f"expected a mapping with string keys, got {_type_name(value)}")
        for k, v in value.items():
            if not isinstance(v, (str, int, float, bool)):
                raise ParamError(f"{key}.{k}", f"expected a number, string or boolean, got {_type_name(v)}")
        return dict(value)
    if hint is float:
        return _number(value, key, meta)
    if hint is bool:
        if not isinstance(value, bool):
            raise ParamError(key, f"expected true or false, got {_type_name(value)} {shown(value)}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParamError(key, f"expected an integer, got {_type_name(value)} {shown(value)}")
        return int(_number(value, key, meta))
    if hint is str:
        if not isinstance(value, str):
            raise ParamError(key, f"expected a string, got {_type_name(value)} {shown(value)}")
        return value
    if origin in (typing.Union, types.UnionType) and type(None) in typing.get_args(hint):
        if value is None:
            return None
        (inner,) = [a for a in typing.get_args(hint) if a is not type(None)]
        return _convert(value, inner, key, meta, where)
    raise TypeError(f"unsupported parameter type {hint!r} for {key}")


def from_mapping(cls: type[T], data: object, where: str, prefix: str = "") -> T:
    """Build the frozen dataclass `cls` from `data`, checking keys, types, bounds and cross-field rules.

    Raises ConfigError("<where>: <dotted.key>: <what is wrong>") on the first problem found.
    """

    def fail(key: str, message: str) -> typing.NoReturn:
        raise ConfigError(f"{where}: {key or '(top level)'}: {message}")

    def dotted(name: str) -> str:
        return f"{prefix}.{name}" if prefix else name

    if not isinstance(data, dict):
        fail(prefix, f"expected a mapping of keys, got {_type_name(data)}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    for key in data:
        if key not in fields:
            fail(dotted(str(key)), f"unknown key (known here: {', '.join(fields)})")
    hints = typing.get_type_hints(cls)
    values = {}
    for name, f in fields.items():
        if name not in data:
            if f.metadata.get("optional"):
                continue
            fail(dotted(name), f"missing key ({f.metadata.get('doc', 'required')})")
        try:
            values[name] = _convert(data[name], hints[name], dotted(name), f.metadata, where)
        except ParamError as e:
            fail(e.key, str(e))
    try:
        return cls(**values)
    except ParamError as e:
        fail(dotted(e.key), str(e))


def require(ok: bool, key: str, message: str) -> None:
    """Cross-field check for use in a record's __post_init__."""
    if not ok:
        raise ParamError(key, message)


def require_table(xs: tuple[float, ...], ys: tuple[float, ...], x_key: str, y_key: str) -> None:
    """A lookup table: same length, at least two points, x strictly increasing."""
    require(len(xs) == len(ys), y_key, f"has {len(ys)} values but {x_key} has {len(xs)}")
    require(len(xs) >= 2, x_key, "a table needs at least two points")
    for n in range(1, len(xs)):
        require(xs[n] > xs[n - 1], x_key, f"must increase strictly, but [{n}] = {xs[n]:g} follows {xs[n - 1]:g}")


@dataclasses.dataclass(frozen=True)
class ParamInfo:
    """One numeric parameter of a record, for documentation and tests (describe())."""

    key: str  # dotted, as in the file: plant.vehicle.mass_kg
    owner: type  # the record that declares it
    doc: str
    unit: str
    within: tuple[float, float] | None
    why: str
    domain: dict[str, float | None]  # gt, ge, lt, le
    integer: bool
    table: bool  # a tuple of numbers, the range applies to each


def _numeric(hint: Any) -> tuple[bool, bool] | None:
    """(integer, table) for a number, a table of numbers or an optional number; None for anything else."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        inner = [a for a in typing.get_args(hint) if a is not type(None)]
        return _numeric(inner[0]) if len(inner) == 1 else None
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        return (False, True) if args and args[0] in (float, int) else None
    if hint in (float, int):
        return hint is int, False
    return None


def describe(cls: type, prefix: str = "") -> list[ParamInfo]:
    """Every numeric parameter of the record `cls` and of the records nested in it, in declaration order,
    keyed as a file names them."""
    out: list[ParamInfo] = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        key = f"{prefix}.{f.name}" if prefix else f.name
        hint = hints[f.name]
        inner = [a for a in typing.get_args(hint) if a is not type(None)] or [hint]
        if dataclasses.is_dataclass(inner[0]) and isinstance(inner[0], type):
            out += describe(inner[0], key)
            continue
        kind = _numeric(hint)
        if kind is None:
            continue
        m = f.metadata
        out.append(
            ParamInfo(
                key,
                cls,
                m.get("doc", ""),
                m.get("unit", ""),
                m.get("within"),
                m.get("why", ""),
                {b: m.get(b) for b in ("gt", "ge", "lt", "le")},
                kind[0],
                kind[1],
            )
        )
    return out
