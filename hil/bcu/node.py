"""The BCU as a CAN node: the bench's frames in, the regen algorithm, commands out; one cycle at a time
(hil/runtime/links.py runs it on its own clock or in lockstep)."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

from hil.bcu import regen
from hil.bcu.regen import BrakeGeometry, Command, Measurements, RegenParams

INPUTS = ("BENCH_Sensor", "BENCH_Vehicle", "BENCH_Motor", "BENCH_Battery")
MODE_INIT, MODE_ACTIVE, MODE_FAILSAFE = 0, 1, 2
COMMAND, STATUS = "BCU_BrakeCmd", "BCU_Status"
CYCLE_INPUT = "BENCH_Sensor"  # the bench's frame that closes its cycle: a lockstep BCU answers it
# Measurements' fields in order, (message, field): no measurement until each message has had a usable frame
MEASURED = (
    ("BENCH_Sensor", "master_cylinder_bar"),
    ("BENCH_Vehicle", "speed_kmh"),
    ("BENCH_Vehicle", "motor_speed_rad_s"),
    ("BENCH_Vehicle", "ratio"),
    ("BENCH_Battery", "soc_pct"),
    ("BENCH_Battery", "charge_limit_w"),
    ("BENCH_Motor", "regen_actual_nm"),
    ("BENCH_Vehicle", "clutch_locked"),
)
_new_tuple = tuple.__new__


class Port(Protocol):
    """What the node needs of its CAN port (hil.io.can.port.CanPort): it is given one, never makes one."""

    codec: Any  # .spec(name).cycle_time_s: the DBC's cycle times
    supervisor: Any  # .poll(now), .healthy, .faults, .active_faults(), .episodes

    @property
    def latest(self) -> Mapping[str, Any]: ...  # newest usable frame of each input (.counter: its alive counter)

    @property
    def arrivals(self) -> Mapping[str, int]: ...  # frames arrived per input, good or bad

    @property
    def last_arrival(self) -> Mapping[str, bytes | bytearray]: ...  # the raw data of each input's last frame

    def fields(self, name: str) -> dict[str, Any] | None: ...

    def reader(self, items: Iterable[tuple[str, str]]) -> Callable[[], tuple[Any, ...] | None]: ...

    def receive(
        self, now_s: float, timeout_s: float = 0.0, until: str | None = None, spin_s: float = 0.0
    ) -> list[Any]: ...

    def send_fields(
        self, name: str, fields: Mapping[str, Any], counter: int | None = None, timestamp: float = 0.0
    ) -> int | None: ...


PortT = TypeVar("PortT", bound=Port)


@dataclass
class BcuStats:
    cycles: int = 0
    failsafe_cycles: int = 0
    regen_cycles: int = 0


class BcuNode(Generic[PortT]):
    """Supervised inputs -> Fig. 4 -> BCU_BrakeCmd; fail-safe (no regen, pass-through) while any input
    is bad. The node owns no clock: the caller passes the time (monotonic, or the lockstep cycle).
    Its cycle times are the DBC's: the command's, the status's (a multiple of it), and the bench's
    cycle, which a lockstep BCU's supervision counts in."""

    def __init__(
        self,
        port: PortT,
        params: RegenParams,
        geom: BrakeGeometry,
        algorithm: str,
        blending: str = "closed",
        log: logging.Logger | None = None,
    ) -> None:
        if algorithm not in regen.ALGORITHMS:
            raise ValueError(f"algorithm must be I or II, got {algorithm!r}")
        if blending not in regen.BLENDINGS:
            raise ValueError(f"blending must be closed or open, got {blending!r}")
        self.port = port
        self.blending = blending
        self.params = params
        self.geom = geom
        self.algorithm = algorithm
        self.log = log or logging.getLogger("hil.bcu")
        self.mode = MODE_INIT
        self.stats = BcuStats()
        self.last_command: Command = regen.PASS_THROUGH
        codec = port.codec
        self.period_s = codec.spec(COMMAND).cycle_time_s
        self.status_every = max(1, round(codec.spec(STATUS).cycle_time_s / self.period_s))
        self.bench_cycle_s = codec.spec(CYCLE_INPUT).cycle_time_s
        self._read = port.reader(MEASURED)
        # the state the algorithm's filter and rate limit carry between cycles (docs/model.md#regen-algorithm)
        self._gain = regen.filter_gain(params, self.period_s)
        self._rise = regen.rise_step_nm(params, self.period_s)
        self.filtered_bar = math.nan  # the filtered master-cylinder reading; NaN: starts settled at the next one
        self.regen_request_nm = 0.0  # the last T_REG asked, from which the request may rise by self._rise

    # -- pure-ish core of a cycle ------------------------------------------------------------------

    def decide(self, now_s: float) -> Command:
        """One BCU cycle after the inputs were received: supervision, then the algorithm or fail-safe."""
        sup = self.port.supervisor
        sup.poll(now_s)
        self.stats.cycles += 1
        t = self._read()  # MEASURED's fields of the newest frames, in one compiled read
        m: Measurements | None = None if t is None else _new_tuple(Measurements, t)  # Measurements(*t), minus a call
        if not sup.healthy or m is None:
            if self.mode != MODE_FAILSAFE and self.mode != MODE_INIT:
                self.log.warning(
                    "BCU: fail-safe (%s): no regen, front pressure follows the master cylinder",
                    sup.faults,
                )
            self.mode = MODE_INIT if self.mode == MODE_INIT and m is None else MODE_FAILSAFE
            self.stats.failsafe_cycles += 1
            p_m = m.master_cylinder_bar if m is not None and not math.isnan(m.master_cylinder_bar) else 0.0
            cmd = regen.PASS_THROUGH._replace(front_pressure_bar=p_m)
            # back from fail-safe, the filter starts at the reading and the regen ramps in from nothing
            self.filtered_bar, self.regen_request_nm = math.nan, 0.0
        else:
            if self.mode != MODE_ACTIVE:
                self.log.info(
                    "BCU: inputs good, regen algorithm %s, %s-loop blending, front axle form %s, eq. (3) %s, active",
                    self.algorithm,
                    self.blending,
                    self.params.front_axle_form,
                    self.params.eq3_form,
                )
            self.mode = MODE_ACTIVE
            self.filtered_bar = f = regen.filter_pressure(self._gain, self.filtered_bar, m.master_cylinder_bar)
            cmd = regen.command(
                self.params, self.geom, m, self.algorithm, self.blending, f, self.regen_request_nm + self._rise
            )
            self.regen_request_nm = cmd.regen_torque_nm
            if cmd.regen_torque_nm > 0.0:
                self.stats.regen_cycles += 1
        self.last_command = cmd
        return cmd

    def command_fields(self, cmd: Command) -> dict[str, Any]:
        # the alive counter of the last sensor frame that arrived, good or bad: in lockstep the bench
        # takes the command with it as the answer to that cycle
        raw = self.port.last_arrival.get(CYCLE_INPUT, b"")
        echo = raw[1] & 0x0F if len(raw) >= 2 else 0
        return {
            "echo_counter": echo,
            "regen_torque_nm": cmd.regen_torque_nm,
            "front_pressure_bar": cmd.front_pressure_bar,
            "regulate": cmd.regulate,
        }

    def status_fields(self) -> dict[str, Any]:
        sup = self.port.supervisor
        f = sup.active_faults()
        return {
            "mode": self.mode,
            "algorithm_ii": 0 if self.algorithm == "I" else 1,
            "input_timeout": "timeout" in f,
            "crc_error": "crc" in f,
            "counter_error": "counter" in f or "stale" in f,
            "dlc_error": "dlc" in f,
            "sensor_invalid": "invalid" in f,
            "regen_active": self.last_command.regen_torque_nm > 0.0,
            "fault_count": min(255, sup.episodes),
        }

    def lockstep_cycle(self, cycle: int, wait_s: float = 0.0, timer: bool = False, spin_s: float = 0.0) -> bool:
        """Answer one bench cycle: take its frames up to the arrival of BENCH_Sensor, good or bad
        (waiting up to wait_s), reply with BCU_BrakeCmd (and BCU_Status every status_every cycles).
        Supervision runs on the bench's cycle count, so a lockstep run is independent of wall time.
        False: no sensor frame came, and nothing was sent; with `timer` (the bench runs this cycle
        itself, so it happened whether or not a frame came) the BCU decides and sends anyway. spin_s: each
        wait for a frame polls this long before it blocks (CanPort.receive)."""
        now = cycle * self.bench_cycle_s
        before = self.port.arrivals.get(CYCLE_INPUT, 0)
        self.port.receive(now, timeout_s=wait_s, until=CYCLE_INPUT, spin_s=spin_s)
        if not timer and self.port.arrivals.get(CYCLE_INPUT, 0) == before:
            return False
        self.port.send_fields(COMMAND, self.command_fields(self.decide(now)))
        if cycle % self.status_every == 0:
            self.port.send_fields(STATUS, self.status_fields())
        return True
