"""The reference BCU's forms beyond the paper on whole runs (docs/model.md#regen-algorithm): the pressure
filter and the regen request's rate limit, and algorithm I with the driveline's efficiency and the
engine's drag. Each run is `hil-bench run` with the BCU its own process (the plugin's bench).

Numbers used below: the front axle gives k = 36.48 N m/bar (2 wheels x A mu 2r); N = 5.763; the plant's
driveline passes a torque from the wheels to the shaft over eta = 0.90 x 0.97 = 0.873, so a shaft torque
T brakes the wheels by T i N / eta; the engine's accessories take aux_loss_nm = 1 N m off the shaft. The
record has one row per 10 ms CAN cycle (decimation 10).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from hil.io.files.config import CONFIG_DIR

K = 36.48
N = 5.763
ETA = 0.90 * 0.97
AUX_NM = 1.0
STOPS = ((30.0, 53.0), (81.0, 87.5))  # the paper schedule's gentle and hard stop
RISE_PER_ROW_NM = 1.0 + 0.05  # regen_rise_nm_s 100 N m/s over a 10 ms cycle, plus the DBC's 0.05 N m step


def derived_vehicle(tmp_path: Path, name: str, **regen: object) -> str:
    """A shipped parameter set with its `regen:` keys changed, as a file (what a campaign's override makes)."""
    data = yaml.safe_load((CONFIG_DIR / "vehicle" / f"{name}.yaml").read_text(encoding="utf-8"))
    data["regen"].update(regen)
    path = tmp_path / f"{name}-{'-'.join(f'{k}_{v}' for k, v in regen.items())}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return str(path)


def step_to_step_std_nm(s: dict[str, np.ndarray]) -> float:
    """The regen request's change from one CAN cycle to the next, where it is between 0 and the 25 N m cap
    (where the pressure reading, not the cap, sets it), as a standard deviation."""
    r = s["regen_request_nm"]
    free = (r[1:] > 0.0) & (r[:-1] > 0.0) & (r[1:] < 24.9) & (r[:-1] < 24.9)
    return float(np.diff(r)[free].std())


def test_filter_takes_the_sensor_noise_out_of_the_regen_request(bench, tmp_path):
    filtered = bench.run("paper_10kw")  # the reference BCU: 30 ms filter, 100 N m/s rise
    raw = bench.run(
        "paper_10kw",
        vehicle=derived_vehicle(tmp_path, "yeo2002_10kw", pressure_filter_s=0.0, regen_rise_nm_s=None),
        name="paper_10kw_unfiltered",
    )
    before, after = step_to_step_std_nm(raw.signals), step_to_step_std_nm(filtered.signals)
    # without the filter the sensor's 0.05 bar passes at k / (i N) = 12.7 N m/bar in overdrive (0.58 N m
    # measured); the filter passes a / sqrt(2 - a) = 0.22 of the noise's change (a = 1 - exp(-10/30)), and
    # the pedal's own motion (0.16 N m with a noiseless sensor) stays: about 0.21 N m, well under half
    assert 0.45 < before < 0.75, before
    assert after < 0.5 * before, (before, after)
    for r in (raw, filtered):
        assert r.passed, r.failures
        assert r.summary["braking_deficit_episodes"] == 0 and r.summary["braking_deficit_max_pct"] == 0.0


def test_regen_leaves_at_once_and_ramps_back_with_the_front_kept(bench):
    # the paper's open blending, where the front is lowered by the request: the charge limit falls to 0 in
    # the gentle stop (38-40 s), so the regen must go, then comes back while the driver still brakes
    r = bench.run("faults/battery_full_stop", blending="open", name="battery_full_stop_open")
    s, summary = r.signals, r.summary
    assert summary["braking_deficit_episodes"] == 0 and summary["braking_deficit_max_pct"] == 0.0, summary
    t, req = s["t_s"], s["regen_request_nm"]
    assert req[(t > 37.5) & (t < 38.0)].min() > 15.0  # regen at work before the fault
    # down at once: the BCU sees the limit on BENCH_Battery (20 ms frames) and answers the next cycle
    # (up to 30 ms with the bench's 10 ms of holding the command)
    assert req[(t >= 38.05) & (t <= 40.0)].max() == 0.0
    back = (t >= 40.0) & (t <= 41.0)
    assert np.diff(req[back]).max() <= RISE_PER_ROW_NM
    # up again at 100 N m/s to the level the demand now sets (the driver eased off meanwhile: about 15 N m),
    # in level / 100 s, give or take a cycle at each end
    level = float(np.median(req[(t >= 40.5) & (t <= 41.0)]))
    assert level > 10.0
    reached = t[back][np.argmax(req[back] >= level - 1.0)] - 40.0
    assert abs(reached - (level - 1.0) / 100.0) < 0.03, (reached, level)


def front_axle(s: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the front axle got (friction, regen through the driveline, the engine's drag through it) and
    what the driver asked of it (the bench's demand less the rear's share), and that drag, at the wheels.
    The drag: the engine's negative torque (fuel cut) and, while the clutch is locked (the shaft above the
    800 r/min idle the plant holds it at when open), the accessories' 1 N m."""
    gear = s["ratio"] * N / ETA
    coasting = s["accelerator"] <= 0.0
    locked = s["engine_speed_rpm"] > 800.5
    shaft = np.where(coasting, np.maximum(0.0, -s["engine_torque_nm"]) + np.where(locked, AUX_NM, 0.0), 0.0)
    drag = shaft * gear
    got = s["front_brake_torque_nm"] + s["regen_torque_nm"] * gear + drag
    asked = s["braking_demand_nm"] - s["rear_brake_torque_nm"]
    return got, asked, drag


def stop_excess(s: dict[str, np.ndarray]) -> list[float]:
    """Per stop: the front axle's mean braking over the driver's mean front demand, less 1, over the rows
    where the driver brakes (P_m > 1 bar), the car moves and the demand is more than the drag alone."""
    got, asked, drag = front_axle(s)
    t = s["t_s"]
    out = []
    for a, b in STOPS:
        rows = (t >= a) & (t <= b) & (s["master_cylinder_bar"] > 1.0) & (s["speed_kmh"] > 1.0) & (asked > drag)
        out.append(float(got[rows].mean() / asked[rows].mean() - 1.0))
    return out


def test_driveline_form_brakes_the_front_axle_as_asked_within_3_pct(bench, tmp_path):
    paper = bench.run("paper_10kw")
    driveline = bench.run(
        "paper_10kw",
        vehicle=derived_vehicle(tmp_path, "yeo2002_10kw", front_axle_form="driveline"),
        name="paper_10kw_driveline",
    )
    # the paper's form lowers the front by i N T_REG, and the wheels get i N T_REG / eta and the engine's
    # drag on top: the front over-brakes by tens of % (measured: +60 % and +11.5 %)
    assert min(stop_excess(paper.signals)) > 0.05, stop_excess(paper.signals)
    # the driveline form: within 3 % in each stop (measured: +0.8 % and +0.5 %; the rest is the DBC's 0.1 bar
    # front request, the sensor's noise in it and the one-cycle-old ratio and speed)
    excess = stop_excess(driveline.signals)
    assert max(abs(e) for e in excess) < 0.03, excess
    # and the car got the braking asked for: the bench's integrity check counts the drag as braking the car
    # got, and no deficit above 5 % outlasts the 80 ms the BCU and the valve may take (docs/model.md)
    assert driveline.summary["braking_deficit_episodes"] == 0
    # of the paper scenario's criteria it fails only the paper's rear - front figure, which it moves on
    # purpose (the front is lowered by the drag too); the steady-pedal jerk holds with the drag faded in
    assert [f.split(":")[0] for f in driveline.failures] == ["front_below_rear_by_regen"], driveline.failures
    assert driveline.summary["speed_error_max_kmh"] < 2.0  # the driver still tracks the schedule
