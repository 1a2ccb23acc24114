"""Package data: driving schedules; in an installed wheel also the project's configs/ and dbc/."""

from pathlib import Path

_HERE = Path(__file__).resolve().parent


def project_dir(name: str) -> Path:
    """configs or dbc: the source tree's (a clone, an editable install), else the copy a wheel installs
    as hil/data/<name> (pyproject.toml maps them there)."""
    tree = _HERE.parents[1] / name
    return tree if tree.is_dir() else _HERE / name
