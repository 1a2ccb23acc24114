"""The paper's claims as regressions: broken on purpose, a claim is reported failed with its numbers.

The scenarios themselves (configs/scenarios/paper_*.yaml) are collected as test items by the plugin
(pyproject.toml: hil_scenarios); this checks that a broken claim cannot pass unnoticed.
"""

from __future__ import annotations

import re


def test_algorithm_ii_fails_algorithm_i_s_claims_with_its_numbers(bench):
    record = bench.run("paper_30kw_I", algorithm="II")
    assert not record.passed and record.summary["verdict"] == "fail"
    failed = {c["name"]: c for c in record.summary["criteria"] if c["passed"] is False}
    # algorithm II over-brakes the gentle stop: the car leaves the target by far more than 1 km/h
    assert set(failed) == {"tracks_target_in_first_braking", "speed_follows_target"}
    track = failed["tracks_target_in_first_braking"]
    assert track["value"] > 10.0 and track["bound"] == "<= 1"
    message = next(m for m in record.failures if m.startswith("tracks_target_in_first_braking"))
    measured = float(re.search(r"= ([0-9.]+) km/h", message).group(1))
    assert abs(measured - track["value"]) < 0.01 * track["value"] and "bound <= 1 km/h: FAILED" in message
    # the claims that hold under both algorithms still pass
    passed = {c["name"] for c in record.summary["criteria"] if c["passed"]}
    assert {"regen_at_most_half_max", "max_regen_in_second_braking", "no_regen_below_v1"} <= passed


# eq. (3) as printed (docs/model.md#eq-3-pressure-reduction): T_R on one caliper, dP = i N T_REG / (A mu 2r).
# The scenario's own criteria are the paper's Fig. 12d figure and the under-braking that form costs.
EQ3_LITERAL_CRITERIA = [
    {
        "name": "front_below_rear_by_regen",
        "description": "the paper's 3-5 bar (Fig. 12d): the front below the rear by eq. (3) as printed",
        "signal": "rear_bar",
        "minus": "front_bar",
        "stat": "mean",
        "when": [{"signal": "regen_torque_nm", "gt": 24.0}, {"signal": "front_bar", "gt": 0.2}],
        "min": 3.0,
        "max": 5.0,
    },
    {
        # 2 T_R of friction go for T_R of regen (T_R / eta at the wheels): the front is short of
        # T_R (2 - 1/eta) = 0.85 T_R, 25 N m x i N = 71 N m at the hard stop's mean ratio 0.58, less the
        # engine's drag in fuel cut at the wheels (41 N m): 30 N m, 3 % of its 1010 N m demand (29.0 N m
        # measured), under the bench's 5 %: the drag, which eq. (2) ignores, hides most of it
        "name": "literal_form_under_brakes",
        "description": "the literal form lowers the front by twice the regen: the car gets less than asked",
        "signal": "braking_deficit_nm",
        "stat": "mean",
        "when": [{"signal": "regen_torque_nm", "gt": 24.0}, {"signal": "front_bar", "gt": 0.2}],
        "min": 15.0,
        "max": 45.0,
    },
]


def test_eq3_as_printed_gives_the_paper_s_3_to_5_bar_and_under_brakes(bench, tmp_path):
    import yaml

    from hil.io.files.config import CONFIG_DIR

    vehicle = yaml.safe_load((CONFIG_DIR / "vehicle" / "yeo2002_10kw.yaml").read_text(encoding="utf-8"))
    vehicle["regen"]["eq3_form"] = "literal"
    path = tmp_path / "yeo2002_10kw_eq3_literal.yaml"
    path.write_text(yaml.safe_dump(vehicle, sort_keys=False), encoding="utf-8")
    record = bench.run("paper_10kw", vehicle=str(path), name="paper_10kw_eq3_literal", criteria=EQ3_LITERAL_CRITERIA)
    assert record.passed, record.failures
    crit = {c["name"]: c["value"] for c in record.summary["criteria"]}
    # 25 N m at the overdrive's 0.46-0.55: i N T_REG / 18.24 N m/bar = 3.6-4.3 bar (measured 4.55: the mean
    # takes in the CVT's lower ratios as the car slows)
    assert 3.5 < crit["front_below_rear_by_regen"] < 5.0
    # the same run with the split form is paper_10kw itself: 1.5-2.5 bar and no braking lost
    split = bench.run("paper_10kw")
    assert split.passed and split.summary["braking_deficit_max_pct"] == 0.0
    assert (
        crit["front_below_rear_by_regen"]
        > 1.8 * {c["name"]: c["value"] for c in split.summary["criteria"]}["front_below_rear_by_regen"]
    )
