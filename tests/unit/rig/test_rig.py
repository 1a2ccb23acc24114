"""Emulated rig I/O: one contract every RigDevice passes, then each device's own behaviour."""

from __future__ import annotations

import math
import statistics

import pytest

from hil.rig.device import Drift, Fault, Gain, Noise, Offset, OpenCircuit, RigDevice, Saturation, Stuck
from hil.rig.pressure_sensor import PressureSensor, PressureSensorParams
from hil.rig.pump_driver import PumpDriver, PumpDriverParams
from hil.rig.valve_driver import ReducingValveDriver, ReducingValveDriverParams, ValveCommand

DT = 1e-3  # the bench loop's step [s]


# One instance of every fault kind, each changing the output of any device that takes it on the contract's inputs.
EXAMPLE_FAULTS: list[Fault] = [
    Stuck(),
    OpenCircuit(),
    Offset(3.0),
    Gain(1.1),
    Noise(2.0, seed=5),
    Drift(50.0),
    Saturation(120.0),
]


def _run(device: RigDevice, inputs: list[tuple]) -> list:
    return [device.step(*u) for u in inputs]


def pytest_generate_tests(metafunc):
    # `fault` in a contract test: each example of a kind the device's test class declares it takes.
    if "fault" in metafunc.fixturenames and metafunc.cls is not None and hasattr(metafunc.cls, "fault_kinds"):
        faults = [f for f in EXAMPLE_FAULTS if type(f) in metafunc.cls.fault_kinds]
        metafunc.parametrize("fault", faults, ids=repr)


class RigDeviceContract:
    """What every emulated rig part must do. Not collected itself; a subclass provides the factory, an input
    sequence whose healthy output varies, the device's open-circuit output and the fault kinds it takes
    (`fault` in a test: each of EXAMPLE_FAULTS of those kinds)."""

    fault_kinds: frozenset[type]

    def make(self) -> RigDevice:
        raise NotImplementedError

    def inputs(self) -> list[tuple]:
        """Step arguments, dt_s last; at least 30 steps, with the healthy output changing in every third."""
        raise NotImplementedError

    def open_circuit_output(self, step_inputs: tuple) -> object:
        raise NotImplementedError

    def test_inputs_exercise_the_device(self):
        # The contract below is vacuous if the output never changes.
        out = _run(self.make(), self.inputs())
        assert len(out) >= 30
        for third in (out[: len(out) // 3], out[len(out) // 3 : 2 * len(out) // 3], out[2 * len(out) // 3 :]):
            assert len(set(third)) > 1

    def test_deterministic(self):
        assert _run(self.make(), self.inputs()) == _run(self.make(), self.inputs())

    def test_reset_gives_power_on_behaviour(self):
        device, u = self.make(), self.inputs()
        _run(device, u[:20])
        device.inject(Stuck())
        _run(device, u[20:])
        device.reset()
        assert device.fault is None
        assert device.stats == self.make().stats
        assert _run(device, u) == _run(self.make(), u)

    def test_stuck_freezes_the_output(self):
        device, u = self.make(), self.inputs()
        last = _run(device, u[:10])[-1]
        device.inject(Stuck())
        assert _run(device, u[10:]) == [last] * (len(u) - 10)

    def test_stuck_before_the_first_step_holds_the_first_output(self):
        device, u = self.make(), self.inputs()
        first = self.make().step(*u[0])
        device.inject(Stuck())
        assert _run(device, u) == [first] * len(u)

    def test_open_circuit_gives_the_safe_output(self):
        device, u = self.make(), self.inputs()
        device.inject(OpenCircuit())
        assert _run(device, u) == [self.open_circuit_output(x) for x in u]

    def test_takes_the_declared_fault_kinds(self):
        device = self.make()
        assert device.supported_faults == self.fault_kinds

    def test_removing_the_fault_restores_normal_behaviour(self, fault):
        # The physics keeps running under the fault: afterwards the device matches a never-faulted twin.
        device, u = self.make(), self.inputs()
        twin = _run(self.make(), u)
        n = len(u) // 3
        _run(device, u[:n])
        device.inject(fault)
        faulted = _run(device, u[n : 2 * n])
        device.inject(None)
        assert _run(device, u[2 * n :]) == twin[2 * n :]
        assert faulted != twin[n : 2 * n]  # the fault did act: the check above is not vacuous

    def test_fault_name(self, fault):
        device = self.make()
        assert device.fault_name is None
        device.inject(fault)
        assert device.fault_name == fault.kind
        device.inject(None)
        assert device.fault_name is None

    def test_stats_count_steps_and_fault_steps(self):
        device, u = self.make(), self.inputs()
        assert (device.steps, device.fault_steps) == (0, 0)
        _run(device, u[:10])
        device.inject(OpenCircuit())
        _run(device, u[10:15])
        device.inject(None)
        _run(device, u[15:])
        assert (device.steps, device.fault_steps) == (len(u), 5)
        assert device.stats["steps"] == len(u) and device.stats["fault_steps"] == 5

    @pytest.mark.parametrize("not_a_fault", [Stuck, Gain, "stuck", 2.0], ids=repr)
    def test_inject_rejects_what_is_not_a_fault(self, not_a_fault):
        with pytest.raises(TypeError, match="inject"):
            self.make().inject(not_a_fault)


# --- pressure sensor ------------------------------------------------------------------------------


def _quiet(**changes) -> PressureSensorParams:
    return PressureSensorParams(noise_std_bar=0.0, **changes)


class TestPressureSensor(RigDeviceContract):
    fault_kinds = frozenset({Stuck, Offset, OpenCircuit, Gain, Noise, Drift, Saturation})

    def make(self) -> PressureSensor:
        return PressureSensor(PressureSensorParams(), seed=7)

    def inputs(self) -> list[tuple]:
        return [(100.0 + 80.0 * math.sin(k / 5.0), DT) for k in range(60)]

    def open_circuit_output(self, step_inputs: tuple) -> object:
        return math.nan  # "not available", the one sentinel the bench and the wire use

    def test_resolution_is_the_range_over_the_codes(self):
        assert PressureSensor().resolution_bar == pytest.approx(250.0 / 4095.0, rel=1e-15)
        assert PressureSensor(
            PressureSensorParams(range_min_bar=-10.0, range_max_bar=10.0, adc_bits=8)
        ).resolution_bar == pytest.approx(20.0 / 255.0, rel=1e-15)

    @pytest.mark.parametrize("dt_s", [1e-3, 1e-4, 2.5e-5])
    def test_step_response_reaches_63_percent_at_the_lag(self, dt_s):
        sensor = PressureSensor(_quiet())
        sensor.step(0.0, dt_s)  # settles at 0 bar; the step to 100 bar comes next
        n = round(sensor.params.lag_s / dt_s)
        readings = [sensor.step(100.0, dt_s) for _ in range(n)]
        assert readings[-1] == pytest.approx(100.0 * (1.0 - math.exp(-1.0)), abs=sensor.resolution_bar)
        assert readings[0] < readings[-1] < 100.0 - 10 * sensor.resolution_bar

    def test_first_reading_is_settled(self):
        sensor = PressureSensor(_quiet())
        assert sensor.step(110.0, DT) == pytest.approx(110.0, abs=sensor.resolution_bar / 2)

    def test_output_is_on_an_adc_code_and_within_range(self):
        sensor = PressureSensor(PressureSensorParams(noise_std_bar=0.5), seed=3)
        res = sensor.resolution_bar
        for k in range(5000):
            out = sensor.step(-40.0 + 330.0 * (0.5 + 0.5 * math.sin(k / 40.0)), DT)  # sweeps beyond both ends
            assert 0.0 <= out <= 250.0
            assert abs(out / res - round(out / res)) < 1e-9

    def test_noise_std(self):
        sensor = PressureSensor(PressureSensorParams(), seed=11)
        samples = [sensor.step(50.0, DT) for _ in range(10_000)]
        # Rounding to a code adds a near-uniform error of variance resolution^2 / 12 on top of the Gaussian
        # noise (accurate here: the noise std, 0.82 codes, is large enough to spread the error over a code).
        expected = math.sqrt(0.05**2 + sensor.resolution_bar**2 / 12.0)
        assert statistics.pstdev(samples) == pytest.approx(expected, abs=0.005)
        assert statistics.fmean(samples) == pytest.approx(50.0, abs=0.005)

    def test_different_seeds_give_different_noise(self):
        a, b = PressureSensor(seed=1), PressureSensor(seed=2)
        ra = [a.step(50.0, DT) for _ in range(100)]
        rb = [b.step(50.0, DT) for _ in range(100)]
        assert ra != rb
        assert sum(x != y for x, y in zip(ra, rb)) > 30

    @pytest.mark.parametrize("true_bar, reading_bar", [(300.0, 250.0), (250.0, 250.0), (-20.0, 0.0), (0.0, 0.0)])
    def test_inputs_beyond_the_range_clip(self, true_bar, reading_bar):
        sensor = PressureSensor(_quiet())
        assert [sensor.step(true_bar, DT) for _ in range(5)] == [reading_bar] * 5

    def test_offset_shifts_the_reading(self):
        healthy, faulty = PressureSensor(_quiet()), PressureSensor(_quiet())
        faulty.inject(Offset(2.0))
        for k in range(50):
            p = 50.0 + k
            assert faulty.step(p, DT) - healthy.step(p, DT) == pytest.approx(2.0, abs=healthy.resolution_bar)

    def test_offset_stays_within_the_range_and_on_a_code(self):
        sensor = PressureSensor(_quiet(lag_s=0.0))
        sensor.inject(Offset(5.0))
        assert sensor.step(249.0, DT) == 250.0
        sensor.inject(Offset(-5.0))
        assert sensor.step(2.0, DT) == 0.0
        sensor.inject(Offset(0.01))  # less than half a code: the reading stays on the code
        out = sensor.step(100.0, DT)
        assert out == PressureSensor(_quiet()).step(100.0, DT)
        assert abs(out / sensor.resolution_bar - round(out / sensor.resolution_bar)) < 1e-9

    @pytest.mark.parametrize("dt_s", [0.0, -1e-3, math.nan])
    def test_rejects_a_non_positive_step(self, dt_s):
        with pytest.raises(ValueError, match="dt_s"):
            PressureSensor().step(50.0, dt_s)

    @pytest.mark.parametrize("true_bar", [math.nan, math.inf])
    def test_rejects_a_non_finite_pressure(self, true_bar):
        with pytest.raises(ValueError, match="true_pressure_bar"):
            PressureSensor().step(true_bar, DT)

    @pytest.mark.parametrize(
        "field, value",
        [
            ("range_max_bar", 0.0),  # not above range_min_bar
            ("range_min_bar", math.nan),
            ("adc_bits", 0),
            ("adc_bits", 12.0),
            ("adc_bits", 25),
            ("lag_s", -0.001),
            ("noise_std_bar", -0.01),
            ("noise_std_bar", math.inf),
        ],
    )
    def test_invalid_params_name_the_field(self, field, value):
        with pytest.raises(ValueError, match=field):
            PressureSensorParams(**{field: value})

    def test_zero_lag_follows_at_once(self):
        sensor = PressureSensor(_quiet(lag_s=0.0))
        sensor.step(0.0, DT)
        assert sensor.step(80.0, DT) == pytest.approx(80.0, abs=sensor.resolution_bar / 2)


# --- reducing-valve driver ------------------------------------------------------------------------


class TestReducingValveDriver(RigDeviceContract):
    fault_kinds = frozenset({Stuck, Offset, OpenCircuit})

    def make(self) -> ReducingValveDriver:
        return ReducingValveDriver(ReducingValveDriverParams())

    def inputs(self) -> list[tuple]:
        # (request, regulate, bcu_healthy, master cylinder, dt): mostly regulating, with a BCU dropout and a
        # pass-through request in each third.
        out = []
        for k in range(60):
            healthy = k % 20 not in (5, 6, 7)
            regulate = k % 20 not in (12, 13)
            out.append((10.0 + k, regulate, healthy, 30.0 + 0.5 * k, DT))
        return out

    def open_circuit_output(self, step_inputs: tuple) -> object:
        return ValveCommand(False, step_inputs[3])

    @pytest.mark.parametrize(
        "request_bar, pressure_bar", [(30.0, 30.0), (0.0, 0.0), (-5.0, 0.0), (250.0, 250.0), (400.0, 250.0)]
    )
    def test_healthy_regulation_passes_the_clipped_request(self, request_bar, pressure_bar):
        assert ReducingValveDriver().step(request_bar, True, True, 40.0, DT) == ValveCommand(True, pressure_bar)

    def test_max_command_is_a_parameter(self):
        driver = ReducingValveDriver(ReducingValveDriverParams(max_command_bar=80.0))
        assert driver.step(100.0, True, True, 40.0, DT) == ValveCommand(True, 80.0)

    def test_unhealthy_bcu_gives_pass_through(self):
        driver = ReducingValveDriver()
        assert driver.step(30.0, True, False, 42.5, DT) == ValveCommand(False, 42.5)

    def test_pass_through_request_is_not_a_fallback(self):
        driver = ReducingValveDriver()
        assert driver.step(30.0, False, True, 42.5, DT) == ValveCommand(False, 42.5)
        assert driver.step(30.0, False, False, 42.5, DT) == ValveCommand(False, 42.5)
        assert driver.fallbacks == 0

    @pytest.mark.parametrize("request_bar", [math.nan, math.inf, -math.inf])
    def test_non_finite_request_gives_pass_through(self, request_bar):
        driver = ReducingValveDriver()
        assert driver.step(request_bar, True, True, 42.5, DT) == ValveCommand(False, 42.5)
        assert driver.fallbacks == 1

    def test_fallbacks_are_counted_once_per_episode(self):
        driver = ReducingValveDriver()
        healthy = [True] * 5 + [False] * 5 + [True] * 5 + [False] * 3 + [True] * 2
        for ok in healthy:
            driver.step(20.0, True, ok, 30.0, DT)
        assert driver.fallbacks == 2
        assert driver.stats["fallbacks"] == 2

    def test_an_unhealthy_bcu_at_power_on_is_one_fallback(self):
        driver = ReducingValveDriver()
        for _ in range(5):
            driver.step(20.0, True, False, 30.0, DT)
        assert driver.fallbacks == 1

    def test_open_circuit_while_regulating_is_a_fallback(self):
        driver = ReducingValveDriver()
        driver.step(20.0, True, True, 30.0, DT)
        driver.inject(OpenCircuit())
        assert driver.step(20.0, True, True, 30.0, DT) == ValveCommand(False, 30.0)
        driver.step(20.0, True, True, 30.0, DT)
        assert driver.fallbacks == 1

    def test_offset_shifts_the_regulated_pressure_only(self):
        driver = ReducingValveDriver()
        driver.inject(Offset(2.0))
        assert driver.step(30.0, True, True, 40.0, DT) == ValveCommand(True, 32.0)
        assert driver.step(249.0, True, True, 40.0, DT) == ValveCommand(True, 250.0)
        assert driver.step(30.0, True, False, 40.0, DT) == ValveCommand(False, 40.0)

    @pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
    def test_invalid_params_name_the_field(self, value):
        with pytest.raises(ValueError, match="max_command_bar"):
            ReducingValveDriverParams(max_command_bar=value)


# --- pump driver ----------------------------------------------------------------------------------


def _sawtooth_bar() -> list[float]:
    """125 -> 95 -> 125 bar in 0.5 bar steps (exact binary fractions, so the thresholds are hit exactly)."""
    down = [k / 2 for k in range(250, 189, -1)]
    return down + [k / 2 for k in range(191, 251)]


class TestPumpDriver(RigDeviceContract):
    fault_kinds = frozenset({Stuck, OpenCircuit})

    def make(self) -> PumpDriver:
        return PumpDriver(PumpDriverParams())

    def inputs(self) -> list[tuple]:
        return [(p, DT) for p in _sawtooth_bar()[::6] * 3]  # three coarse sawteeth, one on/off cycle each

    def open_circuit_output(self, step_inputs: tuple) -> object:
        return False

    def test_sawtooth_switches_exactly_at_the_thresholds(self):
        trace = _sawtooth_bar()
        pump = PumpDriver()
        out = [pump.step(p, DT) for p in trace]
        turn = trace.index(95.0)
        # Off from 125 down to 100 inclusive, on below 100 and back up to 120 inclusive, off above 120.
        expected = [p < 100.0 if k <= turn else p <= 120.0 for k, p in enumerate(trace)]
        assert out == expected
        switches = [(trace[k], out[k]) for k in range(1, len(out)) if out[k] != out[k - 1]]
        assert switches == [(99.5, True), (120.5, False)]
        assert pump.starts == 1

    def test_holds_at_exactly_the_thresholds(self):
        pump = PumpDriver()
        assert [pump.step(p, DT) for p in (110.0, 100.0, 120.0)] == [True, True, True]
        assert [pump.step(p, DT) for p in (120.5, 120.0, 100.0, 110.0)] == [False, False, False, False]

    @pytest.mark.parametrize(
        "first_bar, on", [(50.0, True), (110.0, True), (119.9, True), (120.0, False), (125.0, False)]
    )
    def test_power_on_runs_below_the_off_threshold(self, first_bar, on):
        assert PumpDriver().step(first_bar, DT) is on

    def test_lost_reading_stops_the_pump(self):
        pump = PumpDriver()
        assert pump.step(90.0, DT) is True
        assert pump.step(math.nan, DT) is False
        # The hysteresis state was forgotten: the next reading follows the power-on rule.
        assert pump.step(110.0, DT) is True
        assert pump.starts == 2

    def test_open_circuit_stops_the_pump_below_the_on_threshold(self):
        pump = PumpDriver()
        pump.inject(OpenCircuit())
        assert [pump.step(p, DT) for p in (90.0, 80.0)] == [False, False]
        assert pump.starts == 0

    def test_starts_are_counted(self):
        pump = PumpDriver()
        for p in _sawtooth_bar() * 3:
            pump.step(p, DT)
        assert pump.starts == 3
        assert pump.stats["starts"] == 3

    def test_offset_does_not_apply(self):
        with pytest.raises(ValueError, match="Offset"):
            PumpDriver().inject(Offset(2.0))

    @pytest.mark.parametrize(
        "changes, field",
        [
            ({"on_below_bar": 120.0}, "on_below_bar"),
            ({"on_below_bar": 130.0}, "on_below_bar"),
            ({"on_below_bar": -1.0}, "on_below_bar"),
            ({"off_above_bar": math.nan}, "off_above_bar"),
            ({"off_above_bar": True}, "off_above_bar"),
        ],
    )
    def test_invalid_params_name_the_field(self, changes, field):
        with pytest.raises(ValueError, match=field):
            PumpDriverParams(**changes)

    def test_custom_thresholds(self):
        pump = PumpDriver(PumpDriverParams(on_below_bar=60.0, off_above_bar=70.0))
        assert [pump.step(p, DT) for p in (75.0, 65.0, 59.0, 65.0, 71.0)] == [False, False, True, True, False]


def test_contract_is_not_collected_on_its_own():
    assert not RigDeviceContract.__name__.startswith("Test")
