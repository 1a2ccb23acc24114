"""One resolution of what a run needs: scenario, vehicle, schedule and trace names and paths, read and
checked before anything is opened (the CLI and the pytest plugin both resolve names here)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from hil.config import BenchConfig, ScenarioConfig, VehicleConfig, check_bench_fits_vehicle
from hil.criteria import check_criteria
from hil.data import project_dir
from hil.errors import ConfigError
from hil.faults import PROCESS_TARGETS, FaultError, check_faults
from hil.io.files.config import load_scenario, load_vehicle, resolve_vehicle
from hil.io.files.schedule import load_schedule
from hil.plant.driving_schedule import Schedule
from hil.runtime import replay
from hil.runtime.bench import CYCLE_MESSAGE

SCENARIO_DIR = project_dir("configs") / "scenarios"


def scenario_path(ref: str | os.PathLike[str]) -> Path:
    """A scenario file: a path, or a name under configs/scenarios/ with or without .yaml (udds,
    cycles/us06_30kw_I, paper.yaml). A name that is neither stays as given, for its load to name."""
    path = Path(ref)
    if os.path.isfile(path):  # not Path.is_file(): a name too long for the system raises there
        return path
    named = SCENARIO_DIR / (path if path.suffix in (".yaml", ".yml") else path.with_name(path.name + ".yaml"))
    return named if os.path.isfile(named) else path


def load_scenario_ref(ref: str | os.PathLike[str]) -> tuple[ScenarioConfig, Path]:
    """The scenario a name or path refers to, and the directory its relative paths are relative to."""
    path = scenario_path(ref)
    return load_scenario(path), path.parent


@dataclass(frozen=True)
class RunPlan:
    """Everything a run reads from files, resolved and checked."""

    vehicle_path: Path
    vehicle: VehicleConfig
    algorithm: str
    blending: str
    schedule: Schedule | None
    trace: replay.Replay | None
    soc_pct: float
    grade_rad: float
    steps: int | None  # None: until stopped (a daemon at rest)


def plan(bench: BenchConfig, scenario: ScenarioConfig | None, scenario_dir: Path | None) -> RunPlan:
    """The run of `scenario` (None: the bench at rest) on `bench`; raises a HilError naming what is wrong,
    before a record directory exists."""
    vehicle_path = resolve_vehicle(scenario.vehicle if scenario and scenario.vehicle else bench.vehicle)
    vehicle = load_vehicle(vehicle_path)
    check_bench_fits_vehicle(bench, vehicle, str(vehicle_path))
    algorithm = scenario.algorithm if scenario and scenario.algorithm else bench.bcu.algorithm
    blending = scenario.blending if scenario and scenario.blending else bench.bcu.blending
    schedule = None
    if scenario is not None and scenario.schedule is not None:
        ref = Path(scenario.schedule)
        if ref.suffix == ".csv" and not ref.is_absolute() and scenario_dir is not None:
            ref = scenario_dir / ref  # a user's schedule sits beside the scenario file
        schedule = load_schedule(ref if ref.suffix == ".csv" else scenario.schedule)
    trace = None
    if scenario is not None and scenario.driver is not None:
        trace = replay.load(scenario.driver, scenario_dir, vehicle.plant, 1.0 / bench.plant_rate_hz)
        schedule = schedule or trace.target
    soc = scenario.soc_initial_pct if scenario and scenario.soc_initial_pct is not None else vehicle.soc_initial_pct
    bp = vehicle.plant.battery
    if not bp.soc_min_pct <= soc <= bp.soc_max_pct:
        raise ConfigError(
            f"scenario {scenario.name if scenario else ''}: soc_initial_pct {soc:g} is outside the "
            f"usable range of {vehicle_path.name}'s battery ({bp.soc_min_pct:g}-{bp.soc_max_pct:g} %)"
        )
    steps = None
    if scenario is not None:
        if trace is not None:
            whole = trace.duration_s
        else:
            assert schedule is not None  # a scenario has a schedule or a trace (ScenarioConfig checks)
            whole = schedule.duration_s
        steps = int(round((scenario.duration_s or whole) * bench.plant_rate_hz))
    if scenario is not None:
        assert steps is not None
        if scenario.faults:
            _check_faults(bench, scenario, steps / bench.plant_rate_hz)
        # a whole-schedule run's length is known only now (a replay's --scenario may change it)
        check_criteria(scenario.criteria, f"scenario {scenario.name}", steps / bench.plant_rate_hz)
    grade = math.atan(scenario.grade_pct / 100.0) if scenario else 0.0
    return RunPlan(vehicle_path, vehicle, algorithm, blending, schedule, trace, soc, grade, steps)


def _check_faults(bench: BenchConfig, scenario: ScenarioConfig, duration_s: float) -> None:
    where = f"scenario {scenario.name}"
    check_faults(scenario.faults, where, duration_s)
    lockstep = bench.clock == "lockstep"
    for i, f in enumerate(scenario.faults):
        at = f"{where}: faults[{i}] ({f.name})"
        if f.target in PROCESS_TARGETS:
            needs = _process_fault_needs(f.target, bench)
            if needs:
                raise FaultError(f"{at}: {needs}")
        if not (lockstep and f.target == "can"):
            continue
        on_cycle = f.params.get("message", CYCLE_MESSAGE) == CYCLE_MESSAGE  # bus silence is on every frame
        if on_cycle and f.kind == "babble":
            raise FaultError(
                f"{at}: a lockstep BCU answers the first {CYCLE_MESSAGE} frame that arrives, and a babbling node's "
                "would pass for the bench's: use --clock realtime (or flood another message)"
            )
        if on_cycle and bench.bcu.mode != "embedded" and f.kind in ("drop", "delay", "silence"):
            raise FaultError(
                f"{at}: a lockstep BCU of its own process answers each {CYCLE_MESSAGE} frame, so it cannot "
                "run a cycle whose frame was dropped or held back: use --clock realtime or --bcu embedded"
            )


def _process_fault_needs(target: str, bench: BenchConfig) -> str | None:
    """What a bcu or host fault needs of the bench that it lacks (None: nothing): the BCU's faults are
    done to a process of its own, and both stall or stop what a lockstep run would wait for."""
    lockstep = bench.clock == "lockstep"
    why = "the bench waits for the BCU" if target == "bcu" else "simulated time does not stall"
    if target == "bcu" and bench.bcu.mode != "spawn":
        text = f"needs a BCU process of its own: --bcu spawn (this bench's BCU is {bench.bcu.mode})"
        return text + (f" and --clock realtime (in lockstep {why})" if lockstep else "")
    if lockstep:
        return f"needs --clock realtime: in lockstep {why}"
    return None
