"""The start clutch between the shaft and the CVT: its torque capacity follows a ramp while it engages (a
launch below idle) and releases (a stop reaching idle), slipping with the engine held at idle (§4.2.2: the
engine never stops, so the clutch must open before the shaft falls below idle). Eq. (7) folds into eq. (6)
only while it is locked."""

from __future__ import annotations

from dataclasses import dataclass

from hil.params import param


@dataclass(frozen=True)
class ClutchParams:
    torque_rate_nm_s: float = param(
        "rate at which the start clutch's transmitted torque may change while it slips (engaging or releasing)",
        gt=0,
        within=(10, 10_000),
        unit="N m/s",
        why="a creep engagement taking seconds for a few tens of N m to a lock-up in one 10 ms cycle (100 N m); "
        "wet start clutches of belt CVTs pass their launch torque in 0.3-1 s, 50-300 N m/s",
    )


def slip_torque_nm(previous_nm: float, target_nm: float, step_nm: float) -> float:
    """The torque a slipping clutch passes this step: the target (what the engine and motor drive it with,
    0 while it releases), reached from the last step's torque at most step_nm = torque_rate_nm_s dt away;
    never negative (the engine side, held at idle, is the faster: it can only drive the wheels)."""
    lo, hi = previous_nm - step_nm, previous_nm + step_nm
    out = lo if target_nm < lo else (hi if target_nm > hi else target_nm)
    return out if out > 0.0 else 0.0
