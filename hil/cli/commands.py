"""The hil-bench commands: each takes the parsed arguments and returns the exit code."""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path

from hil.data import project_dir
from hil.errors import (
    ConfigError,
    UsageError,
    one_line,
)  # the rest is imported where used: signals are handled from the start

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
FUEL_DENSITY_G_PER_L = 745.0  # petrol, for l/100 km
EXIT_INTERRUPTED = 130  # SIGINT/SIGTERM before a scenario's end (128 + SIGINT, as shells report it)


def simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from hil.io.files.config import load_vehicle
    from hil.io.files.schedule import load_schedule
    from hil.runtime.summary import energy
    from hil.simulate import drive
    from hil.units import KMH_PER_MPS

    cfg = load_vehicle(args.vehicle)
    sched = load_schedule(args.schedule)
    trace = drive(cfg, sched, dt_s=args.dt)
    e = energy(trace.final)
    err = (trace["target_speed_mps"] - trace["speed_mps"]) * KMH_PER_MPS
    km = e["distance_km"]
    rows = [
        ("vehicle", cfg.name),
        ("schedule", f"{sched.name} ({sched.duration_s:.0f} s, {sched.distance_m / 1e3:.3f} km)"),
        ("distance_km", f"{km:.3f}"),
        ("speed_error_rms_kmh", f"{np.sqrt(np.mean(err**2)):.3f}"),
        ("speed_error_max_kmh", f"{np.abs(err).max():.3f}"),
        ("traction_energy_wh", f"{e['traction_energy_wh']:.1f}"),
        ("braking_energy_wh", f"{e['braking_energy_wh']:.1f}"),
        ("friction_energy_wh", f"{e['friction_energy_wh']:.1f}"),
        ("fuel_g", f"{e['fuel_g']:.1f}"),
        ("fuel_l_per_100km", f"{e['fuel_g'] / FUEL_DENSITY_G_PER_L / (km / 100.0):.2f}" if km > 0 else "-"),
        ("soc_start_pct", f"{cfg.soc_initial_pct:.2f}"),
        ("soc_end_pct", f"{e['soc_end']:.2f}"),
    ]
    print("plant-only run (driver model, conventional brakes, no BCU):")
    for key, value in rows:
        print(f"  {key:22s} {value}")
    return EXIT_OK


BENCH_DIR = project_dir("configs") / "bench"


def _vcan0_usable() -> bool:
    from hil.io.can.bus import BusError, BusSettings, open_bus

    try:
        open_bus(BusSettings("socketcan", "vcan0")).shutdown()
        return True
    except BusError:
        return False


def _bench_config(args: argparse.Namespace):
    """The bench configuration: --config FILE, or auto (vcan0 when it is up, else the embedded default),
    with the command line's bus, clock and BCU options on top."""
    import dataclasses

    from hil.config import BusConfig
    from hil.io.files.config import load_bench

    path = args.config
    if path in (None, "auto"):
        path = BENCH_DIR / ("vcan0.yaml" if _vcan0_usable() else "embedded.yaml")
    bench = load_bench(path)
    if args.interface or args.channel or args.bitrate or args.bus_option:
        if bench.bus is None and not args.interface:
            raise ConfigError(
                f"{path}: the embedded bench has no bus: --channel, --bitrate and --bus-option need --interface too"
            )
        base = bench.bus or BusConfig(args.interface, "vcan0" if args.interface == "socketcan" else None, None, {})
        bus = BusConfig(
            args.interface or base.interface,
            args.channel or base.channel,
            args.bitrate or base.bitrate,
            {**base.options, **dict(args.bus_option)},
        )
        mode = "spawn" if bench.bcu.mode == "embedded" else bench.bcu.mode
        bench = dataclasses.replace(bench, bus=bus, bcu=dataclasses.replace(bench.bcu, mode=mode))
    for key in ("clock",):
        if getattr(args, key, None):
            bench = dataclasses.replace(bench, **{key: getattr(args, key)})
    if getattr(args, "bcu", None):
        bench = dataclasses.replace(bench, bcu=dataclasses.replace(bench.bcu, mode=args.bcu))
    return bench, Path(path)


def _resolve(args: argparse.Namespace, codec_bitrate: int | None):
    """For `bcu`: the bus from --config (or vcan0), with the command line's options on top."""
    from hil.io.can.bus import BusSettings
    from hil.io.files.config import load_bench

    bench = load_bench(args.config) if args.config else None
    bus = bench.bus if bench is not None and bench.bus is not None else None
    settings = BusSettings(
        args.interface or (bus.interface if bus else "socketcan"),
        args.channel or (bus.channel if bus else "vcan0"),
        args.bitrate or (bus.bitrate if bus else None) or codec_bitrate,
        {**(bus.options if bus else {}), **dict(args.bus_option)},
    )
    return bench, settings


def _scenario(ref: str):
    from hil.runtime.plan import load_scenario_ref

    return load_scenario_ref(ref)  # a path, or a name (udds, cycles/us06_30kw_I, paper.yaml) under configs/scenarios/


def _print_summary(summary: dict) -> None:
    for key, value in summary.items():
        if key in ("record", "setup_error"):  # the record is printed above it; setup errors below it
            continue
        if key == "criteria":
            for result in value:
                print(f"  {'criterion':22s} {result['message']}")
            continue
        if key == "criteria_not_evaluated" and not value:
            continue
        if key == "faults":
            for f in value:
                seen = "not detected" if f["detected_s"] is None else f"detected after {f['reaction_s']:.3f} s"
                when = "never started" if f["start_s"] is None else f"{f['start_s']:.3f}-{f['end_s']:.3f} s, {seen}"
                print(f"  {'fault':22s} {f['name']}: {when}")
            continue
        if key == "fault_hits" and not value:
            continue
        if isinstance(value, float):
            value = f"{value:.3f}"
        print(f"  {key:22s} {value}")


def _run_and_report(
    bench,
    scenario,
    scenario_dir,
    out: Path | None,
    default_name: str,
    stop,
    then_idle=False,
    status=None,
    speed: float = 1.0,
    attachments=(),
) -> int:
    from hil.runtime import session

    if stop.is_set():
        print("hil-bench: stopped before the run started (nothing recorded)", file=sys.stderr)
        return EXIT_INTERRUPTED
    summary = session.run(
        bench,
        scenario,
        out or _default_out(default_name),
        scenario_dir,
        stop,
        then_idle,
        status,
        speed,
        unique_out=out is None,
        attachments=attachments,
    )
    if status is not None and sys.stderr.isatty():
        print(file=sys.stderr)  # end the status line before the summary
    print(f"run record: {summary['record'] or 'none (nothing ran)'}")
    _print_summary(summary)
    if summary.get("record_error"):
        print(f"hil-bench: {one_line(summary['record_error'])}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if summary["setup_error"]:
        print(f"hil-bench: {one_line(summary['failed_checks'][0])}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if summary.get("interrupted"):
        print(
            "hil-bench: interrupted before the scenario's end (the record is complete up to the stop)", file=sys.stderr
        )
        return EXIT_INTERRUPTED
    return EXIT_OK if summary["verdict"] == "pass" or stop.is_set() and scenario is None else EXIT_FAILED


# SIGTERM and SIGINT set this from the first moment of run, daemon, replay and bcu (main installs the
# handler before the slow imports): a stop during start-up is a clean stop, never a kill or a traceback
STOP = threading.Event()
STOPPABLE = ("run", "daemon", "replay", "bcu")


def _with_faults(scenario, specs: list[str]):
    """The scenario with the command line's --fault options added (checked as the scenario's own)."""
    if not specs:
        return scenario
    import dataclasses

    from hil.faults import check_faults, fault_from_spec, parse_faults
    from hil.io.files.config import bus_info
    from hil.io.record.schema import COLUMNS

    added: list = []
    for spec in specs:
        added += parse_faults([fault_from_spec(spec)], f"--fault {spec!r}", COLUMNS, bus_info())
    faults = (*scenario.faults, *added)
    check_faults(faults, f"scenario {scenario.name} with --fault", scenario.duration_s)
    return dataclasses.replace(scenario, faults=faults)


class Progress:
    """A progress bar on stderr while a run goes (a session attachment): simulated time against the run's,
    the real-time factor and the time left, from a thread that reads the bench's step count (a plain int)
    every PROGRESS_S; made only where stderr is a terminal."""

    PROGRESS_S = 0.2

    def __init__(self) -> None:
        self._done = threading.Event()
        self._thread: threading.Thread | None = None

    @staticmethod
    def wanted() -> list[Progress]:
        return [Progress()] if sys.stderr.isatty() else []

    def attach(self, run) -> None:
        if run.planned_steps is None:
            return  # until stopped: nothing to measure against (the daemon has its status line)
        self._thread = threading.Thread(target=self._show, args=(run,), name="hil-progress", daemon=True)
        self._thread.start()

    def _show(self, run) -> None:
        import os
        import time

        from tqdm import tqdm

        dt = run.core.dt
        total = int(round(run.planned_steps * dt))
        try:
            known = os.get_terminal_size(sys.stderr.fileno()).columns > 0
        except OSError:
            known = False
        bar = tqdm(
            total=total,
            unit="s",
            file=sys.stderr,
            dynamic_ncols=known,
            ncols=None if known else 100,  # a terminal that does not say its width (a bare pty): a common one
            desc=run.scenario.name if run.scenario else "run",
            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n}/{total} s simulated [{elapsed}<{remaining}{postfix}]",
        )
        # the factor is counted from the first step seen (the start-up is no simulated time), or, for a run
        # done before the first update, from here
        since = (time.perf_counter(), 0)

        def show(k: int) -> None:
            wall = time.perf_counter() - since[0]
            if wall > 0 and k > since[1]:
                bar.set_postfix_str(f"{(k - since[1]) * dt / wall:.1f}x real time", refresh=False)
            bar.update(min(int(k * dt), total) - bar.n)

        try:
            while not self._done.wait(self.PROGRESS_S):
                k = run.core.k
                if k and not since[1]:
                    since = (time.perf_counter(), k)
                show(k)
            show(run.core.k)
        finally:
            bar.close()

    def detach(self) -> None:
        self._done.set()
        if self._thread is not None:
            self._thread.join(5.0)


def faults(args: argparse.Namespace) -> int:
    from hil.faults import FAULT_GRAMMAR, table

    rows = table()
    width = max(len(r[0]) for r in rows)
    for name, doc, params in rows:
        print(f"{name:{width}s}  {doc}")
        print(f"{'':{width}s}    parameters: {params}")
    print(f"\n--fault {FAULT_GRAMMAR}")
    print("in a scenario: faults: [{target, kind, PARAMETERS, at_s | when: {signal, gt|lt}, for_s | until_s}]")
    return EXIT_OK


def _default_out(name: str) -> Path:
    """runs/<name>-<date>-<time>: a name is never a path (`../x`, `/abs/x` stay under runs/), and with the
    stamp, the -2..-999 of a taken name and .partial (RunRecorder) it fits in a 255-byte NAME_MAX."""
    import re
    import time

    stamp = time.strftime("%Y%m%d-%H%M%S")
    room = 255 - len(f"-{stamp}-999.partial")
    safe = re.sub(r"[^A-Za-z0-9._-]", "_", name).lstrip(".")[:room] or "run"  # ASCII: a byte a character
    return Path("runs") / f"{safe}-{stamp}"


def _out(args: argparse.Namespace) -> Path | None:
    import os

    if args.out is not None and not args.out.strip():
        raise UsageError("--out: empty (leave it out for the default runs/<scenario>-<date>-<time>)")
    if not args.out:
        return None
    out = Path(args.out)
    # a component beyond NAME_MAX (255 bytes) is ENAMETOOLONG at its first stat: a message, not a traceback;
    # the last one is written as <name>.partial first (RunRecorder), so it has 8 bytes less
    for i, part in enumerate(out.parts):
        size = len(os.fsencode(part))
        limit = 255 - len(".partial") if i == len(out.parts) - 1 else 255
        if size > limit:
            raise UsageError(
                f"--out {args.out[:40]}...: {part[:40]}... is {size} bytes, more than the {limit} a "
                f"{'record directory' if limit < 255 else 'directory'} name may have"
            )
    return out


def run(args: argparse.Namespace) -> int:
    import logging

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    scenario, scenario_dir = _scenario(args.scenario)
    import dataclasses

    overrides = {k: getattr(args, k) for k in ("algorithm", "blending") if getattr(args, k)}
    scenario = dataclasses.replace(scenario, **overrides)
    scenario = _with_faults(scenario, args.fault)
    bench, _ = _bench_config(args)
    print(
        f"hil-bench run: {scenario.name} ({scenario.description}), clock {bench.clock}, BCU {bench.bcu.mode}"
        + (f" on {bench.bus.interface} {bench.bus.channel}" if bench.bus else " on an in-process bus (hil_handover)")
    )
    return _run_and_report(
        bench, scenario, scenario_dir, _out(args), scenario.name, STOP, attachments=Progress.wanted()
    )


def _control(args: argparse.Namespace) -> list:
    """The control API the daemon serves (its socket bound now: a taken port fails before any record)."""
    if not args.control:
        for option in ("control_bind", "control_socket"):
            if getattr(args, option):
                raise UsageError(f"--{option.replace('_', '-')}: needs --control")
        if args.allow_remote:
            raise UsageError("--allow-remote: needs --control")
        return []
    from hil.control.server import Control, listen

    where = listen(args.control_bind, args.control_socket, args.allow_remote)
    if where.remote:
        print(
            f"hil-bench: warning: the control API listens on {where.url}, beyond this host (--allow-remote): anyone "
            "who reaches it reads the bench, and the token crosses the network in clear; keep it on a trusted network",
            file=sys.stderr,
            flush=True,
        )
    return [Control(where)]


def daemon(args: argparse.Namespace) -> int:
    import dataclasses
    import logging

    from hil.units import fraction_to_pct, mps_to_kmh

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    bench, _ = _bench_config(args)
    bench = dataclasses.replace(bench, clock="realtime")  # a daemon serves a live bus
    scenario, scenario_dir = _scenario(args.scenario) if args.scenario else (None, None)
    if args.fault:
        if scenario is None:
            raise UsageError("--fault: needs --scenario (the bench at rest has no run to inject into)")
        scenario = _with_faults(scenario, args.fault)
    stop = STOP
    tty = sys.stderr.isatty()
    attachments = _control(args)

    def status(core) -> None:  # every second: in place on a terminal, a line every 10 s into a log
        s = core.state
        line = (
            f"t {core.t:8.1f} s  v {mps_to_kmh(s.speed_mps):6.1f} km/h  SOC {fraction_to_pct(s.soc):5.1f} %  "
            f"P_mc {s.master_cylinder_bar:5.1f} bar  BCU {'ok' if core.bcu_healthy else 'FAIL-SAFE'}"
        )
        if tty:
            print(f"\r{line}  ", end="", file=sys.stderr, flush=True)
        elif round(core.t) % 10 == 0:
            print(line, file=sys.stderr, flush=True)

    where = f"{bench.bus.interface} {bench.bus.channel}" if bench.bus else "an in-process bus (hil_handover)"
    logging.getLogger("hil.daemon").info(
        "bench starting on %s, BCU %s, %s; SIGTERM or Ctrl-C stops",
        where,
        bench.bcu.mode,
        f"scenario {scenario.name}" if scenario else "at rest",
    )
    code = _run_and_report(
        bench,
        scenario,
        scenario_dir,
        _out(args),
        scenario.name if scenario else "daemon",
        stop,
        then_idle=scenario is None or args.then == "idle",
        status=status,
        attachments=attachments,
    )
    # a stop is how a daemon ends, mid-scenario too; a scenario that ran to its end and failed still says so
    return EXIT_OK if code == EXIT_INTERRUPTED else code


def replay(args: argparse.Namespace) -> int:
    import dataclasses
    import logging

    from hil.config import ReplayConfig, ScenarioConfig
    from hil.runtime.loop import MAX_SPEED, MIN_SPEED

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    trace = Path(args.trace).resolve()
    for option, value, ok in (
        ("--start", args.start, args.start is None or args.start >= 0),
        ("--end", args.end, args.end is None or args.end > (args.start or 0.0)),
        ("--max-gap", args.max_gap, args.max_gap > 0),
        ("--max-speed-error", args.max_speed_error, args.max_speed_error > 0),
    ):
        if not ok:
            raise UsageError(
                f"{option} {value:g}: must be > 0" + (" and after --start" if option == "--end" else "")
                if option != "--start"
                else f"--start {value:g}: must be >= 0"
            )
    if not MIN_SPEED <= args.speed <= MAX_SPEED:
        raise UsageError(f"--speed {args.speed:g}: must be within {MIN_SPEED:g}..{MAX_SPEED:g}")
    cfg = ReplayConfig(
        str(trace), args.format, args.dbc, args.signal, args.start, args.end, args.resample, args.max_gap
    )
    if args.scenario:
        scenario, scenario_dir = _scenario(args.scenario)
    else:  # the trace alone: the bench's vehicle and algorithm; its target speed, if it has one
        scenario, scenario_dir = (
            ScenarioConfig(
                f"replay-{trace.stem}",
                f"replay of {trace.name}",
                max_speed_error_kmh=args.max_speed_error,
                driver=cfg,
            ),
            None,
        )
    overrides = {k: getattr(args, k) for k in ("algorithm", "blending") if getattr(args, k)}
    scenario = dataclasses.replace(scenario, driver=cfg, **overrides)
    scenario = _with_faults(scenario, args.fault)
    bench, _ = _bench_config(args)
    if bench.clock == "lockstep" and args.speed != 1.0:
        raise UsageError(f"--speed {args.speed:g}: applies to --clock realtime (lockstep runs as fast as it can)")
    print(
        f"hil-bench replay: {trace} ({scenario.name}), clock {bench.clock}"
        + (f" at {args.speed:g}x" if bench.clock == "realtime" and args.speed != 1 else "")
    )
    return _run_and_report(
        bench, scenario, scenario_dir, _out(args), scenario.name, STOP, speed=args.speed, attachments=Progress.wanted()
    )


def _campaign_out(args: argparse.Namespace, name: str) -> Path:
    """--out, or campaigns/<name> (no date: the same campaign again resumes in the same directory)."""
    import re

    if args.out is not None:
        if not args.out.strip():
            raise UsageError("--out: empty (leave it out for the default campaigns/<the campaign's name>)")
        return Path(args.out)
    return Path("campaigns") / (re.sub(r"[^A-Za-z0-9._-]", "_", name).lstrip(".")[:200] or "campaign")


def campaign(args: argparse.Namespace) -> int:
    import logging
    import signal
    import time

    import distributed  # noqa: F401 - its import sets its loggers to INFO: a cluster's start and stop are no news
    from tqdm import tqdm

    from hil.io.files.campaign import load_campaign
    from hil.runtime.campaign import run_campaign

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    logging.getLogger("distributed").setLevel(logging.WARNING)
    # SIGTERM stops it as Ctrl-C does: the cluster is closed on the way out (a local one's workers with it),
    # and what did not finish runs when the campaign is resumed
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    spec = load_campaign(args.file)  # every point checked before the directory is touched
    out = _campaign_out(args, spec.name)
    print(f"hil-bench campaign: {spec.name} ({len(spec.points)} runs) -> {out}", flush=True)
    bar: list[tqdm] = []  # on a terminal only: nothing but the run lines in a log
    begun = time.perf_counter()

    def started(to_run: int, resumed: int, where: str) -> None:
        print(f"  {resumed} finished earlier, {to_run} to run on {where}", flush=True)
        if to_run and sys.stderr.isatty():
            bar.append(tqdm(total=to_run, unit="run", file=sys.stderr, dynamic_ncols=True))

    def finished(o) -> None:
        wall = f"{o.wall_s:.1f} s" if o.wall_s is not None else "-"
        line = f"{o.status:5s}  {o.name}  ({wall})" + (f": {o.error}" if o.error else "")
        if bar:
            bar[0].write(line, file=sys.stdout)
            bar[0].update()
        else:
            print(line, flush=True)

    try:
        result = run_campaign(spec, out, args.scheduler, args.workers, started, finished)
    finally:
        for b in bar:
            b.close()
    print(f"results: {result.csv}, {result.parquet}")
    if result.plot is not None:
        print(f"plot: {result.plot}")
    counts = {s: sum(o.status == s for o in result.outcomes) for s in ("pass", "fail", "error")}
    print(
        f"{len(result.outcomes)} runs: {counts['pass']} passed, {counts['fail']} failed, {counts['error']} raised "
        f"or did not run ({time.perf_counter() - begun:.1f} s)"
    )
    for o in result.failed:
        why = o.error or "; ".join(map(str, (o.summary or {}).get("failed_checks") or ())) or o.status
        print(f"hil-bench: run {o.name}: {o.status}: {one_line(why, 300)}", file=sys.stderr)
    return EXIT_FAILED if result.failed else EXIT_OK


def report(args: argparse.Namespace) -> int:
    from hil.io.record.report import ReportError, write_report

    try:
        written = write_report([Path(d) for d in args.runs], Path(args.out), args.title)
    except ReportError as e:
        print(f"hil-bench report: {one_line(e)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for path in written:
        print(path)
    return EXIT_OK


def _spin_s(given: float | None, configured: float | None) -> float:
    """The lockstep BCU's poll: --spin-s within BcuConfig.spin_s's range, else the bench config's, else its default."""
    import dataclasses

    from hil.config import BcuConfig

    field = next(f for f in dataclasses.fields(BcuConfig) if f.name == "spin_s")
    if given is None:
        return configured if configured is not None else float(field.default)  # type: ignore[arg-type]
    lo, hi = field.metadata["within"]
    if not lo <= given <= hi:
        raise UsageError(f"--spin-s {given:g}: must be within {lo:g} to {hi:g} s ({field.metadata['why']})")
    return given


def bcu(args: argparse.Namespace) -> int:
    import logging

    from hil.io.can.bus import BusError
    from hil.io.can.codec import Codec
    from hil.io.files.config import load_vehicle
    from hil.runtime import links

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    if args.parent_pid is not None:  # started by a bench: it stops when the bench is gone
        links.watch_parent(args.parent_pid, STOP)
    codec = Codec(args.dbc) if args.dbc else Codec()
    bench, settings = _resolve(args, codec.bitrate)
    cfg = load_vehicle(args.vehicle or (bench.vehicle if bench else "yeo2002_10kw"))
    algorithm = args.algorithm or (bench.bcu.algorithm if bench else "I")
    blending = args.blending or (bench.bcu.blending if bench else "closed")
    timeout_cycles = (
        args.timeout_cycles if args.timeout_cycles is not None else (bench.bcu.timeout_cycles if bench else 5.0)
    )
    spin_s = _spin_s(args.spin_s, bench.bcu.spin_s if bench else None)
    if not timeout_cycles > 1:
        raise UsageError(
            f"--timeout-cycles {timeout_cycles:g}: must exceed 1 (cycle times without a valid frame "
            "before the BCU goes fail-safe)"
        )
    if args.wait_for_go and not sys.stdin.readline():  # the bench ended the start: nothing to do
        return EXIT_OK
    try:
        node = links.bcu_node(settings, codec, cfg, algorithm, timeout_cycles, blending)
    except BusError as e:
        print(f"hil-bench bcu: {one_line(e)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    port = node.port
    log = logging.getLogger("hil.bcu")
    log.info(
        "BCU up: algorithm %s, %s blending, %s, %s",
        algorithm,
        blending,
        "lockstep" if args.lockstep else "realtime",
        settings.describe(),
    )
    try:
        if args.lockstep:
            links.serve_lockstep(node, STOP, spin_s=spin_s)
        else:
            links.serve_realtime(node, STOP)
    finally:
        port.close()
        log.info(
            "BCU down: %d cycles, %d in fail-safe, %d with regen, faults %s",
            node.stats.cycles,
            node.stats.failsafe_cycles,
            node.stats.regen_cycles,
            port.supervisor.counts(),
        )
    return EXIT_OK
