"""Unit conversions between the plant's SI values and the units of the DBC, the record and the paper.

Each is one multiplication or division, written once, so the bench, the BCU and the record convert
the same way (the same float operation on every side of the bus).
"""

from __future__ import annotations

import math

RPM = math.pi / 30.0  # rad/s per r/min
KMH_PER_MPS = 3.6


def mps_to_kmh(x: float) -> float:
    return x * KMH_PER_MPS


def rad_s_to_rpm(x: float) -> float:
    return x / RPM


def rpm_to_rad_s(x: float) -> float:
    return x * RPM


def w_to_kw(x: float) -> float:
    return x * 1e-3


def kw_to_w(x: float) -> float:
    return x * 1e3


def fraction_to_pct(x: float) -> float:
    return x * 100.0
