"""The bench's plant steps compiled with numba: driver (Fig. 11), plant (Fig. 10, eqs. 5-11), the emulated
pressure sensor and the braking-integrity check, n steps in one call.

The pure-Python modules stay the reference: this kernel transcribes them operation for operation (the same
expressions in the same order, IEEE arithmetic without fast-math), so a run gives the same numbers to the
bit: tests/unit/runtime/test_compiled.py holds the bench's whole state to them step by step, and
tests/integration/test_runtime.py a full UDDS's record. It covers the healthy bench: a run with faults
steps the reference, which carries the faults' models (BenchCore picks). State crosses the call as one
float array (its cells named below), the parameters and tables as another: a numba call costs per
argument, not per value.
"""

from __future__ import annotations

import logging
import math
import os
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from hil.plant.plant import Plant, PlantState
from hil.plant.table import Rows, Table

log = logging.getLogger("hil.compiled")

# -- the state vector's cells ----------------------------------------------------------------------
N_PLANT = len(PlantState._fields)  # 49: PlantState in its field order, bools as 0.0/1.0
(
    U_ACCEL,
    U_BRAKE,
    U_OVERRIDE,  # NaN: none (the pedal and booster make the pressure)
    U_REGEN,
    U_VALVE,
    U_FRONT_CMD,
    U_PUMP,
    U_GRADE,
    D_INTEGRAL,
    D_V_PREV,
    D_ACCEL,
    S_FILTERED,  # NaN: the sensor's lag not started (it settles at the first input)
    S_ANALOG,
    S_READING,
    B_K,  # plant steps done
    B_TARGET,
    B_CONV_FRONT,
    B_DEMAND,
    B_DEFICIT,
    I_MAX_PCT,
    I_DEFICIT_S,
    I_EPISODES,
    I_SINCE,  # NaN: no deficit episode running
    I_COUNTED,
    T_N,
    T_SUM_SQ,
    T_MAX,
    N_STATE,
) = range(N_PLANT, N_PLANT + 28)

# -- the constants vector: scalars first, then the tables (their offsets are scalars too) ------------
_SCALARS = (
    "dt",
    "alpha_mc",
    "alpha_front",
    "alpha_rear",
    "alpha_valve",
    "valve_step",
    "rear_ratio",
    "w_idle",
    "system_power_w",
    "gear",
    "j_shaft",
    "j_motor",
    "coast_nm",
    "decouple",
    "idle_fuel_g_s",
    "front_nm_per_bar",
    "rear_nm_per_bar",
    "soc_min",
    "soc_max",
    "soc_x0",
    "soc_inv_dx",
    "soc_last",
    "shaft_x0",
    "shaft_inv_dx",
    "shaft_last",
    "m_g",
    "crr_mg",
    "aero",
    "cell_j_per_soc",
    "m_static",
    "ratio_min",
    "ratio_max",
    "tyre_radius_m",
    "final_drive",
    "eta_fw",
    "eta_bw",
    "k_f",
    "f_lim",
    "di_top",
    "b_x0",
    "b_inv_dx",
    "b_last",
    "kc",
    "ki",
    "kw",
    "k0",
    "soc_scale",
    "aux_w",
    "aux_loss_nm",
    "engine_max_w",
    "eta_indicated",
    "lhv_j_g",
    "pmep_closed_bar",
    "pmep_open_bar",
    "light_load_loss",
    "displacement_l",
    "ool_x0",
    "ool_inv_dx",
    "ool_last",
    "fv_x0",
    "fv_inv_dx",
    "fv_last",
    # master cylinder, accumulator
    "pedal_ratio",
    "booster_runout_n",
    "booster_assist",
    "return_spring_n",
    "mc_area_m2",
    "acc_v0_cm3",
    "acc_precharge_bar",
    "acc_n",
    "pump_flow_cm3_s",
    "relief_bar",
    "leakage_cm3_s",
    # strategy
    "assist_threshold_w",
    "assist_floor_pct",
    "target_soc_pct",
    "charge_gain_w_per_pct",
    "charge_cap_w",
    # driver
    "kp",
    "ki_drv",
    "kd",
    "kff",
    "preview_s",
    "accel_filter_s",
    "brake_force_max_n",
    "hold_brake_n",
    # sensor
    "sensor_min",
    "sensor_max",
    "sensor_res",
    "sensor_alpha",
    # braking integrity, tracking
    "wheel_per_motor",
    "integ_tolerance_s",
    "integ_threshold",
    "integ_braking_bar",
    "integ_moving_mps",
    "kmh_per_mps",
    # where the tables start
    "off_soc",
    "off_shaft",
    "off_b",
    "off_ool",
    "off_fv",
    "clutch_step",
    "resume_step",
)
N_SCALARS = len(_SCALARS)
# the kernel reads its constants by these names (numba folds module globals into the code)
(
    DT,
    ALPHA_MC,
    ALPHA_FRONT,
    ALPHA_REAR,
    ALPHA_VALVE,
    VALVE_STEP,
    REAR_RATIO,
    W_IDLE,
    SYSTEM_POWER_W,
    GEAR,
    J_SHAFT,
    J_MOTOR,
    COAST_NM,
    DECOUPLE,
    IDLE_FUEL,
    FRONT_NM_PER_BAR,
    REAR_NM_PER_BAR,
    SOC_MIN,
    SOC_MAX,
    SOC_X0,
    SOC_INV_DX,
    SOC_LAST,
    SHAFT_X0,
    SHAFT_INV_DX,
    SHAFT_LAST,
    M_G,
    CRR_MG,
    AERO,
    CELL_J_PER_SOC,
    M_STATIC,
    RATIO_MIN,
    RATIO_MAX,
    TYRE_R,
    FINAL_DRIVE,
    ETA_FW,
    ETA_BW,
    K_F,
    F_LIM,
    DI_TOP,
    B_X0,
    B_INV_DX,
    B_LAST,
    KC,
    KI,
    KW,
    K0,
    SOC_SCALE,
    AUX_W,
    AUX_LOSS_NM,
    ENGINE_MAX_W,
    ETA_IND,
    LHV_J_G,
    PMEP_CLOSED,
    PMEP_OPEN,
    LIGHT_LOSS,
    DISP_L,
    OOL_X0,
    OOL_INV_DX,
    OOL_LAST,
    FV_X0,
    FV_INV_DX,
    FV_LAST,
    PEDAL_RATIO,
    RUNOUT_N,
    ASSIST,
    SPRING_N,
    MC_AREA,
    ACC_V0,
    ACC_PRE,
    ACC_N,
    PUMP_FLOW,
    RELIEF,
    LEAKAGE,
    ASSIST_THR_W,
    ASSIST_FLOOR,
    TARGET_SOC,
    CHARGE_GAIN,
    CHARGE_CAP,
    KP,
    KI_DRV,
    KD,
    KFF,
    PREVIEW_S,
    ACCEL_FILTER_S,
    BRAKE_MAX_N,
    HOLD_N,
    SENSOR_MIN,
    SENSOR_MAX,
    SENSOR_RES,
    SENSOR_ALPHA,
    WHEEL_PER_MOTOR,
    INTEG_TOL,
    INTEG_THR,
    INTEG_BRAKING_BAR,
    INTEG_MOVING,
    KMH_PER_MPS_,
    OFF_SOC,
    OFF_SHAFT,
    OFF_B,
    OFF_OOL,
    OFF_FV,
    CLUTCH_STEP,
    RESUME_STEP,
) = range(N_SCALARS)
SOC_WIDTH, SHAFT_WIDTH = 5, 3


def constants(plant: Plant, driver: Any, sensor: Any, integrity: Any, wheel_per_motor: float) -> np.ndarray:
    """The kernel's constants from the reference objects (the values they compute, not copies of formulas:
    the kernel must see the very floats the reference uses)."""
    p = plant.params
    vp, cp, mp, pe, mc, acc, sp = p.vehicle, p.cvt, p.motor, p.engine, p.master_cylinder, p.accumulator, p.strategy
    from hil.units import KMH_PER_MPS, RPM

    soc_rows: Rows = plant._soc_rows
    shaft_rows: Rows = plant._shaft_rows
    b: Table = cp.b
    ool: Table = pe.ool
    fv: Table = p.wheel_brakes.front_volume
    tables = [
        np.asarray(soc_rows.rows, dtype=np.float64).ravel(),
        np.asarray(shaft_rows.rows, dtype=np.float64).ravel(),
        np.asarray(b.ys, dtype=np.float64),
        np.asarray(ool.ys, dtype=np.float64),
        np.asarray(fv.ys, dtype=np.float64),
    ]
    offsets, at = [], N_SCALARS
    for t in tables:
        offsets.append(at)
        at += len(t)
    eta_fw = vp.cvt_efficiency * vp.final_drive_efficiency
    sc = sensor.params
    values = {
        "dt": plant.dt_s,
        "alpha_mc": plant._alpha_mc,
        "alpha_front": plant._alpha_front,
        "alpha_rear": plant._alpha_rear,
        "alpha_valve": plant._alpha_valve,
        "valve_step": plant._valve_step,
        "rear_ratio": plant._rear_ratio,
        "w_idle": plant._w_idle,
        "system_power_w": plant._system_power_w,
        "gear": plant._gear,
        "j_shaft": plant._j_shaft,
        "j_motor": plant._j_motor,
        "coast_nm": plant._coast_nm,
        "decouple": 1.0 if plant._decouple else 0.0,
        "idle_fuel_g_s": plant._idle_fuel_g_s,
        "front_nm_per_bar": plant._front_nm_per_bar,
        "rear_nm_per_bar": plant._rear_nm_per_bar,
        "soc_min": plant._soc_min,
        "soc_max": plant._soc_max,
        "soc_x0": soc_rows.x0,
        "soc_inv_dx": soc_rows.inv_dx,
        "soc_last": soc_rows.last,
        "shaft_x0": shaft_rows.x0,
        "shaft_inv_dx": shaft_rows.inv_dx,
        "shaft_last": shaft_rows.last,
        "m_g": plant._m_g,
        "crr_mg": plant._crr_mg,
        "aero": plant._aero,
        "cell_j_per_soc": plant._cell_j_per_soc,
        "m_static": plant._m_static,
        "ratio_min": cp.ratio_min,
        "ratio_max": cp.ratio_max,
        "tyre_radius_m": vp.tyre_radius_m,
        "final_drive": vp.final_drive_ratio,
        "eta_fw": eta_fw,
        "eta_bw": 1.0 / eta_fw,
        "k_f": cp.thrust_gain_n,
        "f_lim": cp.thrust_limit_n,
        "di_top": cp.max_ratio_rate_per_s,
        "b_x0": b.x0,
        "b_inv_dx": b.inv_dx,
        "b_last": b.last,
        "kc": mp.copper_loss_w_per_nm2,
        "ki": mp.iron_loss_w_per_rad_s,
        "kw": mp.windage_loss_w_per_rad3_s3,
        "k0": mp.inverter_loss_w,
        "soc_scale": -1.0 / (3.6e6 * p.battery.capacity_kwh),
        "aux_w": p.auxiliary_electrical_load_w,
        "aux_loss_nm": pe.aux_loss_nm,
        "engine_max_w": pe.max_speed_rpm * RPM,
        "eta_indicated": pe.indicated_efficiency,
        "lhv_j_g": pe.fuel_lhv_mj_kg * 1e3,
        "pmep_closed_bar": pe.pumping_mep_closed_bar,
        "pmep_open_bar": pe.pumping_mep_open_bar,
        "light_load_loss": pe.light_load_efficiency_loss,
        "displacement_l": pe.displacement_l,
        "ool_x0": ool.x0,
        "ool_inv_dx": ool.inv_dx,
        "ool_last": ool.last,
        "fv_x0": fv.x0,
        "fv_inv_dx": fv.inv_dx,
        "fv_last": fv.last,
        "pedal_ratio": mc.pedal_ratio,
        "booster_runout_n": mc.booster_runout_input_n,
        "booster_assist": mc.booster_assist_ratio,
        "return_spring_n": mc.return_spring_n,
        "mc_area_m2": mc.area_m2,
        "acc_v0_cm3": acc.gas_volume_l * 1e3,
        "acc_precharge_bar": acc.precharge_bar,
        "acc_n": acc.polytropic_index,
        "pump_flow_cm3_s": acc.pump_flow_cm3_s,
        "relief_bar": acc.relief_bar,
        "leakage_cm3_s": acc.leakage_cm3_s,
        "assist_threshold_w": sp.assist_threshold_kw * 1e3,
        "assist_floor_pct": sp.assist_soc_floor_pct,
        "target_soc_pct": sp.target_soc_pct,
        "charge_gain_w_per_pct": sp.charge_gain_kw_per_pct * 1e3,
        "charge_cap_w": sp.charge_power_max_kw * 1e3,
        "kp": driver.kp_per_mps,
        "ki_drv": driver.ki_per_m,
        "kd": driver.kd_s_per_m,
        "kff": driver.feedforward_s2_per_m,
        "preview_s": driver.preview_s,
        "accel_filter_s": driver.acceleration_filter_s,
        "brake_force_max_n": driver.brake_force_max_n,
        "hold_brake_n": driver.hold_brake_force_n,
        "sensor_min": sc.range_min_bar,
        "sensor_max": sc.range_max_bar,
        "sensor_res": sensor.resolution_bar,
        "sensor_alpha": 1.0 - math.exp(-plant.dt_s / sc.lag_s) if sc.lag_s > 0.0 else 1.0,
        "wheel_per_motor": wheel_per_motor,
        "integ_tolerance_s": integrity.tolerance_s,
        "integ_threshold": integrity.threshold,
        "integ_braking_bar": integrity.braking_bar,
        "integ_moving_mps": integrity.moving_mps,
        "kmh_per_mps": KMH_PER_MPS,
        "off_soc": offsets[0],
        "off_shaft": offsets[1],
        "off_b": offsets[2],
        "off_ool": offsets[3],
        "off_fv": offsets[4],
        "clutch_step": plant._clutch_step,
        "resume_step": plant._resume_step,
    }
    assert set(values) == set(_SCALARS), set(_SCALARS) ^ set(values)
    head = np.array([float(values[name]) for name in _SCALARS], dtype=np.float64)
    return np.concatenate([head, *tables])


def schedule_array(schedule: Any, start_s: float = 0.0) -> np.ndarray:
    """A schedule's lookup grid as the kernel reads it: [x_end, grid rate, last speed, grid last, cells,
    grid origin, grid values (with Table's extra copy of the last), slopes]. start_s (a multiple of the
    grid step) shifts it onto a later bench clock: the grid's origin moves, and the slopes, indexed from
    t = 0, get start_s's whole cells of 0 ahead."""
    table = schedule._speed
    ys = np.asarray(table.ys, dtype=np.float64)
    slopes = np.asarray(schedule._slope_mps2, dtype=np.float64)
    lead = int(round(start_s * table.inv_dx))
    head = np.array(
        [schedule._x_end + lead, table.inv_dx, schedule.speed_mps[-1], table.last, len(ys), table.x0 + start_s],
        dtype=np.float64,
    )
    return np.concatenate([head, ys, np.zeros(lead), slopes])


NO_SCHEDULE = np.zeros(0, dtype=np.float64)
NO_TRACE = np.zeros(0, dtype=np.float64)

Kernel = Callable[[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool], None]


try:  # numba compiles at the first call (or loads its cache); without it the reference steps
    import numba

    def _jit(f: Callable[..., Any]) -> Any:
        return numba.njit(cache=True, nogil=True)(f)

    _import_error = ""
except ImportError as e:  # numba is a dependency; a broken install falls back to the reference
    numba = None  # type: ignore[assignment]
    _import_error = str(e)

    def _jit(f: Callable[..., Any]) -> Any:
        return f


@_jit
def speed_at(sched: np.ndarray, t: float) -> float:
    # Schedule.speed_at, then Table.__call__ on the grid
    if t * sched[1] >= sched[0]:
        return sched[2]
    u = (t - sched[5]) * sched[1]
    if u <= 0.0:
        return sched[6]
    k = int(u)
    last = int(sched[3])
    if k >= last:
        return sched[6 + last]
    y0 = sched[6 + k]
    return y0 + (sched[6 + k + 1] - y0) * (u - k)


@_jit
def accel_at(sched: np.ndarray, t: float) -> float:
    x = t * sched[1]
    if x < 0.0 or x >= sched[0]:
        return 0.0
    return sched[6 + int(sched[4]) + int(x)]


@_jit
def table(c: np.ndarray, off: int, x0: float, inv_dx: float, last: int, x: float) -> float:
    u = (x - x0) * inv_dx
    if u <= 0.0:
        return c[off]
    k = int(u)
    if k >= last:
        return c[off + last]
    y0 = c[off + k]
    return y0 + (c[off + k + 1] - y0) * (u - k)


@_jit
def row_at(c: np.ndarray, off: int, width: int, x0: float, inv_dx: float, last: int, x: float, out: np.ndarray):
    u = (x - x0) * inv_dx
    if u <= 0.0:
        for j in range(width):
            out[j] = c[off + j]
        return
    k = int(u)
    if k >= last:
        for j in range(width):
            out[j] = c[off + last * width + j]
        return
    f = u - k
    for j in range(width):
        a = c[off + k * width + j]
        out[j] = a + (c[off + (k + 1) * width + j] - a) * f


@_jit
def derivatives(c, v, ratio, soc, shaft_t, j, t_m, w_idle, locked, brake_f, i_d, sin_g, cos_g, ocv, r, aux, out):
    # compiled_derivatives of hil/plant/plant.py
    if v < 0.0:
        v = 0.0
    g = ratio * c[GEAR]
    w_p = g * v
    off = c[K_F] * (ratio - i_d)
    f_lim = c[F_LIM]
    off = f_lim if off > f_lim else (-f_lim if off < -f_lim else off)
    x = (ratio - c[B_X0]) * c[B_INV_DX]
    ob = int(c[OFF_B])
    if x <= 0.0:
        bi = c[ob]
    else:
        k = int(x)
        b_last = int(c[B_LAST])
        bi = c[ob + b_last] if k >= b_last else c[ob + k] + (c[ob + k + 1] - c[ob + k]) * (x - k)
    di = -bi * w_p * off
    di_top = c[DI_TOP]
    di = di_top if di > di_top else (-di_top if di < -di_top else di)
    if (ratio >= c[RATIO_MAX] and di > 0.0) or (ratio <= c[RATIO_MIN] and di < 0.0):
        di = 0.0
    eta = c[ETA_FW] if shaft_t >= 0.0 else c[ETA_BW]
    road = (c[CRR_MG] * cos_g if v > 0.0 else 0.0) + c[AERO] * v * v + c[M_G] * sin_g
    if j == 0.0:
        force = g * shaft_t * eta - road - brake_f
        m_eff = c[M_STATIC]
    else:
        n_over_r = c[GEAR]
        force = g * shaft_t * eta - road - brake_f - eta * n_over_r * g * di * j * v
        m_eff = c[M_STATIC] + eta * g * g * j
    dv = 0.0 if v <= 0.0 and force <= 0.0 else force / m_eff
    w = w_p if locked else w_idle
    if w < 0.0:
        w = 0.0
    if t_m == 0.0:
        pw = aux
    else:
        pw = t_m * w + c[KC] * t_m * t_m + c[KI] * w + c[KW] * w * w * w + c[K0] + aux
    disc = ocv * ocv - 4.0 * r * pw
    current = (ocv - math.sqrt(disc if disc > 0.0 else 0.0)) / (2.0 * r)
    out[0] = dv
    out[1] = di
    out[2] = c[SOC_SCALE] * ocv * current
    out[3] = v


@_jit
def front_volume(c: np.ndarray, x: float) -> float:
    return table(c, int(c[OFF_FV]), c[FV_X0], c[FV_INV_DX], int(c[FV_LAST]), x)


@_jit
def accumulator_bar(c: np.ndarray, fluid: float) -> float:
    if fluid <= 0.0:
        return 0.0
    v0 = c[ACC_V0]
    return c[ACC_PRE] * (v0 / (v0 - fluid)) ** c[ACC_N]


@_jit
def plant_step(c, st, scratch, k1, k2):
    """Plant.step, the healthy fast path (no PlantFaults), writing the new state into st[:N_PLANT]."""
    dt = c[DT]
    t_s = st[0]
    x0 = st[1]
    v = st[2]
    ratio = st[3]
    soc = st[4]
    mc0 = st[5]
    front0 = st[6]
    rear0 = st[7]
    fluid0 = st[8]
    acc0 = st[9]
    accelerator = st[U_ACCEL]
    brake_force = st[U_BRAKE]
    override = st[U_OVERRIDE]
    regen_request = st[U_REGEN]
    valve_active = st[U_VALVE] != 0.0
    front_command = st[U_FRONT_CMD]
    pump_on = st[U_PUMP] != 0.0
    grade = st[U_GRADE]

    drawn = 0.0
    if not math.isnan(override):
        p_mc = override if override > 0.0 else 0.0
    elif brake_force > 0.0 or mc0 > 0.0:
        f_in = brake_force * c[PEDAL_RATIO]
        if f_in <= c[RUNOUT_N]:
            f_out = f_in * c[ASSIST]
        else:
            f_out = c[RUNOUT_N] * c[ASSIST] + (f_in - c[RUNOUT_N])
        f_net = f_out - c[SPRING_N]
        static = f_net / c[MC_AREA] * 1e-5 if f_net > 0.0 else 0.0
        p_mc = mc0 + (static - mc0) * c[ALPHA_MC]
        if p_mc < 1e-9:
            p_mc = 0.0
    else:
        p_mc = 0.0
    if p_mc == 0.0 and rear0 == 0.0:
        p_rear = 0.0
    else:
        p_rear = rear0 + (p_mc * c[REAR_RATIO] - rear0) * c[ALPHA_REAR]
        if p_rear < 1e-9:
            p_rear = 0.0
    if valve_active:
        # regulated_pressure_bar of hil/plant/reducing_valve.py
        target = front_command if front_command < acc0 else acc0
        if target < 0.0:
            target = 0.0
        delta = (target - front0) * c[ALPHA_VALVE]
        step = c[VALVE_STEP]
        if delta > step:
            delta = step
        elif delta < -step:
            delta = -step
        out = front0 + delta
        p_front = out if out < acc0 else (acc0 if acc0 > 0.0 else 0.0)
        if p_front > front0:
            drawn = front_volume(c, p_front) - front_volume(c, front0)
    elif p_mc == 0.0 and front0 == 0.0:
        p_front = 0.0
    else:
        p_front = front0 + (p_mc - front0) * c[ALPHA_FRONT]
        if p_front < 1e-9:
            p_front = 0.0
    # fluid_step_cm3, pressure_bar of hil/plant/accumulator.py
    inflow = c[PUMP_FLOW] * dt if pump_on and acc0 < c[RELIEF] else 0.0
    fluid = fluid0 + inflow - (c[LEAKAGE] * dt if fluid0 > 0.0 else 0.0) - drawn
    fluid = fluid if fluid > 0.0 else 0.0
    p_acc = accumulator_bar(c, fluid)
    if p_front > p_acc and valve_active:
        p_front = p_acc
    t_front = 0.5 * (front0 + p_front) * c[FRONT_NM_PER_BAR]
    t_rear = 0.5 * (rear0 + p_rear) * c[REAR_NM_PER_BAR]

    w_idle = c[W_IDLE]
    w_wheel_shaft = ratio * c[GEAR] * v
    locked = w_wheel_shaft >= w_idle
    w = w_wheel_shaft if locked else w_idle
    row_at(c, int(c[OFF_SOC]), SOC_WIDTH, c[SOC_X0], c[SOC_INV_DX], int(c[SOC_LAST]), soc, scratch)
    ocv, r_dis, r_chg, chg_lim, dis_lim = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    chg_lim = 0.0 if soc >= c[SOC_MAX] else chg_lim
    dis_lim = 0.0 if soc <= c[SOC_MIN] else dis_lim
    row_at(c, int(c[OFF_SHAFT]), SHAFT_WIDTH, c[SHAFT_X0], c[SHAFT_INV_DX], int(c[SHAFT_LAST]), w, scratch)
    t_e_max, m_avail, t_fric = scratch[0], scratch[1], scratch[2]
    # split of hil/plant/hev_strategy.py (COAST with the accelerator released)
    if accelerator <= 0.0:
        req_e, plan_motor, plan_power, fuelled = 0.0, 0.0, 0.0, False
    else:
        soc_pct = soc * 100.0
        at_speed = (t_e_max + m_avail) * w
        spw = c[SYSTEM_POWER_W]
        demand = accelerator * (at_speed if at_speed < spw else spw)
        motor_mech_max = m_avail * w
        assist_max = motor_mech_max if motor_mech_max < dis_lim else dis_lim
        threshold = c[ASSIST_THR_W]
        if demand > threshold:
            fade = (soc_pct - c[ASSIST_FLOOR]) / (c[TARGET_SOC] - c[ASSIST_FLOOR])
            motor = (demand - threshold) * (1.0 if fade > 1.0 else (fade if fade > 0.0 else 0.0))
            motor = motor if motor < assist_max else assist_max
        else:
            sustain = c[CHARGE_GAIN] * (soc_pct - c[TARGET_SOC])
            cap = c[CHARGE_CAP]
            sustain = cap if sustain > cap else (-cap if sustain < -cap else sustain)
            charge_max = motor_mech_max if motor_mech_max < chg_lim else chg_lim
            if sustain < -charge_max:
                sustain = -charge_max
            motor = sustain if sustain < assist_max else assist_max
            if motor > demand:
                motor = demand
        engine_w = demand - motor
        t_engine = engine_w / w
        if t_engine > t_e_max:
            room = assist_max - motor
            extra = (t_engine - t_e_max) * w
            motor += extra if extra < room else (room if room > 0.0 else 0.0)
        req_e, plan_motor, plan_power, fuelled = t_engine, motor / w, engine_w, True
    # brake_torque_nm of hil/plant/engine.py
    fuelled_or_idle = fuelled or not locked or w <= 1.05 * w_idle
    decoupled = not fuelled_or_idle and c[DECOUPLE] != 0.0 and w < c[ENGINE_MAX_W]
    if decoupled:
        t_e = 0.0
    elif not fuelled_or_idle or w >= c[ENGINE_MAX_W]:
        t_e = -t_fric
    else:
        t_e = t_e_max if req_e > t_e_max else req_e
    prev_te = st[19]
    if accelerator <= 0.0 and prev_te < 0.0 and t_e > prev_te + c[RESUME_STEP] and not decoupled:
        t_e = prev_te + c[RESUME_STEP]
    regen_avail = 0.0
    if locked:
        batt_nm = chg_lim / w
        regen_avail = m_avail if m_avail < batt_nm else batt_nm
    regen = regen_request
    if accelerator <= 0.0 and p_mc == 0.0 and regen < c[COAST_NM]:
        regen = c[COAST_NM]
    regen = regen_avail if regen > regen_avail else (regen if regen > 0.0 else 0.0)
    t_m = plan_motor - regen
    if t_m < -m_avail:
        t_m = -m_avail
    if locked:
        t_shaft = t_e + t_m - c[AUX_LOSS_NM]
        j_shaft = c[J_MOTOR] if decoupled else c[J_SHAFT]
    else:
        # slip_torque_nm of hil/plant/clutch.py
        drive = t_e + t_m - c[AUX_LOSS_NM] if accelerator > 0.0 else 0.0
        prev_clutch = st[46]
        lo, hi = prev_clutch - c[CLUTCH_STEP], prev_clutch + c[CLUTCH_STEP]
        t_shaft = lo if drive < lo else (hi if drive > hi else drive)
        t_shaft = t_shaft if t_shaft > 0.0 else 0.0
        if not w_wheel_shaft < w_idle:
            t_shaft = 0.0
        j_shaft = 0.0
        if accelerator <= 0.0:
            t_e = t_shaft + c[AUX_LOSS_NM] - t_m
        elif t_shaft < drive:
            excess = drive - t_shaft
            cut = t_m if t_m < excess else excess
            if cut > 0.0:
                t_m -= cut
                excess -= cut
            t_e -= excess
    # desired_ratio of hil/plant/cvt.py with the engine's operating line
    w_d = table(c, int(c[OFF_OOL]), c[OOL_X0], c[OOL_INV_DX], int(c[OOL_LAST]), plan_power)
    radius, big_n = c[TYRE_R], c[FINAL_DRIVE]
    if v * c[RATIO_MAX] * big_n <= radius * w_d:
        i_d = c[RATIO_MAX]
    else:
        i_d = radius * w_d / (big_n * v)
        i_d = c[RATIO_MIN] if i_d < c[RATIO_MIN] else i_d
    aux = c[AUX_W]
    # electrical_power_w of hil/plant/motor.py
    if t_m == 0.0:
        m_power = 0.0
    else:
        wm = w if w > 0.0 else 0.0
        loss = c[KC] * t_m * t_m + c[KI] * wm + c[KW] * wm * wm * wm + c[K0]
        m_power = t_m * wm + loss
    terminal = m_power + aux
    r = r_dis if terminal >= 0.0 else r_chg
    brake_nm = t_front + t_rear
    if grade == 0.0:
        sin_g, cos_g = 0.0, 1.0
    else:
        sin_g, cos_g = math.sin(grade), math.cos(grade)
    brake_f = brake_nm / radius
    # heun of hil/plant/plant.py
    derivatives(c, v, ratio, soc, t_shaft, j_shaft, t_m, w_idle, locked, brake_f, i_d, sin_g, cos_g, ocv, r, aux, k1)
    derivatives(
        c,
        v + dt * k1[0],
        ratio + dt * k1[1],
        soc + dt * k1[2],
        t_shaft,
        j_shaft,
        t_m,
        w_idle,
        locked,
        brake_f,
        i_d,
        sin_g,
        cos_g,
        ocv,
        r,
        aux,
        k2,
    )
    half = 0.5 * dt
    v1 = v + half * (k1[0] + k2[0])
    ratio1 = ratio + half * (k1[1] + k2[1])
    r_max, r_min = c[RATIO_MAX], c[RATIO_MIN]
    ratio1 = r_max if ratio1 > r_max else (r_min if ratio1 < r_min else ratio1)
    v1 = v1 if v1 > 0.0 else 0.0
    soc1 = soc + half * (k1[2] + k2[2])
    x1 = x0 + half * (k1[3] + k2[3])

    dx = x1 - x0
    accel = (v1 - v) / dt
    v_mid = 0.5 * (v + v1)
    rolling_aero = (c[CRR_MG] * cos_g if v_mid > 0.0 else 0.0) + c[AERO] * v_mid * v_mid
    climb_n = c[M_G] * sin_g
    road = rolling_aero + climb_n
    friction_n = brake_nm / radius if dx > 0.0 else 0.0
    front_n = t_front / radius if dx > 0.0 else 0.0
    wheel_n = c[M_STATIC] * accel + road + friction_n
    # the ledger's split of the wheels' work into the shaft (Plant.step)
    driveline = wheel_n * dx * ((c[ETA_BW] if t_shaft >= 0.0 else c[ETA_FW]) - 1.0)
    drag = 0.0
    if locked and t_shaft < 0.0 and t_e <= 0.0:
        drag = (c[AUX_LOSS_NM] - t_e) * w * dt
    regen_shaft = regen * w * dt
    if locked:
        w1 = ratio1 * c[GEAR] * v1
        passed = t_shaft - j_shaft * (w1 - w) / dt
        clutch_nm = passed if t_shaft >= 0.0 else passed * c[ETA_BW] * c[ETA_BW]
        clutch_in = 0.0
        clutch_slip = 0.0
    else:
        clutch_nm = t_shaft
        clutch_in = t_shaft * w * dt
        clutch_slip = t_shaft * (w - w_wheel_shaft) * dt
    disc = ocv * ocv - 4.0 * r * terminal
    current = (ocv - math.sqrt(disc if disc > 0.0 else 0.0)) / (2.0 * r)
    # fuel_rate_g_s of hil/plant/engine.py
    if decoupled:
        fuel_rate = c[IDLE_FUEL]
    elif t_e <= -t_fric:
        fuel_rate = 0.0
    else:
        gross = t_e + t_fric
        load = gross / (t_e_max + t_fric)
        load = 1.0 if load > 1.0 else load
        pmep_pa = 1e5 * (c[PMEP_OPEN] + (c[PMEP_CLOSED] - c[PMEP_OPEN]) * (1.0 - load))
        unused = 1.0 - load
        eta = c[ETA_IND] * (1.0 - c[LIGHT_LOSS] * unused * unused)
        indicated_w = (gross + pmep_pa * c[DISP_L] * 1e-3 / (4.0 * math.pi)) * w
        fuel_rate = indicated_w / eta / c[LHV_J_G]
    st[0] = t_s + dt
    st[1] = x1
    st[2] = v1
    st[3] = ratio1
    st[4] = soc1
    st[5] = p_mc
    st[6] = p_front
    st[7] = p_rear
    st[8] = fluid
    st[9] = p_acc
    st[10] = st[10] + fuel_rate * dt
    st[11] = st[11] + (wheel_n * dx if wheel_n > 0.0 else 0.0)
    st[12] = st[12] - (wheel_n * dx if wheel_n < 0.0 else 0.0)
    st[13] = st[13] + friction_n * dx
    st[14] = st[14] - (m_power * dt if regen > 0.0 and m_power < 0.0 else 0.0)
    st[15] = st[15] + (soc - soc1) * c[CELL_J_PER_SOC]
    st[16] = st[16] + terminal * dt
    st[17] = st[17] + current * current * r * dt
    st[18] = w
    st[19] = t_e
    st[20] = t_m
    st[21] = regen
    st[22] = regen_avail
    st[23] = m_power
    st[24] = current
    st[25] = ocv
    st[26] = r
    st[27] = terminal
    st[28] = chg_lim
    st[29] = dis_lim
    st[30] = i_d
    st[31] = fuel_rate
    st[32] = t_front
    st[33] = t_rear
    st[34] = wheel_n
    st[35] = road
    st[36] = accel
    st[37] = 1.0 if valve_active else 0.0
    st[38] = 1.0 if locked else 0.0
    st[39] = st[39] + rolling_aero * dx
    st[40] = st[40] + climb_n * dx
    st[41] = st[41] + front_n * dx
    st[42] = st[42] + drag
    st[43] = st[43] + driveline
    st[44] = st[44] + regen_shaft
    st[45] = st[45] + regen_shaft * c[ETA_BW]
    st[46] = clutch_nm
    st[47] = st[47] + clutch_in
    st[48] = st[48] + clutch_slip


@_jit
def steps(n, st, c, noise, sched, brake_trace, accel_trace, pressure_trace):
    """n bench steps (BenchCore.step without faults): pedals, plant, sensor, integrity, tracking."""
    scratch = np.empty(SOC_WIDTH)
    k1 = np.empty(4)
    k2 = np.empty(4)
    dt = c[DT]
    has_schedule = sched.shape[0] > 0
    n_trace = brake_trace.shape[0]
    for i in range(n):
        k = st[B_K]
        t = k * dt
        accelerator = st[U_ACCEL]
        brake = st[U_BRAKE]
        override = st[U_OVERRIDE]
        if has_schedule and (n_trace == 0 or accel_trace.shape[0] == 0):
            # driver.step of hil/plant/driver.py
            v_target = speed_at(sched, t + c[PREVIEW_S])
            a_target = accel_at(sched, t + c[PREVIEW_S])
            v_mps = st[2]
            alpha = dt / (c[ACCEL_FILTER_S] + dt)
            acc_f = st[D_ACCEL] + ((v_mps - st[D_V_PREV]) / dt - st[D_ACCEL]) * alpha
            if v_target <= 0.0 and v_mps < 0.5:
                st[D_INTEGRAL] = 0.0
                accelerator, brake = 0.0, c[HOLD_N]
            else:
                error = v_target - v_mps
                unclamped = c[KP] * error + c[KI_DRV] * st[D_INTEGRAL] - c[KD] * acc_f + c[KFF] * a_target
                if not ((unclamped >= 1.0 and error > 0.0) or (unclamped <= -1.0 and error < 0.0)):
                    st[D_INTEGRAL] = st[D_INTEGRAL] + error * dt
                effort = 1.0 if unclamped > 1.0 else (-1.0 if unclamped < -1.0 else unclamped)
                if effort >= 0.0:
                    accelerator, brake = effort, 0.0
                else:
                    accelerator, brake = 0.0, -effort * c[BRAKE_MAX_N]
            st[D_V_PREV] = v_mps
            st[D_ACCEL] = acc_f
        if n_trace > 0:
            # BenchCore._replay: the trace owns the brake, the accelerator too when it has one
            ik = int(k)
            j = ik if ik < n_trace else n_trace - 1
            if pressure_trace:
                override, brake = brake_trace[j], 0.0
            else:
                brake = brake_trace[j]
            if accel_trace.shape[0] > 0:
                accelerator = accel_trace[j]
            elif not has_schedule:
                accelerator = 0.0
        st[U_ACCEL] = accelerator
        st[U_BRAKE] = brake
        st[U_OVERRIDE] = override
        plant_step(c, st, scratch, k1, k2)
        # PressureSensor._sample of hil/rig/pressure_sensor.py (healthy)
        p_true = st[5]
        if math.isnan(st[S_FILTERED]):
            st[S_FILTERED] = p_true
        else:
            st[S_FILTERED] = st[S_FILTERED] + c[SENSOR_ALPHA] * (p_true - st[S_FILTERED])
        x = st[S_FILTERED]
        x += noise[i]
        st[S_ANALOG] = x
        lo, hi = c[SENSOR_MIN], c[SENSOR_MAX]
        xc = lo if x < lo else (hi if x > hi else x)
        res = c[SENSOR_RES]
        st[S_READING] = lo + math.floor((xc - lo) / res + 0.5) * res
        # braking integrity (BenchCore.step, Integrity.step of hil/runtime/bench.py)
        ref0 = st[B_CONV_FRONT]
        ref = ref0 + (p_true - ref0) * c[ALPHA_FRONT]
        st[B_CONV_FRONT] = ref
        demand = 0.5 * (ref0 + ref) * c[FRONT_NM_PER_BAR] + st[33]
        te = st[19]
        drag = c[AUX_LOSS_NM] - te if st[38] != 0.0 and te <= 0.0 else 0.0
        got = st[32] + st[33] + (st[21] + drag) * st[3] * c[WHEEL_PER_MOTOR]
        deficit = demand - got
        st[B_DEMAND] = demand
        st[B_DEFICIT] = deficit
        braking = ref > c[INTEG_BRAKING_BAR] and st[2] > c[INTEG_MOVING]
        if not (braking and deficit > c[INTEG_THR] * demand):
            st[I_SINCE] = math.nan
        else:
            if math.isnan(st[I_SINCE]):
                st[I_SINCE] = t
                st[I_COUNTED] = 0.0
            if t - st[I_SINCE] >= c[INTEG_TOL] - 1e-9:
                if st[I_COUNTED] == 0.0:
                    st[I_EPISODES] = st[I_EPISODES] + 1.0
                    st[I_COUNTED] = 1.0
                st[I_DEFICIT_S] = st[I_DEFICIT_S] + dt
                pct = 100.0 * deficit / demand
                if pct > st[I_MAX_PCT]:
                    st[I_MAX_PCT] = pct
        k += 1.0
        st[B_K] = k
        if has_schedule:
            target = speed_at(sched, k * dt)
            st[B_TARGET] = target
            err = abs(target - st[2]) * c[KMH_PER_MPS_]
            st[T_N] = st[T_N] + 1.0
            st[T_SUM_SQ] = st[T_SUM_SQ] + err * err
            if err > st[T_MAX]:
                st[T_MAX] = err


_kernel: Kernel | None = None
_why_not: str | None = None
_loading = threading.Lock()  # a run's set-up may load it on a thread of its own (hil.runtime.bench.preload)


def kernel() -> Kernel | None:
    """The compiled steps, compiled (or loaded from numba's cache) at the first call, before any loop runs;
    None where they cannot be had, with the reason logged once: the run then steps the pure-Python
    reference. HIL_PLANT=reference in the environment asks for the reference."""
    with _loading:
        return _load()


def _load() -> Kernel | None:
    global _kernel, _why_not
    if _kernel is not None or _why_not is not None:
        return _kernel
    if os.environ.get("HIL_PLANT", "compiled") == "reference":
        _why_not = "HIL_PLANT=reference"
    elif numba is None:
        _why_not = f"numba cannot be imported ({_import_error})"
    else:
        try:  # one step of a car at rest, with the argument types of every later call
            c = np.zeros(N_SCALARS + 8)
            c[DT] = 1e-3
            st = np.zeros(N_STATE)
            steps(0, st, c, np.zeros(1), NO_SCHEDULE, NO_TRACE, NO_TRACE, False)
            _kernel = steps
        except Exception as e:  # this platform's LLVM refusing: the reference still runs
            _why_not = f"{type(e).__name__}: {e}"
    if _why_not is not None and _why_not != "HIL_PLANT=reference":
        log.warning("compiled plant not available (%s); stepping the pure-Python reference", _why_not)
    return _kernel


def why_not() -> str | None:
    """Why kernel() gave None (after it was asked), else None."""
    return _why_not
