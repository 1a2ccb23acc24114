"""Scenario criteria: every stat, selection and bound measured on signals with known values, compares between
runs, and every malformed criterion a CriteriaError naming the file, the index and the name."""

import json
import math

import numpy as np
import pytest
import yaml

from hil.criteria import CriteriaError, RunData, evaluate, parse_criteria, report, unit_of, verdict
from hil.io.record.schema import COLUMNS

SUMMARY_KEYS = (
    "duration_s",
    "distance_km",
    "regen_energy_wh",
    "soc_start",
    "soc_end",
    "speed_error_max_kmh",
    "can_tx",
    "verdict",
)
WHERE = "paper.yaml"

# 1000 samples over one 10 s period (endpoint excluded), so the sine's rms is exactly A/sqrt(2)
T = np.arange(1000) * 0.01
SIGNALS = {
    "t_s": T,
    "speed_kmh": 2.0 * T,  # a ramp: first 0, last 19.98, mean 9.99
    "target_speed_kmh": 2.0 * T - 0.5,  # speed minus target is 0.5 everywhere
    "regen_torque_nm": 3.0 * np.sin(2 * np.pi * T / 10),  # max 3 at t = 2.5, min -3 at t = 7.5
    "valve_active": ((T >= 4.0) & (T < 6.0)).astype(float),  # on for 200 samples, 2 s
    "front_bar": np.full(T.size, 10.0),
    "rear_bar": 10.0 + T,
}
SUMMARY = {
    "duration_s": 10.0,
    "soc_start": 60.0,
    "soc_end": 61.2,
    "regen_energy_wh": 12.5,
    "can_tx": 4000,
    "distance_km": 0.1,
    "speed_error_max_kmh": 0.8,
    "verdict": "pass",
}


def parse(*items: dict) -> tuple:
    return parse_criteria(list(items), WHERE, COLUMNS, SUMMARY_KEYS)


def measure(run_signals=SIGNALS, run_summary=SUMMARY, **item):
    """The one result of one criterion (a wide bound unless the item gives one)."""
    if not {"min", "max", "compare"} & item.keys():
        item["max"] = 1e9
    (r,) = evaluate(parse({"name": "c", **item}), run_signals, run_summary)
    return r


# ---------------------------------------------------------------- statistics


@pytest.mark.parametrize(
    ("signal", "stat", "expected"),
    [
        ("regen_torque_nm", "max", 3.0),
        ("regen_torque_nm", "min", -3.0),
        ("regen_torque_nm", "mean", 0.0),
        ("regen_torque_nm", "rms", 3.0 / math.sqrt(2)),
        ("regen_torque_nm", "absmax", 3.0),
        ("speed_kmh", "first", 0.0),
        ("speed_kmh", "last", 19.98),
        ("speed_kmh", "change", 19.98),
        ("speed_kmh", "mean", 9.99),
        ("speed_kmh", "rms", math.sqrt(4 * np.mean(T**2))),
    ],
)
def test_each_stat_measures_the_known_value(signal, stat, expected):
    r = measure(signal=signal, stat=stat)
    assert r.passed is True
    assert r.value == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_absmax_is_the_largest_magnitude_even_when_negative():
    r = measure(signal="regen_torque_nm", stat="absmax", window_s=[5.0, 10.0])
    assert r.value == pytest.approx(3.0, abs=1e-12)
    assert measure(signal="regen_torque_nm", stat="max", window_s=[5.0, 10.0]).value == pytest.approx(0.0, abs=1e-12)


def test_duration_and_fraction_count_where_the_condition_holds():
    when = [{"signal": "valve_active", "gt": 0.5}]
    assert measure(signal="valve_active", stat="duration_s", when=when).value == pytest.approx(2.0, rel=1e-9)
    assert measure(signal="valve_active", stat="fraction", when=when).value == pytest.approx(0.2, abs=1e-15)
    # within a window the fraction is of the window's samples: 100 of the 200 in [3, 4.99] are active
    r = measure(signal="valve_active", stat="fraction", when=when, window_s=[3.0, 4.99])
    assert r.value == pytest.approx(0.5, abs=1e-15)


def test_duration_and_fraction_are_zero_when_the_condition_never_holds():
    when = [{"signal": "speed_kmh", "gt": 100}]
    assert measure(signal="speed_kmh", stat="duration_s", when=when).value == 0.0
    assert measure(signal="speed_kmh", stat="fraction", when=when).value == 0.0


def test_duration_uses_the_median_sample_spacing():
    t = np.array([0.0, 0.1, 0.2, 0.3, 5.0])  # one gap must not inflate every sample's share
    sig = {"t_s": t, "pump_on": np.array([1.0, 1.0, 1.0, 0.0, 1.0])}
    r = measure(run_signals=sig, signal="pump_on", stat="duration_s", when=[{"signal": "pump_on", "ge": 1}])
    assert r.value == pytest.approx(0.4, rel=1e-12)


# ---------------------------------------------------------------- selection and difference


def test_window_is_inclusive_on_both_ends():
    r = measure(signal="speed_kmh", stat="first", window_s=[2.0, 3.0])
    assert r.value == pytest.approx(4.0, abs=1e-12)
    assert measure(signal="speed_kmh", stat="last", window_s=[2.0, 3.0]).value == pytest.approx(6.0, abs=1e-12)
    assert measure(signal="t_s", stat="first", window_s=[0.5, 0.5]).value == pytest.approx(0.5)


def test_when_conditions_are_anded_with_each_comparison():
    cases = {("gt", 10.0): 10.02, ("ge", 10.0): 10.0}
    for (rel, x), first in cases.items():
        assert measure(signal="speed_kmh", stat="first", when=[{"signal": "speed_kmh", rel: x}]).value == pytest.approx(
            first, abs=1e-12
        )
    assert measure(signal="speed_kmh", stat="last", when=[{"signal": "speed_kmh", "lt": 4.0}]).value == pytest.approx(
        3.98, abs=1e-12
    )
    assert measure(signal="speed_kmh", stat="last", when=[{"signal": "speed_kmh", "le": 4.0}]).value == pytest.approx(
        4.0, abs=1e-12
    )
    both = [{"signal": "regen_torque_nm", "gt": 1e-3}, {"signal": "speed_kmh", "ge": 6.0}]  # t in [3, 4.99]
    r = measure(signal="t_s", stat="change", when=both)
    assert r.value == pytest.approx(1.99, abs=1e-9)


def test_minus_is_the_difference_signal():
    assert measure(signal="speed_kmh", minus="target_speed_kmh", stat="absmax").value == pytest.approx(0.5)
    r = measure(signal="rear_bar", minus="front_bar", stat="max", window_s=[0, 2])
    assert r.value == pytest.approx(2.0, abs=1e-12)
    assert "max rear_bar - front_bar in t [0, 2] s = 2 bar" in r.message


def test_an_empty_selection_fails_with_no_samples_selected():
    for extra in ({"window_s": [20, 30]}, {"when": [{"signal": "speed_kmh", "lt": -1}]}):
        r = measure(signal="speed_kmh", stat="max", **extra)
        assert r.passed is False and r.value is None
        assert "no samples selected" in r.message and r.message.endswith("FAILED")
    r = measure(signal="valve_active", stat="fraction", window_s=[20, 30], when=[{"signal": "valve_active", "gt": 0}])
    assert r.passed is False and "no samples selected" in r.message


def test_lists_from_read_signals_are_accepted():
    sig = {k: list(v) for k, v in SIGNALS.items()}
    assert measure(run_signals=sig, signal="regen_torque_nm", stat="max").value == pytest.approx(3.0)


def test_nan_in_the_selected_samples_fails_without_a_nan_value():
    sig = {**SIGNALS, "speed_kmh": np.where(T > 5, np.nan, 2 * T)}
    r = measure(run_signals=sig, signal="speed_kmh", stat="mean")
    assert r.passed is False and r.value is None
    assert measure(run_signals=sig, signal="speed_kmh", stat="max", window_s=[0, 5]).passed is True


def test_a_signal_or_summary_value_missing_after_the_run_fails_not_raises():
    r = measure(run_signals={"t_s": T}, signal="speed_kmh", stat="max")
    assert r.passed is False and "speed_kmh not recorded" in r.message
    r = measure(run_summary={}, summary="soc_end", min=0)
    assert r.passed is False and r.value is None
    assert measure(summary="verdict", min=0).passed is False  # a string is not a value


# ---------------------------------------------------------------- bounds and messages


def test_bounds_are_inclusive_and_can_fail():
    assert measure(signal="regen_torque_nm", stat="max", max=3.0).passed is True
    assert measure(signal="regen_torque_nm", stat="max", max=2.999).passed is False
    assert measure(signal="regen_torque_nm", stat="max", min=3.0).passed is True
    assert measure(signal="regen_torque_nm", stat="max", min=3.001).passed is False
    assert measure(summary="soc_end", min=61.2, max=61.2).passed is True
    assert measure(summary="soc_end", min=61.3, max=70).passed is False


def test_message_names_the_criterion_the_value_with_units_and_the_bound():
    (r,) = evaluate(
        parse({"name": "regen_half_max", "signal": "regen_torque_nm", "stat": "max", "max": 2.5}), SIGNALS, SUMMARY
    )
    assert r.message == "regen_half_max: max regen_torque_nm = 3 N m, bound <= 2.5 N m: FAILED"
    assert (r.bound, r.unit, r.passed) == ("<= 2.5", "N m", False)
    r = measure(summary="regen_energy_wh", min=3, max=15)
    assert r.message == "c: regen_energy_wh = 12.5 Wh, bound in [3, 15] Wh: passed"
    r = measure(signal="valve_active", stat="duration_s", when=[{"signal": "valve_active", "gt": 0.5}], min=1)
    assert r.message == "c: duration_s of valve_active where valve_active > 0.5 = 2 s, bound >= 1 s: passed"
    assert measure(summary="soc_end", min=0).message == "c: soc_end = 61.2, bound >= 0: passed"


def test_units_come_from_the_name_suffix():
    assert [
        unit_of(n)
        for n in (
            "speed_kmh",
            "front_bar",
            "regen_torque_nm",
            "t_s",
            "soc_pct",
            "soc_end",
            "pump_on",
            "battery_power_w",
        )
    ] == ["km/h", "bar", "N m", "s", "%", "", "", "W"]


# ---------------------------------------------------------------- comparing two runs


def _other(soc_end: float) -> RunData:
    return RunData({**SIGNALS, "regen_torque_nm": SIGNALS["regen_torque_nm"] * 2}, {**SUMMARY, "soc_end": soc_end})


def test_compare_passes_and_fails_against_the_other_run():
    crit = parse({"name": "soc_higher", "summary": "soc_end", "compare": {"run": "paper_30kw_I", "relation": "gt"}})
    (r,) = evaluate(crit, SIGNALS, SUMMARY, {"paper_30kw_I": _other(61.0)})
    assert r.passed is True and r.bound == "> paper_30kw_I's 61"
    (r,) = evaluate(crit, SIGNALS, SUMMARY, {"paper_30kw_I": _other(61.2)})
    assert r.passed is False and r.message == "soc_higher: soc_end = 61.2, bound > paper_30kw_I's 61.2: FAILED"
    ge = parse({"name": "x", "summary": "soc_end", "compare": {"run": "r", "relation": "ge"}})
    assert evaluate(ge, SIGNALS, SUMMARY, {"r": _other(61.2)})[0].passed is True


def test_compare_margin_and_signal_subject():
    crit = parse(
        {
            "name": "less_regen",
            "signal": "regen_torque_nm",
            "stat": "max",
            "compare": {"run": "II", "relation": "lt", "margin": -2.5},
        }
    )
    (r,) = evaluate(crit, SIGNALS, SUMMARY, {"II": _other(0)})  # 3 < 6 - 2.5
    assert r.passed is True and r.bound == "< II's 6 - 2.5"
    assert "bound < II's 6 - 2.5 N m: passed" in r.message
    crit = parse(
        {
            "name": "x",
            "signal": "regen_torque_nm",
            "stat": "max",
            "compare": {"run": "II", "relation": "le", "margin": -3.5},
        }
    )
    assert evaluate(crit, SIGNALS, SUMMARY, {"II": _other(0)})[0].passed is False  # 3 <= 2.5 is false


def test_compare_without_the_other_run_is_not_evaluated_and_does_not_fail():
    crit = parse(
        {"name": "soc_higher", "summary": "soc_end", "compare": {"run": "paper_30kw_I", "relation": "gt"}},
        {"name": "bad", "summary": "soc_end", "max": 50},
    )
    results = evaluate(crit, SIGNALS, SUMMARY, {"other": _other(0)})
    assert results[0].passed is None and results[0].value == pytest.approx(61.2)
    assert results[0].message.endswith("not evaluated, needs run paper_30kw_I")
    assert verdict(results[:1]) == "pass" and verdict(results) == "fail" and verdict(()) == "pass"
    assert report(results)["criteria_not_evaluated"] == ["soc_higher"]


def test_compare_fails_when_either_run_has_no_value():
    crit = parse({"name": "x", "summary": "soc_end", "compare": {"run": "r", "relation": "gt"}})
    (r,) = evaluate(crit, SIGNALS, SUMMARY, {"r": RunData({}, {})})
    assert r.passed is False and "r: summary has no number" in r.message
    # an empty selection here fails even before the other run exists
    crit = parse(
        {
            "name": "y",
            "signal": "speed_kmh",
            "stat": "max",
            "window_s": [50, 60],
            "compare": {"run": "r", "relation": "gt"},
        }
    )
    (r,) = evaluate(crit, SIGNALS, SUMMARY)
    assert (
        r.passed is False
        and r.message == "y: max speed_kmh in t [50, 60] s: no samples selected, bound > r's value km/h: FAILED"
    )
    assert evaluate(crit, SIGNALS, SUMMARY, {"r": _other(0)})[0].passed is False


def test_large_values_are_printed_without_exponent():
    assert measure(summary="can_tx", min=5000).message == "c: can_tx = 4000, bound >= 5000: FAILED"
    r = measure(run_summary={**SUMMARY, "can_tx": 123456}, summary="can_tx", min=5000)
    assert r.message == "c: can_tx = 123456, bound >= 5000: passed" and r.value == 123456.0


# ---------------------------------------------------------------- summary.json


def test_as_dict_is_json_safe_and_round_trips():
    crit = parse(
        {
            "name": "a",
            "description": "regen at most half the motor's torque",
            "signal": "regen_torque_nm",
            "stat": "max",
            "max": 2.5,
        },
        {"name": "b", "signal": "speed_kmh", "stat": "max", "window_s": [50, 60], "max": 1},
        {"name": "c", "summary": "soc_end", "compare": {"run": "I", "relation": "gt"}},
    )
    sig = {**SIGNALS, "regen_torque_nm": np.where(T > 9, np.nan, SIGNALS["regen_torque_nm"])}
    results = evaluate(crit, sig, SUMMARY)
    text = json.dumps(report(results), allow_nan=False)
    back = json.loads(text)
    assert back["criteria_verdict"] == "fail"
    assert back["criteria"] == [r.as_dict() for r in results]
    assert [c["passed"] for c in back["criteria"]] == [False, False, None]
    assert back["criteria"][0]["value"] is None and back["criteria"][1]["value"] is None
    assert back["criteria"][0]["description"] == "regen at most half the motor's torque"


# ---------------------------------------------------------------- parsing


def test_none_and_empty_list_give_no_criteria():
    assert parse_criteria(None, WHERE, COLUMNS, SUMMARY_KEYS) == ()
    assert parse_criteria([], WHERE, COLUMNS, SUMMARY_KEYS) == ()


def test_a_yaml_list_with_every_kind_parses():
    text = """
- name: regen_half_max
  description: the BCU never asks for more than half the motor's maximum torque (Fig. 4)
  signal: regen_torque_nm
  stat: max
  max: 25
- name: rear_over_front
  signal: rear_bar
  minus: front_bar
  stat: min
  window_s: [10, 40.5]
  when: [{signal: speed_kmh, gt: 5}, {signal: brake_pedal_force_n, ge: 10}]
  min: 0
- name: valve_share
  signal: valve_active
  stat: fraction
  when: [{signal: valve_active, gt: 0.5}]
  min: 0.1
  max: 0.9
- name: soc_higher_than_I
  summary: soc_end
  compare: {run: paper_30kw_I, relation: gt, margin: 0.1}
"""
    crits = parse_criteria(yaml.safe_load(text), WHERE, COLUMNS, SUMMARY_KEYS)
    assert [c.name for c in crits] == ["regen_half_max", "rear_over_front", "valve_share", "soc_higher_than_I"]
    assert crits[1].window_s == (10.0, 40.5) and crits[1].when[1].relation == "ge"
    assert crits[3].compare.margin == pytest.approx(0.1) and crits[0].max == 25.0
    with pytest.raises(AttributeError):
        crits[0].max = 1  # frozen


GOOD = {"name": "bad_one", "signal": "speed_kmh", "stat": "max", "max": 3}


def _edit(**changes):
    item = {**GOOD, **changes}
    return {k: v for k, v in item.items() if v is not ...}  # ... removes a key


@pytest.mark.parametrize(
    ("item", "fragment"),
    [
        (_edit(colour="red"), "unknown key 'colour'"),
        (_edit(signal="soc"), "unknown signal 'soc' (did you mean soc_pct?)"),
        (_edit(signal="nope"), "unknown signal 'nope' (known: accelerator, accumulator_bar,"),
        (_edit(signal=..., summary="soc"), "unknown summary key 'soc'"),
        (_edit(signal=...), "needs exactly one subject"),
        (_edit(summary="soc_end"), "needs exactly one subject"),
        (_edit(signal=..., summary="soc_end", stat="max"), "stat: applies to signal criteria only"),
        (_edit(signal=..., summary="soc_end", stat=..., window_s=[0, 1]), "window_s: applies to signal criteria only"),
        (_edit(stat=...), "stat: expected one of max, min, mean, rms, absmax, first, last, change, duration_s"),
        (_edit(stat="median"), "stat: expected one of"),
        (_edit(minus="sosc"), "minus: unknown signal 'sosc'"),
        (_edit(minus="front_bar"), "minus: front_bar is not in the unit of speed_kmh"),
        (_edit(max=...), "needs a bound"),
        (_edit(max="3"), "max: expected a number, got str '3'"),
        (_edit(max=True), "max: expected a number"),
        (_edit(max=float("nan")), "max: must be finite"),
        (_edit(min=float("inf")), "min: must be finite"),
        (_edit(min=4), "min 4 is above max 3"),
        (_edit(max=..., compare={"run": "I", "relation": "gt"}, min=1), "compare and min/max are mutually exclusive"),
        (_edit(max=..., compare={"run": "I"}), "compare: missing key 'relation'"),
        (_edit(max=..., compare={"relation": "gt"}), "compare: missing key 'run'"),
        (_edit(max=..., compare={"run": "I", "relation": ">"}), "compare.relation: expected one of gt, ge, lt, le"),
        (_edit(max=..., compare={"run": "I", "relation": ["gt"]}), "compare.relation: expected one of"),
        (_edit(stat=["max"]), "stat: expected one of"),
        (_edit(max=..., compare={"run": "I", "relation": "gt", "by": 1}), "compare: unknown key 'by'"),
        (_edit(max=..., compare={"run": "I", "relation": "gt", "margin": float("nan")}), "compare.margin: must be"),
        (_edit(max=..., compare={"run": 3, "relation": "gt"}), "compare.run: expected a run name"),
        (_edit(max=..., compare="I"), "compare: expected {run: NAME"),
        (_edit(window_s=[5]), "window_s: expected [t0, t1]"),
        (_edit(window_s="0-5"), "window_s: expected [t0, t1]"),
        (_edit(window_s=[5, 1]), "window_s: t0 5 is after t1 1"),
        (_edit(window_s=[0, float("nan")]), "window_s[1]: must be finite"),
        (_edit(when=[]), "when: expected a non-empty list"),
        (_edit(when={"signal": "speed_kmh", "gt": 1}), "when: expected a non-empty list"),
        (_edit(when=["speed_kmh > 1"]), "when[0]: expected {signal: NAME"),
        (_edit(when=[{"signal": "speed_kmh", "gt": 1}, {"signal": "speed_kmh"}]), "when[1]: needs exactly one of"),
        (
            _edit(when=[{"signal": "speed_kmh", "gt": 1, "lt": 5}]),
            "when[0]: needs exactly one of gt, ge, lt, le, got gt,",
        ),
        (_edit(when=[{"signal": "speed_kmh", "eq": 1}]), "when[0]: unknown key 'eq'"),
        (_edit(when=[{"gt": 1}]), "when[0]: missing key 'signal'"),
        (_edit(when=[{"signal": "spd", "gt": 1}]), "when[0].signal: unknown signal 'spd'"),
        (_edit(when=[{"signal": "speed_kmh", "gt": "1"}]), "when[0].gt: expected a number"),
        (_edit(when=[{"signal": "speed_kmh", "gt": float("nan")}]), "when[0].gt: must be finite"),
        (_edit(stat="duration_s"), "stat duration_s needs a `when` condition"),
        (
            _edit(stat="fraction", minus="target_speed_kmh", when=[{"signal": "speed_kmh", "gt": 1}]),
            "minus: has no effect with stat fraction",
        ),
        (_edit(description=5), "description: expected a non-empty string"),
    ],
)
def test_malformed_criterion_names_file_index_and_name(item, fragment):
    with pytest.raises(CriteriaError) as e:
        parse(GOOD | {"name": "fine"}, item)
    message = str(e.value)
    assert message.startswith("paper.yaml: criteria[1] (bad_one): "), message
    assert fragment in message, message
    assert isinstance(e.value, ValueError)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"name": "x"}, "paper.yaml: criteria: expected a list of mappings, got a mapping"),
        ([GOOD, "max speed < 3"], "paper.yaml: criteria[1]: expected a mapping, got str 'max speed < 3'"),
        ([GOOD, {"signal": "speed_kmh", "stat": "max", "max": 3}], "paper.yaml: criteria[1]: missing key 'name'"),
        ([GOOD, {**GOOD, "name": 7}], "paper.yaml: criteria[1]: name: expected a non-empty string, got int 7"),
        ([GOOD, {**GOOD, "name": None}], "paper.yaml: criteria[1]: name: expected a non-empty string, got NoneType"),
        ([GOOD, GOOD], "paper.yaml: criteria[1] (bad_one): name already used by criteria[0]"),
    ],
)
def test_malformed_list_or_names(data, message):
    with pytest.raises(CriteriaError) as e:
        parse_criteria(data, WHERE, COLUMNS, SUMMARY_KEYS)
    assert str(e.value).startswith(message), str(e.value)


def test_time_signal_needed_for_windows_and_durations():
    with pytest.raises(CriteriaError, match=r"criteria\[0\] \(w\): needs the time signal 't_s'"):
        parse_criteria(
            [{"name": "w", "signal": "x_kmh", "stat": "max", "window_s": [0, 1], "max": 1}], WHERE, ["x_kmh"], ()
        )
    assert parse_criteria([{"name": "w", "signal": "x_kmh", "stat": "max", "max": 1}], WHERE, ["x_kmh"], ())
