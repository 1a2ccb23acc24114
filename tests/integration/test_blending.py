"""Closed-loop against open-loop blending, through the CLI on the embedded lockstep bench.

Open blending (the paper's eqs. 2-4) lowers the front pressure by the regen torque the BCU requests;
closed blending by the torque the motor reports it applied (BENCH_Motor), never more than requested.
They differ when the motor applies less than it is asked: here when the clutch opens in a hard stop
(the motor is off the wheels while the BCU still asks) and when the motor does not respond at all.

Numbers used below: the front axle gives 2 x 2.4e-3 m2 x 0.38 x 2 x 0.10 m x 1e5 Pa = 36.48 N m/bar
(eq. 3's A mu 2 r, two wheels), so a regen request T at the motor lowers the open-loop front by
dP = i N T / 36.48 bar (N = 5.763). The record is at 100 Hz (decimation 10), one row per 10 ms CAN
cycle; a row holds the state at its time and the command the plant ran the last 10 ms with, i.e. the
BCU's answer to the previous cycle. The embedded bench's CAN cycle is 10 ms, the reducing valve's lag
20 ms: an event inside one cycle is reported at the next cycle boundary, the first row that shows it,
and the BCU's answer applies from that row's time on; three valve lags (60 ms) later the front is within
5 % of the step it was asked for.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil.io.files.config import load_vehicle
from hil.io.record.writer import read_signal_arrays

ROOT = Path(__file__).resolve().parents[2]
FRONT_NM_PER_BAR = 36.48
FINAL_DRIVE = 5.763
CAN_CYCLE_S = 0.010
VALVE_LAG_S = 0.020
SETTLE_S = 3 * VALVE_LAG_S  # a first-order lag within 5 % of its step
# what separates the command from the master cylinder beyond blending: the DBC's 0.1 bar resolution of
# the command (0.05 bar rounding), three standard deviations of the sensor's 0.05 bar noise (0.15 bar)
# and the master cylinder's own change over the 10 ms a command is held (< 0.05 bar in these stops)
COMMAND_SLACK_BAR = 0.25

# A 3.7 m/s^2 stop from 60 km/h (16.67 m/s in 4.5 s), harder than the paper's 2.56 m/s^2: the CVT cannot
# shift down fast enough, so the shaft falls to idle and the clutch opens above V1 = 10 km/h, where the
# BCU's speed weight W2 = (v - 10) / 10 still asks for regen.
HARD_STOP_CSV = "time_s,speed_kmh\n0,0\n5,0\n19,60\n27,60\n31.5,0\n35,0\n"
HARD_STOP_YAML = """\
name: hard_stop_30kw
description: "3.7 m/s^2 stop of the 30 kW car: the clutch opens while the BCU still asks for regen"
schedule: hard_stop.csv
vehicle: yeo2002_30kw
algorithm: I
"""
PAPER_45_YAML = """\
name: paper_10kw_45s
description: "the paper's schedule to 45 s, the gentle stop's first half"
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
"""
MOTOR_FAULT = "motor.no_response@38..40"


class Run:
    def __init__(self, proc: subprocess.CompletedProcess, out: Path) -> None:
        self.returncode = proc.returncode
        self.output = proc.stdout + proc.stderr
        self.summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
        self.s = read_signal_arrays(out / "signals.csv")

    def rows(self, t0: float, t1: float) -> np.ndarray:
        """Rows with t0 <= t <= t1 (to within a microsecond of the 10 ms grid)."""
        t = self.s["t_s"]
        return (t >= t0 - 1e-6) & (t <= t1 + 1e-6)

    def dp_request_bar(self) -> np.ndarray:
        """eq. (3) on the requested regen: what open blending takes off the master cylinder pressure."""
        return self.s["ratio"] * FINAL_DRIVE * self.s["regen_request_nm"] / FRONT_NM_PER_BAR


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """CLI runs by (scenario, blending), each made once for the module."""
    work = tmp_path_factory.mktemp("blending")
    (work / "hard_stop.csv").write_text(HARD_STOP_CSV)
    (work / "hard_stop.yaml").write_text(HARD_STOP_YAML)
    (work / "paper_45.yaml").write_text(PAPER_45_YAML)
    done: dict[tuple[str, str], Run] = {}

    def get(scenario: str, blending: str, *extra: str) -> Run:
        key = (scenario, blending)
        if key not in done:
            out = work / f"{scenario}-{blending}"
            proc = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "hil.cli",
                    "run",
                    str(work / f"{scenario}.yaml"),
                    "--config",
                    str(ROOT / "configs/bench/embedded.yaml"),
                    "--blending",
                    blending,
                    *extra,
                    "--out",
                    str(out),
                ],
                capture_output=True,
                text=True,
                cwd=ROOT,
                timeout=600,
            )
            assert proc.returncode in (0, 1), proc.stdout + proc.stderr  # a verdict, not a setup error
            done[key] = Run(proc, out)
        return done[key]

    return get


# --- (a) the clutch opens in a hard stop --------------------------------------------------------------


def _clutch_opens(run: Run) -> int:
    """The first row of the hard stop with the shaft held at idle: the clutch is open (locked, the shaft
    turns at i N v / R >= idle; open, the plant holds it at idle exactly)."""
    idle_rpm = load_vehicle("yeo2002_30kw").plant.engine.idle_speed_rpm
    s = run.s
    held = (s["t_s"] > 27.0) & (s["speed_kmh"] > 1.0) & np.isclose(s["engine_speed_rpm"], idle_rpm, rtol=1e-12, atol=0)
    assert held.any(), "the clutch never opened in the stop"
    return int(np.flatnonzero(held)[0])


@pytest.mark.parametrize("blending", ["open", "closed"])
def test_hard_stop_opens_the_clutch_above_v1_while_regen_is_requested(runs, blending):
    run = runs("hard_stop", blending)
    s = run.s
    i = _clutch_opens(run)
    # measured 10.80 km/h at 30.51 s in both: above V1, so W2 = 0.08 and the BCU asks ~6 N m
    assert 10.0 < s["speed_kmh"][i] < 12.0
    assert s["regen_request_nm"][i] > 1.0 and s["regen_torque_nm"][i] == 0.0
    # the row before, locked, the motor gave what was asked
    assert s["regen_request_nm"][i - 1] > 1.0
    assert s["regen_torque_nm"][i - 1] == pytest.approx(s["regen_request_nm"][i - 1], abs=1e-9)


def test_hard_stop_open_blending_lowers_the_front_for_regen_that_is_not_applied(runs):
    run = runs("hard_stop", "open")
    s = run.s
    i = _clutch_opens(run)
    t_open = s["t_s"][i]
    asked = run.rows(t_open, t_open + 0.3) & (s["regen_request_nm"] > 0.0)
    # the request fades with W2 down to 10 km/h: 6.95 .. 0.15 N m over 8 rows (measured)
    assert asked.sum() >= 5
    assert np.all(s["regen_torque_nm"][asked] == 0.0)  # the motor is off the wheels
    # the command is the master cylinder less the request's equivalent (measured within 0.10 bar; dP up
    # to 1.3 bar), and the front, which follows the command from below, at least that far under it
    dp = run.dp_request_bar()[asked]
    mc, cmd, front = s["master_cylinder_bar"][asked], s["front_command_bar"][asked], s["front_bar"][asked]
    assert mc - cmd == pytest.approx(dp, abs=COMMAND_SLACK_BAR)
    assert dp[:2].min() > 1.0  # the first two: a bar and more of front friction missing
    assert np.all(mc - front >= dp - COMMAND_SLACK_BAR)
    # one cycle after the opening (the BCU has heard of it) the command is still > 1 bar below
    assert mc[1] - cmd[1] > 1.0


def test_hard_stop_closed_blending_returns_the_front_to_the_master_cylinder(runs):
    run = runs("hard_stop", "closed")
    assert run.returncode == 0, run.output
    s = run.s
    i = _clutch_opens(run)
    t_open = s["t_s"][i]
    gap0 = s["master_cylinder_bar"][i] - s["front_bar"][i]  # the regen's equivalent when it vanished
    assert gap0 > 1.5  # measured 1.92 bar
    braking = run.rows(t_open, 31.2)  # to the end of the stop, before the pedal eases at standstill
    t = s["t_s"]
    mc, cmd, front = s["master_cylinder_bar"], s["front_command_bar"], s["front_bar"]
    # within one CAN cycle the command is the master cylinder (the motor reported 0 applied)
    after_cycle = braking & (t >= t_open + CAN_CYCLE_S - 1e-6)
    assert np.all(np.abs(cmd - mc)[after_cycle] <= COMMAND_SLACK_BAR)  # measured <= 0.17 bar
    # and three valve lags later the front is within 5 % of the gap of it (at most 10 + 60 ms after the
    # clutch opened, measured 0.15 bar at +60 ms, 0.02 bar at +70 ms)
    settled = braking & (t >= t_open + SETTLE_S - 1e-6)
    assert np.all(np.abs(front - mc)[settled] <= 0.05 * gap0 + COMMAND_SLACK_BAR)
    s_ = run.summary
    assert s_["braking_deficit_s"] == 0.0 and s_["verdict"] == "pass"


def test_hard_stop_closed_blending_loses_less_braking_than_open(runs):
    # the braking missing after the clutch opens, integrated over the record's 10 ms rows (N m s):
    # closed loses the gap for the cycle it takes the BCU to hear (10 ms) and then the valve's lag closes
    # it, gap x (10 + 20 ms) x 36.48 = 2.1 N m s; open loses the request's equivalent until W2 fades it
    # (measured: closed 1.87, open 3.55 N m s). Neither outlasts the 80 ms tolerance above 5 % of the
    # 1440 N m demand (at most 68 N m = 4.8 %): braking_deficit_s is 0 for both.
    lost = {}
    for blending in ("open", "closed"):
        run = runs("hard_stop", blending)
        t_open = run.s["t_s"][_clutch_opens(run)]
        rows = run.rows(t_open, t_open + 0.3)
        lost[blending] = float(np.clip(run.s["braking_deficit_nm"][rows], 0.0, None).sum() * CAN_CYCLE_S)
        assert run.summary["braking_deficit_s"] == 0.0
    run = runs("hard_stop", "closed")
    i = _clutch_opens(run)
    gap0 = run.s["master_cylinder_bar"][i] - run.s["front_bar"][i]
    assert lost["closed"] <= 1.2 * gap0 * (CAN_CYCLE_S + VALVE_LAG_S) * FRONT_NM_PER_BAR
    assert lost["open"] >= 1.5 * lost["closed"]


# --- (b) the motor does not respond for 2 s in the gentle stop ------------------------------------------


def test_motor_fault_open_blending_loses_braking_and_fails(runs):
    run = runs("paper_45", "open", "--fault", MOTOR_FAULT)
    assert run.returncode == 1, run.output
    s_ = run.summary
    assert s_["verdict"] == "fail" and s_["braking_integrity"] == "default"
    (check,) = s_["failed_checks"]
    assert check.startswith("braking lost: ")
    # The motor applies nothing from the step at 38.0 s to the one before 40.0 s, and from the first step
    # the front is lowered for the full request: at 38 s, 18 N m x 0.66 x 5.763 / 36.48 = 1.9 bar, the
    # whole 1.93 bar master cylinder, so the front axle's half of the demand (70 of 141 N m) is lost; later
    # the request's equivalent is 3 of 3.5 bar. The engine in fuel cut makes up part of it through the
    # shaft: its drag (the 1 N m aux loss less its -9.9 N m torque) x 0.66 x 6.60 = 48 N m at the wheels at
    # 38 s, 54 N m at 40 s, so 16 % of the demand is lost at 38 s and up to 25 % later (the front's lag
    # behind the conventional one's as the pedal rises). Above 5 % all along, the episode is counted from
    # 80 ms in: 2 - 0.08 = 1.92 s (a step either end: 2 ms).
    assert s_["braking_deficit_s"] > 0.5
    assert s_["braking_deficit_s"] == pytest.approx(2.0 - 0.08, abs=0.002)
    assert s_["braking_deficit_episodes"] == 1
    assert s_["braking_deficit_max_pct"] == pytest.approx(24.6, abs=1.0)  # measured 24.6 %
    s = run.s
    fault = run.rows(38.01, 40.0)
    assert np.all(s["regen_torque_nm"][fault] == 0.0)
    assert np.all(s["regen_request_nm"][fault] > 5.0)  # the BCU cannot tell: it keeps asking (18-25 N m)
    assert np.all(s["master_cylinder_bar"][fault] > 1.0) and np.all(s["speed_kmh"][fault] > 25.0)  # braking
    # the command all along: the master cylinder less the request's equivalent, not below 0 (eq. 4)
    expected = np.maximum(0.0, s["master_cylinder_bar"] - run.dp_request_bar())
    assert s["front_command_bar"][fault] == pytest.approx(expected[fault], abs=COMMAND_SLACK_BAR)  # <= 0.19
    share = s["braking_deficit_nm"][fault] / s["braking_demand_nm"][fault]
    assert share.min() > 0.12  # measured 16-25 %


def test_motor_fault_closed_blending_keeps_braking_and_passes(runs):
    run = runs("paper_45", "closed", "--fault", MOTOR_FAULT)
    assert run.returncode == 0, run.output
    s_ = run.summary
    assert s_["verdict"] == "pass" and s_["failed_checks"] == []
    assert s_["braking_deficit_s"] == 0.0 and s_["braking_deficit_episodes"] == 0
    assert s_["braking_integrity"] == "default"
    s = run.s
    t = s["t_s"]
    fault = run.rows(38.01, 40.0)
    assert np.all(s["regen_torque_nm"][fault] == 0.0)
    assert np.all(s["regen_request_nm"][fault] > 5.0)  # the request is the same; the blending is not
    mc, cmd, front = s["master_cylinder_bar"], s["front_command_bar"], s["front_bar"]
    # 38.01 s is the first row to show the dead motor: from the next row on the command is the master
    # cylinder, from 38.01 + 0.06 s the front is within 5 % of its step (the whole 1.93 bar) of it
    assert np.all(np.abs(cmd - mc)[run.rows(38.02, 40.0)] <= COMMAND_SLACK_BAR)
    gap0 = mc[run.rows(38.0, 38.0)][0]  # the front was at 0 bar, all braking at the front was regen
    assert gap0 == pytest.approx(1.93, abs=0.05)
    assert np.all(np.abs(front - mc)[run.rows(38.01 + SETTLE_S, 40.0)] <= 0.05 * gap0 + COMMAND_SLACK_BAR)
    # the deficit while the valve catches up is large (49 % in the first row) but over within the 80 ms
    # tolerance: every row above 5 % of the demand lies in [38.0, 38.08]
    share = s["braking_deficit_nm"] / np.maximum(s["braking_demand_nm"], 1e-9)
    over = t[(share > 0.05) & run.rows(37.0, 41.0)]
    assert over.size > 0 and over.min() >= 38.0 and over.max() <= 38.0 + 0.08 + 1e-6
