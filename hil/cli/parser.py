"""The hil-bench argument parser: every command, its options and its --help."""

from __future__ import annotations

import argparse

from hil.cli import commands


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
    g.add_argument(
        "--config",
        help="bench configuration YAML, e.g. configs/bench/vcan0.yaml; for run, daemon "
        "and replay 'auto' (the default) takes vcan0 when it is up, else the embedded "
        "bench; for bcu the file's bus (default: socketcan vcan0)",
    )
    g.add_argument(
        "--interface",
        help="python-can interface: socketcan, udp_multicast, pcan, kvaser, vector, ...; 'auto' takes "
        "python-can's own config file and environment (default: the config's bus; given with "
        "the embedded config, the BCU is spawned on this bus)",
    )
    g.add_argument(
        "--channel",
        help="interface channel, e.g. vcan0, can0, PCAN_USBBUS1, or a multicast group (default: the config's)",
    )
    g.add_argument("--bitrate", type=_positive_int, help="bit rate in bit/s (default: the DBC's, 500000)")
    g.add_argument(
        "--bus-option",
        type=_bus_option,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="interface-specific option passed to python-can, repeatable (e.g. port=43114)",
    )


def add_run_arguments(
    ap: argparse.ArgumentParser, clock: bool = True, algorithm: bool = True, out: str = "runs/<scenario>-<date>-<time>"
) -> None:
    """The options a bench run shares across run, daemon and replay."""
    if clock:
        ap.add_argument("--clock", choices=("realtime", "lockstep"), help="override the config's clock")
    ap.add_argument("--bcu", choices=("embedded", "spawn", "external"), help="override the config's BCU mode")
    if algorithm:
        ap.add_argument("--algorithm", choices=("I", "II"), help="override the scenario's regen algorithm")
        ap.add_argument(
            "--blending",
            choices=("closed", "open"),
            help="override the scenario's blending: closed (on the motor's actual torque) or open (the paper's)",
        )
    ap.add_argument("--out", help=f"record directory (default: {out})")
    ap.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help="inject a fault, repeatable: TARGET.KIND[:KEY=VALUE,...]@START[+FOR_S|..UNTIL_S], START in seconds "
        "or SIGNAL<VALUE / SIGNAL>VALUE, e.g. pressure_sensor.open_circuit@30+2, "
        "can.drop:message=BCU_BrakeCmd,every=2@20..25, pressure_sensor.offset:bar=5@speed_kmh<20 "
        "(`hil-bench faults` lists targets, kinds and parameters)",
    )


def build_parser() -> argparse.ArgumentParser:
    from hil.config import TRACE_FORMATS
    from hil.plant.driving_schedule import BUILTIN

    ap = argparse.ArgumentParser(
        prog="hil-bench",
        description="Hardware-in-the-loop bench for regenerative braking of a parallel HEV "
        "(Yeo & Kim 2002): plant, rig emulation and BCU over CAN.",
    )
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sim = sub.add_parser(
        "simulate",
        help="run the plant and driver model alone on a schedule, print a summary",
        description="Run the HEV plant with the PID driver on a driving schedule in simulated time "
        "(no bus, no BCU: conventional braking) and print distance, tracking, energies, fuel "
        "and SOC.",
    )
    sim.add_argument(
        "--vehicle",
        default="yeo2002_10kw",
        help="parameter set under configs/vehicle/ or a YAML path (default: %(default)s)",
    )
    sim.add_argument(
        "--schedule",
        default="udds",
        help=f"builtin schedule ({', '.join(BUILTIN)}) or a CSV path with a time_s/time_min "
        "column and a speed_mps/speed_kmh/speed_mph column (default: %(default)s)",
    )
    sim.add_argument("--dt", type=float, default=1e-3, help="plant step in seconds (default: %(default)s)")
    sim.set_defaults(func=commands.simulate)

    bcu = sub.add_parser(
        "bcu",
        help="run the brake control unit as a CAN node",
        description="The reference brake control unit: receives the bench's sensor and vehicle frames, "
        "runs the regenerative braking algorithm of Fig. 4 and sends regen torque and front "
        "pressure commands every 10 ms (E2E-protected). Inputs that time out, fail their CRC, "
        "freeze their counter or have a wrong length put it in fail-safe: no regen, front "
        "pressure follows the master cylinder. SIGTERM or SIGINT stop it cleanly (exit 0); a "
        "bus that cannot be opened exits 2.",
    )
    add_bus_arguments(bcu)
    bcu.add_argument(
        "--algorithm",
        choices=("I", "II"),
        help="I limits regen to the demanded front braking; II does not (default: I)",
    )
    bcu.add_argument(
        "--blending",
        choices=("closed", "open"),
        help="closed lowers the front pressure by the regen torque the motor applied (BENCH_Motor), open "
        "by the torque requested, as in the paper (default: closed)",
    )
    bcu.add_argument("--vehicle", help="calibration: the vehicle parameter set (default: yeo2002_10kw)")
    bcu.add_argument("--dbc", help="DBC file (default: the project's dbc/hil_bench.dbc)")
    bcu.add_argument(
        "--lockstep", action="store_true", help="answer each bench cycle at once instead of running on a 10 ms timer"
    )
    bcu.add_argument("--timeout-cycles", type=float, help="input timeout in cycle times of each frame (default: 5)")
    bcu.add_argument(
        "--spin-s",
        type=float,
        metavar="S",
        help="with --lockstep: poll for the bench's next frame this long before blocking (default: 0.00015; "
        "0 on a single CPU)",
    )
    bcu.add_argument(
        "--wait-for-go",
        action="store_true",
        help="start up, then open the bus only when a line comes on stdin; exit 0 if stdin ends first (a bench "
        "starts its BCU this way during its check that no other BCU answers on the channel)",
    )
    bcu.add_argument(
        "--parent-pid",
        type=int,
        metavar="PID",
        help="stop (exit 0) when process PID, the bench that started this BCU, is gone (a bench passes its own)",
    )
    bcu.set_defaults(func=commands.bcu)

    run = sub.add_parser(
        "run",
        help="run one scenario start to end (bench + BCU), print and record its summary",
        description="Run a scenario: the bench steps the plant and the emulated rig and exchanges frames "
        "with a BCU (embedded by default, spawned as its own process, or external). Exit code 0: "
        "the run passed; 1: a check failed; 2: bad input or setup (nothing recorded as passed); "
        "130: stopped before the scenario's end.",
    )
    run.add_argument("scenario", help="scenario YAML, or a name under configs/scenarios/ (udds, paper, ...)")
    add_bus_arguments(run)
    add_run_arguments(run)
    run.set_defaults(func=commands.run)

    daemon = sub.add_parser(
        "daemon",
        help="the long-running realtime bench on a bus",
        description="Power the bench on: the vehicle at rest, sensor and vehicle frames flowing every 10 ms "
        "so a BCU (ours or real hardware) sees a live bench; run a scenario when given one. A "
        "status line shows speed, SOC, master cylinder pressure and the BCU's health. SIGTERM "
        "or SIGINT stops it cleanly with the record complete (exit 0).",
    )
    add_bus_arguments(daemon)
    daemon.add_argument("--scenario", help="scenario to run once the bench is up")
    daemon.add_argument(
        "--then",
        choices=("idle", "exit"),
        default="exit",
        help="after the scenario: stay up at rest until stopped (the scenario's summary and verdict "
        "are taken at its end), or exit (default: %(default)s)",
    )
    add_run_arguments(daemon, clock=False, algorithm=False, out="runs/<scenario or daemon>-<date>-<time>")
    ctl = daemon.add_argument_group(
        "control API (docs/control.md)",
        "HTTP and WebSocket on a thread of their own, never the loop's: read every recorded signal; write or "
        "hold the accelerator, brake force or pressure, grade, SOC and regen enable (and release them); "
        "stimuli (step, ramp, sine, table); captures around a trigger into the record; start and stop a "
        "scenario; inject and clear faults; status; and a live view in a browser at the printed URL. Every "
        "write needs the token printed at start (also in the record's control_token, mode 0600) and goes into "
        "the record's control.jsonl. A fault injected through it switches the plant to the reference steps.",
    )
    ctl.add_argument("--control", action="store_true", help="serve the control API and the live view")
    where = ctl.add_mutually_exclusive_group()
    where.add_argument(
        "--control-bind",
        metavar="HOST:PORT",
        help="where it listens (default: 127.0.0.1 on a free port, printed at start; port 0 picks a free one); "
        "an address beyond this host needs --allow-remote",
    )
    where.add_argument(
        "--control-socket", metavar="PATH", help="listen on a Unix socket at PATH (mode 0600) instead of TCP"
    )
    ctl.add_argument(
        "--allow-remote",
        action="store_true",
        help="allow --control-bind on an address other hosts can reach (a warning is printed: reads need no "
        "token, and the token crosses the network in clear)",
    )
    daemon.set_defaults(func=commands.daemon)

    rep = sub.add_parser(
        "replay",
        help="drive the bench with a logged brake pedal trace (CSV or CAN log)",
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
        "as for run.",
    )
    rep.add_argument("trace", help="the trace file")
    rep.add_argument(
        "--scenario",
        help="scenario for vehicle, algorithm, schedule and criteria (default: the "
        "trace alone on the bench config's vehicle)",
    )
    add_bus_arguments(rep)
    add_run_arguments(rep)
    rep.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="realtime: replay this many times faster than recorded, 0.01 to 100 (default: %(default)s)",
    )
    rep.add_argument("--format", choices=TRACE_FORMATS, help="override the detected format")
    rep.add_argument("--dbc", help="DBC that decodes the pressure of a CAN log (needs --signal)")
    rep.add_argument("--signal", help="the pressure signal in --dbc, SIGNAL or MESSAGE.SIGNAL, in bar or kPa")
    rep.add_argument("--start", type=float, help="replay from this time of the trace, in s (default: its start)")
    rep.add_argument("--end", type=float, help="replay up to this time of the trace, in s (default: its end)")
    rep.add_argument(
        "--resample",
        choices=("zoh", "linear"),
        default="zoh",
        help="onto the plant rate: zero-order hold or linear (default: %(default)s)",
    )
    rep.add_argument(
        "--max-gap",
        type=float,
        default=0.5,
        help="a longer gap between samples is an error, in s (default: %(default)s)",
    )
    rep.add_argument(
        "--max-speed-error",
        type=float,
        default=3.0,
        help="without --scenario: speed error bound against the trace's target speed, km/h (default: %(default)s)",
    )
    rep.set_defaults(func=commands.replay)

    faults = sub.add_parser(
        "faults",
        help="list the faults a run can inject: targets, kinds, parameters with units",
        description="The faults of a scenario's faults: list and of --fault: each target.kind, what it does, "
        "and its parameters with units, ranges and defaults. A fault starts at at_s (or when: {signal, gt|lt}) "
        "and ends after for_s, at until_s, or at the run's end.",
    )
    faults.set_defaults(func=commands.faults)

    report = sub.add_parser(
        "report",
        help="plot runs like the paper's Fig. 12/13 and summarise them in Markdown",
        description="Write fig_<scenario>.png (target and actual speed, motor torque, SOC, front and rear "
        "pressure, CVT ratio against time, the runs overlaid, e.g. algorithm I against II) and "
        "report.md (a table of the runs' energies, SOC, fuel, tracking and criteria) for run "
        "records of the same schedule.",
    )
    report.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run record directories (hil-bench run --out)")
    report.add_argument("--out", default="report", help="directory for the figure and report.md (default: %(default)s)")
    report.add_argument("--title", help="figure and report title (default: from the scenario)")
    report.set_defaults(func=commands.report)

    camp = sub.add_parser(
        "campaign",
        help="run a matrix of scenarios x vehicles x algorithms x parameter overrides on Dask, one table of results",
        description="Run a campaign file's matrix (docs/campaigns.md): every combination of its scenarios, "
        "vehicles, algorithms and parameter overrides (e.g. the motor's maximum torque, the BCU's V1/V2, "
        "a blending, a fault) is an ordinary run record under OUT/runs/, run in lockstep with the BCU "
        "embedded, side by side on a Dask LocalCluster (one worker process per core) or on an existing "
        "Dask scheduler. The results go into OUT/results.csv and OUT/results.parquet (a row a run: its "
        "axes, status, verdict and summary numbers) and OUT/summary.png (the recovered share against the "
        "first axis that varies). Running it again resumes: runs whose record is finished are not run "
        "again. A progress bar on stderr when it is a terminal. Exit code 0: every run passed; 1: a run "
        "failed or raised (the others still ran); 2: a bad campaign file (naming the file and the key) "
        "or setup; 130: stopped by SIGINT or SIGTERM (what did not finish runs when resumed).",
    )
    camp.add_argument("file", metavar="FILE", help="campaign YAML, e.g. configs/campaigns/cycles.yaml")
    camp.add_argument(
        "--out",
        metavar="DIR",
        help="campaign directory; the same one again resumes (default: campaigns/<the campaign's name>)",
    )
    where = camp.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=_positive_int,
        metavar="N",
        help="worker processes of the local cluster (default: one per core, at most one per run)",
    )
    where.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="run on an existing Dask cluster (`dask scheduler`, `dask worker ADDRESS --nthreads 1`) instead of "
        "a local one; its workers need hil-bench installed and must see FILE's scenarios and OUT at the same paths",
    )
    camp.set_defaults(func=commands.campaign)
    return ap
