"""Reading configuration files: YAML through a yaml.SafeLoader only, validated into records."""

from __future__ import annotations

import dataclasses
import functools
import os
import re
from pathlib import Path

import yaml

from hil.config import (
    BenchConfig,
    ScenarioConfig,
    VehicleConfig,
    bench_from_mapping,
    scenario_from_mapping,
    vehicle_from_mapping,
)
from hil.data import project_dir
from hil.faults import BusInfo
from hil.params import ConfigError
from hil.plant.driving_schedule import BUILTIN

CONFIG_DIR = project_dir("configs")


class _Loader(yaml.SafeLoader):
    """yaml.SafeLoader that reads 1e3 as a number (YAML 1.1 wants 1.0e+3) and refuses duplicate keys
    (yaml keeps the last one silently: a typo'd copy of a key would win without a word)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789")
)


def read_yaml(path: str | os.PathLike[str]) -> object:
    """Parse a YAML file; unreadable or malformed files are a ConfigError naming the file (and line)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise ConfigError(f"{path}: cannot read: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not a text (UTF-8) file: byte {e.start} is 0x{e.object[e.start]:02x}") from None
    try:
        return yaml.load(text, Loader=_Loader)  # a SafeLoader: no python tags
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}: not valid YAML{at}: {getattr(e, 'problem', e)}") from None


def resolve_vehicle(name_or_path: str | os.PathLike[str]) -> Path:
    """A path, or the name of a parameter set under configs/vehicle/ (e.g. yeo2002_10kw)."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.is_file():
        return path
    candidate = CONFIG_DIR / "vehicle" / f"{name_or_path}.yaml"
    if candidate.exists():
        return candidate
    known = sorted(p.stem for p in (CONFIG_DIR / "vehicle").glob("*.yaml"))
    raise ConfigError(f"{name_or_path}: no such file or vehicle parameter set (known: {', '.join(known)})")


def _check_vehicle(path: str | os.PathLike[str], name: str) -> None:
    """A vehicle a config names resolves only at run time: checked at load, with the file named."""
    try:
        resolve_vehicle(name)
    except ConfigError as e:
        raise ConfigError(f"{path}: vehicle: {e}") from None


def load_vehicle(name_or_path: str | os.PathLike[str]) -> VehicleConfig:
    path = resolve_vehicle(name_or_path)
    return vehicle_from_mapping(read_yaml(path), str(path))


def load_bench(path: str | os.PathLike[str]) -> BenchConfig:
    """A bench configuration file (bus, BCU, vehicle)."""
    from hil.io.can.bus import AUTO, known_interfaces

    data = read_yaml(path)
    if isinstance(data, dict) and "can_period_s" in data:
        raise ConfigError(
            f"{path}: can_period_s: no longer a setting: the CAN cycle is the DBC's (BENCH_Sensor's "
            "GenMsgCycleTime, 10 ms); remove the key"
        )
    bench = bench_from_mapping(data, str(path))
    _check_vehicle(path, bench.vehicle)
    if bench.bus is not None and bench.bus.interface not in (*known_interfaces(), AUTO):
        raise ConfigError(
            f"{path}: bus.interface: unknown CAN interface {bench.bus.interface!r} (python-can "
            f"knows: {', '.join(known_interfaces())}, or 'auto' for python-can's own configuration)"
        )
    return bench


def load_scenario(path: str | os.PathLike[str]) -> ScenarioConfig:
    """A scenario file; its criteria are checked against the recorded signals and summary keys here,
    so a misspelt signal fails before the run, not after it."""
    from hil.criteria import parse_criteria
    from hil.faults import parse_faults
    from hil.io.record.schema import COLUMNS, SUMMARY_KEYS

    data = read_yaml(path)
    criteria = data.pop("criteria", None) if isinstance(data, dict) else None
    faults = data.pop("faults", None) if isinstance(data, dict) else None
    scenario = scenario_from_mapping(data, str(path))
    if scenario.vehicle is not None:
        _check_vehicle(path, scenario.vehicle)
    if scenario.schedule is not None and Path(scenario.schedule).suffix != ".csv" and scenario.schedule not in BUILTIN:
        raise ConfigError(
            f"{path}: schedule: {scenario.schedule!r} is neither a builtin ({', '.join(BUILTIN)}) nor a .csv file"
        )
    return dataclasses.replace(
        scenario,
        criteria=parse_criteria(criteria, str(path), COLUMNS, SUMMARY_KEYS),
        faults=parse_faults(faults, str(path), COLUMNS, bus_info(), scenario.duration_s),
    )


@functools.cache
def bus_info() -> dict[str, BusInfo]:
    """What a fault may name of the project's DBC: each message, who sends it, its signals and SNAs."""
    from hil.io.can.codec import Codec

    return {s.name: BusInfo("BENCH" in (s.message.senders or ()), s.payload, frozenset(s.sna)) for s in Codec().specs}
