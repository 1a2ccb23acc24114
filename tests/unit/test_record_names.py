"""A scenario's name never becomes a path: the default record directory is runs/<sanitized name>-<stamp>,
within NAME_MAX; --out alone chooses a place, and one whose name is too long is a one-line error."""

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from hil.cli.commands import _default_out, _out
from hil.errors import HilError

ROOT = Path(__file__).resolve().parents[2]
EMBEDDED = ROOT / "configs" / "bench" / "embedded.yaml"
NAME_MAX = 255
STAMP = r"-\d{8}-\d{6}"


@pytest.mark.parametrize(
    ("name", "stem"),
    [
        ("udds", "udds"),
        ("cycles/us06_30kw_I", "cycles_us06_30kw_I"),
        ("../escape", "_escape"),
        ("/abs/x", "_abs_x"),
        ("..", "run"),
        (".hidden", "hidden"),
        ("", "run"),
        ("a b:c*?é\\d\n", "a_b_c____d_"),  # é is two bytes, one '_'
        ("paper_30kw_II.v2-rc", "paper_30kw_II.v2-rc"),
    ],
)
def test_the_default_record_directory_stays_under_runs(name, stem):
    out = _default_out(name)
    assert out.parent == Path("runs") and not out.is_absolute()
    assert re.fullmatch(re.escape(stem) + STAMP, out.name), out.name


def test_a_long_name_fits_name_max_with_the_suffixes_a_record_gets():
    out = _default_out("x" * 300)
    longest = f"{out.name}-999.partial"  # a taken name's -2..-999 and the writing record's .partial
    assert len(os.fsencode(longest)) <= NAME_MAX
    assert out.name.startswith("x" * 200)


@pytest.mark.parametrize(
    ("out", "fragment"),
    [
        ("x" * 300, "is 300 bytes, more than the 247 a record directory name may have"),
        ("runs/" + "y" * 248, "is 248 bytes, more than the 247"),
        ("é" * 124, "is 248 bytes"),  # bytes, not characters
        ("z" * 256 + "/run", "is 256 bytes, more than the 255 a directory name may have"),
    ],
)
def test_an_out_with_too_long_a_name_is_a_hil_error(out, fragment):
    with pytest.raises(HilError, match=re.escape(fragment)) as e:
        _out(argparse.Namespace(out=out))
    assert str(e.value).startswith("--out ")


def test_an_out_at_the_limit_is_used_as_given():
    for out in ("r" * 247, f"runs/{'s' * 247}", "../elsewhere/run", "/tmp/x"):
        assert _out(argparse.Namespace(out=out)) == Path(out)
    assert _out(argparse.Namespace(out=None)) is None


def _hil_run(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hil.cli", "run", *args, "--config", str(EMBEDDED)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )


def test_a_name_of_dot_dot_slash_records_under_runs(tmp_path):
    """`name: ../escape` on a real run: the record lands in <cwd>/runs/, nothing beside the working dir."""
    work = tmp_path / "work"
    work.mkdir()
    path = tmp_path / "escape.yaml"
    path.write_text(yaml.safe_dump({"name": "../escape", "schedule": "paper", "duration_s": 1.0}), encoding="utf-8")
    r = _hil_run(work, str(path))
    assert r.returncode == 0, r.stdout + r.stderr
    (record,) = (work / "runs").iterdir()
    assert re.fullmatch("_escape" + STAMP, record.name), record.name
    assert json.loads((record / "summary.json").read_text())["scenario"] == "../escape"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["escape.yaml", "work"]
    assert f"run record: runs/{record.name}" in r.stdout


def test_hil_bench_run_with_too_long_an_out_exits_2_in_one_line(tmp_path):
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump({"name": "short", "schedule": "paper", "duration_s": 1.0}), encoding="utf-8")
    r = _hil_run(tmp_path, str(path), "--out", "o" * 300)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hil-bench: --out ooo") and "300 bytes" in lines[0], r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.yaml"]
