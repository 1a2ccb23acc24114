"""A spawned BCU does not outlive its bench, and a bench does not start beside a BCU already answering
on its channel (issue 13, item 5). Real processes over udp_multicast in a private network namespace:
a SIGKILLed `hil-bench run` takes its BCU with it (PR_SET_PDEATHSIG, `hil-bench bcu --parent-pid`),
and a `hil-bench bcu` left on the channel makes the next bench refuse in one line naming it, exit 2,
with no record."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from hil.bcu.node import COMMAND
from hil.io.can.bus import BusSettings, open_bus
from hil.io.can.codec import Codec
from hil.runtime import links
from tests.support import netns as ns

ROOT = Path(__file__).resolve().parents[2]
UDP = ROOT / "configs" / "bench" / "udp_multicast.yaml"
BITRATE = 500_000  # udp_multicast.yaml's
_groups = itertools.count(1)
WAIT_S = 60.0  # generous: start-ups on a busy two-core host; what is tested is behaviour, not timing


def _bench_config(tmp_path: Path) -> tuple[Path, str]:
    """udp_multicast.yaml on a group of this test's own, so pgrep finds this test's BCUs only."""
    data = yaml.safe_load(UDP.read_text())
    group = f"239.76.{os.getpid() % 250}.{next(_groups)}"
    data["bus"]["channel"] = group
    path = tmp_path / "bench.yaml"
    path.write_text(yaml.safe_dump(data))
    return path, group


def _hil(netns: str, *args: str) -> list[str]:
    return [*ns.exec_prefix(netns), sys.executable, "-m", "hil.cli", *args]


def _until(check: Callable[[], bool], timeout_s: float = WAIT_S) -> bool:
    end = time.monotonic() + timeout_s
    while not check():
        if time.monotonic() > end:
            return False
        time.sleep(0.05)
    return True


def _bcu_pids(group: str) -> list[int]:
    """Live `hil-bench bcu` processes on the group (a zombie's command line is empty: not matched)."""
    r = subprocess.run(["pgrep", "-f", f"hil.cli bcu .*{group}"], capture_output=True, text=True)
    return [int(p) for p in r.stdout.split()]


def _alive(pid: int) -> bool:
    """Running, not a zombie waiting for its reaper, and still a BCU (not a reused pid)."""
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False
    return b"hil.cli\0bcu" in cmdline


def _ppid(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])


def _netns_pids(netns: str) -> list[str]:
    return subprocess.run(["ip", "netns", "pids", netns], capture_output=True, text=True).stdout.split()


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait(30)


def test_a_sigkilled_bench_takes_its_spawned_bcu_with_it(netns, tmp_path):
    config, group = _bench_config(tmp_path)
    out = tmp_path / "killed"
    log = (tmp_path / "bench.log").open("w")
    bench = subprocess.Popen(
        _hil(netns, "run", "udds", "--config", str(config), "--out", str(out)),
        stdout=log,
        stderr=subprocess.STDOUT,
        cwd=ROOT,
    )
    listener = ns.call_inside(netns, lambda: open_bus(BusSettings("udp_multicast", group, BITRATE)))
    bcus: list[int] = []  # for the clean-up of a failed test
    try:
        # mid-run: the BCU it spawned (its child: `ip netns exec` execs the bench) answers its cycles
        assert _until(lambda: bool(_bcu_pids(group))), (tmp_path / "bench.log").read_text()
        bcus = _bcu_pids(group)
        (bcu,) = bcus
        assert _ppid(bcu) == bench.pid
        command_id = Codec().spec(COMMAND).frame_id
        assert _until(lambda: (m := listener.recv(0.5)) is not None and m.arbitration_id == command_id)
        assert bench.poll() is None
        os.kill(bench.pid, signal.SIGKILL)  # no halt(), no finally: only the kernel can tell the BCU
        bench.wait(30)
        assert _until(lambda: not _alive(bcu), 15.0), f"BCU pid {bcu} outlived its SIGKILLed bench"
        assert _until(lambda: not _netns_pids(netns), 15.0), _netns_pids(netns)
        assert _bcu_pids(group) == []
    finally:
        listener.shutdown()
        _stop(bench)
        log.close()
        for pid in bcus:  # a failed test leaves no BCU answering on the host
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
def test_a_bench_refuses_a_channel_where_a_bcu_already_answers(netns, tmp_path, clock):
    """The BCU a killed bench left: a lockstep one answers only the probe's sensor frames, a realtime
    one sends on its own; either makes the bench refuse before it starts its own BCU."""
    config, group = _bench_config(tmp_path)
    bcu_log = tmp_path / "left.log"
    mode = ["--lockstep"] if clock == "lockstep" else []
    with bcu_log.open("w") as f:
        left = subprocess.Popen(
            _hil(netns, "bcu", "--interface", "udp_multicast", "--channel", group, "--bitrate", str(BITRATE), *mode),
            stdout=f,
            stderr=subprocess.STDOUT,
            cwd=ROOT,
        )
    try:
        assert _until(lambda: "BCU up" in bcu_log.read_text()), bcu_log.read_text()
        out = tmp_path / "refused"
        r = subprocess.run(
            _hil(netns, "run", "udds", "--config", str(config), "--clock", clock, "--out", str(out)),
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=300,
        )
        assert r.returncode == 2, r.stdout + r.stderr
        (line,) = r.stderr.strip().splitlines()
        assert line.startswith("hil-bench: a BCU is already answering on udp_multicast channel " + group + " ")
        assert "Traceback" not in r.stderr
        assert not out.exists() and not out.with_name("refused.partial").exists()  # no record, not even a partial one
        assert _bcu_pids(group) == [left.pid]  # the bench started none of its own; the one there is left alone
    finally:
        left.send_signal(signal.SIGTERM)
        code = left.wait(30)
    assert code == 0, bcu_log.read_text()
    assert _until(lambda: not _netns_pids(netns), 15.0), _netns_pids(netns)


def test_a_bcu_whose_bench_is_already_gone_stops_at_once(tmp_path):
    """--parent-pid naming a process that is not its parent (its bench died during its start-up, before
    it could arm PR_SET_PDEATHSIG): it stops before serving, exit 0. A virtual bus: no network."""
    gone = subprocess.Popen(["true"])
    gone.wait()
    r = subprocess.run(
        [sys.executable, "-m", "hil.cli", "bcu", "--interface", "virtual", "--channel", f"orphan-{os.getpid()}"]
        + ["--lockstep", "--parent-pid", str(gone.pid)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"BCU: its bench (pid {gone.pid}) is gone: stopping" in r.stderr
    assert "BCU down: 0 cycles" in r.stderr


def test_a_bcu_waiting_for_go_opens_the_bus_only_then(netns, tmp_path):
    """--wait-for-go (how a bench starts its BCU during its channel check): the BCU starts up but opens no
    bus before a line comes on its stdin (a socket open before would queue the probes sent meanwhile, and
    it would answer them after), and answers each sensor frame after it; one whose stdin ends first exits 0
    without having opened the bus."""
    _, group = _bench_config(tmp_path)
    codec = Codec()
    port = ns.call_inside(
        netns, lambda: links.bench_port(BusSettings("udp_multicast", group, BITRATE), codec, timeout_cycles=5)
    )
    argv = _hil(netns, "bcu", "--interface", "udp_multicast", "--channel", group, "--bitrate", str(BITRATE))
    argv += ["--lockstep", "--wait-for-go"]

    def echoes(counter: Callable[[int], int], cycles: int) -> list[int]:
        """Each cycle a sensor frame with that alive counter; the echo of every BCU command that came."""
        got = []
        for k in range(cycles):
            port.send_fields("BENCH_Sensor", {"master_cylinder_bar": 0.0}, counter=counter(k))
            before = port.arrivals.get(COMMAND, 0)
            port.receive(0.0, timeout_s=0.1, until=COMMAND)
            if port.arrivals.get(COMMAND, 0) > before:
                got.append(
                    codec.decode(codec.spec(COMMAND).frame_id, bytes(port.last_arrival[COMMAND])).values["EchoCounter"]
                )
        return got

    try:
        bcu = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            time.sleep(3.0)  # its start-up (imports, calibration) is well over by now on a busy host
            assert bcu.poll() is None
            assert echoes(lambda k: 14, 30) == []  # before the go: 14 on every probe
            assert bcu.stdin is not None
            bcu.stdin.write("go\n")
            bcu.stdin.close()
            assert _until(lambda: bool(echoes(lambda k: k % 14, 3)))
            after = echoes(lambda k: k % 14, 20)
            assert len(after) >= 15 and 14 not in after, after  # each answer is to a frame sent after the go
        finally:
            bcu.send_signal(signal.SIGTERM)
            bcu.wait(30)
            out = bcu.stdout.read() if bcu.stdout else ""
        assert bcu.returncode == 0 and "BCU up" in out and "BCU down" in out, out

        never = subprocess.run(argv, input="", capture_output=True, text=True, timeout=120)
        assert never.returncode == 0 and "BCU up" not in never.stdout + never.stderr, never.stderr
    finally:
        port.close()
    assert _until(lambda: not _netns_pids(netns), 15.0), _netns_pids(netns)
