"""Faults as data (hil/faults.py): a scenario's faults: list and --fault, checked before the run with
errors that name the fault's index and the key."""

from __future__ import annotations

import pytest

from hil.criteria import Condition
from hil.faults import KINDS, FaultError, check_faults, fault_from_spec, parse_faults
from hil.io.files.config import bus_info
from hil.io.record.schema import COLUMNS

WHERE = "s.yaml"


def parse(*items, duration_s=None):
    return parse_faults(list(items), WHERE, COLUMNS, bus_info(), duration_s)


def test_a_timed_and_a_triggered_fault():
    a, b = parse(
        {"target": "pressure_sensor", "kind": "offset", "bar": 5, "at_s": 10, "for_s": 2},
        {
            "target": "can",
            "kind": "drop",
            "message": "BCU_BrakeCmd",
            "every": 2,
            "when": {"signal": "speed_kmh", "lt": 20},
        },
    )
    assert (a.target, a.kind, a.params, a.at_s, a.for_s, a.until_s) == (
        "pressure_sensor",
        "offset",
        {"bar": 5.0},
        10.0,
        2.0,
        None,
    )
    assert b.when == Condition("speed_kmh", "lt", 20.0) and b.params == {
        "message": "BCU_BrakeCmd",
        "every": 2,
        "probability": 1.0,
        "seed": 0,
    }
    assert b.name == "can.drop[BCU_BrakeCmd]" and a.describe()["at_s"] == 10.0


def test_every_kind_parses_with_its_required_parameters():
    for target, kinds in KINDS.items():
        for kind, (_, spec) in kinds.items():
            item = {
                "target": target,
                "kind": kind,
                "at_s": 1.0,  # each required parameter at its upper bound (a message: the sensor frame)
                **{k: "BENCH_Sensor" if p.kind is str else p.hi for k, p in spec.items() if p.default is None},
            }
            (f,) = parse(item)
            assert f.kind == kind


def test_a_signal_defaults_to_the_message_s_first():
    (f,) = parse({"target": "can", "kind": "sna", "message": "BENCH_Sensor", "at_s": 1})
    assert f.params["signal"] == "MasterCylPressure"


@pytest.mark.parametrize(
    "item, key, words",
    [
        ({"target": "brakes", "kind": "x", "at_s": 1}, "target", "is not one of pressure_sensor, reducing_valve, pump"),
        ({"target": "pressure_sensor", "kind": "melt", "at_s": 1}, "kind", "is not a pressure_sensor fault"),
        ({"target": "pressure_sensor", "kind": "offset", "at_s": 1}, "bar", "missing"),
        ({"target": "pressure_sensor", "kind": "offset", "bar": 400, "at_s": 1}, "bar", "must be within -250..250 bar"),
        ({"target": "pressure_sensor", "kind": "offset", "bar": 0, "at_s": 1}, "bar", "must not be 0"),
        ({"target": "pressure_sensor", "kind": "stuck", "bar": 1, "at_s": 1}, "bar", "unknown key"),
        ({"target": "pressure_sensor", "kind": "stuck"}, "needs exactly one start", ""),
        (
            {"target": "pressure_sensor", "kind": "stuck", "at_s": 1, "when": {"signal": "speed_kmh", "lt": 1}},
            "needs exactly one start",
            "",
        ),
        ({"target": "pressure_sensor", "kind": "stuck", "at_s": 5, "until_s": 4}, "until_s", "is not after at_s"),
        ({"target": "pressure_sensor", "kind": "stuck", "at_s": 1, "for_s": 1, "until_s": 4}, "for_s and until_s", ""),
        (
            {"target": "pressure_sensor", "kind": "stuck", "when": {"signal": "speed", "lt": 1}},
            "when.signal",
            "unknown signal 'speed'",
        ),
        ({"target": "can", "kind": "drop", "message": "NOPE", "at_s": 1}, "message", "is not a message of the DBC"),
        (
            {"target": "can", "kind": "repeat", "message": "BCU_BrakeCmd", "at_s": 1},
            "kind",
            "applies to frames the bench sends",
        ),
        (
            {"target": "can", "kind": "sna", "message": "BENCH_Vehicle", "at_s": 1},
            "signal",
            "has no 'not available' value",
        ),
        (
            {"target": "can", "kind": "drop", "message": "BENCH_Vehicle", "every": 1.5, "at_s": 1},
            "every",
            "expected a whole number",
        ),
    ],
)
def test_bad_faults_name_the_index_the_fault_and_the_key(item, key, words):
    with pytest.raises(FaultError) as e:
        parse({"target": "pressure_sensor", "kind": "stuck", "at_s": 0.0, "for_s": 0.5}, item)
    message = str(e.value)
    assert message.startswith(f"{WHERE}: faults[1]") and key in message and words in message


def test_a_start_after_the_run_and_overlapping_faults_on_one_target_are_refused():
    with pytest.raises(FaultError, match=r"faults\[0\].*at_s: 30 s is not within the run \(20 s\)"):
        parse({"target": "pressure_sensor", "kind": "stuck", "at_s": 30}, duration_s=20.0)
    with pytest.raises(FaultError, match=r"faults\[1\].*two faults on the pressure_sensor at one time.*faults\[0\]"):
        parse(
            {"target": "pressure_sensor", "kind": "stuck", "at_s": 1, "for_s": 5},
            {"target": "pressure_sensor", "kind": "offset", "bar": 2, "at_s": 3},
        )
    # one after the other, or on two messages: fine
    parse(
        {"target": "pressure_sensor", "kind": "stuck", "at_s": 1, "for_s": 2},
        {"target": "pressure_sensor", "kind": "offset", "bar": 2, "at_s": 3},
        {"target": "can", "kind": "drop", "message": "BENCH_Vehicle", "at_s": 1},
        {"target": "can", "kind": "drop", "message": "BENCH_Battery", "at_s": 1},
    )


def test_a_triggered_fault_may_start_any_time_so_it_conflicts_with_any_other_on_its_target():
    faults = parse({"target": "pressure_sensor", "kind": "stuck", "at_s": 50, "for_s": 1})
    late = parse({"target": "pressure_sensor", "kind": "open_circuit", "when": {"signal": "speed_kmh", "gt": 30}})
    with pytest.raises(FaultError, match="two faults on the pressure_sensor"):
        check_faults(faults + late, WHERE, None)


@pytest.mark.parametrize(
    "spec, expected",
    [
        (
            "pressure_sensor.open_circuit@30+2",
            {"target": "pressure_sensor", "kind": "open_circuit", "at_s": 30, "for_s": 2},
        ),
        (
            "pressure_sensor.offset:bar=-5.5@10",
            {"target": "pressure_sensor", "kind": "offset", "bar": -5.5, "at_s": 10},
        ),
        (
            "can.drop:message=BCU_BrakeCmd,every=2@20..25.5",
            {"target": "can", "kind": "drop", "message": "BCU_BrakeCmd", "every": 2, "at_s": 20, "until_s": 25.5},
        ),
        (
            "pressure_sensor.stuck@speed_kmh<20+1.5",
            {"target": "pressure_sensor", "kind": "stuck", "when": {"signal": "speed_kmh", "lt": 20}, "for_s": 1.5},
        ),
    ],
)
def test_the_command_line_grammar(spec, expected):
    assert fault_from_spec(spec) == expected
    parse_faults([fault_from_spec(spec)], "--fault", COLUMNS, bus_info())  # and it is a valid fault


@pytest.mark.parametrize("spec", ["pressure_sensor.stuck", "stuck@1", "pressure_sensor.offset:bar@1", "a.b@"])
def test_a_spec_off_the_grammar_names_the_option(spec):
    with pytest.raises(FaultError, match=r"--fault .*expected|KEY=VALUE"):
        fault_from_spec(spec)
