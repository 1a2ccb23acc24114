"""What a run record holds: every signals.csv column with its unit and the getter that samples it from the
bench, and the numbers of summary.json (the names a scenario's criteria may use)."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple, Protocol

from hil.plant.plant import PlantInputs, PlantState
from hil.units import KMH_PER_MPS, RPM


class BenchView(Protocol):
    """What the record samples: the bench's plant state, its inputs and what the rig and the BCU link know."""

    @property
    def t(self) -> float: ...

    target_mps: float
    state: PlantState
    inputs: PlantInputs
    reading: float  # the emulated sensor's master cylinder reading; NaN: not available
    bcu_healthy: bool
    braking_demand_nm: float
    braking_deficit_nm: float


class Column(NamedTuple):
    name: str  # the unit is the name's suffix
    unit: str
    doc: str
    get: str  # the getter: an expression of `b`, a BenchView (compiled below, all columns into one function)


COLUMNS_SPEC: tuple[Column, ...] = (
    Column("t_s", "s", "simulated time", "b.t"),
    Column("target_speed_kmh", "km/h", "the schedule's speed", "b.target_mps * KMH_PER_MPS"),
    Column("speed_kmh", "km/h", "vehicle speed", "b.state.speed_mps * KMH_PER_MPS"),
    Column("distance_m", "m", "distance travelled", "b.state.distance_m"),
    Column("accelerator", "1", "drive pedal opening 0..1", "b.inputs.accelerator"),
    Column("brake_pedal_force_n", "N", "brake pedal force", "b.inputs.brake_pedal_force_n"),
    Column("master_cylinder_bar", "bar", "master cylinder pressure", "b.state.master_cylinder_bar"),
    Column("sensor_bar", "bar", "the emulated sensor's reading (NaN: not available)", "b.reading"),
    Column("front_bar", "bar", "front wheel cylinder pressure", "b.state.front_bar"),
    Column("rear_bar", "bar", "rear wheel cylinder pressure", "b.state.rear_bar"),
    Column("accumulator_bar", "bar", "accumulator pressure", "b.state.accumulator_bar"),
    Column("pump_on", "1", "pump driver output", "float(b.inputs.pump_on)"),
    Column("valve_active", "1", "reducing valve regulating (0: pass-through)", "float(b.inputs.front_valve_active)"),
    Column(
        "front_command_bar", "bar", "valve driver's front pressure set point", "b.inputs.front_pressure_command_bar"
    ),
    Column(
        "regen_request_nm", "N m", "regen torque applied from the BCU's request", "b.inputs.regen_torque_request_nm"
    ),
    Column("regen_torque_nm", "N m", "regen torque the motor gave", "b.state.regen_torque_nm"),
    Column("motor_torque_nm", "N m", "motor torque", "b.state.motor_torque_nm"),
    Column("engine_torque_nm", "N m", "engine torque", "b.state.engine_torque_nm"),
    Column("engine_speed_rpm", "rpm", "engine (and motor) shaft speed", "b.state.engine_speed_rad_s / RPM"),
    Column("ratio", "1", "CVT ratio", "b.state.ratio"),
    Column("soc_pct", "%", "battery state of charge", "b.state.soc * 100.0"),
    Column("battery_power_w", "W", "battery terminal power, positive discharging", "b.state.battery_power_w"),
    Column("fuel_g", "g", "fuel used", "b.state.fuel_g"),
    Column("front_brake_torque_nm", "N m", "front axle friction torque", "b.state.front_brake_torque_nm"),
    Column("rear_brake_torque_nm", "N m", "rear axle friction torque", "b.state.rear_brake_torque_nm"),
    Column("bcu_healthy", "1", "the BCU's commands pass supervision", "float(b.bcu_healthy)"),
    Column(
        "braking_demand_nm",
        "N m",
        "the driver's braking: the master cylinder through the conventional brakes, at the wheels",
        "b.braking_demand_nm",
    ),
    Column(
        "braking_deficit_nm",
        "N m",
        "the demand minus what the car got (friction and regen at the wheels); > 0: braking lost",
        "b.braking_deficit_nm",
    ),
    Column("clutch_locked", "1", "the clutch closed (0: open or slipping)", "float(b.state.clutch_locked)"),
    Column("charge_limit_w", "W", "the battery's charge-power limit", "b.state.charge_limit_w"),
    # the energy ledger's cumulative energies (docs/energy.md): a stop's ledger is the difference of two rows
    Column("traction_j", "J", "shaft work delivered to the wheels", "b.state.traction_j"),
    Column("powertrain_braking_j", "J", "work the wheels gave the shaft", "b.state.powertrain_braking_j"),
    Column("friction_j", "J", "friction brakes, both axles", "b.state.friction_braking_j"),
    Column("front_friction_j", "J", "friction brakes, front axle", "b.state.front_friction_j"),
    Column("road_load_j", "J", "rolling and aerodynamic resistance", "b.state.road_load_j"),
    Column("climb_j", "J", "potential energy gained on the grade", "b.state.climb_j"),
    Column(
        "engine_drag_j", "J", "engine friction and T_LOSS while the wheels drive the shaft", "b.state.engine_drag_j"
    ),
    Column(
        "driveline_loss_j",
        "J",
        "CVT and final drive loss (the shaft's work less the wheels')",
        "b.state.driveline_loss_j",
    ),
    Column("regen_shaft_j", "J", "the motor's regen torque x shaft speed", "b.state.regen_shaft_j"),
    Column("regen_wheel_j", "J", "regen at the wheels (through 1/(eta_T eta_D))", "b.state.regen_wheel_j"),
    Column(
        "clutch_torque_nm",
        "N m",
        "torque the start clutch passed (referred to eq. 6's eta)",
        "b.state.clutch_torque_nm",
    ),
    Column("clutch_in_j", "J", "the shaft's work into the slipping clutch", "b.state.clutch_in_j"),
    Column("clutch_slip_j", "J", "the slipping clutch's heat", "b.state.clutch_slip_j"),
    Column(
        "battery_terminal_j", "J", "energy from the battery's terminals (< 0: charged)", "b.state.battery_terminal_j"
    ),
    Column("battery_loss_j", "J", "the battery's resistive loss", "b.state.battery_loss_j"),
    Column("battery_cell_j", "J", "energy taken from the cells, OCV x I (< 0: stored)", "b.state.battery_cell_j"),
)
COLUMNS: tuple[str, ...] = tuple(c.name for c in COLUMNS_SPEC)
# one function for the whole row, made from the getters once: a row costs what a hand-written tuple does
row: Callable[[BenchView], tuple[float, ...]] = eval(  # our own constant expressions
    "lambda b: (" + ", ".join(c.get for c in COLUMNS_SPEC) + ",)", {"KMH_PER_MPS": KMH_PER_MPS, "RPM": RPM}
)
row.__doc__ = "One signals.csv row of a BenchView, in COLUMNS order."
_BY_NAME = {c.name: c for c in COLUMNS_SPEC}


def getter(name: str) -> Callable[[BenchView], float]:
    """One column's getter (a fault's trigger reads it every plant step)."""
    get: Callable[[BenchView], float] = eval(
        "lambda b: " + _BY_NAME[name].get, {"KMH_PER_MPS": KMH_PER_MPS, "RPM": RPM}
    )
    return get


# the numbers of summary.json: what a scenario's criteria may name
SUMMARY_KEYS = (
    "duration_s",
    "distance_km",
    "traction_energy_wh",
    "braking_energy_wh",
    "regen_energy_wh",
    "friction_energy_wh",
    "fuel_g",
    "fuel_soc_corrected_g",
    "recoverable_energy_wh",
    "ledger_closure_pct",
    "jerk_braking_p99_mps3",
    "battery_energy_change_wh",
    "net_energy_change_pct",
    "soc_start",
    "soc_end",
    "speed_error_rms_kmh",
    "speed_error_max_kmh",
    "lateness_p99_us",
    "overruns",
    "real_time_factor",
    "can_tx",
    "can_rx",
    "e2e_errors",
    "stale_frames",
    "bcu_timeouts",
    "valve_fallbacks",
    "implausible_commands",
    "pump_starts",
    "dropped_records",
    "braking_deficit_max_pct",
    "braking_deficit_s",
    "braking_deficit_episodes",
    "braking_deficit_tolerance_s",
    "bcu_failsafe_s",
    "bcu_fault_episodes",
    "can_frames_dropped",
    "fault_reaction_max_s",
    "faults_undetected",
)
