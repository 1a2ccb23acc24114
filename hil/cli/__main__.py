"""python -m hil.cli: the hil-bench command line."""

from hil.cli import console

console()
