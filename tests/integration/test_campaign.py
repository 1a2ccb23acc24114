"""`hil-bench campaign` end to end (docs/campaigns.md): six short runs on a 2-worker LocalCluster and on a
`dask scheduler` with two `dask worker` processes this test starts, each equal to the same run done alone
(session.run, one after another, in this process); resume, a failed run, a bad file."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from hil.io.files.config import CONFIG_DIR, load_bench, load_scenario
from hil.runtime import session

pytestmark = pytest.mark.xdist_group("campaign")  # the serial runs are shared by the tests of this module

BIN = Path(sys.executable).parent
SCHEDULE = "time_s,speed_kmh\n0,0\n1,0\n5,30\n6,30\n11.5,0\n12,0\n"  # to 30 km/h and a 1.5 m/s^2 stop
V1_V2 = ((5, 15), (10, 20), (15, 25))
CAMPAIGN = {
    "name": "six",
    "scenarios": ["short.yaml"],
    "algorithms": ["I", "II"],
    "overrides": {
        "plant.motor.max_torque_nm": [60],
        "v1_v2": [{"regen.v1_kmh": v1, "regen.v2_kmh": v2} for v1, v2 in V1_V2],
    },
}
NAMES = [f"short__alg-{a}__max_torque_nm-60__v1_v2-{v1}-{v2}" for a in ("I", "II") for v1, v2 in V1_V2]
# what differs between two runs of one scenario: where and how fast they ran
WALL = ("channel", "real_time_factor", "lateness_p99_us", "record")


def hil(*args: str | Path, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hil.cli", *map(str, args)], capture_output=True, text=True, timeout=timeout, cwd=cwd
    )


def summary(run_dir: Path) -> dict:
    return json.loads((run_dir / "summary.json").read_text())


def table(out: Path) -> list[dict[str, str]]:
    with open(out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def assert_same_runs(out: Path, serial: Path) -> set[int]:
    """Every run of the campaign in out/runs/ equals its serial twin: signals.csv byte for byte, the
    summary but for where and how fast it ran; returns the pids of the processes that ran them."""
    pids = set()
    for name in NAMES:
        mine, twin = out / "runs" / name, serial / name
        assert (mine / "signals.csv").read_bytes() == (twin / "signals.csv").read_bytes(), name
        a, b = summary(mine), summary(twin)
        assert {k: v for k, v in a.items() if k not in WALL} == {k: v for k, v in b.items() if k not in WALL}, name
        pids.add(int(a["channel"].split("-")[2]))  # links.embedded_settings: hil-bench-<pid>-<n>
    rows = {r["run"]: r for r in table(out)}
    assert list(rows) == NAMES and {r["status"] for r in rows.values()} == {"pass"}
    for name in NAMES:
        assert float(rows[name]["regen_energy_wh"]) == summary(serial / name)["regen_energy_wh"]  # repr round-trips
    return pids


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    """The short scenario and the six-run campaign over it."""
    folder = tmp_path_factory.mktemp("inputs")
    (folder / "short_stop.csv").write_text(SCHEDULE)
    (folder / "short.yaml").write_text("name: short\nschedule: short_stop.csv\nduration_s: 12.0\n")
    (folder / "six.yaml").write_text(yaml.safe_dump(CAMPAIGN, sort_keys=False))
    return folder


@pytest.fixture(scope="module")
def serial(inputs, tmp_path_factory) -> Path:
    """The campaign's six runs one after another in this process, made without the campaign's code: the
    vehicle file written here, the scenario changed as `hil-bench run --algorithm` does."""
    import dataclasses

    out = tmp_path_factory.mktemp("serial")
    bench = load_bench(CONFIG_DIR / "bench" / "embedded.yaml")
    scenario = load_scenario(inputs / "short.yaml")
    car = yaml.safe_load((CONFIG_DIR / "vehicle" / "yeo2002_10kw.yaml").read_text())
    for algorithm in ("I", "II"):
        for v1, v2 in V1_V2:
            car["plant"]["motor"]["max_torque_nm"] = 60
            car["regen"].update(v1_kmh=v1, v2_kmh=v2)
            vehicle = out / f"car-{v1}-{v2}.yaml"
            vehicle.write_text(yaml.safe_dump(car))
            run = dataclasses.replace(scenario, vehicle=str(vehicle), algorithm=algorithm)
            s = session.run(bench, run, out / f"short__alg-{algorithm}__max_torque_nm-60__v1_v2-{v1}-{v2}", inputs)
            assert s["verdict"] == "pass", s["failed_checks"]
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == sorted(NAMES)
    recovered = [summary(out / n)["regen_energy_wh"] / summary(out / n)["braking_energy_wh"] for n in NAMES]
    assert recovered[0] > recovered[1] > recovered[2] > 0.1  # the lower V1/V2, the more regen: the axis matters
    return out


@pytest.fixture(scope="module")
def local(inputs, serial, tmp_path_factory) -> tuple[subprocess.CompletedProcess[str], Path]:
    """The campaign on a LocalCluster of two workers (after the serial runs: numba's cache is warm)."""
    out = tmp_path_factory.mktemp("local") / "six"
    return hil("campaign", inputs / "six.yaml", "--out", out, "--workers", "2", cwd=inputs), out


def test_six_runs_on_a_two_worker_local_cluster_equal_the_same_runs_one_after_another(inputs, local, serial):
    r, out = local
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 finished earlier, 6 to run on a LocalCluster of 2 workers" in r.stdout
    assert "6 runs: 6 passed, 0 failed" in r.stdout
    assert r.stderr == ""  # no progress bar off a terminal, no cluster chatter
    pids = assert_same_runs(out, serial)
    assert len(pids) == 2 and os.getpid() not in pids  # both workers ran runs, none ran here
    assert (out / "results.parquet").stat().st_size > 0 and (out / "summary.png").stat().st_size > 0
    assert (out / "campaign.yaml").read_text() == (inputs / "six.yaml").read_text()  # what was run, beside it


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(procs: list[subprocess.Popen]) -> None:
    """SIGTERM to each process this test started (its own session), SIGKILL to what is left after 10 s."""
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + 10
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


@pytest.fixture
def dask_cluster(tmp_path):
    """`dask scheduler` and two single-threaded `dask worker` processes on 127.0.0.1, started here and stopped
    at the end; yields the scheduler's address and the workers' pids."""
    from distributed import Client

    address = f"tcp://127.0.0.1:{_free_port()}"
    logs = [open(tmp_path / f"{n}.log", "w") for n in ("scheduler", "worker1", "worker2")]
    procs: list[subprocess.Popen] = []
    try:
        procs.append(
            subprocess.Popen(
                [
                    BIN / "dask",
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    address.rsplit(":", 1)[1],
                    "--no-dashboard",
                ],
                stdout=logs[0],
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        )
        for log in logs[1:]:  # no nanny: the worker is the process started here, which runs the runs
            procs.append(
                subprocess.Popen(
                    [
                        BIN / "dask",
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--no-nanny",
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                        "--death-timeout",
                        "60",
                    ],
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    start_new_session=True,
                )
            )
        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        yield address, {p.pid for p in procs[1:]}
    finally:
        _stop(procs[1:])
        _stop(procs[:1])
        for log in logs:
            log.close()


def test_the_same_campaign_on_a_dask_scheduler_and_two_dask_workers(inputs, serial, dask_cluster, tmp_path):
    address, workers = dask_cluster
    out = tmp_path / "six"
    r = hil("campaign", inputs / "six.yaml", "--out", out, "--scheduler", address, cwd=inputs)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"0 finished earlier, 6 to run on the Dask scheduler at {address}" in r.stdout
    assert assert_same_runs(out, serial) == workers  # each run ran in one of the two dask worker processes


def test_a_campaign_run_again_runs_only_what_did_not_finish(inputs, local, serial, tmp_path):
    r, first = local
    assert r.returncode == 0, r.stdout + r.stderr
    out = tmp_path / "six"
    shutil.copytree(first, out)  # copy2: the records keep their times
    gone, crashed, *kept = NAMES
    shutil.rmtree(out / "runs" / gone)
    (out / "runs" / crashed).rename(out / "runs" / f"{crashed}.partial")  # as a run killed mid-way leaves it
    before = {n: (out / "runs" / n / "signals.csv").stat().st_mtime_ns for n in kept}
    r = hil("campaign", inputs / "six.yaml", "--out", out, "--workers", "2", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "4 finished earlier, 2 to run" in r.stdout and "6 runs: 6 passed" in r.stdout
    assert {n: (out / "runs" / n / "signals.csv").stat().st_mtime_ns for n in kept} == before  # not run again
    assert (out / "runs" / f"{crashed}.abandoned-1" / "signals.csv").exists()  # set aside, not removed
    assert {row["run"]: row["resumed"] for row in table(out)} == {n: str(n in kept).lower() for n in NAMES}
    assert_same_runs(out, serial)
    r = hil("campaign", inputs / "six.yaml", "--out", out, cwd=tmp_path)  # all finished: no cluster at all
    assert r.returncode == 0 and "6 finished earlier, 0 to run on nothing" in r.stdout, r.stdout + r.stderr


def test_a_failed_run_fails_the_campaign_and_the_others_still_run(inputs, tmp_path):
    campaign = {"scenarios": [str(inputs / "short.yaml")], "overrides": {"scenario.max_speed_error_kmh": [3, 0.1, 5]}}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(campaign))
    out = tmp_path / "out"
    (out / "runs").mkdir(parents=True)
    (out / "runs" / "short__max_speed_error_kmh-5").write_text("in the way")  # the run raises (RecordError)
    r = hil("campaign", tmp_path / "c.yaml", "--out", out, "--workers", "2", cwd=tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr
    rows = {row["run"]: row for row in table(out)}
    assert {n: row["status"] for n, row in rows.items()} == {
        "short__max_speed_error_kmh-3": "pass",
        "short__max_speed_error_kmh-0.1": "fail",  # its verdict: the speed error is above 0.1 km/h
        "short__max_speed_error_kmh-5": "error",
    }
    assert "is a file, not a record directory" in rows["short__max_speed_error_kmh-5"]["error"]
    assert "speed error" in rows["short__max_speed_error_kmh-0.1"]["failed_checks"]
    assert summary(out / "runs" / "short__max_speed_error_kmh-3")["verdict"] == "pass"
    assert "RecordError" in (out / "errors" / "short__max_speed_error_kmh-5.txt").read_text()  # the traceback
    assert "3 runs: 1 passed, 1 failed, 1 raised" in r.stdout
    assert r.stderr.count("hil-bench: run short__") == 2


@pytest.mark.parametrize(
    "overrides, expected",
    [
        (
            {"plant.motor.max_torqe_nm": [60]},
            "overrides.plant.motor.max_torqe_nm[0]: plant.motor.max_torqe_nm: unknown key",
        ),
        (
            {"plant.motor.max_torque_nm": [60, 5000]},
            "overrides.plant.motor.max_torque_nm[1] on yeo2002_10kw.yaml: "
            "plant.motor.max_torque_nm: 5000 N m is outside",
        ),
        # checked as the run will be planned: after the file's own checks, still before any run
        (
            {"scenario.soc_initial_pct": [10]},
            "run short__soc_initial_pct-10: scenario short: soc_initial_pct 10 is outside the usable range",
        ),
    ],
)
def test_a_bad_campaign_file_exits_2_naming_the_file_and_the_key(inputs, tmp_path, overrides, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"scenarios": [str(inputs / "short.yaml")], "overrides": overrides}))
    r = hil("campaign", path, "--out", tmp_path / "out", cwd=tmp_path)
    assert r.returncode == 2, r.stdout + r.stderr
    assert r.stderr.startswith(f"hil-bench: {path}: ") and expected in r.stderr, r.stderr
    assert r.stderr.count("\n") == 1  # one line
    assert not (tmp_path / "out" / "runs").exists() or not any((tmp_path / "out" / "runs").iterdir())
