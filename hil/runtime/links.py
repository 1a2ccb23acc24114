"""The BCU links, one registry: how the bench reaches a BCU, and how our BCU is run on a bus.

A link is one of: our BCU embedded in the bench's process, on its own thread (realtime) or with its
cycle run by the bench's loop (lockstep); our BCU spawned as its own process (`hil-bench bcu`); or an
external BCU already on the bus (a real control unit), which the bench only talks to. The session,
`hil-bench bcu`, the pytest plugin's runs and the benchmarks all make their ports, nodes and links here.
"""

from __future__ import annotations

import itertools
import logging
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass

from hil.bcu.node import COMMAND, STATUS, BcuNode
from hil.bcu.node import INPUTS as BCU_INPUTS
from hil.bcu.regen import BrakeGeometry
from hil.config import BenchConfig, VehicleConfig
from hil.io.can.bus import BusSettings, open_bus
from hil.io.can.codec import Codec
from hil.io.can.port import CanPort
from hil.runtime.bench import INPUTS, MONITORED, Peer
from hil.runtime.loop import Ticker
from hil.units import RPM, kw_to_w

log = logging.getLogger("hil.links")
_embedded_ids = itertools.count()
NO_BENCH_WARNING_S = 5.0
LOCKSTEP_WAIT_S = 0.5  # a lockstep BCU checks for a stop this often while the bench is idle


@dataclass
class BcuLink:
    kind: str  # a key of LINKS
    stop: Callable[[], int | None]  # returns the BCU process's exit code where there is one
    pid: int | None = None
    peer: Peer | None = None  # an embedded lockstep BCU's cycle, for the loop to run


@dataclass(frozen=True)
class LinkRequest:
    """What opening a link needs: the bench's bus, the BCU's calibration and algorithm, the clock."""

    settings: BusSettings
    vehicle: VehicleConfig
    vehicle_ref: str  # the vehicle's name or path, for a spawned BCU's command line
    algorithm: str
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
    bus_settings: BusSettings, codec: Codec, vehicle: VehicleConfig, algorithm: str, timeout_cycles: float
) -> BcuNode[CanPort]:
    """Our BCU on a bus: its port (the bench's frames supervised) and the node, calibrated to `vehicle`."""
    port = CanPort(open_bus(bus_settings), codec, BCU_INPUTS, "BCU", timeout_cycles)
    return BcuNode(port, vehicle.regen, geometry(vehicle), algorithm)


def serve_realtime(node: BcuNode[CanPort], stop: threading.Event) -> None:
    """Our BCU on its own fixed cycle until stop: commands go out by send_periodic (the kernel's
    broadcast manager on socketcan), refreshed in place every cycle; a stall skips the missed cycles
    instead of bursting through them."""
    port = node.port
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


def serve_lockstep(node: BcuNode[CanPort], stop: threading.Event, wait_s: float = LOCKSTEP_WAIT_S) -> None:
    """Answer each bench cycle at once, until stop (the bench idle or gone: nothing to answer)."""
    cycle = 0
    while not stop.is_set():
        if node.lockstep_cycle(cycle, wait_s):
            cycle += 1


def bcu_argv(
    settings: BusSettings, vehicle_ref: str, algorithm: str, timeout_cycles: float, lockstep: bool
) -> list[str]:
    """The command line of `hil-bench bcu` on the bench's bus."""
    cmd = [
        sys.executable,
        "-m",
        "hil.cli",
        "bcu",
        "--interface",
        settings.interface,
        "--algorithm",
        algorithm,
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
    return cmd


# -- the links ---------------------------------------------------------------------------------------


def embedded_settings() -> BusSettings:
    """A fresh in-process virtual channel for the bench and its embedded BCU."""
    return BusSettings("virtual", f"hil-bench-{os.getpid()}-{next(_embedded_ids)}")


def _embedded_lockstep(r: LinkRequest) -> BcuLink:
    """The BCU's cycle run by the bench's loop right after the bench's frames: the two strictly
    alternate, so a thread would add only its hand-over (~50 us a cycle)."""
    node = bcu_node(r.settings, r.codec, r.vehicle, r.algorithm, r.bench.bcu.timeout_cycles)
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
    node = bcu_node(r.settings, r.codec, r.vehicle, r.algorithm, r.bench.bcu.timeout_cycles)
    stop = threading.Event()
    thread = threading.Thread(target=serve_realtime, args=(node, stop), name="hil-bcu", daemon=True)
    thread.start()

    def halt() -> None:
        stop.set()
        thread.join(10)
        node.port.close()

    return BcuLink("embedded-thread", halt)


def _spawned(r: LinkRequest) -> BcuLink:
    """`hil-bench bcu` as its own process on the same bus (software in the loop)."""
    cmd = bcu_argv(r.settings, r.vehicle_ref, r.algorithm, r.bench.bcu.timeout_cycles, r.clock == "lockstep")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    cpu = r.bench.realtime.cpu
    if cpu is not None:
        try:
            os.sched_setaffinity(proc.pid, {cpu})  # one CPU round-trips fastest
        except OSError as e:
            log.warning("spawned BCU not pinned to CPU %d: %s", cpu, e)
    log.info("spawned BCU, pid %d: %s", proc.pid, " ".join(cmd))
    output: list[str] = []
    reader = threading.Thread(target=lambda: output.extend(proc.stdout or ()), daemon=True)
    reader.start()

    def halt() -> int | None:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        reader.join(5)
        for line in output[-5:]:
            log.info("BCU: %s", line.rstrip())
        return proc.returncode

    return BcuLink("spawn", halt, proc.pid)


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
