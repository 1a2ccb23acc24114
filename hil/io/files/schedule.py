"""Load driving schedules by builtin name or from a user's CSV file, with errors that cite file and line."""

from __future__ import annotations

import csv
import functools
import importlib.resources
import math
import os
from collections.abc import Callable
from pathlib import Path

from hil.errors import PATH_CHARS, excerpt, is_file
from hil.plant.driving_schedule import (
    BUILTIN,
    Schedule,
    ScheduleError,
    nedc,
    paper_two_decelerations,
)

__all__ = ["load_schedule", "read_schedule_csv", "csv_number", "MAX_DURATION_S", "TIME_UNITS", "SPEED_UNITS"]

# The longest schedule or trace a file may hold: days of driving, not the 1e9 s of a typo (whose lookup
# grid would take 150 GB); a run of it in lockstep takes longer still.
MAX_DURATION_S = 2 * 86400.0

# Accepted header names (after strip + lower-case) and their factor to SI.
TIME_UNITS: dict[str, float] = {"time_s": 1.0, "time_min": 60.0}
SPEED_UNITS: dict[str, float] = {
    "speed_mps": 1.0,
    "speed_m/s": 1.0,
    "speed_kmh": 1.0 / 3.6,
    "speed_km/h": 1.0 / 3.6,
    "speed_mph": 0.44704,  # international mile / hour, exact
}

# Packaged 1 Hz regulatory traces: name -> (file in hil.data/schedules, provenance; see SOURCES.md).
_CYCLE_FILES: dict[str, tuple[str, str]] = {
    "udds": ("udds.csv", "UDDS (FTP-72, LA4), US EPA 40 CFR Part 86 Appendix I; 1370 samples at 1 Hz"),
    "hwfet": ("hwfet.csv", "HWFET, US EPA 40 CFR Part 600 Appendix I; 766 samples at 1 Hz"),
    "us06": ("us06.csv", "US06 (supplemental FTP), US EPA 40 CFR Part 86 Appendix I; 601 samples at 1 Hz"),
    "wltc3b": ("wltc_class3b.csv", "WLTC class 3b, UNECE GTR No. 15; 1801 samples at 1 Hz"),
}
_GENERATED: dict[str, Callable[[], Schedule]] = {"nedc": nedc, "paper": paper_two_decelerations}


def load_schedule(name_or_path: str | os.PathLike[str]) -> Schedule:
    """A builtin schedule by name (see BUILTIN; names win over same-named files), else a user's CSV file."""
    if isinstance(name_or_path, str) and name_or_path.strip().lower() in BUILTIN:
        return _load_builtin(name_or_path.strip().lower())
    path = Path(name_or_path)
    if not is_file(path):
        raise ScheduleError(
            f"unknown schedule {excerpt(str(name_or_path), PATH_CHARS)}: not a builtin ({', '.join(BUILTIN)}) "
            "and no such file"
        )
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as e:
        line = e.object.count(b"\n", 0, e.start) + 1
        raise ScheduleError(
            f"{path}: line {line}: not a text (UTF-8) file: byte {e.start} is 0x{e.object[e.start]:02x}"
        ) from None
    except OSError as e:
        raise ScheduleError(f"{path}: cannot read: {e.strerror}") from None
    return read_schedule_csv(text, where=str(path), name=path.stem, source=f"user file {path}")


@functools.cache
def _load_builtin(name: str) -> Schedule:
    """Builtins are immutable, so each is parsed once per process."""
    if name in _GENERATED:
        return _GENERATED[name]()
    file_name, source = _CYCLE_FILES[name]
    resource = importlib.resources.files("hil.data").joinpath("schedules", file_name)
    text = resource.read_text(encoding="utf-8-sig")
    return read_schedule_csv(text, where=f"hil.data/schedules/{file_name}", name=name, source=source)


def read_schedule_csv(text: str, where: str, name: str, source: str) -> Schedule:
    """Parse CSV text (header row, `#` comments, blank lines skipped) into a validated Schedule."""
    rows = _numbered_rows(text)
    if not rows:
        raise ScheduleError(f"{where}: line 1: empty file; expected a header row such as 'time_s,speed_kmh'")
    header_line, header = rows[0]
    time_col, time_factor, speed_col, speed_factor = _columns(header, where, header_line)
    if len(rows) == 1:
        raise ScheduleError(f"{where}: line {header_line}: header row but no data rows")
    time_s: list[float] = []
    speed_mps: list[float] = []
    lines: list[int] = []
    for line, cells in rows[1:]:
        t = csv_number(cells, time_col, header[time_col].strip(), where, line) * time_factor
        # the lookup grid has a point every 0.05 s from the first sample: a time far out would take it
        # all the memory there is (1e9 s: 150 GB); schedules end within days, the first sample is t = 0
        if time_s and math.isfinite(t) and t - time_s[0] > MAX_DURATION_S:  # not finite: validate() says so
            raise ScheduleError(
                f"{where}: line {line}: time {t:g} s is {t - time_s[0]:g} s after the first sample's; a "
                f"schedule lasts at most {MAX_DURATION_S:g} s ({MAX_DURATION_S / 86400:g} days)"
            )
        time_s.append(t)
        speed_mps.append(csv_number(cells, speed_col, header[speed_col].strip(), where, line) * speed_factor)
        lines.append(line)
    return Schedule.from_samples(name, time_s, speed_mps, source, where, line_numbers=lines)


def _numbered_rows(text: str) -> list[tuple[int, list[str]]]:
    """(1-based file line, cells) for each non-blank, non-comment line; one record per line keeps numbers true."""
    rows = []
    for line_number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        rows.append((line_number, next(csv.reader([line]))))
    return rows


def _columns(header: list[str], where: str, line: int) -> tuple[int, float, int, float]:
    """Index and SI factor of the time column and of the speed column named in the header."""
    names = [cell.strip().lower() for cell in header]
    time_col, time_factor = _pick(names, TIME_UNITS, "time", header, where, line)
    speed_col, speed_factor = _pick(names, SPEED_UNITS, "speed", header, where, line)
    return time_col, time_factor, speed_col, speed_factor


def _pick(
    names: list[str], units: dict[str, float], quantity: str, header: list[str], where: str, line: int
) -> tuple[int, float]:
    """The single header column naming `quantity` in an accepted unit."""
    matches = [i for i, name in enumerate(names) if name in units]
    accepted = ", ".join(units)
    if len(matches) > 1:
        found = ", ".join(excerpt(header[i].strip()) for i in matches)
        raise ScheduleError(f"{where}: line {line}: several {quantity} columns ({found}); give exactly one")
    if not matches:
        candidates = [excerpt(h.strip()) for h, n in zip(header, names) if n.startswith(quantity)][:4]
        found = (
            f"found {', '.join(candidates)} (unknown unit)"
            if candidates
            else f"found columns {excerpt(','.join(header))}"
        )
        raise ScheduleError(
            f"{where}: line {line}: no {quantity} column in a known unit; {found}; accepted: {accepted}"
        )
    return matches[0], units[names[matches[0]]]


def csv_number(
    cells: list[str], col: int, column: str, where: str, line: int, error: type[ValueError] = ScheduleError
) -> float:
    """Cell `col` of a data row as a float (nan/inf parse here and are rejected by validation); raises
    `error` naming the file, the line and the column."""
    if col >= len(cells):
        raise error(f"{where}: line {line}: missing {excerpt(column)} cell ({len(cells)} cells in the row)")
    cell = cells[col].strip()
    try:
        return float(cell)
    except ValueError:
        raise error(f"{where}: line {line}: {excerpt(column)} cell {excerpt(cell)} is not a number") from None
