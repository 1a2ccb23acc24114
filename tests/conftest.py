"""Shared fixtures: the shipped parameter sets, loaded once per session."""

from __future__ import annotations

import itertools
import os

import pytest

from hil.config import VehicleConfig
from hil.io.files.config import load_vehicle
from tests.support import netns as _netns


@pytest.fixture(scope="session")
def car10() -> VehicleConfig:
    return load_vehicle("yeo2002_10kw")


@pytest.fixture(scope="session")
def car30() -> VehicleConfig:
    return load_vehicle("yeo2002_30kw")


@pytest.fixture(scope="session")
def udds10(car10):
    """One plant-only UDDS drive of the 10 kW car, every step recorded, shared by the tests that read it."""
    from hil.io.files.schedule import load_schedule
    from hil.simulate import drive

    return drive(car10, load_schedule("udds"), record_every=1)


_ns_ids = itertools.count()


def _tier_unavailable(reason: str) -> None:
    """A tier that cannot run here is skipped with its reason, except in CI, where it is a failure."""
    if os.environ.get("CI") == "true":
        pytest.fail(f"CI must run this tier, but: {reason}")
    pytest.skip(reason)


@pytest.fixture
def netns():
    """A private network namespace for this test (cross-process tier), removed afterwards."""
    reason = _netns.unavailable_reason()
    if reason:
        _tier_unavailable(reason)
    name = f"hilb{os.getpid()}x{next(_ns_ids)}"
    _netns.create(name)
    try:
        yield name
    finally:
        _netns.delete(name)
