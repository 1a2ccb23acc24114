"""User schedule CSV files: unit handling and error messages that cite file and line."""

import pytest

from hil.io.files.schedule import load_schedule
from hil.plant.driving_schedule import BUILTIN, ScheduleError

# The reference schedule in SI: time [s], speed [m/s].
TIME_S = (0.0, 10.0, 30.0, 45.0, 60.0)
SPEED_MPS = (0.0, 5.0, 12.5, 12.5, 0.0)


def _write(tmp_path, name: str, text: str):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _csv(header: str, time_factor: float, speed_factor: float) -> str:
    rows = "".join(f"{t / time_factor!r},{v / speed_factor!r}\n" for t, v in zip(TIME_S, SPEED_MPS))
    return f"{header}\n{rows}"


@pytest.mark.parametrize(
    ("header", "time_factor", "speed_factor"),
    [
        ("time_s,speed_mps", 1.0, 1.0),
        ("time_s,speed_m/s", 1.0, 1.0),
        ("time_s,speed_kmh", 1.0, 1 / 3.6),
        ("Time_S , Speed_km/h ", 1.0, 1 / 3.6),
        ("time_s,speed_mph", 1.0, 0.44704),
        ("time_min,speed_kmh", 60.0, 1 / 3.6),
        ("TIME_MIN,SPEED_MPH", 60.0, 0.44704),
    ],
)
def test_units_all_load_to_the_same_schedule(tmp_path, header, time_factor, speed_factor):
    path = _write(tmp_path, "trip.csv", _csv(header, time_factor, speed_factor))
    schedule = load_schedule(path)
    assert schedule.name == "trip"
    assert schedule.time_s == pytest.approx(TIME_S, abs=1e-9)
    assert schedule.speed_mps == pytest.approx(SPEED_MPS, abs=1e-9)
    assert str(path) in schedule.source


def test_comments_blank_lines_extra_columns_and_time_shift(tmp_path):
    text = (
        "# recorded on the test track\n"
        "\n"
        "lap,time_s,grade_pct,speed_kmh\n"
        "# start\n"
        "1,100,0.5,0\n"
        "1,110,0.5,36\n"
        "\n"
        "1,130,0.0,0\n"
    )
    schedule = load_schedule(str(_write(tmp_path, "track.csv", text)))
    assert schedule.time_s == (0.0, 10.0, 30.0)
    assert schedule.speed_mps == pytest.approx((0.0, 10.0, 0.0))


def test_byte_order_mark_is_ignored(tmp_path):
    path = tmp_path / "bom.csv"
    path.write_bytes("time_s,speed_mps\n0,0\n1,1\n".encode("utf-8-sig"))
    assert load_schedule(path).speed_mps == (0.0, 1.0)


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("", 1, "empty file"),
        ("# only a comment\n\n", 1, "empty file"),
        ("# comment\ntime_s,speed_kmh\n", 2, "no data rows"),
        ("time_s,speed_kph\n0,0\n1,1\n", 1, "'speed_kph' (unknown unit)"),
        ("time_s,velocity\n0,0\n1,1\n", 1, "no speed column"),
        ("t,speed_kmh\n0,0\n1,1\n", 1, "no time column"),
        ("time_h,speed_kmh\n0,0\n1,1\n", 1, "'time_h' (unknown unit)"),
        ("time_s,time_min,speed_kmh\n0,0,0\n", 1, "several time columns"),
        ("time_s,speed_kmh\n0,0\n1,fast\n2,3\n", 3, "'fast' is not a number"),
        ("time_s,speed_kmh\n0,0\n# pause\n1,\n", 4, "'' is not a number"),
        ("time_s,speed_kmh\n0,0\n1\n", 3, "missing 'speed_kmh' cell"),
        ("time_s,speed_kmh\n0,0\n1,5\n# again\n1,6\n", 5, "duplicate"),
        ("time_s,speed_kmh\n0,0\n2,5\n1,6\n", 4, "decreasing"),
        ("time_s,speed_kmh\n0,0\n1,nan\n", 3, "not finite"),
        ("time_s,speed_kmh\n0,0\ninf,5\n", 3, "not finite"),
        ("time_s,speed_kmh\n0,0\n1,-3\n", 3, "negative"),
        ("time_s,speed_kmh\n0,0\n\n1,260\n", 4, "above 250 km/h"),
        ("time_s,speed_kmh\n0,0\n", 2, "at least 2"),
    ],
)
def test_bad_files_name_file_and_line(tmp_path, text, line, words):
    path = _write(tmp_path, "bad_cycle.csv", text)
    with pytest.raises(ScheduleError) as caught:
        load_schedule(path)
    message = str(caught.value)
    assert "bad_cycle.csv" in message
    assert f"line {line}" in message
    assert words in message


def test_unknown_unit_message_lists_accepted_units(tmp_path):
    path = _write(tmp_path, "kph.csv", "time_s,speed_kph\n0,0\n1,1\n")
    with pytest.raises(ScheduleError) as caught:
        load_schedule(path)
    message = str(caught.value)
    for unit in ("speed_mps", "speed_kmh", "speed_mph", "speed_m/s", "speed_km/h"):
        assert unit in message


def test_unknown_builtin_lists_the_builtins():
    with pytest.raises(ScheduleError) as caught:
        load_schedule("ftp75")
    message = str(caught.value)
    assert "'ftp75'" in message
    for name in BUILTIN:
        assert name in message


def test_builtin_names_are_case_insensitive():
    assert load_schedule(" UDDS ") is load_schedule("udds")
