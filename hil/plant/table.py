"""The plant's one interpolation primitive: values on a uniform grid, so the hot path is an index and a blend.

numpy.interp resamples breakpoints onto the grid once; a lookup is then O(1) plain-float arithmetic
(numpy scalar calls cost ~1 us each, too much at 1 kHz x 20 lookups). Table holds one quantity, Rows
several sharing one grid (one index for all of them). Both hold the end values outside the grid.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np


class Table:
    """y(x) from breakpoints, linear between them, held at the ends.

    With the default resolution the resampling error of a smooth table is far below its own accuracy;
    breakpoints that fall on the grid are reproduced exactly. Hot loops may inline __call__ on the
    public fields (x0, inv_dx, ys, last), as the CVT's b(i) in hil/plant/plant.py does.
    """

    __slots__ = ("x0", "x1", "inv_dx", "ys", "last")

    def __init__(self, xs: Sequence[float] | np.ndarray, ys: Sequence[float] | np.ndarray, points: int = 1001) -> None:
        xs = np.asarray(xs, dtype=float)
        grid = np.linspace(xs[0], xs[-1], points)
        self._set(
            float(xs[0]),
            float(xs[-1]),
            (points - 1) / (float(xs[-1]) - float(xs[0])),
            np.interp(grid, xs, np.asarray(ys, dtype=float)).tolist(),
        )

    @classmethod
    def on_grid(cls, x0: float, inv_dx: float, values: Sequence[float]) -> Table:
        """A table of values already sampled at x0 + k / inv_dx, k = 0, 1, ..."""
        table = cls.__new__(cls)
        table._set(x0, x0 + (len(values) - 1) / inv_dx, inv_dx, [float(v) for v in values])
        return table

    def _set(self, x0: float, x1: float, inv_dx: float, values: list[float]) -> None:
        self.x0 = x0
        self.x1 = x1
        self.inv_dx = inv_dx
        self.ys = tuple(values) + (values[-1],)  # one extra copy of the last value: ys[k + 1] exists for k = last
        self.last = len(values) - 1

    def __call__(self, x: float) -> float:
        u = (x - self.x0) * self.inv_dx
        if u <= 0.0:
            return self.ys[0]
        k = int(u)
        if k >= self.last:
            return self.ys[self.last]
        ys = self.ys
        y0 = ys[k]
        return y0 + (ys[k + 1] - y0) * (u - k)


class Rows:
    """Several quantities sampled on one uniform grid x0 + k / inv_dx: at(x) -> a tuple of all of them,
    each linear between grid points, held at the ends.

    at() is generated for the row's width once (one unpacked blend per quantity, as a hand-written
    lookup would be): a loop over the columns costs 60 % more per call.
    """

    __slots__ = ("x0", "inv_dx", "rows", "last", "at")

    def __init__(self, x0: float, inv_dx: float, rows: Sequence[Sequence[float]]) -> None:
        self.x0 = x0
        self.inv_dx = inv_dx
        self.rows = tuple(tuple(float(v) for v in row) for row in rows)
        self.last = len(self.rows) - 1
        width = len(self.rows[0])
        if any(len(r) != width for r in self.rows):
            raise ValueError("Rows: every row must have the same number of values")
        a = ", ".join(f"a{i}" for i in range(width))
        b = ", ".join(f"b{i}" for i in range(width))
        blend = ", ".join(f"a{i} + (b{i} - a{i}) * f" for i in range(width))
        source = (
            f"def at(x):\n"
            f"    u = (x - x0) * inv_dx\n"
            f"    if u <= 0.0:\n        return rows[0]\n"
            f"    k = int(u)\n"
            f"    if k >= last:\n        return rows[last]\n"
            f"    f = u - k\n"
            f"    {a}, = rows[k]\n"
            f"    {b}, = rows[k + 1]\n"
            f"    return ({blend},)\n"
        )
        scope: dict[str, Any] = {"x0": x0, "inv_dx": inv_dx, "rows": self.rows, "last": self.last}
        exec(source, scope)  # our own generated source, from the width alone
        self.at: Callable[[float], tuple[float, ...]] = scope["at"]
