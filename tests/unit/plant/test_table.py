"""The plant's interpolation primitive: Table (one quantity) and Rows (several on one grid), against
numpy.interp and against each other."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.plant.table import Rows, Table

XS = (0.0, 1.0, 2.5, 4.0)
YS = (10.0, 12.0, 7.0, 7.5)


def test_breakpoints_on_the_grid_are_exact_and_ends_are_held():
    t = Table(XS, YS, points=9)  # grid step 0.5: every breakpoint is a grid point
    assert [t(x) for x in XS] == list(YS)
    assert t(-3.0) == 10.0 and t(1e9) == 7.5
    assert t(1.75) == pytest.approx(np.interp(1.75, XS, YS), abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(-1.0, 5.0))
def test_table_is_numpy_interp_of_its_own_grid(x):
    t = Table(XS, YS, points=1001)
    grid = np.linspace(XS[0], XS[-1], 1001)
    assert t(x) == pytest.approx(float(np.interp(x, grid, np.interp(grid, XS, YS))), abs=1e-12)


def test_on_grid_takes_samples_as_they_are():
    t = Table.on_grid(0.0, 20, [0.0, 1.0, 3.0])  # 0.05 s grid, as the driving schedule's
    assert (t(0.0), t(0.025), t(0.05), t(0.075), t(0.1), t(7.0)) == (0.0, 0.5, 1.0, 2.0, 3.0, 3.0)
    assert t.x1 == pytest.approx(0.1)


@settings(max_examples=200, deadline=None)
@given(st.floats(-2.0, 12.0))
def test_rows_blend_every_column_as_a_table_of_that_column_would(x):
    grid = [float(v) for v in np.linspace(0.0, 10.0, 41)]
    cols = ([g * g for g in grid], [np.sin(g) for g in grid], [5.0 - g for g in grid])
    rows = Rows(0.0, 4.0, list(zip(*cols)))
    got = rows.at(x)
    for col, value in zip(cols, got):
        assert value == Table.on_grid(0.0, 4.0, col)(x)  # the same index and blend, bit for bit


def test_rows_hold_the_end_rows():
    rows = Rows(1.0, 1.0, [(1.0, 2.0), (3.0, 5.0)])
    assert rows.at(0.0) == (1.0, 2.0) and rows.at(1.0) == (1.0, 2.0) and rows.at(9.0) == (3.0, 5.0)
    assert rows.at(1.5) == (2.0, 3.5)


def test_rows_of_unequal_width_are_refused():
    with pytest.raises(ValueError, match="same number of values"):
        Rows(0.0, 1.0, [(1.0, 2.0), (3.0,)])
