"""What the fuzz tier's tests share: the seeds' makers, the settings, and the checks of a user's error and
of a CLI run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType

import can
from hypothesis import HealthCheck, event, settings

from hil.errors import HilError, one_line
from hil.io import mf4
from hil.io.can.codec import Codec

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
SCHEDULES = ROOT / "hil" / "data" / "schedules"
EMBEDDED = CONFIGS / "bench" / "embedded.yaml"
LOG_WRITERS = {"log": "CanutilsLogWriter", "asc": "ASCWriter", "blf": "BLFWriter", "mf4": "MF4Writer"}
T0 = 1_700_000_000.0  # epoch-like timestamps, as a live log has them
SHORT_S = 1.0  # the seed trace, schedule and logs: a CLI run of one costs little more than start-up

# in-process: many examples, cheap; through the CLI: a few, each a process (~1-4 s on a slow machine).
# HIL_FUZZ_SCALE=10 runs ten times as many (a deeper search, by hand; CI keeps the default)
SCALE = float(os.environ.get("HIL_FUZZ_SCALE", "1"))
IN_PROCESS = settings(
    max_examples=int(300 * SCALE),
    derandomize=True,  # the same examples every run: CI is reproducible, a failure stays found
    database=None,
    deadline=None,
    # scratch is a function-scoped fixture on purpose: it makes a fresh directory for each example
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.filter_too_much,
        HealthCheck.function_scoped_fixture,
    ],
)
THROUGH_CLI = settings(IN_PROCESS, max_examples=max(1, int(8 * SCALE)))


def examples(n: int) -> settings:
    """In-process settings with n examples (scaled): for readers slower or cheaper than most."""
    return settings(IN_PROCESS, max_examples=max(1, int(n * SCALE)))


# the modules whose messages this tier holds to the one-line rule (the others' are tested one by one in
# tests/unit/io/test_bad_input.py, xfail where a fix is due): add a module once its messages comply
CHECKED_MESSAGES = (
    "hil/io/files/",
    "hil/io/can/codec.py",
    "hil/io/can/signals.py",
    "hil/io/record/report.py",
    "hil/plant/driving_schedule.py",
)
MAX_MESSAGE_CHARS = 1000
# known bugs tolerated while their fix is pending: (exception, the file that raises it), each with a
# strict xfail test in tests/unit/io/test_bad_input.py; none now
KNOWN_BUGS: tuple[tuple[type[BaseException], str], ...] = ()


def raised_in(e: BaseException) -> str:
    """The file of the frame that raised e."""
    tb = e.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    if tb is None:
        return ""
    path = Path(tb.tb_frame.f_code.co_filename).resolve()
    return path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else str(path)


def known_bug(e: BaseException) -> bool:
    where = raised_in(e)
    return any(isinstance(e, kind) and where == path for kind, path in KNOWN_BUGS)


def check_user_error(e: HilError) -> None:
    """A user's error is one line a terminal shows as it is: no control characters, no file dumped."""
    message = str(e)
    assert message, f"{type(e).__name__} without a message"
    if raised_in(e).startswith(CHECKED_MESSAGES):
        assert one_line(message) == message, f"control characters in the message: {message!r}"
        assert len(message) < MAX_MESSAGE_CHARS, f"a {len(message)}-character message: {message[:300]!r}..."


class Hung(BaseException):
    """A reader ran past the watchdog (a BaseException: no reader's `except Exception` swallows it)."""


@contextmanager
def watchdog(seconds: float = 30.0) -> Iterator[None]:
    """A reader that loops forever on a corrupt file fails the test where it loops, instead of hanging
    the tier (SIGALRM: POSIX, the main thread, which is where pytest and its xdist workers run tests)."""

    def hung(signum: int, frame: FrameType | None) -> None:
        raise Hung(f"still reading after {seconds:g} s: a loop on a corrupt file?")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def short_schedule_csv() -> bytes:
    """A second of creeping forward: the driver model tracks it, so a run of it passes."""
    rows = [f"{t / 10:g},{t * 0.2:g}" for t in range(int(SHORT_S * 10) + 1)]
    return ("time_s,speed_kmh\n" + "\n".join(rows) + "\n").encode()


def short_trace_csv() -> bytes:
    rows = [f"{k * 0.02:.2f},{min(k, 20) * 0.5:g},0.1,{k * 0.2:g}" for k in range(int(SHORT_S / 0.02) + 1)]
    return ("time_s,master_cylinder_bar,accelerator,target_speed_kmh\n" + "\n".join(rows) + "\n").encode()


def bus_messages() -> list[can.Message]:
    """The bench's sensor frame every 10 ms with a vehicle frame before each (another message to skip)."""
    codec = Codec()
    out = []
    for k in range(int(SHORT_S / 0.01) + 1):
        t = T0 + k * 0.01
        vehicle = codec.encode(
            "BENCH_Vehicle", {"ClutchLocked": 1, "VehicleSpeed": 30.0, "MotorSpeed": 2000.0, "CvtRatio": 1.0}, k
        )
        sensor = codec.encode("BENCH_Sensor", {"MasterCylPressure": min(k, 50) * 0.4}, k)
        out.append(can.Message(timestamp=t - 0.002, arbitration_id=0x0B1, is_extended_id=False, data=vehicle))
        out.append(can.Message(timestamp=t, arbitration_id=0x0B0, is_extended_id=False, data=sensor))
    return out


def write_log(path: Path, messages: list[can.Message]) -> Path:
    """A log in the format of the path's extension, written by python-can's own writer."""
    if path.suffix == ".mf4":
        assert mf4(), "asammdf (hil-bench[test]) writes the MF4 seed"  # hil.io holds asammdf back until asked
    writer = getattr(can, LOG_WRITERS[path.suffix[1:]])(str(path))
    for m in messages:
        writer.on_message_received(m)
    writer.stop()
    return path


def cli(*args: str | os.PathLike[str], cwd: Path, timeout_s: float = 120.0) -> subprocess.CompletedProcess[str]:
    """hil-bench as a user runs it: its own process, its exit code and its output."""
    return subprocess.run(
        [sys.executable, "-m", "hil.cli", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1", "MPLBACKEND": "Agg"},
    )


def cli_stopped_after(*args: str | os.PathLike[str], cwd: Path, after_s: float) -> subprocess.CompletedProcess[str]:
    """A command that serves until stopped (`hil-bench bcu`): SIGTERM after `after_s` if it is still up,
    as a user's Ctrl-C would (a clean stop exits 0)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "hil.cli", *map(str, args)],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"},
    )
    try:
        out, err = proc.communicate(timeout=after_s)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def check_cli(result: subprocess.CompletedProcess[str], *records: Path) -> None:
    """Exit 0, 1 or 2, never a traceback, never a published record (`records`: the --out directories)
    without its summary (a <out>.partial/ left by a failed write is how an unfinished record looks)."""
    event(f"exit {result.returncode}")  # --hypothesis-show-statistics: how far the examples got
    shown = f"exit {result.returncode}\nstdout:\n{result.stdout[-2000:]}\nstderr:\n{result.stderr[-4000:]}"
    assert "Traceback" not in result.stderr, shown
    assert result.returncode in (0, 1, 2), shown
    if result.returncode == 2:  # a user's error: said in a line of its own
        assert any(line.startswith("hil-bench") for line in result.stderr.splitlines()), shown
    for out in records:
        if out.is_dir() and any(out.iterdir()):
            assert (out / "summary.json").is_file(), f"{out}: a record published without its summary\n{shown}"
