"""Faults in reports: every plot shades each started fault's window and marks its detection; report.md tables them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from hil.io.record.report import (
    FAULT_DETECTED_GID,
    FAULT_SPAN_GID,
    build_figure,
    load_run,
    write_report,
)
from tests.unit.io.record.test_report import PNG_SIGNATURE, make_run, synthetic_signals

pytest.importorskip("matplotlib")

N_AXES = 5  # speed, torque, SOC, pressure, ratio


def fault(
    name: str,
    start_s: float | None,
    end_s: float | None,
    detected_s: float | None,
    *,
    kind: str = "stuck",
    at_s: float | None = None,
    when: str | None = None,
) -> dict[str, Any]:
    """One row as FaultSchedule.report writes it into summary.json."""
    reaction = None if start_s is None or detected_s is None else round(detected_s - start_s, 6)
    return {
        "name": name,
        "target": "pressure_sensor",
        "kind": kind,
        "params": {},
        "at_s": at_s if at_s is not None else (None if when else start_s),
        "when": when,
        "for_s": None,
        "until_s": end_s,
        "start_s": start_s,
        "end_s": end_s,
        "detected_s": detected_s,
        "reaction_s": reaction,
    }


def fault_run(root: Path, name: str, faults: list[dict[str, Any]], **kw: Any) -> Path:
    return make_run(root, name, extra={"faults": faults}, **kw)


def spans(ax) -> list[tuple[float, float]]:
    """The x extent, in data units, of each shaded fault window (a Rectangle, or a Polygon before matplotlib 3.9)."""
    out = []
    for p in ax.patches:
        if p.get_gid() == FAULT_SPAN_GID:
            x = p.get_patch_transform().transform(p.get_path().vertices)[:, 0]
            out.append((round(float(x.min()), 9), round(float(x.max()), 9)))
    return sorted(out)


def span_colours(ax) -> list[tuple[float, ...]]:
    return [tuple(p.get_facecolor()) for p in ax.patches if p.get_gid() == FAULT_SPAN_GID]


def detections(ax) -> list[float]:
    out = []
    for line in ax.lines:
        if line.get_gid() == FAULT_DETECTED_GID:
            x = set(map(float, line.get_xdata()))
            assert len(x) == 1  # a vertical line
            out.append(x.pop())
    return sorted(out)


def legend_labels(fig) -> list[str]:
    return [t.get_text() for legend in fig.legends for t in legend.get_texts()]


def faults_table(md: str, run_name: str) -> dict[str, dict[str, str]]:
    """The rows of a run's Faults table by fault name."""
    lines = md.splitlines()
    start = lines.index(f"## {run_name}: faults")
    head = [c.strip() for c in lines[start + 2].strip("|").split("|")]
    rows = {}
    for line in lines[start + 4 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = dict(zip(head, cells))
    return rows


def test_one_run_shades_every_axis_marks_the_detection_and_tables_the_numbers(tmp_path):
    faults = [
        fault("sensor_stuck", 6.0, 9.0, 6.25),
        fault("sensor_offset", 12.0, 14.5, None, kind="offset"),  # never detected: a window, no line
        fault("late_drift", None, None, None, kind="drift", when="speed_kmh < 0"),  # never started: no window
    ]
    run = fault_run(tmp_path, "run_f", faults)
    files = write_report([run], tmp_path / "out")
    assert files[0].read_bytes()[:8] == PNG_SIGNATURE

    md = files[1].read_text(encoding="utf-8")
    assert "| name | start_s | end_s | detected_s | reaction_s |" in md
    rows = faults_table(md, "run_f")
    assert list(rows) == ["sensor_stuck", "sensor_offset", "late_drift"]
    assert rows["sensor_stuck"] == {
        "name": "sensor_stuck",
        "start_s": "6.000",
        "end_s": "9.000",
        "detected_s": "6.250",
        "reaction_s": "0.250",
    }
    assert rows["sensor_offset"]["end_s"] == "14.500" and rows["sensor_offset"]["detected_s"] == "n/a"
    assert rows["late_drift"]["start_s"] == "n/a" and rows["late_drift"]["reaction_s"] == "n/a"

    fig = build_figure([load_run(run)], "faults")
    axes = fig.axes
    assert len(axes) == N_AXES
    for ax in axes:
        assert spans(ax) == [(6.0, 9.0), (12.0, 14.5)]
        assert detections(ax) == [6.25]
        assert len(set(span_colours(ax))) == 2  # one colour per fault
        assert all(c[3] < 0.5 for c in span_colours(ax))  # pale: the curves stay readable
    assert span_colours(axes[0]) == span_colours(axes[-1])  # a fault keeps its colour on every axis
    labels = legend_labels(fig)
    for key in ("fault: sensor_stuck", "fault: sensor_offset", "fault detected"):
        assert labels.count(key) == 1
    assert not any("late_drift" in lab for lab in labels)


def test_runs_of_one_fault_schedule_share_each_faults_colour_and_legend_entry(tmp_path):
    # a condition-triggered fault starts where each run's driving meets the condition
    a = fault_run(tmp_path, "run_I", [fault("sensor_stuck", 6.0, 9.0, 6.1, when="speed_kmh < 45")], algorithm="I")
    b = fault_run(
        tmp_path,
        "run_II",
        [fault("sensor_stuck", 6.5, 9.0, None, when="speed_kmh < 45")],
        algorithm="II",
        signals=synthetic_signals(regen_nm=75.0),
    )
    write_report([a, b], tmp_path / "out")
    md = (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    assert faults_table(md, "run_I")["sensor_stuck"]["reaction_s"] == "0.100"
    assert faults_table(md, "run_II")["sensor_stuck"]["start_s"] == "6.500"
    assert faults_table(md, "run_II")["sensor_stuck"]["detected_s"] == "n/a"

    fig = build_figure([load_run(a), load_run(b)], "two")
    for ax in fig.axes:
        assert spans(ax) == [(6.0, 9.0), (6.5, 9.0)]
        assert detections(ax) == [6.1]
        assert len(set(span_colours(ax))) == 1
    assert [lab for lab in legend_labels(fig) if lab.startswith("fault:")] == ["fault: sensor_stuck"]


def test_runs_with_other_faults_are_each_shaded_and_named_with_their_run(tmp_path):
    a = fault_run(tmp_path, "run_I", [fault("sensor_stuck", 6.0, 9.0, 6.2)], algorithm="I")
    b = fault_run(tmp_path, "run_II", [fault("cmd_dropped", 10.0, 11.0, 10.05, kind="drop")], algorithm="II")
    write_report([a, b], tmp_path / "out")
    md = (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    assert list(faults_table(md, "run_I")) == ["sensor_stuck"]
    assert faults_table(md, "run_II")["cmd_dropped"]["reaction_s"] == "0.050"

    fig = build_figure([load_run(a), load_run(b)], "two")
    for ax in fig.axes:
        assert spans(ax) == [(6.0, 9.0), (10.0, 11.0)]
        assert detections(ax) == [6.2, 10.05]
        assert len(set(span_colours(ax))) == 2
    labels = legend_labels(fig)
    assert labels.count("fault: sensor_stuck (paper, yeo2002_10kw, algorithm I)") == 1
    assert labels.count("fault: cmd_dropped (paper, yeo2002_10kw, algorithm II)") == 1


def test_a_fault_still_active_at_the_end_of_the_record_is_shaded_to_its_end(tmp_path):
    row = fault("sensor_stuck", 20.0, None, None)  # not what FaultSchedule.report writes, but a hand-edited record
    run = fault_run(tmp_path, "run_end", [row])
    fig = build_figure([load_run(run)], "end")
    t_end = float(load_run(run).signals["t_s"][-1])
    assert all(spans(ax) == [(20.0, round(t_end, 9))] for ax in fig.axes)


@pytest.mark.parametrize("extra", [None, {"faults": []}], ids=["no faults key", "empty faults"])
def test_a_summary_without_faults_reports_as_before(tmp_path, extra):
    run = make_run(tmp_path, "run_old", extra=extra)
    files = write_report([run], tmp_path / "out")
    assert files[0].read_bytes()[:8] == PNG_SIGNATURE
    md = files[1].read_text(encoding="utf-8")
    assert "faults" not in md and "start_s" not in md
    assert "| run_old |" in md and "![fig_paper](fig_paper.png)" in md
    fig = build_figure([load_run(run)], "old")
    assert all(spans(ax) == [] and detections(ax) == [] for ax in fig.axes)
    assert legend_labels(fig) == ["paper, yeo2002_10kw, algorithm I"]
