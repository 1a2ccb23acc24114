"""A bench session: the bus and the BCU link, the record, one scenario or the daemon."""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from hil.config import BenchConfig, ScenarioConfig, VehicleConfig
from hil.faults import Fault
from hil.io.can.bus import BusSettings
from hil.io.can.codec import Codec
from hil.io.can.port import CanPort
from hil.io.record.schema import COLUMNS
from hil.io.record.writer import RecordError, RunRecorder, read_signal_arrays
from hil.runtime import links, loop
from hil.runtime.bench import BenchCore, preload
from hil.runtime.faults import Hook
from hil.runtime.plan import plan
from hil.runtime.summary import judge, scenario_rows, summarize

log = logging.getLogger("hil.session")


@contextmanager
def bench_port(
    bench: BenchConfig,
    vehicle: VehicleConfig,
    vehicle_ref: str,
    algorithm: str,
    blending: str,
    clock: str,
    codec: Codec,
    tap: Callable | None,
) -> Iterator[tuple[CanPort, links.BcuLink, dict[str, Any]]]:
    """The bench's CAN port with a BCU on the other side; everything is shut down on the way out. A BCU
    to be spawned on a channel where one already answers is refused (links.ChannelTaken) before it starts."""
    if bench.bcu.mode == "embedded":
        settings = links.embedded_settings()
    else:
        b = bench.bus
        assert b is not None
        settings = BusSettings(b.interface, b.channel, b.bitrate or codec.bitrate, b.options)
    port = links.bench_port(settings, codec, bench.bcu.timeout_cycles, tap)
    link = links.BcuLink("none", lambda: None)
    try:
        # a BCU we spawn starts up (a second or so of imports) while the channel is checked, and opens the bus
        # after the check: ours must be the only BCU on the channel
        link = links.open_link(
            links.LinkRequest(settings, vehicle, vehicle_ref, algorithm, blending, clock, bench, codec)
        )
        if link.kind == "spawn":
            links.refuse_a_bcu_answering(port, settings)
            link.go()
        yield port, link, settings.describe()
    finally:
        link.stop()
        port.close()


def host_stall(fault: Fault) -> None:
    """The host fault (hil.faults KINDS["host"]): its hook sleeps on the caller's thread, which is the
    loop's (the schedule calls it inside BenchCore.step()), so the realtime loop is not scheduled for
    `ms`, as on a host busy elsewhere; the loop counts the lateness, overruns and skipped steps as for
    any stall. Nothing to undo."""
    ms = fault.params["ms"]
    log.warning("fault %s: the bench's loop stalls for %g ms", fault.name, ms)
    time.sleep(ms / 1000.0)


def fault_hooks(link: links.BcuLink) -> dict[str, Hook]:
    """The process faults' hooks (hil.faults.PROCESS_TARGETS) this session has: the host's always, the
    BCU's where the link has a process to do them to (plan() refused the rest before the run)."""
    hooks: dict[str, Hook] = {"host": host_stall}
    if link.fault_hook is not None:
        hooks["bcu"] = link.fault_hook
    return hooks


@dataclass
class RunContext:
    """What an attachment (the control API, a progress bar) gets of a run once its bench exists. Only the
    loop's thread touches `core`; another thread may read its plain numbers (core.k, core.t) and `phase`."""

    core: BenchCore
    bench: BenchConfig
    scenario: ScenarioConfig | None
    record_dir: Path  # the record as it is written (<out>.partial/ until the run has finished)
    planned_steps: int | None  # the scenario's plant steps; None: until stopped
    vehicle_path: Path
    algorithm: str
    blending: str
    fault_hooks: Mapping[str, Hook]
    # set: the scenario's loop ends here, as a stop would end it, but the process goes on (a daemon idles
    # after it with --then idle); the run's own stop sets it too
    end_scenario: threading.Event
    phase: str = "starting"  # starting, scenario, idle, done


class Attachment(Protocol):
    """Something that lives beside a run: attach() once the bench and the record exist, before the loop
    starts (on the loop's thread: it may add core.cycle_hooks); detach() after the loop ends, before the
    record is finished (whatever happened: it must not raise)."""

    def attach(self, run: RunContext) -> None: ...

    def detach(self) -> None: ...


def _relay(stop: threading.Event | None, to: threading.Event) -> None:
    """`to` is set when `stop` is (a thread that waits for it: a signal sets `stop` from the main thread)."""
    if stop is None:
        return

    def relay() -> None:
        stop.wait()
        to.set()

    threading.Thread(target=relay, name="hil-stop-relay", daemon=True).start()


def _log_from_here(port: CanPort, tap: Callable) -> None:
    """The run starts: its frames go to the CAN log from here, and are counted from here."""
    port.tap = tap
    port.frames_tx = port.frames_rx = 0


def run(
    bench: BenchConfig,
    scenario: ScenarioConfig | None,
    out_dir: Path,
    scenario_dir: Path | None = None,
    stop: threading.Event | None = None,
    then_idle: bool = False,
    status: Callable[[BenchCore], None] | None = None,
    speed: float = 1.0,
    unique_out: bool = False,
    attachments: Sequence[Attachment] = (),
) -> dict[str, Any]:
    """One run: a scenario start to end, or (scenario None / then_idle) the bench at rest until stop.
    speed scales a realtime run's clock (2: twice as fast as real time; the plant's step stays).
    attachments live beside the run (RunContext): the control API, a progress bar.

    Returns the summary; the record directory is complete when this returns, whatever happened in the
    loop, unless it could not be written (summary["record_error"], the record left in .partial/). A BCU
    that never answered is summary["setup_error"]; one that stopped answering a lockstep run fails the
    verdict.
    """
    p = plan(bench, scenario, scenario_dir)  # read and checked before the record directory exists
    preload(bench.plant, bool(scenario and scenario.faults))
    vehicle_path, algorithm, soc, steps = p.vehicle_path, p.algorithm, p.soc_pct, p.steps
    codec = Codec()
    lockstep = bench.clock == "lockstep"
    # a lockstep bench whose BCU is another process makes the rows' text while it waits for the BCU's answer
    # (loop.run_lockstep takes a row then), where it would poll otherwise; embedded, the BCU's cycle is the
    # bench's own time, and the record's process makes the text on another CPU
    waits = lockstep and bench.bcu.mode != "embedded" and loop.lockstep_spin(bench.bcu.spin_s) > 0
    recorder = RunRecorder(
        out_dir, COLUMNS, bench.record.can_log, bench.record.queue_size, unique_out, wait=lockstep, text_rows=waits
    )
    config: dict[str, Any] = {
        "bench": dataclasses.asdict(bench),
        "scenario": dataclasses.asdict(scenario) if scenario else None,
        "vehicle": str(vehicle_path),
        "algorithm": algorithm,
        "blending": p.blending,
        "dbc": str(codec.path),
    }
    error = None
    timing = loop.Timing(bench.clock)
    idle_timing = None
    try:
        with bench_port(
            bench, p.vehicle, str(vehicle_path), algorithm, p.blending, bench.clock, codec, recorder.can
        ) as (
            port,
            bcu,
            iface,
        ):
            config["bus"] = iface
            recorder.begin(
                config,
                {
                    "scenario": scenario.name if scenario else None,
                    "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                    "verdict": "incomplete",
                    "failed_checks": ["the run did not finish (the bench crashed or was killed)"],
                },
            )
            pedals = p.trace.pedals if p.trace else None
            faults = scenario.faults if scenario else ()
            hooks = fault_hooks(bcu)
            core = BenchCore(p.vehicle, bench, port, p.schedule, soc, p.grade_rad, pedals, faults, hooks)
            # the scenario's loop ends on the run's stop, or on end_scenario (an attachment's: the control API)
            scenario_stop = stop
            context = None
            if attachments:
                scenario_stop = threading.Event()
                _relay(stop, scenario_stop)
                context = RunContext(
                    core,
                    bench,
                    scenario,
                    recorder.partial,
                    steps,
                    vehicle_path,
                    algorithm,
                    p.blending,
                    hooks,
                    scenario_stop,
                )
            attached: list[Attachment] = []
            try:
                for a in attachments:
                    assert context is not None
                    a.attach(context)
                    attached.append(a)
                if context is not None:
                    context.phase = "scenario" if scenario is not None else "idle"
                try:
                    port.tap = None  # the CAN log starts with the run: no start-up frames at t = 0 in it
                    if bench.clock == "lockstep":
                        loop.handshake(core, bench.bcu.startup_timeout_s, peer=bcu.peer, stop=stop)
                        _log_from_here(port, recorder.can)
                        timing = loop.run_lockstep(
                            core,
                            steps or 0,
                            bench.bcu.reply_timeout_s,
                            recorder.row,
                            bench.record.decimation,
                            scenario_stop,
                            bcu.peer,
                            bench.bcu.spin_s,
                        )
                    else:
                        config["realtime_warnings"] = loop.prepare_realtime(bench.realtime)
                        if scenario is not None:
                            loop.wait_for_bcu(core, bench.bcu.startup_timeout_s, stop)
                        _log_from_here(port, recorder.can)
                        timing = loop.run_realtime(
                            core,
                            steps,
                            bench.realtime,
                            recorder.row,
                            bench.record.decimation,
                            scenario_stop,
                            status,
                            speed,
                        )
                except loop.BcuNoReply as e:
                    error = str(e)
                # the scenario's result is taken at its end; with then_idle the bench then stays at rest until stop
                summary = summarize(core, scenario, timing, port, soc, iface, error, steps)
                if then_idle and scenario is not None and error is None and not (stop is not None and stop.is_set()):
                    core.come_to_rest()
                    if context is not None:
                        context.phase = "idle"
                    idle = loop.run_realtime(
                        core, None, bench.realtime, recorder.row, bench.record.decimation, stop, status, speed
                    )
                    summary["idle_s"] = round(idle.steps * core.dt, 3)
                    idle_timing = idle.report(idle.steps * core.dt)
            finally:
                if context is not None:
                    context.phase = "done"
                for a in reversed(attached):
                    a.detach()
        try:
            csv = recorder.flush()  # every row and frame written: from here the record's counts are final
        except RecordError:
            csv = None  # the record is unwritable: finish() reports it, leaving the .partial directory
        summary["dropped_records"] = recorder.dropped
        if scenario is not None and scenario.criteria and csv is not None:
            if "idle_s" in summary:  # judged on the scenario's rows, not the rest after it (read no further)
                rows = int(summary["duration_s"] / (core.dt * bench.record.decimation)) + 2
                signals = scenario_rows(read_signal_arrays(csv, rows), summary["duration_s"], core.dt)
            else:
                signals = read_signal_arrays(csv)
            judge(summary, scenario.criteria, signals)
    except BaseException:
        recorder.abandon()
        raise
    summary["setup_error"] = error is not None and timing.steps == 0
    if summary["setup_error"]:  # nothing ran (no BCU answered): nothing to publish
        recorder.abandon()
        summary["record"] = None
        return summary
    report = timing.report(summary["duration_s"])
    if idle_timing is not None:
        report["idle"] = idle_timing
    try:
        summary["record"] = str(recorder.finish(summary, config, report))
    except RecordError as e:  # the run's result still reaches the caller; its record stays in .partial/
        summary["record"], summary["record_error"] = str(recorder.partial), str(e)
        if scenario is not None and scenario.criteria and "criteria" not in summary:
            summary["verdict"] = "error"  # not judged: neither a pass nor a fail
            summary["failed_checks"] = [*summary["failed_checks"], "the criteria were not evaluated: " + str(e)]
    return summary
