#!/usr/bin/env python3
"""Benchmark: wall time and real-time factor of lockstep UDDS, in-process (hil_handover, embedded BCU)
and cross-process (spawned BCU over udp_multicast in a private network namespace; needs root), each
set against the libraries' own floor for the same frames measured in the same run.

With --cpu N the cross-process run is pinned to one CPU (`taskset -c N`, which the spawned BCU inherits),
so that bench and BCU take turns there; by default the kernel places them (measured on a quiet 2-core
machine, 2026-12-18: 31.7x on two CPUs, 19.9x pinned to one).
Its real-time factor is given both for the loop and for the process's wall time including start-up
(imports, the compiled plant's cache, the BCU's spawn and handshake).

Not a test: the figures are printed, never asserted (shared, noisy machines).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hil.testing import netns  # the namespace helper the tests and the pytest plugin use

ROOT = Path(__file__).resolve().parents[1]


def run(config: Path, out: Path, scenario: str, prefix: list[str]) -> dict:
    """One `hil-bench run`; its timing.json, with `process_wall_s` (start-up included) added."""
    t0 = time.perf_counter()
    r = subprocess.run(
        [*prefix, sys.executable, "-m", "hil.cli", "run", scenario, "--config", str(config), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    if r.returncode != 0:
        raise SystemExit(f"run failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    wall = time.perf_counter() - t0
    timing = json.loads((out / "timing.json").read_text())
    return {**timing, "process_wall_s": wall}


def print_run(what: str, t: dict, simulated_s: float, floor_us: float) -> None:
    process_rtf = simulated_s / t["process_wall_s"]
    floor_rtf = 1e4 / floor_us
    print(
        f"lockstep {what}: loop {t['wall_s']:.1f} s wall, {t['real_time_factor']:.1f}x real time; "
        f"process {t['process_wall_s']:.1f} s wall with start-up, {process_rtf:.1f}x; "
        f"{t['real_time_factor'] / floor_rtf:.2f} of the library floor's {floor_rtf:.0f}x"
    )


def budget(cycles: int = 3000, interface: str | None = None) -> dict[str, float]:
    """Where a lockstep CAN cycle's time goes, in-process: the plant's ten steps (driver, plant, sensor),
    the bench's frames (the codec generated from the DBC, E2E counter and CRC, handed over by the
    embedded link's hil_handover interface, or `interface`: e.g. virtual), the BCU's cycle (decode,
    supervise, Fig. 4, encode), the bench's receive of the reply and its update. The CAN part alone
    bounds the real-time factor whatever the plant costs. Returns the figures printed, us per cycle
    ("can": the CAN part, to set against the library floor)."""
    import time

    from hil.io.can.codec import Codec
    from hil.io.files.config import load_bench, load_vehicle
    from hil.io.files.schedule import load_schedule
    from hil.runtime import links
    from hil.runtime.bench import BenchCore
    from hil.runtime.loop import handshake

    bench = load_bench(ROOT / "configs/bench/embedded.yaml")
    vehicle = load_vehicle(bench.vehicle)
    codec = Codec()
    settings = links.embedded_settings() if interface is None else links.embedded_settings(interface)
    port = links.bench_port(settings, codec, bench.bcu.timeout_cycles)
    link = links.open_link(links.LinkRequest(settings, vehicle, bench.vehicle, "I", "closed", "lockstep", bench, codec))
    peer = link.peer
    assert peer is not None
    core = BenchCore(vehicle, bench, port, load_schedule("udds"), 60.0)
    handshake(core, 5.0, peer=peer)
    clock = time.perf_counter
    parts = {
        "plant, driver and sensor (10 steps)": 0.0,
        f"bench frames out (encode, {settings.interface})": 0.0,
        "BCU cycle (decode, supervise, Fig. 4, encode)": 0.0,
        "bench reply in (decode, supervise, update)": 0.0,
    }
    names = list(parts)
    for _ in range(cycles):
        t0 = clock()
        counter = core.write()
        t1 = clock()
        peer()
        t2 = clock()
        answered = core.read(core.t, counter, 1.0)
        core.update(core.t)
        t3 = clock()
        core.advance(core.steps_per_cycle)  # as run_lockstep: one call of the compiled plant a cycle
        t4 = clock()
        assert answered
        for name, dt in zip(names, (t4 - t3, t1 - t0, t2 - t1, t3 - t2)):
            parts[name] += dt
    period_us = core.steps_per_cycle * core.dt * 1e6
    figures = {name: t / cycles * 1e6 for name, t in parts.items()}
    for name, us in figures.items():
        print(f"  {name:48s} {us:7.1f} us per 10 ms cycle")
    total = sum(figures.values())
    can_us = total - figures[names[0]]
    print(
        f"  {'all':48s} {total:7.1f} us: at most {period_us / total:.0f}x real time in-process; "
        f"the CAN part alone ({can_us:.1f} us) caps it at {period_us / can_us:.0f}x"
    )
    port.close()
    link.stop()
    return {**figures, "all": total, "can": can_us}


# the frames of ten lockstep cycles: bench 10 ms ones every cycle, 20 ms ones every other, the BCU's
# command every cycle and its status every fifth (the DBC's cycle times)
FRAME_MIX = (
    ["BENCH_Vehicle", "BENCH_Motor", "BENCH_Sensor", "BCU_BrakeCmd"] * 10
    + ["BENCH_Battery", "BENCH_Hydraulics"] * 5
    + ["BCU_Status"] * 2
)


def floor(interface: str, channel: str, cycles: int = 2000) -> float:
    """The libraries' own cost of one lockstep cycle's frames, with none of ours: cantools encode and
    decode, the E2E CRC, python-can Message, send on one bus and recv on another. Returns us per cycle."""
    import time

    import can

    from hil.io.can.bus import BusSettings, open_bus
    from hil.io.can.codec import Codec, profile2_crc

    codec = Codec()
    frames = []
    for name in FRAME_MIX:
        spec = codec.spec(name)
        values = {s.name: (s.minimum or 0.0) for s in spec.message.signals}
        frames.append((spec, values))
    tx = open_bus(BusSettings(interface, channel))
    rx = open_bus(BusSettings(interface, channel))
    clock = time.perf_counter
    try:
        t0 = clock()
        for _ in range(cycles // 10):
            for spec, values in frames:
                data = spec.message.encode(values, strict=False)
                data = bytes((profile2_crc(data, spec.data_ids[0]),)) + data[1:]
                tx.send(can.Message(arbitration_id=spec.frame_id, is_extended_id=False, data=data))
                got = rx.recv(1.0)
                assert got is not None and got.data[0] == profile2_crc(got.data, spec.data_ids[0])
                spec.message.decode(bytes(got.data), decode_choices=False)
        return (clock() - t0) / (cycles // 10 * 10) * 1e6
    finally:
        tx.shutdown()
        rx.shutdown()


def print_floor(interface: str, us: float) -> None:
    print(
        f"  library floor on {interface} ({len(FRAME_MIX) / 10:.1f} frames a cycle through cantools, CRC and "
        f"python-can, sent and received in turn): {us:6.1f} us per 10 ms cycle = {1e4 / us:.0f}x real time"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenario", default="udds")
    ap.add_argument("--budget-only", action="store_true", help="only the per-cycle time budget, no runs")
    ap.add_argument("--floor", metavar="INTERFACE", help=argparse.SUPPRESS)  # run in the namespace by main()
    ap.add_argument("--cpu", type=int, help="pin the cross-process run (bench and spawned BCU) to this CPU")
    args = ap.parse_args()
    if args.floor:
        print_floor(args.floor, floor(args.floor, "239.74.163.9"))
        return
    print("lockstep CAN cycle budget, measured piecewise in-process (UDDS, 10 kW car):")
    budget()
    virtual_floor = floor("virtual", "floor")
    print_floor("virtual", virtual_floor)
    if args.budget_only:
        return
    with tempfile.TemporaryDirectory() as tmp:
        t = run(ROOT / "configs/bench/embedded.yaml", Path(tmp) / "embedded", args.scenario, [])
        simulated = t["steps"] * 1e-3
        print_run(f"{args.scenario}, in-process (hil_handover, embedded BCU)", t, simulated, virtual_floor)
        reason = netns.unavailable_reason()
        if reason:
            print(f"cross-process: skipped ({reason})")
            return
        name = f"hilbench{os.getpid()}"
        netns.create(name)
        try:
            r = subprocess.run(
                [*netns.exec_prefix(name), sys.executable, __file__, "--floor", "udp_multicast"],
                check=True,
                cwd=ROOT,
                capture_output=True,
                text=True,
            )
            print(r.stdout, end="")
            udp_floor = float(r.stdout.split(":")[-1].split("us per")[0])
            pin = [] if args.cpu is None else ["taskset", "-c", str(args.cpu)]
            where = "" if args.cpu is None else f", both on CPU {args.cpu}"
            t = run(
                ROOT / "configs/bench/udp_multicast.yaml",
                Path(tmp) / "udp",
                args.scenario,
                [*netns.exec_prefix(name), *pin],
            )
            print_run(
                f"{args.scenario}, cross-process (udp_multicast, spawned BCU{where})",
                t,
                simulated,
                udp_floor,
            )
        finally:
            netns.delete(name)


if __name__ == "__main__":
    main()
