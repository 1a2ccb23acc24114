"""Run records as PNG figures laid out like the paper's Fig. 12/13 and a short Markdown summary."""

from __future__ import annotations

import json
import math
import os
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeGuard

import numpy as np
import yaml

from hil.errors import PATH_CHARS, HilError, excerpt, is_file, one_line
from hil.io.record.writer import CONFIG_YAML, LEDGER_CSV, SIGNALS_CSV, SUMMARY_JSON, read_signal_arrays
from hil.ledger import CAUSES, OUT

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

# the columns the figure needs; every one is in hil.io.record.schema.COLUMNS
NEEDED = (
    "t_s",
    "target_speed_kmh",
    "speed_kmh",
    "motor_torque_nm",
    "regen_request_nm",
    "soc_pct",
    "front_bar",
    "rear_bar",
    "master_cylinder_bar",
    "ratio",
)
TARGET_TOLERANCE_KMH = 0.5  # two runs of one schedule record the same target, up to sampling
MISSING_MPL = "matplotlib is needed for reports: pip install matplotlib"
# fault windows: pale shades under the curves, the first ones unlike the first three runs' C0, C1, C2
FAULT_COLOURS = ("tab:red", "tab:purple", "tab:olive", "tab:cyan", "tab:brown", "tab:pink", "tab:gray", "tab:green")
FAULT_ALPHA = 0.15
FAULT_SPAN_GID, FAULT_DETECTED_GID = "fault-window", "fault-detected"  # to find the artists again (SVG ids too)
# what a fault was told to do, not what came of it: two runs of one fault schedule may start it at other times
FAULT_SCHEDULE_KEYS = ("name", "target", "kind", "params", "at_s", "when", "for_s", "until_s")
FAULT_TABLE = ("name", "start_s", "end_s", "detected_s", "reaction_s")


class ReportError(HilError, ValueError):
    """A run directory cannot be reported (missing, incomplete, or not comparable with the others)."""


@dataclass
class Run:
    path: Path
    summary: dict[str, Any]
    config: dict[str, Any]
    signals: dict[str, np.ndarray]
    ledger: dict[str, np.ndarray] | None = None  # ledger.csv's columns; None: a record from before it

    @property
    def scenario(self) -> str:
        return str(self.summary.get("scenario") or "idle")  # a daemon run without a scenario

    @property
    def vehicle(self) -> str:
        return Path(str(self.config.get("vehicle") or "?")).stem

    @property
    def algorithm(self) -> str:
        return str(self.config.get("algorithm") or "?")

    @property
    def schedule(self) -> tuple[Any, Any]:
        sc = self.config.get("scenario") or {}
        return sc.get("schedule"), sc.get("duration_s")

    @property
    def label(self) -> str:
        return f"{self.scenario}, {self.vehicle}, algorithm {self.algorithm}"

    @property
    def faults(self) -> list[dict[str, Any]]:
        """The summary's fault rows; a record from before fault injection has no "faults" at all."""
        faults = self.summary.get("faults")
        return [f for f in faults if isinstance(f, dict)] if isinstance(faults, list) else []


@dataclass(frozen=True)
class FaultSpan:
    """One started fault of one run as the figure shades it."""

    label: str
    colour: str
    start_s: float
    end_s: float
    detected_s: float | None


def load_run(run_dir: Path) -> Run:
    """One complete run record, checked for what the report needs."""
    run_dir = Path(run_dir)
    if run_dir.name.endswith(".partial"):
        raise ReportError(f"{run_dir}: an incomplete record (the run is still going or crashed)")
    # os.path's tests, not Path's: those raise for a name the system refuses (too long, say)
    if not os.path.isdir(run_dir):
        partial = run_dir.with_name(run_dir.name + ".partial")
        hint = f" (only {partial.name} exists: the run is still going or crashed)" if os.path.isdir(partial) else ""
        raise ReportError(f"{one_line(run_dir, PATH_CHARS)}: no such run directory{hint}")
    for name in (SIGNALS_CSV, SUMMARY_JSON, CONFIG_YAML):
        if not is_file(run_dir / name):
            raise ReportError(f"{run_dir}: {name} missing (not a complete run record)")
    summary = _read(run_dir / SUMMARY_JSON, lambda text: json.loads(text))
    config = _read(run_dir / CONFIG_YAML, lambda text: yaml.safe_load(text)) or {}
    signals = _read(run_dir / SIGNALS_CSV, lambda _: read_signal_arrays(run_dir / SIGNALS_CSV))
    # what the report reads of them, checked here: a hand-edited record is a user's file like any other
    if not isinstance(summary, dict):
        raise ReportError(f"{run_dir / SUMMARY_JSON}: expected a JSON object, got {_kind(summary)}")
    if not isinstance(config, dict):
        raise ReportError(f"{run_dir / CONFIG_YAML}: expected a mapping, got {_kind(config)}")
    if not isinstance(config.get("scenario") or {}, dict):
        raise ReportError(f"{run_dir / CONFIG_YAML}: scenario: expected a mapping, got {_kind(config['scenario'])}")
    for key in ("scenario", "verdict", "clock"):
        if isinstance(summary.get(key), (dict, list)):
            raise ReportError(f"{run_dir / SUMMARY_JSON}: {key}: expected a string, got {_kind(summary[key])}")
    for key in ("criteria", "failed_checks", "faults"):
        if summary.get(key) is not None and not isinstance(summary[key], list):
            raise ReportError(f"{run_dir / SUMMARY_JSON}: {key}: expected a list, got {_kind(summary[key])}")
    missing = [c for c in NEEDED if c not in signals]
    if missing:
        raise ReportError(f"{run_dir / SIGNALS_CSV}: column(s) {', '.join(missing)} missing")
    if len(signals["t_s"]) < 2:
        raise ReportError(f"{run_dir / SIGNALS_CSV}: fewer than two samples")
    if not np.all(np.isfinite(signals["t_s"])):  # a plot's time axis needs finite limits
        row = int(np.flatnonzero(~np.isfinite(signals["t_s"]))[0]) + 2  # the header is line 1
        raise ReportError(f"{run_dir / SIGNALS_CSV}: line {row}: t_s is {signals['t_s'][row - 2]}")
    ledger = None
    if is_file(run_dir / LEDGER_CSV):
        ledger = _read(run_dir / LEDGER_CSV, lambda _: read_signal_arrays(run_dir / LEDGER_CSV))
        if any(f"{n}_wh" not in ledger for n in (*OUT, "recovered", *(f"short_{c}" for c in CAUSES))):
            raise ReportError(f"{run_dir / LEDGER_CSV}: not an energy ledger (columns missing)")
    return Run(run_dir, summary, config, signals, ledger)


def _kind(value: object) -> str:
    return "a list" if isinstance(value, list) else f"{type(value).__name__} {excerpt(repr(value))}"


def _read(path: Path, parse: Any) -> Any:
    """One file of a record, parsed; whatever is wrong with it is a ReportError naming it."""
    try:
        text = path.read_text(encoding="utf-8")
        return parse(text)
    except OSError as e:
        raise ReportError(f"{path}: cannot read: {e.strerror}") from None
    except RecursionError:
        raise ReportError(f"{path}: unreadable record: nested too deeply") from None
    # a JSON or float error is a ValueError; yaml's constructors raise the others on a bad tag; numpy an
    # IndexError for a header longer than its rows
    except (ValueError, TypeError, KeyError, AttributeError, IndexError, yaml.YAMLError) as e:
        raise ReportError(f"{path}: unreadable record: {one_line(e, 160)}") from None


def check_comparable(runs: Sequence[Run]) -> None:
    """Overlay only runs of one schedule: vehicles and algorithms may differ (the I vs II comparison)."""
    first = runs[0]
    for r in runs[1:]:
        if r.schedule != first.schedule:
            raise ReportError(
                f"{r.path}: schedule {r.schedule[0]!r} (duration {r.schedule[1]}) differs from "
                f"{first.path}'s {first.schedule[0]!r} (duration {first.schedule[1]}): "
                "report them separately"
            )
        # the same schedule name may still be another CSV beside another scenario file: compare the traces
        t0, t1 = first.signals["t_s"], r.signals["t_s"]
        common = (t1 >= t0[0]) & (t1 <= t0[-1])  # the runs may differ in duration or decimation
        diff = np.interp(t1[common], t0, first.signals["target_speed_kmh"]) - r.signals["target_speed_kmh"][common]
        if not common.any() or np.abs(diff).max() > TARGET_TOLERANCE_KMH:
            raise ReportError(f"{r.path}: target speed differs from {first.path}'s: not the same schedule")


def _is_number(x: Any) -> bool:
    """A number a float holds (JSON has integers of any size: 1e400 written out would overflow)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    return isinstance(x, float) or abs(x) <= sys.float_info.max


def _is_finite(x: Any) -> TypeGuard[float]:  # an int too: what the arithmetic below needs of it
    return _is_number(x) and math.isfinite(x)


def _fmt(x: Any, digits: int) -> str:
    return f"{x:.{digits}f}" if _is_number(x) else "n/a"


def regen_share_pct(summary: dict[str, Any]) -> float | None:
    """Regenerated energy (into the battery) as a share of all braking energy at the wheels."""
    braking, regen = summary.get("braking_energy_wh"), summary.get("regen_energy_wh")
    if not _is_finite(braking) or not _is_finite(regen) or braking <= 0:
        return None
    return 100.0 * regen / braking


def run_labels(runs: Sequence[Run]) -> list[str]:
    labels = [r.label for r in runs]
    if len(set(labels)) < len(labels):  # two runs of one setup: tell them apart by directory
        labels = [f"{lab} [{r.path.name}]" for lab, r in zip(labels, runs)]
    return labels


def fault_spans(runs: Sequence[Run]) -> list[FaultSpan]:
    """Every started fault of every run; one colour per fault, named by the run too when the runs
    were not given the same faults (else one fault of two runs would look like one window)."""
    schedules = [[tuple(repr(f.get(k)) for k in FAULT_SCHEDULE_KEYS) for f in r.faults] for r in runs]
    same = all(sc == schedules[0] for sc in schedules[1:])
    colours: dict[str, str] = {}
    spans = []
    for run, run_label in zip(runs, run_labels(runs)):
        for f in run.faults:
            if not _is_finite(f.get("start_s")):
                continue  # never started: nothing to shade
            name = str(f.get("name") or "fault")
            label = name if same else f"{name} ({run_label})"
            colour = colours.setdefault(label, FAULT_COLOURS[len(colours) % len(FAULT_COLOURS)])
            end = f["end_s"] if _is_finite(f.get("end_s")) else run.signals["t_s"][-1]  # still active at the end
            detected = float(f["detected_s"]) if _is_finite(f.get("detected_s")) else None
            spans.append(FaultSpan(label, colour, float(f["start_s"]), float(end), detected))
    return spans


def _shade_faults(ax: Axes, spans: Sequence[FaultSpan]) -> None:
    for sp in spans:  # under the grid and the curves
        ax.axvspan(sp.start_s, sp.end_s, color=sp.colour, alpha=FAULT_ALPHA, lw=0, zorder=0, gid=FAULT_SPAN_GID)
        if sp.detected_s is not None:
            ax.axvline(sp.detected_s, color=sp.colour, lw=0.8, zorder=1, gid=FAULT_DETECTED_GID)


def _plain(text: str) -> str:
    """Text from a record or the command line as matplotlib shows it: as written ("$...$" would be
    parsed as mathtext, and malformed mathtext fails the whole figure)."""
    return one_line(text).replace("$", r"\$")


def build_figure(runs: Sequence[Run], title: str) -> Figure:
    """The report's figure, not yet saved: a test can look at its artists."""
    try:
        from matplotlib.figure import Figure  # no pyplot: no global state, no GUI backend
    except ImportError:
        raise ReportError(MISSING_MPL) from None
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig = Figure(figsize=(10, 12), dpi=120, layout="constrained")
    axes = fig.subplots(5, 1, sharex=True)
    colours = [f"C{k % 10}" for k in range(len(runs))]
    # line style tells the signal, colour tells the run; a request or source is a wide pale band under the result
    band = dict(lw=4.0, alpha=0.3)
    thin = dict(lw=1.1)
    panels = [
        ("(a) Vehicle speed", "speed [km/h]", [("speed_kmh", 1, "-", "actual", thin)]),
        (
            "(b) Motor torque (negative: generating)",
            "torque [N m]",
            [
                ("regen_request_nm", -1, "-", "regen request (negated)", band),
                ("motor_torque_nm", 1, "-", "motor torque", thin),
            ],
        ),
        ("(c) Battery state of charge", "SOC [%]", [("soc_pct", 1, "-", "SOC", thin)]),
        (
            "(d) Wheel brake pressure",
            "pressure [bar]",
            [
                ("master_cylinder_bar", 1, "-", "master cylinder", band),
                ("rear_bar", 1, "--", "rear wheel", thin),
                ("front_bar", 1, "-", "front wheel", thin),
            ],
        ),
        ("(e) CVT ratio", "ratio [-]", [("ratio", 1, "-", "CVT ratio", thin)]),
    ]
    first = runs[0].signals
    spans = fault_spans(runs)
    axes[0].plot(first["t_s"], first["target_speed_kmh"], color="black", ls="--", lw=1.2, zorder=3)
    for ax, (name, ylabel, lines) in zip(axes, panels):
        for run, colour in zip(runs, colours):
            s = run.signals
            for col, sign, ls, _, style in lines:
                ax.plot(s["t_s"], sign * s[col], color=colour, ls=ls, **style)
        _shade_faults(ax, spans)
        ax.set_title(name, loc="left", fontsize=10)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.4)
        keys = ([Line2D([], [], color="black", ls="--", label="target")] if ax is axes[0] else []) + [
            Line2D([], [], color="grey", ls=ls, label=lab, **style)  # type: ignore[arg-type]  # style: lw, alpha
            for _, _, ls, lab, style in lines
        ]
        if len(keys) > 1:  # a key of line styles, outside the axes so it never hides a curve
            ax.legend(handles=keys, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    axes[1].axhline(0.0, color="black", lw=0.6)
    axes[-1].set_xlabel("time [s]")
    axes[-1].set_xlim(min(0.0, *(r.signals["t_s"][0] for r in runs)), max(r.signals["t_s"][-1] for r in runs))
    fig.suptitle(_plain(title), fontsize=12)
    handles: list[Line2D | Patch] = [
        Line2D([], [], color=c, lw=2, label=_plain(lab)) for lab, c in zip(run_labels(runs), colours)
    ]
    shades = {sp.label: sp.colour for sp in spans}  # each fault once, however many windows it has
    handles += [Patch(color=c, alpha=FAULT_ALPHA, lw=0, label=_plain(f"fault: {lab}")) for lab, c in shades.items()]
    if any(sp.detected_s is not None for sp in spans):
        handles.append(Line2D([], [], color="grey", lw=0.8, label="fault detected"))
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 2), fontsize=9, frameon=False)
    return fig


# the ledger figure's stacks: where the energy went, and the recoverable split into recovered and shortfall
LEDGER_OUT_LABELS = {
    "road_load": "road load",
    "engine_drag": "engine drag",
    "rear_friction": "rear friction",
    "front_friction": "front friction",
    "driveline_loss": "driveline loss",
    "clutch_slip": "clutch slip",
    "motor_loss": "motor and inverter loss",
    "battery_loss": "battery loss",
    "auxiliary_load": "12 V load",
    "stored": "stored in the cells",
}
LEDGER_CAUSE_LABELS = {
    "coasting": "coasting (no brake)",
    "clutch_open": "clutch open",
    "engine_drag": "engine drag",
    "v1_v2_fade": "V1/V2 fade (W2)",
    "torque_cap": "torque cap",
    "soc_weight": "SOC weight (W1)",
    "charge_power_limit": "charge-power limit",
    "front_axle_limit": "front-axle limit (algorithm I)",
    "lag": "lag (BCU cycle, CAN, sampling)",
}


def build_ledger_figure(run: Run, title: str) -> Figure:
    """Two stacked bars per stop of the run's ledger: (a) where its energy went, (b) its recoverable energy
    as recovered plus the shortfall by cause (docs/energy.md)."""
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise ReportError(MISSING_MPL) from None
    assert run.ledger is not None
    led = run.ledger
    n = len(np.atleast_1d(led["start_s"]))
    x = np.arange(1, n + 1)
    fig = Figure(figsize=(10, 8), dpi=120, layout="constrained")
    ax_out, ax_rec = fig.subplots(2, 1, sharex=True)
    for ax, stacks, heading in (
        (ax_out, [(LEDGER_OUT_LABELS[k], led[f"{k}_wh"]) for k in OUT], "(a) Where each stop's energy went"),
        (
            ax_rec,
            [("recovered (regen at the wheels)", led["recovered_wh"])]
            + [(LEDGER_CAUSE_LABELS[c], led[f"short_{c}_wh"]) for c in CAUSES],
            "(b) Recoverable at the wheels: recovered and the shortfall by cause",
        ),
    ):
        bottom_pos, bottom_neg = np.zeros(n), np.zeros(n)
        for k, (label, values) in enumerate(stacks):
            values = np.atleast_1d(values)
            base = np.where(values >= 0.0, bottom_pos, bottom_neg)  # a negative term (energy drawn) hangs below 0
            ax.bar(x, values, bottom=base, label=label, color=f"C{k % 10}", width=0.7)
            bottom_pos += np.where(values >= 0.0, values, 0.0)
            bottom_neg += np.where(values < 0.0, values, 0.0)
        ax.set_title(heading, loc="left", fontsize=10)
        ax.set_ylabel("energy [Wh]")
        ax.axhline(0.0, color="black", lw=0.6)
        ax.grid(True, axis="y", alpha=0.4)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    ax_rec.set_xlabel("stop")
    ax_rec.set_xticks(x)
    fig.suptitle(_plain(title), fontsize=12)
    return fig


def _ledger_md(run: Run) -> list[str]:
    """The run's ledger (summary.json's energy_ledger) and its stops (ledger.csv): nothing for a record
    from before the ledger."""
    led = run.summary.get("energy_ledger")
    if not isinstance(led, dict):
        return []
    out = ["", f"## {run.path.name}: energy ledger (docs/energy.md)", ""]
    in_cells = ["kinetic_in", "potential_in", "clutch_in"]
    out.append(_row(["term", "Wh"]))
    out.append("| --- | ---: |")
    for k in (*in_cells, *OUT):
        label = LEDGER_OUT_LABELS.get(k, k.replace("_", " "))
        out.append(_row([label, _fmt(led.get(f"{k}_wh"), 2)]))
    out.append(_row(["in, total", _fmt(led.get("total_in_wh"), 2)]))
    out.append(_row(["out, total", _fmt(led.get("total_out_wh"), 2)]))
    out.append(_row(["closure [%]", _fmt(led.get("closure_pct"), 3)]))
    out.append(_row(["regen at the wheels", _fmt(led.get("regen_wheels_wh"), 2)]))
    out.append(_row(["regen into the DC bus", _fmt(led.get("regen_dc_wh"), 2)]))
    out.append(_row(["braking outside the stops", _fmt(led.get("braking_outside_stops_wh"), 2)]))
    out += ["", _row(["recoverable", "recovered", *(LEDGER_CAUSE_LABELS[c] for c in CAUSES)])]
    out.append("|" + " ---: |" * (2 + len(CAUSES)))
    out.append(
        _row(
            [
                _fmt(led.get("recoverable_wh"), 2),
                _fmt(led.get("recovered_wh"), 2),
                *(_fmt(led.get(f"short_{c}_wh"), 2) for c in CAUSES),
            ]
        )
    )
    if run.ledger is not None and len(np.atleast_1d(run.ledger["start_s"])):
        led_rows = {k: np.atleast_1d(v) for k, v in run.ledger.items()}
        head = ["stop", "start_s", "end_s", "from km/h", "in Wh", "friction Wh", "engine drag Wh", "stored Wh"]
        head += ["recoverable Wh", "recovered Wh", "closure %"]
        out += ["", _row(head), "|" + " ---: |" * len(head)]
        for i in range(len(led_rows["start_s"])):
            g = {name: float(v[i]) for name, v in led_rows.items()}
            out.append(
                _row(
                    [
                        str(i + 1),
                        _fmt(g["start_s"], 2),
                        _fmt(g["end_s"], 2),
                        _fmt(g["speed_start_kmh"], 1),
                        _fmt(g["total_in_wh"], 2),
                        _fmt(g["rear_friction_wh"] + g["front_friction_wh"], 2),
                        _fmt(g["engine_drag_wh"], 2),
                        _fmt(g["stored_wh"], 2),
                        _fmt(g["recoverable_wh"], 2),
                        _fmt(g["recovered_wh"], 2),
                        _fmt(g["closure_pct"], 3),
                    ]
                )
            )
    return out


def _file_name(name: str) -> str:
    """A scenario's name as a file name: the summary's is text a record holds (a "/" or ".." in it must
    not write the figure elsewhere)."""
    return re.sub(r"[^\w.-]+", "_", name)[:100].lstrip(".") or "run"


def _figure(runs: Sequence[Run], path: Path, title: str) -> None:
    build_figure(runs, title).savefig(path, dpi=120)


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _faults_md(run: Run) -> list[str]:
    """A table of the run's faults, the never started ones too (start_s n/a): nothing for a run without."""
    if not run.faults:
        return []
    out = ["", f"## {run.path.name}: faults", "", _row(FAULT_TABLE), "|" + " --- |" * len(FAULT_TABLE)]
    for f in run.faults:
        out.append(_row([str(f.get("name") or "?"), *(_fmt(f.get(k), 3) for k in FAULT_TABLE[1:])]))
    return out


def _checks_md(run: Run) -> list[str]:
    criteria, failed = run.summary.get("criteria"), run.summary.get("failed_checks")
    if not criteria and not failed:
        return []
    out = ["", f"## {run.path.name}: checks", ""]
    criteria = [c for c in criteria or [] if isinstance(c, dict)]  # load_run checked it is a list
    for c in criteria:
        passed = c.get("passed")
        verdict = "PASS" if passed is True else "FAIL" if passed is False else "N/A"  # None: not evaluated
        value = c.get("value")
        value = f"{value:.4g} {c.get('unit') or ''}".rstrip() if _is_number(value) else "n/a"
        text = c.get("message") or f"value {value}, bound {c.get('bound', 'n/a')}"
        out.append(f"- {verdict} {c.get('name', '?')}: {text}")
    # failed checks are more than the criteria (BCU timeouts, E2E errors); a failed criterion is one too
    listed = {str(c.get("message")) for c in criteria}
    out += [f"- FAIL {msg}" for msg in map(str, failed or []) if msg not in listed]
    return out


def _markdown(runs: Sequence[Run], images: Sequence[Path], title: str) -> str:
    head = [
        "run",
        "scenario",
        "vehicle",
        "algorithm",
        "clock",
        "distance_km",
        "braking_energy_wh",
        "regen_energy_wh",
        "regen share [%]",
        "soc_start",
        "soc_end",
        "fuel_g",
        "fuel_soc_corrected_g",
        "speed_error_rms_kmh",
        "verdict",
    ]
    out = [f"# {title}", "", _row(head), "|" + " --- |" * len(head)]
    for r in runs:
        s = r.summary
        cells = [
            r.path.name,
            r.scenario,
            r.vehicle,
            r.algorithm,
            str(s.get("clock", "n/a")),
            _fmt(s.get("distance_km"), 3),
            _fmt(s.get("braking_energy_wh"), 2),
            _fmt(s.get("regen_energy_wh"), 2),
            _fmt(regen_share_pct(s), 1),
            _fmt(s.get("soc_start"), 2),
            _fmt(s.get("soc_end"), 2),
            _fmt(s.get("fuel_g"), 2),
            _fmt(s.get("fuel_soc_corrected_g"), 2),  # n/a in a record older than it
            _fmt(s.get("speed_error_rms_kmh"), 3),
            str(s.get("verdict", "n/a")),
        ]
        out.append(_row(cells))
    out.append("")
    out += [f"![{p.stem}]({p.name})" for p in images]
    for r in runs:
        out += _ledger_md(r) + _faults_md(r) + _checks_md(r)
    return "\n".join(out) + "\n"


def write_report(run_dirs: Sequence[Path], out_dir: Path, title: str | None = None) -> list[Path]:
    """Write fig_<scenario>.png and report.md for runs of one schedule into out_dir; return the files."""
    if not run_dirs:
        raise ReportError("no run directories given")
    runs = [load_run(Path(d)) for d in run_dirs]
    check_comparable(runs)
    title = title or f"hil-bench: {runs[0].scenario} ({len(runs)} run{'s' if len(runs) > 1 else ''})"
    out_dir = Path(out_dir)
    fig_path = out_dir / f"fig_{_file_name(runs[0].scenario)}.png"
    md_path = out_dir / "report.md"
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        _figure(runs, fig_path, title)
        images = [fig_path]
        for r, label in zip(runs, run_labels(runs)):  # a ledger figure per run that has stops
            if r.ledger is not None and len(np.atleast_1d(r.ledger["start_s"])):
                path = out_dir / f"ledger_{_file_name(r.path.name)}.png"
                build_ledger_figure(r, f"Energy ledger per stop: {label}").savefig(path, dpi=120)
                images.append(path)
        md_path.write_text(_markdown(runs, images, title), encoding="utf-8")
    except OSError as e:
        raise ReportError(f"{e.filename or out_dir}: cannot write the report: {e.strerror}") from None
    return [*images, md_path]
