"""Short forms of fault-matrix cases (configs/scenarios/faults/) for benches too slow for the 45 s original:
the same fault, kind and criteria on a 13 s schedule that brakes from 35 km/h at the paper's gentle
0.6 m/s^2, with the fault and every criterion window moved to the same moment of that stop (2 s into
braking, about 31 km/h, where the 10 kW car regenerates). The SocketCAN tier runs these in a software-
emulated guest; tests/integration/test_fault_matrix.py runs them on the embedded bench as the reference."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
FAULTS = ROOT / "configs" / "scenarios" / "faults"
CASES = ("sensor_open_circuit", "cmd_dropped")  # a sensor fault (BCU side) and a CAN fault (bench side)
BRAKE_S = 8.0  # the short schedule's stop begins here
FAULT_S = 38.0  # where the matrix cases put their fault: 8 s into the paper schedule's gentle stop (33 km/h)
SHIFT_S = FAULT_S - (BRAKE_S + 2.0)  # every time of a case moves this much earlier
DURATION_S = 13.0
KNOTS = ((0.0, 0.0), (1.0, 0.0), (6.0, 35.0), (BRAKE_S, 35.0), (BRAKE_S + 35.0 / 3.6 / 0.6, 0.0))  # s, km/h


def _shifted(item: dict[str, Any]) -> dict[str, Any]:
    item = dict(item)
    for key in ("at_s", "until_s"):
        if key in item:
            item[key] = round(item[key] - SHIFT_S, 9)
    if "window_s" in item:
        item["window_s"] = [round(t - SHIFT_S, 9) for t in item["window_s"]]
    return item


def short_case(case: str, where: Path) -> Path:
    """The matrix case `case` in its short form, written with its schedule into the directory `where`."""
    data = yaml.safe_load((FAULTS / f"{case}.yaml").read_text())
    assert data["schedule"] == "paper" and data["faults"][0]["at_s"] == FAULT_S, f"{case} is no longer what this moves"
    schedule = where / "short_stop.csv"
    step_s = 0.5
    rows = ["time_s,speed_mps"]
    t = 0.0
    while t <= DURATION_S + 1e-9:  # piecewise linear between the knots, sampled every step_s
        for (t0, v0), (t1, v1) in zip(KNOTS, KNOTS[1:]):
            if t0 <= t <= t1:
                v = v0 + (v1 - v0) * (t - t0) / (t1 - t0)
                break
        rows.append(f"{t:g},{v / 3.6:.6f}")
        t += step_s
    schedule.write_text("\n".join(rows) + "\n")
    data.update(
        name=f"{case}_short",
        schedule=schedule.name,
        duration_s=DURATION_S,
        faults=[_shifted(f) for f in data["faults"]],
        criteria=[_shifted(c) for c in data["criteria"]],
    )
    path = where / f"{case}_short.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def check_reaction(case: str, s: dict[str, Any], why: str) -> None:
    """The reaction of a short case, from its summary `s`, as every bench must show it (lockstep makes it
    the same figures whatever carries the frames); `why` is shown when it is not."""
    (fault,) = s["faults"]
    assert fault["start_s"] == pytest.approx(FAULT_S - SHIFT_S, abs=1e-9), why
    assert fault["end_s"] == pytest.approx(FAULT_S + 2.0 - SHIFT_S, abs=1e-9), why
    assert fault["detected_s"] is not None, why
    assert fault["reaction_s"] == pytest.approx(fault["detected_s"] - fault["start_s"], abs=1e-9), why
    assert s["fault_reaction_max_s"] == pytest.approx(fault["reaction_s"], abs=1e-9), why
    assert s["braking_deficit_s"] == 0.0 and s["e2e_errors"] == 0, why
    if case == "sensor_open_circuit":
        # SNA on BENCH_Sensor from the next frame: the BCU goes fail-safe (friction only) and says so in
        # BCU_Status within 3 cycles, for as long as the wire is open and not after; the bench's side of
        # the bus stays clean (the BCU keeps commanding, nothing times out)
        # the bench sees it in the next BCU_Status (every 5th BCU cycle): 0.03 s on the embedded bench; a
        # spawned BCU counts its status cycles from its own start, handshake included, so its phase, and the
        # reaction, fall anywhere within one status period after the BCU's decision (+0.01 s)
        assert fault["name"] == "pressure_sensor.open_circuit", why
        assert 0.01 - 1e-9 <= fault["reaction_s"] <= 0.01 + 0.05 + 1e-9, why
        assert s["bcu_fault_episodes"] == 1 and s["bcu_failsafe_s"] == pytest.approx(2.0, abs=0.07), why
        assert s["bcu_timeouts"] == 0 and s["valve_fallbacks"] == 0 and s["fault_hits"] == {}, why
        assert s["can_frames_dropped"] == 0, why
    elif case == "cmd_dropped":
        # every BCU_BrakeCmd the bus delivers for 2 s dropped at the bench (200 of a 10 ms frame): its
        # supervision times the command out after timeout_cycles x 10 ms and the valve falls back to
        # passing the master cylinder through, once; the BCU itself sees nothing wrong
        assert fault["name"] == "can.drop[BCU_BrakeCmd]" and fault["reaction_s"] == pytest.approx(0.05), why
        assert s["fault_hits"] == {"rx:BCU_BrakeCmd:drop": 200}, why
        assert s["bcu_timeouts"] == 1 and s["valve_fallbacks"] == 1, why
        assert s["bcu_failsafe_s"] == 0.0 and s["bcu_fault_episodes"] == 0, why
    else:
        raise AssertionError(f"no reaction written down for {case}")
