"""The daemon's control API end to end (docs/control.md): real `hil-bench daemon --control` processes on the
embedded bench, driven by the real client (hil.client) over HTTP, a Unix socket and a WebSocket; the
overrides on both plant paths in-process; the progress bar of `run` and `replay` on a terminal."""

from __future__ import annotations

import asyncio
import dataclasses
import fcntl
import json
import math
import os
import pty
import re
import signal
import stat
import struct
import subprocess
import sys
import termios
import textwrap
import threading
import time
import urllib.request
from pathlib import Path

import aiohttp
import pytest
import yaml

from hil.client import Bench, ControlError
from hil.io.record.schema import COLUMNS
from hil.io.record.writer import read_signals
from tests.conftest import _tier_unavailable
from tests.support import netns as ns

ROOT = Path(__file__).resolve().parents[2]
EMBEDDED = ROOT / "configs" / "bench" / "embedded.yaml"
START_TIMEOUT_S = 120.0  # imports, the compiled kernel's cache, the BCU's start-up, on a busy host


class Daemon:
    """`hil-bench daemon ARGS --control ...` as a process: its control URL and token from what it prints."""

    def __init__(self, out: Path, *args: str, netns: str | None = None, control: tuple[str, ...] = ()) -> None:
        self.out = out
        prefix = ns.exec_prefix(netns) if netns else []
        control = control or ("--control-bind", "127.0.0.1:0")
        self.proc = subprocess.Popen(
            [*prefix, sys.executable, "-m", "hil.cli", "daemon", "--config", str(EMBEDDED), "--out", str(out)]
            + list(args)
            + ["--control", *control],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        self.lines: list[str] = []
        self.errors: list[str] = []
        self._got = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()
        threading.Thread(target=lambda: self.errors.extend(self.proc.stderr), daemon=True).start()  # type: ignore[arg-type]
        if not self._got.wait(START_TIMEOUT_S):
            self.proc.kill()
            raise AssertionError(f"no control line from the daemon:\n{''.join(self.lines)}{''.join(self.errors)}")
        m = re.search(r"hil-bench control: (\S+) token (\S+)", "".join(self.lines))
        assert m, self.lines
        self.url, self.token = m[1], m[2]

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line)
            if line.startswith("hil-bench control:"):
                self._got.set()
        self._got.set()

    @property
    def record(self) -> Path:
        """Where the record is while the daemon runs."""
        return self.out.with_name(self.out.name + ".partial")

    def client(self, token: str | None = "") -> Bench:
        return Bench.connect(self.url, self.token if token == "" else token)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        code = self.proc.wait(60)
        time.sleep(0.1)  # the reader threads take the last lines
        return code

    def output(self) -> str:
        return "".join(self.lines) + "".join(self.errors)


def until(check, timeout_s: float = 30.0, every_s: float = 0.05):
    """Poll check() until it gives something true (returned) or the time is up (AssertionError)."""
    end = time.monotonic() + timeout_s
    while True:
        got = check()
        if got:
            return got
        if time.monotonic() > end:
            raise AssertionError(f"not within {timeout_s:g} s: {check}")
        time.sleep(every_s)


def raw(url: str, method: str, path: str, body: bytes | None = None, token: str | None = None) -> tuple[int, dict]:
    """A request by urllib (no hil.client): status and JSON answer."""
    req = urllib.request.Request(url.rstrip("/") + path, data=body, method=method)
    req.add_header("Content-Type", "application/json")
    if token is not None:
        req.add_header("Authorization", f"Bearer {token}")
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def log_lines(record: Path) -> list[dict]:
    return [json.loads(line) for line in (record / "control.jsonl").read_text().splitlines()]


# -- one idle daemon for the API's tests ----------------------------------------------------------------


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    d = Daemon(tmp_path_factory.mktemp("control") / "daemon")
    with d.client() as b:
        until(lambda: b.status()["bcu"]["healthy"], START_TIMEOUT_S)
    yield d
    code = d.stop()
    assert code == 0, d.output()


def test_status_and_variables_name_every_recorded_signal_and_the_inputs(daemon):
    with daemon.client() as b:
        s = b.status()
        v = b.variables()
    assert s["clock"] == "realtime" and s["phase"] == "idle" and s["control"]["live_updates_hz"] >= 10
    assert s["control"]["token_id"] and daemon.token not in json.dumps(s)
    read = {r["name"]: r for r in v["read"]}
    assert set(COLUMNS) <= read.keys() and read["front_bar"]["unit"] == "bar"
    write = {w["name"]: w for w in v["write"]}
    assert set(write) == {"accelerator", "brake_force_n", "brake_pressure_bar", "grade_pct", "soc_pct", "regen_enable"}
    assert write["grade_pct"]["min"] == -30 and write["grade_pct"]["max"] == 30 and write["grade_pct"]["unit"] == "%"
    assert write["soc_pct"]["held"] is False and write["regen_enable"]["boolean"] is True


def test_a_write_without_the_token_is_refused_and_changes_nothing(daemon):
    before = raw(daemon.url, "GET", "/api/read?names=grade_pct")[1]["values"]["grade_pct"]
    body = json.dumps({"variable": "grade_pct", "value": 7}).encode()
    for token in (None, "not-the-token"):
        status, answer = raw(daemon.url, "POST", "/api/write", body, token)
        assert status == 401 and "token" in answer["error"]
    with Bench.connect(daemon.url, token=None) as b:
        with pytest.raises(ControlError) as e:
            b.write("grade_pct", 7)
        assert e.value.status == 401
        assert b.read("grade_pct")["grade_pct"] == before  # reads need no token
    refused = [e for e in log_lines(daemon.record) if e.get("status") == 401]
    assert len(refused) >= 3 and all(e["token_id"] is None and e["source"].startswith("127.0.0.1:") for e in refused)


def test_bad_requests_get_a_clear_4xx_and_change_nothing(daemon):
    t = daemon.token
    cases = [
        ("POST", "/api/write", {"variable": "no_such", "value": 1}, 404, "no such writable variable"),
        ("POST", "/api/write", {"variable": "speed_kmh", "value": 1}, 400, "a recorded signal, not an input"),
        ("POST", "/api/write", {"variable": "grade_pct", "value": 31}, 400, "outside -30..30 %"),
        ("POST", "/api/write", {"variable": "grade_pct", "value": "5"}, 400, "expected a number"),
        ("POST", "/api/write", {"variable": "regen_enable", "value": 0.5}, 400, "expected 0 or 1"),
        ("POST", "/api/write", {"values": {"brake_force_n": 10, "brake_pressure_bar": 5}}, 400, "one brake"),
        ("POST", "/api/write", {"values": {"grade_pct": 3, "accelerator": 2}}, 400, "accelerator"),
        ("POST", "/api/write", {"variable": "grade_pct"}, 400, "expected {variable"),
        ("POST", "/api/release", {"variable": "soc_pct"}, 400, "nothing to release"),
        ("POST", "/api/stimuli", {"variable": "grade_pct", "kind": "square"}, 400, "kind"),
        (
            "POST",
            "/api/stimuli",
            {"variable": "grade_pct", "kind": "ramp", "from": 0, "to": 40, "ramp_s": 1},
            400,
            "outside",
        ),
        ("POST", "/api/captures", {"variables": ["no_such"]}, 404, "no such variable"),
        ("POST", "/api/captures", {"variables": ["speed_kmh"], "trigger": "speed_kmh >> 3"}, 400, "trigger"),
        ("POST", "/api/faults", {"target": "pressure_sensor", "kind": "melted"}, 400, "kind"),
        ("POST", "/api/faults", {"target": "pressure_sensor", "kind": "offset", "bar": 5, "at_s": 3}, 400, "at_s"),
        ("POST", "/api/faults", {"target": "bcu", "kind": "kill"}, 409, "needs a BCU process of its own"),
        ("POST", "/api/scenario/start", {"scenario": "no_such_scenario"}, 404, "no_such_scenario"),
        ("POST", "/api/scenario/start", {"scenario": "paper"}, 409, "blending"),
        ("POST", "/api/scenario/stop", {}, 409, "no scenario is running"),
        ("DELETE", "/api/faults/99", None, 404, "not active"),
        ("DELETE", "/api/stimuli/99", None, 404, "not running"),
        ("GET", "/api/captures/99", None, 404, "there is none"),
        ("GET", "/api/read?names=no_such", None, 404, "no such variable"),
        ("GET", "/api/nothing_here", None, 404, "no such endpoint"),
        ("PUT", "/api/write", {}, 405, ""),
    ]
    with daemon.client() as b:
        before = b.status()
        for method, path, body, status, text in cases:
            data = None if body is None else json.dumps(body).encode()
            got, answer = raw(daemon.url, method, path, data, t)
            assert (got, text in answer.get("error", "")) == (status, True), (method, path, body, got, answer)
        for data in (b"{not json", b"[1, 2]", b'"a string"'):
            got, answer = raw(daemon.url, "POST", "/api/write", data, t)
            assert got == 400 and ("not JSON" in answer["error"] or "JSON object" in answer["error"]), answer
        after = b.status()
    for key in ("overrides", "stimuli", "faults", "captures", "scenario", "plant"):
        assert after[key] == before[key], key
    assert after["plant"] == "compiled"  # nothing was injected: the bench still steps the compiled plant


def test_writes_take_effect_at_a_cycle_and_release_gives_them_back(daemon):
    with daemon.client() as b:
        t = b.write("grade_pct", 5)
        assert b.read("grade_pct")["grade_pct"] == pytest.approx(5.0)
        assert b.status()["overrides"] == {"grade_pct": 5.0}
        b.write("soc_pct", 70)
        assert b.read("soc_pct")["soc_pct"] == pytest.approx(70.0, abs=0.05)
        b.write(regen_enable=False, brake_pressure_bar=12)
        until(lambda: b.read("master_cylinder_bar")["master_cylinder_bar"] > 11)
        assert b.read("regen_enable")["regen_enable"] == 0.0
        b.release()
        assert b.status()["overrides"] == {}
        assert b.read("grade_pct")["grade_pct"] == 0.0 and b.read("regen_enable")["regen_enable"] == 1.0
        until(lambda: b.read("master_cylinder_bar")["master_cylinder_bar"] < 1)
    entries = [e for e in log_lines(daemon.record) if e.get("request") == "POST /api/write" and e["status"] == 200]
    first = next(e for e in entries if e["body"] == {"values": {"grade_pct": 5}})
    assert first["t_s"] == t and first["token_id"] and first["source"].startswith("127.0.0.1:")
    assert first["result"]["values"] == {"grade_pct": 5.0}


def test_a_ramp_on_the_brake_is_captured_around_its_trigger_into_the_record(daemon):
    with daemon.client() as b:
        armed = b.capture(
            ["master_cylinder_bar", "front_bar"], trigger="master_cylinder_bar > 10", pre_s=0.3, post_s=1.0, wait=False
        )
        sid = b.stimulus("brake_pressure_bar", "ramp", **{"from": 0, "to": 25, "ramp_s": 1.0})
        cap = b.wait_capture(armed.id, 60)
        assert b.status()["stimuli"] == []  # a ramp ends at its top, and holds it
        assert b.status()["overrides"] == {"brake_pressure_bar": 25.0}
        with pytest.raises(ControlError):
            b.stop_stimulus(sid)  # it has ended
        b.release("brake_pressure_bar")
    assert (
        cap.state == "done"
        and cap.trigger == "master_cylinder_bar > 10"
        and cap.file == f"captures/capture_{cap.id}.csv"
    )
    t, p = cap.t_s, cap["master_cylinder_bar"]
    assert cap.trigger_s is not None
    before = [x for tt, x in zip(t, p) if tt < cap.trigger_s]
    after = [x for tt, x in zip(t, p) if tt >= cap.trigger_s]
    assert 25 <= len(before) <= 31 and all(x <= 10 for x in before)  # 0.3 s of 10 ms cycles before it
    assert after[0] > 10 and len(after) >= 100 and max(after) > 20  # the ramp went on to 25 bar
    assert t == sorted(t) and len(set(t)) == len(t)
    csv = (daemon.record / cap.file).read_text().splitlines()
    assert csv[0] == "t_s,master_cylinder_bar,front_bar" and len(csv) == len(t) + 1
    logged = [e for e in log_lines(daemon.record) if e.get("event") == "capture" and e["id"] == cap.id]
    assert logged and logged[0]["state"] == "done" and logged[0]["trigger_s"] == cap.trigger_s


def test_a_sine_and_a_table_stimulus(daemon):
    with daemon.client() as b:
        sid = b.stimulus("grade_pct", "sine", offset=2, amplitude=3, frequency_hz=1)
        seen = {round(b.read("grade_pct")["grade_pct"], 1) for _ in range(30) if time.sleep(0.03) is None}
        assert len(seen) > 5 and min(seen) >= -1.0 - 1e-6 and max(seen) <= 5.0 + 1e-6
        b.stop_stimulus(sid)
        b.stimulus("accelerator", "table", points=[[0, 0.0], [0.5, 0.1]], interpolation="hold", then="release")
        until(lambda: b.status()["stimuli"] == [] and "accelerator" not in b.status()["overrides"], 10)
        b.release()


def test_a_fault_injected_through_the_api_and_cleared(daemon):
    with daemon.client() as b:
        fid = b.inject_fault("pressure_sensor", "open_circuit")
        status = b.status()
        assert [f["name"] for f in status["faults"]] == ["pressure_sensor.open_circuit"]
        assert status["plant"] == "reference"  # a fault's model lives in the reference steps
        until(lambda: b.read("sensor_bar")["sensor_bar"] is None)  # not available on the bus: NaN, null in JSON
        with pytest.raises(ControlError) as e:
            b.inject_fault("pressure_sensor", "offset", bar=2.0)
        assert e.value.status == 409 and "overlaps" in e.value.message
        assert b.clear_fault(fid) == [fid]
        until(lambda: b.read("sensor_bar")["sensor_bar"] is not None)
        assert b.status()["faults"] == []
        b.inject_fault("can", "drop", for_s=0.3, message="BCU_BrakeCmd")
        until(lambda: b.status()["faults"] == [], 10)  # it ends by itself


def test_a_scenario_started_and_stopped_through_the_api(daemon):
    with daemon.client() as b:
        started = b.start_scenario("udds", duration_s=40)
        assert started["scenario"] == "udds" and started["end_s"] - started["start_s"] == pytest.approx(40)
        assert b.status()["scenario"]["name"] == "udds"
        with pytest.raises(ControlError) as e:
            b.start_scenario("udds")
        assert e.value.status == 409
        until(lambda: b.read("speed_kmh")["speed_kmh"] > 3.0, 60)  # UDDS pulls away after 20 s at rest
        assert b.read("target_speed_kmh")["target_speed_kmh"] > 0
        stopped = b.stop_scenario()["scenario"]
        assert stopped["name"] == "udds" and stopped["interrupted"] is True and stopped["distance_km"] > 0
        s = b.status()
        assert s["scenario"] is None and s["last_scenario"]["name"] == "udds"
        until(lambda: b.read("speed_kmh")["speed_kmh"] < 0.5, 60)  # brought to rest
    ends = [e for e in log_lines(daemon.record) if e.get("event") == "scenario_end"]
    assert ends and ends[-1]["name"] == "udds" and ends[-1]["interrupted"] is True


def test_the_websocket_pushes_the_live_values(daemon):
    async def take(n: int) -> list[dict]:
        async with aiohttp.ClientSession() as s, s.ws_connect(daemon.url.rstrip("/") + "/ws") as ws:
            return [json.loads((await ws.receive(timeout=10)).data) for _ in range(n)]

    got = asyncio.run(take(12))
    assert all(m["v"]["speed_kmh"] is not None and "front_bar" in m["v"] for m in got)
    assert [m["seq"] for m in got] == sorted(m["seq"] for m in got) and got[-1]["t_s"] > got[0]["t_s"]
    assert got[-1]["can"]["tx_per_s"] and got[-1]["can"]["rx_per_s"] and got[0]["updates_hz"] >= 10


def test_the_live_view_ships_everything_it_uses(daemon):
    page = urllib.request.urlopen(daemon.url, timeout=10).read().decode()
    assert "/static/live.js" in page and "/static/live.css" in page
    for name in ("live.js", "live.css"):
        text = urllib.request.urlopen(daemon.url + "static/" + name, timeout=10).read().decode()
        assert not re.search(r"https?://", text), name  # no CDN: nothing fetched from elsewhere
    assert not re.search(r"https?://", page)
    req = urllib.request.Request(daemon.url + "api/status", headers={"Host": "evil.example:80"})
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(req, timeout=10)
    assert e.value.code == 403  # a loopback bind answers to its own name only (DNS rebinding)


def test_the_pytest_plugin_runs_tests_against_the_running_daemon(daemon, tmp_path):
    (tmp_path / "test_rig.py").write_text(
        textwrap.dedent(
            """
            def test_grade_on_the_running_bench(hil_daemon):
                hil_daemon.write("grade_pct", -2)
                assert hil_daemon.read("grade_pct")["grade_pct"] == -2
                hil_daemon.release("grade_pct")
            """
        )
    )
    base = [
        sys.executable,
        "-m",
        "pytest",
        "-q",
        "-n",
        "0",
        "-p",
        "no:cacheprovider",
        str(tmp_path),
        "--rootdir",
        str(tmp_path),
    ]
    r = subprocess.run(
        [*base, "--hil-daemon", daemon.url, "--hil-daemon-token", f"@{daemon.record / 'control_token'}"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert r.returncode == 0 and "1 passed" in r.stdout, r.stdout + r.stderr
    r = subprocess.run(base + ["-rs"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0 and "1 skipped" in r.stdout and "--hil-daemon" in r.stdout, r.stdout + r.stderr


def test_the_token_is_in_the_record_with_mode_0600_and_the_log_names_every_write(daemon):
    token_file = daemon.record / "control_token"
    assert stat.S_IMODE(token_file.stat().st_mode) == 0o600
    assert token_file.read_text().strip() == daemon.token
    entries = log_lines(daemon.record)
    assert entries[0]["event"] == "listening" and entries[0]["url"] == daemon.url
    writes = [e for e in entries if "request" in e]
    assert writes and all(
        {"wall", "t_s", "source", "token_id", "request", "body", "status"} <= e.keys() for e in writes
    )
    assert daemon.token not in (daemon.record / "control.jsonl").read_text()


# -- daemons of their own ---------------------------------------------------------------------------------


def test_a_unix_socket_is_0600_and_served(tmp_path):
    path = tmp_path / "ctl.sock"
    d = Daemon(tmp_path / "unix", control=("--control-socket", str(path)))
    try:
        assert d.url == f"unix:{path}" and stat.S_IMODE(path.lstat().st_mode) == 0o600
        with d.client() as b:
            until(lambda: b.status()["bcu"]["healthy"], START_TIMEOUT_S)
            b.write("grade_pct", 3)
            assert b.read("grade_pct")["grade_pct"] == pytest.approx(3)
        assert [e["source"] for e in log_lines(d.record) if "request" in e] == ["unix"]
    finally:
        assert d.stop() == 0, d.output()
    assert not path.exists()  # removed on the way out
    assert (tmp_path / "unix" / "control.jsonl").is_file()


def test_binding_beyond_loopback_needs_an_explicit_option(tmp_path):
    def daemon(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "hil.cli", "daemon", "--config", str(EMBEDDED), "--out", str(tmp_path / "x"), *args],
            capture_output=True,
            text=True,
            timeout=300,
            cwd=ROOT,
        )

    r = daemon("--control", "--control-bind", "0.0.0.0:0")
    assert r.returncode == 2 and "not a loopback address" in r.stderr and "--allow-remote" in r.stderr, r.stderr
    for args, text in (
        (("--control-bind", "127.0.0.1:0"), "needs --control"),
        (("--control", "--control-bind", "127.0.0.1"), "expected HOST:PORT"),
        (("--control", "--control-bind", "bench.example:80"), "not an IP address"),
    ):
        r = daemon(*args)
        assert r.returncode == 2 and text in r.stderr, (args, r.stderr)
    assert not (tmp_path / "x").exists() and not (tmp_path / "x.partial").exists()  # refused before any record


def test_allow_remote_binds_beyond_loopback_with_a_warning(netns, tmp_path):
    """In a private network namespace: the wildcard address there reaches no one but this test."""
    d = Daemon(tmp_path / "remote", netns=netns, control=("--control-bind", "0.0.0.0:0", "--allow-remote"))
    try:
        until(lambda: any("warning" in line for line in d.errors), 30)
        warning = next(line for line in d.errors if "warning" in line)
        assert "beyond this host" in warning and "token" in warning and d.url.startswith("http://0.0.0.0:")
    finally:
        assert d.stop() == 0, d.output()


# -- under load --------------------------------------------------------------------------------------------

LOAD_S = 10.0  # each realtime run's length, loaded and not
LOAD_HZ = 100.0  # the client: a read every 10 ms
# Four runs, unloaded, loaded, loaded, unloaded (ABBA: a drift of the host's load over the minute they take
# cancels), under SCHED_FIFO (the loop's thread before the host's other processes, as on a rig). The margin
# is 1 % of the loaded runs' steps (200 of 20000). An overrun is a step that ended after the next one's
# deadline, by however little; the loop catches up. On the 2-core shared hosts this is developed on, beside
# other agents' benchmarks (load average 5 to 13), two unloaded 10 s runs overran 8 to 90 steps together and
# two loaded ones 40 to 185: the server's thread takes the GIL from the loop's for a few tens of us at a time
# (its switch interval, 20 us), and now and then for longer. A server that held the loop up (the GIL kept for
# a request's whole handling, or a thread preempted while holding it) shows well above: with the server's
# thread at normal priority (preempted by the host's other processes while it held the GIL) two loaded runs
# overran 129 and 496 times beside 39 and 14 unloaded, lateness p99 1.3 and 13 ms. The host's disk writes
# stall any loop, ours or not: a minimal sleeping loop at SCHED_FIFO overran 51 and 69 times in 10 s beside a
# `dd conv=fsync` loop and never without; a CI run's loaded pair once overran 721 times beside 69. Such a
# burst falls into one round of four runs; a server that holds the loop up does so in every round: up to
# ROUNDS rounds are run, and the first within the margin passes.
MARGIN_STEPS_FRACTION = 0.01
ROUNDS = 3


def _fifo_bench(tmp_path: Path) -> Path:
    data = yaml.safe_load(EMBEDDED.read_text())
    data["realtime"]["sched_fifo_priority"] = 50
    path = tmp_path / "fifo.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _timed_run(tmp_path: Path, name: str, bench: Path, scenario: Path, load: bool) -> tuple[dict, int, int]:
    out = tmp_path / name
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hil.cli",
            "daemon",
            "--config",
            str(bench),
            "--scenario",
            str(scenario),
            "--out",
            str(out),
            "--control",
            "--control-bind",
            "127.0.0.1:0",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        cwd=ROOT,
    )
    assert proc.stdout is not None
    url = token = None
    for line in proc.stdout:
        m = re.match(r"hil-bench control: (\S+) token (\S+)", line)
        if m:
            url, token = m[1], m[2]
            break
    assert url is not None
    reads = errors = 0
    if load:
        with Bench(url, token) as b:
            next_t = time.monotonic()
            while proc.poll() is None:
                try:
                    b.read("speed_kmh", "front_bar", "master_cylinder_bar")
                    reads += 1
                except ControlError:
                    errors += 1  # before the first cycle (503), or the daemon ending
                next_t += 1.0 / LOAD_HZ
                time.sleep(max(0.0, next_t - time.monotonic()))
    proc.stdout.read()
    assert proc.wait(120) in (0, 1)  # the scenario's verdict is not the subject here (its timing is)
    return json.loads((out / "timing.json").read_text()), reads, errors


def test_a_client_reading_at_100_hz_does_not_make_the_loop_overrun(tmp_path):
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError) as e:
        _tier_unavailable(f"SCHED_FIFO is not permitted here ({e}): without it the host's load decides the overruns")
    bench = _fifo_bench(tmp_path)
    data = yaml.safe_load((ROOT / "configs" / "scenarios" / "udds.yaml").read_text())
    data.update(name="udds_load", duration_s=LOAD_S, max_speed_error_kmh=10.0)
    scenario = tmp_path / "udds_load.yaml"
    scenario.write_text(yaml.safe_dump(data))
    rounds = []
    for r in range(ROUNDS):
        runs = [
            _timed_run(tmp_path, f"round{r}-run{k}", bench, scenario, load)
            for k, load in enumerate((False, True, True, False))
        ]
        quiet = [runs[0][0], runs[3][0]]
        loaded = [runs[1][0], runs[2][0]]
        reads = runs[1][1] + runs[2][1]
        margin = int(MARGIN_STEPS_FRACTION * sum(t["steps"] for t in loaded))
        print(
            f"round {r}: overruns in {LOAD_S:g} s realtime runs: unloaded {[t['overruns'] for t in quiet]} "
            f"(lateness p99 {[t['lateness_p99_us'] for t in quiet]} us), with a client reading at {LOAD_HZ:g} Hz "
            f"{[t['overruns'] for t in loaded]} (p99 {[t['lateness_p99_us'] for t in loaded]} us; {reads} reads); "
            f"margin {margin}"
        )
        assert all(t["steps"] == int(LOAD_S * 1000) for t in quiet + loaded)
        assert reads > 0.5 * 2 * LOAD_S * LOAD_HZ  # the load was there (a slow host sends fewer, never none)
        rounds.append((sum(t["overruns"] for t in loaded), sum(t["overruns"] for t in quiet) + margin))
        if rounds[-1][0] <= rounds[-1][1]:
            break
    assert rounds[-1][0] <= rounds[-1][1], f"loaded overruns above unloaded + margin in every round: {rounds}"


# -- the overrides on both plant paths, in-process -----------------------------------------------------------


class Script:
    """A session attachment that hands the loop's side (LiveBench) commands before the run starts: they
    apply at the first cycle, as an API client's would."""

    def __init__(self, commands: list[tuple[str, dict]]) -> None:
        self.commands = commands
        self.replies: list = []

    def attach(self, run) -> None:
        from hil.control.live import Command, LiveBench
        from hil.control.variables import writables

        self.live = LiveBench(run, writables(run.core.vehicle))
        run.core.cycle_hooks.append(self.live.hook)
        for op, args in self.commands:
            self.live.submit(Command(op, args, self.replies.append, math.inf))

    def detach(self) -> None:
        self.live.close()


def test_overrides_and_stimuli_act_the_same_on_the_compiled_and_the_reference_plant(tmp_path):
    from hil.control import stimuli
    from hil.control.variables import writables
    from hil.io.files.config import load_bench, load_vehicle
    from hil.runtime import session
    from hil.runtime.plan import load_scenario_ref

    car = load_vehicle("yeo2002_10kw")
    table = writables(car)
    brake = stimuli.parse(
        {
            "kind": "table",
            "points": [[0, 0.0], [40, 0.0], [40.01, 20.0], [44, 20.0], [44.01, 0.0]],
            "interpolation": "hold",
            "then": "release",
        },
        table["brake_pressure_bar"],
    )
    regen = stimuli.parse({"kind": "step", "at_s": 45.0, "value": 0, "duration_s": 50.0}, table["regen_enable"])
    scenario, where = load_scenario_ref("paper")
    scenario = dataclasses.replace(scenario, duration_s=60.0, criteria=())
    records = {}
    for plant in ("compiled", "reference"):
        bench = dataclasses.replace(load_bench(EMBEDDED), plant=plant)
        script = Script(
            [
                ("write", {"values": {"grade_pct": 1.5}}),
                ("stimulus", {"id": 1, "stimulus": brake}),
                ("stimulus", {"id": 2, "stimulus": regen}),
            ]
        )
        s = session.run(bench, scenario, tmp_path / plant, where, attachments=[script])
        assert s["plant"] == plant and all(isinstance(r, dict) for r in script.replies), script.replies
        records[plant] = read_signals(tmp_path / plant / "signals.csv")
    assert (tmp_path / "compiled" / "signals.csv").read_bytes() == (tmp_path / "reference" / "signals.csv").read_bytes()
    sig = records["compiled"]
    at = {round(t, 2): k for k, t in enumerate(sig["t_s"])}
    assert sig["master_cylinder_bar"][at[42.0]] == pytest.approx(20.0, abs=0.5)  # the held pressure
    assert sig["master_cylinder_bar"][at[39.0]] < 0.5  # before it, the trace's 0 bar: the driver's brake is out
    after = [k for k, t in enumerate(sig["t_s"]) if t > 45.05]
    assert after and all(sig["regen_request_nm"][k] == 0.0 and sig["valve_active"][k] == 0.0 for k in after)


def test_a_delayed_schedule_looks_up_alike_in_the_kernel_and_in_python():
    import numpy as np

    from hil.io.files.schedule import load_schedule
    from hil.runtime import compiled as cc
    from hil.runtime.bench import DelayedSchedule

    base = load_schedule("udds")
    d = DelayedSchedule.of(base, 123.45)
    d.prepare()
    a = d._kernel[0]
    for t in np.arange(0.0, 123.45 + base.duration_s + 5.0, 0.0371):
        assert cc.speed_at(a, t) == d.speed_at(t) == base.speed_at(t - 123.45)
        assert cc.accel_at(a, t) == pytest.approx(d.accel_at(t), abs=1e-9) or abs(((t - 123.45) * 20) % 1) < 1e-6
    assert d.speed_at(100.0) == base.speed_mps[0] and d.accel_at(100.0) == 0.0


# -- the progress bar -----------------------------------------------------------------------------------------


def _on_a_terminal(args: list[str]) -> tuple[int, str]:
    """hil-bench ARGS with stderr a pseudo-terminal; its exit code and what the terminal showed."""
    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))  # a terminal of 120 columns
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil.cli", *args], stdout=subprocess.DEVNULL, stderr=follower, cwd=ROOT
    )
    os.close(follower)
    shown = b""
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # the other side closed: the process ended
            break
        if not chunk:
            break
        shown += chunk
    os.close(leader)
    return proc.wait(120), shown.decode("utf-8", "replace")


@pytest.fixture(scope="module")
def short(tmp_path_factory) -> Path:
    data = yaml.safe_load((ROOT / "configs" / "scenarios" / "paper.yaml").read_text())
    data.update(name="paper_short", duration_s=30.0)
    path = tmp_path_factory.mktemp("progress") / "paper_short.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_run_shows_progress_on_a_terminal_and_nothing_in_a_pipe(short, tmp_path):
    args = ["run", str(short), "--config", str(EMBEDDED)]
    code, shown = _on_a_terminal([*args, "--out", str(tmp_path / "tty")])
    assert code == 0, shown
    assert "paper_short:" in shown and "/30 s simulated" in shown and "x real time" in shown, shown
    piped = subprocess.run(
        [sys.executable, "-m", "hil.cli", *args, "--out", str(tmp_path / "pipe")],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert piped.returncode == 0 and "simulated" not in piped.stderr and "simulated" not in piped.stdout


def test_replay_shows_progress_on_a_terminal(tmp_path):
    # 2 s of trace run in a few tens of ms, before the bar's first update: the factor comes with its last one
    trace = ROOT / "configs" / "scenarios" / "traces" / "paper_30kw_pedals.csv"
    code, shown = _on_a_terminal(
        ["replay", str(trace), "--config", str(EMBEDDED), "--end", "2", "--out", str(tmp_path / "replay")]
    )
    assert code in (0, 1), shown  # the trace's own driver against the 10 kW car: its verdict is not the point
    assert "2/2 s simulated" in shown and "x real time" in shown, shown
