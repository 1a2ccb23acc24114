"""The record through a run's life, with the real CLI: what a SIGKILL leaves, what a run that never
started publishes (nothing), and a run whose criteria could not be evaluated (verdict error, exit 2)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from tests.support import netns as ns

ROOT = Path(__file__).resolve().parents[2]
EMBEDDED = ROOT / "configs" / "bench" / "embedded.yaml"


def _cli(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "hil.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        **kw,
    )


def test_a_sigkilled_run_leaves_its_configuration_and_a_summary_that_says_it_did_not_finish(tmp_path):
    out = tmp_path / "killed"
    partial = out.with_name("killed.partial")
    proc = _cli("run", "udds", "--config", str(EMBEDDED), "--out", str(out))
    end = time.monotonic() + 120.0
    while not (partial / "signals.csv").exists() or (partial / "signals.csv").stat().st_size < 50_000:
        assert proc.poll() is None and time.monotonic() < end, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert not out.exists()  # never published
    config = yaml.safe_load((partial / "config.yaml").read_text())
    assert config["scenario"]["name"] == "udds" and config["algorithm"] in ("I", "II") and config["bus"]
    summary = json.loads((partial / "summary.json").read_text())
    assert summary["scenario"] == "udds" and summary["verdict"] == "incomplete"
    assert "did not finish" in summary["failed_checks"][0]


def test_a_run_whose_bcu_never_answers_publishes_nothing(tmp_path, netns):
    """An external BCU that is not there: the lockstep handshake gives up after startup_timeout_s; exit 2
    with the reason, and neither a record nor a .partial directory is left."""
    bench = yaml.safe_load((ROOT / "configs" / "bench" / "udp_multicast.yaml").read_text())
    bench["bcu"].update(mode="external", startup_timeout_s=1.0)
    config = tmp_path / "bench.yaml"
    config.write_text(yaml.safe_dump(bench))
    out = tmp_path / "never"
    proc = subprocess.run(
        [*ns.exec_prefix(netns), sys.executable, "-m", "hil.cli", "run", "paper", "--config", str(config)]
        + ["--clock", "lockstep", "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and "BCU" in proc.stderr.splitlines()[-1]
    assert "run record: none" in proc.stdout
    assert not out.exists() and not out.with_name("never.partial").exists()


@pytest.fixture
def small_disk(tmp_path):
    """A 256 KiB tmpfs: room for the record's start, not for 10 s of signals (needs root, as CI has)."""
    mount = tmp_path / "small"
    mount.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    yield mount
    subprocess.run(["umount", str(mount)], check=True)


def test_a_run_whose_record_fills_the_disk_has_no_verdict_but_error(tmp_path, small_disk):
    """The criteria are judged on the written record: when it cannot be written they are not judged, and
    the run is neither a pass nor a fail: verdict error, exit 2, the record left in .partial/."""
    scenario = yaml.safe_load((ROOT / "configs" / "scenarios" / "paper_10kw.yaml").read_text())
    scenario.update(name="full", duration_s=10.0, criteria=scenario["criteria"][:1])
    scenario["criteria"][0].pop("window_s", None)
    path = tmp_path / "full.yaml"
    path.write_text(yaml.safe_dump(scenario))
    bench = yaml.safe_load(EMBEDDED.read_text())
    bench["record"]["decimation"] = 1  # every step a row: 10 s is 10 000 rows, ~3 MB
    config = tmp_path / "bench.yaml"
    config.write_text(yaml.safe_dump(bench))
    out = small_disk / "run"
    proc = _cli("run", str(path), "--config", str(config), "--out", str(out))
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 2, stdout + stderr
    assert "Traceback" not in stderr and "No space left" in stderr
    verdict = [line for line in stdout.splitlines() if line.split()[:1] == ["verdict"]]
    assert verdict and verdict[0].split()[1] == "error", stdout
    assert "the criteria were not evaluated" in stdout
    assert not out.exists() and out.with_name("run.partial").exists()
