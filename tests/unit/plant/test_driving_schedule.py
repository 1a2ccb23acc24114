"""Figures of the builtin driving schedules and exactness of the fast lookup."""

import math

import numpy as np
import pytest

from hil.io.files.schedule import load_schedule
from hil.plant.driving_schedule import (
    BUILTIN,
    Schedule,
    ScheduleError,
    nedc,
    paper_two_decelerations,
    validate,
)

KMH = 1 / 3.6


def _arrays(schedule: Schedule) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(schedule.time_s), np.asarray(schedule.speed_mps)


# --- regulatory cycles (figures from /work/shared/data/cycles/README.md) ---------------------------


@pytest.mark.parametrize(
    ("name", "samples", "distance_km", "max_kmh"),
    [
        ("udds", 1370, 11.990, 91.25),
        ("hwfet", 766, 16.507, 96.40),
        ("us06", 601, 12.888, 129.23),
        ("wltc3b", 1801, 23.266, 131.3),
    ],
)
def test_regulatory_cycle_figures(name, samples, distance_km, max_kmh):
    schedule = load_schedule(name)
    assert schedule.name == name
    assert len(schedule.time_s) == samples
    assert schedule.duration_s == samples - 1
    assert schedule.distance_m / 1000 == pytest.approx(distance_km, abs=0.01)
    assert schedule.max_speed_mps / KMH == pytest.approx(max_kmh, abs=0.01)
    assert schedule.source


def test_udds_peak_at_240_s():
    udds = load_schedule("udds")
    assert len(udds.time_s) == 1370
    assert udds.distance_m / 1000 == pytest.approx(11.99, abs=0.01)
    assert udds.max_speed_mps / KMH == pytest.approx(91.25, abs=0.01)
    assert udds.time_of_max_speed_s == 240.0


def test_builtin_names():
    assert BUILTIN == ("udds", "hwfet", "us06", "wltc3b", "nedc", "paper")
    for name in BUILTIN:
        assert load_schedule(name).name == name


# --- NEDC ------------------------------------------------------------------------------------------


def test_nedc_totals():
    cycle = nedc()
    assert cycle.duration_s == 1180.0
    assert len(cycle.time_s) == 1181
    # R83: 4 x 1.013 km + 6.955 km = 11.007 km; the polyline integrates to 11.013 km.
    assert cycle.distance_m / 1000 == pytest.approx(11.007, abs=0.01)
    assert cycle.max_speed_mps / KMH == pytest.approx(120.0, abs=1e-9)


def test_nedc_ece15_and_eudc_segments():
    t, v = _arrays(nedc())
    ece_km = [np.trapezoid(v[k * 195 : k * 195 + 196], t[k * 195 : k * 195 + 196]) / 1000 for k in range(4)]
    assert ece_km == pytest.approx([1.013] * 4, abs=0.005)
    assert np.trapezoid(v[780:], t[780:]) / 1000 == pytest.approx(6.955, abs=0.005)
    assert v[780:].max() / KMH == pytest.approx(120.0)
    assert v[:780].max() / KMH == pytest.approx(50.0)


@pytest.mark.parametrize(
    ("t_s", "kmh"),
    [
        (0, 0),
        (11, 0),
        (15, 15),
        (23, 15),
        (25, 10),
        (28, 0),
        (49, 0),
        (54, 15),
        (56, 15),
        (61, 32),
        (85, 32),
        (93, 10),
        (96, 0),
        (117, 0),
        (143, 50),
        (155, 50),
        (163, 35),
        (176, 35),
        (178, 32),
        (185, 10),
        (188, 0),
        (195, 0),
        (195 + 143, 50),
        (780 + 61, 70),
        (780 + 111, 70),
        (780 + 119, 50),
        (780 + 286, 100),
        (780 + 336, 120),
        (780 + 346, 120),
        (780 + 362, 80),
        (780 + 370, 50),
        (1160, 0),
    ],
)
def test_nedc_regulation_points(t_s, kmh):
    assert nedc().speed_at(t_s) / KMH == pytest.approx(kmh, abs=1e-9)


def test_nedc_ece15_first_acceleration_rate():
    # R83 Table 1, operation 2: 0 -> 15 km/h at 1.04 m/s^2.
    assert nedc().accel_at(12.5) == pytest.approx(1.04, abs=0.005)


# --- paper schedule --------------------------------------------------------------------------------


def _stops_from_above(schedule: Schedule, above_kmh: float = 20.0) -> int:
    """Count falls from above `above_kmh` down to standstill."""
    count, armed = 0, False
    for v in schedule.speed_mps:
        if v > above_kmh * KMH:
            armed = True
        elif v == 0.0 and armed:
            count, armed = count + 1, False
    return count


def test_paper_schedule_has_two_decelerations_gentle_then_hard():
    paper = paper_two_decelerations()
    assert _stops_from_above(paper) == 2
    t, v = _arrays(paper)
    slopes = np.diff(v) / np.diff(t)
    decels = -slopes[slopes < 0]
    assert len(decels) == 2
    assert 0.5 <= decels[0] <= 0.7
    assert 2.0 <= decels[1] <= 3.0


def test_paper_schedule_shape():
    paper = paper_two_decelerations()
    assert paper.time_s[0] == 0.0
    assert paper.speed_at(2.5) == 0.0
    assert paper.speed_at(20.0) / KMH == pytest.approx(50.0)
    assert paper.speed_at(30.0) / KMH == pytest.approx(50.0)
    assert paper.max_speed_mps / KMH == pytest.approx(60.0)
    assert paper.speed_mps[-1] == 0.0
    assert paper.time_s[-1] - paper.time_s[-2] == pytest.approx(6.0)


# --- lookup --------------------------------------------------------------------------------------


def test_speed_at_equals_numpy_interp_on_udds():
    udds = load_schedule("udds")
    t, v = _arrays(udds)
    times = np.random.default_rng(2002).uniform(0.0, udds.duration_s, 10_000)
    got = np.array([udds.speed_at(float(x)) for x in times])
    np.testing.assert_allclose(got, np.interp(times, t, v), rtol=0, atol=1e-12)
    # Knots themselves come back exactly.
    assert all(udds.speed_at(float(x)) == y for x, y in zip(t, v))


def test_speed_at_returns_python_float():
    assert type(load_schedule("udds").speed_at(100.3)) is float


def test_speed_at_clamps_outside_the_schedule():
    schedule = Schedule.from_samples("ramp", [0, 10], [3.0, 7.0], "test", where="test")
    assert schedule.speed_at(-5.0) == 3.0
    assert schedule.speed_at(0.0) == 3.0
    assert schedule.speed_at(10.0) == 7.0
    assert schedule.speed_at(1e6) == 7.0
    assert schedule.speed_at(2.5) == pytest.approx(4.0, abs=1e-12)
    assert schedule.preview(5.0, 2.5) == pytest.approx(schedule.speed_at(7.5), abs=0)
    assert schedule.preview(9.0, 5.0) == 7.0


def test_accel_at_equals_segment_slope_on_udds():
    udds = load_schedule("udds")
    t, v = _arrays(udds)
    slope = np.diff(v) / np.diff(t)
    rng = np.random.default_rng(7)
    segment = rng.integers(0, len(slope), 2000)
    times = t[segment] + rng.uniform(0.0, 1.0, len(segment))
    got = np.array([udds.accel_at(float(x)) for x in times])
    np.testing.assert_allclose(got, slope[segment], rtol=0, atol=1e-12)
    # At a knot the right-hand segment applies; outside the schedule the target is steady.
    assert udds.accel_at(float(t[100])) == pytest.approx(slope[100], abs=1e-12)
    assert udds.accel_at(-1.0) == 0.0
    assert udds.accel_at(udds.duration_s) == 0.0


def test_off_grid_knot_is_approximated_within_one_cell():
    schedule = Schedule.from_samples("tri", [0.0, 1.03, 2.0], [0.0, 1.03, 0.0], "test", where="test")
    # Away from the knot's 0.05 s cell the lookup is exact; inside it the corner is cut.
    assert schedule.speed_at(0.5) == pytest.approx(0.5, abs=1e-12)
    assert schedule.speed_at(1.5) == pytest.approx(np.interp(1.5, [0, 1.03, 2], [0, 1.03, 0]), abs=1e-12)
    assert abs(schedule.speed_at(1.03) - 1.03) < 0.05


def test_from_samples_shifts_time_to_zero_and_derived_figures():
    schedule = Schedule.from_samples("s", [100.0, 101.0, 103.0], [0.0, 2.0, 2.0], "test", where="test")
    assert schedule.time_s == (0.0, 1.0, 3.0)
    assert schedule.duration_s == 3.0
    assert schedule.distance_m == pytest.approx(1.0 + 4.0)
    assert schedule.max_speed_mps == 2.0
    assert schedule.time_of_max_speed_s == 1.0


def test_direct_construction_must_start_at_zero():
    with pytest.raises(ScheduleError, match="starts at 5"):
        Schedule("late", (5.0, 6.0), (0.0, 1.0), "test")


# --- validate ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("time_s", "speed_mps", "row", "words"),
    [
        ([0.0], [0.0], None, "at least 2"),
        ([0, 1, math.nan], [0, 0, 0], 3, "not finite"),
        ([0, 1, 2], [0, math.inf, 0], 2, "not finite"),
        ([0, 1, 1], [0, 0, 0], 3, "duplicate"),
        ([0, 2, 1], [0, 0, 0], 3, "decreasing"),
        ([0, 1, 2, 3], [0, 0, 0, -0.1], 4, "negative"),
        ([0, 1], [0, 251 / 3.6], 2, "above 250 km/h"),
    ],
)
def test_validate_names_where_and_row(time_s, speed_mps, row, words):
    with pytest.raises(ScheduleError) as caught:
        validate(time_s, speed_mps, "cycle.csv")
    message = str(caught.value)
    assert message.startswith("cycle.csv:")
    assert words in message
    if row is not None:
        assert f"data row {row}:" in message


def test_validate_accepts_a_late_start_and_250_kmh():
    validate([3.0, 4.0], [0.0, 250 / 3.6], "ok.csv")


def test_validate_cites_file_lines_when_given():
    with pytest.raises(ScheduleError, match=r"^f\.csv: line 17: speed -1 m/s is negative$"):
        validate([0, 1], [0, -1], "f.csv", line_numbers=[12, 17])
