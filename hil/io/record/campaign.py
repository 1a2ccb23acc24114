"""A campaign's record (docs/campaigns.md): its directory, which of its runs are finished, the results table
(CSV and Parquet) and the summary plot.

<out>/
  campaign.yaml        the campaign file as it was run
  runs/<name>/         each run's ordinary record (hil-bench run's), named by its point of the matrix
  vehicles/*.yaml      the parameter sets the overrides made
  errors/<name>.txt    the traceback of a run that raised
  results.csv, results.parquet, summary.png
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import json
import math
import os
import shutil
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.errors import one_line
from hil.io.record.schema import SUMMARY_KEYS
from hil.io.record.writer import SUMMARY_JSON, RecordError

if TYPE_CHECKING:
    from matplotlib.axes import Axes

RUNS, VEHICLES, ERRORS = "runs", "vehicles", "errors"
CAMPAIGN_YAML, RESULTS_CSV, RESULTS_PARQUET, SUMMARY_PNG = (
    "campaign.yaml",
    "results.csv",
    "results.parquet",
    "summary.png",
)
LOCK = ".lock"
FINAL_VERDICTS = ("pass", "fail")  # what a run that ran to its end says; "incomplete" is a crash's record
STATUSES = ("pass", "fail", "error")  # error: the run raised, or nothing ran (no BCU), or its record failed
# the run's own columns, before the axes' and the summary's
LEAD = ("run", "status")
TAIL = ("resumed", "wall_s", "record", "error")
DERIVED = ("recovered_pct",)  # regen into the battery as a share of all braking at the wheels


@dataclass
class RunOutcome:
    """One run of a campaign: its point (name and the axes' values), and its summary or the error it raised."""

    name: str
    columns: tuple[tuple[str, Any], ...]
    summary: dict[str, Any] | None = None
    error: str | None = None
    wall_s: float | None = None
    resumed: bool = False  # finished by an earlier invocation: its record was read, not run again
    traceback: str | None = field(default=None, repr=False)

    @property
    def status(self) -> str:
        s = self.summary
        if self.error is not None or s is None or s.get("setup_error") or s.get("record_error"):
            return "error"
        return "pass" if s.get("verdict") == "pass" else "fail"


@contextlib.contextmanager
def campaign_dir(out: Path) -> Iterator[Path]:
    """The campaign directory, made if missing and held for this invocation: a second `hil-bench campaign`
    on it at the same time would run the same runs into the same directories (RecordError)."""
    try:
        (out / RUNS).mkdir(parents=True, exist_ok=True)
        lock = open(out / LOCK, "a+")  # held until the end of the with
    except OSError as e:
        raise RecordError(f"{out}: cannot make the campaign directory: {e.strerror}") from None
    try:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RecordError(f"{out}: another hil-bench campaign is running in this directory") from None
        yield out
    finally:
        lock.close()


def save_campaign_file(source: Path, out: Path) -> None:
    """The campaign file as it was run, beside its results."""
    shutil.copyfile(source, out / CAMPAIGN_YAML)


def finished_summary(run_dir: Path) -> dict[str, Any] | None:
    """The summary of a run that ran to its end (a published record whose verdict is final), else None:
    such a run is not run again when the campaign resumes."""
    try:
        summary = json.loads((run_dir / SUMMARY_JSON).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict) or summary.get("verdict") not in FINAL_VERDICTS or summary.get("interrupted"):
        return None
    return summary


def set_aside(run_dir: Path) -> list[Path]:
    """What an earlier attempt of this run left (its .partial/ after a crash or a kill, a record that is not
    finished) renamed to <name>.abandoned-N for a look, so the run can start again under its name (a
    record directory is never reused: writer.RunRecorder). A file of the run's name stays: the run then
    fails on it, naming it. Returns the new names."""
    moved = []
    for old in (run_dir.with_name(run_dir.name + ".partial"), run_dir):
        if not old.is_dir() or (old == run_dir and (finished_summary(old) is not None or not any(old.iterdir()))):
            continue
        for k in range(1, 10_000):
            new = run_dir.with_name(f"{run_dir.name}.abandoned-{k}")
            if not new.exists():
                old.rename(new)
                moved.append(new)
                break
    return moved


def write_error(out: Path, outcome: RunOutcome) -> Path | None:
    """The traceback of a run that raised, in errors/<name>.txt (an earlier attempt's removed when it ran)."""
    path = out / ERRORS / f"{outcome.name}.txt"
    if outcome.traceback is None:
        path.unlink(missing_ok=True)
        return None
    path.parent.mkdir(exist_ok=True)
    path.write_text(outcome.traceback, encoding="utf-8")
    return path


# -- the results table ------------------------------------------------------------------------------------


def _scalar(value: object) -> bool:
    return value is None or isinstance(value, (bool, int, float, str))


def recovered_pct(summary: Mapping[str, Any]) -> float | None:
    """Regen into the battery as a share of the braking at the wheels, in %; None without braking."""
    braking, regen = summary.get("braking_energy_wh"), summary.get("regen_energy_wh")
    if not isinstance(braking, (int, float)) or not isinstance(regen, (int, float)) or not braking > 0:
        return None
    return 100.0 * regen / braking


def rows(outcomes: Sequence[RunOutcome], record_root: Path | None = None) -> tuple[list[str], list[dict[str, Any]]]:
    """The results table: a row a run in the matrix's order; its columns the run's name and status, the
    axes' values, the summary's numbers (SUMMARY_KEYS first, then the rest of its plain values), the
    recovered share, and where the record is. Lists and mappings of the summary stay in its summary.json,
    save failed_checks, joined."""
    axes: list[str] = []
    extra: list[str] = []
    for o in outcomes:
        axes += [k for k, _ in o.columns if k not in axes]
        for k, v in (o.summary or {}).items():
            if k not in SUMMARY_KEYS and k not in extra and _scalar(v) and k != "record":
                extra.append(k)
    summary_cols = [k for k in SUMMARY_KEYS if any(o.summary and k in o.summary for o in outcomes)]
    columns = [*LEAD, *axes, "verdict", "failed_checks", *DERIVED, *summary_cols]
    columns += [k for k in extra if k not in columns] + [k for k in TAIL if k not in columns]
    table = []
    for o in outcomes:
        s = o.summary or {}
        row: dict[str, Any] = dict.fromkeys(columns)
        row.update({k: v for k, v in s.items() if k in columns and _scalar(v)})
        row.update(dict(o.columns))
        record = s.get("record")
        if record and record_root is not None:
            with contextlib.suppress(ValueError):
                record = os.path.relpath(record, record_root)
        row.update(
            run=o.name,
            status=o.status,
            failed_checks="; ".join(map(str, s.get("failed_checks") or ())) or None,
            recovered_pct=recovered_pct(s),
            resumed=o.resumed,
            wall_s=None if o.wall_s is None else round(o.wall_s, 3),
            record=record,
            error=o.error,
        )
        table.append(row)
    return columns, table


def _csv_cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # round-trips exactly
    return str(value)


def _replace(path: Path, write: Any) -> None:
    """Write through a temporary file and rename it: a reader sees the old table or the new one, whole."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise RecordError(f"{path}: cannot write: {e.strerror}") from None


def write_table(out: Path, columns: Sequence[str], table: Sequence[Mapping[str, Any]]) -> tuple[Path, Path]:
    """results.csv and results.parquet: the same rows and columns (Parquet with their types, a column
    of mixed types as strings)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in table:
        w.writerow([_csv_cell(row.get(c)) for c in columns])
    csv_path, parquet_path = out / RESULTS_CSV, out / RESULTS_PARQUET
    _replace(csv_path, lambda p: p.write_text(buf.getvalue(), encoding="utf-8"))
    arrays = []
    for c in columns:
        values = [row.get(c) for row in table]
        try:
            arrays.append(pa.array(values))
        except (pa.ArrowInvalid, pa.ArrowTypeError):  # e.g. an axis of numbers and strings
            arrays.append(pa.array([None if v is None else _csv_cell(v) for v in values], pa.string()))
    _replace(parquet_path, lambda p: pq.write_table(pa.table(arrays, names=list(columns)), p))
    return csv_path, parquet_path


def read_table(path: Path) -> list[dict[str, Any]]:
    """results.parquet's rows, with their types."""
    import pyarrow.parquet as pq

    try:
        return pq.read_table(path).to_pylist()
    except (OSError, ValueError) as e:  # pyarrow's ArrowInvalid is a ValueError
        raise RecordError(f"{path}: cannot read the results table: {one_line(e, 200)}") from None


# -- the summary plot -------------------------------------------------------------------------------------


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def plot_layout(axes: Sequence[str], table: Sequence[Mapping[str, Any]]) -> tuple[str, list[str]]:
    """What the plot shows against what: x is the first override axis that varies (else the algorithm, the
    vehicle, the scenario), a line for each combination of the other axes that vary."""
    varying = [a for a in axes if len({json.dumps(r.get(a), default=str) for r in table}) > 1]
    fixed = ("scenario", "vehicle", "algorithm")
    order = [a for a in varying if a not in fixed] + [a for a in ("algorithm", "vehicle", "scenario") if a in varying]
    x = order[0] if order else "scenario"
    return x, [a for a in varying if a != x]


def write_plot(
    out: Path, title: str, axes: Sequence[str], table: Sequence[Mapping[str, Any]], y: str = "recovered_pct"
) -> Path | None:
    """summary.png: the recovered share (regen into the battery over the braking at the wheels) against the
    first axis that varies, a line for each combination of the others (e.g. against V1/V2 for each motor);
    a failed run's point hollow, a run that raised left out. None when no run has a value to show."""
    try:
        from matplotlib.figure import Figure  # no pyplot: no global state, no GUI backend
    except ImportError as e:  # a dependency, but the table is the result: say so and go on
        raise RecordError(f"{out / SUMMARY_PNG}: matplotlib is needed for the summary plot ({e})") from None
    shown = [r for r in table if _number(r.get(y))]
    if not shown:
        return None
    x, series = plot_layout(axes, table)
    numeric = all(_number(r.get(x)) for r in table)
    categories = list(dict.fromkeys(str(r.get(x)) for r in table))
    fig = Figure(figsize=(8, 5), dpi=120, layout="constrained")
    ax: Axes = fig.add_subplot()
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for r in shown:
        label = ", ".join(f"{a}={r.get(a)}" for a in series) or y
        groups.setdefault(label, []).append(r)
    for n, (label, members) in enumerate(groups.items()):
        colour = f"C{n % 10}"
        pos = [(float(r[x]) if numeric else float(categories.index(str(r.get(x)))), float(r[y]), r) for r in members]
        pos.sort(key=lambda p: p[0])
        ax.plot([p[0] for p in pos], [p[1] for p in pos], "-", color=colour, label=label, alpha=0.8)
        for px, py, r in pos:
            ax.plot(px, py, "o", color=colour, markerfacecolor=colour if r.get("status") == "pass" else "none")
    if not numeric:
        ax.set_xticks(range(len(categories)), categories, rotation=30 if len(categories) > 4 else 0, ha="right")
    ax.set_xlabel(x)
    ax.set_ylabel("recovered [%]" if y == "recovered_pct" else y)
    ax.set_title(f"{title}: regen into the battery / braking at the wheels" if y == "recovered_pct" else title)
    ax.grid(True, alpha=0.3)
    if len(groups) > 1 or series:
        ax.legend(fontsize="small")
    path = out / SUMMARY_PNG
    try:
        fig.savefig(path)
    except OSError as e:
        raise RecordError(f"{path}: cannot write: {e.strerror}") from None
    return path
