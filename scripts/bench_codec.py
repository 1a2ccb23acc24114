#!/usr/bin/env python3
"""Benchmark: microseconds per encode and decode of each DBC message, and the BCU's cycle cost.

Not a test: the figures are printed, never asserted (shared, noisy machines).
"""

from __future__ import annotations

import argparse
import gc
import statistics
import time

import can

from hil.io.can.bus import BusSettings, open_bus
from hil.io.can.codec import Codec
from hil.io.can.port import CanPort
from hil.io.files.config import load_vehicle
from hil.runtime import links


def timed_us(fn, n: int) -> tuple[float, float]:
    """Median and p99 of n calls, microseconds."""
    samples = []
    clock = time.perf_counter_ns
    for _ in range(n):
        t0 = clock()
        fn()
        samples.append((clock() - t0) / 1e3)
    samples.sort()
    return statistics.median(samples), samples[int(0.99 * (n - 1))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-n", type=int, default=20000, help="calls per figure (default: %(default)s)")
    args = ap.parse_args()
    codec = Codec()
    gc.collect()
    gc.freeze()
    print(f"{'message':18s} {'encode med/p99 us':>18s} {'decode med/p99 us':>18s}")
    for spec in codec.specs:
        values = {s: 0.5 * (lo + hi) for s, (lo, hi) in spec.limits.items()}
        data = codec.encode(spec.name, values, 3)
        enc = timed_us(lambda spec=spec, values=values: codec.encode(spec.name, values, 3), args.n)
        dec = timed_us(lambda spec=spec, data=data: codec.decode(spec.frame_id, data), args.n)
        print(f"{spec.name:18s} {enc[0]:8.1f} / {enc[1]:6.1f}   {dec[0]:8.1f} / {dec[1]:6.1f}")

    # BCU cycle: take the bench's four input frames off a virtual bus, supervise, decide, encode
    cfg = load_vehicle("yeo2002_10kw")
    bench = CanPort(open_bus(BusSettings("virtual", "bench-codec")), codec, (), "BENCH")
    node = links.bcu_node(BusSettings("virtual", "bench-codec"), codec, cfg, "I", 5.0)
    port = node.port
    frames = {
        "BENCH_Sensor": {"master_cylinder_bar": 8.0},
        "BENCH_Vehicle": {"clutch_locked": True, "speed_kmh": 50.0, "motor_speed_rad_s": 300.0, "ratio": 1.0},
        "BENCH_Motor": {"regen_actual_nm": 25.0},
        "BENCH_Battery": {"soc_pct": 60.0, "charge_limit_w": 30e3},
    }
    cycles = []
    for k in range(args.n // 10):
        for name, values in frames.items():
            bench.send_fields(name, values)
        t0 = time.perf_counter_ns()
        port.receive(k * 0.01)
        values = port.signals["BCU_BrakeCmd"].to_wire(node.command_fields(node.decide(k * 0.01)))
        msg = can.Message(
            arbitration_id=0xA0,
            is_extended_id=False,
            data=codec.encode("BCU_BrakeCmd", values, port.next_counter("BCU_BrakeCmd")),
        )
        cycles.append((time.perf_counter_ns() - t0) / 1e3)
        assert msg.dlc == 6
    assert node.mode == 1
    cycles.sort()
    print(
        f"BCU cycle (receive + supervise 4 frames, Fig. 4, encode the command): median "
        f"{statistics.median(cycles):.1f} us, p99 {cycles[int(0.99 * (len(cycles) - 1))]:.1f} us"
    )
    bench.close()
    port.close()


if __name__ == "__main__":
    main()
