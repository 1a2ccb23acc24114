"""Load a brake trace to replay from a CSV file or a CAN log, with errors that cite file and line or frame."""

from __future__ import annotations

import csv
import math
import os
import re
import struct
import sys
import zlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, TextIO, cast

import can
import cantools
import numpy as np
from can.io.blf import BLFParseError
from cantools.database.can import Message, Signal

from hil.config import MASTER_CYLINDER_MAX_BAR
from hil.errors import PATH_CHARS, DbcError, HilError, excerpt, is_file, one_line
from hil.io import mf4
from hil.io.can.codec import Codec, FrameError, load_database
from hil.io.files.schedule import MAX_DURATION_S, csv_number
from hil.plant.driver import PEDAL_FORCE_MAX_N
from hil.plant.driving_schedule import MAX_SPEED_KMH

__all__ = [
    "Trace",
    "TraceError",
    "load_trace",
    "resample",
    "KINDS",
    "FORMATS",
    "TIME_COLUMNS",
    "BRAKE_COLUMNS",
    "ACCELERATOR_COLUMNS",
    "TARGET_SPEED_COLUMNS",
    "DBC_PRESSURE_UNITS",
    "RECORD_BRAKE_COLUMN",
]

KINDS = ("pressure_bar", "pedal_force_n", "pedal_travel_mm", "pedal_travel_fraction")
FORMATS = ("csv", "candump", "asc", "blf", "mf4")
EXTENSIONS = {".csv": "csv", ".log": "candump", ".asc": "asc", ".blf": "blf", ".mf4": "mf4"}

# Accepted CSV header names (after strip + lower-case): factor to the trace's unit, and for brakes the kind.
TIME_COLUMNS: dict[str, float] = {"time_s": 1.0, "t_s": 1.0, "time_ms": 1e-3}
BRAKE_COLUMNS: dict[str, tuple[str, float]] = {
    "brake_travel_mm": ("pedal_travel_mm", 1.0),
    "brake_travel_fraction": ("pedal_travel_fraction", 1.0),
    "pedal_force_n": ("pedal_force_n", 1.0),
    "brake_pedal_force_n": ("pedal_force_n", 1.0),  # a bench record's signals.csv
    "master_cylinder_bar": ("pressure_bar", 1.0),
    "master_cylinder_kpa": ("pressure_bar", 0.01),
}
# A bench record has the driver's force and the pressures it produced; the force is the input that
# reproduces the run through the same pedal model, the pressures are the run's outputs.
RECORD_BRAKE_COLUMN = "brake_pedal_force_n"
ACCELERATOR_COLUMNS: dict[str, float] = {"accelerator": 1.0}
TARGET_SPEED_COLUMNS: dict[str, float] = {"target_speed_kmh": 1.0 / 3.6, "target_speed_mps": 1.0}
# A column whose name starts like this means that quantity: without an accepted unit it is an error.
_STEMS: dict[str, tuple[str, ...]] = {
    "time": ("time",),
    "brake": ("brake", "pedal", "pressure", "master_cyl", "mc_"),
    "accelerator": ("accelerator",),
    "target speed": ("target_speed",),
}
_ACCEPTED: dict[str, Mapping[str, object]] = {
    "time": TIME_COLUMNS,
    "brake": BRAKE_COLUMNS,
    "accelerator": ACCELERATOR_COLUMNS,
    "target speed": TARGET_SPEED_COLUMNS,
}

DBC_PRESSURE_UNITS: dict[str, float] = {"bar": 1.0, "kpa": 0.01}  # a user DBC signal's unit, to bar
PROJECT_MESSAGE, PROJECT_SIGNAL = "BENCH_Sensor", "MasterCylPressure"
_EPS_S = 1e-6  # log timestamps near 1.7e9 s carry ~0.2 us of rounding: closer than this is "at" a time
# a replay holds its trace on the plant's grid as lists of floats (~70 bytes a sample with the arrays
# they come from): 10 million samples, 2.8 h at 1 kHz, take about a gigabyte
MAX_REPLAY_SAMPLES = 10_000_000
# python-can's candump and ASC readers parse a line with split, int() and float(): a line they cannot
# read raises one of these (the fuzz tier, tests/fuzz, finds the ones a mutated log reaches)
TEXT_LOG_ERRORS: tuple[type[Exception], ...] = (ValueError, IndexError, KeyError, TypeError, OverflowError)
BINARY_LOG_ERRORS: tuple[type[Exception], ...] = (*TEXT_LOG_ERRORS, EOFError)
_CANDUMP_LINE = re.compile(r"^\(\s*\d+(\.\d*)?\)\s+\S+\s+[0-9A-Fa-f]+#")
_ASC_HEADER = re.compile(r"^(date\s|base\s|//)", re.IGNORECASE)


class TraceError(HilError, ValueError):
    """A trace file that cannot be replayed; the message names the file and the line or frame."""


@dataclass(frozen=True, eq=False)
class Trace:
    """A brake trace on its own time base (0 at the first sample), brake in the unit of `kind`."""

    source: str
    kind: str
    t_s: np.ndarray
    brake: np.ndarray
    accelerator: np.ndarray | None = None  # 0..1
    target_speed_mps: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown trace kind {self.kind!r} (known: {', '.join(KINDS)})")
        for name in ("t_s", "brake", "accelerator", "target_speed_mps"):
            value = getattr(self, name)
            if value is None:
                continue
            array = np.array(value, dtype=float)  # a private copy, read-only: the trace is a value
            array.setflags(write=False)
            if name == "t_s" and (array.ndim != 1 or array.size == 0):
                raise ValueError(f"Trace.t_s must be a non-empty 1-D array, got shape {array.shape}")
            if array.shape != np.shape(self.t_s):
                raise ValueError(f"Trace.{name}: {array.shape[0]} samples, t_s has {len(self.t_s)}")
            object.__setattr__(self, name, array)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])


class _Samples(NamedTuple):
    """What a reader found, before validation: absolute times and where each sample came from."""

    kind: str
    t: np.ndarray
    brake: np.ndarray
    accelerator: np.ndarray | None
    target: np.ndarray | None
    label: Callable[[int], str]  # sample index -> "line 7" / "frame 12" / "line 13 (frame 12)"
    brake_name: str


def load_trace(
    path: str | os.PathLike[str],
    fmt: str | None = None,
    dbc: str | os.PathLike[str] | None = None,
    signal: str | None = None,
    start_s: float | None = None,
    end_s: float | None = None,
    max_gap_s: float = 0.5,
) -> Trace:
    """Read, validate and window a trace. The window [start_s, end_s] is in seconds from the file's first
    sample; the trace returned starts at 0.0 at the first sample inside it. CAN logs carry the pressure
    of the project's BENCH_Sensor.MasterCylPressure, or of `signal` ("Message.Signal" or a name unique
    in it) of the DBC file `dbc`."""
    path = Path(path)
    where = one_line(path, PATH_CHARS)  # the path may come from a scenario file
    if not max_gap_s > 0.0:
        raise ValueError(f"max_gap_s must be > 0, got {max_gap_s!r}")
    if not is_file(path):
        raise TraceError(f"{where}: no such file")
    try:
        if path.stat().st_size == 0:
            raise TraceError(f"{where}: empty file (no samples)")
    except OSError as e:
        raise TraceError(f"{where}: cannot read: {e.strerror}") from None
    fmt = _format(path, fmt)
    if fmt == "csv":
        if dbc is not None or signal is not None:
            raise TraceError(f"{where}: a DBC and signal apply to CAN logs only, this is a CSV file")
        samples = _read_csv(path, where)
    else:
        if (dbc is None) != (signal is None):
            raise TraceError(
                f"{where}: give both dbc and signal to decode another DBC's signal (or neither for "
                f"the project's {PROJECT_MESSAGE}.{PROJECT_SIGNAL})"
            )
        samples = _read_log(path, where, fmt, _decoder(dbc, signal))
    _validate(samples, where, max_gap_s)
    return _window(samples, where, start_s, end_s)


def resample(trace: Trace, dt_s: float, method: str = "zoh") -> Trace:
    """The trace on the grid 0, dt, 2 dt ... up to its last sample: zero-order hold (each grid point takes
    the newest sample at or before it) or linear interpolation."""
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise ValueError(f"dt_s must be a finite time > 0, got {dt_s!r}")
    t = trace.t_s
    n = int(math.floor((t[-1] - t[0] + _EPS_S) / dt_s)) + 1
    if n > MAX_REPLAY_SAMPLES:
        raise TraceError(
            f"{trace.source}: {t[-1] - t[0]:g} s in steps of {dt_s:g} s is {n} samples, more than a replay "
            f"holds ({MAX_REPLAY_SAMPLES}, {MAX_REPLAY_SAMPLES * dt_s / 3600:.3g} h at this step): "
            "replay a window of it (start_s/end_s, --start/--end)"
        )
    grid = np.arange(n) * dt_s + t[0]
    if method == "linear":

        def at(y: np.ndarray) -> np.ndarray:
            return np.interp(grid, t, y)
    elif method == "zoh":
        # a sample a hair after a grid point (timestamp rounding) still counts as at it
        index = np.searchsorted(t, grid + _EPS_S, side="right") - 1

        def at(y: np.ndarray) -> np.ndarray:
            return y[index]
    else:
        raise ValueError(f"unknown resampling method {method!r} (known: zoh, linear)")
    return Trace(
        trace.source,
        trace.kind,
        grid,
        at(trace.brake),
        None if trace.accelerator is None else at(trace.accelerator),
        None if trace.target_speed_mps is None else at(trace.target_speed_mps),
    )


# -- format ---------------------------------------------------------------------------------------------


def _format(path: Path, fmt: str | None) -> str:
    """The format asked for, else the one the content shows (binary signature, first line), else the
    extension's; an extension that contradicts the content is an error."""
    where = str(path)
    if fmt is not None:
        if fmt not in FORMATS:
            raise TraceError(f"{where}: unknown format {fmt!r} (known: {', '.join(FORMATS)})")
        return fmt
    by_ext = EXTENSIONS.get(path.suffix.lower())
    try:
        with open(path, "rb") as f:
            by_content = _sniff(f.read(4096))
    except OSError as e:
        raise TraceError(f"{where}: cannot read: {e.strerror}") from None
    if by_ext and by_content and by_ext != by_content:
        raise TraceError(
            f"{where}: the extension {excerpt(path.suffix)} means {by_ext} but the content looks like "
            f"{by_content}; pass the format explicitly (fmt / --format)"
        )
    found = by_content or by_ext
    if found is None:
        raise TraceError(
            f"{where}: unknown format: neither the extension {excerpt(path.suffix)} nor the content is one "
            f"of csv (.csv), candump (.log), asc (.asc), blf (.blf), mf4 (.mf4)"
        )
    return found


def _sniff(head: bytes) -> str | None:
    """The format the first bytes show, or None."""
    if head.startswith(b"LOGG"):
        return "blf"
    if head.startswith(b"MDF "):
        return "mf4"
    if b"\0" in head:
        return None  # binary, and not one we know
    for line in head.decode("utf-8-sig", errors="replace").splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        if _CANDUMP_LINE.match(line):
            return "candump"
        if _ASC_HEADER.match(line):
            return "asc"
        return "csv" if "," in line else None
    return None


# -- CSV ------------------------------------------------------------------------------------------------


def _read_csv(path: Path, where: str) -> _Samples:
    """Header row, `#` comments and blank lines skipped; the columns of TIME/BRAKE/... in their units."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as e:
        line = e.object.count(b"\n", 0, e.start) + 1
        raise TraceError(f"{where}: line {line}: not a text file (byte {e.start} is not UTF-8)") from None
    except OSError as e:
        raise TraceError(f"{where}: cannot read: {e.strerror}") from None
    rows = [
        (n, next(csv.reader([line])))
        for n, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.strip().startswith("#")
    ]
    if not rows:
        raise TraceError(
            f"{where}: line 1: empty file (no samples); expected a header such as 'time_s,master_cylinder_bar'"
        )
    header_line, header = rows[0]
    names = [cell.strip().lower() for cell in header]
    _check_names(names, header, where, header_line)
    time_col = _one(names, TIME_COLUMNS, "time", where, header_line, required=True)
    if RECORD_BRAKE_COLUMN in names:
        brake_col: int | None = names.index(RECORD_BRAKE_COLUMN)
    else:
        brake_col = _one(names, BRAKE_COLUMNS, "brake", where, header_line, required=True)
    assert time_col is not None and brake_col is not None  # required=True raises instead
    acc_col = _one(names, ACCELERATOR_COLUMNS, "accelerator", where, header_line)
    target_col = _one(names, TARGET_SPEED_COLUMNS, "target speed", where, header_line)
    if len(rows) == 1:
        raise TraceError(f"{where}: line {header_line}: header row but no data rows (no samples)")
    data = rows[1:]
    lines = np.array([n for n, _ in data])

    def column(col: int) -> np.ndarray:
        column = header[col].strip()
        return np.array([csv_number(cells, col, column, where, n, TraceError) for n, cells in data])

    kind, brake_factor = BRAKE_COLUMNS[names[brake_col]]
    return _Samples(
        kind,
        column(time_col) * TIME_COLUMNS[names[time_col]],
        column(brake_col) * brake_factor,
        None if acc_col is None else column(acc_col),
        None if target_col is None else column(target_col) * TARGET_SPEED_COLUMNS[names[target_col]],
        lambda i: f"line {lines[i]}",
        header[brake_col].strip(),
    )


def _check_names(names: list[str], header: list[str], where: str, line: int) -> None:
    """Every column named like a quantity we read must carry an accepted unit; no name twice."""
    for i, name in enumerate(names):
        if names.index(name) != i:
            raise TraceError(f"{where}: line {line}: column {excerpt(header[i].strip())} appears twice")
        for quantity, stems in _STEMS.items():
            if name.startswith(stems) and not any(name in accepted for accepted in _ACCEPTED.values()):
                raise TraceError(
                    f"{where}: line {line}: column {excerpt(header[i].strip())} looks like a {quantity} "
                    f"column but has no unit or an unknown one; accepted: "
                    f"{', '.join(_ACCEPTED[quantity])}"
                )


def _one(names: list[str], accepted: dict, quantity: str, where: str, line: int, required: bool = False) -> int | None:
    """Index of the single column naming `quantity` (None if absent and optional)."""
    found = [i for i, name in enumerate(names) if name in accepted]
    if len(found) > 1:
        raise TraceError(
            f"{where}: line {line}: several {quantity} columns ({', '.join(names[i] for i in found)}); give exactly one"
        )
    if not found:
        if required:
            raise TraceError(f"{where}: line {line}: no {quantity} column; accepted: {', '.join(accepted)}")
        return None
    return found[0]


# -- CAN logs -------------------------------------------------------------------------------------------


class _Decoder(NamedTuple):
    name: str  # "Message.Signal", for error messages
    frame_id: int
    extended: bool
    decode: Callable[[bytes], float | None]  # bar; NaN: SNA; None: not in this frame (multiplexed); raises
    # ValueError for a frame that must not be used


def _decoder(dbc: str | os.PathLike[str] | None, signal: str | None) -> _Decoder:
    """The project codec (length and E2E CRC checked), or cantools on a user's DBC signal."""
    if dbc is None or signal is None:
        codec = Codec()
        spec = codec.spec(PROJECT_MESSAGE)

        def decode_project(data: bytes) -> float:
            return codec.decode(spec.frame_id, data).values[PROJECT_SIGNAL]

        return _Decoder(f"{PROJECT_MESSAGE}.{PROJECT_SIGNAL}", spec.frame_id, False, decode_project)
    where = one_line(dbc, PATH_CHARS)
    try:
        db = load_database(dbc)
    except DbcError as e:  # a replay's errors are TraceErrors; this one names the DBC, not the trace
        raise TraceError(str(e)) from None
    message, sig = _find_signal(db, where, signal)
    unit = (sig.unit or "").strip()
    if unit.lower() not in DBC_PRESSURE_UNITS:
        found = f"unit {excerpt(unit)} is not a pressure unit we accept" if unit else "no unit"
        raise TraceError(f"{where}: {message.name}.{sig.name}: {found}; accepted: bar, kPa")
    factor = DBC_PRESSURE_UNITS[unit.lower()]
    sna = [raw * sig.scale + sig.offset for raw, label in (sig.choices or {}).items() if str(label) == "SNA"]

    def decode_user(data: bytes) -> float | None:
        if len(data) != message.length:
            raise ValueError(f"{message.name}: {len(data)} data bytes, the DBC says {message.length}")
        raw = cast(dict[str, float], message.decode(bytes(data), decode_choices=False)).get(sig.name)
        if raw is None:
            return None  # a multiplexed frame that carries other signals
        x = float(raw)
        return math.nan if x in sna else x * factor

    return _Decoder(f"{message.name}.{sig.name}", message.frame_id, message.is_extended_frame, decode_user)


def _find_signal(db: cantools.database.Database, where: str, signal: str) -> tuple[Message, Signal]:
    """The message and signal of "Message.Signal", or of a signal name found in exactly one message."""
    everything = [f"{m.name}.{s.name}" for m in db.messages for s in m.signals]
    some = ", ".join(everything[:8]) + (" ..." if len(everything) > 8 else "")
    if "." in signal:
        msg_name, sig_name = signal.split(".", 1)
        candidates = [(m, s) for m in db.messages if m.name == msg_name for s in m.signals if s.name == sig_name]
    else:
        candidates = [(m, s) for m in db.messages for s in m.signals if s.name == signal]
    if not candidates:
        raise TraceError(f"{where}: no signal {excerpt(signal)} in the DBC (it has {some or 'no signals'})")
    if len(candidates) > 1:
        raise TraceError(
            f"{where}: signal {excerpt(signal)} is in several messages "
            f"({', '.join(m.name for m, _ in candidates)}); give it as Message.Signal"
        )
    return candidates[0]


class _Lines:
    """A text file that counts the lines python-can's text readers take from it."""

    def __init__(self, f: TextIO) -> None:
        self._f = f
        self.number = 0
        self.text = ""

    def __iter__(self) -> _Lines:
        return self

    def __next__(self) -> str:
        self.text = next(self._f)
        self.number += 1
        return self.text

    def __bool__(self) -> bool:  # ASCReader tests the file for truth
        return True

    def close(self) -> None:
        self._f.close()


def _frames(path: Path, where: str, fmt: str) -> Iterator[tuple[int | None, can.Message]]:
    """(line in a text log or None, frame) of every frame in the log, in file order; errors name the
    line or the frame (counted from 0)."""
    if fmt in ("candump", "asc"):
        with open(path, encoding="utf-8") as f:
            lines = _Lines(f)
            # python-can's text readers only iterate over their file: our line counter stands in for it
            text = cast(TextIO, lines)
            frames = iter(can.CanutilsLogReader(text) if fmt == "candump" else can.ASCReader(text))
            while True:
                try:
                    msg = next(frames)
                except StopIteration:
                    return
                except UnicodeDecodeError:
                    raise TraceError(f"{where}: line {lines.number + 1}: not UTF-8 text") from None
                except TEXT_LOG_ERRORS:  # what python-can's parsers raise on a line they cannot read
                    raise TraceError(
                        f"{where}: line {lines.number}: not a {fmt} frame: {excerpt(lines.text.strip())}"
                    ) from None
                yield lines.number, msg
    if fmt == "mf4" and not mf4():  # python-can's MF4 reader, asammdf imported now (hil.io holds it back)
        raise TraceError(
            f"{where}: reading MF4 needs asammdf; install the optional extra: pip install 'hil-bench[mf4]'"
        )
    k = 0
    reader: can.BLFReader | can.MF4Reader | None = None
    # what python-can's BLF reader raises on a cut or corrupt file
    corrupt: tuple[type[BaseException], ...] = (*BINARY_LOG_ERRORS, BLFParseError, struct.error, zlib.error)
    if fmt == "mf4":
        # asammdf reads each block with its own code and inflates data with zlib, isal, zstd or lz4: a
        # corrupt block raises whatever it makes one of them raise (and nothing in the try is ours)
        corrupt = (Exception,)
        loop = _mf4_loop(path)
        if loop:
            raise TraceError(f"{where}: corrupt MF4: {loop}")
    try:
        if fmt == "blf":
            reader = can.BLFReader(str(path))
        else:
            with open(path, "rb") as f:  # read into memory: asammdf makes no temporary copy to clean up
                reader = can.MF4Reader(f)
        for msg in reader:
            yield None, msg
            k += 1
    except corrupt as e:
        # python-can raises these when the cut falls inside an object's or container's header
        _disarm_half_made_mdf(e)
        why = one_line(e, 200)
        raise TraceError(f"{where}: truncated or corrupt {fmt.upper()} (python-can: {why}); {_last_good(k)}") from None
    finally:
        if reader is not None:
            reader.stop()
    if fmt == "blf":
        problem = _blf_truncation(path)
        if problem:
            raise TraceError(f"{where}: truncated BLF ({problem}); {_last_good(k)}")


def _disarm_half_made_mdf(e: BaseException) -> None:
    """asammdf's MDF4 that failed in its __init__ still runs __del__, whose close() reads attributes
    __init__ never set and prints that traceback at exit; marked closed, close() returns at once."""
    mdf_v4 = sys.modules.get("asammdf.blocks.mdf_v4")
    if mdf_v4 is None:  # not an MF4 that failed
        return
    tb = e.__traceback__
    while tb is not None:
        obj = tb.tb_frame.f_locals.get("self")
        if isinstance(obj, mdf_v4.MDF4):
            obj._closed = True
        tb = tb.tb_next


# MF4 blocks whose first link is the next block of their list (ASAM MDF 4: dg_dg_next, cg_cg_next, ...)
_MF4_LISTS = (b"##DG", b"##CG", b"##CN", b"##DL", b"##AT", b"##EV", b"##CH", b"##SR")
_MF4_FIRST_DG = 88  # hd_dg_first: the header block (at byte 64, after the identification) has it first


def _mf4_loop(path: Path) -> str | None:
    """A list of an MF4 that leads back into itself, which asammdf would follow forever: the data
    groups, their channel groups and channels as asammdf first counts them (following each list's
    next link at +24 and the first child at +32, whatever is at the address), then every list of
    well-formed blocks reachable from the header."""
    data = path.read_bytes()

    def link(pos: int, offset: int) -> int:
        at = pos + offset
        return struct.unpack_from("<Q", data, at)[0] if at + 8 <= len(data) else 0

    def walk(first: int, kind: str) -> tuple[list[int], str | None]:
        out: dict[int, None] = {}  # in list order
        pos = first
        while 0 < pos < len(data):  # past the end: asammdf reports an invalid address
            if pos in out:
                return list(out), f"the list of {kind} blocks through byte {pos} leads back into itself"
            out[pos] = None
            pos = link(pos, 24)
        return list(out), None

    groups, problem = walk(link(0, _MF4_FIRST_DG), "data group")
    for dg in groups:
        if problem:
            break
        channel_groups, problem = walk(link(dg, 32), "channel group")
        for cg in channel_groups:
            if problem:
                break
            _, problem = walk(link(cg, 32), "channel")
    if problem:
        return problem
    successor: dict[int, int] = {}
    seen: set[int] = set()
    todo = [64]  # the header block
    while todo:
        pos = todo.pop()
        if pos in seen or pos + 24 > len(data) or data[pos : pos + 2] != b"##":
            continue  # a link out of the file or to no block: asammdf's own checks report it
        seen.add(pos)
        count = min(struct.unpack_from("<Q", data, pos + 16)[0], (len(data) - pos - 24) // 8)
        links = struct.unpack_from(f"<{count}Q", data, pos + 24)
        if data[pos : pos + 4] in _MF4_LISTS and links and links[0]:
            successor[pos] = links[0]
        todo += [x for x in links if 0 < x < len(data)]
    done: set[int] = set()
    for start in successor:
        walked: set[int] = set()
        pos = start
        while pos in successor and pos not in done:
            if pos in walked:
                kind = data[pos + 2 : pos + 4].decode("ascii", "replace")
                return f"the list of {kind} blocks through byte {pos} leads back into itself"
            walked.add(pos)
            pos = successor[pos]
        done |= walked
    return None


def _last_good(count: int) -> str:
    return f"the last good frame is frame {count - 1}" if count else "not one complete frame"


def _blf_truncation(path: Path) -> str | None:
    """What shows a BLF to be cut short, which python-can's reader does not report: a size below the one
    in the file header (written when the writer stops), or a top-level object running past the end."""
    data = path.read_bytes()
    if len(data) < 24:
        return f"{len(data)} bytes, shorter than a file header"
    header_size, file_size = struct.unpack_from("<4xL8xQ", data)
    if file_size > header_size and len(data) < file_size:
        return f"the header says {file_size} bytes, the file has {len(data)}"
    pos = header_size
    while pos + 16 <= len(data):
        signature, _, _, obj_size, _ = struct.unpack_from("<4sHHLL", data, pos)
        if signature != b"LOBJ" or obj_size < 16:
            return f"no object header at byte {pos}"
        if pos + obj_size > len(data):
            return f"the object at byte {pos} needs {obj_size} bytes, {len(data) - pos} are left"
        pos += obj_size + obj_size % 4  # python-can's writer pads by obj_size % 4
    if len(data) - pos > 3:
        return f"a partial object header at byte {pos}"
    return None


def _read_log(path: Path, where: str, fmt: str, decoder: _Decoder) -> _Samples:
    """The pressure of every frame of the decoder's message, at the frame's own timestamp."""
    t: list[float] = []
    bar: list[float] = []
    frames: list[int] = []
    lines: list[int | None] = []
    total = 0
    for k, (line, msg) in enumerate(_frames(path, where, fmt)):
        total += 1
        if (
            msg.is_error_frame
            or msg.is_remote_frame
            or msg.arbitration_id != decoder.frame_id
            or msg.is_extended_id != decoder.extended
        ):
            continue  # other messages of the bus
        try:
            value = decoder.decode(bytes(msg.data))
        except (FrameError, ValueError, cantools.database.DecodeError) as e:
            why = one_line(e, 200)
            raise TraceError(f"{where}: {_frame_label(k, line)}: {decoder.name} frame cannot be used: {why}") from None
        if value is None:
            continue
        if math.isnan(value):
            raise TraceError(f"{where}: {_frame_label(k, line)}: {decoder.name} is SNA (signal not available)")
        t.append(float(msg.timestamp))
        bar.append(value)
        frames.append(k)
        lines.append(line)
    if not bar:
        raise TraceError(f"{where}: no {decoder.name} frames (no samples; {total} frames of other messages)")
    return _Samples(
        "pressure_bar",
        np.array(t),
        np.array(bar),
        None,
        None,
        lambda i: _frame_label(frames[i], lines[i]),
        decoder.name,
    )


def _frame_label(frame: int, line: int | None) -> str:
    return f"frame {frame}" if line is None else f"line {line} (frame {frame})"


# -- validation and window ------------------------------------------------------------------------------


# the highest brake value a trace may hold, by kind: the rig's full scale (the sensor, the valve driver,
# the DBC), a driver's hardest push, a pedal's whole travel (about 150 mm on a car), the pedal's end
BRAKE_MAX = {
    "pressure_bar": MASTER_CYLINDER_MAX_BAR,
    "pedal_force_n": PEDAL_FORCE_MAX_N,
    "pedal_travel_mm": 300.0,
    "pedal_travel_fraction": 1.0,
}


def _validate(s: _Samples, where: str, max_gap_s: float) -> None:
    """Finite values, physical ranges, strictly increasing time without long gaps; errors name the sample."""
    columns = [("time", s.t), (s.brake_name, s.brake), ("accelerator", s.accelerator), ("target speed", s.target)]
    for name, values in columns:
        if values is not None and not np.all(np.isfinite(values)):
            i = int(np.flatnonzero(~np.isfinite(values))[0])
            raise TraceError(f"{where}: {s.label(i)}: {name} is {values[i]} (not a finite number)")
    limits = [
        (s.brake_name, s.brake, 0.0, BRAKE_MAX[s.kind]),
        ("accelerator", s.accelerator, 0.0, 1.0),
        ("target speed", s.target, 0.0, MAX_SPEED_KMH / 3.6),  # m/s here
    ]
    for name, values, lo, hi in limits:
        if values is None:
            continue
        bad = np.flatnonzero((values < lo) | (values > hi))
        if bad.size:
            i = int(bad[0])
            allowed = f"must be >= {lo:g}" if hi == math.inf else f"must be within {lo:g}..{hi:g}"
            raise TraceError(f"{where}: {s.label(i)}: {name} {values[i]:g} {allowed}")
    if len(s.t) < 2:
        raise TraceError(f"{where}: {s.label(0)}: a single sample; a trace needs at least two")
    step = np.diff(s.t)
    back = np.flatnonzero(step <= 0.0)
    if back.size:
        i = int(back[0]) + 1
        what = "repeats" if step[i - 1] == 0.0 else "is before"
        raise TraceError(
            f"{where}: {s.label(i)}: time {what} the previous sample's ({s.label(i - 1)}); timestamps must increase"
        )
    gaps = np.flatnonzero(step > max_gap_s + _EPS_S)
    if gaps.size:
        i = int(gaps[0]) + 1
        raise TraceError(
            f"{where}: {s.label(i)}: {step[i - 1]:.6g} s after the previous sample "
            f"({s.label(i - 1)}), longer than the largest gap allowed ({max_gap_s:g} s)"
        )
    late = np.flatnonzero(s.t - s.t[0] > MAX_DURATION_S)
    if late.size:  # with a large max_gap_s: a trace of days on the plant's grid would not fit in memory
        i = int(late[0])
        raise TraceError(
            f"{where}: {s.label(i)}: {s.t[i] - s.t[0]:.6g} s after the first sample; a trace lasts at most "
            f"{MAX_DURATION_S:g} s ({MAX_DURATION_S / 86400:g} days)"
        )


def _window(s: _Samples, where: str, start_s: float | None, end_s: float | None) -> Trace:
    """The samples within [start_s, end_s] (seconds from the first sample), on a time base from 0."""
    rel = s.t - s.t[0]
    duration = float(rel[-1])
    start = 0.0 if start_s is None else float(start_s)
    end = duration if end_s is None else float(end_s)
    if not 0.0 <= start < duration:
        raise TraceError(f"{where}: window start {start:g} s is outside the trace (0 to {duration:g} s)")
    if not 0.0 < end <= duration + _EPS_S:
        raise TraceError(f"{where}: window end {end:g} s is outside the trace (0 to {duration:g} s)")
    if start >= end:
        raise TraceError(f"{where}: window start {start:g} s is not before its end {end:g} s")
    keep = (rel >= start - _EPS_S) & (rel <= end + _EPS_S)
    if np.count_nonzero(keep) < 2:
        raise TraceError(f"{where}: the window {start:g}-{end:g} s holds fewer than two samples")
    t = s.t[keep]
    return Trace(
        where,
        s.kind,
        t - t[0],
        s.brake[keep],
        None if s.accelerator is None else s.accelerator[keep],
        None if s.target is None else s.target[keep],
    )
