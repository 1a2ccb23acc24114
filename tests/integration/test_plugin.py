"""The pytest plugin end to end: scenario files as tests, the bench fixture, xdist workers on their own buses."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from hil.testing import netns

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[2]
# in-process runs find `hil` imported by this session already, which pytest's assertion rewriting of an
# installed (entry point) plugin's package warns about; that warning is about the nesting, not the plugin
PLUGIN = ("-p", "hil.pytest_plugin", "-W", "ignore::pytest.PytestAssertRewriteWarning")
# the cross-process bus when this host can make namespaces, else the plugin's embedded fallback
INTERFACE = "udp_multicast" if netns.unavailable_reason() is None else "virtual"


def scenario_yaml(name: str, criteria: str = "", **keys: object) -> str:
    """The paper schedule cut to 20 s (a few seconds a run), with the given criteria (YAML text)."""
    base = {
        "name": name,
        "description": f"{name}: the paper schedule's first 20 s",
        "schedule": "paper",
        "vehicle": None,
        "algorithm": None,
        "soc_initial_pct": None,
        "duration_s": 20,
        "grade_pct": 0.0,
        "max_speed_error_kmh": 3.0,
        **keys,
    }
    return yaml.safe_dump(base, sort_keys=False) + (
        "criteria:\n" + textwrap.indent(textwrap.dedent(criteria), "  ") if criteria else ""
    )


PASSING = """\
- name: top_speed
  signal: speed_kmh
  stat: max
  min: 45
- name: trip
  summary: distance_km
  max: 0.2
"""


def summaries(records: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted(records.glob("*/*/summary.json"))]


def test_a_collected_scenario_that_passes(pytester: pytest.Pytester) -> None:
    pytester.makefile(".yaml", scenario_short=scenario_yaml("short", PASSING))
    result = pytester.runpytest(*PLUGIN, "-v", "--hil-records", "recs")
    result.assert_outcomes(passed=1)
    result.stdout.fnmatch_lines(["*scenario_short.yaml::short PASSED*"])
    assert not (pytester.path / "recs").exists() or not any((pytester.path / "recs").iterdir())  # kept: failed


def test_a_failed_criterion_is_named_with_its_value_and_bound_and_the_record_kept(pytester: pytest.Pytester) -> None:
    pytester.makefile(
        ".yaml",
        scenario_tight=scenario_yaml(
            "tight",
            PASSING
            + """\
- name: short_trip
  summary: distance_km
  max: 0.05
""",
        ),
    )
    result = pytester.runpytest(*PLUGIN)
    result.assert_outcomes(failed=1)
    out = result.stdout.str()
    assert re.search(r"short_trip: distance_km = 0\.12\d* km, bound <= 0\.05 km: FAILED", out), out
    assert "top_speed" not in out  # only the failed criterion is listed
    assert "Traceback" not in out and "def runtest" not in out  # the checks, not the plugin's code
    kept = Path(re.search(r"record kept: (\S+)\)", out).group(1))
    s = json.loads((kept / "summary.json").read_text())
    assert s["verdict"] == "fail" and s["interface"] == INTERFACE and (kept / "signals.csv").exists()
    result.stdout.fnmatch_lines(["*- hil-bench records -*", str(kept)])


def test_the_bench_fixture_returns_signals_and_applies_scenario_changes(pytester: pytest.Pytester) -> None:
    # a user's schedule beside its scenario: the changed copy must still find it
    pytester.mkdir("mine")
    (pytester.path / "mine" / "ramp.csv").write_text("time_s,speed_kmh\n0,0\n2,0\n10,40\n30,40\n")
    (pytester.path / "mine" / "ramp.yaml").write_text(scenario_yaml("ramp", schedule="ramp.csv", duration_s=30))
    pytester.makepyfile(
        test_fixture=f"""
        import numpy as np
        import pytest

        def test_paper_20_s(bench):
            r = bench.run("paper", duration_s=20)
            assert r.passed, r.failures
            t, v = r.signals["t_s"], r.signals["speed_kmh"]
            assert len(t) == 2000 and t[0] == pytest.approx(0.01) and t[-1] == pytest.approx(20.0)
            assert v.max() == pytest.approx(50.0, abs=1.5)  # the schedule's 50 km/h cruise from t = 17 s
            assert np.all(v[t < 4.5] == 0.0)  # standing (the driver sets off just before t = 5 s)
            assert r.signals["soc_pct"][-1] < r.signals["soc_pct"][0]  # accelerating drains the battery
            assert r.summary["interface"] == "{INTERFACE}" and r.summary["bcu_timeouts"] == 0
            assert r.path.is_dir() and r.failures == []

        def test_changes_keep_a_relative_schedule_working(bench):
            r = bench.run("mine/ramp.yaml", algorithm="II", duration_s=12)
            assert r.passed, r.failures
            assert r.signals["t_s"][-1] == pytest.approx(12.0)
            assert r.signals["speed_kmh"][-1] == pytest.approx(40.0, abs=2.0)

        def test_fails_on_purpose(bench):
            r = bench.run("paper", duration_s=20, name="kept")
            assert r.summary["distance_km"] < 0.0
    """
    )
    result = pytester.runpytest(*PLUGIN, "--hil-records", "recs")
    result.assert_outcomes(passed=2, failed=1)
    result.stdout.fnmatch_lines(["*- hil-bench records -*", "*recs/test_fixture.py_test_fails_on_purpose/kept"])
    kept = sorted(p.relative_to(pytester.path / "recs").as_posix() for p in (pytester.path / "recs").glob("*/*"))
    assert kept == ["test_fixture.py_test_fails_on_purpose/kept"]  # the passing tests' records removed


def test_xdist_workers_each_have_their_own_bus(pytester: pytest.Pytester, tmp_path: Path) -> None:
    pytest.importorskip("xdist")
    for name in ("left", "right"):
        pytester.makefile(".yaml", **{f"scenario_{name}": scenario_yaml(name, PASSING)})
    before = _plugin_namespaces()  # this run's own workers' (pytest-xdist's gw0, gw1), if it has some
    result = pytester.runpytest(*PLUGIN, "-n", "2", "--hil-keep", "all", "--hil-records", "recs")
    result.assert_outcomes(passed=2)
    runs = summaries(pytester.path / "recs")
    assert len(runs) == 2 and {s["scenario"] for s in runs} == {"left", "right"}
    # a single run of the same 20 s on the in-process bus: what each worker's BCU must have sent, no more
    single = tmp_path / "single"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "hil.cli",
            "run",
            str(pytester.path / "scenario_left.yaml"),
            "--config",
            str(ROOT / "configs" / "bench" / "embedded.yaml"),
            "--out",
            str(single),
        ],
        check=True,
        capture_output=True,
        cwd=ROOT,
        timeout=300,
    )
    reference = json.loads((single / "summary.json").read_text())
    for s in runs:
        assert s["interface"] == INTERFACE and s["e2e_errors"] == 0 and s["bcu_timeouts"] == 0
        assert s["can_rx"] == reference["can_rx"]
    if INTERFACE == "udp_multicast":
        assert runs[0]["channel"] != runs[1]["channel"]  # two workers, two multicast groups
    signals = {(p / "signals.csv").read_bytes() for p in (pytester.path / "recs").glob("*/*")}
    assert signals == {(single / "signals.csv").read_bytes()}  # lockstep: bit-identical on every bus
    # the inner workers' namespaces are gone; one made meanwhile by another live process (the outer run's other
    # xdist worker, its pid in the name) is not theirs
    left = {n for n in _plugin_namespaces() - before if not _alive(int(n.split("-")[2]))}
    assert not left


def _alive(pid: int) -> bool:
    return Path(f"/proc/{pid}").exists()


def _plugin_namespaces() -> set[str]:
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout.split()
    return {n for n in out if n.startswith("hilp-gw")}


def test_compare_criteria_run_after_the_run_they_name(pytester: pytest.Pytester) -> None:
    # alphabetically the variant comes first; the plugin runs its reference first
    pytester.makefile(
        ".yaml",
        scenario_a_variant=scenario_yaml(
            "variant",
            """\
        - name: as_far
          summary: distance_km
          compare: {run: base, relation: ge, margin: -0.001}
        - name: more_regen
          summary: regen_energy_wh
          compare: {run: base, relation: gt}
        - name: vs_nothing
          summary: fuel_g
          compare: {run: nosuch, relation: le}
        """,
            algorithm="II",
        ),
        scenario_z_base=scenario_yaml("base"),
    )
    result = pytester.runpytest(*PLUGIN, "-v")
    result.assert_outcomes(passed=1, failed=1, warnings=1)
    result.stdout.fnmatch_lines(["*scenario_z_base.yaml::base PASSED*", "*scenario_a_variant.yaml::variant FAILED*"])
    out = result.stdout.str()
    assert re.search(r"more_regen: regen_energy_wh = 0 Wh, bound > base's 0 Wh: FAILED", out), out
    assert "as_far:" not in out.split("short test summary")[0].split("FAILURES")[-1]  # passed: not listed
    assert "vs_nothing" in out and "needs run nosuch" in out  # the warning


def test_a_run_of_a_changed_copy_is_no_reference_for_compare_criteria(pytester: pytest.Pytester) -> None:
    # paper_30kw_II once compared itself with a paper_30kw_I run under algorithm II that a test had made
    pytester.makefile(
        ".yaml",
        ref_base=scenario_yaml("base"),
        ref_variant=scenario_yaml(
            "variant",
            """\
        - name: more_regen
          summary: regen_energy_wh
          compare: {run: base, relation: gt}
        """,
            algorithm="II",
        ),
    )
    pytester.makepyfile(
        test_changed="""
        def test_changed_then_compared(bench):
            assert bench.run("ref_base.yaml", algorithm="II").passed
            variant = bench.run("ref_variant.yaml")
            assert variant.not_evaluated and "needs run base" in variant.not_evaluated[0], variant.failures
            bench.run("ref_base.yaml")  # the scenario itself is the reference
            assert not bench.run("ref_variant.yaml").not_evaluated
        """
    )
    result = pytester.runpytest(*PLUGIN)
    result.assert_outcomes(passed=1)


@pytest.mark.parametrize("how", ["-p", "pytest_plugins"])
def test_loaded_as_entry_point_and_by_name_it_registers_once(
    pytester: pytest.Pytester, how: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a distribution that declares the entry point the lead adds to pyproject.toml
    dist = pytester.mkdir("site") / "hil_bench_ep-0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: hil-bench-ep\nVersion: 0\n")
    (dist / "entry_points.txt").write_text("[pytest11]\nhil_bench = hil.pytest_plugin\n")
    monkeypatch.setenv("PYTHONPATH", str(dist.parent))
    if how == "pytest_plugins":
        pytester.makeconftest('pytest_plugins = ["hil.pytest_plugin"]')
    pytester.makepyfile("def test_fixture(bench):\n    assert bench.runs == {}\n")
    args = PLUGIN if how == "-p" else ()
    result = pytester.runpytest_subprocess(*args, "--trace-config")
    result.assert_outcomes(passed=1)
    active = re.findall(r"^ *(\S+) *: \S*hil/pytest_plugin\.py$", result.stdout.str(), re.M)
    # registered once, under the name that came first: -p is read before entry points, conftests after
    assert active == ["hil.pytest_plugin" if how == "-p" else "hil_bench"], active
    assert pytester.runpytest_subprocess(*args, "--help").stdout.str().count("--hil-interface") == 1


def test_without_namespaces_it_falls_back_with_a_warning_and_ci_makes_that_an_error(
    pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytester.makeconftest("""
        import hil.testing.netns
        hil.testing.netns.unavailable_reason = lambda: "simulated: no root here"
    """)
    pytester.makepyfile("""
        def test_runs(bench):
            r = bench.run("paper", duration_s=5)
            assert r.passed and r.summary["interface"] == "hil_handover"  # the embedded bench (hil/io/can/handover.py)
    """)
    monkeypatch.delenv("CI", raising=False)
    result = pytester.runpytest_subprocess(*PLUGIN)  # its own process: the conftest's patch stays there
    result.assert_outcomes(passed=1)
    result.stdout.fnmatch_lines(["*= hil-bench warning =*", "no cross-process bus (simulated: no root here)*embedded*"])
    monkeypatch.setenv("CI", "true")
    result = pytester.runpytest_subprocess(*PLUGIN)
    result.assert_outcomes(errors=1)
    result.stdout.fnmatch_lines(["*CI=true needs the cross-process bus*simulated: no root here*"])


@pytest.mark.skipif(netns.unavailable_reason() is not None, reason="needs network namespaces (root, iproute2)")
def test_a_collected_scenarios_first_run_is_inside_the_namespace(tmp_path: Path) -> None:
    """A collected YAML scenario's run is the session's first use of its transport: the command line's
    prefix must already name the namespace, or that run would go out on the host's network, where another
    session's bench on the same port (IP_MULTICAST_ALL) hears it and answers it."""
    from hil.testing.bench import Options, Transport

    transport = Transport(Options(), "gw97", lambda: tmp_path)
    try:
        prefix = transport.prefix()  # before anything else asked for the config
        assert prefix == netns.exec_prefix(transport.netns_name)
        assert transport.netns_name in _plugin_namespaces()
        assert transport.prefix() == prefix and transport.config().exists()  # made once
    finally:
        transport.close()
    assert transport.netns_name not in _plugin_namespaces()
