"""The BCU links, one registry: how the bench reaches a BCU, and how our BCU is run on a bus.

A link is one of: our BCU embedded in the bench's process, on its own thread (realtime) or with its
cycle run by the bench's loop (lockstep); our BCU spawned as its own process (`hil-bench bcu`); or an
external BCU already on the bus (a real control unit), which the bench only talks to. The session,
`hil-bench bcu`, the pytest plugin's runs and the benchmarks all make their ports, nodes and links here.
"""

from __future__ import annotations

import ctypes
import itertools
import logging
import math
import os
import signal
import subprocess
import sys
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from hil.bcu.node import COMMAND, STATUS, BcuNode
from hil.bcu.node import INPUTS as BCU_INPUTS
from hil.bcu.regen import BrakeGeometry
from hil.config import BenchConfig, VehicleConfig
from hil.errors import HilError
from hil.faults import Fault
from hil.io.can import handover
from hil.io.can.bus import BusSettings, known_interfaces, open_bus
from hil.io.can.codec import Codec
from hil.io.can.port import CanPort
from hil.runtime.bench import CYCLE_MESSAGE, INPUTS, MONITORED, Peer
from hil.runtime.faults import Hook
from hil.runtime.loop import Ticker, lockstep_collector, lockstep_spin
from hil.units import RPM, kw_to_w

log = logging.getLogger("hil.links")
_embedded_ids = itertools.count()
NO_BENCH_WARNING_S = 5.0
LOCKSTEP_WAIT_S = 0.05  # a lockstep BCU checks for a stop this often while the bench is idle (and at its end)


@dataclass
class BcuLink:
    kind: str  # a key of LINKS
    stop: Callable[[], int | None]  # returns the BCU process's exit code where there is one
    pid: int | None = None  # a spawned BCU's first process (a bcu.restart fault starts another)
    peer: Peer | None = None  # an embedded lockstep BCU's cycle, for the loop to run
    fault_hook: Hook | None = None  # injects the bcu faults into a BCU process of its own (spawned only)
    go: Callable[[], None] = lambda: None  # a spawned BCU, started early, may open the bus now


@dataclass(frozen=True)
class LinkRequest:
    """What opening a link needs: the bench's bus, the BCU's calibration and algorithm, the clock."""

    settings: BusSettings
    vehicle: VehicleConfig
    vehicle_ref: str  # the vehicle's name or path, for a spawned BCU's command line
    algorithm: str
    blending: str
    clock: str
    bench: BenchConfig
    codec: Codec


# -- ports and nodes ---------------------------------------------------------------------------------


def geometry(cfg: VehicleConfig) -> BrakeGeometry:
    """The BCU's calibration: the brake and driveline numbers of the vehicle parameter set."""
    p = cfg.plant
    wb, m = p.wheel_brakes, p.motor
    return BrakeGeometry(
        wb.front_cylinder_area_m2,
        wb.rear_cylinder_area_m2,
        wb.pad_friction_coefficient,
        wb.effective_radius_m,
        p.vehicle.final_drive_ratio,
        m.max_torque_nm,
        kw_to_w(m.max_power_kw),
        m.max_speed_rpm * RPM,
    )


def bench_port(bus_settings: BusSettings, codec: Codec, timeout_cycles: float, tap: Callable | None = None) -> CanPort:
    """The bench's side of the bus: the BCU's commands supervised, its status kept."""
    return CanPort(open_bus(bus_settings), codec, INPUTS, "BENCH", timeout_cycles, monitor=MONITORED, tap=tap)


def bcu_node(
    bus_settings: BusSettings,
    codec: Codec,
    vehicle: VehicleConfig,
    algorithm: str,
    timeout_cycles: float,
    blending: str = "closed",
) -> BcuNode[CanPort]:
    """Our BCU on a bus: its port (the bench's frames supervised) and the node, calibrated to `vehicle`."""
    port = CanPort(open_bus(bus_settings), codec, BCU_INPUTS, "BCU", timeout_cycles)
    return BcuNode(port, vehicle.regen, geometry(vehicle), algorithm, blending)


def serve_realtime(node: BcuNode[CanPort], stop: threading.Event) -> None:
    """Our BCU on its own fixed cycle until stop: commands go out by send_periodic (the kernel's
    broadcast manager on socketcan), refreshed in place every cycle; a stall skips the missed cycles
    instead of bursting through them."""
    port = node.port
    if stop.is_set():  # stopped before it started (its bench gone, watch_parent): not one frame out
        return
    cmd_task = port.start_cyclic(COMMAND, node.command_fields(node.last_command))
    status_task = port.start_cyclic(STATUS, node.status_fields())
    ticker = Ticker(node.period_s, stop=stop)
    silent = True  # until the first bench frame: a BCU on the wrong channel looks idle otherwise
    try:
        while not stop.is_set():
            now, _ = ticker.wait()
            if stop.is_set():
                break
            port.receive(now)
            if silent and (port.frames_rx or now - ticker.start > NO_BENCH_WARNING_S):
                if not port.frames_rx:
                    node.log.warning(
                        "BCU: no frame from a bench in %.0f s (is it on the same interface and channel?); waiting",
                        NO_BENCH_WARNING_S,
                    )
                silent = False
            cmd_task.update(node.command_fields(node.decide(now)))
            if node.stats.cycles % node.status_every == 0:
                status_task.update(node.status_fields())
            ticker.advance()
    finally:
        port.stop_cyclic()


def serve_lockstep(
    node: BcuNode[CanPort], stop: threading.Event, wait_s: float = LOCKSTEP_WAIT_S, spin_s: float = 0.0
) -> None:
    """Answer each bench cycle at once, until stop (the bench idle or gone: nothing to answer); each wait
    for a frame polls for spin_s first where this process has more than one CPU (lockstep_spin)."""
    cycle = 0
    spin = lockstep_spin(spin_s)
    with lockstep_collector():  # the bench's lockstep loop's collector (hil/runtime/loop.py)
        while not stop.is_set():
            if node.lockstep_cycle(cycle, wait_s, spin_s=spin):
                cycle += 1


def bcu_argv(
    settings: BusSettings,
    vehicle_ref: str,
    algorithm: str,
    timeout_cycles: float,
    lockstep: bool,
    blending: str,
    parent_pid: int | None = None,
    spin_s: float | None = None,
    wait_for_go: bool = False,
) -> list[str]:
    """The command line of `hil-bench bcu` on the bench's bus; with parent_pid (the bench's own pid),
    the BCU stops when that process is gone (watch_parent); spin_s: its lockstep poll (BcuConfig.spin_s);
    wait_for_go: it opens the bus at a line on its stdin (SpawnedBcu.go)."""
    cmd = [
        sys.executable,
        "-m",
        "hil.cli",
        "bcu",
        "--interface",
        settings.interface,
        "--algorithm",
        algorithm,
        "--blending",
        blending,
        "--vehicle",
        vehicle_ref,
        "--timeout-cycles",
        str(timeout_cycles),
    ]
    if settings.channel is not None:
        cmd += ["--channel", str(settings.channel)]
    if settings.bitrate is not None:
        cmd += ["--bitrate", str(settings.bitrate)]
    for k, v in settings.options.items():
        cmd += ["--bus-option", f"{k}={v}"]
    if lockstep:
        cmd.append("--lockstep")
        if spin_s is not None:
            cmd += ["--spin-s", str(spin_s)]
    if parent_pid is not None:
        cmd += ["--parent-pid", str(parent_pid)]
    if wait_for_go:
        cmd.append("--wait-for-go")
    return cmd


# -- a BCU that outlives its bench -------------------------------------------------------------------

PR_SET_PDEATHSIG = 1  # linux/prctl.h
PARENT_POLL_S = 0.5  # where the kernel cannot signal a parent's death, the BCU looks this often


def _pdeathsig(sig: int) -> bool:
    """Ask the kernel for `sig` when this process's parent dies (Linux); False where that is missing."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def watch_parent(parent_pid: int, stop: threading.Event) -> None:
    """A BCU its bench started stops when the bench is gone, however it went (a SIGKILLed bench cannot
    halt it, and it would answer the next bench on the channel for ever): stop is set then.

    On Linux the kernel sends SIGTERM (PR_SET_PDEATHSIG), which `hil-bench bcu` takes as a clean stop.
    It is asked for here, in the BCU, rather than in a preexec_fn of the bench's Popen: that runs
    between fork and exec in a copy of a process with threads (the record's writer, the output
    readers), where a lock another thread held stays held. The signal comes when the *thread* that
    spawned the BCU ends, not the process: that is the session's thread (open_link, and a bcu.restart
    fault on the loop's thread, which is the session's), and the session halts its BCU before it
    returns, so only the bench's death ends that thread first. A bench that died before the signal
    was armed (during the BCU's start-up) shows as a changed parent pid, checked right after. Where
    prctl is missing, a thread compares the parent pid every PARENT_POLL_S."""
    log = logging.getLogger("hil.bcu")
    armed = _pdeathsig(signal.SIGTERM)
    if os.getppid() != parent_pid:
        log.warning("BCU: its bench (pid %d) is gone: stopping", parent_pid)
        stop.set()
        return
    if armed:
        return

    def poll() -> None:
        while not stop.wait(PARENT_POLL_S):
            if os.getppid() != parent_pid:  # reparented: the bench has gone
                log.warning("BCU: its bench (pid %d) is gone: stopping", parent_pid)
                stop.set()

    threading.Thread(target=poll, name="hil-parent-watch", daemon=True).start()


class ChannelTaken(HilError, RuntimeError):
    """A BCU already answers on the channel a bench is to spawn its own BCU on."""


CHANNEL_CHECK_CYCLES = 25  # bench cycles (0.25 s): a BCU descheduled for a while on a busy host still answers


def refuse_a_bcu_answering(port: CanPort, settings: BusSettings, cycles: int = CHANNEL_CHECK_CYCLES) -> None:
    """Before a bench spawns its BCU: raise ChannelTaken, naming the channel, if a BCU already answers
    there (one a killed bench left, another bench's), whose frames would mix with ours (alive-counter
    errors, a lockstep answer that is not our BCU's).

    For `cycles` bench cycles the port listens for BCU_BrakeCmd and BCU_Status, which a realtime BCU
    sends on its own, and sends a BENCH_Sensor probe each cycle, which a lockstep BCU answers. The
    probe says the master cylinder pressure is not available, so a BCU that takes it goes fail-safe
    (no regen, pass-through) rather than act on a made-up value. The probes carry alive counters of
    their own (the bench's start at 0 with its first cycle), stay out of the CAN log, and leave the
    port's supervision as it was unless a BCU answered. Our spawned BCU, started meanwhile, opens the
    bus after the check (BcuLink.go), so it never sees them. An external BCU is expected on the channel,
    and an embedded one's in-process bus is private to the process: neither is checked."""
    before = {n: port.arrivals.get(n, 0) for n in (*INPUTS, *MONITORED)}
    tap, port.tap = port.tap, None
    try:
        ticker = Ticker(port.codec.spec(CYCLE_MESSAGE).cycle_time_s)
        for k in range(cycles):
            port.send_fields(CYCLE_MESSAGE, {"master_cylinder_bar": math.nan}, counter=k)
            ticker.advance()
            ticker.wait()
            port.receive(0.0)
            heard = [n for n, was in before.items() if port.arrivals.get(n, 0) > was]
            if heard:
                raise ChannelTaken(
                    f"a BCU is already answering on {settings.interface} channel {settings.channel} "
                    f"({', '.join(heard)} frames before this bench started its own; a `hil-bench bcu` a "
                    "killed bench left running, or another bench's): stop it or use another channel"
                )
    finally:
        port.tap = tap


# -- the links ---------------------------------------------------------------------------------------


def embedded_settings(interface: str = handover.INTERFACE) -> BusSettings:
    """A fresh in-process channel for the bench and its embedded BCU: hil_handover (hil/io/can/handover.py),
    the same frames as python-can's `virtual` (which `interface` may name) without its copies. An install
    that predates its entry point (pip install -e . registers it) gets `virtual`, with a warning."""
    if interface == handover.INTERFACE and interface not in known_interfaces():
        log.warning("python-can has no %s interface (reinstall hil-bench to register it): the virtual one", interface)
        interface = "virtual"
    return BusSettings(interface, f"hil-bench-{os.getpid()}-{next(_embedded_ids)}")


def _embedded_lockstep(r: LinkRequest) -> BcuLink:
    """The BCU's cycle run by the bench's loop right after the bench's frames: the two strictly
    alternate, so a thread would add only its hand-over (~50 us a cycle)."""
    node = bcu_node(r.settings, r.codec, r.vehicle, r.algorithm, r.bench.bcu.timeout_cycles, r.blending)
    cycle = 0

    def answer() -> bool:
        nonlocal cycle
        node.lockstep_cycle(cycle, timer=True)  # a cycle of the bench's is one of the BCU's, frame or not
        cycle += 1
        return True

    def halt() -> None:
        node.port.close()

    return BcuLink("embedded-lockstep", halt, peer=answer)


def _embedded_thread(r: LinkRequest) -> BcuLink:
    """The BCU on a thread of its own, on its own clock, as `hil-bench bcu` runs it."""
    node = bcu_node(r.settings, r.codec, r.vehicle, r.algorithm, r.bench.bcu.timeout_cycles, r.blending)
    stop = threading.Event()
    thread = threading.Thread(target=serve_realtime, args=(node, stop), name="hil-bcu", daemon=True)
    thread.start()

    def halt() -> None:
        stop.set()
        thread.join(10)
        node.port.close()

    return BcuLink("embedded-thread", halt)


RESTART_WAIT_S = 5.0  # a SIGKILLed BCU is reaped within this (on the loop's thread) before its successor starts
HALT_WAIT_S = 15.0  # a SIGTERMed BCU gets this long to finish before it is killed
OUTPUT_LINES = 1000  # a spawned BCU's last lines of output kept


class SpawnedBcu:
    """`hil-bench bcu` as child processes of the bench, one at a time: started (pinned, its output kept),
    and the bcu faults (hil.faults KINDS["bcu"]) done to it: killed, stopped and continued, started
    again. halt() stops whichever is current and reaps every one, never waiting for ever.

    gated (cmd has --wait-for-go): the first process starts up, and opens the bus at go(); one
    started again by a fault is told to go at once."""

    def __init__(self, cmd: list[str], cpu: int | None, gated: bool = False) -> None:
        self.cmd, self.cpu, self.gated = cmd, cpu, gated
        self._told = not gated  # the current process was told whether to go (or needs no telling)
        # the processes' stdout and stderr, in the order read: the last lines (a BCU that logs for days
        # must not fill the bench's memory)
        self.output: deque[str] = deque(maxlen=OUTPUT_LINES)
        self.procs: list[subprocess.Popen[str]] = []  # every process started, the current one last
        self._readers: list[threading.Thread] = []
        self._lock = threading.Lock()  # the loop's thread injects, the session's halts
        self._stopped = False  # the current process got SIGSTOP and no SIGCONT yet
        self._start()

    @property
    def proc(self) -> subprocess.Popen[str]:
        return self.procs[-1]

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self.procs]

    def go(self) -> None:
        """A gated BCU opens the bus now: a line on its stdin, which is then closed."""
        with self._lock:
            self._release(go=True)

    def _release(self, go: bool) -> None:
        """Tell a gated current process to go (a line, then end of input) or not (end of input only: it
        exits); once."""
        if self._told:
            return
        self._told = True
        stdin = self.proc.stdin
        assert stdin is not None
        try:
            if go:
                stdin.write("go\n")
            stdin.close()
        except OSError:  # it is gone already: its exit code and output tell why
            pass

    def _start(self) -> None:
        stdin = subprocess.PIPE if self.gated else None
        proc = subprocess.Popen(self.cmd, stdin=stdin, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if self.cpu is not None:
            try:
                os.sched_setaffinity(proc.pid, {self.cpu})  # one CPU round-trips fastest
            except OSError as e:
                log.warning("spawned BCU not pinned to CPU %d: %s", self.cpu, e)
        reader = threading.Thread(target=lambda: self.output.extend(proc.stdout or ()), daemon=True)
        reader.start()
        self.procs.append(proc)
        self._readers.append(reader)
        self._stopped = False
        if self.gated:
            self._told = False
            if len(self.procs) > 1:  # started again by a fault: the channel was checked long since
                self._release(go=True)

    def fault(self, fault: Fault) -> Callable[[], None] | None:
        """The fault's start (a fault hook, hil.runtime.faults.Hook); returns its end, if it has one."""
        with self._lock:
            proc = self.proc
            if fault.kind == "kill":  # reaped by halt(): no waiting on the loop's thread
                _signal(proc, signal.SIGKILL)
                log.warning("fault %s: BCU pid %d killed (SIGKILL)", fault.name, proc.pid)
                return None
            if fault.kind == "stall":
                _signal(proc, signal.SIGSTOP)
                self._stopped = True
                log.warning("fault %s: BCU pid %d stopped (SIGSTOP)", fault.name, proc.pid)
                return lambda: self._resume(fault, proc)
            if fault.kind == "restart":
                _signal(proc, signal.SIGKILL)  # a stopped process dies of it too
                try:
                    proc.wait(RESTART_WAIT_S)
                except subprocess.TimeoutExpired:
                    log.error("fault %s: BCU pid %d not gone %g s after SIGKILL", fault.name, proc.pid, RESTART_WAIT_S)
                self._start()
                log.warning(
                    "fault %s: BCU pid %d killed (SIGKILL), started again as pid %d",
                    fault.name,
                    proc.pid,
                    self.proc.pid,
                )
                return None
        raise ValueError(f"{fault.name}: not a fault of the BCU process (known: kill, stall, restart)")

    def _resume(self, fault: Fault, proc: subprocess.Popen[str]) -> None:
        with self._lock:
            _signal(proc, signal.SIGCONT)
            if proc is self.proc:
                self._stopped = False
            log.warning("fault %s ends: BCU pid %d continued (SIGCONT)", fault.name, proc.pid)

    def halt(self) -> int | None:
        """Stop the current process (a stopped one is continued first, a killed one only reaped) and reap
        every one; returns the current one's exit code."""
        with self._lock:
            proc = self.proc
            self._release(go=False)  # a gated one never told to go exits at the end of its input
            if proc.poll() is None:
                if self._stopped:
                    _signal(proc, signal.SIGCONT)  # a stopped process would not act on SIGTERM
                    self._stopped = False
                _signal(proc, signal.SIGTERM)
                try:
                    proc.wait(HALT_WAIT_S)
                except subprocess.TimeoutExpired:
                    log.warning("BCU pid %d still running %g s after SIGTERM: killed", proc.pid, HALT_WAIT_S)
                    proc.kill()
                    proc.wait(5)
            for old in self.procs[:-1]:  # killed by a fault: reaped long since, or now
                if old.poll() is None:
                    old.kill()
                    old.wait(5)
            for reader in self._readers:
                reader.join(5)
            for line in list(self.output)[-5:]:
                log.info("BCU: %s", line.rstrip())
            return proc.returncode


def _signal(proc: subprocess.Popen[str], sig: int) -> None:
    """Send sig to proc unless it has been reaped (send_signal checks) or has just gone."""
    try:
        proc.send_signal(sig)
    except ProcessLookupError:
        pass


def _spawned(r: LinkRequest) -> BcuLink:
    """`hil-bench bcu` as its own process on the same bus (software in the loop); the bcu faults go to it."""
    cmd = bcu_argv(
        r.settings,
        r.vehicle_ref,
        r.algorithm,
        r.bench.bcu.timeout_cycles,
        r.clock == "lockstep",
        r.blending,
        os.getpid(),  # it stops when this process is gone (watch_parent)
        r.bench.bcu.spin_s,
        wait_for_go=True,  # it starts up during the bench's channel check, and opens the bus after it
    )
    bcu = SpawnedBcu(cmd, r.bench.realtime.cpu, gated=True)
    log.info("spawned BCU, pid %d: %s", bcu.proc.pid, " ".join(cmd))
    return BcuLink("spawn", bcu.halt, bcu.proc.pid, fault_hook=bcu.fault, go=bcu.go)


def _external(r: LinkRequest) -> BcuLink:
    """A BCU already on the bus: nothing to start or stop."""
    return BcuLink("external", lambda: None)


LINKS: dict[str, Callable[[LinkRequest], BcuLink]] = {
    "embedded-lockstep": _embedded_lockstep,
    "embedded-thread": _embedded_thread,
    "spawn": _spawned,
    "external": _external,
}


def link_kind(mode: str, clock: str) -> str:
    """The LINKS key for a bench config's bcu.mode and clock."""
    if mode == "embedded":
        return "embedded-lockstep" if clock == "lockstep" else "embedded-thread"
    return mode


def open_link(request: LinkRequest) -> BcuLink:
    return LINKS[link_kind(request.bench.bcu.mode, request.clock)](request)
