"""The fuzz tier's seeds: the shipped configuration, schedule, trace and DBC files, CAN logs written by
python-can's own writers, and one real run record; every generated input is a mutation of one of them."""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.fuzz.harness import EMBEDDED, LOG_WRITERS, bus_messages, cli, short_schedule_csv, write_log


@pytest.fixture(scope="session")
def logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    """candump, ASC, BLF and MF4 logs of the same frames, as python-can writes them."""
    d = tmp_path_factory.mktemp("logs")
    messages = bus_messages()
    return {ext: write_log(d / f"bus.{ext}", messages).read_bytes() for ext in LOG_WRITERS}


@pytest.fixture(scope="session")
def record(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One real record of a short run (the seed of the report's inputs)."""
    d = tmp_path_factory.mktemp("record")
    (d / "short.csv").write_bytes(short_schedule_csv())
    (d / "short.yaml").write_text("name: short\nschedule: short.csv\nduration_s: 1.0\n", encoding="utf-8")
    result = cli("run", "short.yaml", "--config", EMBEDDED, "--out", d / "run", cwd=d)
    assert result.returncode == 0, result.stderr
    return d / "run"


@pytest.fixture
def scratch(tmp_path: Path) -> Iterator[Callable[[], Path]]:
    """A fresh directory per hypothesis example (tmp_path is one per test, shared by its examples)."""
    made: list[tempfile.TemporaryDirectory[str]] = []

    def new() -> Path:
        t = tempfile.TemporaryDirectory(dir=tmp_path)
        made.append(t)
        return Path(t.name)

    yield new
    for t in made:
        t.cleanup()
