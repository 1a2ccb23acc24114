"""The hil-bench command line."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from hil.data import project_dir
from hil.params import ConfigError  # the rest is imported where used: signals are handled from the start

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
EXIT_INTERRUPTED = 130  # SIGINT/SIGTERM before a scenario's end (128 + SIGINT, as shells report it)


def _simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from hil.io.files.config import load_vehicle
    from hil.io.files.schedule import load_schedule
    from hil.simulate import drive

    cfg = load_vehicle(args.vehicle)
    sched = load_schedule(args.schedule)
    trace = drive(cfg, sched, dt_s=args.dt)
    f = trace.final
    err = (trace["target_speed_mps"] - trace["speed_mps"]) * 3.6
    km = f.distance_m / 1e3
    rows = [
        ("vehicle", cfg.name),
        ("schedule", f"{sched.name} ({sched.duration_s:.0f} s, {sched.distance_m / 1e3:.3f} km)"),
        ("distance_km", f"{km:.3f}"),
        ("speed_error_rms_kmh", f"{np.sqrt(np.mean(err ** 2)):.3f}"),
        ("speed_error_max_kmh", f"{np.abs(err).max():.3f}"),
        ("traction_energy_wh", f"{f.traction_j / 3600:.1f}"),
        ("braking_energy_wh", f"{(f.friction_braking_j + f.powertrain_braking_j) / 3600:.1f}"),
        ("friction_energy_wh", f"{f.friction_braking_j / 3600:.1f}"),
        ("fuel_g", f"{f.fuel_g:.1f}"),
        ("fuel_l_per_100km", f"{f.fuel_g / 745.0 / (km / 100.0):.2f}" if km > 0 else "-"),
        ("soc_start_pct", f"{cfg.soc_initial_pct:.2f}"),
        ("soc_end_pct", f"{f.soc * 100:.2f}"),
    ]
    print("plant-only run (driver model, conventional brakes, no BCU):")
    for key, value in rows:
        print(f"  {key:22s} {value}")
    return EXIT_OK


def _bus_option(text: str) -> tuple[str, object]:
    """KEY=VALUE for an interface option; the value is read as YAML (numbers, true/false, strings)."""
    import yaml

    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key, yaml.safe_load(value)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {value}")
    return value


def add_bus_arguments(ap: argparse.ArgumentParser) -> None:
    g = ap.add_argument_group("CAN bus (python-can); these override the --config file")
    g.add_argument("--config", help="bench configuration YAML, e.g. configs/bench/vcan0.yaml; for run, daemon "
                                    "and replay 'auto' (the default) takes vcan0 when it is up, else the embedded "
                                    "bench; for bcu the file's bus (default: socketcan vcan0)")
    g.add_argument("--interface",
                   help="python-can interface: socketcan, udp_multicast, pcan, kvaser, vector, ...; 'auto' takes "
                        "python-can's own config file and environment (default: the config's bus; given with "
                        "the embedded config, the BCU is spawned on this bus)")
    g.add_argument("--channel", help="interface channel, e.g. vcan0, can0, PCAN_USBBUS1, or a multicast group "
                                     "(default: the config's)")
    g.add_argument("--bitrate", type=_positive_int, help="bit rate in bit/s (default: the DBC's, 500000)")
    g.add_argument("--bus-option", type=_bus_option, action="append", default=[], metavar="KEY=VALUE",
                   help="interface-specific option passed to python-can, repeatable (e.g. port=43114)")


def add_run_arguments(ap: argparse.ArgumentParser, clock: bool = True, algorithm: bool = True,
                      out: str = "runs/<scenario>-<date>-<time>") -> None:
    """The options a bench run shares across run, daemon and replay."""
    if clock:
        ap.add_argument("--clock", choices=("realtime", "lockstep"), help="override the config's clock")
    ap.add_argument("--bcu", choices=("embedded", "spawn", "external"), help="override the config's BCU mode")
    if algorithm:
        ap.add_argument("--algorithm", choices=("I", "II"), help="override the scenario's regen algorithm")
    ap.add_argument("--out", help=f"record directory (default: {out})")


BENCH_DIR = project_dir("configs") / "bench"
SCENARIO_DIR = project_dir("configs") / "scenarios"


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
            raise ConfigError(f"{path}: the embedded bench has no bus: --channel, --bitrate and --bus-option "
                              "need --interface too")
        base = bench.bus or BusConfig(args.interface, "vcan0" if args.interface == "socketcan" else None, None, {})
        bus = BusConfig(args.interface or base.interface, args.channel or base.channel,
                        args.bitrate or base.bitrate, {**base.options, **dict(args.bus_option)})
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
    settings = BusSettings(args.interface or (bus.interface if bus else "socketcan"),
                           args.channel or (bus.channel if bus else "vcan0"),
                           args.bitrate or (bus.bitrate if bus else None) or codec_bitrate,
                           {**(bus.options if bus else {}), **dict(args.bus_option)})
    return bench, settings


def _scenario(ref: str):
    from hil.io.files.config import load_scenario

    path = Path(ref)
    if not path.is_file():  # a name (udds, cycles/us06_30kw_I, paper.yaml) under configs/scenarios/
        named = SCENARIO_DIR / (ref if path.suffix in (".yaml", ".yml") else f"{ref}.yaml")
        path = named if named.is_file() else path
    return load_scenario(path), path.parent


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
        if isinstance(value, float):
            value = f"{value:.3f}"
        print(f"  {key:22s} {value}")


def _run_and_report(bench, scenario, scenario_dir, out: Path | None, default_name: str, stop, then_idle=False,
                    status=None, speed: float = 1.0) -> int:
    from hil.runtime import session

    if stop.is_set():
        print("hil-bench: stopped before the run started (nothing recorded)", file=sys.stderr)
        return EXIT_INTERRUPTED
    summary = session.run(bench, scenario, out or _default_out(default_name), scenario_dir, stop, then_idle, status,
                          speed, unique_out=out is None)
    if status is not None and sys.stderr.isatty():
        print(file=sys.stderr)  # end the status line before the summary
    print(f"run record: {summary['record']}")
    _print_summary(summary)
    if summary.get("record_error"):
        print(f"hil-bench: {summary['record_error']}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if summary["setup_error"]:
        print(f"hil-bench: {summary['failed_checks'][0]}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if summary.get("interrupted"):
        print("hil-bench: interrupted before the scenario's end (the record is complete up to the stop)",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK if summary["verdict"] == "pass" or stop.is_set() and scenario is None else EXIT_FAILED


# SIGTERM and SIGINT set this from the first moment of run, daemon, replay and bcu (main installs the
# handler before the slow imports): a stop during start-up is a clean stop, never a kill or a traceback
_STOP = threading.Event()
STOPPABLE = ("run", "daemon", "replay", "bcu")


def _default_out(name: str) -> Path:
    import time

    return Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def _out(args: argparse.Namespace) -> Path | None:
    if args.out is not None and not args.out.strip():
        raise ValueError("--out: empty (leave it out for the default runs/<scenario>-<date>-<time>)")
    return Path(args.out) if args.out else None


def _run(args: argparse.Namespace) -> int:
    import logging

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    scenario, scenario_dir = _scenario(args.scenario)
    if args.algorithm:
        import dataclasses
        scenario = dataclasses.replace(scenario, algorithm=args.algorithm)
    bench, _ = _bench_config(args)
    print(f"hil-bench run: {scenario.name} ({scenario.description}), clock {bench.clock}, BCU {bench.bcu.mode}"
          + (f" on {bench.bus.interface} {bench.bus.channel}" if bench.bus else " on an in-process virtual bus"))
    return _run_and_report(bench, scenario, scenario_dir, _out(args), scenario.name, _STOP)


def _daemon(args: argparse.Namespace) -> int:
    import dataclasses
    import logging

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    bench, _ = _bench_config(args)
    bench = dataclasses.replace(bench, clock="realtime")  # a daemon serves a live bus
    scenario, scenario_dir = _scenario(args.scenario) if args.scenario else (None, None)
    stop = _STOP
    tty = sys.stderr.isatty()

    def status(core) -> None:  # every second: in place on a terminal, a line every 10 s into a log
        s = core.state
        line = (f"t {core.t:8.1f} s  v {s.speed_mps * 3.6:6.1f} km/h  SOC {s.soc * 100:5.1f} %  "
                f"P_mc {s.master_cylinder_bar:5.1f} bar  BCU {'ok' if core.bcu_healthy else 'FAIL-SAFE'}")
        if tty:
            print(f"\r{line}  ", end="", file=sys.stderr, flush=True)
        elif round(core.t) % 10 == 0:
            print(line, file=sys.stderr, flush=True)

    where = f"{bench.bus.interface} {bench.bus.channel}" if bench.bus else "an in-process virtual bus"
    logging.getLogger("hil.daemon").info("bench starting on %s, BCU %s, %s; SIGTERM or Ctrl-C stops",
                                         where, bench.bcu.mode, f"scenario {scenario.name}" if scenario
                                         else "at rest")
    code = _run_and_report(bench, scenario, scenario_dir, _out(args), scenario.name if scenario else "daemon", stop,
                           then_idle=scenario is None or args.then == "idle", status=status)
    # a stop is how a daemon ends, mid-scenario too; a scenario that ran to its end and failed still says so
    return EXIT_OK if code == EXIT_INTERRUPTED else code


def _replay(args: argparse.Namespace) -> int:
    import dataclasses
    import logging

    from hil.config import ReplayConfig, ScenarioConfig
    from hil.runtime.loop import MAX_SPEED, MIN_SPEED

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    trace = Path(args.trace).resolve()
    for option, value, ok in (("--start", args.start, args.start is None or args.start >= 0),
                              ("--end", args.end, args.end is None or args.end > (args.start or 0.0)),
                              ("--max-gap", args.max_gap, args.max_gap > 0),
                              ("--max-speed-error", args.max_speed_error, args.max_speed_error > 0)):
        if not ok:
            raise ValueError(f"{option} {value:g}: must be > 0" + (" and after --start" if option == "--end" else "")
                             if option != "--start" else f"--start {value:g}: must be >= 0")
    if not MIN_SPEED <= args.speed <= MAX_SPEED:
        raise ValueError(f"--speed {args.speed:g}: must be within {MIN_SPEED:g}..{MAX_SPEED:g}")
    cfg = ReplayConfig(str(trace), args.format, args.dbc, args.signal, args.start, args.end, args.resample,
                       args.max_gap)
    if args.scenario:
        scenario, scenario_dir = _scenario(args.scenario)
    else:  # the trace alone: the bench's vehicle and algorithm; its target speed, if it has one
        scenario, scenario_dir = ScenarioConfig(
            f"replay-{trace.stem}", f"replay of {trace.name}", None, None, None, None, None, 0.0,
            args.max_speed_error, driver=cfg), None
    scenario = dataclasses.replace(scenario, driver=cfg, **({"algorithm": args.algorithm} if args.algorithm else {}))
    bench, _ = _bench_config(args)
    if bench.clock == "lockstep" and args.speed != 1.0:
        raise ValueError(f"--speed {args.speed:g}: applies to --clock realtime (lockstep runs as fast as it can)")
    print(f"hil-bench replay: {trace} ({scenario.name}), clock {bench.clock}"
          + (f" at {args.speed:g}x" if bench.clock == "realtime" and args.speed != 1 else ""))
    return _run_and_report(bench, scenario, scenario_dir, _out(args), scenario.name, _STOP,
                           speed=args.speed)


def _report(args: argparse.Namespace) -> int:
    from hil.io.record.report import ReportError, write_report

    try:
        written = write_report([Path(d) for d in args.runs], Path(args.out), args.title)
    except ReportError as e:
        print(f"hil-bench report: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for path in written:
        print(path)
    return EXIT_OK


def _bcu(args: argparse.Namespace) -> int:
    import logging

    from hil.bcu.node import INPUTS, BcuNode, geometry
    from hil.io.can.bus import BusError, open_bus
    from hil.io.can.port import CanPort
    from hil.io.can.codec import Codec
    from hil.io.files.config import load_vehicle

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    codec = Codec(args.dbc) if args.dbc else Codec()
    bench, settings = _resolve(args, codec.bitrate)
    cfg = load_vehicle(args.vehicle or (bench.vehicle if bench else "yeo2002_10kw"))
    algorithm = args.algorithm or (bench.bcu.algorithm if bench else "I")
    timeout_cycles = args.timeout_cycles if args.timeout_cycles is not None else (
        bench.bcu.timeout_cycles if bench else 5.0)
    if not timeout_cycles > 1:
        raise ValueError(f"--timeout-cycles {timeout_cycles:g}: must exceed 1 (cycle times without a valid frame "
                         "before the BCU goes fail-safe)")
    try:
        bus = open_bus(settings)
    except BusError as e:
        print(f"hil-bench bcu: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    port = CanPort(bus, codec, INPUTS, "BCU", timeout_cycles=timeout_cycles)
    node = BcuNode(port, cfg.regen, geometry(cfg), algorithm)
    stop = _STOP
    logging.getLogger("hil.bcu").info("BCU up: algorithm %s, %s, %s", algorithm,
                                      "lockstep" if args.lockstep else "realtime", settings.describe())
    try:
        if args.lockstep:
            node.run_lockstep(stop)
        else:
            node.run_realtime(stop)
    finally:
        port.close()
        logging.getLogger("hil.bcu").info("BCU down: %d cycles, %d in fail-safe, %d with regen, faults %s",
                                          node.stats.cycles, node.stats.failsafe_cycles, node.stats.regen_cycles,
                                          port.supervisor.counts())
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    from hil.config import TRACE_FORMATS
    from hil.plant.driving_schedule import BUILTIN

    ap = argparse.ArgumentParser(
        prog="hil-bench",
        description="Hardware-in-the-loop bench for regenerative braking of a parallel HEV "
                    "(Yeo & Kim 2002): plant, rig emulation and BCU over CAN.")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sim = sub.add_parser(
        "simulate", help="run the plant and driver model alone on a schedule, print a summary",
        description="Run the HEV plant with the PID driver on a driving schedule in simulated time "
                    "(no bus, no BCU: conventional braking) and print distance, tracking, energies, fuel "
                    "and SOC.")
    sim.add_argument("--vehicle", default="yeo2002_10kw",
                     help="parameter set under configs/vehicle/ or a YAML path (default: %(default)s)")
    sim.add_argument("--schedule", default="udds",
                     help=f"builtin schedule ({', '.join(BUILTIN)}) or a CSV path with a time_s/time_min "
                          "column and a speed_mps/speed_kmh/speed_mph column (default: %(default)s)")
    sim.add_argument("--dt", type=float, default=1e-3, help="plant step in seconds (default: %(default)s)")
    sim.set_defaults(func=_simulate)

    bcu = sub.add_parser(
        "bcu", help="run the brake control unit as a CAN node",
        description="The reference brake control unit: receives the bench's sensor and vehicle frames, "
                    "runs the regenerative braking algorithm of Fig. 4 and sends regen torque and front "
                    "pressure commands every 10 ms (E2E-protected). Inputs that time out, fail their CRC, "
                    "freeze their counter or have a wrong length put it in fail-safe: no regen, front "
                    "pressure follows the master cylinder. SIGTERM or SIGINT stop it cleanly (exit 0); a "
                    "bus that cannot be opened exits 2.")
    add_bus_arguments(bcu)
    bcu.add_argument("--algorithm", choices=("I", "II"),
                     help="I limits regen to the demanded front braking; II does not (default: I)")
    bcu.add_argument("--vehicle", help="calibration: the vehicle parameter set (default: yeo2002_10kw)")
    bcu.add_argument("--dbc", help="DBC file (default: the project's dbc/hil_bench.dbc)")
    bcu.add_argument("--lockstep", action="store_true",
                     help="answer each bench cycle at once instead of running on a 10 ms timer")
    bcu.add_argument("--timeout-cycles", type=float,
                     help="input timeout in cycle times of each frame (default: 5)")
    bcu.set_defaults(func=_bcu)

    run = sub.add_parser(
        "run", help="run one scenario start to end (bench + BCU), print and record its summary",
        description="Run a scenario: the bench steps the plant and the emulated rig and exchanges frames "
                    "with a BCU (embedded by default, spawned as its own process, or external). Exit code 0: "
                    "the run passed; 1: a check failed; 2: bad input or setup (nothing recorded as passed); "
                    "130: stopped before the scenario's end.")
    run.add_argument("scenario", help="scenario YAML, or a name under configs/scenarios/ (udds, paper, ...)")
    add_bus_arguments(run)
    add_run_arguments(run)
    run.set_defaults(func=_run)

    daemon = sub.add_parser(
        "daemon", help="the long-running realtime bench on a bus",
        description="Power the bench on: the vehicle at rest, sensor and vehicle frames flowing every 10 ms "
                    "so a BCU (ours or real hardware) sees a live bench; run a scenario when given one. A "
                    "status line shows speed, SOC, master cylinder pressure and the BCU's health. SIGTERM "
                    "or SIGINT stops it cleanly with the record complete (exit 0).")
    add_bus_arguments(daemon)
    daemon.add_argument("--scenario", help="scenario to run once the bench is up")
    daemon.add_argument("--then", choices=("idle", "exit"), default="exit",
                        help="after the scenario: stay up at rest until stopped (the scenario's summary and verdict "
                             "are taken at its end), or exit (default: %(default)s)")
    add_run_arguments(daemon, clock=False, algorithm=False, out="runs/<scenario or daemon>-<date>-<time>")
    daemon.set_defaults(func=_daemon)

    rep = sub.add_parser(
        "replay", help="drive the bench with a logged brake pedal trace (CSV or CAN log)",
        description="Replay a recorded brake input into the bench: the trace replaces the driver model's "
                    "brake (and its accelerator, when the trace has one). Pressure traces drive the master "
                    "cylinder directly; pedal force and travel go through the pedal, booster and master "
                    "cylinder model. Formats, detected from the file: CSV with a time column (time_s, t_s or "
                    "time_ms) and one brake column (master_cylinder_bar, master_cylinder_kpa, pedal_force_n, "
                    "brake_travel_mm, brake_travel_fraction), optional accelerator and target_speed_kmh/_mps "
                    "columns (a bench record's signals.csv works as it is); CAN logs (candump .log, Vector "
                    ".asc and .blf, .mf4 with asammdf) with the pressure decoded through the project's DBC "
                    "or --dbc/--signal. Without an accelerator the driver follows the scenario's schedule "
                    "(or the trace's target speed) for traction; with neither, the car coasts. Exit codes "
                    "as for run.")
    rep.add_argument("trace", help="the trace file")
    rep.add_argument("--scenario", help="scenario for vehicle, algorithm, schedule and criteria (default: the "
                                        "trace alone on the bench config's vehicle)")
    add_bus_arguments(rep)
    add_run_arguments(rep)
    rep.add_argument("--speed", type=float, default=1.0,
                     help="realtime: replay this many times faster than recorded, 0.01 to 100 (default: "
                          "%(default)s)")
    rep.add_argument("--format", choices=TRACE_FORMATS, help="override the detected format")
    rep.add_argument("--dbc", help="DBC that decodes the pressure of a CAN log (needs --signal)")
    rep.add_argument("--signal", help="the pressure signal in --dbc, SIGNAL or MESSAGE.SIGNAL, in bar or kPa")
    rep.add_argument("--start", type=float, help="replay from this time of the trace, in s (default: its start)")
    rep.add_argument("--end", type=float, help="replay up to this time of the trace, in s (default: its end)")
    rep.add_argument("--resample", choices=("zoh", "linear"), default="zoh",
                     help="onto the plant rate: zero-order hold or linear (default: %(default)s)")
    rep.add_argument("--max-gap", type=float, default=0.5,
                     help="a longer gap between samples is an error, in s (default: %(default)s)")
    rep.add_argument("--max-speed-error", type=float, default=3.0,
                     help="without --scenario: speed error bound against the trace's target speed, km/h "
                          "(default: %(default)s)")
    rep.set_defaults(func=_replay)

    report = sub.add_parser(
        "report", help="plot runs like the paper's Fig. 12/13 and summarise them in Markdown",
        description="Write fig_<scenario>.png (target and actual speed, motor torque, SOC, front and rear "
                    "pressure, CVT ratio against time, the runs overlaid, e.g. algorithm I against II) and "
                    "report.md (a table of the runs' energies, SOC, fuel, tracking and criteria) for run "
                    "records of the same schedule.")
    report.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run record directories (hil-bench run --out)")
    report.add_argument("--out", default="report", help="directory for the figure and report.md "
                                                        "(default: %(default)s)")
    report.add_argument("--title", help="figure and report title (default: from the scenario)")
    report.set_defaults(func=_report)
    return ap


def main(argv: list[str] | None = None) -> int:
    handlers = {sig: signal.signal(sig, lambda *_: _STOP.set()) for sig in (signal.SIGTERM, signal.SIGINT)}
    args = build_parser().parse_args(argv)
    if args.command not in STOPPABLE:  # the others stop as Python does by default
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
        if _STOP.is_set():
            return EXIT_INTERRUPTED
    try:
        return _main(args)
    finally:
        if args.command in STOPPABLE:  # a second Ctrl-C while Python shuts down must not change the exit code
            for sig in handlers:
                signal.signal(sig, signal.SIG_IGN)


def _main(args: argparse.Namespace) -> int:
    from hil.io.can.bus import BusError
    from hil.io.record.writer import RecordError
    from hil.plant.driving_schedule import ScheduleError

    try:
        return args.func(args)
    except BrokenPipeError:  # `hil-bench simulate | head`: the reader has gone, which is no error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit's flush
        return EXIT_OK
    except (ConfigError, ScheduleError, ValueError, BusError, RecordError) as e:
        print(f"hil-bench: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("hil-bench: interrupted", file=sys.stderr)
        return 130
