"""Two cases of the fault matrix (configs/scenarios/faults/) over real SocketCAN: the bench and a spawned
BCU on vcan0, in lockstep as the matrix runs them on the embedded bench. One sensor fault (the pressure
sensor's wire broken: SNA on BENCH_Sensor) and one CAN frame fault on the BCU's command (BCU_BrakeCmd
dropped at the bench). Each must meet its own criteria, and its reaction be the embedded bench's (the
same figures as tests/integration/test_fault_matrix.py asserts there): lockstep makes a run
deterministic, whatever carries the frames.

Under QEMU's software emulation the 45 s cases took 6-17 minutes side by side, so they run in their short
form (tests/support/short_faults.py: 13 s, the same fault at the same point of a stop), at the same time,
each on its own bus: vcan0 and a second vcan this module creates and deletes (root), one after the
other on vcan0 otherwise. The spawned BCU is given START_S to come up instead of vcan0.yaml's
startup_timeout_s, which holds for a native start and for a lightly loaded guest but not for two BCUs
starting side by side under emulation.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from tests.support.short_faults import CASES, DURATION_S, FAULTS, check_reaction, short_case

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "bench" / "vcan0.yaml"
CHANNEL = "vcan0"
SECOND = "vcan-faults"  # the second bus, when this module may create it
START_S = 600.0  # a spawned BCU coming up under TCG while the other case's processes run
RUN_S = 900.0  # one case, start to summary, under TCG


@dataclass
class Run:
    case: str
    channel: str
    returncode: int
    output: str
    summary: dict
    wall_s: float

    def why(self) -> str:
        return f"{self.case} on {self.channel} (exit {self.returncode}, {self.wall_s:.0f} s):\n{self.output}"


def _bench_config(tmp: Path) -> Path:
    """configs/bench/vcan0.yaml with START_S for the spawned BCU to start; nothing else changed."""
    data = yaml.safe_load(CONFIG.read_text())
    data["bcu"]["startup_timeout_s"] = max(float(data["bcu"]["startup_timeout_s"]), START_S)
    path = tmp / CONFIG.name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@contextlib.contextmanager
def _second_bus() -> Iterator[str | None]:
    """A vcan of its own for the second case, deleted afterwards; None where it cannot be made (not root,
    no ip, the name taken)."""
    ip = shutil.which("ip")
    if ip is None or os.geteuid() != 0:
        yield None
        return
    made = subprocess.run([ip, "link", "add", "dev", SECOND, "type", "vcan"], capture_output=True, timeout=60)
    if made.returncode != 0:
        yield None
        return
    try:
        up = subprocess.run([ip, "link", "set", "up", SECOND], capture_output=True, timeout=60)
        yield SECOND if up.returncode == 0 else None
    finally:
        subprocess.run([ip, "link", "delete", SECOND], capture_output=True, timeout=60)


def _start(case: str, channel: str, config: Path, tmp: Path) -> tuple[subprocess.Popen, Path, Path, float]:
    out, log = tmp / case, tmp / f"{case}.log"
    with log.open("w") as f:  # a file, not a pipe: two runs at once and neither blocks on its output
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "hil.cli",
                "run",
                str(short_case(case, tmp)),
                "--config",
                str(config),
                "--channel",
                channel,
                "--out",
                str(out),
            ],
            stdout=f,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=ROOT,
        )
    return proc, out, log, time.monotonic()


def _finish(case: str, channel: str, started: tuple[subprocess.Popen, Path, Path, float]) -> Run:
    proc, out, log, t0 = started
    try:
        proc.wait(timeout=max(1.0, t0 + RUN_S - time.monotonic()))
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(60)
    summary_path = out / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    return Run(case, channel, proc.returncode, log.read_text(errors="replace"), summary, time.monotonic() - t0)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Run]:
    """Both cases through the CLI, at the same time on two buses where possible."""
    tmp = tmp_path_factory.mktemp("vcan_faults")
    config = _bench_config(tmp)
    done: dict[str, Run] = {}
    with _second_bus() as second:
        if second is None:
            for case in CASES:
                done[case] = _finish(case, CHANNEL, _start(case, CHANNEL, config, tmp))
        else:
            channels = dict(zip(CASES, (CHANNEL, second)))
            started = {case: _start(case, channels[case], config, tmp) for case in CASES}
            try:
                for case in CASES:
                    done[case] = _finish(case, channels[case], started[case])
            finally:
                for proc, *_ in started.values():
                    if proc.poll() is None:
                        proc.kill()
                        proc.wait(60)
    for run in done.values():
        print(
            f"{run.case} over {run.channel}: {run.wall_s:.0f} s wall, real-time factor "
            f"{run.summary.get('real_time_factor')}"
        )
    return done


def _passed(run: Run) -> dict:
    """The scenario's own verdict: exit 0, pass, every one of its criteria evaluated and passed."""
    s = run.summary
    assert run.returncode == 0 and s, run.why()
    assert s["interface"] == "socketcan" and s["channel"] == run.channel and s["clock"] == "lockstep", run.why()
    assert s["verdict"] == "pass" and s["criteria_verdict"] == "pass" and not s["failed_checks"], run.why()
    wanted = [c["name"] for c in yaml.safe_load((FAULTS / f"{run.case}.yaml").read_text())["criteria"]]
    assert [c["name"] for c in s["criteria"]] == wanted and not s["criteria_not_evaluated"], run.why()
    assert all(c["passed"] for c in s["criteria"]), run.why()
    assert s["duration_s"] == pytest.approx(DURATION_S) and not s["interrupted"], run.why()
    assert s["dropped_records"] == 0 and s["e2e_errors"] == 0 and s["faults_undetected"] == 0, run.why()
    return s


def test_sensor_open_circuit_over_vcan0(runs):
    run = runs["sensor_open_circuit"]
    check_reaction(run.case, _passed(run), run.why())


def test_cmd_dropped_over_vcan0(runs):
    run = runs["cmd_dropped"]
    check_reaction(run.case, _passed(run), run.why())
