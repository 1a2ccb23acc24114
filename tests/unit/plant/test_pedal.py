"""Pedal force from pedal travel: the inverse of the static pedal, booster and master cylinder maps."""

import dataclasses

import numpy as np
import pytest

from hil.io.files.config import load_vehicle
from hil.plant import pedal, stroke_simulator
from hil.plant.master_cylinder import static_pressure_bar
from hil.plant.plant import Plant, PlantInputs, signals

# Both characteristics are piecewise linear and every breakpoint (the Tables' resampling grids, the
# simulator's spring kink and end stop, the booster's port closing and run-out) is on the inversion grid,
# so np.interp reproduces them up to float rounding: a round trip agrees to far better than 1e-9.
ROUND_TRIP_REL = 1e-9


@pytest.fixture(scope="module")
def params():
    return load_vehicle("yeo2002_10kw").plant


def _ideal(params):
    """The rear pressure scaled by axle load: the rear P-V breakpoints land off the front ones."""
    return dataclasses.replace(params, wheel_brakes=dataclasses.replace(params.wheel_brakes, ideal_distribution=True))


def _pressurising_forces(params, valve_active: bool) -> np.ndarray:
    """Pedal forces from just above the port closing force to the one that fills every volume."""
    curve_top = pedal.pedal_force_from_travel_n(
        params, [pedal.travel_at_pressure_mm(params, 1e4, valve_active)], valve_active
    )[0]
    f_close = pedal.pedal_force_from_travel_n(
        params, [pedal.travel_at_pressure_mm(params, 0.0, valve_active)], valve_active
    )[0]
    return np.linspace(f_close * 1.01, curve_top * 0.999, 997)


@pytest.mark.parametrize("valve_active", [False, True])
@pytest.mark.parametrize("ideal", [False, True])
def test_round_trip_force_pressure_travel_force(params, valve_active, ideal):
    p = _ideal(params) if ideal else params
    forces = _pressurising_forces(p, valve_active)
    travel = [pedal.travel_at_pressure_mm(p, static_pressure_bar(p.master_cylinder, f), valve_active) for f in forces]
    back = pedal.pedal_force_from_travel_n(p, np.array(travel), valve_active)
    np.testing.assert_allclose(back, forces, rtol=ROUND_TRIP_REL)


@pytest.mark.parametrize("force_n", [5.0, 40.0, 150.0])
def test_the_plants_own_pedal_travel_maps_back_to_the_held_force(params, force_n):
    # the plant at standstill, the force held until every lag has settled (0.6 s = 40 master cylinder taus)
    plant = Plant(params, 1e-3)
    state = plant.initial_state(60.0)
    for _ in range(600):
        state = plant.step(state, PlantInputs(brake_pedal_force_n=force_n))
    travel = signals(params, state)["pedal_travel_mm"]
    back = pedal.pedal_force_from_travel_n(params, np.array([travel]))[0]
    assert back == pytest.approx(force_n, rel=1e-6)  # the lags' residue exp(-40) is far below this


@pytest.mark.parametrize("valve_active", [False, True])
def test_zero_travel_is_zero_force_and_the_map_is_monotonic(params, valve_active):
    top = pedal.travel_at_pressure_mm(params, 1e4, valve_active)
    travel = np.linspace(0.0, top, 5001)
    force = pedal.pedal_force_from_travel_n(params, travel, valve_active)
    assert force[0] == 0.0
    assert np.all(np.diff(force) > 0.0)


def test_the_free_travel_ramps_to_the_force_that_closes_the_ports(params):
    rest = pedal.travel_at_pressure_mm(params, 0.0)
    mc = params.master_cylinder
    assert rest == pytest.approx(mc.free_travel_mm * mc.pedal_ratio)
    f_rest, f_half = pedal.pedal_force_from_travel_n(params, np.array([rest, rest / 2]))
    assert static_pressure_bar(mc, f_rest) == pytest.approx(0.0, abs=1e-9)
    assert static_pressure_bar(mc, f_rest * 1.001) > 0.0
    assert f_half == pytest.approx(f_rest / 2)


def test_fraction_one_is_the_travel_at_the_simulators_end_stop(params):
    sim = params.stroke_simulator
    end_bar = pedal.simulator_end_stop_bar(sim)
    assert stroke_simulator.travel_mm(sim, end_bar) == pytest.approx(sim.max_travel_mm)
    assert stroke_simulator.travel_mm(sim, end_bar * 0.99) < sim.max_travel_mm
    full = pedal.full_travel_mm(params)
    assert full == pytest.approx(pedal.travel_at_pressure_mm(params, end_bar))
    np.testing.assert_allclose(pedal.travel_from_fraction_mm(params, np.array([0.0, 0.5, 1.0])), [0.0, full / 2, full])
    # the full pedal is reachable: it maps to the force that builds the end-stop pressure
    f_full = pedal.pedal_force_from_travel_n(params, np.array([full]))[0]
    assert static_pressure_bar(params.master_cylinder, f_full) == pytest.approx(end_bar, rel=1e-9)


@pytest.mark.parametrize("bad", [[-0.1], [np.nan], [np.inf]])
def test_negative_or_non_finite_travel_is_an_error(params, bad):
    with pytest.raises(ValueError, match="finite and >= 0"):
        pedal.pedal_force_from_travel_n(params, np.array(bad))


def test_travel_beyond_full_calipers_is_an_error(params):
    top = pedal.travel_at_pressure_mm(params, 1e4)
    with pytest.raises(ValueError, match="beyond the model's full travel"):
        pedal.pedal_force_from_travel_n(params, np.array([top * 1.01]))
