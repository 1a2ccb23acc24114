"""The hil-bench command line: `hil-bench COMMAND ...` (hil/cli/parser.py) runs hil/cli/commands.py."""

from __future__ import annotations

import argparse
import atexit
import os
import signal
import sys
from typing import NoReturn

from hil.cli.commands import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OK, STOP, STOPPABLE
from hil.cli.parser import build_parser
from hil.errors import HilError, one_line

__all__ = ["build_parser", "console", "main"]


def console() -> NoReturn:
    """The hil-bench script (and python -m hil.cli): main(), then out without CPython's finalization."""
    code = main()
    # every file is closed and every child reaped by now, and the threads left are daemons: the atexit
    # handlers run (logging's flush among them) and only the teardown of every module is skipped, which
    # with the compiled plant (numba, LLVM) loaded took 0.3-0.5 s of each run's wall time
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader gone (BrokenPipeError), or closed
            pass
    atexit._run_exitfuncs()
    os._exit(code)


def main(argv: list[str] | None = None) -> int:
    handlers = {sig: signal.signal(sig, lambda *_: STOP.set()) for sig in (signal.SIGTERM, signal.SIGINT)}
    args = build_parser().parse_args(argv)
    if args.command not in STOPPABLE:  # the others stop as Python does by default
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
        if STOP.is_set():
            return EXIT_INTERRUPTED
    try:
        return _main(args)
    finally:
        if args.command in STOPPABLE:  # a second Ctrl-C while Python shuts down must not change the exit code
            for sig in handlers:
                signal.signal(sig, signal.SIG_IGN)


def _main(args: argparse.Namespace) -> int:
    try:
        return args.func(args)
    except BrokenPipeError:  # `hil-bench simulate | head`: the reader has gone, which is no error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit's flush
        return EXIT_OK
    except HilError as e:  # a user-caused error: one line; anything else is a bug, with its traceback
        print(f"hil-bench: {one_line(e)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("hil-bench: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
