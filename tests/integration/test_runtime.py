"""The bench end to end: `hil-bench run` and `hil-bench daemon` as real processes, their records, exit codes."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest
import yaml

from hil.io.record.writer import read_signals
from tests.support import netns as ns

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "configs" / "bench"
_groups = itertools.count(10)


def hil(*args: str, netns: str | None = None, timeout: float = 900) -> subprocess.CompletedProcess:
    prefix = ns.exec_prefix(netns) if netns else []
    return subprocess.run(
        [*prefix, sys.executable, "-m", "hil.cli", *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT
    )


def stopped(*args: str, after_s: float, sig: int = signal.SIGTERM, alive: bool = True) -> tuple[int, str]:
    """`hil-bench ARGS --out DIR` on the embedded bench, sent `sig` after_s seconds into its loop; its exit
    code and output. The seconds count from its first recorded row, not from its launch: a start-up slowed
    by a busy host (imports, the compiled plant's cache) must not eat the run's time.
    alive: it must still be running when the signal is sent (a stop mid-run, not after its end)."""
    out = Path(args[args.index("--out") + 1])
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil.cli", *args, "--config", str(BENCH / "embedded.yaml")],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=ROOT,
    )
    rows = out.with_name(out.name + ".partial") / "signals.csv"
    deadline = time.monotonic() + 300.0
    while proc.poll() is None and time.monotonic() < deadline and not out.exists():
        if rows.exists() and rows.read_text().count("\n") >= 2:  # the header and a first row: the loop runs
            break
        time.sleep(0.05)
    time.sleep(after_s)
    if alive:
        assert proc.poll() is None, proc.communicate()[0]
    proc.send_signal(sig)
    output, _ = proc.communicate(timeout=60)
    return proc.returncode, output


def summary(run_dir: Path) -> dict:
    return json.loads((run_dir / "summary.json").read_text())


def scenario_file(tmp_path: Path, base: str, **changes) -> Path:
    data = yaml.safe_load((ROOT / "configs" / "scenarios" / f"{base}.yaml").read_text())
    data.update(changes)
    path = tmp_path / f"{data['name']}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def udp_config(tmp_path: Path, **bench_changes) -> tuple[Path, str]:
    """The udp_multicast bench config on a multicast group of this test's own."""
    data = yaml.safe_load((BENCH / "udp_multicast.yaml").read_text())
    group = f"239.74.{os.getpid() % 250}.{next(_groups)}"  # unique: pgrep finds this test's BCU only
    data["bus"]["channel"] = group
    data.update(bench_changes)
    path = tmp_path / "bench.yaml"
    path.write_text(yaml.safe_dump(data))
    return path, group


@pytest.fixture(scope="module")
def udds_embedded(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("udds") / "embedded"
    r = hil("run", "udds", "--config", str(BENCH / "embedded.yaml"), "--out", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    return out


@pytest.mark.slow
def test_udds_lockstep_embedded_meets_the_acceptance_figures(udds_embedded):
    s = summary(udds_embedded)
    assert s["clock"] == "lockstep" and s["interface"] == "hil_handover" and s["verdict"] == "pass"
    assert s["distance_km"] == pytest.approx(11.99, rel=0.01)
    assert s["speed_error_rms_kmh"] < 1.0
    assert s["regen_energy_wh"] > 0.0 and s["regen_energy_wh"] < s["braking_energy_wh"]
    assert s["bcu_timeouts"] == 0 and s["e2e_errors"] == 0 and s["dropped_records"] == 0
    sig = read_signals(udds_embedded / "signals.csv")
    # SOC bookkept: the summary's end SOC is the recorded one, and it moved with the regen
    assert s["soc_start"] == 60.0 and s["soc_end"] == pytest.approx(sig["soc_pct"][-1], abs=1e-3)
    regen_rows = [k for k, t in enumerate(sig["regen_torque_nm"]) if t > 1.0]
    assert len(regen_rows) > 100
    assert max(sig["regen_torque_nm"]) <= 25.0 + 1e-9  # half of the 10 kW motor's 50 N m
    # the record's other parts: the CAN log is readable and complete, the config resolved
    frames = sum(1 for _ in can.LogReader(str(udds_embedded / "can.blf")))
    assert frames == s["can_tx"] + s["can_rx"]
    config = yaml.safe_load((udds_embedded / "config.yaml").read_text())
    assert config["bench"]["bcu"]["mode"] == "embedded" and config["algorithm"] == "I"
    timing = json.loads((udds_embedded / "timing.json").read_text())
    assert timing["steps"] == 1_369_000 and timing["can_cycles"] == 136_900


@pytest.mark.slow
def test_udds_with_a_spawned_bcu_over_udp_multicast_is_bit_identical(netns, tmp_path, udds_embedded):
    """The BCU as its own process on another transport: same physics, to the last bit (lockstep is
    deterministic, and the transport is not part of the physics)."""
    config, _ = udp_config(tmp_path)
    out = tmp_path / "udp"
    r = hil("run", "udds", "--config", str(config), "--out", str(out), netns=netns)
    assert r.returncode == 0, r.stdout + r.stderr
    s = summary(out)
    assert s["interface"] == "udp_multicast" and s["verdict"] == "pass"
    assert (out / "signals.csv").read_bytes() == (udds_embedded / "signals.csv").read_bytes()


@pytest.mark.slow
def test_udds_on_the_reference_plant_is_bit_identical_to_the_compiled_one(tmp_path, udds_embedded):
    """The compiled plant (the default) is held to the pure-Python modules on a whole cycle with the BCU in
    the loop: every recorded signal to the bit, and every figure of the summary but the wall clock's."""
    data = yaml.safe_load((BENCH / "embedded.yaml").read_text())
    data["plant"] = "reference"
    config = tmp_path / "reference.yaml"
    config.write_text(yaml.safe_dump(data))
    out = tmp_path / "reference"
    r = hil("run", "udds", "--config", str(config), "--out", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    ref, fast = summary(out), summary(udds_embedded)
    assert (ref["plant"], fast["plant"]) == ("reference", "compiled") and fast["plant_note"] is None
    assert (out / "signals.csv").read_bytes() == (udds_embedded / "signals.csv").read_bytes()
    timing = {"real_time_factor", "lateness_p99_us", "plant", "plant_note", "channel"}  # channel: per process
    assert {k: v for k, v in ref.items() if k not in timing} == {k: v for k, v in fast.items() if k not in timing}


def test_a_bench_whose_numba_cannot_load_says_so_and_runs_the_reference(tmp_path):
    """A broken numba install (here one that fails on import): the run warns, steps the reference, passes."""
    broken = tmp_path / "site" / "numba"
    broken.mkdir(parents=True)
    (broken / "__init__.py").write_text("raise ImportError('this numba is broken on purpose')\n")
    scenario = scenario_file(tmp_path, "udds", name="one_second", duration_s=1.0)
    out = tmp_path / "run"
    r = subprocess.run(
        [sys.executable, "-m", "hil.cli", "run", str(scenario), "--config", str(BENCH / "embedded.yaml")]
        + ["--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(broken.parent)},
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "compiled plant not available" in r.stderr and "broken on purpose" in r.stderr
    s = summary(out)
    assert s["plant"] == "reference" and "broken on purpose" in s["plant_note"] and s["verdict"] == "pass"


def test_two_lockstep_runs_give_identical_signals(tmp_path):
    outs = []
    for k in range(2):
        out = tmp_path / f"paper{k}"
        r = hil("run", "paper", "--config", str(BENCH / "embedded.yaml"), "--out", str(out))
        assert r.returncode == 0, r.stdout + r.stderr
        outs.append(out)
    a, b = ((o / "signals.csv").read_bytes() for o in outs)
    assert a == b and len(a) > 100_000


@pytest.mark.slow
def test_realtime_60_s_over_udp_multicast_reports_its_timing(netns, tmp_path):
    config, _ = udp_config(tmp_path)
    scenario = scenario_file(tmp_path, "udds", name="udds60", duration_s=60.0, max_speed_error_kmh=10.0)
    out = tmp_path / "rt"
    r = hil("run", str(scenario), "--config", str(config), "--clock", "realtime", "--out", str(out), netns=netns)
    # a host stall of the BCU process may cost an episode (verdict fail, exit 1): counted, not hidden
    assert r.returncode in (0, 1), r.stdout + r.stderr
    s = summary(out)
    timing = json.loads((out / "timing.json").read_text())
    assert s["clock"] == "realtime" and s["dropped_records"] == 0
    assert timing["steps"] == 60_000 and s["duration_s"] == pytest.approx(60.0)
    assert 0.0 < timing["lateness_median_us"] <= timing["lateness_p99_us"] <= timing["lateness_max_us"]
    assert s["lateness_p99_us"] == timing["lateness_p99_us"] and "overruns" in s
    assert s["can_rx"] > 0.5 * 6000  # the BCU's commands came in all along (6000 cycles in 60 s)
    print(
        f"realtime 60 s over udp_multicast: lateness median {timing['lateness_median_us']} us, p99 "
        f"{timing['lateness_p99_us']} us, max {timing['lateness_max_us']} us, overruns {timing['overruns']}, "
        f"skipped steps {timing['skipped_steps']}"
    )


@pytest.mark.slow
def test_killing_the_bcu_mid_run_falls_back_to_pass_through(netns, tmp_path):
    config, group = udp_config(tmp_path)
    # to the first stop's standstill (t = 53 s): braking enough to show pass-through, in 56 s of CI
    scenario = scenario_file(tmp_path, "paper", name="paper-kill", duration_s=56.0)
    out = tmp_path / "kill"
    bench = subprocess.Popen(
        [
            *ns.exec_prefix(netns),
            sys.executable,
            "-m",
            "hil.cli",
            "run",
            str(scenario),
            "--config",
            str(config),
            "--clock",
            "realtime",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=ROOT,
    )
    time.sleep(15.0)  # the kill is before the first deceleration (t = 30 s on the schedule) whatever the
    # BCU's start-up took, so all braking after it is without the BCU
    pids = subprocess.run(["pgrep", "-f", f"hil.cli bcu.*{group}"], capture_output=True, text=True).stdout.split()
    assert len(pids) == 1, pids
    os.kill(int(pids[0]), signal.SIGKILL)
    output, _ = bench.communicate(timeout=300)
    assert bench.returncode == 1, output  # completed, but the verdict says what happened
    s = summary(out)
    assert s["verdict"] == "fail" and s["bcu_timeouts"] >= 1 and s["valve_fallbacks"] >= 1
    assert s["duration_s"] == pytest.approx(56.0)
    sig = read_signals(out / "signals.csv")
    after = [k for k, t in enumerate(sig["t_s"]) if t > 17.0]
    assert all(sig["regen_request_nm"][k] == 0.0 and sig["valve_active"][k] == 0.0 for k in after)
    braking = [k for k in after if sig["master_cylinder_bar"][k] > 2.0]
    assert len(braking) > 500  # the deceleration braked...
    # ...with the front following the master cylinder (pass-through): within 1 bar but for the 10 ms
    # line lag's transients when the pedal moves fast, and the same pressure on average
    diffs = sorted(abs(sig["front_bar"][k] - sig["master_cylinder_bar"][k]) for k in braking)
    assert diffs[int(0.95 * len(diffs))] < 1.0
    front = sum(sig["front_bar"][k] for k in braking)
    assert front == pytest.approx(sum(sig["master_cylinder_bar"][k] for k in braking), rel=0.05)
    assert sig["speed_kmh"][-1] == 0.0  # and the car stopped


def test_sigterm_stops_the_daemon_with_the_record_complete(tmp_path):
    out = tmp_path / "daemon"
    code, output = stopped("daemon", "--scenario", "paper", "--out", str(out), after_s=8.0)
    assert code == 0, output
    s = summary(out)
    assert s["clock"] == "realtime" and 1.0 < s["duration_s"] < 93.5
    sig = read_signals(out / "signals.csv")
    assert sig["t_s"][-1] == pytest.approx(s["duration_s"], abs=0.011)  # every row up to the stop
    assert sum(1 for _ in can.LogReader(str(out / "can.blf"))) == s["can_tx"] + s["can_rx"]
    assert not out.with_name("daemon.partial").exists()


def test_a_daemon_idling_after_its_scenario_judges_the_scenario_alone(tmp_path):
    """--then idle: the car is brought to rest and held after a 3 s scenario (the paper schedule would
    drive off at 5 s); the criteria see the scenario's rows only, and its failure is the exit code."""
    scenario = scenario_file(
        tmp_path,
        "paper",
        name="short",
        duration_s=3.0,
        criteria=[
            {"name": "scenario_rows_only", "signal": "t_s", "stat": "last", "max": 3.0},
            {"name": "soc_cannot_rise_to_99", "signal": "soc_pct", "stat": "last", "min": 99.0},
        ],
    )
    out = tmp_path / "idle"
    code, output = stopped("daemon", "--scenario", str(scenario), "--then", "idle", "--out", str(out), after_s=10.0)
    assert code == 1, output  # the scenario ran to its end and failed a criterion
    s = summary(out)
    assert s["duration_s"] == pytest.approx(3.0) and s["idle_s"] > 2.0 and not s["interrupted"]
    passed = {c["name"]: c["passed"] for c in s["criteria"]}
    assert passed == {"scenario_rows_only": True, "soc_cannot_rise_to_99": False}
    sig = read_signals(out / "signals.csv")
    assert sig["t_s"][-1] > 5.0  # the record goes on while idle...
    assert max(sig["speed_kmh"]) == 0.0  # ...with the car held at rest


def test_bad_input_exits_2_without_a_record(tmp_path):
    r = hil("run", "no_such_scenario", "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "no_such_scenario" in r.stderr
    bad = scenario_file(tmp_path, "paper", name="bad", schedule="nope.csv")
    r = hil("run", str(bad), "--out", str(tmp_path / "y"))
    assert r.returncode == 2 and "nope.csv" in r.stderr
    assert not (tmp_path / "y").exists() and not (tmp_path / "y.partial").exists()
    r = hil("run", "paper", "--interface", "socketcan", "--channel", "nocan7", "--out", str(tmp_path / "z"))
    assert r.returncode == 2 and "nocan7" in r.stderr


def _catches(pid: int, sig: int) -> bool:
    """The process has a handler for sig (SigCgt in /proc/PID/status, a hex bit mask)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    mask = next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(int(mask, 16) >> (sig - 1) & 1)


@pytest.mark.parametrize("command, code", [(["run", "udds"], 130), (["daemon", "--scenario", "udds"], 0)])
def test_a_stop_at_any_moment_of_start_up_is_a_clean_stop(tmp_path, command, code):
    """SIGTERM at whatever point start-up has reached (imports, config, record, BCU, first steps): the
    documented exit code and no traceback, never death by the signal. The points are counted from the
    moment the program catches SIGTERM (its first act in main, seen in /proc): before it only the
    interpreter's own start-up runs, where no program can catch a signal."""
    for k, delay in enumerate((0.0, 0.05, 0.3, 1.0, 2.0)):
        proc = subprocess.Popen(
            [sys.executable, "-m", "hil.cli", *command, "--out", str(tmp_path / f"r{k}")]
            + ["--config", str(BENCH / "embedded.yaml")],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=ROOT,
        )
        end = time.monotonic() + 60.0
        while not _catches(proc.pid, signal.SIGTERM) and proc.poll() is None and time.monotonic() < end:
            time.sleep(0.001)
        time.sleep(delay)
        proc.send_signal(signal.SIGTERM)
        output, _ = proc.communicate(timeout=60)
        assert proc.returncode == code and "Traceback" not in output, (delay, output)


def test_a_scenario_name_is_looked_up_under_configs_whatever_the_working_directory_holds(tmp_path):
    (tmp_path / "paper").mkdir()  # a directory of that name here is not the scenario
    r = subprocess.run(
        [sys.executable, "-m", "hil.cli", "run", "paper", "--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert summary(tmp_path / "run")["scenario"] == "paper"
    assert f"run record: {tmp_path / 'run'}" in r.stdout and "setup_error" not in r.stdout


def test_a_run_stopped_before_its_end_is_no_pass(tmp_path):
    """Ctrl-C in the middle of a scenario: the record is complete up to the stop, the verdict says the
    scenario did not run to its end, and the exit code is 130, not a pass."""
    out = tmp_path / "stopped"
    code, output = stopped("run", "udds", "--out", str(out), after_s=6.0, sig=signal.SIGINT)
    assert code == 130, output
    s = summary(out)
    assert s["interrupted"] is True and s["verdict"] == "fail" and 1.0 < s["duration_s"] < 1369.0
    assert "did not run to its end" in s["failed_checks"][0]
    assert read_signals(out / "signals.csv")["t_s"][-1] == pytest.approx(s["duration_s"], abs=0.011)
