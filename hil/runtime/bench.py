"""The bench's work per plant step and per CAN cycle (write, read, update, in one object); no clock of its own."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from hil.config import BenchConfig, VehicleConfig
from hil.errors import ConfigError
from hil.faults import Fault
from hil.io.can.port import CanPort
from hil.io.can.signals import SendSchedule
from hil.io.record import schema
from hil.ledger import Ledger, LedgerSpec
from hil.plant import driver, wheel_brakes
from hil.plant.driving_schedule import Schedule
from hil.plant.plant import Plant, PlantInputs, PlantState, heun
from hil.rig.pressure_sensor import PressureSensor, PressureSensorParams
from hil.rig.pump_driver import PumpDriver, PumpDriverParams
from hil.rig.valve_driver import ReducingValveDriver
from hil.runtime.faults import FaultSchedule, Hook
from hil.units import KMH_PER_MPS, fraction_to_pct, mps_to_kmh

INPUTS = ("BCU_BrakeCmd",)  # supervised: the valve driver falls back to pass-through when it goes bad
MONITORED = ("BCU_Status",)
# the bench's frames in the order they leave within a cycle: the sensor frame last, in lockstep it closes
# the cycle (the BCU answers it); which are due in a cycle comes from their GenMsgCycleTime
SENDS = ("BENCH_Vehicle", "BENCH_Motor", "BENCH_Battery", "BENCH_Hydraulics", "BENCH_Sensor")
CYCLE_MESSAGE = "BENCH_Sensor"  # its cycle time is the bench's CAN cycle
VALVE_SETTLING_LAGS = 3.0  # a first-order lag is within 5 % of its target after 3 time constants
RECENT_CYCLES = 3  # a BCU's front request follows a sensor reading up to this many cycles old

Peer = Callable[[], object]  # lockstep with the BCU in this process: its cycle, run between write and read
FAULTS_STEP_THE_REFERENCE = "a fault injected while it ran steps the reference, which carries the faults' models"
CycleHook = Callable[["BenchCore"], None]  # run at the end of every update(), on the loop's thread


@dataclass(frozen=True)
class DelayedSchedule(Schedule):
    """A schedule on the bench's clock from `start_s` on: its time 0 is the bench's start_s, its first speed
    before (a scenario started in a running daemon, whose plant steps count from the daemon's start).
    start_s is a multiple of the grid step (0.05 s), so the kernel's lookup shifts by whole cells."""

    start_s: float = 0.0
    _kernel: list[Any] = field(default_factory=list, init=False, repr=False, compare=False)  # made by prepare()

    @classmethod
    def of(cls, schedule: Schedule, start_s: float) -> DelayedSchedule:
        return cls(schedule.name, schedule.time_s, schedule.speed_mps, schedule.source, start_s)

    def prepare(self) -> None:
        """Make the compiled kernel's lookup now, off the loop's thread (a long schedule's takes milliseconds,
        which the loop would spend on the step that swaps it in)."""
        if not self._kernel:
            from hil.runtime import compiled

            self._kernel.append(compiled.schedule_array(self, self.start_s))

    def speed_at(self, t: float) -> float:
        return super().speed_at(t - self.start_s)

    def accel_at(self, t: float) -> float:
        return super().accel_at(t - self.start_s)

    def preview(self, t: float, horizon_s: float) -> float:
        return super().speed_at(t - self.start_s + horizon_s)


@dataclass(frozen=True)
class Pedals:
    """A replayed trace on the plant's grid (one value per step, the last held): the brake as a
    master cylinder pressure (bar) or a pedal force (N, through the pedal, booster and master cylinder),
    and the accelerator (0..1) when the trace has one, else the driver model's or none."""

    pressure: bool
    brake: list[float]
    accelerator: list[float] | None = None


@dataclass
class Integrity:
    """Braking integrity, per plant step: the driver's demand (the master cylinder through the conventional
    brakes' gains and lags) against what the car got (friction front and rear, regen at the wheels).
    A deficit above `threshold` of the demand counts once it has lasted `tolerance_s`: what supervision
    and the valve need to react, two CAN cycles plus the valve's lag to within 5 % (three of its time
    constants, a first-order lag's 5 % settling time; docs/model.md#braking-is-never-lost)."""

    tolerance_s: float
    threshold: float = 0.05
    braking_bar: float = 1.0  # the conventional front pressure above which the driver is braking
    moving_mps: float = 0.3  # and the car is moving: held at a standstill, a deficit changes nothing
    max_pct: float = 0.0  # the largest deficit that lasted beyond the tolerance, % of the demand
    deficit_s: float = 0.0  # time with such a deficit
    episodes: int = 0
    _since: float | None = None  # start of the current deficit episode
    _counted: bool = False

    def step(self, t: float, dt: float, braking: bool, demand_nm: float, deficit_nm: float) -> None:
        if not (braking and deficit_nm > self.threshold * demand_nm):
            self._since = None
            return
        if self._since is None:
            self._since, self._counted = t, False
        if t - self._since >= self.tolerance_s - 1e-9:
            if not self._counted:
                self.episodes += 1
                self._counted = True
            self.deficit_s += dt
            pct = 100.0 * deficit_nm / demand_nm
            if pct > self.max_pct:
                self.max_pct = pct


@dataclass
class Plausibility:
    """The bench's own check of each BCU command before it is applied (docs/model.md#plausible-commands):
    E2E proves a frame intact and fresh, not that its sender is right. A command is implausible when it
    asks for more regen than the motor can give, a front pressure below 0 or above the master cylinder's
    (what the reducing valve can pass) plus a margin, or keeps the front released while the front demand
    is more than the motor could ever make up for, for longer than blending needs to follow the pedal.
    An implausible command is not applied: no regen and pass-through for that cycle, as for an
    unhealthy BCU, so braking stays with the friction brakes."""

    max_regen_nm: float  # the motor's torque limit (N m at the shaft)
    max_wheel_per_motor: float  # wheel torque per motor torque at the highest ratio the car can be in
    front_nm_per_bar: float
    tolerance_s: float  # what blending may take to follow the pedal (Integrity's tolerance)
    regen_margin_nm: float = 0.1  # two steps of RegenTorqueRequest's 0.05 N m
    front_margin_bar: float = 2.0  # sensor noise and a step of its 12-bit range, and the pedal's motion
    released_bar: float = 0.5  # a front request this low keeps the front axle unbraked
    count: int = 0  # commands not applied
    reasons: dict[str, int] = field(default_factory=dict)
    _released_since: float | None = None

    def check(
        self, t: float, regen_nm: float, front_bar: float, regulate: bool, master_bar: float, recent_master_bar: float
    ) -> str | None:
        """Why the command is implausible now, or None. recent_master_bar: the master cylinder's highest
        pressure over the last cycles, which the BCU's request may still follow."""
        why = None
        if not math.isfinite(regen_nm) or regen_nm > self.max_regen_nm + self.regen_margin_nm or regen_nm < 0.0:
            why = "regen_beyond_motor"
        elif regulate and not (-self.front_margin_bar <= front_bar <= recent_master_bar + self.front_margin_bar):
            why = "front_beyond_master"
        released = regulate and front_bar <= self.released_bar
        if released and master_bar * self.front_nm_per_bar > self.max_regen_nm * self.max_wheel_per_motor:
            if self._released_since is None:
                self._released_since = t
            if why is None and t - self._released_since >= self.tolerance_s - 1e-9:
                why = "front_released_under_demand"
        else:
            self._released_since = None
        if why is not None:
            self.count += 1
            self.reasons[why] = self.reasons.get(why, 0) + 1
        return why


@dataclass
class Tracking:
    """Speed error against the schedule, accumulated per plant step."""

    n: int = 0
    sum_sq_kmh2: float = 0.0
    max_kmh: float = 0.0

    @property
    def rms_kmh(self) -> float:
        return math.sqrt(self.sum_sq_kmh2 / self.n) if self.n else 0.0


class BenchCore:
    """Plant, driver, emulated sensor and drivers, and the bench's CAN port.

    step() advances one plant step. cycle() is one CAN cycle: write() the frames due, read() the BCU's,
    update() the valve and pump drivers from its newest command. Write comes first because in lockstep
    the sensor frame closes the cycle and what the BCU answers to it is what the next steps apply. The
    plant's inputs live in one mailbox, `inputs` (PlantInputs): the driver writes the pedals each step,
    update() the regen request, valve and pump each cycle. The loop decides when, and passes "now".
    """

    def __init__(
        self,
        vehicle: VehicleConfig,
        bench: BenchConfig,
        port: CanPort,
        schedule: Schedule | None,
        soc_pct: float,
        grade_rad: float = 0.0,
        pedals: Pedals | None = None,
        faults: tuple[Fault, ...] = (),
        fault_hooks: Mapping[str, Hook] | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.dt = 1.0 / bench.plant_rate_hz
        codec = port.codec
        self.can_period_s = codec.spec(CYCLE_MESSAGE).cycle_time_s
        steps = self.can_period_s * bench.plant_rate_hz
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ConfigError(
                f"plant_rate_hz: {bench.plant_rate_hz:g} Hz does not divide the CAN cycle "
                f"({CYCLE_MESSAGE}'s GenMsgCycleTime in {codec.path.name}, "
                f"{self.can_period_s * 1e3:g} ms) into whole plant steps"
            )
        self.steps_per_cycle = int(round(steps))
        self._sends = SendSchedule((codec.spec(n) for n in SENDS), self.can_period_s)
        self._fields: dict[str, Callable[[PlantState], dict[str, Any]]] = {
            "BENCH_Vehicle": self._vehicle_fields,
            "BENCH_Motor": self._motor_fields,
            "BENCH_Battery": self._battery_fields,
            "BENCH_Hydraulics": self._hydraulics_fields,
            "BENCH_Sensor": self._sensor_fields,
        }
        echo = codec.spec("BCU_BrakeCmd").message.get_signal_by_name("EchoCounter")
        if echo.byte_order != "little_endian":
            raise ConfigError(f"{codec.path.name}: BCU_BrakeCmd.EchoCounter must be little-endian (Intel)")
        self._echo_shift, self._echo_mask = echo.start, (1 << echo.length) - 1
        self._echo_bytes = (echo.start + echo.length + 7) // 8
        self._status = port.signals["BCU_Status"]
        self.plant = Plant(vehicle.plant, self.dt)
        self.state: PlantState = self.plant.initial_state(soc_pct)
        self.inputs = PlantInputs(grade_rad=grade_rad)
        self.port = port
        self.schedule = schedule
        self.pedals = pedals
        self.driver_state = driver.DriverState()
        r = bench.rig
        self.sensor = PressureSensor(
            PressureSensorParams(0.0, r.sensor_range_max_bar, r.sensor_adc_bits, r.sensor_lag_s, r.sensor_noise_bar),
            r.sensor_seed,
        )
        self.valve = ReducingValveDriver()
        self.pump = PumpDriver(PumpDriverParams(r.pump_on_below_bar, r.pump_off_above_bar))
        self.reading = 0.0  # the sensor's last reading (bar; NaN: not available)
        self.bcu_healthy = False
        self.target_mps = 0.0
        self.k = 0  # plant steps done
        self.cycles = 0  # CAN cycles written since the start (or restart_cycles())
        self.tracking = Tracking()
        self._fault_hooks = fault_hooks
        self.faults = FaultSchedule(faults, _bench_sends, fault_hooks) if faults else None
        # called at the end of every update() (every CAN cycle, in both loops and the start-up handshakes), on
        # the loop's thread: the control API's commands, stimuli and snapshot (hil/control/live.py)
        self.cycle_hooks: list[CycleHook] = []
        self.regen_enabled = True  # False: the operator's gate, no regen and the valve in pass-through
        # braking integrity: a conventional front line beside the real one, the regen's gain to the wheels
        p = vehicle.plant
        self._front_nm_per_bar = wheel_brakes.axle_torque_nm(p.wheel_brakes, 1.0, True)
        self._alpha_front = 1.0 - math.exp(-self.dt / p.wheel_brakes.front_line_lag_s)
        self._wheel_per_motor_nm = p.vehicle.final_drive_ratio / (
            p.vehicle.cvt_efficiency * p.vehicle.final_drive_efficiency
        )
        self._aux_loss_nm = p.engine.aux_loss_nm
        self._conventional_front_bar = 0.0
        self.integrity = Integrity(2 * self.can_period_s + VALVE_SETTLING_LAGS * p.reducing_valve.lag_s)
        self.plausibility = Plausibility(
            p.motor.max_torque_nm,
            p.cvt.ratio_max * self._wheel_per_motor_nm,
            self._front_nm_per_bar,
            self.integrity.tolerance_s,
        )
        self._recent_master_bar = [0.0] * RECENT_CYCLES
        # the energy ledger (docs/energy.md), sampled where the record samples its rows
        self.algorithm = bench.bcu.algorithm  # the bench's; a scenario may name another (summarize knows)
        self.ledger = Ledger(LedgerSpec(p, vehicle.regen))
        self._ledger_every = bench.record.decimation
        self.ledger.sample(self.state, 0.0)
        self.braking_demand_nm = 0.0
        self.braking_deficit_nm = 0.0
        # what the BCU says of itself (BCU_Status): mode 2 is fail-safe
        self.bcu_mode = 0
        self.bcu_fault_episodes = 0
        self.bcu_failsafe_s = 0.0
        self._status_seen: object = None
        self._bcu_was_active = False
        # which plant steps, and why not the compiled one (summary.json says both)
        self.plant_note: str | None = None
        self._fast = self._compiled(bench.plant, bool(faults))
        self.plant_code = "compiled" if self._fast is not None else "reference"

    def _compiled(self, wanted: str, faults: bool) -> _Compiled | None:
        """The compiled steps for a bench without faults (their models live in the reference), or None."""
        if wanted != "compiled":
            self.plant_note = f"the bench config asks for plant: {wanted}"
        elif faults:
            self.plant_note = "a run with faults steps the reference, which carries the faults' models"
        elif self.plant._integrator is not heun:
            self.plant_note = "the compiled plant integrates with Heun only"
        else:
            from hil.runtime import compiled  # numba's import and the kernel's cache load only where used

            kernel = compiled.kernel()
            if kernel is not None:
                return _Compiled(self, kernel)
            self.plant_note = f"the compiled plant is not available: {compiled.why_not()}"
        return None

    @property
    def t(self) -> float:
        return self.k * self.dt

    # -- changes while it runs (the control API; on the loop's thread, between CAN cycles) -----------------

    def use_reference(self, why: str) -> None:
        """From the next step on, the pure-Python reference steps the plant (which carries the faults'
        models). The compiled steps mirror every attribute of the bench after each call (_Compiled), so the
        reference goes on from exactly where they stopped."""
        if self._fast is not None:
            self._fast = None
            self.plant_code = "reference"
            self.plant_note = f"{why} (from t = {self.t:.3f} s; compiled before)"

    def add_fault(self, fault: Fault) -> int:
        """A fault added while the bench runs (the control API), due from the next step on; the run steps
        the reference from now on. Returns its index in the schedule's report."""
        self.use_reference(FAULTS_STEP_THE_REFERENCE)
        if self.faults is None:
            self.faults = FaultSchedule((), _bench_sends, self._fault_hooks)
        return self.faults.add(fault)

    def clear_fault(self, index: int) -> bool:
        """End a fault now (or cancel it before it started); False if it was not pending or running."""
        return self.faults is not None and self.faults.clear(index, self.t)

    def active_faults(self) -> list[tuple[int, Fault, float | None]]:
        """(index, fault, start_s or None if not started yet) of the faults pending or running."""
        return [] if self.faults is None else self.faults.active()

    def reset_tracking(self) -> None:
        """The speed error against the schedule and the energy ledger count from here (a scenario started in a
        running daemon)."""
        self.tracking = Tracking()
        if self._fast is not None:
            self._fast.reset_tracking()
        self.ledger = Ledger(self.ledger.spec)  # and the ledger: its stops are the scenario's
        self.ledger.sample(self.state, self.inputs.accelerator)

    # -- the plant step ------------------------------------------------------------------------------

    def _compiled_now(self) -> _Compiled | None:
        """The compiled steps while nothing they do not model is at work: a fault schedule (added while the
        bench runs), or a fault injected straight into the plant or the sensor, the parts the kernel steps.
        The first such fault hands the bench to the reference for good (use_reference)."""
        fast = self._fast
        faulted = self.faults is not None or self.plant.faults is not None or self.sensor.fault is not None
        if fast is not None and faulted:
            self.use_reference(FAULTS_STEP_THE_REFERENCE)
            return None
        return fast

    def advance(self, n: int) -> None:
        """n plant steps at once: the compiled kernel where it runs (one call), else step() n times."""
        fast = self._compiled_now()
        if fast is not None:
            fast.steps(n)
            if self.k % self._ledger_every == 0:
                self.ledger.sample(self.state, self.inputs.accelerator)
        else:
            for _ in range(n):
                self.step()

    def step(self) -> None:
        """One plant step: faults due, pedals (driver model or replayed trace), plant, sensor, integrity."""
        fast = self._compiled_now()
        if fast is not None:
            fast.steps(1)
            if self.k % self._ledger_every == 0:
                self.ledger.sample(self.state, self.inputs.accelerator)
            return
        if self.faults is not None:
            self.faults.step(self)
        t = self.k * self.dt
        dp = self.vehicle.driver
        u = self.inputs
        accelerator, brake, override = u.accelerator, u.brake_pedal_force_n, u.master_cylinder_override_bar
        if self.schedule is not None and (self.pedals is None or self.pedals.accelerator is None):
            self.driver_state, (accelerator, brake) = driver.step(
                dp,
                self.driver_state,
                self.schedule.preview(t, dp.preview_s),
                self.schedule.accel_at(t + dp.preview_s),
                self.state.speed_mps,
                self.dt,
            )
        if self.pedals is not None:
            accelerator, brake, override = self._replay(self.k, accelerator, brake, override)
        u = self.inputs = PlantInputs(
            accelerator,
            brake,
            override,
            u.regen_torque_request_nm,
            u.front_valve_active,
            u.front_pressure_command_bar,
            u.pump_on,
            u.grade_rad,
        )
        s = self.state = self.plant.step(self.state, u)
        self.reading = self.sensor.step(s.master_cylinder_bar, self.dt)
        ref0 = self._conventional_front_bar
        ref = self._conventional_front_bar = ref0 + (s.master_cylinder_bar - ref0) * self._alpha_front
        demand = 0.5 * (ref0 + ref) * self._front_nm_per_bar + s.rear_brake_torque_nm
        # the engine's drag in fuel cut brakes the car through the shaft as regen does (the ledger's "engine drag")
        te = s.engine_torque_nm
        drag = self._aux_loss_nm - te if s.clutch_locked and te <= 0.0 else 0.0
        got = (
            s.front_brake_torque_nm
            + s.rear_brake_torque_nm
            + (s.regen_torque_nm + drag) * s.ratio * self._wheel_per_motor_nm
        )
        self.braking_demand_nm, self.braking_deficit_nm = demand, demand - got
        braking = ref > self.integrity.braking_bar and s.speed_mps > self.integrity.moving_mps
        self.integrity.step(t, self.dt, braking, demand, demand - got)
        self.k += 1
        if self.schedule is not None:
            self.target_mps = self.schedule.speed_at(self.k * self.dt)
            err = abs(self.target_mps - s.speed_mps) * KMH_PER_MPS
            tr = self.tracking
            tr.n += 1
            tr.sum_sq_kmh2 += err * err
            if err > tr.max_kmh:
                tr.max_kmh = err
        if self.k % self._ledger_every == 0:
            self.ledger.sample(s, u.accelerator)

    def _replay(
        self, k: int, accelerator: float, brake: float, override: float | None
    ) -> tuple[float, float, float | None]:
        """The trace owns the brake; the accelerator too when it has one (else the driver's, or none)."""
        tr = self.pedals
        assert tr is not None
        i = k if k < len(tr.brake) else len(tr.brake) - 1
        if tr.pressure:
            override, brake = tr.brake[i], 0.0
        else:
            brake = tr.brake[i]
        if tr.accelerator is not None:
            accelerator = tr.accelerator[i]
        elif self.schedule is None:
            accelerator = 0.0  # neither trace nor schedule drives: the car coasts
        return accelerator, brake, override

    def come_to_rest(self) -> None:
        """From now on the driver model brakes the car to a standstill and holds it there (a daemon idling
        after its scenario): no schedule ahead, no trace."""
        self.schedule = Schedule.from_samples(
            "rest", (0.0, 1.0), (0.0, 0.0), "the bench at rest", where="BenchCore.come_to_rest"
        )
        self.pedals = None
        self.inputs = self.inputs._replace(master_cylinder_override_bar=None)

    # -- the CAN cycle -------------------------------------------------------------------------------

    def cycle(
        self,
        now_s: float,
        reply_timeout_s: float | None = None,
        peer: Peer | None = None,
        spin_s: float = 0.0,
        meanwhile: Callable[[], None] | None = None,
    ) -> bool:
        """One CAN cycle at `now_s`: write, (the embedded lockstep BCU's cycle), read, update. With
        reply_timeout_s (lockstep) read waits for the BCU's answer to this cycle's sensor frame, polling
        for spin_s of it before it blocks; False if it did not come in time (and nothing is updated).
        meanwhile: called once the frames are out, before the answer is read (the state is as written)."""
        counter = self.write()
        if meanwhile is not None:
            meanwhile()
        if peer is not None:
            peer()
        if reply_timeout_s is None or counter is None:  # realtime, or a dropped sensor frame: nothing to await
            self.read(now_s)
        elif not self.read(now_s, counter, reply_timeout_s, spin_s):
            return False
        self.update(now_s)
        return True

    def write(self) -> int | None:
        """The bench's frames due in this cycle; returns the alive counter the sensor frame carried on
        the wire, None if a fault dropped it (then no BCU answers this cycle in lockstep)."""
        s = self.state
        t = self.k * self.dt
        send = self.port.send_fields
        counter: int | None = 0
        for name in self._sends.due(self.cycles):
            counter = send(name, self._fields[name](s), timestamp=t)
        if self.faults is not None:
            self.port.tick(t)  # a babbling node's frames, after the bench's own
        self.cycles += 1
        return counter

    def _vehicle_fields(self, s: PlantState) -> dict[str, Any]:
        return {
            "clutch_locked": s.clutch_locked,
            "speed_kmh": mps_to_kmh(s.speed_mps),
            "motor_speed_rad_s": s.engine_speed_rad_s,
            "ratio": s.ratio,
        }

    def _motor_fields(self, s: PlantState) -> dict[str, Any]:
        return {"regen_actual_nm": s.regen_torque_nm}

    def _battery_fields(self, s: PlantState) -> dict[str, Any]:
        return {"soc_pct": fraction_to_pct(s.soc), "charge_limit_w": s.charge_limit_w}

    def _hydraulics_fields(self, s: PlantState) -> dict[str, Any]:
        u = self.inputs
        return {
            "pump_on": u.pump_on,
            "valve_active": u.front_valve_active,
            "accumulator_bar": s.accumulator_bar,
            "front_bar": s.front_bar,
            "rear_bar": s.rear_bar,
        }

    def _sensor_fields(self, s: PlantState) -> dict[str, Any]:
        return {"master_cylinder_bar": self.reading}

    def read(self, now_s: float, echo: int | None = None, timeout_s: float = 0.0, spin_s: float = 0.0) -> bool:
        """The BCU's frames waiting on the bus (up to timeout_s for the first), decoded and supervised.
        With `echo` (lockstep), wait up to timeout_s for the BCU_BrakeCmd that answers the sensor frame
        with that alive counter; returns whether it came."""
        port = self.port
        if echo is None:
            port.receive(now_s, timeout_s=timeout_s)
            return True
        arrivals = port.arrivals
        end = time.monotonic() + timeout_s
        while True:
            remaining = end - time.monotonic()
            if remaining <= 0.0:
                return False
            before = arrivals.get("BCU_BrakeCmd", 0)
            port.receive(now_s, timeout_s=remaining, until="BCU_BrakeCmd", spin_s=spin_s)
            if arrivals.get("BCU_BrakeCmd", 0) > before:
                # the answer is its arrival, whatever a fault did to it (supervision judges the content);
                # its echo is read off the raw bytes, a frame too short to hold it answers this cycle
                raw = port.last_arrival["BCU_BrakeCmd"]
                if len(raw) < self._echo_bytes:
                    return True
                if (int.from_bytes(raw, "little") >> self._echo_shift) & self._echo_mask == echo:
                    return True

    def update(self, now_s: float) -> None:
        """The BCU's newest command through supervision and the valve and pump drivers into the mailbox."""
        sup = self.port.supervisor
        sup.poll(now_s)
        self.bcu_healthy = healthy = sup.healthy
        status = self.port.latest.get("BCU_Status")
        if status is not None and status is not self._status_seen:  # a new BCU_Status: what the BCU says of itself
            self._status_seen = status
            fields = self._status.from_wire(status.values)
            self.bcu_mode = fields["mode"]
            self.bcu_fault_episodes = max(self.bcu_fault_episodes, fields["fault_count"])
            self._bcu_was_active = self._bcu_was_active or self.bcu_mode == 1
        if self.bcu_mode == 2 and self._bcu_was_active:  # not its start-up, before its inputs first passed
            self.bcu_failsafe_s += self.can_period_s
        cmd = self.port.fields("BCU_BrakeCmd")
        regulate = cmd is not None and cmd["regulate"]  # what the BCU last asked for
        request = cmd["front_pressure_bar"] if cmd is not None else 0.0
        s = self.state
        recent = self._recent_master_bar
        recent[self.cycles % RECENT_CYCLES] = s.master_cylinder_bar
        if healthy and cmd is not None:
            why = self.plausibility.check(
                now_s, cmd["regen_torque_nm"], request, regulate, s.master_cylinder_bar, max(recent)
            )
            healthy = why is None  # an implausible command is not applied
        period = self.can_period_s  # the drivers are stepped once per CAN cycle
        if not self.regen_enabled:  # the operator's gate: braking with the friction brakes alone, as asked
            regulate = False  # pass-through, not a fallback: the BCU is not at fault
        vc = self.valve.step(request, regulate, healthy, s.master_cylinder_bar, period)
        # no healthy BCU, no regen: braking stays with the friction brakes
        regen = cmd["regen_torque_nm"] if healthy and cmd is not None and self.regen_enabled else 0.0
        pump_on = self.pump.step(s.accumulator_bar, period)
        u = self.inputs
        self.inputs = PlantInputs(
            u.accelerator,
            u.brake_pedal_force_n,
            u.master_cylinder_override_bar,
            regen,
            vc.active,
            vc.pressure_bar,
            pump_on,
            u.grade_rad,
        )
        for hook in self.cycle_hooks:
            hook(self)

    def restart_cycles(self, clock_offset_s: float = 0.0) -> None:
        """The run starts: cycles count from 0 again (the 20 ms frames keep their phase whatever the
        start-up took), and supervision's clock restarts clock_offset_s after its old zero."""
        self.cycles = 0
        if clock_offset_s:
            self.port.supervisor.rebase(clock_offset_s)

    # -- the record ----------------------------------------------------------------------------------

    def record_row(self) -> tuple[float, ...]:
        return schema.row(self)


def preload(plant: str, faults: bool) -> None:
    """Where a run will step the compiled plant (BenchCore._compiled), import numba and load the kernel on a
    thread of its own now: half a second that overlaps the run's other set-up (the channel check, the BCU's
    start) instead of adding to it; BenchCore waits for it."""
    if plant == "compiled" and not faults:
        threading.Thread(target=_load_kernel, name="hil-plant-load", daemon=True).start()


def _load_kernel() -> None:
    from hil.runtime import compiled

    compiled.kernel()


def _bench_sends(message: str) -> bool:
    return message in SENDS


class _Compiled:
    """BenchCore.step's work for n steps in one call of the compiled kernel (hil/runtime/compiled.py).

    The kernel's state vector holds the driver's, the sensor's, the integrity check's and the tracking's
    state between calls; the bench's attributes mirror it after every call (what the record, the CAN
    frames and the summary read), and the plant state and inputs go in from them before every call, so
    whatever set them between calls (the BCU's commands, a rest after a scenario) is what the kernel uses.
    """

    def __init__(self, core: BenchCore, kernel: Any) -> None:
        import numpy as np

        from hil.runtime import compiled as cc

        self.core, self.kernel, self.cc = core, kernel, cc
        self.c = cc.constants(core.plant, core.vehicle.driver, core.sensor, core.integrity, core._wheel_per_motor_nm)
        self.st = np.zeros(cc.N_STATE)
        self.st[cc.S_FILTERED] = math.nan
        self.st[cc.I_SINCE] = math.nan
        self.np = np
        self._no_noise = np.zeros(0)
        self._state_in: object = None  # the PlantState the vector holds (written back by the kernel)
        self._schedule: object = None
        self._sched = cc.NO_SCHEDULE
        pedals = core.pedals
        self._pedals: object = pedals
        self._trace = self._trace_arrays(pedals)

    def _trace_arrays(self, pedals: Pedals | None) -> tuple[Any, Any, bool]:
        cc, np = self.cc, self.np
        if pedals is None:
            return cc.NO_TRACE, cc.NO_TRACE, False
        brake = np.asarray(pedals.brake, dtype=np.float64)
        accel = cc.NO_TRACE if pedals.accelerator is None else np.asarray(pedals.accelerator, dtype=np.float64)
        return brake, accel, bool(pedals.pressure)

    def _schedule_array(self, schedule: Schedule) -> Any:
        if isinstance(schedule, DelayedSchedule):
            return schedule._kernel[0] if schedule._kernel else self.cc.schedule_array(schedule, schedule.start_s)
        return self.cc.schedule_array(schedule)

    def reset_tracking(self) -> None:
        self.st[self.cc.T_N : self.cc.T_MAX + 1] = 0.0

    def steps(self, n: int) -> None:
        core, cc, st = self.core, self.cc, self.st
        if core.state is not self._state_in:
            st[: cc.N_PLANT] = core.state
        u = core.inputs
        st[cc.U_ACCEL : cc.U_GRADE + 1] = (
            u.accelerator,
            u.brake_pedal_force_n,
            math.nan if u.master_cylinder_override_bar is None else u.master_cylinder_override_bar,
            u.regen_torque_request_nm,
            u.front_valve_active,
            u.front_pressure_command_bar,
            u.pump_on,
            u.grade_rad,
        )
        st[cc.B_K] = core.k
        if core.schedule is not self._schedule:
            self._schedule = core.schedule
            self._sched = cc.NO_SCHEDULE if core.schedule is None else self._schedule_array(core.schedule)
        if core.pedals is not self._pedals:
            self._pedals = core.pedals
            self._trace = self._trace_arrays(core.pedals)
        sensor = core.sensor
        # the sensor's own noise, draw for draw as its step() would
        if sensor.params.noise_std_bar > 0.0:
            noise = sensor.noise(n)
        else:
            if self._no_noise.shape[0] < n:
                self._no_noise = self.np.zeros(n)
            noise = self._no_noise
        brake, accel, pressure = self._trace
        self.kernel(n, st, self.c, noise, self._sched, brake, accel, pressure)

        v = st.tolist()
        plant = v[: cc.N_PLANT]
        plant[37] = plant[37] != 0.0  # front_valve_active, clutch_locked: bools in PlantState
        plant[38] = plant[38] != 0.0
        core.state = self._state_in = tuple.__new__(PlantState, plant)
        core.inputs = PlantInputs(
            v[cc.U_ACCEL],
            v[cc.U_BRAKE],
            None if math.isnan(v[cc.U_OVERRIDE]) else v[cc.U_OVERRIDE],
            u.regen_torque_request_nm,
            u.front_valve_active,
            u.front_pressure_command_bar,
            u.pump_on,
            u.grade_rad,
        )
        core.driver_state = driver.DriverState(v[cc.D_INTEGRAL], v[cc.D_V_PREV], v[cc.D_ACCEL])
        reading = v[cc.S_READING]
        core.reading = reading
        sensor._filtered_bar = v[cc.S_FILTERED]
        sensor._analog_bar = v[cc.S_ANALOG]
        sensor._last, sensor._has_last = reading, True
        sensor._steps += n
        core.k = int(v[cc.B_K])
        core.target_mps = v[cc.B_TARGET]
        core._conventional_front_bar = v[cc.B_CONV_FRONT]
        core.braking_demand_nm, core.braking_deficit_nm = v[cc.B_DEMAND], v[cc.B_DEFICIT]
        ig = core.integrity
        ig.max_pct, ig.deficit_s, ig.episodes = v[cc.I_MAX_PCT], v[cc.I_DEFICIT_S], int(v[cc.I_EPISODES])
        ig._since = None if math.isnan(v[cc.I_SINCE]) else v[cc.I_SINCE]
        ig._counted = v[cc.I_COUNTED] != 0.0
        tr = core.tracking
        tr.n, tr.sum_sq_kmh2, tr.max_kmh = int(v[cc.T_N]), v[cc.T_SUM_SQ], v[cc.T_MAX]
