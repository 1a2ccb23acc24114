"""regen.command() was rewritten for speed only (the measurements unpacked once, Command without its
Python-level __new__): it is held here to its previous form, kept verbatim as the reference, to the bit,
over the measurements' whole range, NaN and infinities included."""

from __future__ import annotations

import functools
import math
import struct

from hypothesis import given, settings
from hypothesis import strategies as st

from hil.bcu.regen import (
    ALGORITHMS,
    BLENDINGS,
    PASS_THROUGH,
    BrakeGeometry,
    Command,
    Measurements,
    RegenParams,
    axle_nm_per_bar,
    command,
    motor_regen_capability_nm,
    w1_soc,
    w2_speed,
)
from hil.io.files.config import load_vehicle
from hil.runtime.links import geometry


def previous_command(
    p: RegenParams, g: BrakeGeometry, m: Measurements, algorithm: str, blending: str = "closed"
) -> Command:
    """regen.command() as it was before the lean CAN path (issue 14), verbatim."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be 'I' or 'II', got {algorithm!r}")
    if blending not in BLENDINGS:
        raise ValueError(f"blending must be 'closed' or 'open', got {blending!r}")
    if not all(math.isfinite(x) for x in m):
        p_m = m.master_cylinder_bar
        return PASS_THROUGH._replace(front_pressure_bar=p_m if math.isfinite(p_m) and p_m > 0.0 else 0.0)
    p_m = m.master_cylinder_bar if m.master_cylinder_bar > 0.0 else 0.0
    front_per_bar = axle_nm_per_bar(g.front_cylinder_area_m2, g)
    t_front = p_m * front_per_bar
    if p_m < p.brake_detect_bar:
        return Command(0.0, p_m, True, 0.0, t_front)
    t_m = motor_regen_capability_nm(p, g, m.motor_speed_rad_s)
    t_reg = w1_soc(p, m.soc_pct) * w2_speed(p, m.vehicle_speed_kmh) * t_m
    if m.motor_speed_rad_s > 0.0:
        battery_nm = (m.charge_limit_w if m.charge_limit_w > 0.0 else 0.0) / m.motor_speed_rad_s
        t_reg = t_reg if t_reg < battery_nm else battery_nm
    else:
        t_reg = 0.0
    gear = m.cvt_ratio * g.final_drive_ratio
    t_r = gear * t_reg
    if algorithm == "I" and t_r > t_front:
        t_r = t_front
        t_reg = t_r / gear
    applied = t_r
    if blending == "closed":
        actual = gear * m.regen_actual_nm
        applied = actual if actual < t_r else t_r
        applied = applied if applied > 0.0 else 0.0
    dp = applied / front_per_bar
    p_f = p_m - dp
    return Command(t_reg, p_f if p_f > 0.0 else 0.0, True, t_r, t_front)


@functools.cache
def car(name: str) -> tuple[RegenParams, BrakeGeometry]:
    cfg = load_vehicle(name)
    return cfg.regen, geometry(cfg)


def _bits(c: Command) -> tuple[object, ...]:
    return tuple(struct.pack(">d", x) if isinstance(x, float) else x for x in c)


def _value(lo: float, hi: float) -> st.SearchStrategy[float]:
    """Mostly the physical range, now and then anything a float can be."""
    return st.floats(lo, hi) | st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([0.0, -0.0, lo, hi])


@settings(max_examples=3000, deadline=None)
@given(
    name=st.sampled_from(["yeo2002_10kw", "yeo2002_30kw"]),
    algorithm=st.sampled_from(ALGORITHMS),
    blending=st.sampled_from(BLENDINGS),
    m=st.builds(
        Measurements,
        _value(-5.0, 200.0),
        _value(0.0, 150.0),
        _value(-10.0, 800.0),
        _value(0.0, 3.0),
        _value(0.0, 100.0),
        _value(-1e3, 60e3),
        _value(-5.0, 100.0),
    ),
)
def test_command_is_its_previous_form_to_the_bit(name: str, algorithm: str, blending: str, m: Measurements) -> None:
    p, g = car(name)
    got, want = command(p, g, m, algorithm, blending), previous_command(p, g, m, algorithm, blending)
    assert type(got) is Command and _bits(got) == _bits(want), (m, got, want)
