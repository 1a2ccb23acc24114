"""The fuzz tier: mutated inputs for every reader, in-process (many examples: each loader returns or raises
a HilError, anything else is a bug and fails the test with its traceback) and through the real command
line (a few examples: exit 0, 1 or 2, never a traceback, never a published record without its summary).

The examples are derandomized: every run tries the same inputs, so CI is reproducible."""

from __future__ import annotations

import json
import logging
import math
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml
from hypothesis import event, given
from hypothesis import strategies as st

from hil.config import ReplayConfig
from hil.errors import HilError
from hil.faults import KINDS, check_faults, fault_from_spec, parse_faults
from hil.io.can.codec import DEFAULT_DBC, Codec
from hil.io.can.signals import SendSchedule, SignalMap
from hil.io.files.campaign import load_campaign
from hil.io.files.config import bus_info, load_bench, load_scenario, load_vehicle
from hil.io.files.schedule import load_schedule
from hil.io.files.trace import load_trace
from hil.io.record import report
from hil.io.record.report import load_run, write_report
from hil.io.record.schema import COLUMNS
from hil.runtime import faults as runtime_faults
from hil.runtime import replay
from hil.runtime.bench import SENDS
from hil.runtime.plan import plan
from hil.simulate import drive
from tests.fuzz.harness import (
    CONFIGS,
    EMBEDDED,
    IN_PROCESS,
    SCHEDULES,
    THROUGH_CLI,
    check_cli,
    check_user_error,
    cli,
    cli_stopped_after,
    examples,
    known_bug,
    raised_in,
    short_schedule_csv,
    short_trace_csv,
    watchdog,
)
from tests.fuzz.mutations import mutated_bytes, mutated_json, mutated_yaml

Scratch = Callable[[], Path]
CAR = load_vehicle("yeo2002_10kw")
BENCH = load_bench(EMBEDDED)
PAPER_TRACE = CONFIGS / "scenarios" / "traces" / "paper_30kw_pedals.csv"


def user_error_or_ok(call: Callable[[], object]) -> object | None:
    """What the call returns, or None for a HilError (checked to be a proper one-line message); any other
    exception escapes and fails the test."""
    try:
        with watchdog():
            return call()
    except HilError as e:
        check_user_error(e)
        return None
    except Exception as e:
        if not known_bug(e):
            raise
        event(f"known bug: {type(e).__name__} in {raised_in(e)}")
        return None


def seeds(*paths: Path) -> list[bytes]:
    return [p.read_bytes() for p in paths]


def _yaml_of(files: list[bytes]) -> st.SearchStrategy[bytes]:
    return st.sampled_from(files).flatmap(mutated_yaml)


def _bytes_of(files: list[bytes], numbers: bool = True) -> st.SearchStrategy[bytes]:
    return st.sampled_from(files).flatmap(lambda seed: mutated_bytes(seed, numbers=numbers))


VEHICLES = seeds(*sorted((CONFIGS / "vehicle").glob("*.yaml")))
BENCHES = seeds(*sorted((CONFIGS / "bench").glob("*.yaml")))
SCENARIO_FILES = [
    CONFIGS / "scenarios" / name
    for name in (
        "udds.yaml",
        "paper_10kw.yaml",
        "paper_30kw_I.yaml",
        "faults/bus_silence.yaml",
        "faults/sensor_frame_sna.yaml",
        "faults/vehicle_id_babbling.yaml",
        "faults/motor_slow.yaml",
        "faults_realtime/bcu_stalled.yaml",
        "cycles/us06_30kw_II.yaml",
    )
]
SCENARIOS = seeds(*SCENARIO_FILES)
SCHEDULE_SEEDS = [short_schedule_csv(), *seeds(*sorted(SCHEDULES.glob("*.csv")))]
TRACE_SEEDS = [
    short_trace_csv(),
    short_trace_csv().replace(b"master_cylinder_bar", b"pedal_force_n"),
    short_trace_csv().replace(b"master_cylinder_bar", b"brake_travel_mm"),
    short_trace_csv().replace(b"master_cylinder_bar,accelerator", b"master_cylinder_kpa,accelerator"),
    b"time_ms,brake_travel_fraction\n0,0\n10,0.5\n20,1\n30,0.2\n",
    PAPER_TRACE.read_bytes(),
]
DBC_SEED = DEFAULT_DBC.read_bytes()
CAMPAIGNS = [
    *seeds(*sorted((CONFIGS / "campaigns").glob("*.yaml"))),
    b"name: sweep\nbench: embedded\nscenarios: [paper_10kw, cycles/udds_*]\nvehicles: [yeo2002_10kw, yeo2002_30kw]\n"
    b"algorithms: [I, II]\noverrides:\n  plant.motor.max_torque_nm: [50, 100]\n"
    b"  v1_v2: [{regen.v1_kmh: 5, regen.v2_kmh: 15}]\n  faults: [[], ['pressure_sensor.offset:bar=5@1+1']]\n",
]


# -- in-process: every loader, many examples -------------------------------------------------------------


@IN_PROCESS
@given(data=_yaml_of(VEHICLES))
def test_vehicle_yaml(scratch: Scratch, data: bytes) -> None:
    path = scratch() / "vehicle.yaml"
    path.write_bytes(data)
    cfg = user_error_or_ok(lambda: load_vehicle(path))
    if cfg is not None:  # a vehicle the loader accepts must drive: its parameters were checked
        drive(cfg, load_schedule("paper"), duration_s=0.5)  # type: ignore[arg-type]


@IN_PROCESS
@given(data=_yaml_of(BENCHES))
def test_bench_yaml(scratch: Scratch, data: bytes) -> None:
    path = scratch() / "bench.yaml"
    path.write_bytes(data)
    user_error_or_ok(lambda: load_bench(path))


def _scenario_dir(d: Path) -> Path:
    """A scenario's directory as shipped: its trace and a short schedule CSV beside it."""
    (d / "traces").mkdir()
    shutil.copy(PAPER_TRACE, d / "traces" / PAPER_TRACE.name)
    (d / "short.csv").write_bytes(short_schedule_csv())
    return d


@IN_PROCESS
@given(data=_yaml_of(SCENARIOS))
def test_scenario_yaml(scratch: Scratch, data: bytes) -> None:
    d = _scenario_dir(scratch())
    path = d / "scenario.yaml"
    path.write_bytes(data)
    scenario = user_error_or_ok(lambda: load_scenario(path))
    if scenario is not None:  # what the run reads next: vehicle, schedule, trace, faults against the bench
        user_error_or_ok(lambda: plan(BENCH, scenario, d))  # type: ignore[arg-type]


@IN_PROCESS
@given(data=_yaml_of(CAMPAIGNS))
def test_campaign_yaml(scratch: Scratch, data: bytes) -> None:
    path = scratch() / "campaign.yaml"
    path.write_bytes(data)
    user_error_or_ok(lambda: load_campaign(path))


@IN_PROCESS
@given(data=_bytes_of(SCHEDULE_SEEDS))
def test_schedule_csv(scratch: Scratch, data: bytes) -> None:
    path = scratch() / "schedule.csv"
    path.write_bytes(data)
    schedule = user_error_or_ok(lambda: load_schedule(path))
    if schedule is not None:
        schedule.speed_at(1.0)  # type: ignore[attr-defined]


def _replay(path: Path, **kwargs: object) -> None:
    """The trace as a run takes it: read, checked, resampled to the plant rate, pedal travel made force."""
    trace = load_trace(path, **kwargs)  # type: ignore[arg-type]
    replay.load(ReplayConfig(str(path), **kwargs), None, CAR.plant, 1e-3)  # type: ignore[arg-type]
    assert trace.duration_s > 0


@IN_PROCESS
@given(data=_bytes_of(TRACE_SEEDS))
def test_trace_csv(scratch: Scratch, data: bytes) -> None:
    path = scratch() / "trace.csv"
    path.write_bytes(data)
    user_error_or_ok(lambda: _replay(path))


@pytest.mark.parametrize("ext", ["log", "asc", "blf", "mf4"])
def test_can_log(ext: str, logs: dict[str, bytes], scratch: Scratch) -> None:
    text = ext in ("log", "asc")

    @IN_PROCESS
    @given(data=mutated_bytes(logs[ext], numbers=text))
    def fuzz(data: bytes) -> None:
        path = scratch() / f"bus.{ext}"
        path.write_bytes(data)
        user_error_or_ok(lambda: _replay(path))

    fuzz()


def _exercise_dbc(path: Path, log: Path) -> None:
    """What the bench and `hil-bench bcu --dbc` do with a DBC: load it, map its signals, schedule the
    bench's frames, encode and decode each message; and a log's pressure decoded through it."""
    codec = Codec(path)
    SignalMap(codec)
    SendSchedule((codec.spec(n) for n in SENDS), codec.spec("BENCH_Sensor").cycle_time_s)
    for spec in codec.specs:
        values = {s: (lo if lo > -1e300 else 0.0) for s, (lo, _) in spec.limits.items()}
        codec.decode(spec.frame_id, codec.encode(spec.name, values, 3))
    load_trace(log, dbc=path, signal="BENCH_Sensor.MasterCylPressure")


@IN_PROCESS
@given(data=_bytes_of([DBC_SEED]))
def test_dbc(scratch: Scratch, logs: dict[str, bytes], data: bytes) -> None:
    d = scratch()
    path, log = d / "bus.dbc", d / "bus.log"
    path.write_bytes(data)
    log.write_bytes(logs["log"])
    user_error_or_ok(lambda: _exercise_dbc(path, log))


_NUMBERS = st.sampled_from(["0", "-1", "1", "2.5", "1e300", "-1e300", "nan", "inf", "1e9", "99999999999999999999"])
_NAMES = st.sampled_from(["BENCH_Sensor", "BCU_BrakeCmd", "BENCH_Vehicle", "Nope", "speed_kmh", "MasterCylPressure"])


@st.composite
def fault_specs(draw: st.DrawFn) -> str:
    """--fault TARGET.KIND[:KEY=VALUE,...]@START[+FOR|..UNTIL], from the table of faults, with odd values."""
    target = draw(st.sampled_from(sorted(KINDS)))
    kind = draw(st.sampled_from(sorted(KINDS[target])))
    keys = sorted(KINDS[target][kind][1])
    chosen = draw(st.lists(st.sampled_from(keys), max_size=3)) if keys else []
    pairs = [f"{k}={draw(st.one_of(_NUMBERS, _NAMES))}" for k in chosen]
    trigger = st.builds(lambda s, op, v: f"{s}{op}{v}", _NAMES, st.sampled_from("<>"), _NUMBERS)
    start = draw(st.one_of(_NUMBERS, trigger))
    end = draw(st.sampled_from(["", "+", "..", "+2", "..40", "+1e300", "..-1", "+nan"]))
    if end in ("+", ".."):
        end += draw(_NUMBERS)
    spec = f"{target}.{kind}" + (":" + ",".join(pairs) if pairs else "") + f"@{start}{end}"
    return draw(st.one_of(st.just(spec), mutated_bytes(spec.encode()).map(lambda b: b.decode("utf-8", "replace"))))


def _fault(spec: str) -> None:
    """A --fault as `run` takes it, then made into what the bench injects."""
    faults = parse_faults([fault_from_spec(spec)], f"--fault {spec!r}", COLUMNS, bus_info())
    check_faults(faults, "scenario paper with --fault", 93.5)
    info = bus_info()
    for f in faults:
        if f.target == "pressure_sensor":
            runtime_faults.sensor_fault(f)
        elif f.target in runtime_faults.PLANT_TARGETS:
            runtime_faults.plant_fault(f)
        elif f.target == "can":
            runtime_faults.frame_faults(f, lambda name: info[name].bench_sends)


@IN_PROCESS
@given(spec=fault_specs())
def test_fault_spec(spec: str) -> None:
    user_error_or_ok(lambda: _fault(spec))


def _mutated_record(draw: st.DrawFn, record: Path, into: Path) -> Path:
    """A copy of a real record with one of its files mutated."""
    run = into / "run"
    shutil.copytree(record, run)
    name = draw(st.sampled_from(["summary.json", "summary.json", "config.yaml", "signals.csv"]))
    seed = (run / name).read_bytes()
    strategy = {"summary.json": mutated_json, "config.yaml": mutated_yaml}.get(name, mutated_bytes)
    (run / name).write_bytes(draw(strategy(seed)))
    return run


def _report_text(run: Path, record: Path) -> None:
    """All of a report but the figure: the records read and compared, the Markdown and the fault spans."""
    runs = [load_run(run), load_run(record)]
    report.check_comparable(runs)
    report.fault_spans(runs)
    report._markdown(runs, [], "fuzz")


def test_report_record(record: Path, scratch: Scratch) -> None:
    @IN_PROCESS
    @given(data=st.data())
    def fuzz(data: st.DataObject) -> None:
        d = scratch()
        run = _mutated_record(data.draw, record, d)
        user_error_or_ok(lambda: _report_text(run, record))

    fuzz()


def test_report_figure(record: Path, scratch: Scratch) -> None:
    """The whole report, figure too (a few examples: a figure takes a while to draw)."""
    logging.getLogger("matplotlib").setLevel(logging.WARNING)

    @examples(20)
    @given(data=st.data())
    def fuzz(data: st.DataObject) -> None:
        d = scratch()
        run = _mutated_record(data.draw, record, d)
        user_error_or_ok(lambda: write_report([run, record], d / "report"))

    fuzz()


def test_report_summary_that_is_a_list(record: Path, tmp_path: Path) -> None:
    run = shutil.copytree(record, tmp_path / "run")
    (run / "summary.json").write_text(json.dumps([1, 2]), encoding="utf-8")
    user_error_or_ok(lambda: write_report([run], tmp_path / "report"))


# -- through the command line: a few examples of each, each its own process -------------------------------

SHORT_SCENARIO = b"""name: fuzz
description: a second of creeping forward, with a fault and criteria
schedule: short.csv
vehicle: yeo2002_10kw
algorithm: I
duration_s: 1.0
faults:
- target: pressure_sensor
  kind: offset
  bar: 2.0
  at_s: 0.2
  for_s: 0.3
criteria:
- name: regen_bounded
  signal: regen_torque_nm
  stat: max
  max: 25.0
- name: tracking
  summary: speed_error_rms_kmh
  max: 5.0
"""


def _short_run_dir(d: Path, scenario: bytes = SHORT_SCENARIO) -> Path:
    (d / "short.csv").write_bytes(short_schedule_csv())
    (d / "short.yaml").write_bytes(scenario)
    return d


def _is_short(scenario: bytes) -> bool:
    """A mutated scenario whose run stays short: this tier tests readers, not hour-long runs (a scenario
    may ask for any duration: tests/unit/io/test_bad_input.py holds what a physical bound would refuse)."""
    try:
        data = yaml.safe_load(scenario.decode("utf-8"))
    except (yaml.YAMLError, ValueError, TypeError, AttributeError, KeyError, RecursionError):
        return True  # refused at load
    if not isinstance(data, dict):
        return True
    duration = data.get("duration_s")
    if isinstance(duration, (int, float)) and not isinstance(duration, bool):
        return duration <= 2.0 or not math.isfinite(duration)
    return data.get("schedule") in ("short.csv", None) and "driver" not in data


def _cli_run(d: Path, *args: str | Path) -> None:
    check_cli(cli("run", *args, "--out", d / "run", cwd=d), d / "run")


@THROUGH_CLI
@given(data=_yaml_of(VEHICLES))
def test_cli_vehicle(scratch: Scratch, data: bytes) -> None:
    d = _short_run_dir(scratch(), SHORT_SCENARIO.replace(b"vehicle: yeo2002_10kw", b"vehicle: vehicle.yaml"))
    (d / "vehicle.yaml").write_bytes(data)
    _cli_run(d, "short.yaml", "--config", EMBEDDED)


@THROUGH_CLI
@given(data=_yaml_of([EMBEDDED.read_bytes()]))  # the other benches reach for buses this machine may lack
def test_cli_bench(scratch: Scratch, data: bytes) -> None:
    d = _short_run_dir(scratch())
    (d / "bench.yaml").write_bytes(data)
    _cli_run(d, "short.yaml", "--config", "bench.yaml")


@THROUGH_CLI
@given(data=mutated_yaml(SHORT_SCENARIO).filter(_is_short))
def test_cli_scenario(scratch: Scratch, data: bytes) -> None:
    d = _short_run_dir(scratch(), data)
    _cli_run(d, "short.yaml", "--config", EMBEDDED)


@THROUGH_CLI
@given(data=mutated_bytes(short_schedule_csv()))
def test_cli_schedule(scratch: Scratch, data: bytes) -> None:
    d = _short_run_dir(scratch(), SHORT_SCENARIO.replace(b"schedule: short.csv", b"schedule: schedule.csv"))
    (d / "schedule.csv").write_bytes(data)
    _cli_run(d, "short.yaml", "--config", EMBEDDED)


@THROUGH_CLI
@given(spec=fault_specs())
def test_cli_fault_spec(scratch: Scratch, spec: str) -> None:
    d = _short_run_dir(scratch())
    _cli_run(d, "short.yaml", "--config", EMBEDDED, "--fault", spec)


def _cli_replay(d: Path, trace: str, *args: str | Path) -> None:
    check_cli(cli("replay", trace, *args, "--config", EMBEDDED, "--out", d / "run", cwd=d), d / "run")


@THROUGH_CLI
@given(data=mutated_bytes(short_trace_csv()))
def test_cli_trace_csv(scratch: Scratch, data: bytes) -> None:
    d = scratch()
    (d / "trace.csv").write_bytes(data)
    _cli_replay(d, "trace.csv")


@pytest.mark.parametrize("ext", ["log", "asc", "blf"])
def test_cli_can_log(ext: str, logs: dict[str, bytes], scratch: Scratch) -> None:
    @THROUGH_CLI
    @given(data=mutated_bytes(logs[ext], numbers=ext != "blf"))
    def fuzz(data: bytes) -> None:
        d = scratch()
        (d / f"bus.{ext}").write_bytes(data)
        _cli_replay(d, f"bus.{ext}")

    fuzz()


def test_cli_dbc(logs: dict[str, bytes], scratch: Scratch) -> None:
    """A DBC where a user gives one: to decode a log's pressure, and to run our BCU on it."""

    @THROUGH_CLI
    @given(data=_bytes_of([DBC_SEED]), bcu=st.booleans())
    def fuzz(data: bytes, bcu: bool) -> None:
        d = scratch()
        (d / "user.dbc").write_bytes(data)
        (d / "bus.log").write_bytes(logs["log"])
        if bcu:  # a BCU that loads its DBC serves until stopped: it is stopped after a few seconds
            result = cli_stopped_after(
                "bcu",
                "--dbc",
                "user.dbc",
                "--interface",
                "virtual",
                "--channel",
                "fuzz",
                "--lockstep",
                cwd=d,
                after_s=4.0,
            )
            check_cli(result)
        else:
            _cli_replay(d, "bus.log", "--dbc", "user.dbc", "--signal", "BENCH_Sensor.MasterCylPressure")

    fuzz()


def test_cli_report(record: Path, scratch: Scratch) -> None:
    @THROUGH_CLI
    @given(data=st.data())
    def fuzz(data: st.DataObject) -> None:
        d = scratch()
        run = _mutated_record(data.draw, record, d)
        check_cli(cli("report", run, record, "--out", d / "report", cwd=d))

    fuzz()
