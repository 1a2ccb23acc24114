"""The HEV powertrain and brake rig of Fig. 10, composed and stepped at a fixed rate (pure: no clock, bus or file)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from hil.params import param, require
from hil.plant import battery, clutch, cvt, engine, motor, vehicle, wheel_brakes
from hil.plant.accumulator import AccumulatorParams, fluid_cm3, fluid_step_cm3, pressure_bar
from hil.plant.battery import BatteryParams
from hil.plant.clutch import ClutchParams
from hil.plant.cvt import CvtParams
from hil.plant.engine import EngineParams
from hil.plant.hev_strategy import COAST, StrategyParams, split
from hil.plant.master_cylinder import MasterCylinderParams, pedal_travel_mm, static_pressure_bar
from hil.plant.motor import MotorParams
from hil.plant.reducing_valve import ReducingValveParams, regulated_pressure_bar
from hil.plant.stroke_simulator import StrokeSimulatorParams
from hil.plant.stroke_simulator import volume_cm3 as simulator_volume_cm3
from hil.plant.table import Rows
from hil.plant.vehicle import VehicleParams
from hil.plant.wheel_brakes import WheelBrakeParams
from hil.units import RPM


@dataclass(frozen=True)
class PlantParams:
    vehicle: VehicleParams
    engine: EngineParams
    motor: MotorParams
    battery: BatteryParams
    cvt: CvtParams
    strategy: StrategyParams
    master_cylinder: MasterCylinderParams
    stroke_simulator: StrokeSimulatorParams
    wheel_brakes: WheelBrakeParams
    reducing_valve: ReducingValveParams
    accumulator: AccumulatorParams
    clutch: ClutchParams
    auxiliary_electrical_load_w: float = param(
        "12 V system load on the traction battery (DC-DC)",
        ge=0,
        within=(0, 5000),
        unit="W",
        why="0: none; a car's 12 V network draws 0.2-2 kW, its DC-DC converter gives at most a few kW",
    )

    def __post_init__(self) -> None:
        # values of two blocks that contradict each other (each block checks its own)
        require(
            self.motor.max_speed_rpm >= self.engine.max_speed_rpm,
            "motor.max_speed_rpm",
            f"must be at least engine.max_speed_rpm ({self.engine.max_speed_rpm:g} r/min): the motor is on the "
            "engine's shaft, which the engine spins up to its rev limit",
        )
        b = self.battery
        require(
            b.soc_min_pct < self.strategy.target_soc_pct < b.soc_max_pct,
            "strategy.target_soc_pct",
            f"must lie within the battery's usable range ({b.soc_min_pct:g}-{b.soc_max_pct:g} %)",
        )
        require(
            self.wheel_brakes.effective_radius_m < self.vehicle.tyre_radius_m,
            "wheel_brakes.effective_radius_m",
            f"must be below vehicle.tyre_radius_m ({self.vehicle.tyre_radius_m:g} m): the brake is inside the wheel",
        )
        acc = self.accumulator
        require(
            acc.leakage_cm3_s < acc.pump_flow_cm3_s,
            "accumulator.leakage_cm3_s",
            f"must be below accumulator.pump_flow_cm3_s ({acc.pump_flow_cm3_s:g} cm3/s): the pump could never "
            "charge it",
        )


class PlantInputs(NamedTuple):
    """What the driver and the rig drivers give the plant for one step."""

    accelerator: float = 0.0  # drive pedal opening A_p, 0..1
    brake_pedal_force_n: float = 0.0
    master_cylinder_override_bar: float | None = None  # a replayed pressure trace replaces pedal + booster
    regen_torque_request_nm: float = 0.0  # braking torque asked of the motor (>= 0), from the BCU
    front_valve_active: bool = False  # False: isolation valve open, front pressure follows the master cylinder
    front_pressure_command_bar: float = 0.0  # reducing valve set point while active
    pump_on: bool = False
    grade_rad: float = 0.0


class PlantState(NamedTuple):
    """The integrated states and, for recording and tests, the signals of the step that produced them."""

    t_s: float
    distance_m: float
    speed_mps: float
    ratio: float
    soc: float  # fraction
    master_cylinder_bar: float
    front_bar: float
    rear_bar: float
    accumulator_fluid_cm3: float
    accumulator_bar: float
    fuel_g: float
    traction_j: float  # shaft work delivered to the wheels
    powertrain_braking_j: float  # work the wheels gave back to the shaft (regen and engine braking)
    friction_braking_j: float
    regen_battery_j: float  # electrical energy from the motor into the DC bus while regen is applied
    battery_cell_j: float  # energy taken from the cells, OCV * I
    battery_terminal_j: float
    battery_loss_j: float
    # signals of the last step
    engine_speed_rad_s: float = 0.0
    engine_torque_nm: float = 0.0
    motor_torque_nm: float = 0.0
    regen_torque_nm: float = 0.0  # braking torque the motor applied for the BCU's request (>= 0)
    regen_available_nm: float = 0.0  # what the motor and battery could take at this speed
    motor_power_w: float = 0.0  # DC power, positive drawn
    battery_current_a: float = 0.0
    battery_ocv_v: float = 0.0
    battery_r_ohm: float = 0.0
    battery_power_w: float = 0.0  # terminal power, positive discharging
    charge_limit_w: float = 0.0
    discharge_limit_w: float = 0.0
    ratio_desired: float = 0.0
    fuel_rate_g_s: float = 0.0
    front_brake_torque_nm: float = 0.0
    rear_brake_torque_nm: float = 0.0
    wheel_force_n: float = 0.0  # from the powertrain, positive driving
    road_load_n: float = 0.0
    accel_mps2: float = 0.0
    front_valve_active: bool = False
    clutch_locked: bool = False
    # the energy ledger's accumulators (docs/energy.md), J, cumulative like the energies above: a stop's
    # ledger is the difference of two samples
    road_load_j: float = 0.0  # rolling and aerodynamic resistance x distance
    climb_j: float = 0.0  # potential energy gained (the grade's part of F_L x distance)
    front_friction_j: float = 0.0  # the front axle's share of friction_braking_j
    engine_drag_j: float = 0.0  # at the shaft: fuel-cut friction and T_LOSS while the wheels drive it
    driveline_loss_j: float = 0.0  # CVT and final drive: the shaft's work less the wheels' (eq. 6's eta)
    regen_shaft_j: float = 0.0  # the motor's regen torque x shaft speed
    regen_wheel_j: float = 0.0  # the same at the wheels, through 1/(eta_T eta_D) (eq. 6 as implemented)
    # the start clutch (hil/plant/clutch.py): the torque it passed in the last step, referred to eq. (6)'s
    # driving efficiency (so the wheels' force is continuous when it starts to slip), and its energies
    clutch_torque_nm: float = 0.0
    clutch_in_j: float = 0.0  # the shaft's work into the slipping clutch (at idle speed)
    clutch_slip_j: float = 0.0  # what the slip turned into heat: torque x (idle - the CVT side's speed)


class PlantFaults(NamedTuple):
    """Faults of the plant's parts, as hil/faults.py names them (hil/runtime/faults.py injects them with
    Plant.inject); every default is the healthy part."""

    valve: str = ""  # the reducing valve while it regulates: "", "stuck_closed" (holds), "stuck_at" (a pressure)
    valve_stuck_bar: float = 0.0
    valve_lag_factor: float = 1.0  # its lag times this
    valve_leak_bar_s: float = 0.0  # the regulated front pressure falls by this
    pump_dead: bool = False  # driven, but delivers nothing
    accumulator_leak_cm3_s: float = 0.0  # on top of the steady leakage
    precharge_bar: float | None = None  # the gas pre-charge lost down to this
    motor_max_nm: float = math.inf  # derated
    motor_dead: bool = False  # no torque whatever it is asked
    motor_lag_s: float = 0.0  # its braking torque follows the request with this first-order lag
    clutch_open_kmh: float = 0.0  # the clutch opens below this vehicle speed (healthy: at engine idle only)
    charge_limit_w: float = math.inf  # the battery's charge-power limit at most this


HEALTHY = PlantFaults()


def signals(p: PlantParams, s: PlantState) -> dict[str, float]:
    """Every recorded signal: the state's fields and what follows from them (computed only when recorded)."""
    out = dict(zip(PlantState._fields, (float(x) for x in s)))
    i, ocv, r = s.battery_current_a, s.battery_ocv_v, s.battery_r_ohm
    out["battery_voltage_v"] = ocv - i * r if ocv > 0.0 else 0.0
    out["battery_efficiency"] = battery.efficiency(ocv, r, i) if ocv > 0.0 else 1.0
    out["motor_efficiency"] = motor.efficiency(p.motor, s.motor_torque_nm, s.engine_speed_rad_s)
    out["motor_current_a"] = motor.current_a(p.motor, s.motor_torque_nm)
    wb = p.wheel_brakes
    sim = simulator_volume_cm3(p.stroke_simulator, s.master_cylinder_bar) if s.front_valve_active else 0.0
    front = 0.0 if s.front_valve_active else wb.front_volume(s.front_bar)
    out["simulator_cm3"] = sim
    out["front_calipers_cm3"] = wb.front_volume(s.front_bar)
    out["pedal_travel_mm"] = pedal_travel_mm(p.master_cylinder, sim + front + wb.rear_volume(s.rear_bar))
    out["speed_kmh"] = s.speed_mps * 3.6
    out["engine_speed_rpm"] = s.engine_speed_rad_s / RPM
    out["soc_pct"] = s.soc * 100.0
    return out


class MechInputs(NamedTuple):
    """Held over one step: what the fast mechanical ODE (speed, ratio, SOC, distance) needs."""

    shaft_torque_nm: float  # into the CVT: T_e + T_m - T_LOSS (clutch locked) or the slip torque
    shaft_inertia_kg_m2: float  # 0 while the clutch is open or slipping
    motor_torque_nm: float
    idle_rad_s: float | None  # shaft speed while not locked (None: locked, w = i N v / R)
    brake_force_n: float  # friction brakes of all four wheels at the tyre, opposing motion
    ratio_desired: float
    sin_grade: float
    cos_grade: float
    ocv_v: float
    r_ohm: float
    aux_w: float


_new_state = tuple.__new__  # builds a NamedTuple from a tuple without the keyword-capable __new__

Derivatives = Callable[[float, float, float, MechInputs], tuple[float, float, float, float]]


def reference_derivatives(
    p: PlantParams, v: float, ratio: float, soc: float, h: MechInputs
) -> tuple[float, float, float, float]:
    """d/dt of (speed, ratio, SOC, distance) composed from the block modules: eqs. (6), (10), (9)."""
    v = v if v > 0.0 else 0.0
    gear = p.vehicle.final_drive_ratio / p.vehicle.tyre_radius_m
    w = ratio * gear * v if h.idle_rad_s is None else h.idle_rad_s
    di = cvt.ratio_rate_per_s(p.cvt, ratio, h.ratio_desired, ratio * gear * v)
    dv = vehicle.acceleration_mps2(
        p.vehicle,
        v,
        ratio,
        di,
        h.shaft_torque_nm,
        h.shaft_inertia_kg_m2,
        h.brake_force_n * p.vehicle.tyre_radius_m,
        math.atan2(h.sin_grade, h.cos_grade),
    )
    power = motor.electrical_power_w(p.motor, h.motor_torque_nm, w) + h.aux_w
    current = battery.current_a(h.ocv_v, h.r_ohm, power)
    return dv, di, battery.soc_rate_per_s(p.battery, h.ocv_v, current), v


def compiled_derivatives(p: PlantParams) -> Derivatives:
    """The same right-hand side as reference_derivatives with every parameter folded into a closure.

    Six nested calls and two dozen attribute look-ups per evaluation cost more than the physics at
    1 kHz x 4 RK stages; tests hold this equal to the reference at random points.
    """
    vp, cp, mp = p.vehicle, p.cvt, p.motor
    big_n, radius = vp.final_drive_ratio, vp.tyre_radius_m
    gear = n_over_r = big_n / radius
    eta_fw = vp.cvt_efficiency * vp.final_drive_efficiency
    eta_bw = 1.0 / eta_fw
    m_static = vp.mass_kg + vp.wheel_inertia_kg_m2 / (radius * radius)
    m_g = vp.mass_kg * vp.gravity_m_s2
    crr_mg = m_g * vp.rolling_resistance_coefficient
    aero = 0.5 * vp.air_density_kg_m3 * vp.drag_coefficient * vp.frontal_area_m2
    r_min, r_max, k_f, f_lim = cp.ratio_min, cp.ratio_max, cp.thrust_gain_n, cp.thrust_limit_n
    di_top = cp.max_ratio_rate_per_s
    b = cp.b
    b_x0, b_inv, b_ys, b_last = b.x0, b.inv_dx, b.ys, b.last  # Table.__call__, inlined below
    kc, ki, kw, k0 = (
        mp.copper_loss_w_per_nm2,
        mp.iron_loss_w_per_rad_s,
        mp.windage_loss_w_per_rad3_s3,
        mp.inverter_loss_w,
    )
    soc_scale = -1.0 / (3.6e6 * p.battery.capacity_kwh)
    sqrt = math.sqrt

    def derivatives(v: float, ratio: float, soc: float, h: MechInputs) -> tuple[float, float, float, float]:
        shaft_t, j, t_m, w_idle, brake_f, i_d, sin_g, cos_g, ocv, r, aux = h
        if v < 0.0:
            v = 0.0
        g = ratio * gear
        w_p = g * v
        # eq. (10): thrust offset from the ratio error, b(i) from its table
        off = k_f * (ratio - i_d)
        off = f_lim if off > f_lim else (-f_lim if off < -f_lim else off)
        x = (ratio - b_x0) * b_inv
        if x <= 0.0:
            bi = b_ys[0]
        else:
            k = int(x)
            bi = b_ys[b_last] if k >= b_last else b_ys[k] + (b_ys[k + 1] - b_ys[k]) * (x - k)
        di = -bi * w_p * off
        di = di_top if di > di_top else (-di_top if di < -di_top else di)
        if (ratio >= r_max and di > 0.0) or (ratio <= r_min and di < 0.0):
            di = 0.0
        # eq. (6)
        eta = eta_fw if shaft_t >= 0.0 else eta_bw
        road = (crr_mg * cos_g if v > 0.0 else 0.0) + aero * v * v + m_g * sin_g
        if j == 0.0:  # clutch open or slipping: the shaft's inertia is not on the wheels
            force = g * shaft_t * eta - road - brake_f
            m_eff = m_static
        else:
            force = g * shaft_t * eta - road - brake_f - eta * n_over_r * g * di * j * v
            m_eff = m_static + eta * g * g * j
        dv = 0.0 if v <= 0.0 and force <= 0.0 else force / m_eff
        # motor loss map, battery current, eq. (9)
        w = w_p if w_idle is None else w_idle
        if w < 0.0:
            w = 0.0
        pw = aux if t_m == 0.0 else t_m * w + kc * t_m * t_m + ki * w + kw * w * w * w + k0 + aux
        disc = ocv * ocv - 4.0 * r * pw
        current = (ocv - sqrt(disc if disc > 0.0 else 0.0)) / (2.0 * r)
        return dv, di, soc_scale * ocv * current, v

    return derivatives


def rk4(
    f: Derivatives,
    v: float,
    ratio: float,
    soc: float,
    x: float,
    h: MechInputs,
    dt: float,
    ratio_min: float,
    ratio_max: float,
) -> tuple[float, float, float, float]:
    """One classical RK4 step of f; speed is kept >= 0 (no reversing), the ratio within its stops."""
    half = 0.5 * dt
    a1, b1, c1, d1 = f(v, ratio, soc, h)
    a2, b2, c2, d2 = f(v + half * a1, ratio + half * b1, soc + half * c1, h)
    a3, b3, c3, d3 = f(v + half * a2, ratio + half * b2, soc + half * c2, h)
    a4, b4, c4, d4 = f(v + dt * a3, ratio + dt * b3, soc + dt * c3, h)
    sixth = dt / 6.0
    v1 = v + sixth * (a1 + 2.0 * (a2 + a3) + a4)
    ratio1 = ratio + sixth * (b1 + 2.0 * (b2 + b3) + b4)
    ratio1 = ratio_max if ratio1 > ratio_max else (ratio_min if ratio1 < ratio_min else ratio1)
    return (
        v1 if v1 > 0.0 else 0.0,
        ratio1,
        soc + sixth * (c1 + 2.0 * (c2 + c3) + c4),
        x + sixth * (d1 + 2.0 * (d2 + d3) + d4),
    )


def heun(
    f: Derivatives,
    v: float,
    ratio: float,
    soc: float,
    x: float,
    h: MechInputs,
    dt: float,
    ratio_min: float,
    ratio_max: float,
) -> tuple[float, float, float, float]:
    """One explicit trapezoidal (Heun, 2nd order) step of f, with the same limits as rk4.

    The fastest mechanical time constant (CVT shift, 0.1-0.3 s) spans 100+ steps of 1 ms, so the
    local error (dt/tau)^3/6 is below 1e-6 of the state: RK4's two extra stages buy nothing
    measurable and cost half the plant's budget (see tests/unit/plant/test_integrator.py).
    """
    a1, b1, c1, d1 = f(v, ratio, soc, h)
    a2, b2, c2, d2 = f(v + dt * a1, ratio + dt * b1, soc + dt * c1, h)
    half = 0.5 * dt
    v1 = v + half * (a1 + a2)
    ratio1 = ratio + half * (b1 + b2)
    ratio1 = ratio_max if ratio1 > ratio_max else (ratio_min if ratio1 < ratio_min else ratio1)
    return v1 if v1 > 0.0 else 0.0, ratio1, soc + half * (c1 + c2), x + half * (d1 + d2)


Integrator = Callable[
    [Derivatives, float, float, float, float, MechInputs, float, float, float], tuple[float, float, float, float]
]
INTEGRATORS: dict[str, Integrator] = {"heun": heun, "rk4": rk4}


class Plant:
    """The plant and its fixed step. Integration per state:

    - speed, CVT ratio, SOC and distance: Heun (default) or classical RK4 on eqs. (6), (10), (9),
      with the actuator torques, brake torque and battery OCV/R held over the step (a 1 ms
      zero-order hold, as the ECUs apply them; OCV moves < 1e-5 V/step);
    - first-order lags (master cylinder, lines, valve): the exact discrete solution for an input held
      over the step, 1 - exp(-dt/tau), then the valve's rate limit;
    - fuel and energies: quadrature per step (held force x distance travelled, which is exact for a
      held force).
    """

    def __init__(self, params: PlantParams, dt_s: float = 1e-3, integrator: str | Integrator = "heun") -> None:
        if not 0.0 < dt_s <= 0.01:
            raise ValueError(f"plant step must be in (0, 10 ms], got {dt_s} s")
        if isinstance(integrator, str) and integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator {integrator!r} (known: {', '.join(INTEGRATORS)})")
        self.params = params
        self.dt_s = dt_s
        p = params
        self.derivatives = compiled_derivatives(p)
        self._alpha_mc = 1.0 - math.exp(-dt_s / p.master_cylinder.pressure_lag_s)
        self._alpha_front = 1.0 - math.exp(-dt_s / p.wheel_brakes.front_line_lag_s)
        self._alpha_rear = 1.0 - math.exp(-dt_s / p.wheel_brakes.rear_line_lag_s)
        self._alpha_valve = 1.0 - math.exp(-dt_s / p.reducing_valve.lag_s)
        self._valve_step = p.reducing_valve.rate_limit_bar_s * dt_s
        self._rear_ratio = p.wheel_brakes.rear_pressure_ratio
        self._w_idle = p.engine.idle_speed_rpm * RPM
        self._system_power_w = engine.max_power_w(p.engine) + p.motor.max_power_kw * 1e3
        self._gear = p.vehicle.final_drive_ratio / p.vehicle.tyre_radius_m
        self._j_shaft = p.engine.inertia_kg_m2 + p.motor.inertia_kg_m2
        self._j_motor = p.motor.inertia_kg_m2
        self._coast_nm = p.strategy.coast_regen_nm
        self._decouple = p.strategy.decouple_engine_in_fuel_cut
        self._w_engine_max = p.engine.max_speed_rpm * RPM
        w_i = p.engine.idle_speed_rpm * RPM
        self._idle_fuel_g_s = engine.fuel_rate_g_s(
            p.engine, 0.0, w_i, engine.friction_torque_nm(p.engine, w_i), p.engine.curve(w_i)
        )
        self._front_nm_per_bar = wheel_brakes.axle_torque_nm(p.wheel_brakes, 1.0, True)
        self._rear_nm_per_bar = wheel_brakes.axle_torque_nm(p.wheel_brakes, 1.0, False)
        bp = p.battery
        self._soc_min = bp.soc_min_pct / 100.0
        self._soc_max = bp.soc_max_pct / 100.0
        soc_cells = 2000
        self._soc_rows = Rows(
            0.0,
            float(soc_cells),
            [
                (
                    bp.ocv(x),
                    bp.r_dis(x),
                    bp.r_chg(x),
                    battery.charge_limit_w(bp, min(x, self._soc_max * 0.999999)),
                    battery.discharge_limit_w(bp, max(x, self._soc_min * 1.000001)),
                )
                for x in (float(g) for g in np.linspace(0.0, 1.0, soc_cells + 1))
            ],
        )
        self._integrator = INTEGRATORS[integrator] if isinstance(integrator, str) else integrator
        # shaft-speed tables: full-load curve, motor envelope (Fig. 2), friction; beyond the top: fuel cut
        w_top = max(p.engine.max_speed_rpm, p.motor.max_speed_rpm) * RPM
        w_cells = 2000
        # one grid index for the three (grid spacing under 0.5 rad/s: interpolation error < 1e-3 N m)
        self._shaft_rows = Rows(
            0.0,
            w_cells / w_top,
            [
                (p.engine.curve(w), motor.available_torque_nm(p.motor, w), engine.friction_torque_nm(p.engine, w))
                for w in (float(x) for x in np.linspace(0.0, w_top, w_cells + 1))
            ],
        )
        self._shaft_at = self._shaft_rows.at
        vp = p.vehicle
        self._m_g = vp.mass_kg * vp.gravity_m_s2
        self._crr_mg = self._m_g * vp.rolling_resistance_coefficient
        self._aero = 0.5 * vp.air_density_kg_m3 * vp.drag_coefficient * vp.frontal_area_m2
        self._cell_j_per_soc = 3.6e6 * p.battery.capacity_kwh
        self._m_static = p.vehicle.mass_kg + p.vehicle.wheel_inertia_kg_m2 / p.vehicle.tyre_radius_m**2
        self._eta = vp.cvt_efficiency * vp.final_drive_efficiency  # eta_T eta_D of eq. (6)
        self._eta_bw = 1.0 / self._eta
        self._clutch_step = p.clutch.torque_rate_nm_s * dt_s
        self._resume_step = p.engine.fuel_resume_rate_nm_s * dt_s
        self.inject(HEALTHY)

    def inject(self, faults: PlantFaults) -> None:
        """The faults of the plant's parts from the next step on (HEALTHY: none)."""
        p = self.params
        self.injected = faults
        self.faults = None if faults == HEALTHY else faults
        acc = p.accumulator
        if faults.precharge_bar is not None or faults.accumulator_leak_cm3_s:
            acc = dataclasses.replace(
                acc,
                precharge_bar=acc.precharge_bar
                if faults.precharge_bar is None
                else min(faults.precharge_bar, acc.precharge_bar),
                leakage_cm3_s=acc.leakage_cm3_s + faults.accumulator_leak_cm3_s,
            )
        self._accumulator = acc
        self._alpha_valve_fault = 1.0 - math.exp(-self.dt_s / (p.reducing_valve.lag_s * faults.valve_lag_factor))
        self._alpha_motor = 1.0 - math.exp(-self.dt_s / faults.motor_lag_s) if faults.motor_lag_s > 0.0 else 1.0
        self._clutch_open_mps = faults.clutch_open_kmh / 3.6

    def _battery_at(self, soc: float) -> tuple[float, float, float, float, float]:
        """OCV, discharge and charge resistance, charge and discharge limit at an SOC: one grid index for
        all five (the limits are smooth between the SOC cut-offs, which are applied exactly)."""
        ocv, rd, rc, cl, dl = self._soc_rows.at(soc)
        return ocv, rd, rc, 0.0 if soc >= self._soc_max else cl, 0.0 if soc <= self._soc_min else dl

    def initial_state(
        self, soc_pct: float, speed_mps: float = 0.0, ratio: float | None = None, accumulator_bar: float | None = None
    ) -> PlantState:
        """At rest (or rolling at speed_mps), brakes released, the accumulator charged as configured."""
        p = self.params
        acc = p.accumulator.initial_bar if accumulator_bar is None else accumulator_bar
        fluid = fluid_cm3(p.accumulator, acc)
        return PlantState(
            0.0,
            0.0,
            speed_mps,
            p.cvt.ratio_max if ratio is None else ratio,
            soc_pct / 100.0,
            0.0,
            0.0,
            0.0,
            fluid,
            pressure_bar(p.accumulator, fluid),
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        )

    def _faulty_valve(self, f: PlantFaults, front0: float, command: float, acc0: float, dt: float) -> float:
        """The regulated front pressure after one step with the reducing valve's faults."""
        if f.valve == "stuck_closed":
            out = front0  # neither fills from the accumulator nor dumps to the reservoir
        else:
            target = f.valve_stuck_bar if f.valve == "stuck_at" else command
            out = regulated_pressure_bar(front0, target, acc0, self._alpha_valve_fault, self._valve_step)
        out -= f.valve_leak_bar_s * dt
        return out if out > 0.0 else 0.0

    # -- one plant step ----------------------------------------------------------------------------

    def step(self, s: PlantState, u: PlantInputs) -> PlantState:
        """Advance the plant by dt_s with the inputs u held; returns the new state and its signals."""
        p = self.params
        dt = self.dt_s
        # locals instead of NamedTuple attribute look-ups: this runs 1000 times a simulated second
        (
            t_s,
            x0,
            v,
            ratio,
            soc,
            mc0,
            front0,
            rear0,
            fluid0,
            acc0,
            fuel0,
            traction0,
            pt_braking0,
            friction0,
            regen0,
            cell0,
            terminal0,
            loss0,
        ) = s[:18]
        accelerator, brake_force, override, regen_request, valve_active, front_command, pump_on, grade = u
        f = self.faults  # None: every part healthy (the fast path)

        # brake hydraulics: master cylinder, rear line, front via isolation valve or reducing valve
        wb = p.wheel_brakes
        drawn = 0.0
        if override is not None:
            p_mc = override if override > 0.0 else 0.0
        elif brake_force > 0.0 or mc0 > 0.0:
            p_mc = mc0 + (static_pressure_bar(p.master_cylinder, brake_force) - mc0) * self._alpha_mc
            if p_mc < 1e-9:
                p_mc = 0.0  # end the exponential tail instead of stepping it for ever
        else:
            p_mc = 0.0
        if p_mc == 0.0 and rear0 == 0.0:
            p_rear = 0.0
        else:
            p_rear = rear0 + (p_mc * self._rear_ratio - rear0) * self._alpha_rear
            if p_rear < 1e-9:
                p_rear = 0.0
        if valve_active:
            if f is None:
                p_front = regulated_pressure_bar(front0, front_command, acc0, self._alpha_valve, self._valve_step)
            else:
                p_front = self._faulty_valve(f, front0, front_command, acc0, dt)
            if p_front > front0:  # the valve fills the front calipers from the accumulator
                drawn = wb.front_volume(p_front) - wb.front_volume(front0)
        elif p_mc == 0.0 and front0 == 0.0:
            p_front = 0.0
        else:
            p_front = front0 + (p_mc - front0) * self._alpha_front
            if p_front < 1e-9:
                p_front = 0.0
        acc = self._accumulator
        fluid = fluid_step_cm3(acc, fluid0, acc0, pump_on and (f is None or not f.pump_dead), drawn, dt)
        p_acc = pressure_bar(acc, fluid)
        if p_front > p_acc and valve_active:
            p_front = p_acc  # the draw just lowered the supply: the valve cannot deliver more than it has
        # trapezoid of the pressures over the step
        t_front = 0.5 * (front0 + p_front) * self._front_nm_per_bar
        t_rear = 0.5 * (rear0 + p_rear) * self._rear_nm_per_bar

        # powertrain operating point at the start of the step
        w_wheel_shaft = ratio * self._gear * v
        locked = w_wheel_shaft >= self._w_idle
        if f is not None and v < self._clutch_open_mps:
            locked = False
        w = w_wheel_shaft if locked else self._w_idle
        ocv, r_dis, r_chg, chg_lim, dis_lim = self._battery_at(soc)
        t_e_max, m_avail, t_fric = self._shaft_at(w)
        if f is not None:
            chg_lim = chg_lim if chg_lim < f.charge_limit_w else f.charge_limit_w
            m_avail = 0.0 if f.motor_dead else (m_avail if m_avail < f.motor_max_nm else f.motor_max_nm)
        pe = p.engine
        plan = (
            COAST
            if accelerator <= 0.0
            else split(
                p.strategy, accelerator, self._system_power_w, w, soc * 100.0, t_e_max, m_avail, dis_lim, chg_lim
            )
        )
        fuelled = plan.fuelled or not locked or w <= 1.05 * self._w_idle
        # in fuel cut with the engine decoupled, it idles off the shaft (no drag, its idle fuel)
        decoupled = not fuelled and self._decouple and w < self._w_engine_max
        t_e = (
            0.0 if decoupled else engine.brake_torque_nm(pe, plan.engine_torque_request_nm, w, t_e_max, t_fric, fuelled)
        )
        prev_te = s.engine_torque_nm
        if accelerator <= 0.0 and prev_te < 0.0 and t_e > prev_te + self._resume_step and not decoupled:
            t_e = prev_te + self._resume_step  # fuel returns at idle: the torque comes back along a ramp
        regen_avail = 0.0
        if locked:
            batt_nm = chg_lim / w
            regen_avail = m_avail if m_avail < batt_nm else batt_nm
        regen = regen_request
        if accelerator <= 0.0 and p_mc == 0.0 and regen < self._coast_nm:
            regen = self._coast_nm  # coast regen: both pedals released (a resting foot makes no pressure)
        if f is not None and f.motor_lag_s > 0.0:  # a slow motor: its torque follows the request late
            regen = s.regen_torque_nm + (regen - s.regen_torque_nm) * self._alpha_motor
        regen = regen_avail if regen > regen_avail else (regen if regen > 0.0 else 0.0)
        t_m = plan.motor_torque_nm - regen
        if t_m < -m_avail:
            t_m = -m_avail
        if locked:
            t_shaft = t_e + t_m - pe.aux_loss_nm
            j_shaft = self._j_motor if decoupled else self._j_shaft
        else:  # the clutch slips with the shaft held at idle: engaging for a launch, releasing otherwise
            drive = t_e + t_m - pe.aux_loss_nm if accelerator > 0.0 else 0.0
            # (a clutch opened above idle by a fault passes nothing: the idling engine is the slower side)
            slips = w_wheel_shaft < self._w_idle
            t_shaft = clutch.slip_torque_nm(s.clutch_torque_nm, drive, self._clutch_step) if slips else 0.0
            j_shaft = 0.0
            if accelerator <= 0.0:  # releasing: the idling engine gives what the clutch still passes
                t_e = t_shaft + pe.aux_loss_nm - t_m
            elif t_shaft < drive:  # engaging: the shaft held at idle gives only what passes, the motor first
                excess = drive - t_shaft
                cut = t_m if t_m < excess else excess
                if cut > 0.0:
                    t_m -= cut
                    excess -= cut
                t_e -= excess
        vp = p.vehicle
        i_d = cvt.desired_ratio(p.cvt, pe.ool(plan.engine_power_w), v, vp.tyre_radius_m, vp.final_drive_ratio)
        aux = p.auxiliary_electrical_load_w
        m_power = motor.electrical_power_w(p.motor, t_m, w)
        terminal = m_power + aux
        r = r_dis if terminal >= 0.0 else r_chg
        brake_nm = t_front + t_rear
        sin_g, cos_g = (0.0, 1.0) if grade == 0.0 else (math.sin(grade), math.cos(grade))
        # a plain tuple in MechInputs order: the derivative unpacks it (a NamedTuple costs 0.5 us more)
        h: MechInputs = (
            t_shaft,
            j_shaft,
            t_m,
            None if locked else self._w_idle,
            brake_nm / vp.tyre_radius_m,
            i_d,
            sin_g,
            cos_g,
            ocv,
            r,
            aux,
        )  # type: ignore[assignment]
        v1, ratio1, soc1, x1 = self._integrator(
            self.derivatives, v, ratio, soc, x0, h, dt, p.cvt.ratio_min, p.cvt.ratio_max
        )

        # bookkeeping: forces held over the step times the distance it covered
        dx = x1 - x0
        accel = (v1 - v) / dt
        v_mid = 0.5 * (v + v1)
        rolling_aero = (self._crr_mg * cos_g if v_mid > 0.0 else 0.0) + self._aero * v_mid * v_mid
        climb_n = self._m_g * sin_g
        road = rolling_aero + climb_n
        friction_n = brake_nm / vp.tyre_radius_m if dx > 0.0 else 0.0
        front_n = t_front / vp.tyre_radius_m if dx > 0.0 else 0.0
        # what the shaft gave the wheels: the car's inertia force plus everything resisting it
        wheel_n = self._m_static * accel + road + friction_n
        # the ledger's driveline loss (docs/energy.md): eq. (6) passes the shaft's work to the wheels times
        # eta while the shaft torque drives and 1/eta while it brakes, so what the shaft gave is the wheels'
        # work over that factor and the driveline kept the difference (either way the work flows)
        driveline = wheel_n * dx * ((self._eta_bw if t_shaft >= 0.0 else self._eta) - 1.0)
        drag = 0.0
        if locked and t_shaft < 0.0 and t_e <= 0.0:
            drag = (pe.aux_loss_nm - t_e) * w * dt
        regen_shaft = regen * w * dt
        if locked:  # what the clutch passed: the shaft's torque less what its inertia took, at eq. (6)'s eta
            w1 = ratio1 * self._gear * v1
            passed = t_shaft - j_shaft * (w1 - w) / dt
            clutch_nm = passed if t_shaft >= 0.0 else passed * self._eta_bw * self._eta_bw
            clutch_in = 0.0
            clutch_slip = 0.0
        else:
            clutch_nm = t_shaft
            clutch_in = t_shaft * w * dt
            clutch_slip = t_shaft * (w - w_wheel_shaft) * dt
        current = battery.current_a(ocv, r, terminal)
        fuel_rate = self._idle_fuel_g_s if decoupled else engine.fuel_rate_g_s(pe, t_e, w, t_fric, t_e_max)
        return _new_state(
            PlantState,
            (
                t_s + dt,
                x1,
                v1,
                ratio1,
                soc1,
                p_mc,
                p_front,
                p_rear,
                fluid,
                p_acc,
                fuel0 + fuel_rate * dt,
                traction0 + (wheel_n * dx if wheel_n > 0.0 else 0.0),
                pt_braking0 - (wheel_n * dx if wheel_n < 0.0 else 0.0),
                friction0 + friction_n * dx,
                regen0 - (m_power * dt if regen > 0.0 and m_power < 0.0 else 0.0),
                cell0 + (soc - soc1) * self._cell_j_per_soc,
                terminal0 + terminal * dt,
                loss0 + current * current * r * dt,
                w,
                t_e,
                t_m,
                regen,
                regen_avail,
                m_power,
                current,
                ocv,
                r,
                terminal,
                chg_lim,
                dis_lim,
                i_d,
                fuel_rate,
                t_front,
                t_rear,
                wheel_n,
                road,
                accel,
                valve_active,
                locked,
                s.road_load_j + rolling_aero * dx,
                s.climb_j + climb_n * dx,
                s.front_friction_j + front_n * dx,
                s.engine_drag_j + drag,
                s.driveline_loss_j + driveline,
                s.regen_shaft_j + regen_shaft,
                s.regen_wheel_j + regen_shaft * self._eta_bw,
                clutch_nm,
                s.clutch_in_j + clutch_in,
                s.clutch_slip_j + clutch_slip,
            ),
        )
