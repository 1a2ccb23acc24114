#!/usr/bin/env python3
"""Benchmark: microseconds per encode and decode of each DBC message, through the codec generated from the
DBC (hil/io/can/generated.py) and through cantools, its reference; the signal map's fused field encoder;
and the BCU's cycle cost.

Not a test: the figures are printed, never asserted (shared, noisy machines).
"""

from __future__ import annotations

import argparse
import gc
import statistics
import time
from collections.abc import Callable
from functools import partial

from hil.io.can.bus import BusSettings, open_bus
from hil.io.can.codec import Codec
from hil.io.can.port import CanPort
from hil.io.can.signals import SignalMap
from hil.io.files.config import load_vehicle
from hil.runtime import links


def timed_us(fn: Callable[[], object], n: int) -> tuple[float, float]:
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
    ap.add_argument("--interface", default="hil_handover", help="the in-process bus of the BCU cycle")
    args = ap.parse_args()
    codec = Codec()
    maps = SignalMap(codec).maps
    gc.collect()
    gc.freeze()
    print("median us per call (p99): generated codec / cantools reference, and the ratio of the medians")
    print(f"{'message':18s} {'encode':>28s} {'decode':>28s} {'fields -> frame':>16s}")
    for spec in codec.specs:
        values = {s: 0.5 * (lo + hi) for s, (lo, hi) in spec.limits.items()}
        data = codec.encode(spec.name, values, 3)
        assert data == codec.reference_encode(spec.name, values, 3)  # tests/unit/io/can hold them equal
        enc = timed_us(partial(codec.encode, spec.name, values, 3), args.n)
        ref_enc = timed_us(partial(codec.reference_encode, spec.name, values, 3), args.n)
        dec = timed_us(partial(codec.decode, spec.frame_id, data), args.n)
        ref_dec = timed_us(partial(codec.reference_decode, spec.frame_id, data), args.n)
        fused = ""
        if spec.name in maps:
            m = maps[spec.name]
            fields = m.from_wire(codec.decode(spec.frame_id, data).values)
            fused = f"{timed_us(partial(m.encode, fields, 3), args.n)[0]:8.1f}"
        print(
            f"{spec.name:18s} {enc[0]:5.1f} ({enc[1]:5.1f}) / {ref_enc[0]:5.1f} = {ref_enc[0] / enc[0]:4.1f}x  "
            f"{dec[0]:5.1f} ({dec[1]:5.1f}) / {ref_dec[0]:5.1f} = {ref_dec[0] / dec[0]:4.1f}x {fused:>16s}"
        )

    # BCU cycle: take the bench's four input frames off the bus, supervise, decide, encode
    cfg = load_vehicle("yeo2002_10kw")
    channel = "bench-codec"
    bench = CanPort(open_bus(BusSettings(args.interface, channel)), codec, (), "BENCH")
    node = links.bcu_node(BusSettings(args.interface, channel), codec, cfg, "I", 5.0)
    port = node.port
    frames = {
        "BENCH_Sensor": {"master_cylinder_bar": 8.0},
        "BENCH_Vehicle": {"clutch_locked": True, "speed_kmh": 50.0, "motor_speed_rad_s": 300.0, "ratio": 1.0},
        "BENCH_Motor": {"regen_actual_nm": 25.0},
        "BENCH_Battery": {"soc_pct": 60.0, "charge_limit_w": 30e3},
    }
    cycles = []
    brake_cmd = maps["BCU_BrakeCmd"]
    for k in range(args.n // 10):
        for name, values in frames.items():
            bench.send_fields(name, values)
        t0 = time.perf_counter_ns()
        port.receive(k * 0.01)
        data = brake_cmd.encode(node.command_fields(node.decide(k * 0.01)), port.next_counter("BCU_BrakeCmd"))
        cycles.append((time.perf_counter_ns() - t0) / 1e3)
        assert len(data) == 6
    assert node.mode == 1
    cycles.sort()
    print(
        f"BCU cycle on {args.interface} (receive + supervise 4 frames, Fig. 4, encode the command): median "
        f"{statistics.median(cycles):.1f} us, p99 {cycles[int(0.99 * (len(cycles) - 1))]:.1f} us"
    )
    bench.close()
    port.close()


if __name__ == "__main__":
    main()
