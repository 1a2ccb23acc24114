"""A run's faults in time: started and ended on their targets as simulated time passes, and what was seen
of each (when it began, when it ended, when the bench or the BCU first reported trouble)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from hil.criteria import RELATIONS
from hil.faults import Fault, FaultError
from hil.io.can.faults import ANY_MESSAGE, FrameFault
from hil.io.can.port import CanPort
from hil.io.record import schema
from hil.plant.plant import HEALTHY, Plant
from hil.rig import device
from hil.rig.pressure_sensor import PressureSensor


class FaultedBench(schema.BenchView, Protocol):
    """What the schedule reaches of the bench (hil.runtime.bench.BenchCore): its targets, what it knows
    of the BCU, and the recorded signals a trigger reads."""

    sensor: PressureSensor
    port: CanPort
    plant: Plant
    bcu_mode: int


def sensor_fault(f: Fault) -> device.Fault:
    """The rig model's fault for a pressure_sensor fault."""
    p = f.params
    made: dict[str, Callable[[], device.Fault]] = {
        "stuck": device.Stuck,
        "offset": lambda: device.Offset(p["bar"]),
        "gain": lambda: device.Gain(p["factor"]),
        "noise": lambda: device.Noise(p["std_bar"], p["seed"]),
        "drift": lambda: device.Drift(p["bar_per_s"]),
        "open_circuit": device.OpenCircuit,
        "saturation": lambda: device.Saturation(p["max_bar"]),
    }
    return made[f.kind]()


def plant_fault(f: Fault) -> dict[str, Any]:
    """The PlantFaults fields a fault of a plant part sets (hil.plant.plant.PlantFaults)."""
    p = f.params
    made: dict[tuple[str, str], Callable[[], dict[str, Any]]] = {
        ("reducing_valve", "stuck_closed"): lambda: {"valve": "stuck_closed"},
        ("reducing_valve", "stuck_at"): lambda: {"valve": "stuck_at", "valve_stuck_bar": p["bar"]},
        ("reducing_valve", "slow"): lambda: {"valve_lag_factor": p["factor"]},
        ("reducing_valve", "leak"): lambda: {"valve_leak_bar_s": p["bar_per_s"]},
        ("pump", "fails_to_start"): lambda: {"pump_dead": True},
        ("accumulator", "leak"): lambda: {"accumulator_leak_cm3_s": p["cm3_per_s"]},
        ("accumulator", "precharge_loss"): lambda: {"precharge_bar": p["bar"]},
        ("motor", "derate"): lambda: {"motor_max_nm": p["max_nm"]},
        ("motor", "no_response"): lambda: {"motor_dead": True},
        ("motor", "delay"): lambda: {"motor_lag_s": p["lag_ms"] / 1e3},
        ("clutch", "opens_early"): lambda: {"clutch_open_kmh": p["speed_kmh"]},
        ("battery", "charge_limit"): lambda: {"charge_limit_w": p["limit_w"]},
    }
    return made[(f.target, f.kind)]()


PLANT_TARGETS = ("reducing_valve", "pump", "accumulator", "motor", "clutch", "battery")


def frame_faults(f: Fault, bench_sends: Callable[[str], bool]) -> tuple[FrameFault, ...]:
    """The port's faults for a can fault (tx: on frames the bench sends; rx: on those it receives);
    bus silence is both."""
    p = f.params
    if f.kind == "silence":
        return FrameFault(ANY_MESSAGE, "silence", "tx"), FrameFault(ANY_MESSAGE, "silence", "rx")
    extra: dict[str, Any] = {}
    if f.kind == "delay":
        extra["delay_s"] = p["delay_ms"] / 1e3
    elif f.kind == "babble":
        extra["burst"] = p["frames"]
    return (
        FrameFault(
            p["message"],
            f.kind,
            "tx" if bench_sends(p["message"]) else "rx",
            every=p.get("every", 1),
            probability=p.get("probability", 1.0),
            seed=p.get("seed", 0),
            signal=p.get("signal") or None,
            **extra,
        ),
    )


# a fault outside the bench's models and port (hil.faults.PROCESS_TARGETS: the BCU process, the host's
# loop), injected by whoever owns that part: it starts the fault and returns what ends it (None: nothing)
Hook = Callable[[Fault], Callable[[], None] | None]


@dataclass
class _Active:
    fault: Fault
    index: int
    start_s: float | None = None
    end_s: float | None = None
    detected_s: float | None = None
    undo: Callable[[], None] | None = None


class FaultSchedule:
    """Checked once per plant step (before it): starts a fault at its at_s or when its trigger first
    holds, ends it after for_s or at until_s (or never: the run's end), and notes when the bench's
    supervision or the BCU (BCU_Status fail-safe) first saw trouble after the start."""

    def __init__(
        self, faults: tuple[Fault, ...], bench_sends: Callable[[str], bool], hooks: Mapping[str, Hook] | None = None
    ) -> None:
        self._hooks = dict(hooks or {})
        self._all = [_Active(f, i) for i, f in enumerate(faults)]
        self._pending = list(self._all)
        self._running: list[_Active] = []
        self._bench_sends = bench_sends
        self._triggers = {a.index: schema.getter(a.fault.when.signal) for a in self._all if a.fault.when is not None}
        # the bench has had healthy commands from an active BCU (BCU_Status mode 1): trouble from here on is
        # news, not the start-up (a BCU reports fail-safe until its inputs first pass supervision)
        self._started_up = False

    def add(self, fault: Fault) -> int:
        """A fault added while the bench runs (the control API): due from the next step on, as if it had
        been given at the start. Returns its index in report()."""
        a = _Active(fault, len(self._all))
        self._all.append(a)
        self._pending.append(a)
        if fault.when is not None:
            self._triggers[a.index] = schema.getter(fault.when.signal)
        return a.index

    def clear(self, index: int, t: float) -> bool:
        """End the fault `index` now, or cancel it before it started; False if it is neither."""
        if not 0 <= index < len(self._all):
            return False
        a = self._all[index]
        if a in self._running:
            self._stop(a, t)
            return True
        if a in self._pending:
            self._pending.remove(a)
            return True
        return False

    def active(self) -> list[tuple[int, Fault, float | None]]:
        """(index, fault, start_s or None before it started) of the faults running or pending."""
        return [(a.index, a.fault, a.start_s) for a in (*self._running, *self._pending)]

    def step(self, bench: FaultedBench) -> None:
        t = bench.t
        self._started_up = self._started_up or (bench.bcu_healthy and bench.bcu_mode == 1)
        trouble = self._started_up and (not bench.bcu_healthy or bench.bcu_mode == 2)
        for a in list(self._running):
            f = a.fault
            if a.detected_s is None and trouble:
                a.detected_s = t
            assert a.start_s is not None
            end = a.start_s + f.for_s if f.for_s is not None else f.until_s
            if end is not None and t >= end - 1e-9:
                self._stop(a, t)
        for a in list(self._pending):
            f = a.fault
            if f.at_s is not None:
                due = t >= f.at_s - 1e-9
            else:
                assert f.when is not None
                x = self._triggers[a.index](bench)
                due = RELATIONS[f.when.relation][0](x, f.when.threshold)
            if due:
                self._start(a, bench, t)

    def _start(self, a: _Active, bench: FaultedBench, t: float) -> None:
        f = a.fault
        self._pending.remove(a)
        self._running.append(a)
        a.start_s = t
        if f.target in self._hooks:
            a.undo = self._hooks[f.target](f)
        elif f.target == "pressure_sensor":
            bench.sensor.inject(sensor_fault(f))
            a.undo = lambda: bench.sensor.inject(None)
        elif f.target in PLANT_TARGETS:
            fields = plant_fault(f)
            plant = bench.plant
            plant.inject(plant.injected._replace(**fields))
            a.undo = lambda: plant.inject(plant.injected._replace(**{k: getattr(HEALTHY, k) for k in fields}))
        elif f.target != "can":
            raise FaultError(f"{f.name}: nothing on this bench injects it (it needs the session's {f.target} hook)")
        else:
            ffs = frame_faults(f, self._bench_sends)
            for ff in ffs:
                bench.port.faults.start(ff)

            def undo() -> None:
                for ff in ffs:
                    bench.port.faults.stop(ff)

            a.undo = undo

    def _stop(self, a: _Active, t: float) -> None:
        self._running.remove(a)
        a.end_s = t
        if a.undo is not None:
            a.undo()

    def report(self, end_s: float) -> list[dict[str, Any]]:
        """Every fault with its start, end (the run's end if still active) and first detection, in seconds;
        a fault that never started has start_s None."""
        out = []
        for a in self._all:
            row = a.fault.describe()
            end = a.end_s if a.end_s is not None else (end_s if a.start_s is not None else None)
            row.update(
                start_s=a.start_s,
                end_s=end,
                detected_s=a.detected_s,
                reaction_s=None if a.detected_s is None or a.start_s is None else round(a.detected_s - a.start_s, 6),
            )
            out.append(row)
        return out
