"""The hil-bench pytest plugin: bus options, a `bench` fixture, scenario YAML files as tests (PYTEST_DONT_REWRITE)."""

from __future__ import annotations

import fnmatch
import os
import re
import shutil
import sys
from collections.abc import Generator, Iterator
from pathlib import Path
from typing import Any

import pytest

from hil.config import ScenarioConfig
from hil.criteria import RunData
from hil.runtime.plan import scenario_path
from hil.testing.bench import BenchError, Options, Record, Transport, free_dir, load, run, scenario_copy

__all__ = ["Bench", "BenchError", "Record", "ScenarioItem"]

ENTRY_POINT = "hil_bench"  # [project.entry-points.pytest11] hil_bench = "hil.pytest_plugin"
EMBEDDED = "the embedded in-process bench (python-can virtual bus, BCU in-process)"


class _State:
    """Per pytest process (xdist worker): the options, the bus, and the runs of this session by scenario name."""

    def __init__(self, config: pytest.Config, opts: Options) -> None:
        self.opts = opts
        worker = os.environ.get("PYTEST_XDIST_WORKER") or getattr(config, "workerinput", {}).get("workerid") or "main"
        self.transport = Transport(opts, worker, lambda: _tmp_factory(config).mktemp("hil-bench"))
        self.runs: dict[str, RunData] = {}
        self.worker_fallbacks: set[str] = set()  # reported by xdist workers, on the controller

    def run(
        self, node: pytest.Item, src: Path, scenario: ScenarioConfig | None, tmp: Path, changes: dict[str, Any]
    ) -> Record:
        __tracebackhide__ = True  # a failed run shows the test's line and the message, not plugin frames
        path = scenario_copy(src, tmp, changes) if changes else src
        if scenario is None or changes:
            scenario = load(path)
        base = self.opts.records / _safe(node.nodeid) if self.opts.records else tmp
        base.mkdir(parents=True, exist_ok=True)
        out = free_dir(base, _safe(scenario.name))
        node.stash.setdefault(_RECORDS, []).append(out)  # before the run: a half-made record is kept too
        return run(self.transport, path, scenario, out, self.runs, reference=not changes)


_STATE = pytest.StashKey[_State]()
_RECORDS = pytest.StashKey[list[Path]]()
_FAILED = pytest.StashKey[bool]()


def _safe(name: str) -> str:
    return re.sub(r"[^\w.-]+", "_", name).strip("_")[:80] or "run"


def _tmp_factory(config: pytest.Config) -> pytest.TempPathFactory:
    factory = getattr(config, "_tmp_path_factory", None)  # the one behind tmp_path: same base directory
    return factory or pytest.TempPathFactory.from_config(config, _ispytest=True)


# ------------------------------------------------------------------------------------ options, set-up


def pytest_addhooks(pluginmanager: pytest.PytestPluginManager) -> None:
    """Called as this module is registered: block its other name, so that loading it both as the entry
    point and with -p / pytest_plugins registers it once (pluggy refuses one module under two names)."""
    name = pluginmanager.get_name(sys.modules[__name__])
    for alias in (ENTRY_POINT, __name__):
        if alias != name and pluginmanager.get_plugin(alias) is None:
            pluginmanager.set_blocked(alias)


def pytest_addoption(parser: pytest.Parser) -> None:
    g = parser.getgroup("hil-bench", "hil-bench scenario runs")
    g.addoption(
        "--hil-interface",
        metavar="I",
        help="python-can interface of the bus to run on, e.g. socketcan "
        "(default: udp_multicast in a private network namespace per worker; virtual: the embedded bench)",
    )
    g.addoption("--hil-channel", metavar="C", help="channel of that bus, e.g. can0 (interface default: socketcan)")
    g.addoption(
        "--hil-bcu",
        choices=("spawn", "external"),
        default="spawn",
        help="spawn: our SIL BCU `hil-bench bcu` as its own process; external: a real BCU already "
        "on the bus (default: %(default)s)",
    )
    g.addoption(
        "--hil-clock",
        choices=("lockstep", "realtime"),
        help="bench clock (default: lockstep; realtime with --hil-bcu external, whose BCU runs on its own 10 ms timer)",
    )
    g.addoption(
        "--hil-keep",
        choices=("failed", "all", "none"),
        default="failed",
        help="run records kept after each test (default: %(default)s)",
    )
    g.addoption(
        "--hil-records", metavar="DIR", help="where records go, DIR/<test>/<scenario> (default: the test's tmp_path)"
    )
    g.addoption(
        "--hil-daemon",
        metavar="URL",
        help="a bench already up (`hil-bench daemon --control`, e.g. on a rig with a real BCU): the hil_daemon "
        "fixture connects to its control API at URL (http://HOST:PORT or unix:PATH)",
    )
    g.addoption(
        "--hil-daemon-token",
        metavar="TOKEN",
        help="the daemon's control token, or @FILE to read it (its record's control_token); default: the "
        "environment's HIL_CONTROL_TOKEN (without one, tests can only read)",
    )
    parser.addini(
        "hil_scenarios",
        type="linelist",
        default=[],
        help="globs of scenario YAML files collected as tests, e.g. scenarios/*.yaml "
        "(scenario_*.yaml files are always collected)",
    )


def pytest_configure(config: pytest.Config) -> None:
    o = config.option
    interface = o.hil_interface or ("socketcan" if o.hil_channel else None)
    if o.hil_bcu == "external" and interface in (None, "udp_multicast", "virtual"):
        raise pytest.UsageError(
            "--hil-bcu external needs --hil-interface and --hil-channel naming the bus "
            "the real BCU is on (e.g. --hil-interface socketcan --hil-channel can0)"
        )
    records = Path(o.hil_records).resolve() if o.hil_records else None
    opts = Options(interface, o.hil_channel, o.hil_bcu, o.hil_clock, o.hil_keep, records)
    config.stash[_STATE] = _State(config, opts)


def pytest_unconfigure(config: pytest.Config) -> None:
    state = config.stash.get(_STATE, None)
    if state is not None:
        state.transport.close()


def pytest_report_header(config: pytest.Config) -> str:
    state = config.stash[_STATE]
    o = state.opts
    clock = o.clock or ("realtime" if o.bcu == "external" else "lockstep")
    header = f"hil-bench: {state.transport.describe()}, clock {clock}, records kept: {o.keep}" + (
        f" in {o.records}" if o.records else ""
    )
    if config.option.hil_daemon:
        header += f"; hil_daemon: {config.option.hil_daemon}"
    return header


# ------------------------------------------------------------------------------------- the fixture


class Bench:
    """What the `bench` fixture gives a test: run(scenario, ...) -> Record."""

    def __init__(self, state: _State, node: pytest.Item, tmp_path: Path) -> None:
        self._state, self._node, self._tmp = state, node, tmp_path

    @property
    def runs(self) -> dict[str, RunData]:
        """This session's runs by scenario name (what compare criteria read)."""
        return self._state.runs

    def run(
        self,
        scenario: str | os.PathLike[str],
        *,
        vehicle: str | None = None,
        algorithm: str | None = None,
        **scenario_changes: Any,
    ) -> Record:
        """Run a scenario (a YAML path, or a name under configs/scenarios/) with the given keys changed
        (duration_s=20, soc_initial_pct=80, ...) through `hil-bench run`; raises BenchError when no
        record could be made."""
        __tracebackhide__ = True
        changes = {k: v for k, v in (("vehicle", vehicle), ("algorithm", algorithm)) if v is not None}
        changes.update(scenario_changes)
        src = scenario_path(scenario)
        if not src.exists():
            raise BenchError(f"{scenario}: no such scenario file, nor a name under configs/scenarios/")
        return self._state.run(self._node, src, None, self._tmp, changes)


@pytest.fixture
def bench(request: pytest.FixtureRequest, tmp_path: Path) -> Bench:
    """Runs scenarios on this worker's bus; records kept or removed after the test by --hil-keep."""
    state = request.config.stash[_STATE]
    try:
        state.transport.config()  # the bus is set up (or found impossible) here, not halfway into the test
    except BenchError as e:
        pytest.fail(str(e), pytrace=False)
    return Bench(state, request.node, tmp_path)


@pytest.fixture(scope="session")
def hil_daemon(request: pytest.FixtureRequest) -> Iterator[Any]:
    """A client (hil.client.Bench) of the daemon given with --hil-daemon URL, a bench already up; the
    tests that use it are skipped without one. Writes need --hil-daemon-token (or HIL_CONTROL_TOKEN)."""
    from hil.client import Bench, ControlError

    url = request.config.option.hil_daemon
    if not url:
        pytest.skip("no --hil-daemon URL: these tests drive a bench that is already up (hil-bench daemon --control)")
    try:
        client = Bench.connect(url, request.config.option.hil_daemon_token)
    except (ControlError, OSError, ValueError) as e:
        pytest.fail(f"--hil-daemon {url}: {e}", pytrace=False)
    with client:
        yield client


# --------------------------------------------------------------------- scenario files as test items


class ScenarioFailed(Exception):
    """A collected scenario's run failed; the message lists each failed check."""


def pytest_collect_file(file_path: Path, parent: pytest.Collector) -> pytest.Collector | None:
    if file_path.suffix not in (".yaml", ".yml"):
        return None
    rel = (
        file_path.relative_to(parent.config.rootpath).as_posix()
        if file_path.is_relative_to(parent.config.rootpath)
        else file_path.as_posix()
    )
    globs = parent.config.getini("hil_scenarios")
    if file_path.name.startswith("scenario_") or any(fnmatch.fnmatch(rel, g) or file_path.match(g) for g in globs):
        return ScenarioFile.from_parent(parent, path=file_path)
    return None


class ScenarioFile(pytest.File):
    def collect(self) -> Iterator[pytest.Item]:
        try:
            scenario = load(self.path)
        except BenchError as e:
            raise self.CollectError(str(e)) from None
        yield ScenarioItem.from_parent(self, name=scenario.name, scenario=scenario)


class ScenarioItem(pytest.Item):
    """One scenario file: run it, fail with the failed checks (criterion, measured value, bound)."""

    def __init__(self, *, scenario: ScenarioConfig, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.scenario = scenario
        self.needs = {c.compare.run for c in scenario.criteria if c.compare is not None}

    def runtest(self) -> None:
        state = self.config.stash[_STATE]
        tmp = _tmp_factory(self.config).mktemp(_safe(self.name))
        record = state.run(self, self.path, self.scenario, tmp, {})
        for message in record.not_evaluated:
            self.warn(pytest.PytestWarning(f"scenario {self.scenario.name}: {message}"))
        if not record.passed:
            kept = "removed: --hil-keep none" if state.opts.keep == "none" else "kept"
            lines = [
                f"scenario {self.scenario.name} failed (record {kept}: {record.path}):",
                *(f"  {m}" for m in record.failures or ["verdict: " + str(record.summary.get("verdict"))]),
            ]
            raise ScenarioFailed("\n".join(lines))

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None) -> Any:
        if isinstance(excinfo.value, (ScenarioFailed, BenchError)):
            return str(excinfo.value)
        return super().repr_failure(excinfo, style)

    def reportinfo(self) -> tuple[Path, int, str]:
        return self.path, 0, f"scenario {self.scenario.name}"  # a line number: self.warn() needs one


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Scenario items that others compare with run first (stable otherwise); with xdist, linked ones share
    an xdist_group, which keeps them on one worker under --dist loadgroup."""
    slots = [k for k, it in enumerate(items) if isinstance(it, ScenarioItem)]
    scenarios: list[ScenarioItem] = [items[k] for k in slots]  # type: ignore[misc]
    by_name: dict[str, list[ScenarioItem]] = {}
    for it in scenarios:
        by_name.setdefault(it.scenario.name, []).append(it)
    ordered: list[ScenarioItem] = []
    seen: set[int] = set()

    def visit(it: ScenarioItem) -> None:
        if id(it) not in seen:
            seen.add(id(it))
            for ref in sorted(it.needs):
                for other in by_name.get(ref, []):
                    visit(other)
            ordered.append(it)

    for it in scenarios:
        visit(it)
    for k, it in zip(slots, ordered):
        items[k] = it
    if config.pluginmanager.hasplugin("xdist"):
        group = {it.scenario.name: it.scenario.name for it in scenarios}

        def root(n: str) -> str:
            while group[n] != n:
                n = group[n]
            return n

        for it in scenarios:
            for ref in it.needs & group.keys():
                group[root(ref)] = root(it.scenario.name)
        for it in scenarios:
            if it.needs & group.keys() or any(it.scenario.name in o.needs for o in scenarios):
                it.add_marker(pytest.mark.xdist_group(name=f"hil-{root(it.scenario.name)}"))


# ------------------------------------------------------------------------- records and reporting


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo[None]
) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    rep = yield
    records = [p for p in item.stash.get(_RECORDS, []) if p.exists() or p.with_name(p.name + ".partial").exists()]
    keep = item.config.stash[_STATE].opts.keep
    if rep.failed:
        item.stash[_FAILED] = True
        if records:
            note = " (removed: --hil-keep none)" if keep == "none" else ""
            rep.sections.append(("hil-bench records", "\n".join(f"{p}{note}" for p in records)))
            rep.user_properties += [("hil_record", str(p)) for p in records]
    if rep.when == "teardown" and records:
        if not (keep == "all" or keep == "failed" and item.stash.get(_FAILED, False)):
            for path in records:
                shutil.rmtree(path, ignore_errors=True)
                shutil.rmtree(path.with_name(path.name + ".partial"), ignore_errors=True)
                if item.config.stash[_STATE].opts.records:
                    try:
                        path.parent.rmdir()  # DIR/<test>/ when nothing of it is kept
                    except OSError:
                        pass
    return rep


def pytest_sessionfinish(session: pytest.Session) -> None:
    reason = session.config.stash[_STATE].transport.fallback_reason
    if reason and hasattr(session.config, "workeroutput"):  # an xdist worker: tell the controller
        session.config.workeroutput["hil_fallback"] = reason


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node: Any, error: Any) -> None:
    reason = getattr(node, "workeroutput", {}).get("hil_fallback")
    if reason:
        node.config.stash[_STATE].worker_fallbacks.add(reason)


def pytest_terminal_summary(terminalreporter: Any, config: pytest.Config) -> None:
    state = config.stash[_STATE]
    reasons = state.worker_fallbacks | ({state.transport.fallback_reason} - {None})
    if reasons:
        terminalreporter.write_sep("=", "hil-bench warning", yellow=True, bold=True)
        for reason in sorted(reasons):  # type: ignore[type-var]
            terminalreporter.write_line(f"no cross-process bus ({reason}): the runs used {EMBEDDED}")
