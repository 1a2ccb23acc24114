"""The BCU node on real python-can buses: in-process on `virtual`, and as a subprocess over udp_multicast."""

from __future__ import annotations

import itertools
import math
import os
import signal
import subprocess
import sys
import threading
import time

import can
import pytest

from hil.bcu.node import INPUTS, BcuNode
from hil.bcu.regen import Measurements, command
from hil.io.can.bus import BusSettings, open_bus
from hil.io.can.codec import Codec
from hil.io.can.port import CanPort
from hil.runtime.links import geometry, serve_lockstep, serve_realtime
from tests.support import netns as ns

CODEC = Codec()
_channels = itertools.count()
WAIT_S = 3.0  # generous: these machines stall threads for 100 ms at times; behaviour, not timing, is tested

# a braking point of the 10 kW car where regen and friction share the front axle (hand-checked in
# tests/unit/bcu/test_regen.py): P_m 8 bar, 50 km/h, 300 rad/s, i = 1, SOC 60 %, 30 kW charge limit
SENSOR = {"MasterCylPressure": 8.0}
VEHICLE = {"ClutchLocked": 1, "VehicleSpeed": 50.0, "MotorSpeed": 300.0 * 30 / math.pi, "CvtRatio": 1.0}
BATTERY = {"BatterySoc": 60.0, "ChargePowerLimit": 30.0}
MOTOR = {"RegenTorqueActual": 25.0}  # a healthy motor applies the 25 N m the BCU asks at this point
HYDRAULICS = {"PumpOn": 0, "ValveActive": 1, "AccumulatorPressure": 110.0, "FrontPressure": 4.0, "RearPressure": 8.0}


class Bench:
    """The bench side of the contract, written with the project's own port (frames on a real bus)."""

    def __init__(self, bus: can.BusABC) -> None:
        self.port = CanPort(bus, CODEC, ("BCU_BrakeCmd", "BCU_Status"), "BENCH")
        self.sensor = dict(SENSOR)

    def cycle(self) -> None:
        self.port.send("BENCH_Vehicle", VEHICLE)
        self.port.send("BENCH_Motor", MOTOR)
        self.port.send("BENCH_Battery", BATTERY)
        self.port.send("BENCH_Hydraulics", HYDRAULICS)
        self.port.send("BENCH_Sensor", self.sensor)

    def command(self) -> dict[str, float] | None:
        d = self.port.latest.get("BCU_BrakeCmd")
        return None if d is None else d.values

    def run_until(self, predicate, seconds: float = WAIT_S, sensor_frames=None) -> bool:
        """Send the bench's cycle every 10 ms until predicate(command) holds; sensor_frames, if given,
        replaces the BENCH_Sensor frame with raw bytes (bad CRC, frozen counter, wrong length)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if sensor_frames is None:
                self.cycle()
            else:
                for name, values in (("BENCH_Vehicle", VEHICLE), ("BENCH_Motor", MOTOR), ("BENCH_Battery", BATTERY)):
                    self.port.send(name, values)
                data = next(sensor_frames)
                if data is not None:
                    self.port.bus.send(can.Message(arbitration_id=0xB0, is_extended_id=False, data=data))
            self.port.receive(time.monotonic(), timeout_s=0.01)
            cmd = self.command()
            if cmd is not None and predicate(cmd):
                return True
        return False


def expected(cfg):
    m = Measurements(8.0, 50.0, 300.0, 1.0, 60.0, 30e3, 25.0)
    return command(cfg.regen, geometry(cfg), m, "I")


def regen_on(cmd):
    # the 25 N m of this braking point, reached once the request has risen at regen_rise_nm_s (100 N m/s:
    # 0.25 s from the BCU's activation); 0.05 N m is the DBC's resolution
    return cmd["ValveMode"] == 1 and cmd["RegenTorqueRequest"] > 25.0 - 0.05


def failsafe(cmd):
    return cmd["ValveMode"] == 0 and cmd["RegenTorqueRequest"] == 0.0


@pytest.fixture
def realtime_pair(car10):
    channel = f"bcu-test-{os.getpid()}-{next(_channels)}"
    bcu_bus = open_bus(BusSettings("virtual", channel))
    node = BcuNode(CanPort(bcu_bus, CODEC, INPUTS, "BCU"), car10.regen, geometry(car10), "I")
    stop = threading.Event()
    thread = threading.Thread(target=serve_realtime, args=(node, stop), daemon=True)
    thread.start()
    bench = Bench(open_bus(BusSettings("virtual", channel)))
    yield bench, node
    stop.set()
    thread.join(5)
    assert not thread.is_alive()
    node.port.close()
    bench.port.close()


def test_realtime_bcu_commands_regen_per_fig4(realtime_pair, car10):
    bench, node = realtime_pair
    assert bench.run_until(regen_on)
    want = expected(car10)
    cmd = bench.command()
    assert cmd["RegenTorqueRequest"] == pytest.approx(want.regen_torque_nm, abs=0.05)  # DBC resolution
    assert cmd["FrontPressureRequest"] == pytest.approx(want.front_pressure_bar, abs=0.1)
    assert 3.0 < 8.0 - cmd["FrontPressureRequest"] < 5.0  # the paper's 3-5 bar regen equivalent

    # the BCU's status frame reports it active, algorithm I
    def active(_cmd):
        status = bench.port.latest.get("BCU_Status")
        return status is not None and status.values["Mode"] == 1

    assert bench.run_until(active)
    status = bench.port.latest["BCU_Status"].values
    assert status["Mode"] == 1 and status["Algorithm"] == 0 and status["RegenActive"] == 1


def _frames(kind: str, port: CanPort):
    """Raw BENCH_Sensor payloads for each fault, forever, continuing the port's alive counter."""
    k = 0
    frozen: int | None = None
    while True:
        good = CODEC.encode("BENCH_Sensor", SENSOR, port.next_counter("BENCH_Sensor"))
        if kind == "crc":
            yield bytes([good[0] ^ 0x5A]) + good[1:]
        elif kind == "frozen_counter":
            # valid CRC, the counter frozen where it was (a jump to some other value would be a counter
            # fault first): stale frames only
            frozen = good[1] & 0x0F if frozen is None else frozen
            yield CODEC.encode("BENCH_Sensor", SENSOR, frozen)
        elif kind == "dlc":
            yield good[:3]
        elif kind == "timeout":
            yield None
        elif kind == "open_circuit":
            yield CODEC.encode("BENCH_Sensor", {"MasterCylPressure": math.nan}, good[1] & 0x0F)
        elif kind == "garbage":
            yield bytes((k * 37 + i * 11) % 256 for i in range(k % 9))
        k += 1


@pytest.mark.parametrize("kind", ["timeout", "crc", "frozen_counter", "dlc", "open_circuit", "garbage"])
def test_bad_input_drives_failsafe_and_recovers(realtime_pair, kind):
    bench, node = realtime_pair
    assert bench.run_until(regen_on)
    assert bench.run_until(failsafe, sensor_frames=_frames(kind, bench.port)), f"{kind}: no fail-safe"
    cycles = node.stats.cycles
    assert node.mode == 2
    counts = node.port.supervisor.counts()
    key = {"frozen_counter": "stale", "open_circuit": "invalid", "garbage": None}.get(kind, kind)
    if key:
        assert counts[key] >= 1, counts
    assert counts["episodes"] >= 1
    # good frames again: regen returns, from a node that kept cycling through the bad input
    # (the regen ramps in again from nothing: 0.25 s more than the recovery's two good frames)
    assert bench.run_until(regen_on, seconds=2 * WAIT_S), f"{kind}: no recovery"
    assert node.mode == 1 and node.stats.cycles > cycles


@pytest.mark.parametrize("spin_s", [0.0, 0.00015], ids=["blocking", "polling"])  # bcu.spin_s: off, default
def test_lockstep_answers_each_cycle_with_its_counter(car10, spin_s):
    channel = f"bcu-lock-{os.getpid()}-{next(_channels)}"
    node = BcuNode(
        CanPort(open_bus(BusSettings("virtual", channel)), CODEC, INPUTS, "BCU"), car10.regen, geometry(car10), "II"
    )
    stop = threading.Event()
    thread = threading.Thread(target=serve_lockstep, args=(node, stop), kwargs={"spin_s": spin_s}, daemon=True)
    thread.start()
    bench = Bench(open_bus(BusSettings("virtual", channel)))
    try:
        echoes = []
        cycles = 40  # recovery, then the regen's rise to its 25 N m at 1 N m per 10 ms cycle (regen_rise_nm_s)
        for k in range(cycles):
            bench.cycle()
            got = bench.port.receive(k * 0.01, timeout_s=WAIT_S, until="BCU_BrakeCmd", spin_s=spin_s)
            cmd = [d for d in got if d.name == "BCU_BrakeCmd"]
            assert cmd, f"no reply to cycle {k}"
            echoes.append(int(cmd[-1].values["EchoCounter"]))
        assert echoes == [k % 16 for k in range(cycles)]  # one reply per cycle, to that cycle
        assert regen_on(bench.command())  # active after recovery_frames cycles
    finally:
        stop.set()
        thread.join(5)
        node.port.close()
        bench.port.close()


def test_unknown_interface_or_channel_exits_2():
    for args in (["--interface", "no_such_interface"], ["--interface", "socketcan", "--channel", "nocan9"]):
        r = subprocess.run([sys.executable, "-m", "hil.cli", "bcu", *args], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2, r.stderr
        assert "hil-bench bcu:" in r.stderr and args[1] in r.stderr


def test_bcu_subprocess_over_udp_multicast_in_a_namespace(netns, car10):
    """`hil-bench bcu` as its own process; this test is the bench, in the same private namespace."""
    group = "239.74.163.2"
    proc = subprocess.Popen(
        [
            *ns.exec_prefix(netns),
            sys.executable,
            "-m",
            "hil.cli",
            "bcu",
            "--interface",
            "udp_multicast",
            "--channel",
            group,
            "--algorithm",
            "I",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    bus = ns.call_inside(netns, lambda: open_bus(BusSettings("udp_multicast", group)))
    bench = Bench(bus)
    try:
        assert bench.run_until(regen_on, seconds=60.0), "no regen command from the BCU process"
        want = expected(car10)
        assert bench.command()["RegenTorqueRequest"] == pytest.approx(want.regen_torque_nm, abs=0.05)
        assert bench.run_until(failsafe, sensor_frames=_frames("timeout", bench.port))  # the BCU times its input out
        assert bench.run_until(regen_on)
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=30)
        bench.port.close()
    assert proc.returncode == 0, out
    assert "BCU down" in out and "faulted (timeout)" in out


def test_bench_side_supervision_falls_back_to_pass_through_when_the_bcu_goes_silent(car10):
    """The same supervision on the bench: BCU frames stop -> the valve driver passes the master
    cylinder through (braking kept, regen dropped), and takes the BCU's commands again when it returns."""
    from hil.rig.valve_driver import ReducingValveDriver

    channel = f"bcu-silent-{os.getpid()}-{next(_channels)}"
    node = BcuNode(
        CanPort(open_bus(BusSettings("virtual", channel)), CODEC, INPUTS, "BCU"), car10.regen, geometry(car10), "I"
    )
    bench = Bench(open_bus(BusSettings("virtual", channel)))
    bench.port = CanPort(bench.port.bus, CODEC, ("BCU_BrakeCmd",), "BENCH")
    valve = ReducingValveDriver()

    def valve_command():
        cmd = bench.command() or {"FrontPressureRequest": 0.0, "ValveMode": 0}
        bench.port.supervisor.poll(time.monotonic())
        return valve.step(
            cmd["FrontPressureRequest"],
            cmd["ValveMode"] == 1,
            bench.port.supervisor.healthy,
            SENSOR["MasterCylPressure"],
            0.01,
        )

    def start():
        stop = threading.Event()
        t = threading.Thread(target=serve_realtime, args=(node, stop), daemon=True)
        t.start()
        return stop, t

    stop, thread = start()
    try:
        assert bench.run_until(lambda c: regen_on(c) and valve_command().active)
        regulated = valve_command()
        assert regulated.pressure_bar == pytest.approx(expected(car10).front_pressure_bar, abs=0.1)
        stop.set()
        thread.join(5)  # the BCU stops sending; its last commands are still in the bench's hands
        assert bench.run_until(lambda c: not valve_command().active)
        fallback = valve_command()
        assert fallback.pressure_bar == SENSOR["MasterCylPressure"]  # front follows the master cylinder
        assert bench.port.supervisor.counts()["timeout"] >= 1
        assert valve.fallbacks == 1
        stop, thread = start()  # the BCU comes back
        assert bench.run_until(lambda c: valve_command().active)
    finally:
        stop.set()
        thread.join(5)
        node.port.close()
        bench.port.close()
