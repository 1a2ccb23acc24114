"""The "Parameter ranges" tables of docs/model.md, made from the parameter declarations (`param(within=...)`).

    .venv/bin/python scripts/param_ranges.py           # print the tables (markdown)
    .venv/bin/python scripts/param_ranges.py --write   # put them between the markers of docs/model.md

tests/unit/test_param_ranges.py holds the document to this script's output.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Iterator
from pathlib import Path

from hil.config import BenchConfig, ScenarioConfig, VehicleConfig
from hil.params import ParamInfo, describe, fmt
from hil.rig.pressure_sensor import PressureSensorParams
from hil.rig.pump_driver import PumpDriverParams
from hil.rig.valve_driver import ReducingValveDriverParams

ROOT = Path(__file__).resolve().parents[1]
MODEL_MD = ROOT / "docs" / "model.md"
BEGIN = "<!-- param-ranges:begin (scripts/param_ranges.py) -->"
END = "<!-- param-ranges:end -->"

# (where a group's keys are set, the record at its root, the prefix its keys get in a message)
SOURCES: list[tuple[str, type, str]] = [
    ("in `configs/vehicle/*.yaml`", VehicleConfig, ""),
    ("in `configs/bench/*.yaml`", BenchConfig, ""),
    ("in `configs/scenarios/*.yaml`", ScenarioConfig, ""),
    ("built in code from the bench's `rig:`", PressureSensorParams, PressureSensorParams.__name__),
    ("built in code from the bench's `rig:`", PumpDriverParams, PumpDriverParams.__name__),
    ("built in code (not in a file)", ReducingValveDriverParams, ReducingValveDriverParams.__name__),
]


def groups() -> Iterator[tuple[str, str, type, list[ParamInfo]]]:
    """(where set, group, declaring record, its parameters) in declaration order; a group is the keys' parent."""
    for where, cls, prefix in SOURCES:
        by_group: dict[str, list[ParamInfo]] = {}
        for info in describe(cls, prefix):
            by_group.setdefault(info.key.rpartition(".")[0], []).append(info)
        for group, infos in by_group.items():
            yield where, group, infos[0].owner, infos


def range_text(info: ParamInfo) -> str:
    if info.within is None:
        return "none declared"
    text = f"{fmt(info.within[0])}..{fmt(info.within[1])}"
    return text + " each" if info.table else text


def markdown() -> str:
    """The tables: one per group, captioned with the group, where it is set and the record declaring it."""
    out: list[str] = []
    for where, group, owner, infos in groups():
        if group == owner.__name__:  # a record built in code: its keys are its fields
            caption = f"**`{group}`** in `{owner.__module__}`, {where}"
        else:
            name = f"`{group}`" if group else "top level"
            caption = f"**{name}** {where}: `{owner.__name__}` in `{owner.__module__}`"
        out += [caption, ""]
        out += ["| key | unit | range | why |", "| --- | --- | --- | --- |"]
        for info in infos:
            leaf = info.key.rpartition(".")[2]
            unit = (info.unit or "1") if info.within is not None else "-"
            why = info.why or "no physical range declared yet"
            out.append(f"| `{leaf}` | {unit} | {range_text(info)} | {why} |")
        out.append("")
    return "\n".join(out).rstrip("\n") + "\n"


def write(path: Path = MODEL_MD) -> None:
    text = path.read_text(encoding="utf-8")
    pattern = re.compile(re.escape(BEGIN) + r"\n.*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise SystemExit(f"{path}: no {BEGIN} ... {END} markers")
    path.write_text(pattern.sub(lambda _: f"{BEGIN}\n{markdown()}{END}", text), encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"update {MODEL_MD.relative_to(ROOT)} in place")
    args = parser.parse_args(argv)
    if args.write:
        write()
    else:
        sys.stdout.write(markdown())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
