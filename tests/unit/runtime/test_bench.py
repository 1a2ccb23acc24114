"""BenchCore on real python-can `virtual` buses: the frames it writes, the BCU commands it takes (and the
ones it must not), its safety fallback, its plant step with a replayed trace, the sensor's open circuit,
and the record row. The BCU is a scripted one: a second real CanPort on the bench's channel."""

from __future__ import annotations

import dataclasses
import math
import time

import pytest

from hil.errors import ConfigError
from hil.io.can.bus import open_bus
from hil.io.can.port import CanPort
from hil.io.can.supervision import Fault
from hil.io.record.schema import COLUMNS
from hil.rig.device import OpenCircuit
from hil.runtime import links
from hil.runtime.bench import BenchCore, Pedals
from hil.units import RPM

# DBC resolutions (dbc/hil_bench.dbc): a value read off the wire is within one of these of the value sent
RES_SPEED_KMH = 0.01
RES_MOTOR_RAD_S = 0.25 * RPM  # 0.25 rpm
RES_RATIO = 0.001
RES_SOC_PCT = 0.01
RES_CHARGE_W = 10.0  # 0.01 kW
RES_HYDRAULIC_BAR = 0.1  # accumulator, front, rear
RES_SENSOR_BAR = 0.01
RES_REGEN_NM = 0.05
RES_FRONT_REQUEST_BAR = 0.1

# what the scripted BCU asks for: plausible for the 10 kW car at rest (its motor gives up to 50 N m; with
# the master cylinder at 0 bar a front request is plausible up to the bench's 2 bar margin)
REGEN_NM, FRONT_BAR = 37.25, 1.3


@pytest.fixture
def settings():
    return links.embedded_settings()  # a fresh virtual channel per test


@pytest.fixture
def ports():
    """Every port a test opens, closed after it."""
    opened: list[CanPort] = []
    yield opened
    for p in opened:
        p.close()


@pytest.fixture
def make_core(car10, bench_cfg, codec, settings, ports):
    def make(schedule=None, pedals=None, bench=bench_cfg, soc_pct=60.0):
        port = links.bench_port(settings, codec, bench.bcu.timeout_cycles)
        ports.append(port)
        return BenchCore(car10, bench, port, schedule, soc_pct, pedals=pedals)

    return make


@pytest.fixture
def node(settings, codec, ports):
    """Another real node on the bench's channel; make(inputs, monitor) opens one."""

    def make(inputs=(), monitor=()):
        port = CanPort(open_bus(settings), codec, inputs, "TEST", monitor=monitor)
        ports.append(port)
        return port

    return make


def drain(port: CanPort):
    """Every frame waiting on a node's bus, decoded as it is on the wire (no supervision), in order."""
    out = []
    while (msg := port.bus.recv(0.0)) is not None:
        out.append(port.codec.decode(msg.arbitration_id, msg.data))
    return out


class ScriptedBcu:
    """A BCU written in the test: takes the bench's sensor frame off the wire and answers its alive
    counter with hand-chosen BCU_BrakeCmd fields (echo_offset != 0: the wrong counter)."""

    def __init__(self, port: CanPort) -> None:
        self.port = port
        self.regen_nm, self.pressure_bar, self.regulate = REGEN_NM, FRONT_BAR, True
        self.echo_offset = 0
        self._sensor_id = port.codec.spec("BENCH_Sensor").frame_id

    def answer(self) -> None:
        end = time.monotonic() + 2.0  # the frame is already queued (write() ran): generous
        while True:
            msg = self.port.bus.recv(max(0.0, end - time.monotonic()))
            assert msg is not None, "the bench wrote no sensor frame this cycle"
            if msg.arbitration_id == self._sensor_id:
                break
        counter = self.port.codec.decode(msg.arbitration_id, msg.data).counter
        self.port.send_fields(
            "BCU_BrakeCmd",
            {
                "echo_counter": (counter + self.echo_offset) % 16,
                "regen_torque_nm": self.regen_nm,
                "front_pressure_bar": self.pressure_bar,
                "regulate": self.regulate,
            },
        )


@pytest.fixture
def bcu(node):
    return ScriptedBcu(node())


def rolling(core: BenchCore, speed_kmh: float = 50.0, soc_pct: float = 63.7) -> None:
    """Put the car on the road (the loop would have driven it there): at speed, ratio 1."""
    core.state = core.plant.initial_state(soc_pct, speed_mps=speed_kmh / 3.6, ratio=1.0)


def now(core: BenchCore) -> float:
    return core.cycles * core.can_period_s  # the cycle about to be written, on the lockstep clock


# -- write() -------------------------------------------------------------------------------------------


def test_write_sends_the_frames_due_with_the_plant_state_converted(make_core, node):
    """Cycle 0: all four frames, the sensor last; cycle 1: the 20 ms Battery/Hydraulics are not due.
    The values on the wire are the plant state in the DBC's units, within its resolution."""
    core = make_core(pedals=Pedals(pressure=True, brake=[20.0]))
    rolling(core)
    for _ in range(30):
        core.step()  # brakes applied, lines filling: every hydraulic value is non-zero
    listener = node()
    maps = listener.signals

    def check(frames, s, u, reading):
        by_name = {d.name: maps[d.name].from_wire(d.values) for d in frames}
        v = by_name["BENCH_Vehicle"]
        assert v["speed_kmh"] == pytest.approx(s.speed_mps * 3.6, abs=RES_SPEED_KMH)
        assert v["motor_speed_rad_s"] == pytest.approx(s.engine_speed_rad_s, abs=RES_MOTOR_RAD_S)
        assert v["ratio"] == pytest.approx(s.ratio, abs=RES_RATIO)
        assert v["clutch_locked"] is s.clutch_locked
        assert by_name["BENCH_Motor"]["regen_actual_nm"] == pytest.approx(s.regen_torque_nm, abs=RES_REGEN_NM)
        assert by_name["BENCH_Sensor"]["master_cylinder_bar"] == pytest.approx(reading, abs=RES_SENSOR_BAR)
        return by_name

    s0, u0, r0 = core.state, core.inputs, core.reading
    assert s0.speed_mps > 10 and s0.front_bar > 5 and s0.rear_bar > 5 and s0.charge_limit_w > 1e3  # non-trivial
    c0 = core.write()
    f0 = drain(listener)
    assert [d.name for d in f0] == ["BENCH_Vehicle", "BENCH_Motor", "BENCH_Battery", "BENCH_Hydraulics", "BENCH_Sensor"]
    by_name = check(f0, s0, u0, r0)
    b, h = by_name["BENCH_Battery"], by_name["BENCH_Hydraulics"]
    assert b["soc_pct"] == pytest.approx(s0.soc * 100.0, abs=RES_SOC_PCT)
    assert b["charge_limit_w"] == pytest.approx(s0.charge_limit_w, abs=RES_CHARGE_W)
    assert h["accumulator_bar"] == pytest.approx(s0.accumulator_bar, abs=RES_HYDRAULIC_BAR)
    assert h["front_bar"] == pytest.approx(s0.front_bar, abs=RES_HYDRAULIC_BAR)
    assert h["rear_bar"] == pytest.approx(s0.rear_bar, abs=RES_HYDRAULIC_BAR)
    assert h["pump_on"] is u0.pump_on and h["valve_active"] is u0.front_valve_active

    for _ in range(core.steps_per_cycle):
        core.step()
    s1 = core.state
    assert abs(s1.speed_mps - s0.speed_mps) * 3.6 > 2 * RES_SPEED_KMH  # the next frame carries the new state
    c1 = core.write()
    f1 = drain(listener)
    assert [d.name for d in f1] == ["BENCH_Vehicle", "BENCH_Motor", "BENCH_Sensor"]
    check(f1, s1, core.inputs, core.reading)
    # the alive counter write() returns is the sensor frame's, one more per cycle
    assert (c0, c1) == (f0[-1].counter, f1[-1].counter) == (0, 1)
    assert core.cycles == 2


def test_alive_counters_advance_one_per_frame_and_wrap_at_16(make_core, node):
    core = make_core()
    listener = node()
    returned, sensor, battery = [], [], []
    for _ in range(40):
        returned.append(core.write())
        for d in drain(listener):
            if d.name == "BENCH_Sensor":
                sensor.append(d.counter)
            elif d.name == "BENCH_Battery":
                battery.append(d.counter)
    assert returned == sensor == [k % 16 for k in range(40)]
    assert battery == [k % 16 for k in range(20)]  # every other cycle, a counter of its own


# -- cycle() with a scripted BCU in lockstep ----------------------------------------------------------


def test_cycle_takes_the_answer_once_supervision_has_recovered(make_core, bcu):
    core = make_core()
    sup = core.port.supervisor
    assert sup.recovery_frames == 2  # the bench port's default: healthy from the second good frame

    assert core.cycle(now(core), reply_timeout_s=2.0, peer=bcu.answer)
    # one good frame: still in its start-up fault, so no regen and pass-through whatever was asked
    assert not core.bcu_healthy
    u = core.inputs
    assert (u.regen_torque_request_nm, u.front_valve_active) == (0.0, False)
    assert u.front_pressure_command_bar == core.state.master_cylinder_bar

    assert core.cycle(now(core), reply_timeout_s=2.0, peer=bcu.answer)
    assert core.bcu_healthy
    u = core.inputs
    assert u.regen_torque_request_nm == pytest.approx(REGEN_NM, abs=RES_REGEN_NM)
    assert u.front_valve_active is True
    assert u.front_pressure_command_bar == pytest.approx(FRONT_BAR, abs=RES_FRONT_REQUEST_BAR)

    # a new command is applied from the cycle it answers
    bcu.regen_nm, bcu.pressure_bar = 48.0, 0.5
    assert core.cycle(now(core), reply_timeout_s=2.0, peer=bcu.answer)
    assert core.inputs.regen_torque_request_nm == pytest.approx(48.0, abs=RES_REGEN_NM)
    assert core.inputs.front_pressure_command_bar == pytest.approx(0.5, abs=RES_FRONT_REQUEST_BAR)


@pytest.mark.parametrize("offset", [1, 15], ids=["ahead", "stale"])
def test_cycle_rejects_an_answer_to_another_cycle(make_core, bcu, offset):
    """An echo counter that is not this cycle's sensor counter is no answer: cycle() waits out its
    timeout, returns False and updates nothing."""
    core = make_core()
    for _ in range(3):
        assert core.cycle(now(core), reply_timeout_s=2.0, peer=bcu.answer)
    before = core.inputs
    assert before.regen_torque_request_nm == pytest.approx(REGEN_NM, abs=RES_REGEN_NM)

    bcu.echo_offset, bcu.regen_nm, bcu.regulate = offset, 48.0, False
    timeout = 0.05
    t0 = time.monotonic()
    assert core.cycle(now(core), reply_timeout_s=timeout, peer=bcu.answer) is False
    assert time.monotonic() - t0 >= timeout  # it waited for the right answer, the whole timeout
    assert core.inputs == before

    bcu.echo_offset = 0  # the right counter again: taken at once
    assert core.cycle(now(core), reply_timeout_s=2.0, peer=bcu.answer)
    assert core.inputs.regen_torque_request_nm == pytest.approx(48.0, abs=RES_REGEN_NM)
    assert core.inputs.front_valve_active is False


# -- the safety rule ------------------------------------------------------------------------------------


def test_silent_bcu_means_no_regen_and_pass_through(make_core, bcu):
    """BCU_BrakeCmd stops: within its 5 cycle times (50 ms) the last command is still applied; past it,
    supervision times out and update() drops the regen and opens the valve to pass-through, although the
    newest command on record still asks for regen and regulation."""
    core = make_core(pedals=Pedals(pressure=True, brake=[8.0]))  # the driver brakes: a master cylinder to pass
    n = core.steps_per_cycle
    timeout_s = core.port.supervisor.inputs["BCU_BrakeCmd"].timeout_s
    assert timeout_s == pytest.approx(5 * 0.01)

    for _ in range(3):
        assert core.cycle(now(core), reply_timeout_s=2.0, peer=bcu.answer)
        for _ in range(n):
            core.step()
    assert core.inputs.front_valve_active and core.inputs.regen_torque_request_nm > 30.0
    fallbacks = core.valve.fallbacks  # the start-up cycle (one good frame, regulation asked) was one

    healthy, regen, active = [], [], []
    for _ in range(8):  # cycles 1..8 after the last answer, no BCU frame in any
        core.cycle(now(core))
        for _ in range(n):
            core.step()
        healthy.append(core.bcu_healthy)
        regen.append(core.inputs.regen_torque_request_nm)
        active.append(core.inputs.front_valve_active)
    # 10..40 ms after the last good frame: within the timeout (50 ms: the 5th is on the boundary)
    assert healthy[:4] == [True] * 4 and active[:4] == [True] * 4
    assert all(r == pytest.approx(REGEN_NM, abs=RES_REGEN_NM) for r in regen[:4])
    # 60 ms and later: timed out
    assert healthy[5:] == [False] * 3 and active[5:] == [False] * 3 and regen[5:] == [0.0] * 3
    cmd = core.port.fields("BCU_BrakeCmd")
    assert cmd["regulate"] is True and cmd["regen_torque_nm"] == pytest.approx(REGEN_NM, abs=RES_REGEN_NM)
    assert core.inputs.front_pressure_command_bar == core.state.master_cylinder_bar == 8.0  # follows the driver
    assert core.port.supervisor.inputs["BCU_BrakeCmd"].fault == Fault.TIMEOUT
    assert core.port.supervisor.counts()["timeout"] == 1
    assert core.valve.fallbacks == fallbacks + 1  # one episode, not one per cycle


# -- configuration --------------------------------------------------------------------------------------


@pytest.mark.parametrize("rate", [1234.0, 150.0, 50.0])
def test_plant_rate_must_divide_the_can_cycle(make_core, bench_cfg, rate):
    """1234 Hz: 12.34 steps per 10 ms; 150 Hz: 1.5; 50 Hz: half a step."""
    with pytest.raises(ConfigError, match="plant_rate_hz"):
        make_core(bench=dataclasses.replace(bench_cfg, plant_rate_hz=rate))


@pytest.mark.parametrize("rate, steps", [(2000.0, 20), (100.0, 1), (1000.0, 10)])
def test_plant_rates_that_divide_the_cycle(make_core, bench_cfg, rate, steps):
    core = make_core(bench=dataclasses.replace(bench_cfg, plant_rate_hz=rate))
    assert core.steps_per_cycle == steps
    assert core.dt * steps == pytest.approx(0.01, abs=1e-12)


# -- step() ---------------------------------------------------------------------------------------------


def test_pressure_trace_drives_the_master_cylinder_and_the_car_coasts(make_core):
    """No schedule, a brake pressure trace: the trace replaces pedal and booster (the master cylinder is
    the trace value from its step on, the last value held), the pedals are 0 (coasting), the lines and the
    sensor follow with their lags; the speed lost to the brakes is the friction impulse over the mass."""
    trace = [0.0] * 10 + [15.0] * 190 + [6.0]
    braked = make_core(pedals=Pedals(pressure=True, brake=trace, accelerator=None))
    coasting = make_core(pedals=Pedals(pressure=True, brake=[0.0]))
    for core in (braked, coasting):
        rolling(core)
    p = braked.vehicle.plant
    impulse_nm_s = 0.0
    for k in range(1000):
        braked.step()
        coasting.step()
        s, u = braked.state, braked.inputs
        want = trace[min(k, len(trace) - 1)]
        assert s.master_cylinder_bar == want == u.master_cylinder_override_bar
        assert u.brake_pedal_force_n == 0.0 and u.accelerator == 0.0
        impulse_nm_s += (s.front_brake_torque_nm + s.rear_brake_torque_nm) * braked.dt
        if k == 10 + 20 - 1:  # 20 steps (10 sensor lags of 2 ms) after the step to 15 bar
            assert braked.reading == pytest.approx(15.0, abs=0.3)  # noise 0.05 bar (5 sigma) + half a code
        if k == 10 + 150 - 1:  # 150 ms: 15 front-line, 12.5 rear-line lags (10, 12 ms)
            assert s.front_bar == pytest.approx(15.0, rel=1e-3)  # valve not active: pass-through
            assert s.rear_bar == pytest.approx(15.0 * p.wheel_brakes.rear_pressure_ratio, rel=1e-3)
    assert braked.state.master_cylinder_bar == 6.0  # the trace's last value, held
    assert coasting.state.master_cylinder_bar == 0.0 and coasting.state.front_brake_torque_nm == 0.0
    assert braked.tracking.n == 0 and braked.target_mps == 0.0  # no schedule, nothing to track
    m_eff = p.vehicle.mass_kg + p.vehicle.wheel_inertia_kg_m2 / p.vehicle.tyre_radius_m**2
    dv_friction = impulse_nm_s / p.vehicle.tyre_radius_m / m_eff
    assert dv_friction > 1.0  # m/s: a real brake application
    # 5 %: road load and powertrain drag differ between the twins as their speeds part
    assert coasting.state.speed_mps - braked.state.speed_mps == pytest.approx(dv_friction, rel=0.05)


def test_force_trace_goes_through_pedal_booster_and_master_cylinder(make_core):
    """pressure=False: the trace is a pedal force, and the master cylinder lags towards its static
    pressure (15 ms lag) instead of jumping to it."""
    from hil.plant.master_cylinder import static_pressure_bar

    core = make_core(pedals=Pedals(pressure=False, brake=[100.0]))
    mc = core.vehicle.plant.master_cylinder
    target = static_pressure_bar(mc, 100.0)
    core.step()
    assert core.inputs.brake_pedal_force_n == 100.0 and core.inputs.master_cylinder_override_bar is None
    first = core.state.master_cylinder_bar
    # one 1 ms step of a 15 ms first-order lag: 1 - exp(-1/15) of the way
    assert first == pytest.approx(target * (1 - math.exp(-core.dt / mc.pressure_lag_s)), rel=1e-9)
    for _ in range(199):
        core.step()
    assert core.state.master_cylinder_bar == pytest.approx(target, rel=1e-4)  # 200 ms: 13 lags


# -- the sensor's open circuit --------------------------------------------------------------------------


def test_open_circuit_sensor_reads_not_available_on_the_wire(make_core, node):
    """A broken sensor wire: the reading is NaN and the sensor frame carries the SNA code. A node that only
    monitors the frame sees NaN; a node that supervises it (the BCU) rejects the frame as INVALID and keeps
    the last good reading."""
    core = make_core(pedals=Pedals(pressure=True, brake=[10.0]))
    monitor = node(monitor=("BENCH_Sensor",))
    supervising = node(inputs=("BENCH_Sensor",))
    for k in range(3):  # good frames until the supervising node is past its start-up fault
        core.step()
        core.write()
        monitor.receive(k * 0.01)
        supervising.receive(k * 0.01)
    assert supervising.supervisor.healthy
    good = supervising.fields("BENCH_Sensor")["master_cylinder_bar"]
    assert good == pytest.approx(10.0, abs=0.3)

    core.sensor.inject(OpenCircuit())
    core.step()
    assert math.isnan(core.reading)
    assert math.isnan(core.record_row()[COLUMNS.index("sensor_bar")])
    assert core.state.master_cylinder_bar == 10.0  # the hydraulics do not care about the wire
    core.write()
    monitor.receive(0.03)
    supervising.receive(0.03)
    raw = monitor.latest["BENCH_Sensor"]
    assert math.isnan(raw.values["MasterCylPressure"]) and raw.in_range is False
    assert math.isnan(monitor.fields("BENCH_Sensor")["master_cylinder_bar"])
    assert supervising.fields("BENCH_Sensor")["master_cylinder_bar"] == good
    assert supervising.supervisor.inputs["BENCH_Sensor"].fault == Fault.INVALID
    assert not supervising.supervisor.healthy

    core.sensor.inject(None)  # wire repaired: a reading again
    core.step()
    assert core.reading == pytest.approx(10.0, abs=0.3)


# -- the record -----------------------------------------------------------------------------------------


def test_record_row_has_every_column_in_order(make_core):
    core = make_core()
    rolling(core, 42.0)
    for _ in range(37):
        core.step()
    row = core.record_row()
    assert len(row) == len(COLUMNS)
    col = dict(zip(COLUMNS, row))
    assert col["t_s"] == core.t == 37 * core.dt
    assert col["speed_kmh"] == core.state.speed_mps * 3.6  # exactly the same expression
    assert col["master_cylinder_bar"] == core.state.master_cylinder_bar
    assert col["sensor_bar"] == core.reading
    assert col["soc_pct"] == core.state.soc * 100.0
    assert col["bcu_healthy"] == 0.0  # no BCU ever answered
    assert all(isinstance(x, float) for x in row)


# -- plausibility of the BCU's commands -----------------------------------------------------------------


def _braked(make_core, bcu, master_bar: float, cycles: int) -> tuple[BenchCore, list[tuple[float, bool]]]:
    """The driver holds the master cylinder at master_bar; `cycles` CAN cycles of the scripted BCU's
    command; per cycle the regen and valve state the bench applied."""
    core = make_core(pedals=Pedals(pressure=True, brake=[master_bar]))
    applied = []
    for _ in range(cycles):
        for _ in range(core.steps_per_cycle):
            core.step()
        assert core.cycle(now(core), reply_timeout_s=2.0, peer=bcu.answer)
        applied.append((core.inputs.regen_torque_request_nm, core.inputs.front_valve_active))
    return core, applied


def test_a_regen_request_beyond_the_motor_is_not_applied(make_core, bcu, car10):
    """The 10 kW car's motor gives 50 N m: a BCU asking 60 gets neither regen nor regulation (pass-through),
    every cycle it asks, and each is counted; 50 N m is applied."""
    assert car10.plant.motor.max_torque_nm == 50.0
    bcu.regen_nm, bcu.pressure_bar = 60.0, 6.0
    core, applied = _braked(make_core, bcu, 8.0, 5)
    assert applied[1:] == [(0.0, False)] * 4  # from the second frame on (the first is supervision's start-up)
    assert core.plausibility.reasons == {"regen_beyond_motor": 4} and core.plausibility.count == 4
    assert core.inputs.front_pressure_command_bar == core.state.master_cylinder_bar == 8.0  # the driver's
    bcu.regen_nm = 50.0
    core, applied = _braked(make_core, bcu, 8.0, 5)
    assert applied[-1] == (pytest.approx(50.0, abs=RES_REGEN_NM), True) and core.plausibility.count == 0


@pytest.mark.parametrize("front_bar, plausible", [(10.0, True), (10.3, False), (25.0, False)])
def test_a_front_request_beyond_what_the_master_cylinder_gives_is_not_applied(make_core, bcu, front_bar, plausible):
    """The reducing valve can only lower the master cylinder's pressure: at 8 bar a request up to 8 + 2 bar
    (the margin for the sensor and the pedal's motion in a cycle) is taken, 10.3 bar or more not (a negative
    request the DBC cannot carry: FrontPressureRequest is unsigned)."""
    bcu.regen_nm, bcu.pressure_bar = 5.0, front_bar
    core, applied = _braked(make_core, bcu, 8.0, 4)
    if plausible:
        assert applied[-1] == (pytest.approx(5.0, abs=RES_REGEN_NM), True) and core.plausibility.count == 0
    else:
        assert applied[1:] == [(0.0, False)] * 3 and core.plausibility.reasons == {"front_beyond_master": 3}


def test_a_front_held_released_under_a_demand_no_motor_can_make_up_is_not_applied(make_core, bcu):
    """Regulating the front to 0 bar while the driver asks for more front braking than the motor could
    give at any ratio: taken while blending may still be following the pedal (Integrity's tolerance,
    80 ms), then refused every cycle, so the front gets the master cylinder's pressure."""
    probe = make_core()
    pl = probe.plausibility
    most_regen_nm = pl.max_regen_nm * pl.max_wheel_per_motor  # at the wheels
    master_bar = 1.5 * most_regen_nm / pl.front_nm_per_bar
    bcu.regen_nm, bcu.pressure_bar = 50.0, 0.0
    core, applied = _braked(make_core, bcu, master_bar, 20)
    tolerance_cycles = round(pl.tolerance_s / core.can_period_s)
    assert tolerance_cycles == 8
    # cycle 1 is supervision's start-up; the released front is first seen at cycle 2 (t = 20 ms)
    assert all(active for _, active in applied[1 : 1 + tolerance_cycles])
    assert applied[1 + tolerance_cycles :] == [(0.0, False)] * (19 - tolerance_cycles)
    assert core.plausibility.reasons == {"front_released_under_demand": 19 - tolerance_cycles}
    assert core.state.front_bar > 0.9 * master_bar  # the front is braking again
    # below that demand a released front is the blending's business (the motor may be covering it)
    core, applied = _braked(make_core, bcu, 0.9 * most_regen_nm / pl.front_nm_per_bar, 20)
    assert core.plausibility.count == 0 and all(active for _, active in applied[1:])
