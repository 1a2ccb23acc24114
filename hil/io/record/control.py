"""The control API's parts of a run record (docs/control.md): its token, its log of every request and
event, and the captures, each a file in the record directory."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO

TOKEN_FILE = "control_token"
LOG_FILE = "control.jsonl"
CAPTURE_DIR = "captures"


def write_token(record_dir: Path, token: str) -> Path:
    """The write token, readable by the bench's user alone (created 0600, never over an existing file)."""
    path = record_dir / TOKEN_FILE
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        os.fchmod(f.fileno(), 0o600)  # whatever the umask made of the mode
        f.write(token + "\n")
    return path


class ControlLog:
    """control.jsonl, appended a line at a time and flushed with each: a crash loses no entry written."""

    def __init__(self, record_dir: Path) -> None:
        self._file: IO[str] | None = open(record_dir / LOG_FILE, "a", encoding="utf-8")

    def write(self, line: str) -> None:
        if self._file is not None:
            self._file.write(line + "\n")
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def write_capture(record_dir: Path, capture_id: int | str, columns: Mapping[str, Sequence[float]]) -> Path:
    """captures/capture_<id>.csv: a header of the names, then a row a sample, each value as its repr."""
    folder = record_dir / CAPTURE_DIR
    folder.mkdir(exist_ok=True)
    path = folder / f"capture_{capture_id}.csv"
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(columns) + "\n")
        for values in zip(*columns.values()):
            f.write(",".join(map(repr, values)) + "\n")
    return path
