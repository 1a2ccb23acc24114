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
