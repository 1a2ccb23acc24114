"""Campaign files (hil/io/files/campaign.py): the shipped ones load and expand, a bad one is one ConfigError
naming the file and the key, before any run (docs/campaigns.md)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hil.errors import ConfigError, HilError, one_line
from hil.io.files.campaign import load_campaign, write_vehicle
from hil.io.files.config import CONFIG_DIR, load_vehicle

CAMPAIGNS = sorted((CONFIG_DIR / "campaigns").glob("*.yaml"))
SCHEDULE = "time_s,speed_kmh\n0,0\n1,0\n5,30\n6,30\n11.5,0\n12,0\n"


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    """A short scenario (12 s, one stop) beside the campaign files of a test."""
    (tmp_path / "short_stop.csv").write_text(SCHEDULE)
    (tmp_path / "short.yaml").write_text("name: short\nschedule: short_stop.csv\nduration_s: 12.0\n")
    return tmp_path


def write(folder: Path, text: str, name: str = "c.yaml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("path", CAMPAIGNS, ids=lambda p: p.stem)
def test_shipped_campaigns_load(path):
    campaign = load_campaign(path)
    assert campaign.points and len({p.name for p in campaign.points}) == len(campaign.points)


def test_the_cycle_campaign_is_every_cycle_scenario_as_it_is():
    campaign = load_campaign(CONFIG_DIR / "campaigns" / "cycles.yaml")
    files = sorted((CONFIG_DIR / "scenarios" / "cycles").glob("*.yaml"))
    assert [p.name for p in campaign.points] == [f.stem for f in files]  # 5 cycles x 2 cars x 2 algorithms
    for point, f in zip(campaign.points, files):
        own = yaml.safe_load(f.read_text())
        assert point.scenario.algorithm == own["algorithm"] and point.vehicle_path.stem == own["vehicle"]
        assert not point.vehicle_overrides and point.columns == (("scenario", f.stem),)


def test_the_matrix_is_the_cross_product_with_names_from_its_values(folder):
    path = write(
        folder,
        """
name: v1v2
scenarios: [short]
vehicles: [yeo2002_10kw, yeo2002_30kw]
algorithms: [I, II]
overrides:
  plant.motor.max_torque_nm: [60, 80.0]
  v1_v2:
    - {regen.v1_kmh: 5, regen.v2_kmh: 15}
    - {label: paper, regen.v1_kmh: 10, regen.v2_kmh: 20}
  scenario.blending: [open]
  bench.rig.sensor_noise_bar: [0.1]
  faults: [[], ["pressure_sensor.offset:bar=5@8+1"]]
""",
    )
    campaign = load_campaign(path)
    assert len(campaign.points) == 2 * 2 * 2 * 2 * 2
    assert [a.name for a in campaign.axes] == [
        "scenario",
        "vehicle",
        "algorithm",
        "plant.motor.max_torque_nm",
        "v1_v2",
        "scenario.blending",
        "bench.rig.sensor_noise_bar",
        "faults",
    ]
    last = campaign.points[-1]  # the last axis varies fastest
    assert last.name == (
        "short__yeo2002_30kw__alg-II__max_torque_nm-80__v1_v2-paper__blending-open__sensor_noise_bar-0.1"
        "__faults-pressure_sensor.offset_bar_5_8_1"
    )
    assert campaign.points[0].name.endswith("__faults-none") and not campaign.points[0].scenario.faults
    assert last.vehicle_path == (CONFIG_DIR / "vehicle" / "yeo2002_30kw.yaml").resolve()
    assert last.vehicle_overrides == (("plant.motor.max_torque_nm", 80.0), ("regen.v1_kmh", 10), ("regen.v2_kmh", 20))
    assert last.scenario.algorithm == "II" and last.scenario.blending == "open"
    assert last.bench.rig.sensor_noise_bar == 0.1 and last.bench.clock == "lockstep"
    assert [f.name for f in last.scenario.faults] == ["pressure_sensor.offset"] and last.scenario.faults[0].at_s == 8
    assert dict(last.columns)["v1_v2"] == "paper" and dict(last.columns)["regen.v2_kmh"] == 20
    assert [p.name for p in load_campaign(path).points] == [p.name for p in campaign.points]  # deterministic


def test_a_vehicle_with_overrides_is_written_as_a_parameter_set_named_by_them(folder, tmp_path):
    path = write(folder, "scenarios: [short]\noverrides:\n  plant.motor.max_torque_nm: [50, 70]\n")
    a, b = load_campaign(path).points
    first, second = write_vehicle(a, tmp_path / "v"), write_vehicle(b, tmp_path / "v")
    assert first != second and write_vehicle(a, tmp_path / "v") == first  # the same changes, the same file
    car = load_vehicle(second)
    assert car.plant.motor.max_torque_nm == 70 and "plant.motor.max_torque_nm=70" in car.source
    assert load_vehicle(first).regen == load_vehicle("yeo2002_10kw").regen


def test_a_glob_takes_the_scenarios_it_matches_and_a_name_is_looked_up_beside_the_file_first(folder):
    (folder / "sub").mkdir()
    for n in ("b", "a"):
        (folder / "sub" / f"{n}.yaml").write_text(f"name: {n}\nschedule: ../short_stop.csv\nduration_s: 5\n")
    campaign = load_campaign(write(folder, "scenarios: [sub/*, short, paper]\n"))
    assert [p.name for p in campaign.points] == ["a", "b", "short", "paper"]
    assert campaign.points[0].scenario_dir == (folder / "sub").resolve()


SHORT = "scenarios: [short]\n"


@pytest.mark.parametrize(
    "text, expected",
    [
        ("- short\n", "(top level): expected a mapping"),
        ("scenario: [short]\n", "scenario: unknown key (known here: name, description, bench, scenarios"),
        ("name: x\n", "scenarios: missing key"),
        ("scenarios: []\n", "scenarios: expected a non-empty list"),
        ("scenarios: [nope]\n", "scenarios[0]: 'nope': no such scenario file"),
        ("scenarios: [short, short.yaml]\n", "scenarios[1]: 'short.yaml': short.yaml is in the list twice"),
        ("scenarios: [short\n", "not valid YAML at line"),
        (SHORT + "bench: nope\n", "bench: 'nope': no such file"),
        (SHORT + "algorithms: [I, III]\n", "algorithms[1]: must be I or II, got 'III'"),
        (SHORT + "algorithms: [I, I]\n", "algorithms[1]: the same run as algorithms[0]"),
        (SHORT + "vehicles: [yeo2002_10kw, nocar]\n", "vehicles[1]: nocar: no such file or vehicle parameter set"),
        (SHORT + "overrides: [1]\n", "overrides: expected a mapping of axes"),
        (
            SHORT + "overrides:\n  plant.motor.max_torque_nm: 60\n",
            "overrides.plant.motor.max_torque_nm: expected a non-empty list of values",
        ),
        (
            SHORT + "overrides:\n  plant.motor.max_torqe_nm: [60]\n",
            "overrides.plant.motor.max_torqe_nm[0]: plant.motor.max_torqe_nm: unknown key (known here: max_power_kw, "
            "max_torque_nm",
        ),
        (SHORT + "overrides:\n  plant.motr.max_torque_nm: [60]\n", "plant.motr: unknown key (known here: vehicle, "),
        (SHORT + "overrides:\n  plant.motor: [60]\n", "plant.motor: a section, not a parameter (known in it: "),
        (SHORT + "overrides:\n  plant.motor.max_torque_nm.x: [1]\n", "plant.motor.max_torque_nm: a parameter, not a"),
        (
            SHORT + "overrides:\n  plant.motor.max_torque_nm: [60, 5000]\n",
            "overrides.plant.motor.max_torque_nm[1] on yeo2002_10kw.yaml: plant.motor.max_torque_nm: 5000 N m is "
            "outside",
        ),
        (
            SHORT + "overrides:\n  regen.v1_kmh: [fast]\n",
            "overrides.regen.v1_kmh[0] on yeo2002_10kw.yaml: regen.v1_kmh: expected a number, got str 'fast'",
        ),
        (
            SHORT + "overrides:\n  plant.motor.max_torque_nm: [50, 50.0]\n",
            "[1]: the same run as overrides.plant.motor.max_torque_nm[0]",
        ),
        (
            SHORT + "overrides:\n  v1_v2: [{regen.v1_kmh: 30, regen.v2_kmh: 20}]\n",
            "overrides.v1_v2[0] on yeo2002_10kw.yaml: regen.v2_kmh: must be above v1_kmh (30 km/h)",
        ),
        (  # each fine alone (V2 20 above 15, V1 10 below 12), not together
            SHORT + "overrides:\n  regen.v1_kmh: [15]\n  regen.v2_kmh: [12]\n",
            "overrides.regen.v1_kmh[0] with overrides.regen.v2_kmh[0] on yeo2002_10kw.yaml: regen.v2_kmh: must be "
            "above v1_kmh (15 km/h)",
        ),
        (SHORT + "overrides:\n  v1_v2: [{regen.v1_kmh: 5}, 3]\n", "overrides.v1_v2[0]: a mapping among plain"),
        (SHORT + "overrides:\n  v1_v2: [{label: x}]\n", "overrides.v1_v2[0]: expected the keys this value sets"),
        (
            SHORT + "overrides:\n  v1_v2: [{label: a, regen.v1_kmh: 5}, {label: a, regen.v1_kmh: 6}]\n",
            "overrides.v1_v2[1]: the same run as overrides.v1_v2[0] (label 'v1_v2-a')",
        ),
        (SHORT + "overrides:\n  name: [x]\n", "overrides.name[0]: name: not a campaign override"),
        (
            SHORT + "overrides:\n  bench.clock: [realtime]\n",
            "overrides.bench.clock[0]: bench.clock: not a campaign override: a campaign runs in lockstep",
        ),
        (SHORT + "overrides:\n  bench.bcu.mode: [spawn]\n", "bench.bcu.mode: not a campaign override"),
        (SHORT + "overrides:\n  bench.rig.sensor_nois_bar: [1]\n", "bench.rig.sensor_nois_bar: unknown key"),
        (
            SHORT + "overrides:\n  bench.rig.sensor_noise_bar: [50]\n",
            "overrides.bench.rig.sensor_noise_bar[0]: bench: rig.sensor_noise_bar: 50 bar is outside 0..5 bar",
        ),
        (
            SHORT + "overrides:\n  scenario.name: [x]\n",
            "overrides.scenario.name[0]: scenario.name: a scenario override is one of scenario.schedule, ",
        ),
        (
            SHORT + "overrides:\n  scenario.grade_pct: [50]\n",
            "run short__grade_pct-50: scenario: grade_pct: must be <= 30",
        ),
        (
            SHORT + "overrides:\n  scenario.blending: [half]\n",
            "run short__blending-half: scenario: blending: must be closed, open or null",
        ),
        (SHORT + "overrides:\n  scenario.schedule: [nope]\n", "scenario.schedule: 'nope' is neither a builtin"),
        (SHORT + "overrides:\n  faults: [[], nonsense]\n", "overrides.faults[1]: expected a list of faults"),
        (SHORT + "overrides:\n  faults: [[nonsense]]\n", "overrides.faults[0][0]: --fault 'nonsense': expected"),
        (
            SHORT + "overrides:\n  faults: [[{target: nope, kind: stuck, at_s: 1}]]\n",
            "overrides.faults[0]: faults[0]: target: ",
        ),
        (
            SHORT + "overrides:\n  faults: [[pressure_sensor.stuck@100+1]]\n",
            "run short__faults-pressure_sensor."
            "stuck_100_1: faults[0] (pressure_sensor.stuck): at_s: 100 s is not within the run (12 s)",
        ),
    ],
)
def test_a_bad_campaign_file_is_one_error_naming_the_file_and_the_key(folder, text, expected):
    path = write(folder, text)
    with pytest.raises(ConfigError) as e:
        load_campaign(path)
    message = str(e.value)
    assert message.startswith(f"{path}: "), message
    assert expected in message, message
    assert one_line(message) == message  # printed in one line by the command line


def test_a_bench_that_is_not_embedded_lockstep_is_refused(folder):
    with pytest.raises(HilError, match=r"bench: .*vcan0.yaml runs a spawn BCU in lockstep: a campaign's runs go side"):
        load_campaign(write(folder, "scenarios: [udds]\nbench: vcan0\n"))
