"""`hil-bench bcu` as its own process on real SocketCAN (vcan0): the test process is the bench, written with
the project's own port, and the BCU's commands go out through the kernel's broadcast manager (can-bcm).

Under QEMU's software emulation everything runs 20-70x slower than natively: the timeouts below are
minutes, and the one timing check (commands per second of bus time) has wide margins.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from hil.io.can.bus import BusSettings, open_bus
from tests.integration.test_bcu_node import CODEC, Bench, _frames, expected, failsafe, regen_on

CHANNEL = "vcan0"
BCU_CMD = CODEC.spec("BCU_BrakeCmd")
START_S = 300.0  # the BCU process starting up (Python, numpy, cantools) under TCG
WAIT_S = 60.0  # one behaviour to show up once the BCU runs


@pytest.fixture
def bcu(tmp_path):
    """The BCU as a subprocess on vcan0, its output in a file (no pipe to fill up); killed if still alive."""
    log = tmp_path / "bcu.log"
    with log.open("w") as out:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "hil.cli",
                "bcu",
                "--interface",
                "socketcan",
                "--channel",
                CHANNEL,
                "--algorithm",
                "I",
            ],
            stdout=out,
            stderr=subprocess.STDOUT,
            text=True,
        )
    yield proc, log
    if proc.poll() is None:
        proc.kill()
        proc.wait(60)


@pytest.fixture
def bench():
    b = Bench(open_bus(BusSettings("socketcan", CHANNEL)))
    yield b
    b.port.close()


def _out(log: Path) -> str:
    return "BCU output:\n" + log.read_text(errors="replace")


def _until_alive(bench: Bench, proc: subprocess.Popen, predicate, seconds: float, log: Path, what: str, **kw) -> None:
    """bench.run_until in short slices, failing at once (with the BCU's output) if the BCU process exits."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        assert proc.poll() is None, f"the BCU exited ({proc.returncode}) while waiting for {what}\n{_out(log)}"
        if bench.run_until(predicate, seconds=min(5.0, max(0.1, end - time.monotonic())), **kw):
            return
    pytest.fail(f"no {what} within {seconds:.0f} s\n{_out(log)}")


def _bcm_tx_ops(pid: int) -> list[str]:
    """The broadcast manager's tx_op lines of the process's CAN_BCM sockets (/proc/net/can-bcm/<inode>)."""
    lines = []
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            m = re.fullmatch(r"socket:\[(\d+)\]", os.readlink(fd))
        except OSError:
            continue
        entry = Path("/proc/net/can-bcm") / m.group(1) if m else None
        if entry is not None and entry.exists():
            lines += [ln.strip() for ln in entry.read_text().splitlines() if ln.strip().startswith("tx_op:")]
    return lines


def _command_stamps(bench: Bench, counter: can.BusABC, span_s: float, seconds: float) -> list[float]:
    """Kernel receive timestamps of BCU_BrakeCmd frames until they cover span_s of bus time, while the
    bench keeps sending its inputs (the BCU stays active)."""
    stamps: list[float] = []
    end = time.monotonic() + seconds
    while time.monotonic() < end and not (stamps and stamps[-1] - stamps[0] >= span_s):
        bench.cycle()
        bench.port.receive(time.monotonic(), timeout_s=0.01)
        while (msg := counter.recv(0.0)) is not None:
            stamps.append(msg.timestamp)
    return stamps


def test_bcu_process_over_vcan0_with_the_broadcast_manager(bcu, bench, car10):
    proc, log = bcu

    # regen per Fig. 4, algorithm I
    _until_alive(bench, proc, regen_on, START_S, log, "regen command from the BCU process")
    want = expected(car10)
    cmd = bench.command()
    assert cmd["RegenTorqueRequest"] == pytest.approx(want.regen_torque_nm, abs=0.05), _out(log)
    assert cmd["FrontPressureRequest"] == pytest.approx(want.front_pressure_bar, abs=0.1), _out(log)

    # the commands are the kernel's: the BCU process has can-bcm tx_ops (python-can names them by task
    # number, not by CAN id) on the DBC cycle times of BCU_BrakeCmd (10 ms) and BCU_Status (50 ms)
    ops = _bcm_tx_ops(proc.pid)
    periods_us = {int(m.group(1)) for op in ops if (m := re.search(r"\bt2=(\d+)", op))}
    for name in ("BCU_BrakeCmd", "BCU_Status"):
        assert round(CODEC.spec(name).cycle_time_s * 1e6) in periods_us, f"{name}: can-bcm tx_ops {ops}"

    # ... and they arrive periodically: frames per 1 s of bus time (kernel timestamps), nominally 100
    counter = can.Bus(
        interface="socketcan",
        channel=CHANNEL,
        ignore_config=True,
        can_filters=[{"can_id": BCU_CMD.frame_id, "can_mask": 0x7FF, "extended": False}],
    )
    try:
        stamps = _command_stamps(bench, counter, span_s=1.0, seconds=WAIT_S)
    finally:
        counter.shutdown()
    assert stamps and stamps[-1] - stamps[0] >= 1.0, f"{len(stamps)} BCU_BrakeCmd frames in {WAIT_S:.0f} s"
    in_one_second = sum(1 for t in stamps if t < stamps[0] + 1.0)
    print(f"BCU_BrakeCmd: {in_one_second} frames in 1 s of bus time; can-bcm: {ops}")
    assert 50 <= in_one_second <= 150, f"{in_one_second} BCU_BrakeCmd frames in 1 s of bus time"

    # the sensor frame stops: the BCU times it out and goes fail-safe, then recovers when it returns
    _until_alive(
        bench,
        proc,
        failsafe,
        WAIT_S,
        log,
        "fail-safe after a BENCH_Sensor timeout",
        sensor_frames=_frames("timeout", bench.port),
    )
    _until_alive(bench, proc, regen_on, WAIT_S, log, "recovery once BENCH_Sensor is back")

    # SIGTERM: a clean stop
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=120)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the BCU did not stop within 120 s of SIGTERM\n{_out(log)}")
    out = log.read_text(errors="replace")
    assert proc.returncode == 0, _out(log)
    assert "BCU down" in out and "faulted (timeout)" in out, _out(log)
