"""Shared fixtures: the shipped parameter sets, loaded once per session."""

from __future__ import annotations

import itertools
import os

import pytest

from hil.config import VehicleConfig
from hil.io import mf4
from hil.io.files.config import load_vehicle
from tests.support import netns as _netns

mf4()  # the tests write and read MF4 files in this process (the CLI imports asammdf only when it must)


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


# Fixtures that cost a run or more, shared by several tests: under pytest-xdist (--dist loadgroup, as
# pyproject.toml asks) the tests that use one go to the same worker, so the fixture is made once.
SHARED_RUNS = ("udds10", "udds_embedded", "original", "runs")
FIRST = ("test_socketcan_tier.py", "test_live_view.py")  # the longest (a QEMU guest; chromium from apt): first


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        shared = [name for name in SHARED_RUNS if name in getattr(item, "fixturenames", ())]
        if shared:
            item.add_marker(pytest.mark.xdist_group(name=shared[0]))
    items.sort(key=lambda item: item.path.name not in FIRST)  # stable: the rest keep their order
