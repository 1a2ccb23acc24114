"""Motor/generator on the engine shaft: torque-speed envelope of Fig. 2, T_m = K_t I of eq. (8), loss map."""

from __future__ import annotations

from dataclasses import dataclass

from hil.params import param, require
from hil.units import RPM


@dataclass(frozen=True)
class MotorParams:
    max_power_kw: float = param(
        "rated power (10 or 30 kW)",
        gt=0,
        within=(1, 500),
        unit="kW",
        why="a mild hybrid's starter-generator (a few kW) to a large traction motor",
    )
    max_torque_nm: float = param(
        "torque at 0 r/min (Table 1: 50 or 150 N m)",
        gt=0,
        within=(5, 2000),
        unit="N m",
        why="a belt starter-generator (tens of N m) to a bus's traction motor",
    )
    max_speed_rpm: float = param(
        "highest speed with torque available",
        gt=0,
        within=(1000, 25_000),
        unit="r/min",
        why="a slow hub motor to a high-speed traction machine (about 20000)",
    )
    inertia_kg_m2: float = param(
        "rotor inertia J_m",
        ge=0,
        within=(0.001, 2),
        unit="kg m2",
        why="rotors of 10-100 kW machines are 0.01-0.2 kg m2",
    )
    torque_constant_nm_a: float = param(
        "K_t of eq. (8)",
        gt=0,
        within=(0.05, 5),
        unit="N m/A",
        why="traction machines: 0.1-2 N m per ampere",
    )
    copper_loss_w_per_nm2: float = param(
        "loss map: copper loss per torque squared",
        ge=0,
        within=(0, 10),
        unit="W/(N m)2",
        why="0: lossless; 10 would burn 25 kW at 50 N m",
    )
    iron_loss_w_per_rad_s: float = param(
        "loss map: iron loss per shaft speed",
        ge=0,
        within=(0, 20),
        unit="W s/rad",
        why="0: lossless; 20 is 12 kW at 600 rad/s, beyond any machine of this class",
    )
    windage_loss_w_per_rad3_s3: float = param(
        "loss map: windage loss per speed cubed",
        ge=0,
        within=(0, 1e-4),
        unit="W s3/rad3",
        why="0: lossless; 1e-4 is 22 kW at 600 rad/s",
    )
    inverter_loss_w: float = param(
        "loss map: constant inverter loss while torque is applied",
        ge=0,
        within=(0, 5000),
        unit="W",
        why="0: lossless; a large inverter's switching and standby loss is a few kW at most",
    )

    def __post_init__(self) -> None:
        require(
            self.max_power_kw * 1e3 / self.max_torque_nm < self.max_speed_rpm * RPM,
            "max_speed_rpm",
            f"must be above the base speed max_power_kw / max_torque_nm "
            f"({self.max_power_kw * 1e3 / self.max_torque_nm / RPM:.0f} r/min): the motor would never reach its "
            "rated power",
        )

    @property
    def base_speed_rad_s(self) -> float:
        """Corner of Fig. 2: constant torque below, constant power above (docs/model.md#motor: P_max / T_max)."""
        return self.max_power_kw * 1e3 / self.max_torque_nm


def available_torque_nm(p: MotorParams, w_rad_s: float) -> float:
    """Envelope of Fig. 2, the same for motoring and generating (magnitude, N m)."""
    if w_rad_s <= p.base_speed_rad_s:
        return p.max_torque_nm
    if w_rad_s >= p.max_speed_rpm * RPM:
        return 0.0
    return p.max_power_kw * 1e3 / w_rad_s


def electrical_power_w(p: MotorParams, torque_nm: float, w_rad_s: float) -> float:
    """Inverter DC power: mechanical power plus the loss map (positive drawn from the battery).

    The loss model (copper ~T^2, iron ~w, windage ~w^3, inverter constant) is the efficiency map for
    motoring and generating alike; with no torque the inverter is off and draws nothing.
    """
    if torque_nm == 0.0:
        return 0.0
    w = w_rad_s if w_rad_s > 0.0 else 0.0
    loss = (
        p.copper_loss_w_per_nm2 * torque_nm * torque_nm
        + p.iron_loss_w_per_rad_s * w
        + p.windage_loss_w_per_rad3_s3 * w * w * w
        + p.inverter_loss_w
    )
    return torque_nm * w + loss


def efficiency(p: MotorParams, torque_nm: float, w_rad_s: float) -> float:
    """Map value: mechanical/electrical when motoring, electrical/mechanical when generating (0..1)."""
    mech = torque_nm * w_rad_s
    elec = electrical_power_w(p, torque_nm, w_rad_s)
    if mech > 0.0:
        return mech / elec
    if mech < 0.0 and elec < 0.0:
        return elec / mech
    return 0.0


def current_a(p: MotorParams, torque_nm: float) -> float:
    """Phase current of eq. (8), I = T_m / K_t."""
    return torque_nm / p.torque_constant_nm_a
