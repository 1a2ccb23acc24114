"""Front and rear wheel cylinders: pressure-volume characteristics, line dynamics, friction torque P A mu 2 r."""

from __future__ import annotations

from dataclasses import dataclass, field

from hil.params import param, require, require_table
from hil.plant.table import Table


@dataclass(frozen=True)
class WheelBrakeParams:
    front_cylinder_area_m2: float = param(
        "front wheel cylinder area A (assumption: 55 mm piston)",
        gt=0,
        within=(1e-4, 2e-2),
        unit="m2",
        why="one 12 mm piston to four 80 mm pistons of a caliper",
    )
    rear_cylinder_area_m2: float = param(
        "rear wheel cylinder area (assumption)",
        gt=0,
        within=(1e-4, 2e-2),
        unit="m2",
        why="one 12 mm piston to four 80 mm pistons of a caliper",
    )
    pad_friction_coefficient: float = param(
        "pad friction mu (chosen default, docs/model.md#wheel-brakes)",
        gt=0,
        lt=1,
        within=(0.1, 0.9),
        unit="",
        why="organic and sintered pads run at 0.3-0.5, racing pads up to about 0.7",
    )
    effective_radius_m: float = param(
        "brake effective radius r (chosen default, docs/model.md#wheel-brakes)",
        gt=0,
        within=(0.03, 0.4),
        unit="m",
        why="a small drum or disc to a truck's disc (checked to be inside the tyre)",
    )
    pv_pressure_bar: tuple[float, ...] = param(
        "pressure breakpoints of the caliper P-V curves",
        ge=0,
        within=(0, 500),
        unit="bar",
        why="gauge pressure; brake circuits are built for at most a few hundred bar",
    )
    pv_front_axle_cm3: tuple[float, ...] = param(
        "fluid taken by both front calipers",
        ge=0,
        within=(0, 100),
        unit="cm3",
        why="two calipers take a few cm3; 100 cm3 is more than a master cylinder holds",
    )
    pv_rear_axle_cm3: tuple[float, ...] = param(
        "fluid taken by both rear calipers",
        ge=0,
        within=(0, 100),
        unit="cm3",
        why="two calipers take a few cm3; 100 cm3 is more than a master cylinder holds",
    )
    front_line_lag_s: float = param(
        "lag of front pressure behind the master cylinder (valve open)",
        gt=0,
        within=(1e-4, 1),
        unit="s",
        why="a brake line follows in 5-50 ms; 0.1 ms is below a plant step, 1 s a blocked line",
    )
    rear_line_lag_s: float = param(
        "lag of rear pressure behind the master cylinder",
        gt=0,
        within=(1e-4, 1),
        unit="s",
        why="a brake line follows in 5-50 ms; 0.1 ms is below a plant step, 1 s a blocked line",
    )
    ideal_distribution: bool = param("scale rear pressure by axle load (off: evenly distributed, as the paper)")
    front_static_load_fraction: float = param(
        "front axle share of the static weight (ideal distribution)",
        gt=0,
        lt=1,
        within=(0.3, 0.8),
        unit="",
        why="a rear-engined car carries about 0.4 on its front axle, a front-engined one 0.55-0.65",
    )
    front_volume: Table = field(init=False, repr=False, compare=False)
    rear_volume: Table = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for key in ("pv_front_axle_cm3", "pv_rear_axle_cm3"):
            require_table(self.pv_pressure_bar, getattr(self, key), "pv_pressure_bar", key)
            values = getattr(self, key)
            require(all(b >= a for a, b in zip(values, values[1:])), key, "must not decrease with pressure")
        object.__setattr__(self, "front_volume", Table(self.pv_pressure_bar, self.pv_front_axle_cm3))
        object.__setattr__(self, "rear_volume", Table(self.pv_pressure_bar, self.pv_rear_axle_cm3))

    @property
    def rear_pressure_ratio(self) -> float:
        """Rear pressure per master cylinder pressure: 1 (even), or rear/front axle load with ideal distribution."""
        if not self.ideal_distribution:
            return 1.0
        return (1.0 - self.front_static_load_fraction) / self.front_static_load_fraction


def axle_torque_nm(p: WheelBrakeParams, pressure_bar: float, front: bool) -> float:
    """Friction torque of one axle: P A mu 2 r per wheel (two pad faces), two wheels."""
    area = p.front_cylinder_area_m2 if front else p.rear_cylinder_area_m2
    return 2.0 * pressure_bar * 1e5 * area * p.pad_friction_coefficient * 2.0 * p.effective_radius_m
