"""The pressure-reading fault kinds (Gain, Noise, Drift, Saturation): their numbers on the pressure sensor,
their refusal by the drivers and their parameter checks. The contract in test_rig.py covers, for every kind a
device takes, that removing the fault restores a never-faulted twin's output, and fault_name."""

from __future__ import annotations

import math
import statistics

import pytest

from hil.rig.device import (
    Drift,
    Gain,
    Noise,
    Offset,
    OpenCircuit,
    RigDevice,
    Saturation,
    Stuck,
)
from hil.rig.pressure_sensor import PressureSensor, PressureSensorParams
from hil.rig.pump_driver import PumpDriver
from hil.rig.valve_driver import ReducingValveDriver

DT = 1e-3  # the bench loop's step [s]

READING_FAULTS = [Gain(1.1), Noise(2.0), Drift(1.0), Saturation(50.0)]


def _quiet(**changes) -> PressureSensor:
    return PressureSensor(PressureSensorParams(noise_std_bar=0.0, **changes))


def _on_a_code(sensor: PressureSensor, x_bar: float) -> bool:
    codes = x_bar / sensor.resolution_bar
    return abs(codes - round(codes)) < 1e-9


# --- gain -----------------------------------------------------------------------------------------


def test_gain_scales_the_reading():
    sensor = _quiet()
    sensor.inject(Gain(1.1))
    out = sensor.step(100.0, DT)
    assert out == pytest.approx(110.0, abs=sensor.resolution_bar)
    assert _on_a_code(sensor, out)


def test_gain_acts_ahead_of_the_adc():
    # On the analog value, not on the clipped reading: 300 bar halved reads 150, not 125.
    sensor = _quiet()
    sensor.inject(Gain(0.5))
    assert sensor.step(300.0, DT) == pytest.approx(150.0, abs=sensor.resolution_bar)
    sensor.inject(Gain(2.0))
    assert sensor.step(200.0, DT) == 250.0  # clipped to the range


# --- noise ----------------------------------------------------------------------------------------


def test_noise_adds_its_std_to_the_sensors_own():
    sensor = PressureSensor(PressureSensorParams(), seed=3)  # its own noise: 0.05 bar
    sensor.inject(Noise(2.0, seed=9))
    samples = [sensor.step(100.0, DT) for _ in range(5000)]
    assert statistics.pstdev(samples) == pytest.approx(math.sqrt(2.0**2 + 0.05**2), rel=0.10)
    assert statistics.fmean(samples) == pytest.approx(100.0, abs=0.1)
    assert all(_on_a_code(sensor, x) for x in samples)


def test_noise_has_its_own_generator():
    # The sensor's seed does not change the fault's noise (on a quiet sensor), the fault's seed does, and the
    # sequence starts again at each injection.
    a, b = PressureSensor(PressureSensorParams(noise_std_bar=0.0), seed=1), _quiet()
    a.inject(Noise(2.0, seed=4))
    ra = [a.step(100.0, DT) for _ in range(200)]
    for _ in range(50):
        b.step(100.0, DT)
    b.inject(Noise(2.0, seed=4))
    assert [b.step(100.0, DT) for _ in range(200)] == ra
    b.inject(Noise(2.0, seed=5))
    assert sum(x != y for x, y in zip([b.step(100.0, DT) for _ in range(200)], ra)) > 100


def test_noise_leaves_the_sensors_own_noise_sequence_untouched():
    healthy, faulty = PressureSensor(seed=7), PressureSensor(seed=7)
    faulty.inject(Noise(2.0))
    for _ in range(100):
        healthy.step(80.0, DT)
        faulty.step(80.0, DT)
    faulty.inject(None)
    assert [faulty.step(80.0, DT) for _ in range(100)] == [healthy.step(80.0, DT) for _ in range(100)]


# --- drift ----------------------------------------------------------------------------------------


def test_drift_grows_with_the_time_since_injection():
    sensor = _quiet()
    sensor.step(100.0, DT)
    sensor.inject(Drift(1.0))
    readings = [sensor.step(100.0, DT) for _ in range(2000)]  # 2 s
    assert readings[-1] == pytest.approx(102.0, abs=sensor.resolution_bar)
    assert readings[999] == pytest.approx(101.0, abs=sensor.resolution_bar)
    assert readings == sorted(readings)
    assert all(_on_a_code(sensor, x) for x in readings)


def test_drift_time_is_the_sum_of_the_steps():
    sensor = _quiet()
    sensor.inject(Drift(-2.0))
    for dt_s in [1e-3] * 500 + [1e-4] * 5000:  # 0.5 s + 0.5 s
        out = sensor.step(100.0, dt_s)
    assert out == pytest.approx(98.0, abs=sensor.resolution_bar)


def test_drift_starts_again_at_each_injection():
    sensor = _quiet()
    sensor.inject(Drift(1.0))
    for _ in range(1000):
        sensor.step(100.0, DT)
    sensor.inject(None)
    assert sensor.step(100.0, DT) == pytest.approx(100.0, abs=sensor.resolution_bar)
    sensor.inject(Drift(1.0))
    assert sensor.step(100.0, DT) == pytest.approx(100.001, abs=sensor.resolution_bar)


# --- saturation -----------------------------------------------------------------------------------


def test_saturation_caps_the_reading():
    sensor = _quiet()
    sensor.inject(Saturation(50.0))
    out = sensor.step(100.0, DT)
    assert out == pytest.approx(50.0, abs=sensor.resolution_bar)
    assert out <= 50.0 and _on_a_code(sensor, out)


def test_saturation_passes_what_is_below_it():
    healthy, faulty = PressureSensor(seed=2), PressureSensor(seed=2)
    faulty.inject(Saturation(50.0))
    for p in [10.0, 30.0, 49.0]:
        assert [faulty.step(p, DT) for _ in range(20)] == [healthy.step(p, DT) for _ in range(20)]


def test_saturation_never_exceeds_its_level():
    # Above the level the reading is the highest code not above it; below, the healthy reading.
    params = PressureSensorParams(noise_std_bar=0.5)
    healthy, faulty = PressureSensor(params, seed=3), PressureSensor(params, seed=3)
    res = healthy.resolution_bar
    for max_bar in [50.0, 50.01, 50.0 + res / 2, 50.0 - res / 2, 0.0, 250.0]:
        faulty.inject(Saturation(max_bar))
        for k in range(500):
            p = -40.0 + 330.0 * (0.5 + 0.5 * math.sin(k / 40.0))  # sweeps beyond both ends of the range
            out, twin = faulty.step(p, DT), healthy.step(p, DT)
            assert out <= max_bar and _on_a_code(faulty, out)
            assert out == twin if twin <= max_bar else max_bar - res < out


@pytest.mark.parametrize("max_bar", [-0.1, 250.1, 1e6])
def test_saturation_outside_the_range_is_refused(max_bar):
    sensor = PressureSensor()
    sensor.inject(Gain(1.1))
    with pytest.raises(ValueError, match="max_bar"):
        sensor.inject(Saturation(max_bar))
    assert sensor.fault == Gain(1.1)  # a refused fault leaves the one before in place


# --- all reading faults ---------------------------------------------------------------------------


@pytest.mark.parametrize("fault", READING_FAULTS, ids=repr)
def test_reading_faults_are_deterministic_and_reset_clears_them(fault):
    def run(sensor: PressureSensor) -> list[float]:
        out = [sensor.step(100.0 + 80.0 * math.sin(k / 50.0), DT) for k in range(100)]
        sensor.inject(fault)
        out += [sensor.step(100.0 + 80.0 * math.sin(k / 50.0), DT) for k in range(100, 400)]
        return out

    sensor = PressureSensor(seed=4)
    first = run(sensor)
    assert first == run(PressureSensor(seed=4))
    sensor.reset()
    assert sensor.fault is None and sensor.fault_name is None
    assert run(sensor) == first  # the episode's state (noise generator, drift time) is back to power-on


@pytest.mark.parametrize("fault", READING_FAULTS, ids=repr)
def test_reading_faults_count_as_fault_steps(fault):
    sensor = PressureSensor()
    sensor.inject(fault)
    for _ in range(7):
        sensor.step(100.0, DT)
    assert (sensor.steps, sensor.fault_steps) == (7, 7)


@pytest.mark.parametrize("make", [ReducingValveDriver, PumpDriver], ids=lambda m: m.__name__)
@pytest.mark.parametrize("fault", READING_FAULTS, ids=repr)
def test_drivers_refuse_reading_faults(make, fault):
    device = make()
    device.inject(Stuck())
    with pytest.raises(ValueError, match=f"{make.__name__}: {type(fault).__name__} does not apply"):
        device.inject(fault)
    assert device.fault == Stuck()


def test_existing_refusal_message_is_kept():
    with pytest.raises(ValueError) as e:
        PumpDriver().inject(Offset(2.0))
    assert str(e.value) == "PumpDriver: Offset does not apply, its output is not a pressure"


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: Gain(0.0), "factor"),
        (lambda: Gain(-1.1), "factor"),
        (lambda: Gain(math.nan), "factor"),
        (lambda: Gain(math.inf), "factor"),
        (lambda: Noise(0.0), "std_bar"),
        (lambda: Noise(-2.0), "std_bar"),
        (lambda: Noise(math.nan), "std_bar"),
        (lambda: Noise(math.inf), "std_bar"),
        (lambda: Noise(2.0, seed=1.5), "seed"),
        (lambda: Noise(2.0, seed=True), "seed"),
        (lambda: Drift(0.0), "bar_per_s"),
        (lambda: Drift(math.nan), "bar_per_s"),
        (lambda: Drift(-math.inf), "bar_per_s"),
        (lambda: Saturation(math.nan), "max_bar"),
        (lambda: Saturation(math.inf), "max_bar"),
        (lambda: Offset(math.nan), "amount_bar"),
    ],
)
def test_invalid_fault_parameters_name_the_parameter(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_fault_names_for_the_run_record():
    sensor = PressureSensor()
    names = {}
    for fault in [Stuck(), Offset(1.0), Gain(1.1), Noise(1.0), Drift(1.0), Saturation(50.0), OpenCircuit()]:
        sensor.inject(fault)
        names[type(fault).__name__] = sensor.fault_name
    assert names == {
        "Stuck": "stuck",
        "Offset": "offset",
        "Gain": "gain",
        "Noise": "noise",
        "Drift": "drift",
        "Saturation": "saturation",
        "OpenCircuit": "open_circuit",
    }


def test_inject_names_the_constructor_of_a_fault_class():
    with pytest.raises(TypeError, match=r"pass an instance: Gain\(factor\)"):
        PressureSensor().inject(Gain)  # type: ignore[arg-type]


# --- the supported set ----------------------------------------------------------------------------


class _Probe(RigDevice[[float], float]):
    def _sample(self, x: float) -> float:
        return x

    def _open_circuit(self, x: float) -> float:
        return math.nan

    def _reset(self) -> None:
        pass

    def _offset(self, out: float, amount_bar: float) -> float:
        return out + amount_bar


def test_a_device_takes_only_the_kinds_it_lists():
    class NoOffset(_Probe):
        supported_faults = frozenset({Stuck, OpenCircuit})

    with pytest.raises(ValueError, match="Offset does not apply"):
        NoOffset().inject(Offset(1.0))
    assert _Probe.supported_faults == {Stuck, Offset, OpenCircuit}
    assert PumpDriver.supported_faults == {Stuck, OpenCircuit}


def test_a_kind_listed_but_not_applied_fails_loudly():
    class Forgetful(_Probe):
        supported_faults = frozenset({Stuck, Offset, OpenCircuit, Gain})

    device = Forgetful()
    device.inject(Gain(1.1))
    with pytest.raises(NotImplementedError, match="Gain"):
        device.step(1.0)
