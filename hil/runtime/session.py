"""A bench session: the bus, the BCU (embedded, spawned or external), the record, one scenario or the daemon."""

from __future__ import annotations

import dataclasses
import itertools
import logging
import math
import os
import signal
import subprocess
import sys
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from hil.bcu.node import INPUTS as BCU_INPUTS
from hil.bcu.node import BcuNode, geometry
from hil.config import BenchConfig, ScenarioConfig, VehicleConfig
from hil.criteria import Criterion, evaluate
from hil.criteria import report as criteria_report
from hil.io.can.bus import BusSettings, open_bus
from hil.io.can.port import CanPort
from hil.io.can.codec import Codec
from hil.io.files.config import load_vehicle, resolve_vehicle
from hil.io.record.writer import RecordError, RunRecorder, read_signal_arrays
from hil.io.files.schedule import load_schedule
from hil.params import ConfigError
from hil.runtime import loop, replay
from hil.runtime.bench import COLUMNS, INPUTS, MONITORED, BenchCore

log = logging.getLogger("hil.session")
_embedded_ids = itertools.count()


@dataclasses.dataclass
class BcuHandle:
    mode: str
    stop: Callable[[], int | None]  # returns the BCU process's exit code where there is one
    pid: int | None = None
    peer: loop.Peer | None = None  # an embedded lockstep BCU's cycle, for the loop to run


@contextmanager
def bench_port(bench: BenchConfig, vehicle: VehicleConfig, vehicle_ref: str, algorithm: str, clock: str,
               codec: Codec, tap: Callable | None) -> Iterator[tuple[CanPort, BcuHandle, dict[str, Any]]]:
    """The bench's CAN port with a BCU on the other side; everything is shut down on the way out."""
    if bench.bcu.mode == "embedded":
        settings = BusSettings("virtual", f"hil-bench-{os.getpid()}-{next(_embedded_ids)}")
    else:
        b = bench.bus
        assert b is not None
        settings = BusSettings(b.interface, b.channel, b.bitrate or codec.bitrate, b.options)
    port = CanPort(open_bus(settings), codec, INPUTS, "BENCH", bench.bcu.timeout_cycles, monitor=MONITORED, tap=tap)
    handle = BcuHandle(bench.bcu.mode, lambda: None)
    try:
        if bench.bcu.mode == "embedded":
            handle = _embedded_bcu(settings, vehicle, algorithm, clock, bench, codec)
        elif bench.bcu.mode == "spawn":
            handle = _spawned_bcu(settings, vehicle_ref, algorithm, clock, bench)
        yield port, handle, settings.describe()
    finally:
        handle.stop()
        port.close()


def _embedded_bcu(settings: BusSettings, vehicle: VehicleConfig, algorithm: str, clock: str, bench: BenchConfig,
                  codec: Codec) -> BcuHandle:
    """The same BcuNode as `hil-bench bcu` on the in-process virtual bus: in a thread of its own in
    realtime; in lockstep its cycle is run by the loop (loop.Peer)."""
    port = CanPort(open_bus(settings), codec, BCU_INPUTS, "BCU", bench.bcu.timeout_cycles)
    node = BcuNode(port, vehicle.regen, geometry(vehicle), algorithm)
    if clock == "lockstep":
        cycle = 0

        def answer() -> bool:
            nonlocal cycle
            answered = node.lockstep_cycle(cycle)
            cycle += answered  # as in BcuNode.run_lockstep: only answered cycles count
            return answered

        return BcuHandle("embedded", lambda: port.close(), peer=answer)
    stop = threading.Event()
    thread = threading.Thread(target=node.run_realtime, args=(stop,), name="hil-bcu", daemon=True)
    thread.start()

    def halt() -> None:
        stop.set()
        thread.join(10)
        port.close()

    return BcuHandle("embedded", halt)


def _spawned_bcu(settings: BusSettings, vehicle_ref: str, algorithm: str, clock: str,
                 bench: BenchConfig) -> BcuHandle:
    """`hil-bench bcu` as its own process on the same bus (software in the loop)."""
    cmd = [sys.executable, "-m", "hil.cli", "bcu", "--interface", settings.interface, "--algorithm", algorithm,
           "--vehicle", vehicle_ref, "--timeout-cycles", str(bench.bcu.timeout_cycles)]
    if settings.channel is not None:
        cmd += ["--channel", str(settings.channel)]
    if settings.bitrate is not None:
        cmd += ["--bitrate", str(settings.bitrate)]
    for k, v in settings.options.items():
        cmd += ["--bus-option", f"{k}={v}"]
    if clock == "lockstep":
        cmd.append("--lockstep")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if bench.realtime.cpu is not None:
        try:
            os.sched_setaffinity(proc.pid, {bench.realtime.cpu})  # one CPU round-trips fastest
        except OSError as e:
            log.warning("spawned BCU not pinned to CPU %d: %s", bench.realtime.cpu, e)
    log.info("spawned BCU, pid %d: %s", proc.pid, " ".join(cmd))
    output: list[str] = []
    reader = threading.Thread(target=lambda: output.extend(proc.stdout or ()), daemon=True)
    reader.start()

    def halt() -> int | None:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        reader.join(5)
        for line in output[-5:]:
            log.info("BCU: %s", line.rstrip())
        return proc.returncode

    return BcuHandle("spawn", halt, proc.pid)


# the numbers of summary.json: what a scenario's criteria may name
SUMMARY_KEYS = ("duration_s", "distance_km", "traction_energy_wh", "braking_energy_wh", "regen_energy_wh",
                "friction_energy_wh", "fuel_g", "soc_start", "soc_end", "speed_error_rms_kmh",
                "speed_error_max_kmh", "lateness_p99_us", "overruns", "real_time_factor", "can_tx", "can_rx",
                "e2e_errors", "bcu_timeouts", "valve_fallbacks", "pump_starts", "dropped_records")


def summarize(core: BenchCore, scenario: ScenarioConfig | None, timing: loop.Timing, port: CanPort,
              soc_start: float, interface: dict[str, Any], error: str | None,
              planned_steps: int | None = None) -> dict[str, Any]:
    s = core.state
    report = timing.report(core.t)
    counts = port.supervisor.counts()
    checks = []
    if error:
        checks.append(error)
    interrupted = planned_steps is not None and timing.steps < planned_steps and not error
    if interrupted:
        checks.append(f"stopped at t = {core.t:.2f} s of {planned_steps * core.dt:.2f} s: the scenario did not "
                      "run to its end")
    if counts["timeout"]:
        checks.append(f"the BCU's commands timed out {counts['timeout']} times (fail-safe: no regen)")
    e2e = port.e2e_errors + counts["counter"] + counts["invalid"]
    if e2e:
        checks.append(f"{e2e} BCU frames failed E2E or range checks")
    if scenario is not None and core.tracking.max_kmh > scenario.max_speed_error_kmh:
        checks.append(f"speed error {core.tracking.max_kmh:.2f} km/h above {scenario.max_speed_error_kmh:g}")
    return {
        "scenario": scenario.name if scenario else None, "clock": timing.clock,
        "interface": interface["interface"], "channel": interface["channel"],
        "duration_s": round(core.t, 6), "distance_km": s.distance_m / 1e3,
        "traction_energy_wh": s.traction_j / 3600, "braking_energy_wh": (s.friction_braking_j
                                                                          + s.powertrain_braking_j) / 3600,
        "regen_energy_wh": s.regen_battery_j / 3600, "friction_energy_wh": s.friction_braking_j / 3600,
        "fuel_g": s.fuel_g, "soc_start": soc_start, "soc_end": s.soc * 100.0,
        "speed_error_rms_kmh": core.tracking.rms_kmh, "speed_error_max_kmh": core.tracking.max_kmh,
        "lateness_p99_us": report["lateness_p99_us"], "overruns": report["overruns"],
        "real_time_factor": report["real_time_factor"],
        "can_tx": port.frames_tx, "can_rx": port.frames_rx, "e2e_errors": e2e, "bcu_timeouts": counts["timeout"],
        "valve_fallbacks": core.valve.fallbacks, "pump_starts": core.pump.starts,
        "interrupted": interrupted, "verdict": "fail" if checks else "pass", "failed_checks": checks,
    }


def _log_from_here(port: CanPort, tap: Callable) -> None:
    """The run starts: its frames go to the CAN log from here, and are counted from here."""
    port.tap = tap
    port.frames_tx = port.frames_rx = 0


def judge(summary: dict[str, Any], criteria: tuple[Criterion, ...], signals: dict[str, Any]) -> None:
    """A scenario's criteria on the finished run: results into the summary, failures into its verdict.
    Criteria that compare with another run are left for whoever has both (the pytest plugin)."""
    results = evaluate(criteria, signals, summary)
    summary.update(criteria_report(results))
    failed = [r.message for r in results if r.passed is False]
    if failed:
        summary["failed_checks"] = [*summary["failed_checks"], *failed]
        summary["verdict"] = "fail"


def run(bench: BenchConfig, scenario: ScenarioConfig | None, out_dir: Path, scenario_dir: Path | None = None,
        stop: threading.Event | None = None, then_idle: bool = False,
        status: Callable[[BenchCore], None] | None = None, speed: float = 1.0,
        unique_out: bool = False) -> dict[str, Any]:
    """One run: a scenario start to end, or (scenario None / then_idle) the bench at rest until stop.
    speed scales a realtime run's clock (2: twice as fast as real time; the plant's step stays).

    Returns the summary; the record directory is complete when this returns, whatever happened in the
    loop, unless it could not be written (summary["record_error"], the record left in .partial/). A BCU
    that never answered is summary["setup_error"]; one that stopped answering a lockstep run fails the
    verdict.
    """
    vehicle_path = resolve_vehicle(scenario.vehicle if scenario and scenario.vehicle else bench.vehicle)
    vehicle = load_vehicle(vehicle_path)
    algorithm = scenario.algorithm if scenario and scenario.algorithm else bench.bcu.algorithm
    schedule = None
    if scenario is not None and scenario.schedule is not None:
        ref = Path(scenario.schedule)
        if ref.suffix == ".csv" and not ref.is_absolute() and scenario_dir is not None:
            ref = scenario_dir / ref  # a user's schedule sits beside the scenario file
        schedule = load_schedule(ref if ref.suffix == ".csv" else scenario.schedule)
    trace = None  # read and checked before the record directory exists: a bad trace leaves nothing
    if scenario is not None and scenario.driver is not None:
        trace = replay.load(scenario.driver, scenario_dir, vehicle.plant, 1.0 / bench.plant_rate_hz)
        schedule = schedule or trace.target
    soc = scenario.soc_initial_pct if scenario and scenario.soc_initial_pct is not None else vehicle.soc_initial_pct
    bp = vehicle.plant.battery
    if not bp.soc_min_pct <= soc <= bp.soc_max_pct:
        raise ConfigError(f"scenario {scenario.name if scenario else ''}: soc_initial_pct {soc:g} is outside the "
                          f"usable range of {vehicle_path.name}'s battery ({bp.soc_min_pct:g}-{bp.soc_max_pct:g} %)")
    codec = Codec()
    recorder = RunRecorder(out_dir, COLUMNS, bench.record.can_log, bench.record.queue_size, unique_out)
    config = {"bench": dataclasses.asdict(bench), "scenario": dataclasses.asdict(scenario) if scenario else None,
              "vehicle": str(vehicle_path), "algorithm": algorithm, "dbc": str(codec.path)}
    error = None
    timing = loop.Timing(bench.clock)
    idle_timing = None
    try:
        with bench_port(bench, vehicle, str(vehicle_path), algorithm, bench.clock, codec, recorder.can) as (
                port, bcu, iface):
            config["bus"] = iface
            grade = math.atan(scenario.grade_pct / 100.0) if scenario else 0.0
            core = BenchCore(vehicle, bench, port, schedule, soc, grade, trace.pedals if trace else None)
            steps = None
            if scenario is not None:
                whole = trace.duration_s if trace else schedule.duration_s  # type: ignore[union-attr]
                duration = scenario.duration_s or whole
                steps = int(round(duration * bench.plant_rate_hz))
            try:
                port.tap = None  # the CAN log starts with the run: no start-up frames at t = 0 in it
                if bench.clock == "lockstep":
                    loop.handshake(core, bench.bcu.startup_timeout_s, peer=bcu.peer, stop=stop)
                    _log_from_here(port, recorder.can)
                    timing = loop.run_lockstep(core, steps or 0, bench.bcu.reply_timeout_s, recorder.row,
                                               bench.record.decimation, stop, bcu.peer)
                else:
                    config["realtime_warnings"] = loop.prepare_realtime(bench.realtime)
                    if scenario is not None:
                        loop.wait_for_bcu(core, bench.bcu.startup_timeout_s, stop)
                    _log_from_here(port, recorder.can)
                    timing = loop.run_realtime(core, steps, bench.realtime, recorder.row,
                                               bench.record.decimation, stop, status, speed)
            except loop.BcuNoReply as e:
                error = str(e)
            # the scenario's result is taken at its end; with then_idle the bench then stays at rest until stop
            summary = summarize(core, scenario, timing, port, soc, iface, error, steps)
            if then_idle and scenario is not None and error is None and not (stop is not None and stop.is_set()):
                core.come_to_rest()
                idle = loop.run_realtime(core, None, bench.realtime, recorder.row, bench.record.decimation, stop,
                                         status, speed)
                summary["idle_s"] = round(idle.steps * core.dt, 3)
                idle_timing = idle.report(idle.steps * core.dt)
        try:
            csv = recorder.flush()  # every row and frame written: from here the record's counts are final
        except RecordError:
            csv = None  # the record is unwritable: finish() reports it, leaving the .partial directory
        summary["dropped_records"] = recorder.dropped
        if scenario is not None and scenario.criteria and csv is not None:
            signals = read_signal_arrays(csv)
            if "idle_s" in summary:  # judged on the scenario's rows, not the rest after it
                end = np.searchsorted(signals["t_s"], summary["duration_s"] + 0.5 * core.dt, side="right")
                signals = {k: v[:end] for k, v in signals.items()}
            judge(summary, scenario.criteria, signals)
    except BaseException:
        recorder.abandon()
        raise
    report = timing.report(summary["duration_s"])
    if idle_timing is not None:
        report["idle"] = idle_timing
    try:
        summary["record"] = str(recorder.finish(summary, config, report))
    except RecordError as e:  # the run's result still reaches the caller; its record stays in .partial/
        summary["record"], summary["record_error"] = str(recorder.partial), str(e)
    summary["setup_error"] = error is not None and timing.steps == 0
    return summary
