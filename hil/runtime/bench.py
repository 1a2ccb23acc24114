"""The bench's work per plant step and per CAN cycle: driver, plant, emulated rig, frames; no clock of its own."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.config import BenchConfig, VehicleConfig
from hil.io.can.port import CanPort
from hil.rig.devices import PressureSensor, PressureSensorParams, PumpDriver, PumpDriverParams, ReducingValveDriver
from hil.plant import driver
from hil.plant.driving_schedule import Schedule
from hil.plant.engine import RPM
from hil.plant.plant import Plant, PlantInputs, PlantState

INPUTS = ("BCU_BrakeCmd",)  # supervised: the valve driver falls back to pass-through when it goes bad
MONITORED = ("BCU_Status",)

# recorded signals, in signals.csv order; the unit is the name's suffix
COLUMNS = ("t_s", "target_speed_kmh", "speed_kmh", "distance_m", "accelerator", "brake_pedal_force_n",
           "master_cylinder_bar", "sensor_bar", "front_bar", "rear_bar", "accumulator_bar", "pump_on",
           "valve_active", "front_command_bar", "regen_request_nm", "regen_torque_nm", "motor_torque_nm",
           "engine_torque_nm", "engine_speed_rpm", "ratio", "soc_pct", "battery_power_w", "fuel_g",
           "front_brake_torque_nm", "rear_brake_torque_nm", "bcu_healthy")


@dataclass(frozen=True)
class Pedals:
    """A replayed trace on the plant's grid (one value per step, the last held): the brake as a
    master cylinder pressure (bar) or a pedal force (N, through the pedal, booster and master cylinder),
    and the accelerator (0..1) when the trace has one, else the driver model's or none."""

    pressure: bool
    brake: list[float]
    accelerator: list[float] | None = None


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

    step() advances one plant step; send_frames() and apply_commands() are the two halves of a CAN
    cycle, which the loop calls at the CAN rate with its own notion of "now".
    """

    def __init__(self, vehicle: VehicleConfig, bench: BenchConfig, port: CanPort, schedule: Schedule | None,
                 soc_pct: float, grade_rad: float = 0.0, pedals: Pedals | None = None) -> None:
        self.vehicle = vehicle
        self.dt = 1.0 / bench.plant_rate_hz
        self.steps_per_cycle = int(round(bench.can_period_s * bench.plant_rate_hz))
        self.plant = Plant(vehicle.plant, self.dt)
        self.state: PlantState = self.plant.initial_state(soc_pct)
        self.port = port
        self.schedule = schedule
        self.pedals = pedals
        self.grade = grade_rad
        self.driver_state = driver.DriverState()
        r = bench.rig
        self.sensor = PressureSensor(PressureSensorParams(0.0, r.sensor_range_max_bar, r.sensor_adc_bits,
                                                          r.sensor_lag_s, r.sensor_noise_bar), r.sensor_seed)
        self.valve = ReducingValveDriver()
        self.pump = PumpDriver(PumpDriverParams(r.pump_on_below_bar, r.pump_off_above_bar))
        self.reading: float | None = 0.0
        self.valve_active = False
        self.front_command = 0.0
        self.regen_request = 0.0
        self.pump_on = False
        self.bcu_healthy = False
        self.accelerator = 0.0
        self.brake_force = 0.0
        self.pressure_override: float | None = None
        self.target_mps = 0.0
        self.k = 0  # plant steps done
        self.cycles = 0
        self.sensor_counter = 0
        self.tracking = Tracking()

    @property
    def t(self) -> float:
        return self.k * self.dt

    def step(self) -> None:
        """One plant step: pedals (driver model or replayed trace), plant, sensor."""
        t = self.k * self.dt
        dp = self.vehicle.driver
        s = self.state
        if self.schedule is not None and (self.pedals is None or self.pedals.accelerator is None):
            self.driver_state, pedals = driver.step(dp, self.driver_state, self.schedule.preview(t, dp.preview_s),
                                                    self.schedule.accel_at(t + dp.preview_s), s.speed_mps, self.dt)
            self.accelerator, self.brake_force = pedals
        if self.pedals is not None:
            self._replay(self.k)
        s = self.state = self.plant.step(s, PlantInputs(
            self.accelerator, self.brake_force, self.pressure_override, self.regen_request, self.valve_active,
            self.front_command, self.pump_on, self.grade))
        self.reading = self.sensor.step(s.master_cylinder_bar, self.dt)
        self.k += 1
        if self.schedule is not None:
            self.target_mps = self.schedule.speed_at(self.k * self.dt)
            err = abs(self.target_mps - s.speed_mps) * 3.6
            tr = self.tracking
            tr.n += 1
            tr.sum_sq_kmh2 += err * err
            if err > tr.max_kmh:
                tr.max_kmh = err

    def come_to_rest(self) -> None:
        """From now on the driver model brakes the car to a standstill and holds it there (a daemon idling
        after its scenario): no schedule ahead, no trace."""
        self.schedule = Schedule.from_samples("rest", (0.0, 1.0), (0.0, 0.0), "the bench at rest",
                                              where="BenchCore.come_to_rest")
        self.pedals = None
        self.pressure_override = None

    def _replay(self, k: int) -> None:
        """The trace owns the brake; the accelerator too when it has one (else the driver's, or none)."""
        tr = self.pedals
        assert tr is not None
        i = k if k < len(tr.brake) else len(tr.brake) - 1
        if tr.pressure:
            self.pressure_override, self.brake_force = tr.brake[i], 0.0
        else:
            self.brake_force = tr.brake[i]
        if tr.accelerator is not None:
            self.accelerator = tr.accelerator[i]
        elif self.schedule is None:
            self.accelerator = 0.0  # neither trace nor schedule drives: the car coasts

    def send_frames(self) -> int:
        """The bench's frames of this CAN cycle (20 ms ones every other cycle), the sensor frame last:
        in lockstep it closes the cycle. Returns the sensor frame's alive counter."""
        s = self.state
        send = self.port.send
        t = self.k * self.dt
        send("BENCH_Vehicle", {"ClutchLocked": 1 if s.clutch_locked else 0, "VehicleSpeed": s.speed_mps * 3.6,
                               "MotorSpeed": s.engine_speed_rad_s / RPM, "CvtRatio": s.ratio}, timestamp=t)
        if self.cycles % 2 == 0:
            send("BENCH_Battery", {"BatterySoc": s.soc * 100.0, "ChargePowerLimit": s.charge_limit_w * 1e-3},
                 timestamp=t)
            send("BENCH_Hydraulics", {"PumpOn": 1 if self.pump_on else 0, "ValveActive": 1 if self.valve_active else 0,
                                      "AccumulatorPressure": s.accumulator_bar, "FrontPressure": s.front_bar,
                                      "RearPressure": s.rear_bar}, timestamp=t)
        self.sensor_counter = self.port.next_counter("BENCH_Sensor")
        send("BENCH_Sensor", {"MasterCylPressure": math.nan if self.reading is None else self.reading},
             counter=self.sensor_counter, timestamp=t)
        self.cycles += 1
        return self.sensor_counter

    def apply_commands(self, now_s: float) -> None:
        """The BCU's newest command through supervision and the valve and pump drivers."""
        sup = self.port.supervisor
        sup.poll(now_s)
        self.bcu_healthy = healthy = sup.healthy
        cmd = self.port.latest.get("BCU_BrakeCmd")
        regulate = cmd is not None and cmd.values["ValveMode"] == 1  # what the BCU last asked for
        request = cmd.values["FrontPressureRequest"] if cmd is not None else 0.0
        s = self.state
        vc = self.valve.step(request, regulate, healthy, s.master_cylinder_bar, self.dt)
        self.valve_active, self.front_command = vc.active, vc.pressure_bar
        # no healthy BCU, no regen: braking stays with the friction brakes
        self.regen_request = cmd.values["RegenTorqueRequest"] if healthy and cmd is not None else 0.0
        self.pump_on = self.pump.step(s.accumulator_bar, self.dt)

    def record_row(self) -> tuple[float, ...]:
        s = self.state
        return (self.k * self.dt, self.target_mps * 3.6, s.speed_mps * 3.6, s.distance_m, self.accelerator,
                self.brake_force, s.master_cylinder_bar, math.nan if self.reading is None else self.reading,
                s.front_bar, s.rear_bar, s.accumulator_bar, float(self.pump_on), float(self.valve_active),
                self.front_command, self.regen_request, s.regen_torque_nm, s.motor_torque_nm, s.engine_torque_nm,
                s.engine_speed_rad_s / RPM, s.ratio, s.soc * 100.0, s.battery_power_w, s.fuel_g,
                s.front_brake_torque_nm, s.rear_brake_torque_nm, float(self.bcu_healthy))
