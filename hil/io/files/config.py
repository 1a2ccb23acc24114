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
from hil.errors import PATH_CHARS, excerpt, is_file, one_line
from hil.faults import BusInfo
from hil.params import ConfigError
from hil.plant.driving_schedule import BUILTIN

CONFIG_DIR = project_dir("configs")


class _Loader(yaml.SafeLoader):
    """yaml.SafeLoader that reads 1e3 as a number (YAML 1.1 wants 1.0e+3), refuses duplicate keys (yaml
    keeps the last one silently: a typo'd copy of a key would win without a word), and turns what its
    scalar constructors raise (`!!float abc`, a date like 2002-13-45) into a YAMLError at the value."""

    def construct_object(self, node: yaml.Node, deep: bool = False) -> object:
        try:
            return super().construct_object(node, deep)
        except (ValueError, TypeError, KeyError, AttributeError, OverflowError):
            what = excerpt(node.value) if isinstance(node.value, str) else "value"
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read {what} as {node.tag.rpartition(':')[2]}", node.start_mark
            ) from None

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
            except TypeError:  # a list or mapping as a key: yaml's own message says "unhashable"
                raise yaml.constructor.ConstructorError(
                    None, None, "a key that is a list or a mapping", key_node.start_mark
                ) from None
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {excerpt(str(key))}", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789")
)
YAML_PROBLEM_CHARS = 120  # yaml's own description of a syntax error, which quotes bits of the file


def read_yaml(path: str | os.PathLike[str]) -> object:
    """Parse a YAML file; unreadable or malformed files are a ConfigError naming the file (and line)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        line = e.object.count(b"\n", 0, e.start) + 1
        raise ConfigError(
            f"{path}: not a text (UTF-8) file: byte {e.start} is 0x{e.object[e.start]:02x} (line {line})"
        ) from None
    except OSError as e:
        raise ConfigError(f"{one_line(path, PATH_CHARS)}: cannot read: {e.strerror}") from None
    except ValueError:  # a NUL byte in a path a file names: no system opens that
        raise ConfigError(f"{one_line(path, PATH_CHARS)}: cannot read: not a valid file name") from None
    try:
        return yaml.load(text, Loader=_Loader)  # a SafeLoader: no python tags
    except yaml.reader.ReaderError as e:  # a character YAML does not allow (NUL, most control characters)
        line = text.count("\n", 0, e.position) + 1
        raise ConfigError(
            f"{path}: not valid YAML at line {line}: character {excerpt(chr(e.character))} "
            f"(U+{e.character:04X}) is not allowed"
        ) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        problem = one_line(getattr(e, "problem", None) or getattr(e, "context", None) or e)
        if len(problem) > YAML_PROBLEM_CHARS:
            problem = problem[:YAML_PROBLEM_CHARS] + "..."
        raise ConfigError(f"{path}: not valid YAML{at}: {problem}") from None
    except RecursionError:  # yaml composes nested nodes recursively
        raise ConfigError(f"{path}: not a configuration: nested too deeply") from None


def resolve_vehicle(name_or_path: str | os.PathLike[str]) -> Path:
    """A path, or the name of a parameter set under configs/vehicle/ (e.g. yeo2002_10kw)."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or is_file(path):
        return path
    candidate = CONFIG_DIR / "vehicle" / f"{name_or_path}.yaml"
    if is_file(candidate):
        return candidate
    known = sorted(p.stem for p in (CONFIG_DIR / "vehicle").glob("*.yaml"))
    raise ConfigError(
        f"{one_line(name_or_path, PATH_CHARS)}: no such file or vehicle parameter set (known: {', '.join(known)})"
    )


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
            f"{path}: bus.interface: unknown CAN interface {excerpt(bench.bus.interface)} (python-can "
            f"knows: {', '.join(known_interfaces())}, or 'auto' for python-can's own configuration)"
        )
    return bench


def load_scenario(path: str | os.PathLike[str]) -> ScenarioConfig:
    """A scenario file; its criteria are checked against the recorded signals and summary keys, their
    physical ranges and the scenario's duration here, so a misspelt signal or a bound that can never
    hold fails before the run, not after it."""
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
            f"{path}: schedule: {excerpt(scenario.schedule)} is neither a builtin ({', '.join(BUILTIN)}) "
            "nor a .csv file"
        )
    return dataclasses.replace(
        scenario,
        criteria=parse_criteria(criteria, str(path), COLUMNS, SUMMARY_KEYS, scenario.duration_s),
        faults=parse_faults(faults, str(path), COLUMNS, bus_info(), scenario.duration_s),
    )


@functools.cache
def bus_info() -> dict[str, BusInfo]:
    """What a fault may name of the project's DBC: each message, who sends it, its signals and SNAs."""
    from hil.io.can.codec import Codec

    return {s.name: BusInfo("BENCH" in (s.message.senders or ()), s.payload, frozenset(s.sna)) for s in Codec().specs}
