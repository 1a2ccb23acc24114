"""The BCU as a CAN node: decode the bench's frames, run the regen algorithm, send commands on a fixed cycle."""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass

from hil.bcu import regen
from hil.bcu.regen import BrakeGeometry, Command, Measurements, RegenParams
from hil.config import VehicleConfig
from hil.io.can.port import CanPort, CyclicMessage
from hil.io.can.supervision import Fault
from hil.plant.engine import RPM

INPUTS = ("BENCH_Sensor", "BENCH_Vehicle", "BENCH_Battery")
MODE_INIT, MODE_ACTIVE, MODE_FAILSAFE = 0, 1, 2
NO_BENCH_WARNING_S = 5.0
STATUS_EVERY = 5  # command cycles per status frame (10 ms x 5 = the DBC's 50 ms)


def geometry(cfg: VehicleConfig) -> BrakeGeometry:
    """The BCU's calibration: the brake and driveline numbers of the vehicle parameter set."""
    p = cfg.plant
    wb, m = p.wheel_brakes, p.motor
    return BrakeGeometry(wb.front_cylinder_area_m2, wb.rear_cylinder_area_m2, wb.pad_friction_coefficient,
                         wb.effective_radius_m, p.vehicle.final_drive_ratio, m.max_torque_nm,
                         m.max_power_kw * 1e3, m.max_speed_rpm * RPM)


@dataclass
class BcuStats:
    cycles: int = 0
    failsafe_cycles: int = 0
    regen_cycles: int = 0


class BcuNode:
    """Supervised inputs -> Fig. 4 -> BCU_BrakeCmd; fail-safe (no regen, pass-through) while any input
    is bad. The node owns no clock: the caller passes the time (monotonic, or the lockstep cycle)."""

    def __init__(self, port: CanPort, params: RegenParams, geom: BrakeGeometry, algorithm: str,
                 log: logging.Logger | None = None) -> None:
        if algorithm not in ("I", "II"):
            raise ValueError(f"algorithm must be I or II, got {algorithm!r}")
        self.port = port
        self.params = params
        self.geom = geom
        self.algorithm = algorithm
        self.log = log or logging.getLogger("hil.bcu")
        self.mode = MODE_INIT
        self.stats = BcuStats()
        self.last_command: Command = regen.PASS_THROUGH

    # -- pure-ish core of a cycle ------------------------------------------------------------------

    def _measurements(self) -> Measurements | None:
        try:
            s = self.port.latest["BENCH_Sensor"].values
            v = self.port.latest["BENCH_Vehicle"].values
            b = self.port.latest["BENCH_Battery"].values
        except KeyError:
            return None
        return Measurements(s["MasterCylPressure"], v["VehicleSpeed"], v["MotorSpeed"] * RPM, v["CvtRatio"],
                            b["BatterySoc"], b["ChargePowerLimit"] * 1e3)

    def decide(self, now_s: float) -> Command:
        """One BCU cycle after the inputs were received: supervision, then the algorithm or fail-safe."""
        self.port.supervisor.poll(now_s)
        self.stats.cycles += 1
        m = self._measurements()
        if not self.port.supervisor.healthy or m is None:
            if self.mode != MODE_FAILSAFE and self.mode != MODE_INIT:
                self.log.warning("BCU: fail-safe (%s): no regen, front pressure follows the master cylinder",
                                 self.port.supervisor.faults)
            self.mode = MODE_INIT if self.mode == MODE_INIT and m is None else MODE_FAILSAFE
            self.stats.failsafe_cycles += 1
            p_m = m.master_cylinder_bar if m is not None and not math.isnan(m.master_cylinder_bar) else 0.0
            cmd = regen.PASS_THROUGH._replace(front_pressure_bar=p_m)
        else:
            if self.mode != MODE_ACTIVE:
                self.log.info("BCU: inputs good, regen algorithm %s active", self.algorithm)
            self.mode = MODE_ACTIVE
            cmd = regen.command(self.params, self.geom, m, self.algorithm)
            if cmd.regen_torque_nm > 0.0:
                self.stats.regen_cycles += 1
        self.last_command = cmd
        return cmd

    def command_values(self, cmd: Command) -> dict[str, float]:
        sensor = self.port.latest.get("BENCH_Sensor")
        echo = sensor.counter if sensor is not None and sensor.counter is not None else 0
        return {"EchoCounter": echo, "RegenTorqueRequest": cmd.regen_torque_nm,
                "FrontPressureRequest": cmd.front_pressure_bar, "ValveMode": 1 if cmd.regulate else 0}

    def status_values(self) -> dict[str, float]:
        f = self.port.supervisor.faults
        counts = self.port.supervisor.counts()
        return {"Mode": self.mode, "Algorithm": 0 if self.algorithm == "I" else 1,
                "InputTimeout": int(bool(f & Fault.TIMEOUT)), "CrcError": int(bool(f & Fault.CRC)),
                "CounterError": int(bool(f & Fault.COUNTER)), "DlcError": int(bool(f & Fault.DLC)),
                "SensorInvalid": int(bool(f & Fault.INVALID)),
                "RegenActive": int(self.last_command.regen_torque_nm > 0.0),
                "FaultCount": min(255, counts["episodes"])}

    # -- the two ways to run it --------------------------------------------------------------------

    def run_realtime(self, stop: threading.Event, period_s: float = 0.01) -> None:
        """Fixed cycle on absolute monotonic deadlines; commands go out by send_periodic (the kernel's
        broadcast manager on socketcan) and are refreshed in place every cycle."""
        cmd_task: CyclicMessage = self.port.start_cyclic("BCU_BrakeCmd", self.command_values(self.last_command))
        status_task = self.port.start_cyclic("BCU_Status", self.status_values())
        deadline = start = time.monotonic()
        silent = True  # until the first bench frame: a BCU on the wrong channel looks idle otherwise
        try:
            while not stop.is_set():
                now = time.monotonic()
                self.port.receive(now)
                if silent and (self.port.frames_rx or now - start > NO_BENCH_WARNING_S):
                    if not self.port.frames_rx:
                        self.log.warning("BCU: no frame from a bench in %.0f s (is it on the same interface and "
                                         "channel?); waiting", NO_BENCH_WARNING_S)
                    silent = False
                cmd_task.update(self.command_values(self.decide(now)))
                if self.stats.cycles % STATUS_EVERY == 0:
                    status_task.update(self.status_values())
                deadline += period_s
                late = time.monotonic() - deadline
                if late > period_s:  # a stall: skip the missed cycles instead of bursting through them
                    deadline += period_s * int(late / period_s)
                stop.wait(max(0.0, deadline - time.monotonic()))
        finally:
            self.port.stop_cyclic()

    def lockstep_cycle(self, cycle: int, cycle_s: float = 0.01, wait_s: float = 0.0) -> bool:
        """Answer one bench cycle: take its frames up to BENCH_Sensor (waiting up to wait_s), reply
        with BCU_BrakeCmd (and BCU_Status every STATUS_EVERY cycles). Supervision runs on the bench's
        cycle count, so a lockstep run is independent of wall time. False: no sensor frame came."""
        now = cycle * cycle_s
        got = self.port.receive(now, timeout_s=wait_s, until="BENCH_Sensor")
        if not any(d.name == "BENCH_Sensor" for d in got):
            return False
        self.port.send("BCU_BrakeCmd", self.command_values(self.decide(now)))
        if cycle % STATUS_EVERY == 0:
            self.port.send("BCU_Status", self.status_values())
        return True

    def run_lockstep(self, stop: threading.Event, cycle_s: float = 0.01, wait_s: float = 0.5) -> None:
        """Answer each bench cycle at once, until stop (the bench idle or gone: nothing to answer)."""
        cycle = 0
        while not stop.is_set():
            if self.lockstep_cycle(cycle, cycle_s, wait_s):
                cycle += 1
