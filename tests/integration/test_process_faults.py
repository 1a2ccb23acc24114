"""Process faults (configs/scenarios/faults_realtime/): the BCU process killed, stopped and continued,
restarted, and the bench's own loop stalled. The scenarios run by the real CLI, realtime, with a spawned
BCU over udp_multicast in a private network namespace (slow: each takes its simulated time, 41-48 s,
plus start-up); their safe reactions are their criteria, checked here in summary.json, and no BCU
process outlives its run. Without a run: the hooks on a stand-in process, the plan's refusals and the
--fault grammar of these kinds."""

from __future__ import annotations

import dataclasses
import json
import logging
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil.faults import FaultError, fault_from_spec, parse_faults
from hil.io.files.config import CONFIG_DIR, bus_info, load_bench
from hil.io.record.schema import COLUMNS
from hil.runtime import links, session
from hil.runtime.plan import load_scenario_ref, plan
from tests.support import netns as ns

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "configs" / "scenarios" / "faults_realtime"
UDP = ROOT / "configs" / "bench" / "udp_multicast.yaml"  # its own group is fine: the namespace is private
EMBEDDED = ROOT / "configs" / "bench" / "embedded.yaml"
PID = re.compile(r"\bpid (\d+)")  # in the fault hooks' log lines (hil.links)


def _cli(*args: str, netns: str | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    prefix = ns.exec_prefix(netns) if netns else []
    return subprocess.run(
        [*prefix, sys.executable, "-m", "hil.cli", *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT
    )


def _bcu_alive(pid: int) -> bool:
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
    except OSError:
        return False
    return b"hil.cli bcu" in cmdline


@dataclasses.dataclass
class Run:
    summary: dict
    timing: dict
    log: str  # the bench's stderr: its warnings, the fault hooks' lines with the pids
    pids: list[int]  # the BCU processes the log names, in order


def _run(netns: str, tmp_path: Path, name: str) -> Run:
    """`hil-bench run` of the case, realtime, BCU spawned, inside netns; passes, and leaves no process."""
    out = tmp_path / name
    r = _cli(
        "run",
        str(CASES / f"{name}.yaml"),
        "--config",
        str(UDP),
        "--clock",
        "realtime",
        "--bcu",
        "spawn",
        "--out",
        str(out),
        netns=netns,
    )
    left = subprocess.run(["ip", "netns", "pids", netns], capture_output=True, text=True).stdout.split()
    assert not left, f"processes left in the namespace: {left}"
    pids = [int(p) for line in r.stderr.splitlines() if " hil.links " in line for p in PID.findall(line)]
    assert not [p for p in pids if _bcu_alive(p)]
    assert (out / "summary.json").is_file(), r.stdout + r.stderr
    s = json.loads((out / "summary.json").read_text())
    failed = [c["message"] for c in s.get("criteria", []) if not c["passed"]]
    assert r.returncode == 0, f"{failed}\n{r.stdout}{r.stderr}"
    assert s["verdict"] == "pass" and s["criteria_verdict"] == "pass" and s["clock"] == "realtime"
    assert s["interface"] == "udp_multicast" and s["dropped_records"] == 0
    (fault,) = s["faults"]
    assert fault["start_s"] == pytest.approx(fault["at_s"], abs=1e-9)
    return Run(s, json.loads((out / "timing.json").read_text()), r.stderr, list(dict.fromkeys(pids)))


# -- the scenarios, realtime ------------------------------------------------------------------------


@pytest.mark.slow
def test_a_killed_bcu_leaves_the_bench_in_pass_through(netns, tmp_path):
    run = _run(netns, tmp_path, "bcu_killed")
    s = run.summary
    assert s["bcu_timeouts"] >= 1 and s["valve_fallbacks"] >= 1 and s["braking_deficit_s"] <= 0.05
    assert 0.0 <= s["faults"][0]["reaction_s"] <= 0.1
    assert len(run.pids) == 1 and f"BCU pid {run.pids[0]} killed (SIGKILL)" in run.log


@pytest.mark.slow
def test_a_stalled_bcu_is_bridged_by_pass_through_and_comes_back(netns, tmp_path):
    run = _run(netns, tmp_path, "bcu_stalled")
    s = run.summary
    assert s["bcu_timeouts"] >= 1 and s["valve_fallbacks"] >= 1 and s["braking_deficit_s"] <= 0.05
    assert s["faults"][0]["end_s"] == pytest.approx(39.0, abs=1e-9)
    (pid,) = run.pids
    assert f"BCU pid {pid} stopped (SIGSTOP)" in run.log and f"BCU pid {pid} continued (SIGCONT)" in run.log
    regen = {c["name"]: c["value"] for c in s["criteria"]}
    assert regen["no_regen_while_stopped"] == 0.0 and regen["regen_again"] >= 10.0


@pytest.mark.slow
def test_a_restarted_bcu_is_a_new_process_that_takes_over(netns, tmp_path):
    run = _run(netns, tmp_path, "bcu_restarted")
    s = run.summary
    assert s["bcu_timeouts"] >= 1 and s["valve_fallbacks"] >= 1 and s["braking_deficit_s"] <= 0.05
    old, new = run.pids  # both gone (checked by _run)
    assert old != new and f"BCU pid {old} killed (SIGKILL), started again as pid {new}" in run.log


@pytest.mark.slow
def test_a_host_stall_is_counted_by_the_loop_and_braking_is_kept(netns, tmp_path):
    run = _run(netns, tmp_path, "host_stall")
    s, timing = run.summary, run.timing
    # 200 ms behind: 20 steps caught up (max_catchup_steps), the other 180 given up
    assert timing["lateness_max_us"] >= 199_000 and timing["skipped_steps"] >= 179 and s["overruns"] >= 1
    assert s["braking_deficit_s"] <= 0.05 and s["bcu_failsafe_s"] > 0.0
    assert "fault host.stall: the bench's loop stalls for 200 ms" in run.log


# -- the hooks, on a stand-in process ---------------------------------------------------------------


def _state(pid: int) -> str:
    """The process's state letter from /proc (R, S, T: stopped, Z: zombie), or '' once reaped."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return ""


def _until(check, timeout_s: float = 5.0) -> bool:
    end = time.monotonic() + timeout_s
    while not check():
        if time.monotonic() > end:
            return False
        time.sleep(0.01)
    return True


def _fault(kind: str):
    return parse_faults([{"target": "bcu", "kind": kind, "at_s": 1.0}], "test", COLUMNS, bus_info())[0]


STAND_IN = ["sh", "-c", "echo up; exec sleep 60"]  # answers SIGTERM at once, like `hil-bench bcu`


def test_kill_sigkills_the_process_and_halt_only_reaps_it(caplog):
    bcu = links.SpawnedBcu(STAND_IN, None)
    pid = bcu.proc.pid
    with caplog.at_level(logging.WARNING, "hil.links"):
        assert bcu.fault(_fault("kill")) is None
    assert _until(lambda: _state(pid) in ("Z", ""))
    assert bcu.halt() == -9 and _state(pid) == ""
    assert f"fault bcu.kill: BCU pid {pid} killed (SIGKILL)" in caplog.text


def test_stall_stops_the_process_until_its_end_and_halt_continues_a_stopped_one(caplog):
    bcu = links.SpawnedBcu(STAND_IN, None)
    pid = bcu.proc.pid
    with caplog.at_level(logging.WARNING, "hil.links"):
        undo = bcu.fault(_fault("stall"))
        assert undo is not None and _until(lambda: _state(pid) == "T")
        undo()
        assert _until(lambda: _state(pid) in ("S", "R"))
        assert bcu.fault(_fault("stall")) is not None and _until(lambda: _state(pid) == "T")
    t0 = time.monotonic()
    assert bcu.halt() == -15  # continued, then SIGTERM: at once, not after the 15 s wait and a SIGKILL
    assert time.monotonic() - t0 < 5.0 and _state(pid) == ""
    assert f"BCU pid {pid} stopped (SIGSTOP)" in caplog.text and f"BCU pid {pid} continued (SIGCONT)" in caplog.text


def test_restart_starts_the_same_command_line_again_with_its_output_kept(caplog):
    bcu = links.SpawnedBcu(STAND_IN, None)
    old = bcu.proc.pid
    assert _until(lambda: list(bcu.output) == ["up\n"])
    with caplog.at_level(logging.WARNING, "hil.links"):
        assert bcu.fault(_fault("stall")) is not None  # a stopped process is restarted too
        assert bcu.fault(_fault("restart")) is None
    new = bcu.proc.pid
    assert new != old and bcu.pids == [old, new] and _state(old) == "" and bcu.procs[0].returncode == -9
    assert bcu.proc.args == STAND_IN and _state(new) in ("S", "R")
    assert _until(lambda: list(bcu.output) == ["up\n", "up\n"])  # a SIGTERM before `echo up` would leave none
    assert bcu.halt() == -15 and _state(new) == ""
    assert f"BCU pid {old} killed (SIGKILL), started again as pid {new}" in caplog.text


def test_the_spawned_link_offers_the_hook_and_the_others_none():
    assert links.BcuLink("external", lambda: None).fault_hook is None
    hooks = session.fault_hooks(links.BcuLink("embedded-thread", lambda: None))
    assert hooks == {"host": session.host_stall}

    def hook(fault):
        return None

    assert session.fault_hooks(links.BcuLink("spawn", lambda: None, 1, fault_hook=hook)) == {
        "host": session.host_stall,
        "bcu": hook,
    }


def test_the_host_stall_sleeps_on_the_callers_thread():
    (fault,) = parse_faults([{"target": "host", "kind": "stall", "ms": 50, "at_s": 1.0}], "test", COLUMNS, bus_info())
    t0 = time.monotonic()
    assert session.host_stall(fault) is None
    assert time.monotonic() - t0 >= 0.05


# -- refused before the run -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "case, bench, clock, mode, message",
    [
        ("bcu_killed", "embedded", "realtime", None, "needs a BCU process of its own: --bcu spawn"),
        ("bcu_restarted", "udp_multicast", "realtime", "external", "needs a BCU process of its own: --bcu spawn"),
        ("bcu_stalled", "udp_multicast", None, None, "needs --clock realtime: in lockstep the bench waits for the BCU"),
        ("host_stall", "embedded", None, None, "needs --clock realtime: in lockstep simulated time does not stall"),
        ("host_stall", "udp_multicast", "realtime", None, None),  # what the scenarios run on
    ],
)
def test_the_plan_refuses_a_process_fault_the_bench_cannot_inject(case, bench, clock, mode, message):
    cfg = load_bench(CONFIG_DIR / "bench" / f"{bench}.yaml")
    if clock:
        cfg = dataclasses.replace(cfg, clock=clock)
    if mode:
        cfg = dataclasses.replace(cfg, bcu=dataclasses.replace(cfg.bcu, mode=mode))
    scenario, where = load_scenario_ref(CASES / f"{case}.yaml")
    if message is None:
        assert plan(cfg, scenario, where).steps == round(scenario.duration_s * 1000)
        return
    with pytest.raises(FaultError) as e:
        plan(cfg, scenario, where)
    assert str(e.value).startswith(f"scenario {case}: faults[0] ({scenario.faults[0].name}): {message}")


def _one_line_error(r: subprocess.CompletedProcess) -> str:
    assert r.returncode == 2, r.stdout + r.stderr
    (line,) = r.stderr.strip().splitlines()
    assert line.startswith("hil-bench: ") and "Traceback" not in r.stderr
    return line


def test_the_cli_refuses_a_bcu_fault_without_a_bcu_process_in_one_line(tmp_path):
    out = tmp_path / "x"
    r = _cli("run", str(CASES / "bcu_killed.yaml"), "--config", str(EMBEDDED), "--clock", "realtime", "--out", str(out))
    line = _one_line_error(r)
    assert "scenario bcu_killed: faults[0] (bcu.kill): needs a BCU process of its own: --bcu spawn" in line
    assert not out.exists() and not out.with_name("x.partial").exists()


def test_the_cli_refuses_a_process_fault_in_lockstep_in_one_line(tmp_path):
    # the embedded bench: refused or not, nothing reaches a network
    r = _cli("run", "paper", "--config", str(EMBEDDED), "--fault", "host.stall:ms=200@39", "--out", str(tmp_path / "y"))
    line = _one_line_error(r)
    assert "faults[0] (host.stall): needs --clock realtime: in lockstep simulated time does not stall" in line
    r = _cli("run", "paper", "--config", str(EMBEDDED), "--fault", "bcu.stall@39+1", "--out", str(tmp_path / "z"))
    line = _one_line_error(r)
    assert "faults[0] (bcu.stall): needs a BCU process of its own: --bcu spawn" in line
    assert "--clock realtime (in lockstep the bench waits for the BCU)" in line


# -- the --fault grammar of these kinds -------------------------------------------------------------


@pytest.mark.parametrize(
    "spec, target, kind, params, at_s, for_s",
    [
        ("bcu.stall@39+1", "bcu", "stall", {}, 39, 1),
        ("bcu.kill@38", "bcu", "kill", {}, 38, None),
        ("bcu.restart@38.5", "bcu", "restart", {}, 38.5, None),
        ("host.stall:ms=200@39", "host", "stall", {"ms": 200.0}, 39, None),
    ],
)
def test_the_fault_option_reads_the_process_kinds(spec, target, kind, params, at_s, for_s):
    (f,) = parse_faults([fault_from_spec(spec)], f"--fault {spec!r}", COLUMNS, bus_info())
    assert (f.target, f.kind, dict(f.params), f.at_s, f.for_s) == (target, kind, params, at_s, for_s)


def test_a_process_fault_may_start_on_a_trigger():
    (f,) = parse_faults([fault_from_spec("bcu.kill@speed_kmh<30")], "--fault", COLUMNS, bus_info())
    assert f.at_s is None and str(f.when) == "speed_kmh < 30"


@pytest.mark.parametrize(
    "spec, message",
    [
        ("host.stall@39", "(host.stall): ms: missing"),
        ("host.stall:ms=0.5@39", "(host.stall): ms: must be within 1..10000 ms, got 0.5"),
        ("bcu.kill:ms=5@39", "(bcu.kill): ms: unknown key"),
        ("bcu.freeze@39", "kind: 'freeze' is not a bcu fault (known: kill, stall, restart)"),
        ("host.kill@39", "kind: 'kill' is not a host fault (known: stall)"),
    ],
)
def test_a_malformed_process_fault_option_names_what_is_wrong(spec, message):
    with pytest.raises(FaultError, match=re.escape(message)):
        parse_faults([fault_from_spec(spec)], f"--fault {spec!r}", COLUMNS, bus_info())


def test_the_cli_reports_a_malformed_process_fault_option_in_one_line(tmp_path):
    r = _cli("run", "paper", "--config", str(EMBEDDED), "--fault", "host.stall@39", "--out", str(tmp_path / "w"))
    assert "--fault 'host.stall@39': faults[0] (host.stall): ms: missing" in _one_line_error(r)
