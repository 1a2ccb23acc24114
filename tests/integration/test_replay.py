"""`hil-bench replay` end to end: a bench record replayed through the CLI reproduces the run it came from."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cantools
import numpy as np
import pytest
import yaml

from hil.io.record.writer import read_signal_arrays

ROOT = Path(__file__).resolve().parents[2]


def hil(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hil.cli", *args], capture_output=True, text=True, timeout=600, cwd=ROOT
    )


def bench_config(tmp_path: Path, can_log: str) -> Path:
    """The embedded bench recording every plant step, so a replay can be held to the last bit."""
    data = yaml.safe_load((ROOT / "configs/bench/embedded.yaml").read_text())
    data["record"].update(decimation=1, can_log=can_log)
    path = tmp_path / f"bench_{can_log}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module")
def original(tmp_path_factory) -> tuple[Path, Path, Path]:
    """35 s of the paper's schedule (the gentle stop, with regen) on the 10 kW car, recorded in full."""
    tmp = tmp_path_factory.mktemp("replay")
    data = yaml.safe_load((ROOT / "configs/scenarios/paper_10kw.yaml").read_text())
    data.update(name="paper35", duration_s=35.0, criteria=[])
    scenario = tmp / "paper35.yaml"
    scenario.write_text(yaml.safe_dump(data))
    config = bench_config(tmp, "blf")
    out = tmp / "original"
    r = hil("run", str(scenario), "--config", str(config), "--out", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    return scenario, config, out


def replay(tmp_path: Path, trace: Path, scenario: Path, config: Path, *extra: str) -> Path:
    out = tmp_path / "replayed"
    r = hil("replay", str(trace), "--scenario", str(scenario), "--config", str(config), "--out", str(out), *extra)
    assert r.returncode == 0, r.stdout + r.stderr
    return out


def test_a_record_replayed_with_its_pedals_is_bit_identical(original, tmp_path):
    """Pedal force and accelerator from signals.csv, the same scenario and config: the same run."""
    scenario, config, out = original
    again = replay(tmp_path, out / "signals.csv", scenario, config)
    assert (again / "signals.csv").read_bytes() == (out / "signals.csv").read_bytes()
    assert json.loads((again / "summary.json").read_text())["duration_s"] == 35.0


def test_the_pressure_in_the_can_log_drives_the_master_cylinder_within_the_dbc_resolution(original, tmp_path):
    """The bench's own BLF: the sensor frames' pressure becomes the master cylinder pressure, so each
    replayed step holds what the emulated sensor sent at the start of its CAN cycle, to within half
    the DBC signal's scale; the drive stays with the driver model, so the car follows the same path."""
    scenario, config, out = original
    again = replay(tmp_path, out / "can.blf", scenario, config)
    a, b = read_signal_arrays(out / "signals.csv"), read_signal_arrays(again / "signals.csv")
    assert len(a["t_s"]) == len(b["t_s"]) == 35_000
    scale = (
        cantools.database.load_file(str(ROOT / "dbc/hil_bench.dbc"))
        .get_message_by_name("BENCH_Sensor")
        .get_signal_by_name("MasterCylPressure")
        .scale
    )
    cycles = np.arange(1, 3400)
    sent = a["sensor_bar"][cycles * 10 - 1]  # the reading after the cycle's first step, as the frame carried it
    for j in range(10):  # every step of the cycle holds it (zero-order hold)
        held = b["master_cylinder_bar"][cycles * 10 + j]
        assert np.max(np.abs(held - sent)) <= scale / 2 + 1e-9
    assert b["brake_pedal_force_n"].max() == 0.0  # the pressure, not the pedal, was replayed
    assert np.max(np.abs(a["speed_kmh"] - b["speed_kmh"])) < 0.5
    assert a["regen_torque_nm"].max() == b["regen_torque_nm"].max() == 25.0


def test_candump_and_blf_logs_of_the_same_run_replay_identically(original, tmp_path):
    scenario, _, out = original
    config = bench_config(tmp_path, "log")
    logged = tmp_path / "logged"
    r = hil("run", str(scenario), "--config", str(config), "--out", str(logged))
    assert r.returncode == 0, r.stdout + r.stderr
    from_log = replay(tmp_path / "a", logged / "can.log", scenario, config)
    from_blf = replay(tmp_path / "b", out / "can.blf", scenario, config)
    assert (from_log / "signals.csv").read_bytes() == (from_blf / "signals.csv").read_bytes()


def test_an_mf4_log_replays_as_its_blf_does_with_asammdf_imported_only_for_it(original, tmp_path):
    """The CLI holds asammdf (and pandas) back until an MF4 file is read (hil.io.mf4()): a bench process
    never imports it, an MF4 replay does, and reads the frames the BLF holds."""
    import can

    scenario, config, out = original
    mf4 = tmp_path / "bus.mf4"
    writer = can.MF4Writer(str(mf4))
    for msg in can.BLFReader(str(out / "can.blf")):
        writer.on_message_received(msg)
    writer.stop()
    from_mf4 = replay(tmp_path / "a", mf4, scenario, config)
    from_blf = replay(tmp_path / "b", out / "can.blf", scenario, config)
    assert (from_mf4 / "signals.csv").read_bytes() == (from_blf / "signals.csv").read_bytes()
    probe = (
        "import sys, hil.runtime.session, hil.bcu.node, can; print(sorted({'asammdf', 'pandas'} & set(sys.modules)))"
    )
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr


def test_a_hand_written_pressure_csv_without_a_schedule_coasts_and_brakes(tmp_path):
    """With neither accelerator nor schedule the car stays at rest, and the pressure reaches the
    wheels: 20 bar held for 2 s appears at both axles (the BCU passes it through below V1)."""
    trace = tmp_path / "press.csv"
    trace.write_text("time_s,master_cylinder_kpa\n0,0\n0.5,2000\n2.5,2000\n3.0,0\n")
    out = tmp_path / "run"
    r = hil(
        "replay",
        str(trace),
        "--config",
        str(ROOT / "configs/bench/embedded.yaml"),
        "--clock",
        "lockstep",
        "--max-gap",
        "3",
        "--out",
        str(out),
    )
    assert r.returncode == 0, r.stdout + r.stderr
    s = read_signal_arrays(out / "signals.csv")
    assert s["t_s"][-1] == pytest.approx(3.5)  # the last sample holds for one sample period (0.5 s)
    held = (s["t_s"] > 1.0) & (s["t_s"] < 2.5)
    assert np.all(s["master_cylinder_bar"][held] == 20.0)
    assert np.all(np.abs(s["rear_bar"][held] - 20.0) < 0.01)
    # the front is regulated to the BCU's command, which is the sensor's reading (noise 0.05 bar rms)
    front = s["front_bar"][held]
    assert abs(front.mean() - 20.0) < 0.02 and np.all(np.abs(front - 20.0) < 0.2)
    assert s["speed_kmh"].max() == 0.0 and s["accelerator"].max() == 0.0


@pytest.mark.parametrize(
    "text, expected",
    [
        ("time_s,master_cylinder_bar\n0,1\n0.2,2\n0.1,3\n", "line 4"),
        ("time_s,pressure_psi\n0,1\n", "pressure_psi"),
        ("time_s,master_cylinder_bar\n0,1\n0.1,-2\n", "line 3"),
    ],
)
def test_bad_traces_exit_2_and_leave_no_record(tmp_path, text, expected):
    trace = tmp_path / "bad.csv"
    trace.write_text(text)
    out = tmp_path / "run"
    r = hil("replay", str(trace), "--config", str(ROOT / "configs/bench/embedded.yaml"), "--out", str(out))
    assert r.returncode == 2, r.stdout + r.stderr
    assert str(trace) in r.stderr and expected in r.stderr
    assert not out.exists() and not out.with_name("run.partial").exists()


def test_a_realtime_replay_at_double_speed_runs_the_whole_trace(tmp_path):
    """--speed 2 halves the wall period of a step, never the plant's: the same steps, the same trace.
    (How closely the wall clock is kept is measured by scripts/bench_replay.py, not asserted here.)"""
    trace = tmp_path / "pedal.csv"
    trace.write_text(
        "time_s,pedal_force_n\n" + "".join(f"{k / 100:.2f},{100.0 if 50 <= k < 150 else 0.0}\n" for k in range(201))
    )
    out = tmp_path / "run"
    r = hil(
        "replay",
        str(trace),
        "--config",
        str(ROOT / "configs/bench/embedded.yaml"),
        "--clock",
        "realtime",
        "--speed",
        "2",
        "--out",
        str(out),
    )
    # 1: on a loaded machine the BCU thread can starve and its frozen counter is caught; not this test's point
    assert r.returncode in (0, 1), r.stdout + r.stderr
    timing = json.loads((out / "timing.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    assert timing["clock"] == "realtime" and timing["steps"] == 2010 and summary["duration_s"] == 2.01
    s = read_signal_arrays(out / "signals.csv")
    pressed = (s["t_s"] > 0.6) & (s["t_s"] < 1.5)
    assert np.all(s["brake_pedal_force_n"][pressed] == 100.0) and s["master_cylinder_bar"][pressed].max() > 5.0
