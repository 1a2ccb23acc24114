"""A run's numbers: the energy summary of a plant state, the bench's summary.json, and the one judge of a
scenario's criteria (the CLI's and the pytest plugin's)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from hil.config import ScenarioConfig
from hil.criteria import Criterion, Result, RunData, evaluate
from hil.criteria import report as criteria_report
from hil.io.can.port import CanPort
from hil.plant.plant import PlantState
from hil.runtime.bench import BenchCore
from hil.runtime.loop import Timing
from hil.units import fraction_to_pct

WH = 3600.0  # J per Wh


def energy(s: PlantState) -> dict[str, float]:
    """Distance, energies at the wheels and into the battery, fuel and SOC of a run that ended in `s`."""
    return {
        "distance_km": s.distance_m / 1e3,
        "traction_energy_wh": s.traction_j / WH,
        "braking_energy_wh": (s.friction_braking_j + s.powertrain_braking_j) / WH,
        "regen_energy_wh": s.regen_battery_j / WH,
        "friction_energy_wh": s.friction_braking_j / WH,
        "fuel_g": s.fuel_g,
        "soc_end": fraction_to_pct(s.soc),
    }


# SOC-corrected fuel (docs/model.md#soc-corrected-fuel): the battery's net energy change valued at the fuel
# it takes to make it: the engine near its operating line (250 g/kWh, the map's 244-258), through the motor
# generating (0.90) and the cells' charge (0.95)
CORRECTION_BSFC_G_PER_WH = 0.250
CORRECTION_CHAIN_EFFICIENCY = 0.90 * 0.95
FUEL_PER_STORED_WH_G = CORRECTION_BSFC_G_PER_WH / CORRECTION_CHAIN_EFFICIENCY
J1711_NEC_LIMIT_PCT = 1.0  # SAE J1711: a net energy change below 1 % of the fuel energy needs no correction


def soc_corrected(s: PlantState, fuel_lhv_mj_kg: float) -> dict[str, float]:
    """The battery's net energy change (stored in the cells, Wh), its share of the fuel's energy (SAE
    J1711's net energy change, %), and the fuel with that change valued as fuel (g)."""
    stored_wh = -s.battery_cell_j / WH
    fuel_wh = s.fuel_g * fuel_lhv_mj_kg * 1e3 / WH
    return {
        "battery_energy_change_wh": stored_wh,
        "net_energy_change_pct": 100.0 * stored_wh / fuel_wh if fuel_wh > 0.0 else 0.0,
        "fuel_soc_corrected_g": s.fuel_g - FUEL_PER_STORED_WH_G * stored_wh,
    }


def summarize(
    core: BenchCore,
    scenario: ScenarioConfig | None,
    timing: Timing,
    port: CanPort,
    soc_start: float,
    interface: Mapping[str, Any],
    error: str | None,
    planned_steps: int | None = None,
) -> dict[str, Any]:
    """summary.json of a run, its verdict from the bench's own checks (criteria are judge()'s)."""
    report = timing.report(core.t)
    counts = port.supervisor.counts()
    checks = []
    if error:
        checks.append(error)
    interrupted = planned_steps is not None and timing.steps < planned_steps and not error
    if interrupted and planned_steps is not None:
        checks.append(
            f"stopped at t = {core.t:.2f} s of {planned_steps * core.dt:.2f} s: the scenario did not run to its end"
        )
    e2e = port.e2e_errors + counts["counter"] + counts["invalid"]
    # with faults injected, what the bench and the BCU detect is the expected reaction: the scenario's
    # criteria judge it; without, any of it fails the run
    if core.faults is None:
        if counts["timeout"]:
            checks.append(f"the BCU's commands timed out {counts['timeout']} times (fail-safe: no regen)")
        if e2e:
            checks.append(f"{e2e} BCU frames failed E2E or range checks")
        if counts["stale"]:
            checks.append(f"{counts['stale']} BCU frames were stale (their alive counter frozen)")
        if core.bcu_failsafe_s > 0.0:
            checks.append(f"the BCU reported fail-safe for {core.bcu_failsafe_s:.2f} s (BCU_Status)")
        if core.plausibility.count:
            checks.append(
                f"{core.plausibility.count} BCU commands were implausible and not applied "
                f"({', '.join(f'{k}: {n}' for k, n in sorted(core.plausibility.reasons.items()))})"
            )
    # the default braking-integrity criterion: braking lost fails the run, whoever caused it, unless the
    # scenario judges the deficit itself (a fault whose expected reaction is a bounded deficit)
    integrity = core.integrity
    if integrity.deficit_s > 0.0 and not judges_integrity(scenario):
        checks.append(
            f"braking lost: the car got {integrity.max_pct:.1f} % less than the driver's demand at worst, "
            f"{integrity.deficit_s:.3f} s in {integrity.episodes} episode{'s' if integrity.episodes != 1 else ''} "
            f"with a deficit above "
            f"{100 * integrity.threshold:g} % lasting beyond the {1e3 * integrity.tolerance_s:.0f} ms the BCU "
            "and the valve may take"
        )
    if scenario is not None and core.tracking.max_kmh > scenario.max_speed_error_kmh:
        checks.append(f"speed error {core.tracking.max_kmh:.2f} km/h above {scenario.max_speed_error_kmh:g}")
    e = energy(core.state)
    algorithm = scenario.algorithm if scenario is not None and scenario.algorithm else core.algorithm
    core.ledger.finish()
    ledger = core.ledger.run(algorithm, core.state)
    faults = core.faults.report(core.t) if core.faults is not None else []
    started = [f for f in faults if f["start_s"] is not None]
    reactions = [f["reaction_s"] for f in started if f["reaction_s"] is not None]
    return {
        "scenario": scenario.name if scenario else None,
        "clock": timing.clock,
        "plant": core.plant_code,
        "plant_note": core.plant_note,
        "interface": interface["interface"],
        "channel": interface["channel"],
        "duration_s": round(core.t, 6),
        "distance_km": e["distance_km"],
        "traction_energy_wh": e["traction_energy_wh"],
        "braking_energy_wh": e["braking_energy_wh"],
        "regen_energy_wh": e["regen_energy_wh"],
        "friction_energy_wh": e["friction_energy_wh"],
        "fuel_g": e["fuel_g"],
        **soc_corrected(core.state, core.vehicle.plant.engine.fuel_lhv_mj_kg),
        "fuel_correction_g_per_wh": FUEL_PER_STORED_WH_G,
        "recoverable_energy_wh": ledger["recoverable_wh"],
        "ledger_closure_pct": ledger["closure_pct"],
        "jerk_braking_p99_mps3": core.ledger.jerk_p99_mps3(),
        "energy_ledger": ledger,
        "ledger_stops": core.ledger.stops(algorithm),  # the record writes it to ledger.csv, not summary.json
        "soc_start": soc_start,
        "soc_end": e["soc_end"],
        "speed_error_rms_kmh": core.tracking.rms_kmh,
        "speed_error_max_kmh": core.tracking.max_kmh,
        "lateness_p99_us": report["lateness_p99_us"],
        "overruns": report["overruns"],
        "real_time_factor": report["real_time_factor"],
        "can_tx": port.frames_tx,
        "can_rx": port.frames_rx,
        "e2e_errors": e2e,
        "stale_frames": counts["stale"],
        "bcu_timeouts": counts["timeout"],
        "valve_fallbacks": core.valve.fallbacks,
        "implausible_commands": core.plausibility.count,
        "implausible_reasons": dict(core.plausibility.reasons),
        "pump_starts": core.pump.starts,
        "braking_deficit_max_pct": core.integrity.max_pct,
        "braking_deficit_s": round(core.integrity.deficit_s, 6),
        "braking_deficit_episodes": core.integrity.episodes,
        "braking_deficit_tolerance_s": core.integrity.tolerance_s,
        "braking_integrity": "scenario" if judges_integrity(scenario) else "default",
        "bcu_failsafe_s": round(core.bcu_failsafe_s, 6),
        "bcu_fault_episodes": core.bcu_fault_episodes,
        "can_frames_dropped": port.frames_dropped,
        "fault_reaction_max_s": max(reactions, default=0.0),
        "faults_undetected": len(started) - len(reactions),
        "faults": faults,
        "fault_hits": dict(port.faults.hits),
        "interrupted": interrupted,
        "verdict": "fail" if checks else "pass",
        "failed_checks": checks,
    }


INTEGRITY_SUBJECTS = frozenset(
    ("braking_deficit_s", "braking_deficit_max_pct", "braking_deficit_episodes", "braking_deficit_nm")
)


def judges_integrity(scenario: ScenarioConfig | None) -> bool:
    """Whether the scenario's criteria judge the braking deficit, replacing the default criterion."""
    return scenario is not None and any(
        c.summary in INTEGRITY_SUBJECTS or c.signal in INTEGRITY_SUBJECTS or c.minus in INTEGRITY_SUBJECTS
        for c in scenario.criteria
    )


def scenario_rows(signals: dict[str, np.ndarray], duration_s: float, dt_s: float) -> dict[str, np.ndarray]:
    """The rows of a daemon's record up to its scenario's end (it idled after): what the criteria judge."""
    end = np.searchsorted(signals["t_s"], duration_s + 0.5 * dt_s, side="right")
    return {k: v[:end] for k, v in signals.items()}


def judge(
    summary: dict[str, Any],
    criteria: tuple[Criterion, ...],
    signals: Mapping[str, np.ndarray],
    others: Mapping[str, RunData] | None = None,
) -> tuple[Result, ...]:
    """A scenario's criteria on a finished run: every result into the summary, failures into its checks
    and verdict. Criteria that compare with another run are judged only with `others` (the session's
    earlier runs by scenario name, which the pytest plugin has); a summary judged before without them
    (by the CLI) gets only their failures added."""
    results = evaluate(criteria, dict(signals), summary, others=others)
    summary.update(criteria_report(results))
    compares = {c.name for c in criteria if c.compare is not None}
    failed = [r.message for r in results if r.passed is False and (others is None or r.name in compares)]
    summary["failed_checks"] = [*summary.get("failed_checks", []), *failed]
    summary["verdict"] = "fail" if summary["failed_checks"] else "pass"
    return results
