#!/usr/bin/env python3
"""Benchmark: wall time and real-time factor of lockstep UDDS, in-process (virtual bus, embedded BCU)
and cross-process (spawned BCU over udp_multicast in a private network namespace; needs root).

Not a test: the figures are printed, never asserted (shared, noisy machines).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tests.support import netns  # noqa: E402  (the same namespace helper the tests use)


def run(config: Path, out: Path, scenario: str, prefix: list[str]) -> dict:
    r = subprocess.run([*prefix, sys.executable, "-m", "hil.cli", "run", scenario, "--config", str(config),
                        "--out", str(out)], capture_output=True, text=True, cwd=ROOT)
    if r.returncode != 0:
        raise SystemExit(f"run failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return json.loads((out / "timing.json").read_text())


def budget(cycles: int = 3000) -> None:
    """Where a lockstep CAN cycle's time goes, in-process: the plant's ten steps (driver, plant, sensor),
    the bench's frames (cantools encode with E2E, python-can virtual bus), the BCU's cycle (decode,
    supervise, Fig. 4, encode), the bench's receive of the reply. The CAN part alone bounds the
    real-time factor whatever the plant costs."""
    import time

    from hil.bcu.node import INPUTS as BCU_INPUTS
    from hil.bcu.node import BcuNode, geometry
    from hil.io.bus import BusSettings, open_bus
    from hil.io.can_port import CanPort
    from hil.io.codec import Codec
    from hil.io.config_files import load_bench, load_vehicle
    from hil.io.schedule_files import load_schedule
    from hil.runtime.bench import INPUTS, MONITORED, BenchCore
    from hil.runtime.loop import handshake

    bench = load_bench(ROOT / "configs/bench/embedded.yaml")
    vehicle = load_vehicle(bench.vehicle)
    codec = Codec()
    port = CanPort(open_bus(BusSettings("virtual", "budget")), codec, INPUTS, "BENCH", monitor=MONITORED)
    bcu_port = CanPort(open_bus(BusSettings("virtual", "budget")), codec, BCU_INPUTS, "BCU")
    node = BcuNode(bcu_port, vehicle.regen, geometry(vehicle), "I")
    core = BenchCore(vehicle, bench, port, load_schedule("udds"), 60.0)
    k = [0]

    def peer() -> None:
        k[0] += node.lockstep_cycle(k[0])

    handshake(core, 5.0, peer=peer)
    clock = time.perf_counter
    parts = {"plant, driver and sensor (10 steps)": 0.0, "bench frames out (encode, virtual bus)": 0.0,
             "BCU cycle (decode, supervise, Fig. 4, encode)": 0.0, "bench reply in (decode, supervise)": 0.0}
    names = list(parts)
    for _ in range(cycles):
        t0 = clock()
        counter = core.send_frames()
        t1 = clock()
        peer()
        t2 = clock()
        got = core.port.receive(core.t, timeout_s=1.0, until="BCU_BrakeCmd")
        core.apply_commands(core.t)
        t3 = clock()
        for _ in range(core.steps_per_cycle):
            core.step()
        t4 = clock()
        assert any(d.values.get("EchoCounter") == counter for d in got)
        for name, dt in zip(names, (t4 - t3, t1 - t0, t2 - t1, t3 - t2)):
            parts[name] += dt
    period_us = core.steps_per_cycle * core.dt * 1e6
    total = 0.0
    for name, t in parts.items():
        us = t / cycles * 1e6
        total += us
        print(f"  {name:48s} {us:7.1f} us per 10 ms cycle")
    can_us = total - parts[names[0]] / cycles * 1e6
    print(f"  {'all':48s} {total:7.1f} us: at most {period_us / total:.0f}x real time in-process; "
          f"the CAN part alone caps it at {period_us / can_us:.0f}x")
    port.close()
    bcu_port.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenario", default="udds")
    ap.add_argument("--budget-only", action="store_true", help="only the per-cycle time budget, no runs")
    args = ap.parse_args()
    print("lockstep CAN cycle budget, measured piecewise in-process (UDDS, 10 kW car):")
    budget()
    if args.budget_only:
        return
    with tempfile.TemporaryDirectory() as tmp:
        t = run(ROOT / "configs/bench/embedded.yaml", Path(tmp) / "embedded", args.scenario, [])
        print(f"lockstep {args.scenario}, in-process (virtual, embedded BCU): {t['wall_s']:.1f} s wall, "
              f"{t['real_time_factor']:.1f}x real time")
        reason = netns.unavailable_reason()
        if reason:
            print(f"cross-process: skipped ({reason})")
            return
        name = f"hilbench{os.getpid()}"
        netns.create(name)
        try:
            data = yaml.safe_load((ROOT / "configs/bench/udp_multicast.yaml").read_text())
            cfg = Path(tmp) / "udp.yaml"
            cfg.write_text(yaml.safe_dump(data))
            t = run(cfg, Path(tmp) / "udp", args.scenario, netns.exec_prefix(name))
            print(f"lockstep {args.scenario}, cross-process (udp_multicast, spawned BCU): {t['wall_s']:.1f} s wall, "
                  f"{t['real_time_factor']:.1f}x real time")
        finally:
            netns.delete(name)


if __name__ == "__main__":
    main()
