"""A campaign file (docs/campaigns.md): a matrix of runs, read, expanded and checked before any run starts.

The matrix is the cross product of its axes: scenarios x vehicles x algorithms x each parameter override.
An override names a vehicle parameter as its file does (`plant.motor.max_torque_nm`, `regen.v1_kmh`), a
bench parameter under `bench.` (`bench.rig.sensor_noise_bar`), a scenario setting under `scenario.`
(`scenario.blending`) or a list of faults (`faults`); every point of the matrix is built into the records
the run will use (from_mapping: types, ranges, cross-field rules), so a typo or a value out of range is a
ConfigError naming the file and the key before anything runs. Expanding is pure; the files read are the
campaign's, its scenarios', vehicles' and bench's.
"""

from __future__ import annotations

import copy
import dataclasses
import glob
import hashlib
import itertools
import json
import math
import os
import re
import typing
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from hil.config import (
    BenchConfig,
    ScenarioConfig,
    VehicleConfig,
    bench_from_mapping,
    scenario_from_mapping,
    vehicle_from_mapping,
)
from hil.errors import ConfigError, HilError, excerpt, is_file, one_line, shown
from hil.faults import check_faults, fault_from_spec, parse_faults
from hil.io.files.config import (
    CONFIG_DIR,
    bus_info,
    load_bench,
    load_scenario,
    load_vehicle,
    read_yaml,
    resolve_vehicle,
)
from hil.params import fmt

SCENARIO_DIR = CONFIG_DIR / "scenarios"
BENCH_DIR = CONFIG_DIR / "bench"
DEFAULT_BENCH = "embedded"
TOP_KEYS = ("name", "description", "bench", "scenarios", "vehicles", "algorithms", "overrides")
ALGORITHMS = ("I", "II")
FAULTS_AXIS = "faults"
# scenario settings an override may change: the rest are the scenario's identity (name, criteria, faults,
# trace) or have an axis of their own (vehicles:, algorithms:)
SCENARIO_KEYS = ("schedule", "blending", "soc_initial_pct", "duration_s", "grade_pct", "max_speed_error_kmh")
# bench settings a campaign decides itself: its runs go side by side, each on an in-process bus of its own
# (a shared bus would carry one run's frames to another's BCU), in lockstep (a run equals itself anywhere)
FIXED_BENCH_KEYS = {
    "clock": "a campaign runs in lockstep",
    "bus": "a campaign's runs each have an in-process bus of their own",
    "bcu.mode": "a campaign's runs each embed their BCU",
    "vehicle": "the vehicles: axis chooses the vehicle",
}
FIXED_VEHICLE_KEYS = ("name", "source")  # a derived parameter set is named by the campaign (write_vehicle)
NAME_CHARS = re.compile(r"[^A-Za-z0-9._-]")
NAME_MAX = 200  # a run directory's name; with .partial and -abandoned-N well within NAME_MAX (255 bytes)

Setting = tuple[str, Any]  # (dotted key, value)


@dataclass(frozen=True)
class AxisValue:
    """One value of an axis: its label (in the run's name), what the results table shows, what it sets."""

    label: str
    shown: Any
    settings: tuple[Setting, ...]


@dataclass(frozen=True)
class Axis:
    name: str  # the results table's column: scenario, vehicle, algorithm, or the override's key or name
    values: tuple[AxisValue, ...]
    group: bool = False  # several keys a value: the table has a column for each too


@dataclass(frozen=True)
class RunPoint:
    """One run of the matrix, everything resolved: the records the session will run it with, save the
    vehicle, which write_vehicle() makes a file of when the campaign overrides its parameters."""

    name: str  # the run directory's name, from the point's labels (deterministic, sanitized)
    columns: tuple[Setting, ...]  # the axes' values, for the results table
    bench: BenchConfig
    scenario: ScenarioConfig  # with the point's algorithm, scenario settings and faults
    scenario_dir: Path  # what the scenario's relative paths are relative to
    vehicle_path: Path  # the base parameter set, absolute
    vehicle_overrides: tuple[Setting, ...]


@dataclass(frozen=True)
class Campaign:
    path: Path
    name: str
    description: str
    bench_path: Path
    axes: tuple[Axis, ...]
    points: tuple[RunPoint, ...]


def _fail(path: Path, key: str, message: str) -> typing.NoReturn:
    raise ConfigError(f"{path}: {key}: {message}")


def load_campaign(path: str | os.PathLike[str]) -> Campaign:
    """Read, expand and check a campaign file; ConfigError naming the file and the key on the first problem."""
    path = Path(path)
    data = read_yaml(path)
    if not isinstance(data, dict):
        _fail(path, "(top level)", f"expected a mapping of keys ({', '.join(TOP_KEYS)}), got {_type(data)}")
    for key in data:
        if key not in TOP_KEYS:
            _fail(path, one_line(str(key), 60), f"unknown key (known here: {', '.join(TOP_KEYS)})")
    base = path.resolve().parent
    name = _text(path, data, "name", path.stem)
    description = _text(path, data, "description", "")
    bench_path = _bench_path(path, base, _text(path, data, "bench", DEFAULT_BENCH))
    try:
        bench = load_bench(bench_path)
    except HilError as e:
        raise ConfigError(f"{path}: bench: {e}") from None
    if bench.bcu.mode != "embedded" or bench.clock != "lockstep":
        _fail(
            path,
            "bench",
            f"{bench_path} runs a {bench.bcu.mode} BCU in {bench.clock}: a campaign's runs go side by side, each "
            "with its BCU embedded on an in-process bus of its own, in lockstep (so that a run on a cluster equals "
            "the same run alone): use an embedded lockstep bench such as configs/bench/embedded.yaml",
        )
    scenarios = _scenarios(path, base, data.get("scenarios"))
    axes = [
        Axis("scenario", tuple(AxisValue(s.name, s.name, (("@scenario", i),)) for i, (s, _) in enumerate(scenarios)))
    ]
    if "vehicles" in data:
        axes.append(_vehicles(path, base, data["vehicles"]))
    if "algorithms" in data:
        axes.append(_algorithms(path, data["algorithms"]))
    overrides = data.get("overrides", {})
    if overrides is None:
        overrides = {}
    if not isinstance(overrides, dict):
        _fail(path, "overrides", f"expected a mapping of axes (KEY: [VALUE, ...]), got {_type(overrides)}")
    axes += [_override_axis(path, str(key), values) for key, values in overrides.items()]
    bench_base = read_yaml(bench_path)
    points = expand(path, axes, scenarios, bench, bench_base)
    return Campaign(path, name, description, bench_path, tuple(axes), points)


def _type(value: object) -> str:
    return "a list" if isinstance(value, list) else "a mapping" if isinstance(value, dict) else type(value).__name__


def _text(path: Path, data: dict, key: str, default: str) -> str:
    if data.get(key) is None:
        return default
    value = data[key]
    if not isinstance(value, str) or not value.strip():
        _fail(path, key, f"expected a non-empty string, got {_type(value)} {shown(value)}")
    return value


def _list(path: Path, key: str, value: object, what: str) -> list:
    if not isinstance(value, list) or not value:
        _fail(path, key, f"expected a non-empty list of {what}, got {_type(value)} {shown(value)}")
    return value


def _bench_path(path: Path, base: Path, ref: str) -> Path:
    """A path relative to the campaign file, or a name under configs/bench/ (embedded, vcan0, ...)."""
    for candidate in (base / ref, BENCH_DIR / ref, BENCH_DIR / f"{ref}.yaml"):
        if is_file(candidate):
            return candidate.resolve()
    known = ", ".join(sorted(p.stem for p in BENCH_DIR.glob("*.yaml")))
    _fail(path, "bench", f"{excerpt(ref)}: no such file beside the campaign file, nor under configs/bench/ ({known})")


def _scenarios(path: Path, base: Path, refs: object) -> list[tuple[ScenarioConfig, Path]]:
    """Each scenario with its directory: a path relative to the campaign file or a name under
    configs/scenarios/ (udds, cycles/udds_10kw_I), with or without .yaml; a glob (cycles/*) takes the YAML
    files it matches, sorted."""
    if refs is None:
        _fail(path, "scenarios", "missing key: the scenarios to run (names under configs/scenarios/ or paths)")
    files: list[tuple[Path, str]] = []
    for i, ref in enumerate(_list(path, "scenarios", refs, "scenario names or paths")):
        key = f"scenarios[{i}]"
        if not isinstance(ref, str) or not ref.strip():
            _fail(path, key, f"expected a scenario name or path, got {_type(ref)} {shown(ref)}")
        found = _scenario_files(ref, base)
        if not found:
            _fail(
                path,
                key,
                f"{excerpt(ref)}: no such scenario file beside the campaign file, nor under configs/scenarios/",
            )
        for f in found:
            if f in [g for g, _ in files]:
                _fail(path, key, f"{excerpt(ref)}: {f.name} is in the list twice")
            files.append((f, key))
    out = []
    for f, key in files:
        try:
            out.append((load_scenario(f), f.parent))
        except HilError as e:
            raise ConfigError(f"{path}: {key}: {e}") from None
    return out


def _scenario_files(ref: str, base: Path) -> list[Path]:
    pattern = glob.has_magic(ref)
    name = ref if pattern or Path(ref).suffix in (".yaml", ".yml") else ref + ".yaml"
    for root in (base, SCENARIO_DIR):
        where = os.path.join(root, name)  # an absolute ref stays as it is
        if pattern:
            found = sorted(Path(p) for p in glob.glob(where) if Path(p).suffix in (".yaml", ".yml") and is_file(p))
            if found:
                return [p.resolve() for p in found]
        elif is_file(where):
            return [Path(where).resolve()]
    return []


def _vehicles(path: Path, base: Path, refs: object) -> Axis:
    values = []
    for i, ref in enumerate(_list(path, "vehicles", refs, "vehicle names or paths")):
        key = f"vehicles[{i}]"
        if not isinstance(ref, str) or not ref.strip():
            _fail(path, key, f"expected a vehicle name or path, got {_type(ref)} {shown(ref)}")
        beside = base / ref
        try:
            resolved = beside if is_file(beside) else resolve_vehicle(ref)
        except ConfigError as e:
            raise ConfigError(f"{path}: {key}: {e}") from None
        if not is_file(resolved):
            _fail(path, key, f"{excerpt(ref)}: no such vehicle file")
        values.append(AxisValue(Path(ref).stem, ref, (("@vehicle", str(Path(resolved).resolve())),)))
    return _distinct(path, "vehicles", Axis("vehicle", tuple(values)))


def _algorithms(path: Path, values: object) -> Axis:
    out = []
    for i, value in enumerate(_list(path, "algorithms", values, "algorithms (I, II)")):
        if value not in ALGORITHMS:
            _fail(path, f"algorithms[{i}]", f"must be I or II, got {shown(value)}")
        out.append(AxisValue(f"alg-{value}", value, (("@algorithm", value),)))
    return _distinct(path, "algorithms", Axis("algorithm", tuple(out)))


def _distinct(path: Path, key: str, axis: Axis) -> Axis:
    seen: dict[str, int] = {}
    for i, v in enumerate(axis.values):
        label = _sanitize(v.label)
        if label in seen:
            _fail(path, f"{key}[{i}]", f"the same run as {key}[{seen[label]}] (label {excerpt(label)})")
        seen[label] = i
    return axis


def _label(value: object) -> str:
    """A value as a run's name shows it: numbers as %g (50.0 -> 50), lists joined by '-'."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "none"
    if isinstance(value, (int, float)) and math.isfinite(value):
        return fmt(value)
    if isinstance(value, list):
        return "-".join(_label(v) for v in value) or "empty"
    return str(value)


def _override_axis(path: Path, name: str, values: object) -> Axis:
    """One axis of overrides: KEY: [VALUE, ...] sets one parameter, NAME: [{KEY: VALUE, ...}, ...] several
    together (V1 with V2, say: a cross product would give pairs with V2 below V1), faults: [[FAULT, ...], ...]
    one list of faults a run (an empty list: none)."""
    at = f"overrides.{one_line(name, 80)}"
    values = _list(path, at, values, "values (the axis: one run each)")
    if name == FAULTS_AXIS:
        return _distinct(
            path, at, Axis(name, tuple(_faults_value(path, f"{at}[{i}]", v) for i, v in enumerate(values)))
        )
    if all(isinstance(v, dict) for v in values):  # several keys a value, set together
        if not re.fullmatch(r"[A-Za-z0-9_-]+", name):
            _fail(path, at, "a name of an axis of several keys: letters, digits, _ and - only")
        out = []
        for i, v in enumerate(values):
            label = v.get("label")
            keys = {k: x for k, x in v.items() if k != "label"}
            if not keys:
                _fail(path, f"{at}[{i}]", "expected the keys this value sets, e.g. {regen.v1_kmh: 5, regen.v2_kmh: 15}")
            settings = tuple(_setting(path, f"{at}[{i}].{k}", str(k), x) for k, x in keys.items())
            if label is not None and (not isinstance(label, str) or not label.strip()):
                _fail(path, f"{at}[{i}].label", f"expected a non-empty string, got {shown(label)}")
            text = label if label is not None else "-".join(_label(x) for _, x in settings)
            out.append(AxisValue(f"{name}-{text}", text, settings))
        return _distinct(path, at, Axis(name, tuple(out), group=True))
    for i, v in enumerate(values):
        if isinstance(v, dict):
            _fail(path, f"{at}[{i}]", "a mapping among plain values: an axis of several keys has mappings only")
    short = name.rpartition(".")[2]
    out = [AxisValue(f"{short}-{_label(v)}", v, (_setting(path, f"{at}[{i}]", name, v),)) for i, v in enumerate(values)]
    return _distinct(path, at, Axis(name, tuple(out)))


def _setting(path: Path, at: str, key: str, value: object) -> Setting:
    """A dotted key checked against the record it addresses (known key, a parameter and not a section,
    not one the campaign decides), with its value; the value's type and range are checked on the whole
    record in expand()."""
    parts = key.split(".")
    if parts[0] == "bench":
        rest = ".".join(parts[1:])
        for fixed, why in FIXED_BENCH_KEYS.items():
            if rest == fixed or rest.startswith(fixed + "."):
                _fail(path, at, f"{key}: not a campaign override: {why}")
        _check_key(path, at, BenchConfig, parts[1:], "bench.")
    elif parts[0] == "scenario":
        if len(parts) != 2 or parts[1] not in SCENARIO_KEYS:
            known = ", ".join("scenario." + k for k in SCENARIO_KEYS)
            _fail(
                path,
                at,
                f"{one_line(key, 80)}: a scenario override is one of {known} (vehicles: and algorithms: "
                "are axes of their own)",
            )
    else:
        if key in FIXED_VEHICLE_KEYS:
            _fail(path, at, f"{key}: not a campaign override (a derived parameter set is named by the campaign)")
        _check_key(path, at, VehicleConfig, parts, "")
    if isinstance(value, dict):
        _fail(path, at, f"{key}: expected a value, got a mapping")
    return key, value


def _check_key(path: Path, at: str, cls: type, parts: Sequence[str], prefix: str) -> None:
    for n, part in enumerate(parts):
        fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
        here = prefix + ".".join(parts[: n + 1])
        if part not in fields:
            _fail(path, at, f"{one_line(here, 80)}: unknown key (known here: {', '.join(fields)})")
        hint = typing.get_type_hints(cls)[part]
        inner = [a for a in typing.get_args(hint) if a is not type(None)] or [hint]
        record = dataclasses.is_dataclass(inner[0]) and isinstance(inner[0], type)
        if n < len(parts) - 1 and not record:
            _fail(path, at, f"{here}: a parameter, not a section: nothing below it to set")
        if n == len(parts) - 1 and record:
            known = ", ".join(f.name for f in dataclasses.fields(inner[0]) if f.init)
            _fail(path, at, f"{here}: a section, not a parameter (known in it: {known})")
        if record:
            cls = inner[0]


def _faults_value(path: Path, at: str, value: object) -> AxisValue:
    """One run's faults: scenario fault entries or --fault specs; checked for their grammar and parameters
    here, for their windows against each run's scenario in expand()."""
    if not isinstance(value, list):
        _fail(path, at, f"expected a list of faults ([] for none), got {_type(value)} {shown(value)}")
    items = []
    for j, item in enumerate(value):
        if isinstance(item, str):
            try:
                item = fault_from_spec(item)
            except HilError as e:
                raise ConfigError(f"{path}: {at}[{j}]: {e}") from None
        items.append(item)
    from hil.io.record.schema import COLUMNS

    faults = parse_faults(items, f"{path}: {at}", COLUMNS, bus_info())
    label = "+".join(
        v if isinstance(v, str) else f.name + (f"@{fmt(f.at_s)}" if f.at_s is not None else "")
        for v, f in zip(value, faults)
    )
    label = label or "none"
    shown_ = "; ".join(str(v) if isinstance(v, str) else json.dumps(v, sort_keys=True) for v in value) or "none"
    return AxisValue(f"faults-{label}", shown_, ((FAULTS_AXIS, faults),))


def _set(data: dict, key: str, value: object) -> None:
    """Set a dotted key in nested mappings (made where missing: an optional section)."""
    *parents, leaf = key.split(".")
    for part in parents:
        below = data.get(part)
        if not isinstance(below, dict):
            below = data[part] = {}
        data = below
    data[leaf] = copy.deepcopy(value)


def with_settings(base: Mapping[str, Any], settings: Iterable[Setting]) -> dict[str, Any]:
    """A parsed configuration file with dotted keys set (a copy; the base stays as it is)."""
    data = copy.deepcopy(dict(base))
    for key, value in settings:
        _set(data, key, value)
    return data


def _sanitize(text: str) -> str:
    """A label as a directory name: ASCII letters, digits, '.', '_' and '-' (the rest '_'), no leading dot,
    long ones cut and told apart by a hash of the whole (the same rule as `hil-bench run`'s default names)."""
    safe = NAME_CHARS.sub("_", text).lstrip(".") or "run"
    if len(safe) > NAME_MAX:
        digest = hashlib.sha256(text.encode("utf-8", "surrogateescape")).hexdigest()[:12]
        safe = f"{safe[: NAME_MAX - 13]}-{digest}"
    return safe


def expand(
    path: Path,
    axes: Sequence[Axis],
    scenarios: Sequence[tuple[ScenarioConfig, Path]],
    bench: BenchConfig,
    bench_base: object,
) -> tuple[RunPoint, ...]:
    """Every point of the matrix, in the order of the axes (the last varies fastest), each checked as the
    run will see it: the vehicle, bench and scenario built with the point's settings (types, ranges and
    cross-field rules) and its faults' windows. ConfigError names the file and the axis value or run."""
    vehicles: dict[tuple[str, str], None] = {}  # (vehicle path, settings) already checked
    benches: dict[str, BenchConfig] = {"[]": bench}
    points: list[RunPoint] = []
    names: dict[str, tuple[str, ...]] = {}
    for combo in itertools.product(*(a.values for a in axes)):
        settings = dict(s for v in combo for s in v.settings)
        scenario, scenario_dir = scenarios[settings.pop("@scenario")]
        labels = tuple(v.label for v in combo)
        name = _sanitize("__".join(labels))
        if name in names:
            raise ConfigError(
                f"{path}: runs {' x '.join(names[name])} and {' x '.join(labels)} would share the run directory "
                f"{name}: give their values labels that differ"
            )
        names[name] = labels
        where = f"{path}: run {name}"
        vehicle_ref = settings.pop("@vehicle", None) or scenario.vehicle or bench.vehicle
        vehicle_path = Path(resolve_vehicle(vehicle_ref)).resolve()
        algorithm = settings.pop("@algorithm", None)
        faults = settings.pop(FAULTS_AXIS, ())
        vehicle_settings = tuple((k, v) for k, v in settings.items() if _kind(k) == "vehicle")
        bench_settings = tuple((k[len("bench.") :], v) for k, v in settings.items() if _kind(k) == "bench")
        scenario_settings = tuple((k[len("scenario.") :], v) for k, v in settings.items() if _kind(k) == "scenario")
        _check_vehicle(path, axes, combo, vehicle_path, vehicle_settings, vehicles)
        run_bench = _bench_with(path, axes, combo, bench_base, bench_settings, benches)
        run_scenario = _scenario_with(where, scenario, scenario_settings)
        if algorithm is not None:
            run_scenario = dataclasses.replace(run_scenario, algorithm=algorithm)
        if faults:
            all_faults = (*run_scenario.faults, *faults)
            check_faults(all_faults, where, run_scenario.duration_s)
            run_scenario = dataclasses.replace(run_scenario, faults=all_faults)
        columns = tuple((a.name, v.shown) for a, v in zip(axes, combo))
        columns += tuple(s for a, v in zip(axes, combo) if a.group for s in v.settings)  # a group's own keys
        points.append(RunPoint(name, columns, run_bench, run_scenario, scenario_dir, vehicle_path, vehicle_settings))
    return tuple(points)


def _key(settings: Iterable[Setting]) -> str:
    return json.dumps(list(settings), sort_keys=True, default=str)


def _kind(key: str) -> str:
    """What a setting's key addresses: the vehicle, bench or scenario, the faults, or an axis of its own (@)."""
    if key.startswith("@"):
        return "axis"
    if key == FAULTS_AXIS:
        return "faults"
    head = key.split(".")[0]
    return head if head in ("bench", "scenario") else "vehicle"


def _blame(axes: Sequence[Axis], combo: Sequence[AxisValue], kind: str) -> list[tuple[str, tuple[Setting, ...]]]:
    """The point's axis values that set keys of one kind, each with its place in the file, for a message."""
    out = []
    for a, v in zip(axes, combo):
        mine = tuple(s for s in v.settings if _kind(s[0]) == kind)
        if mine:
            out.append((f"overrides.{a.name}[{a.values.index(v)}]", mine))
    return out


def _check_vehicle(
    path: Path,
    axes: Sequence[Axis],
    combo: Sequence[AxisValue],
    vehicle_path: Path,
    settings: tuple[Setting, ...],
    seen: dict[tuple[str, str], None],
) -> None:
    """The parameter set with the point's settings, as from_mapping builds it: each value alone first (its
    message names the axis value), then together (V2 from one axis below V1 from another)."""
    if (str(vehicle_path), _key(settings)) in seen:
        return
    if (str(vehicle_path), "[]") not in seen:  # the base set itself: its own errors name its own file
        load_vehicle(vehicle_path)
        seen[(str(vehicle_path), "[]")] = None
    base = read_yaml(vehicle_path)
    assert isinstance(base, dict)  # load_vehicle() built a vehicle of it
    own = _blame(axes, combo, "vehicle")
    for at, mine in own:
        if (str(vehicle_path), _key(mine)) not in seen:
            vehicle_from_mapping(with_settings(base, mine), f"{path}: {at} on {vehicle_path.name}")
            seen[(str(vehicle_path), _key(mine))] = None
    if settings:
        names = " with ".join(at for at, _ in own)
        vehicle_from_mapping(with_settings(base, settings), f"{path}: {names} on {vehicle_path.name}")
    seen[(str(vehicle_path), _key(settings))] = None


def _bench_with(
    path: Path,
    axes: Sequence[Axis],
    combo: Sequence[AxisValue],
    base: object,
    settings: tuple[Setting, ...],
    seen: dict[str, BenchConfig],
) -> BenchConfig:
    key = _key(settings)
    if key not in seen:
        assert isinstance(base, dict)  # load_bench read it as a bench
        names = " with ".join(at for at, _ in _blame(axes, combo, "bench"))
        seen[key] = bench_from_mapping(with_settings(base, settings), f"{path}: {names}: bench")
    return seen[key]


def _scenario_with(where: str, scenario: ScenarioConfig, settings: tuple[Setting, ...]) -> ScenarioConfig:
    """The scenario with its settings changed, each value checked as a scenario file's would be."""
    if not settings:
        return scenario
    data: dict[str, Any] = {"name": scenario.name, "schedule": scenario.schedule or "udds"}
    data.update(settings)
    checked = scenario_from_mapping(data, f"{where}: scenario")
    if "schedule" in data and checked.schedule is not None:
        from hil.plant.driving_schedule import BUILTIN

        if Path(checked.schedule).suffix != ".csv" and checked.schedule not in BUILTIN:
            raise ConfigError(
                f"{where}: scenario.schedule: {excerpt(checked.schedule)} is neither a builtin "
                f"({', '.join(BUILTIN)}) nor a .csv file"
            )
    return dataclasses.replace(scenario, **{k: getattr(checked, k) for k, _ in settings})


def write_vehicle(point: RunPoint, folder: Path) -> Path:
    """The point's parameter set as a file the session can load: the base file itself when the campaign
    changes none of it, else a copy with the changes, named by them (<base>-<hash>.yaml in `folder`; the
    same changes, the same file) and saying what they are in its `source`."""
    if not point.vehicle_overrides:
        return point.vehicle_path
    key = _key(point.vehicle_overrides)
    name = f"{point.vehicle_path.stem}-{hashlib.sha256(key.encode()).hexdigest()[:12]}"
    base = read_yaml(point.vehicle_path)
    assert isinstance(base, dict)  # expand() built a vehicle of it
    data = with_settings(base, point.vehicle_overrides)
    changes = ", ".join(f"{k}={_label(v)}" for k, v in point.vehicle_overrides)
    data["name"] = name
    data["source"] = f"{base.get('name')} ({point.vehicle_path.name}) with a campaign's changes: {changes}"
    text = yaml.safe_dump(data, sort_keys=False)
    out = folder / f"{name}.yaml"
    if is_file(out) and out.read_text(encoding="utf-8") == text:
        return out
    folder.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, out)  # atomic: a worker never reads half a file
    return out
