"""The fault matrix (configs/scenarios/faults/): every case runs in lockstep on the embedded bench and its
safe reaction holds (its criteria); the record says when the fault began, ended and was seen."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.support.short_faults import CASES as SHORT_CASES
from tests.support.short_faults import check_reaction, short_case

ROOT = Path(__file__).resolve().parents[2]
CASES = sorted((ROOT / "configs" / "scenarios" / "faults").glob("*.yaml"))


def _cli(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hil.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def test_the_matrix_has_at_least_twenty_cases():
    assert len(CASES) >= 20


@pytest.mark.parametrize("case", CASES, ids=lambda p: p.stem)
def test_fault_case_meets_its_criteria(case: Path, tmp_path: Path) -> None:
    out = tmp_path / case.stem
    r = _cli("run", str(case), "--config", str(ROOT / "configs/bench/embedded.yaml"), "--out", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["verdict"] == "pass" and s["criteria_verdict"] == "pass"
    written = yaml.safe_load(case.read_text())["faults"]
    assert len(s["faults"]) == len(written)
    for fault, spec in zip(s["faults"], written, strict=True):  # each began and ended when its scenario says
        assert fault["start_s"] == pytest.approx(spec["at_s"], abs=1e-9)
        assert fault["end_s"] == pytest.approx(spec.get("until_s", s["duration_s"]), abs=1e-9)
        if fault["detected_s"] is not None:  # seen after it began, within the 0.2 s the matrix allows
            assert 0.0 < fault["reaction_s"] <= 0.2


@pytest.mark.parametrize("case", SHORT_CASES)
def test_the_short_form_of_a_case_reacts_as_the_socketcan_tier_expects(case: str, tmp_path: Path) -> None:
    """The reference for tests/socketcan/test_vcan_faults.py: the same short case on the embedded bench."""
    out = tmp_path / case
    r = _cli(
        "run", str(short_case(case, tmp_path)), "--config", str(ROOT / "configs/bench/embedded.yaml"), "--out", str(out)
    )
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["verdict"] == "pass" and s["criteria_verdict"] == "pass" and all(c["passed"] for c in s["criteria"])
    check_reaction(case, s, r.stdout)
    if case == "sensor_open_circuit":  # the embedded BCU's status phase is the bench's: exactly 3 cycles
        assert s["faults"][0]["reaction_s"] == pytest.approx(0.03), r.stdout


def _short(tmp_path: Path, faults: str = "") -> Path:
    path = tmp_path / "short.yaml"
    path.write_text("name: short\nschedule: paper\nduration_s: 3.0\n" + faults)
    return path


def test_faults_lists_every_kind_with_its_parameters():
    from hil.faults import KINDS

    r = _cli("faults")
    assert r.returncode == 0, r.stderr
    for target, kinds in KINDS.items():
        for kind in kinds:
            assert f"{target}.{kind} " in r.stdout
    assert "bar -250..250 bar" in r.stdout and "--fault TARGET.KIND" in r.stdout


def test_a_fault_from_the_command_line_is_injected_and_recorded(tmp_path):
    out = tmp_path / "run"
    r = _cli(
        "run",
        str(_short(tmp_path)),
        "--config",
        str(ROOT / "configs/bench/embedded.yaml"),
        "--fault",
        "pressure_sensor.open_circuit@1+0.5",
        "--out",
        str(out),
    )
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((out / "summary.json").read_text())
    (f,) = s["faults"]
    assert f["name"] == "pressure_sensor.open_circuit" and (f["start_s"], f["end_s"]) == pytest.approx((1.0, 1.5))
    assert 0.0 < f["reaction_s"] <= 0.06  # the SNA reaches the BCU in the next frame, its status within 50 ms
    assert s["bcu_failsafe_s"] == pytest.approx(0.5, abs=0.07)  # fail-safe while open, two good frames after
    assert "pressure_sensor.open_circuit: 1.000-1.500 s, detected after" in r.stdout


@pytest.mark.parametrize(
    "args, words",
    [
        (["--fault", "pressure_sensor.melt@1"], "--fault 'pressure_sensor.melt@1': faults[0]: kind: 'melt' is not a"),
        (["--fault", "open@1"], "--fault 'open@1': expected TARGET.KIND"),
        (["--fault", "pressure_sensor.stuck@5"], "at_s: 5 s is not within the run (3 s)"),
        (
            ["--fault", "pressure_sensor.stuck@1+2", "--fault", "pressure_sensor.offset:bar=1@2"],
            "two faults on the pressure_sensor at one time",
        ),
        (
            ["--config", str(ROOT / "configs/bench/vcan0.yaml"), "--fault", "can.drop:message=BENCH_Sensor@1"],
            "use --clock realtime or --bcu embedded",
        ),
    ],
)
def test_bad_faults_on_the_command_line_exit_2_before_the_run(tmp_path, args, words):
    config = [] if "--config" in args else ["--config", str(ROOT / "configs/bench/embedded.yaml")]
    r = _cli("run", str(_short(tmp_path)), *config, *args, "--out", str(tmp_path / "run"))
    assert r.returncode == 2 and words in r.stderr, r.stdout + r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "run").exists() and not (tmp_path / "run.partial").exists()


def test_a_bad_fault_in_a_scenario_names_the_file_the_index_and_the_key(tmp_path):
    path = _short(
        tmp_path,
        "faults:\n  - {target: can, kind: drop, message: BENCH_Sensor, at_s: 1}\n"
        "  - {target: can, kind: sna, message: BENCH_Vehicle, at_s: 1}\n",
    )
    r = _cli("run", str(path), "--out", str(tmp_path / "run"))
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"{path}: faults[1] (can.sna): signal: BENCH_Vehicle.ClutchLocked has no 'not available'" in r.stderr
