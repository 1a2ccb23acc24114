"""The control API's side on the bench's loop thread: the one code that touches the bench for it.

The API thread queues commands (submit()); LiveBench.hook, one of BenchCore.cycle_hooks, runs at the end of
every update(), once per CAN cycle in both loops and the start-up handshakes, and applies them, runs the
stimuli, the scenario started through the API and the captures, and publishes what the API thread reads:
`snapshot` (a tuple of this cycle's values) and `info` (the held overrides, stimuli, captures, faults,
scenario), each replaced whole, never changed in place, so a reader never sees them half-updated.
Finished captures and scenarios go to `events` for the API thread to write into the record.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

from hil.control.capture import MAX_ACTIVE, Capture, CaptureSpec, Result
from hil.control.stimuli import Stimulus
from hil.control.variables import BadRequest, Writable
from hil.faults import PROCESS_TARGETS, Fault, FaultError, check_faults
from hil.runtime.bench import BenchCore, DelayedSchedule, Pedals
from hil.runtime.plan import _process_fault_needs
from hil.runtime.session import RunContext

WH = 3600.0
CAN_EVERY = 5  # cycles between the CAN counters' updates in the snapshot (20 Hz: the live view's rate)
FAULTS_EVERY = 10  # cycles between looks at the faults' progress (started, ended)
PEDALS = ("accelerator", "brake_force_n", "brake_pressure_bar")


class Snapshot(NamedTuple):
    """One CAN cycle's values, as the API thread reads them."""

    seq: int  # CAN cycles since the control attached
    wall: float  # time.monotonic() of the cycle
    row: tuple[float, ...]  # hil.control.variables.READABLE's order: the record's columns, then EXTRA
    can: tuple[int, int, int, int, int, int]  # frames sent, received; E2E errors, timeouts, stale, dropped


@dataclass
class Command:
    """A request for the loop: op and its checked arguments; reply() gets the result dict or a BadRequest
    (called on the loop's thread). Not applied after `deadline` (time.monotonic()): the API has answered."""

    op: str
    args: dict[str, Any]
    reply: Callable[[dict[str, Any] | BadRequest], None]
    deadline: float


@dataclass(frozen=True)
class ScenarioStart:
    """A scenario for the running bench, resolved and checked off the loop (hil/control/server.py)."""

    name: str
    schedule: DelayedSchedule  # on the bench's clock from schedule.start_s
    duration_s: float
    soc_pct: float
    grade_rad: float
    faults: tuple[Fault, ...]  # on the bench's clock (their times shifted by start_s)


class LiveBench:
    def __init__(self, run: RunContext, table: dict[str, Writable]) -> None:
        self.run = run
        self.core = run.core
        self.table = table
        self.snapshot: Snapshot | None = None
        self.info: dict[str, Any] = {}
        self.events: deque[dict[str, Any] | Result] = deque()
        self._commands: deque[Command] = deque()
        self._closed = False
        self._seq = 0
        self._can = (0, 0, 0, 0, 0, 0)
        core = self.core
        # what the operator holds; None: the scenario's
        self._accel: float | None = None
        self._brake: tuple[bool, float] | None = None  # (a pressure, value)
        self._pedals: Pedals | None = None  # the override as installed in core.pedals
        self._base_pedals: Pedals | None = core.pedals  # the scenario's, restored on release
        self._grade_pct: float | None = None
        self._scenario_grade_rad = core.inputs.grade_rad
        self._regen: bool | None = None
        self._stimuli: dict[int, tuple[Stimulus, float, float | None]] = {}  # id: (it, start t, last value)
        self._captures: dict[int, Capture] = {}
        self._scenario: dict[str, Any] | None = None  # one started through the API, running
        self._last_scenario: dict[str, Any] | None = None
        self._fault_view: tuple[tuple[int, float | None], ...] = ()
        self._publish_info()

    # -- any thread ------------------------------------------------------------------------------------

    def submit(self, cmd: Command) -> None:
        if self._closed:
            cmd.reply(BadRequest(503, "the run has ended: the bench takes no more commands"))
            return
        self._commands.append(cmd)  # deque.append is atomic: the loop's thread pops

    # -- the loop's thread -------------------------------------------------------------------------------

    def hook(self, core: BenchCore) -> None:
        """Once per CAN cycle, at the end of BenchCore.update()."""
        changed = False
        cmds = self._commands
        later: list[Command] = []
        replies: list[tuple[Command, dict[str, Any] | BadRequest]] = []
        run = self.run
        ending = run.phase == "scenario" and run.end_scenario.is_set()
        while cmds:
            cmd = cmds.popleft()
            if time.monotonic() > cmd.deadline:
                cmd.reply(BadRequest(503, "the bench's loop did not take the command in time; nothing changed"))
                continue
            if ending and cmd.op == "start_scenario":
                later.append(cmd)  # the command line's scenario is ending: the new one starts once the bench idles
                continue
            try:
                result: dict[str, Any] | BadRequest = self._apply(cmd.op, cmd.args)
            except BadRequest as e:
                result = e
            replies.append((cmd, result))
            changed = True
        cmds.extend(later)
        t = core.t
        if self._stimuli:
            changed = self._run_stimuli(t) or changed
        if self._scenario is not None and t >= self._scenario["end_s"] - 1e-9:
            self._end_scenario(interrupted=False)
            changed = True
        if self._pedals is not None and core.pedals is not self._pedals:
            # the scenario changed its pedals (come_to_rest at its end): the override stays, release restores theirs
            self._base_pedals = core.pedals
            core.pedals = self._pedals
        seq = self._seq = self._seq + 1
        if seq % CAN_EVERY == 1:
            port = core.port
            counts = port.supervisor.counts()
            self._can = (
                port.frames_tx,
                port.frames_rx,
                port.e2e_errors + counts.get("counter", 0) + counts.get("invalid", 0),
                counts.get("timeout", 0),
                counts.get("stale", 0),
                port.frames_dropped,
            )
        row = core.record_row() + (
            math.tan(core.inputs.grade_rad) * 100.0,
            1.0 if core.regen_enabled else 0.0,
            float(core.bcu_mode),
        )
        self.snapshot = Snapshot(seq, time.monotonic(), row, self._can)
        if self._captures:
            for cid, c in list(self._captures.items()):
                done = c.sample(t, row)
                if done is not None:
                    del self._captures[cid]
                    self.events.append(done)
                    changed = True
        if core.faults is not None and seq % FAULTS_EVERY == 0:
            view = tuple((i, start) for i, _, start in core.active_faults())
            if view != self._fault_view:
                self._fault_view = view
                changed = True
        if changed:
            self._publish_info()
        # replies go last: a client that reads or asks the status right after its command sees what it did
        for cmd, result in replies:
            cmd.reply(result)

    def close(self) -> None:
        """The run has ended (the loop's thread, after its last cycle): commands still queued are refused,
        captures still running end with what they took."""
        self._closed = True
        while self._commands:
            self._commands.popleft().reply(BadRequest(503, "the run has ended: the bench takes no more commands"))
        for c in self._captures.values():
            self.events.append(c.result("aborted"))
        self._captures.clear()
        if self._scenario is not None:
            self._end_scenario(interrupted=True, rest=False)
        self._publish_info()

    # -- commands ----------------------------------------------------------------------------------------

    def _apply(self, op: str, a: dict[str, Any]) -> dict[str, Any]:
        core = self.core
        out: dict[str, Any] = {"t_s": round(core.t, 6)}
        if op == "write":
            for name, value in a["values"].items():
                self._stop_stimuli_on(name)
                self._set(name, value)
            out["values"] = dict(a["values"])
        elif op == "release":
            names = a["names"] if a["names"] is not None else [n for n, w in self.table.items() if w.held]
            for name in names:
                self._stop_stimuli_on(name)
                self._release(name)
            out["released"] = names
        elif op == "stimulus":
            stim: Stimulus = a["stimulus"]
            self._stop_stimuli_on(stim.variable)
            self._stimuli[a["id"]] = (stim, core.t, None)
            self._run_stimuli(core.t)
            out["id"] = a["id"]
        elif op == "stop_stimulus":
            if self._stimuli.pop(a["id"], None) is None:
                raise BadRequest(404, f"stimulus {a['id']}: not running (it ended, or there is none)")
            out["id"] = a["id"]
        elif op == "capture":
            if len(self._captures) >= MAX_ACTIVE:
                raise BadRequest(409, f"{MAX_ACTIVE} captures are running already: wait for one to end")
            spec: CaptureSpec = a["spec"]
            self._captures[a["id"]] = Capture(a["id"], spec, core.can_period_s, core.t)
            out["id"] = a["id"]
        elif op == "start_scenario":
            out.update(self._start_scenario(a["start"]))
        elif op == "stop_scenario":
            out.update(self._stop_scenario())
        elif op == "inject_fault":
            out.update(self._inject(a["fault"]))
        elif op == "clear_fault":
            out["cleared"] = self._clear(a["id"])
        else:
            raise BadRequest(400, f"{op}: no such command")
        return out

    def _set(self, name: str, value: float) -> None:
        core = self.core
        if name == "accelerator":
            self._accel = value
            self._install_pedals()
        elif name in ("brake_force_n", "brake_pressure_bar"):
            self._brake = (name == "brake_pressure_bar", value)
            self._install_pedals()
        elif name == "grade_pct":
            self._grade_pct = value
            core.inputs = core.inputs._replace(grade_rad=math.atan(value / 100.0))
        elif name == "soc_pct":
            core.state = core.state._replace(soc=value / 100.0)  # both plant paths take a new state between calls
        elif name == "regen_enable":
            self._regen = core.regen_enabled = value > 0.5
        else:
            raise BadRequest(404, f"{name}: no such writable variable")

    def _release(self, name: str) -> None:
        core = self.core
        if name == "accelerator":
            self._accel = None
            self._install_pedals()
        elif name in ("brake_force_n", "brake_pressure_bar"):
            if self._brake is not None and self._brake[0] == (name == "brake_pressure_bar"):
                self._brake = None
                self._install_pedals()
        elif name == "grade_pct":
            self._grade_pct = None
            core.inputs = core.inputs._replace(grade_rad=self._scenario_grade_rad)
        elif name == "soc_pct":
            raise BadRequest(400, "soc_pct: set once, not held: there is nothing to release")
        elif name == "regen_enable":
            self._regen = None
            core.regen_enabled = True
        else:
            raise BadRequest(404, f"{name}: no such writable variable")

    def _install_pedals(self) -> None:
        """The pedal overrides as a one-sample trace (its last sample is held), which both plant paths replay:
        the brake as a pressure or a force, and the accelerator if held (else the driver model's, or none)."""
        core = self.core
        if self._accel is None and self._brake is None:
            if self._pedals is not None:
                core.pedals = self._base_pedals
                self._pedals = None
                core.inputs = core.inputs._replace(master_cylinder_override_bar=None)  # no held pressure now
            return
        if self._pedals is None:
            self._base_pedals = core.pedals
        pressure, brake = self._brake if self._brake is not None else (False, 0.0)
        self._pedals = Pedals(pressure, [brake], None if self._accel is None else [self._accel])
        core.pedals = self._pedals
        if not pressure:  # a pressure trace sets the master cylinder's override; a force leaves it as it was
            core.inputs = core.inputs._replace(master_cylinder_override_bar=None)

    def _stop_stimuli_on(self, name: str) -> None:
        for sid in [sid for sid, (s, _, _) in self._stimuli.items() if s.variable == name]:
            del self._stimuli[sid]

    def _run_stimuli(self, t: float) -> bool:
        ended = False
        for sid, (stim, t0, last) in list(self._stimuli.items()):
            since = t - t0
            end = stim.end_s
            if end is not None and since >= end - 1e-9:
                del self._stimuli[sid]
                ended = True
                v = stim.value(end)
                if stim.then == "release":
                    self._release(stim.variable)
                elif v is not None and v != last:
                    self._set(stim.variable, v)
                continue
            v = stim.value(since)
            if v is not None and v != last:
                self._set(stim.variable, v)
                self._stimuli[sid] = (stim, t0, v)
        return ended

    # -- scenarios ---------------------------------------------------------------------------------------

    def _start_scenario(self, start: ScenarioStart) -> dict[str, Any]:
        core, run = self.core, self.run
        if run.phase == "scenario" and run.scenario is not None:
            raise BadRequest(409, f"scenario {run.scenario.name} (given with --scenario) is running: stop it first")
        if self._scenario is not None:
            raise BadRequest(409, f"scenario {self._scenario['name']} is running: stop it first")
        self._check_faults(start.faults)
        s = core.state
        core.schedule = start.schedule
        self._base_pedals = None
        if self._pedals is None:
            core.pedals = None
        core.reset_tracking()
        core.state = s = s._replace(soc=start.soc_pct / 100.0)
        self._scenario_grade_rad = start.grade_rad
        if self._grade_pct is None:
            core.inputs = core.inputs._replace(grade_rad=start.grade_rad)
        faults = [core.add_fault(f) for f in start.faults]
        begin = start.schedule.start_s
        self._scenario = {
            "name": start.name,
            "source": "api",
            "start_s": begin,
            "end_s": begin + start.duration_s,
            "faults": faults,
            "_distance_m": s.distance_m,
            "_regen_j": s.regen_battery_j,
            "soc_start": start.soc_pct,
        }
        return {"scenario": start.name, "start_s": begin, "end_s": round(begin + start.duration_s, 6)}

    def _stop_scenario(self) -> dict[str, Any]:
        run = self.run
        if self._scenario is not None:
            return {"scenario": self._end_scenario(interrupted=True)}
        if run.phase == "scenario" and run.scenario is not None and not run.end_scenario.is_set():
            run.end_scenario.set()  # the session's loop ends the scenario; its summary is taken there
            return {"scenario": {"name": run.scenario.name, "source": "command line", "end_s": round(self.core.t, 6)}}
        raise BadRequest(409, "no scenario is running")

    def _end_scenario(self, interrupted: bool, rest: bool = True) -> dict[str, Any]:
        sc = self._scenario
        assert sc is not None
        core = self.core
        s = core.state
        for i in sc["faults"]:  # the scenario's faults end with it
            core.clear_fault(i)
        result = {
            "name": sc["name"],
            "source": "api",
            "start_s": sc["start_s"],
            "end_s": round(core.t, 6),
            "interrupted": interrupted,
            "distance_km": (s.distance_m - sc["_distance_m"]) / 1e3,
            "regen_energy_wh": (s.regen_battery_j - sc["_regen_j"]) / WH,
            "soc_start": sc["soc_start"],
            "soc_end": s.soc * 100.0,
            "speed_error_rms_kmh": core.tracking.rms_kmh,
            "speed_error_max_kmh": core.tracking.max_kmh,
        }
        self._scenario = None
        self._last_scenario = result
        if rest:
            core.come_to_rest()
        self.events.append({"event": "scenario_end", **result})
        return result

    # -- faults ------------------------------------------------------------------------------------------

    def _check_faults(self, new: tuple[Fault, ...]) -> None:
        run = self.run
        for f in new:
            if f.target in PROCESS_TARGETS:
                needs = _process_fault_needs(f.target, run.bench)
                if needs or f.target not in run.fault_hooks:
                    raise BadRequest(409, f"{f.name}: {needs or 'nothing on this bench injects it'}")
        running = tuple(f for _, f, _ in self.core.active_faults())
        try:
            check_faults((*running, *new), "the faults active", None)
        except FaultError as e:
            raise BadRequest(409, str(e)) from None

    def _inject(self, fault: Fault) -> dict[str, Any]:
        if fault.when is None:  # starts now: its window is on the bench's clock from here
            fault = dataclasses.replace(fault, at_s=self.core.t)
        self._check_faults((fault,))
        index = self.core.add_fault(fault)
        return {"id": index, "fault": fault.describe()}

    def _clear(self, index: int | None) -> list[int]:
        core = self.core
        if index is None:
            ids = [i for i, _, _ in core.active_faults()]
            for i in ids:
                core.clear_fault(i)
            return ids
        if not core.clear_fault(index):
            raise BadRequest(404, f"fault {index}: not active (it ended, or there is none)")
        return [index]

    # -- what the API thread reads -----------------------------------------------------------------------

    def _publish_info(self) -> None:
        core = self.core
        held: dict[str, Any] = {}
        if self._accel is not None:
            held["accelerator"] = self._accel
        if self._brake is not None:
            held["brake_pressure_bar" if self._brake[0] else "brake_force_n"] = self._brake[1]
        if self._grade_pct is not None:
            held["grade_pct"] = self._grade_pct
        if self._regen is not None:
            held["regen_enable"] = self._regen
        scenario = None
        if self._scenario is not None:
            scenario = {k: v for k, v in self._scenario.items() if not k.startswith("_")}
        self.info = {
            "plant": core.plant_code,
            "overrides": held,
            "stimuli": [
                {"id": sid, **s.describe(), "started_s": round(t0, 6)} for sid, (s, t0, _) in self._stimuli.items()
            ],
            "captures": [
                {"id": cid, "state": c.state, "trigger_s": c.trigger_s, **c.spec.describe()}
                for cid, c in self._captures.items()
            ],
            "faults": [
                {"id": i, **f.describe(), "start_s": start, "running": start is not None}
                for i, f, start in core.active_faults()
            ],
            "scenario": scenario,
            "last_scenario": self._last_scenario,
        }
