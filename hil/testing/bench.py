"""Scenario runs for tests: a bus per pytest worker, `hil-bench run` as a process, its record read back."""

from __future__ import annotations

import atexit
import itertools
import json
import os
import re
import signal
import subprocess
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import hil
from hil.config import IN_PROCESS_INTERFACES, ScenarioConfig
from hil.criteria import RunData
from hil.data import project_dir
from hil.errors import HilError
from hil.io.files.config import load_scenario
from hil.io.record.writer import SIGNALS_CSV, SUMMARY_JSON, read_signal_arrays
from hil.runtime.summary import judge
from hil.testing import netns

CONFIGS = project_dir("configs")
RUN_TIMEOUT_S = 3600.0  # a whole UDDS in lockstep takes minutes; a hung BCU is caught by the bench itself


class BenchError(HilError, RuntimeError):
    """A run could not be made: bad scenario, no bus, the CLI exited without a record."""


@dataclass(frozen=True)
class Options:
    interface: str | None = None
    channel: str | None = None
    bcu: str = "spawn"
    clock: str | None = None  # None: lockstep, realtime against an external BCU
    keep: str = "failed"
    records: Path | None = None


@dataclass
class Record:
    """A finished run: its directory, summary.json, signals.csv as numpy columns, and its verdict."""

    path: Path
    summary: dict[str, Any]
    signals: dict[str, np.ndarray]
    output: str = ""
    not_evaluated: list[str] = field(default_factory=list)  # compare criteria whose other run is missing

    @property
    def passed(self) -> bool:
        return self.summary.get("verdict") == "pass"

    @property
    def failures(self) -> list[str]:
        return list(self.summary.get("failed_checks") or [])


_sessions = itertools.count()


class Transport:
    """The bus of one pytest process: udp_multicast in a private namespace (made on first use, removed by
    close()), a bus named on the command line, or the embedded in-process bench as the fallback."""

    def __init__(self, opts: Options, worker: str, workdir: Callable[[], Path]) -> None:
        self.opts = opts
        self.worker = worker
        self.workdir = workdir
        index = int(m.group(1)) + 1 if (m := re.search(r"(\d+)$", worker)) else 0
        pid = os.getpid()
        # each worker its own namespace and, to be doubly sure, its own group and port
        # (a session counter too: a pytest run in-process inside another, as pytester does, is a second one)
        self.netns_name = f"hilp-{worker}-{pid}-{next(_sessions)}"
        self.group = f"239.75.{index % 256}.{pid % 254 + 1}"
        self.port = 43200 + index % 1000
        self.fallback_reason: str | None = None
        self.netns: str | None = None
        self._config: Path | None = None

    @property
    def wants_netns(self) -> bool:
        return self.opts.interface in (None, "udp_multicast")

    def describe(self) -> str:
        o = self.opts
        if o.interface in IN_PROCESS_INTERFACES:
            return f"the embedded bench ({o.interface} bus, BCU in-process)"
        if self.wants_netns:
            return f"bus udp_multicast in namespace {self.netns_name} (else the embedded bench), BCU {o.bcu}"
        return f"bus {o.interface} {o.channel or '(default channel)'}, BCU {o.bcu}"

    def config(self) -> Path:
        """The bench YAML for this process's runs; the namespace is made here, once."""
        if self._config is None:
            self._config = self._write_config()
        return self._config

    def prefix(self) -> list[str]:
        """Prepend to a bench's command line: the namespace, made first if this is the first run (a run
        before it would have been in the host's network, on a group and port another session may use)."""
        self.config()
        return netns.exec_prefix(self.netns) if self.netns else []

    def _write_config(self) -> Path:
        o = self.opts
        base = "udp_multicast"
        common: dict[str, Any] = {"interface": o.interface or "udp_multicast", "bitrate": 500000, "options": {}}
        bus: dict[str, Any] | None = common
        if o.interface in IN_PROCESS_INTERFACES:
            base, bus = "embedded", None
        elif self.wants_netns:
            reason = netns.unavailable_reason()
            if reason is None:
                try:
                    netns.create(self.netns_name)
                    self.netns = self.netns_name
                    atexit.register(self.close)  # in case pytest never gets to unconfigure
                except netns.NetnsError as e:
                    reason = str(e)
            if reason is not None:
                if os.environ.get("CI") == "true":
                    raise BenchError(
                        f"CI=true needs the cross-process bus (udp_multicast in a private network "
                        f"namespace), but: {reason}"
                    )
                self.fallback_reason = reason
                base, bus = "embedded", None
            else:
                bus = {**common, "channel": o.channel or self.group, "options": {"port": self.port}}
        else:
            bus = {**common, "channel": o.channel}
        data = yaml.safe_load((CONFIGS / "bench" / f"{base}.yaml").read_text(encoding="utf-8"))
        data["bus"] = bus
        if bus is not None:
            data["bcu"]["mode"] = o.bcu
        data["clock"] = o.clock or ("realtime" if o.bcu == "external" else "lockstep")
        path = self.workdir() / f"bench-{self.worker}.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
        return path

    def close(self) -> None:
        if self.netns:
            netns.delete(self.netns)
            self.netns = None


def _absolute(value: Any, base: Path) -> Any:
    return str((base / value).resolve()) if isinstance(value, str) and not Path(value).is_absolute() else value


def scenario_copy(src: Path, dest_dir: Path, changes: Mapping[str, Any]) -> Path:
    """src with `changes` applied, written into dest_dir; relative CSV and trace paths are resolved against
    src's directory so they still point where they did."""
    data = yaml.safe_load(src.read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise BenchError(f"{src}: expected a scenario mapping")
    data.update(changes)
    if isinstance(data.get("schedule"), str) and data["schedule"].endswith(".csv"):
        data["schedule"] = _absolute(data["schedule"], src.parent)
    if isinstance(data.get("driver"), dict):
        for key in ("replay", "dbc"):
            if key in data["driver"]:
                data["driver"][key] = _absolute(data["driver"][key], src.parent)
    dest_dir.mkdir(parents=True, exist_ok=True)
    path = dest_dir / f"{src.stem}-changed{src.suffix}"
    k = 1
    while path.exists():
        k += 1
        path = dest_dir / f"{src.stem}-changed{k}{src.suffix}"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def _run_cli(cmd: list[str], timeout: float) -> tuple[int, str]:
    """Run in a process group of its own, so a timeout or Ctrl-C also ends the BCU it spawned."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(
            [str(Path(hil.__file__).resolve().parents[1]), *filter(None, [os.environ.get("PYTHONPATH")])]
        ),
    }
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, start_new_session=True
    )
    try:
        out, _ = proc.communicate(timeout=timeout)
    except BaseException:
        os.killpg(proc.pid, signal.SIGTERM)  # the bench finishes its record and stops its BCU
        try:
            proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
        raise
    return proc.returncode, out


def free_dir(base: Path, name: str) -> Path:
    out, k = base / name, 1
    while out.exists() or out.with_name(out.name + ".partial").exists():
        k += 1
        out = base / f"{name}-{k}"
    return out


def run(
    transport: Transport,
    scenario_file: Path,
    scenario: ScenarioConfig,
    out: Path,
    runs: dict[str, RunData],
    reference: bool = True,
) -> Record:
    """One `hil-bench run`; compare criteria are judged against `runs` (this session's earlier runs by
    scenario name), and with `reference` this run is added to them (a run of a changed copy is not: it
    would stand in for the scenario it was made from)."""
    __tracebackhide__ = True  # for pytest: a BenchError shows its message, not these lines
    cmd = [
        *transport.prefix(),
        sys.executable,
        "-m",
        "hil.cli",
        "run",
        str(scenario_file.resolve()),
        "--config",
        str(transport.config()),
        "--out",
        str(out),
    ]
    try:
        code, output = _run_cli(cmd, RUN_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise BenchError(f"hil-bench run {scenario.name} did not finish in {RUN_TIMEOUT_S:g} s") from None
    if not (out / SUMMARY_JSON).exists():
        tail = "\n".join(output.strip().splitlines()[-15:])
        raise BenchError(f"hil-bench run {scenario.name} exited {code} without a record:\n{tail}")
    summary = json.loads((out / SUMMARY_JSON).read_text(encoding="utf-8"))
    record = Record(out, summary, read_signal_arrays(out / SIGNALS_CSV), output)
    if any(c.compare is not None for c in scenario.criteria):
        _judge_compares(record, scenario, runs)
    if reference:
        runs[scenario.name] = RunData(record.signals, record.summary)
    return record


def _judge_compares(record: Record, scenario: ScenarioConfig, runs: Mapping[str, RunData]) -> None:
    """The CLI leaves compare criteria unevaluated; with the other runs at hand, judge them and write
    the outcome back into summary.json."""
    results = judge(record.summary, scenario.criteria, record.signals, others=runs)
    record.not_evaluated = [r.message for r in results if r.passed is None]
    (record.path / SUMMARY_JSON).write_text(json.dumps(record.summary, indent=2) + "\n", encoding="utf-8")


def load(path: Path) -> ScenarioConfig:
    try:
        return load_scenario(path)
    except ValueError as e:  # ConfigError names the file and the key
        raise BenchError(str(e)) from None
