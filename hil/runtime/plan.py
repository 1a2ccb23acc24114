"""One resolution of what a run needs: scenario, vehicle, schedule and trace names and paths, read and
checked before anything is opened (the CLI and the pytest plugin both resolve names here)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from hil.config import BenchConfig, ScenarioConfig, VehicleConfig
from hil.data import project_dir
from hil.errors import ConfigError
from hil.faults import FaultError, check_faults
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
    if path.is_file():
        return path
    named = SCENARIO_DIR / (path if path.suffix in (".yaml", ".yml") else path.with_name(path.name + ".yaml"))
    return named if named.is_file() else path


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
    algorithm = scenario.algorithm if scenario and scenario.algorithm else bench.bcu.algorithm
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
    if scenario is not None and scenario.faults:
        assert steps is not None
        _check_faults(bench, scenario, steps / bench.plant_rate_hz)
    grade = math.atan(scenario.grade_pct / 100.0) if scenario else 0.0
    return RunPlan(vehicle_path, vehicle, algorithm, schedule, trace, soc, grade, steps)


def _check_faults(bench: BenchConfig, scenario: ScenarioConfig, duration_s: float) -> None:
    where = f"scenario {scenario.name}"
    check_faults(scenario.faults, where, duration_s)
    if bench.clock != "lockstep" or bench.bcu.mode == "embedded":
        return
    for i, f in enumerate(scenario.faults):
        if f.target == "can" and f.kind == "drop" and f.params["message"] == CYCLE_MESSAGE:
            raise FaultError(
                f"{where}: faults[{i}] ({f.name}): a lockstep BCU of its own process answers each {CYCLE_MESSAGE} "
                "frame, so it cannot run a cycle whose frame was dropped: use --clock realtime or --bcu embedded"
            )
