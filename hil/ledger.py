"""The energy ledger of every stop (docs/energy.md): where the braking energy went, what the motor could have
recovered, and why it did not. Pure: fed the plant state at every record row, it keeps no more than the open
stop and the closed stops' rows.

A stop opens at the first sample with the driver braking (master cylinder above the BCU's brake_detect_bar)
and the car moving, from the sample before, and closes at the first sample at standstill, at the last
sample before the drive pedal is pressed again, or at the run's end. Its terms are differences of the
plant's cumulative energies (PlantState) between its two samples, so a stop's ledger is the difference of
two signals.csv rows.

The shortfall (recoverable minus recovered, at the wheels) is attributed per sample interval with the
causes applied in a fixed order, each as a cap on what is left (CAUSES); the last, `lag`, is what remains
once every limit is applied, so the causes sum to the shortfall exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hil.bcu.regen import RegenParams, engine_drag_nm, w1_soc, w2_speed
from hil.plant import motor
from hil.plant.plant import PlantParams, PlantState
from hil.plant.wheel_brakes import axle_torque_nm

WH = 3600.0  # J per Wh
MOVING_MPS = 0.3  # a stop starts only on a moving car (the braking-integrity check's threshold)
# jerk while braking (docs/energy.md#jerk): above this speed, |jerk| counted in bins of JERK_BIN_MPS3
JERK_MIN_KMH = 2.0  # the car standing still on its brakes jerks when it stops: that is not ride comfort
JERK_BIN_MPS3 = 0.01
JERK_BINS = 20_000  # up to 200 m/s^3; beyond, the last bin (a p99 there is "200 or more")

# what went in and where it went (a stop's or a run's): the sum of OUT is the sum of IN within the
# integration's error (docs/energy.md: 0.5 % is checked)
IN = ("kinetic_in", "potential_in", "clutch_in")
OUT = (
    "road_load",
    "engine_drag",
    "rear_friction",
    "front_friction",
    "driveline_loss",
    "clutch_slip",
    "motor_loss",
    "battery_loss",
    "auxiliary_load",
    "stored",
)
# beside them: regen at the wheels and into the DC bus (parts of the OUT terms, not added to them)
REGEN = ("regen_wheels", "regen_dc")
# the shortfall of recovered against recoverable by cause, in the order they are applied
CAUSES = (
    "coasting",
    "clutch_open",
    "engine_drag",
    "v1_v2_fade",
    "torque_cap",
    "soc_weight",
    "charge_power_limit",
    "front_axle_limit",
    "lag",
)
TERMS = (*IN, *OUT, *REGEN, "recoverable", "recovered", *(f"short_{c}" for c in CAUSES))


@dataclass(frozen=True)
class LedgerSpec:
    """The vehicle's numbers the ledger needs (from its parameter set)."""

    plant: PlantParams
    regen: RegenParams
    _m_static: float = field(init=False, repr=False)
    _j_shaft: float = field(init=False, repr=False)
    _gear: float = field(init=False, repr=False)
    _eta_bw: float = field(init=False, repr=False)
    _front_nm_per_bar: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        p = self.plant
        vp = p.vehicle
        object.__setattr__(self, "_m_static", vp.mass_kg + vp.wheel_inertia_kg_m2 / vp.tyre_radius_m**2)
        # the shaft's inertia on the wheels while locked: the engine's only while it is clutched in
        j = p.motor.inertia_kg_m2 + (0.0 if p.strategy.decouple_engine_in_fuel_cut else p.engine.inertia_kg_m2)
        object.__setattr__(self, "_j_shaft", j)
        object.__setattr__(self, "_gear", vp.final_drive_ratio / vp.tyre_radius_m)
        object.__setattr__(self, "_eta_bw", 1.0 / (vp.cvt_efficiency * vp.final_drive_efficiency))
        object.__setattr__(self, "_front_nm_per_bar", axle_torque_nm(p.wheel_brakes, 1.0, True))


@dataclass
class _Open:
    start: PlantState
    causes: dict[str, float] = field(default_factory=lambda: dict.fromkeys(CAUSES, 0.0))
    front_ii: float = 0.0  # the front-axle cap's share: algorithm II has none, its lag takes it
    recoverable: float = 0.0


class Ledger:
    """Fed `sample(state, accelerator)` at every record row; `stops(algorithm)` and `run(algorithm)` at the end."""

    def __init__(self, spec: LedgerSpec) -> None:
        self.spec = spec
        self._prev: PlantState | None = None
        self._prev_accel = 0.0
        self._open: _Open | None = None
        self._closed: list[tuple[PlantState, PlantState, _Open]] = []
        self._accel: float | None = None  # the mean acceleration over the last interval
        self.jerk_counts = [0] * JERK_BINS  # |jerk| while braking above JERK_MIN_KMH, binned

    def sample(self, s: PlantState, accelerator: float) -> None:
        prev = self._prev
        self._prev, self._prev_accel = s, accelerator
        if prev is None:
            return
        spec = self.spec
        dt = s.t_s - prev.t_s
        if dt > 0.0:  # jerk: the difference of the mean accelerations of two intervals (jerk_mps3 below)
            accel = (s.speed_mps - prev.speed_mps) / dt
            if (
                self._accel is not None
                and s.master_cylinder_bar > spec.regen.brake_detect_bar
                and s.speed_mps * 3.6 > JERK_MIN_KMH
            ):
                k = int(abs(accel - self._accel) / dt / JERK_BIN_MPS3)
                self.jerk_counts[k if k < JERK_BINS else JERK_BINS - 1] += 1
            self._accel = accel
        ev = self._open
        if ev is None:
            if s.master_cylinder_bar > spec.regen.brake_detect_bar and s.speed_mps > MOVING_MPS and accelerator <= 0.0:
                ev = self._open = _Open(prev)
            else:
                return
        elif accelerator > 0.0:  # the driver drives on: the stop ended at the sample before (no drive in it)
            self._closed.append((ev.start, prev, ev))
            self._open = None
            return
        self._attribute(ev, prev, s)
        if s.speed_mps <= 0.0:
            self._closed.append((ev.start, s, ev))
            self._open = None

    def finish(self) -> None:
        """Close a stop still open at the run's end."""
        if self._open is not None and self._prev is not None:
            self._closed.append((self._open.start, self._prev, self._open))
            self._open = None

    def _attribute(self, ev: _Open, a: PlantState, b: PlantState) -> None:
        """The interval a -> b: recoverable, and the shortfall by cause in CAUSES' order."""
        spec = self.spec
        p, rp = spec.plant, spec.regen
        dt = b.t_s - a.t_s
        e_brk = (b.friction_braking_j - a.friction_braking_j) + (b.powertrain_braking_j - a.powertrain_braking_j)
        recovered = b.regen_wheel_j - a.regen_wheel_j
        v = b.speed_mps
        w = b.ratio * spec._gear * v  # the shaft's speed with the clutch closed, whatever it is
        unit = w * spec._eta_bw * dt  # wheel energy per N m of motor torque over the interval
        t_env = motor.available_torque_nm(p.motor, w)  # Fig. 2, the motor's whole envelope
        left = min(e_brk, t_env * unit)
        if left < 0.0:
            left = 0.0
        ev.recoverable += left
        causes = ev.causes

        def cap(cause: str, limit: float) -> None:
            nonlocal left
            if limit < left:
                causes[cause] += left - (limit if limit > 0.0 else 0.0)
                left = limit if limit > 0.0 else 0.0

        braking = b.master_cylinder_bar > rp.brake_detect_bar
        if not braking:  # off both pedals: only the plant's coast regen asks the motor
            cap("coasting", p.strategy.coast_regen_nm * unit)
        if not b.clutch_locked:
            cap("clutch_open", 0.0)
        cap("engine_drag", e_brk - (b.engine_drag_j - a.engine_drag_j) * spec._eta_bw)
        before_front = left
        if braking:  # the BCU's eq. (1) in its order: W2, the torque cap, W1, the charge limit; then eq. (2)
            w2 = w2_speed(rp, v * 3.6)
            w1 = w1_soc(rp, b.soc * 100.0)
            t_cap = min(t_env, rp.torque_fraction_of_max * p.motor.max_torque_nm)
            cap("v1_v2_fade", w2 * t_env * unit)
            cap("torque_cap", w2 * t_cap * unit)
            cap("soc_weight", w1 * w2 * t_cap * unit)
            cap("charge_power_limit", min(w1 * w2 * t_cap, b.charge_limit_w / w if w > 0.0 else 0.0) * unit)
            before_front = left
            # eq. (2) in the run's form: the paper's T_R = i N T_REG, or the driveline's i N T_REG / eta with
            # the BCU's estimate of the engine's drag counted as front braking (hil/bcu/regen.py)
            gear = b.ratio * p.vehicle.final_drive_ratio
            front_nm = b.master_cylinder_bar * spec._front_nm_per_bar
            if rp.front_axle_form == "driveline":
                gear = gear / rp.driveline_efficiency
                if b.clutch_locked and w > 0.0:
                    front_nm -= gear * engine_drag_nm(rp, w)
            cap("front_axle_limit", front_nm / gear * unit)
        ev.front_ii += before_front - left
        causes["lag"] += left - recovered

    # -- the results -----------------------------------------------------------------------------------

    def _terms(self, a: PlantState, b: PlantState, ev: _Open, algorithm: str) -> dict[str, float]:
        spec = self.spec
        aux_w = spec.plant.auxiliary_electrical_load_w
        dt = b.t_s - a.t_s
        kinetic = 0.5 * spec._m_static * (a.speed_mps**2 - b.speed_mps**2) + 0.5 * spec._j_shaft * (
            a.engine_speed_rad_s**2 - b.engine_speed_rad_s**2
        )
        friction = b.friction_braking_j - a.friction_braking_j
        front = b.front_friction_j - a.front_friction_j
        # the DC bus: what the motor gave it (the 12 V load draws on it; the battery took the rest)
        dc = aux_w * dt - (b.battery_terminal_j - a.battery_terminal_j)
        shaft = b.regen_shaft_j - a.regen_shaft_j
        t = {
            "kinetic_in": kinetic,
            "potential_in": -(b.climb_j - a.climb_j),
            "clutch_in": b.clutch_in_j - a.clutch_in_j,  # the idling engine, through the releasing clutch
            "road_load": b.road_load_j - a.road_load_j,
            "engine_drag": b.engine_drag_j - a.engine_drag_j,
            "rear_friction": friction - front,
            "front_friction": front,
            "driveline_loss": b.driveline_loss_j - a.driveline_loss_j,
            "clutch_slip": b.clutch_slip_j - a.clutch_slip_j,
            "motor_loss": shaft - dc,
            "battery_loss": b.battery_loss_j - a.battery_loss_j,
            "auxiliary_load": aux_w * dt,
            "stored": -(b.battery_cell_j - a.battery_cell_j),
            "regen_wheels": b.regen_wheel_j - a.regen_wheel_j,
            "regen_dc": dc,
            "recoverable": ev.recoverable,
            "recovered": b.regen_wheel_j - a.regen_wheel_j,
        }
        causes = dict(ev.causes)
        if algorithm != "I":  # no front-axle limit: what it capped is the lag's
            causes["lag"] += causes["front_axle_limit"]
            causes["front_axle_limit"] = 0.0
        t.update({f"short_{c}": x for c, x in causes.items()})
        return t

    def jerk_p99_mps3(self) -> float:
        """The 99th percentile of |jerk| while braking (the bin's upper edge: never below the true value by
        more than a bin); 0 for a run without braking."""
        n = sum(self.jerk_counts)
        if n == 0:
            return 0.0
        need, seen = 0.99 * n, 0
        for k, c in enumerate(self.jerk_counts):
            seen += c
            if seen >= need:
                return round((k + 1) * JERK_BIN_MPS3, 2)
        return JERK_BINS * JERK_BIN_MPS3  # not reached: the counts sum to n

    def stops(self, algorithm: str) -> list[dict[str, float]]:
        """One row per stop, energies in Wh (TERMS), with its times, speeds and closure."""
        rows = []
        for k, (a, b, ev) in enumerate(self._closed, 1):
            t = self._terms(a, b, ev, algorithm)
            row: dict[str, float] = {
                "stop": k,
                "start_s": a.t_s,
                "end_s": b.t_s,
                "speed_start_kmh": a.speed_mps * 3.6,
                "speed_end_kmh": b.speed_mps * 3.6,
            }
            row.update({f"{n}_wh": x / WH for n, x in t.items()})
            row.update(closure(t))
            rows.append(row)
        return rows

    def run(self, algorithm: str, end: PlantState | None = None) -> dict[str, Any]:
        """The run's ledger: its stops' terms summed (Wh), their closure, and the braking at the wheels
        outside the stops (coasting with no brake applied, engine braking while driving)."""
        total = dict.fromkeys(TERMS, 0.0)
        for a, b, ev in self._closed:
            for n, x in self._terms(a, b, ev, algorithm).items():
                total[n] += x
        out: dict[str, Any] = {"stops": len(self._closed)}
        out.update({f"{n}_wh": x / WH for n, x in total.items()})
        out.update(closure(total))
        if end is not None:
            braking = end.friction_braking_j + end.powertrain_braking_j
            inside = sum(
                (b.friction_braking_j + b.powertrain_braking_j) - (a.friction_braking_j + a.powertrain_braking_j)
                for a, b, _ in self._closed
            )
            out["braking_outside_stops_wh"] = (braking - inside) / WH
        return out


def closure(t: dict[str, float]) -> dict[str, float]:
    """In, out (J in t, Wh out) and their mismatch as a share of what went in."""
    total_in = sum(t[n] for n in IN)
    total_out = sum(t[n] for n in OUT)
    pct = 100.0 * (total_out - total_in) / total_in if total_in > 0.0 else 0.0
    return {"total_in_wh": total_in / WH, "total_out_wh": total_out / WH, "closure_pct": pct}


def stop_columns() -> tuple[str, ...]:
    """ledger.csv's columns, in order (Ledger.stops' keys)."""
    return (
        "stop",
        "start_s",
        "end_s",
        "speed_start_kmh",
        "speed_end_kmh",
        *(f"{n}_wh" for n in TERMS),
        "total_in_wh",
        "total_out_wh",
        "closure_pct",
    )
