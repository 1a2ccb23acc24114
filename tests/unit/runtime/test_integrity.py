"""Braking integrity's accounting: a deficit counts once it has outlasted the tolerance, only while braking."""

from __future__ import annotations

import pytest

from hil.runtime.bench import Integrity

DT = 1e-3


def feed(i: Integrity, pattern: list[tuple[int, bool, float]]) -> None:
    """(steps, braking, deficit as a share of a 1000 N m demand) runs, in order."""
    k = 0
    for steps, braking, share in pattern:
        for _ in range(steps):
            i.step(k * DT, DT, braking, 1000.0, share * 1000.0)
            k += 1


def test_a_deficit_shorter_than_the_tolerance_is_not_counted():
    i = Integrity(tolerance_s=0.04)
    feed(i, [(100, True, 0.0), (39, True, 0.5), (100, True, 0.0)])
    assert (i.deficit_s, i.episodes, i.max_pct) == (0.0, 0, 0.0)


def test_a_longer_one_counts_from_the_tolerance_on():
    i = Integrity(tolerance_s=0.04)
    feed(i, [(100, True, 0.0), (140, True, 0.3), (50, True, 0.04), (60, True, 0.2)])
    assert i.episodes == 2 and i.max_pct == pytest.approx(30.0)
    assert i.deficit_s == pytest.approx((140 - 40 + 60 - 40) * DT, abs=1.5 * DT)


def test_only_while_braking_and_above_the_threshold():
    i = Integrity(tolerance_s=0.04)
    feed(i, [(500, False, 0.9), (500, True, 0.049)])
    assert i.deficit_s == 0.0 and i.episodes == 0
