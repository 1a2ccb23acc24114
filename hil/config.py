"""Configuration records of hil-bench: a vehicle parameter set is one YAML file of these sections."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from hil.bcu.regen import RegenParams
from hil.errors import shown
from hil.params import ConfigError, from_mapping, param, require
from hil.plant.driver import DriverParams
from hil.plant.master_cylinder import static_pressure_bar
from hil.plant.plant import PlantParams

# The highest master cylinder pressure a vehicle may reach: brake circuits are built for a few hundred bar,
# and the bench carries 0-250 bar (the DBC's MasterCylPressure, the rig's full scale: hil.criteria's
# PRESSURE_MAX_BAR, which this module may not import).
MASTER_CYLINDER_MAX_BAR = 250.0


@dataclass(frozen=True)
class BusConfig:
    interface: str = param(
        "python-can interface (socketcan, virtual, udp_multicast, pcan, ...) or 'auto' "
        "for python-can's own config file and environment"
    )
    channel: str | None = param("interface channel, e.g. vcan0, can0, PCAN_USBBUS1, a multicast group")
    bitrate: int | None = param(
        "bit rate in bit/s (null: the DBC's)",
        gt=0,
        within=(5000, 1_000_000),
        unit="bit/s",
        why="classical CAN's nominal rates: 10 kbit/s (5 on some adapters) to 1 Mbit/s",
    )
    options: dict[str, Any] = param("interface-specific keyword arguments for python-can")


BCU_MODES = ("embedded", "spawn", "external")
CLOCKS = ("realtime", "lockstep")
BLENDINGS = ("closed", "open")


@dataclass(frozen=True)
class BcuConfig:
    mode: str = param(
        "embedded: our BCU in a thread of the bench on an in-process bus; spawn: our BCU as "
        "its own process on the bus; external: a BCU already on the bus (e.g. real hardware)"
    )
    algorithm: str = param("regen algorithm: I (limits regen to the demand) or II (does not)")
    timeout_cycles: float = param(
        "input timeout in cycle times of each frame",
        gt=1,
        within=(1.5, 100),
        unit="",
        why="more than one cycle, or every frame's jitter is a timeout; 100 cycles (1 s of 10 ms frames) leaves "
        "a lost BCU unnoticed for too long",
    )
    reply_timeout_s: float = param(
        "lockstep: how long the bench waits for the BCU's reply to a cycle",
        gt=0,
        within=(0.01, 600),
        unit="s",
        why="at least a CAN cycle (10 ms); 10 min for a BCU in a slow emulated guest",
    )
    startup_timeout_s: float = param(
        "how long the bench waits for the BCU's first valid command",
        gt=0,
        within=(0.1, 3600),
        unit="s",
        why="a native BCU starts in under a second, one in an emulated guest took up to 107 s; an hour is a hang",
    )
    blending: str = param(
        "closed: the front pressure is lowered by the regen torque the motor applied (BENCH_Motor); "
        "open: by the torque requested (the paper's form)",
        default="closed",
        optional=True,
    )
    spin_s: float = param(
        "lockstep: the bench and a spawned BCU poll for each other's next frame this long before they block "
        "(not on a single CPU, where the other could not run meanwhile)",
        ge=0,
        within=(0, 0.01),
        unit="s",
        why="0: block at once; a blocked process is woken tens of us after its frame on a VM, and a lockstep "
        "peer answers within a few hundred us; past a CAN cycle it only burns CPU",
        default=0.00015,
        optional=True,
    )

    def __post_init__(self) -> None:
        require(self.algorithm in ("I", "II"), "algorithm", f"must be I or II, got {shown(self.algorithm)}")
        require(self.blending in BLENDINGS, "blending", f"must be closed or open, got {shown(self.blending)}")
        require(self.mode in BCU_MODES, "mode", f"must be one of {', '.join(BCU_MODES)}, got {shown(self.mode)}")


@dataclass(frozen=True)
class RigConfig:
    # each range lies within the emulated device's own (hil/rig/*.py), which the bench builds from these
    sensor_range_max_bar: float = param(
        "master cylinder pressure sensor full scale (docs/model.md#pressure-sensor: 250 bar)",
        gt=0,
        within=(10, 500),
        unit="bar",
        why="brake pressure transducers are made for 10-500 bar (checked to cover the vehicle's master cylinder)",
    )
    sensor_adc_bits: int = param(
        "sensor ADC resolution (12 bit)", ge=1, le=24, within=(8, 24), unit="bit", why="rig ADCs have 8-24 bits"
    )
    sensor_lag_s: float = param(
        "sensor lag (2 ms)", ge=0, within=(0, 0.1), unit="s", why="0: none; a transducer responds in 0.1-5 ms"
    )
    sensor_noise_bar: float = param(
        "sensor noise standard deviation (0.05 bar)",
        ge=0,
        within=(0, 5),
        unit="bar",
        why="0: none; 5 bar is 2 % of a 250 bar range, a broken sensor",
    )
    sensor_seed: int = param(
        "seed of the sensor's noise generator (same seed, same run)",
        ge=0,
        within=(0, 2**32 - 1),
        unit="",
        why="an unsigned 32-bit seed, which every generator takes",
    )
    pump_on_below_bar: float = param(
        "accumulator pump starts below (paper: 100 bar)",
        gt=0,
        within=(1, 300),
        unit="bar",
        why="a gauge pressure up to the DBC's AccumulatorPressure range (checked above the vehicle's pre-charge)",
    )
    pump_off_above_bar: float = param(
        "accumulator pump stops above (paper: 120 bar)",
        gt=0,
        within=(1, 300),
        unit="bar",
        why="a gauge pressure up to the DBC's AccumulatorPressure range (checked below the vehicle's relief valve)",
    )

    def __post_init__(self) -> None:
        require(
            self.pump_off_above_bar > self.pump_on_below_bar, "pump_off_above_bar", "must be above pump_on_below_bar"
        )


@dataclass(frozen=True)
class RealtimeConfig:
    sched_fifo_priority: int | None = param(
        "SCHED_FIFO priority for the loop (null: normal scheduling)",
        ge=1,
        le=99,
        within=(1, 99),
        unit="",
        why="Linux's real-time priorities",
    )
    cpu: int | None = param(
        "pin the bench (and a spawned BCU) to this CPU (null: no pinning)",
        ge=0,
        within=(0, 8191),
        unit="",
        why="a CPU number; Linux is built for at most 8192",
    )
    mlockall: bool = param("lock the process's memory (no page faults in the loop)")
    gc_freeze: bool = param("freeze the garbage collector after start-up (removes 5-12 ms pauses)")
    spin_s: float = param(
        "the last part of each wait is spent spinning, not sleeping",
        ge=0,
        within=(0, 0.01),
        unit="s",
        why="0: sleep only; the sleep's wake-up jitter is tens of us, and no wait is longer than a CAN cycle "
        "(checked below the plant step)",
    )
    max_catchup_steps: int = param(
        "missed plant steps run back-to-back at most this many at a time",
        ge=0,
        within=(0, 10_000),
        unit="",
        why="0: skip every missed step; 10000 is 10 s of 1 kHz steps",
    )


@dataclass(frozen=True)
class RecordConfig:
    decimation: int = param(
        "record every N-th plant step in signals.csv",
        ge=1,
        within=(1, 10_000),
        unit="",
        why="every step to one row per 10 s at 1 kHz",
    )
    can_log: str = param("CAN log format: blf (Vector BLF) or log (candump)")
    queue_size: int = param(
        "records buffered between the loop and the record's processes (beyond it realtime drops, lockstep waits)",
        ge=100,
        within=(100, 10_000_000),
        unit="",
        why="a second of 100 Hz rows to more than a day of them (memory: about 100 bytes each)",
    )

    def __post_init__(self) -> None:
        require(self.can_log in ("blf", "log"), "can_log", f"must be blf or log, got {shown(self.can_log)}")


IN_PROCESS_INTERFACES = ("virtual", "hil_handover")  # python-can's and hil/io/can/handover.py's: one process


@dataclass(frozen=True)
class BenchConfig:
    vehicle: str = param("vehicle parameter set: a name under configs/vehicle/ or a YAML path")
    clock: str = param(
        "realtime (fixed rate on monotonic deadlines) or lockstep (as fast as possible, "
        "waiting for the BCU each CAN cycle)"
    )
    plant_rate_hz: float = param(
        "plant step rate",
        gt=0,
        le=10000,
        within=(100, 10_000),
        unit="Hz",
        why="at least one step per 10 ms CAN cycle; above 10 kHz a step cannot keep real time",
    )
    bus: BusConfig | None = param("the CAN bus between bench and BCU (null: an in-process virtual bus, BCU embedded)")
    bcu: BcuConfig = param("the brake control unit")
    rig: RigConfig = param("the emulated rig hardware")
    realtime: RealtimeConfig = param("realtime clock options (warned about and skipped where not permitted)")
    record: RecordConfig = param("the run record")
    plant: str = param(
        "compiled (the plant's steps compiled with numba, the default) or reference (the pure-Python modules, "
        "which a compiled run agrees with to the bit; a run with faults always steps the reference)",
        default="compiled",
        optional=True,
    )

    def __post_init__(self) -> None:
        require(
            self.plant in ("compiled", "reference"), "plant", f"must be compiled or reference, got {shown(self.plant)}"
        )
        require(self.clock in CLOCKS, "clock", f"must be realtime or lockstep, got {shown(self.clock)}")
        require(
            self.realtime.spin_s < 1.0 / self.plant_rate_hz,
            "realtime.spin_s",
            f"must be below the plant step ({1e3 / self.plant_rate_hz:g} ms at plant_rate_hz): "
            "the loop would never sleep",
        )
        if self.bcu.mode == "embedded":
            require(
                self.bus is None,
                "bcu.mode",
                "embedded runs the BCU on the bench's own in-process bus: it needs bus: null",
            )
        else:
            require(
                self.bus is not None,
                "bcu.mode",
                f"{self.bcu.mode} needs a bus both processes reach (a bus: section, or --interface and "
                "--channel; e.g. configs/bench/udp_multicast.yaml or vcan0.yaml)",
            )
            require(
                self.bus is None or self.bus.interface not in IN_PROCESS_INTERFACES,
                "bus.interface",
                f"{self.bus.interface if self.bus else ''} does not leave its process: a {self.bcu.mode} BCU "
                "cannot reach it "
                "(use bcu: embedded with bus: null, or udp_multicast or socketcan)",
            )


TRACE_FORMATS = ("csv", "candump", "asc", "blf", "mf4")
RUN_MAX_S = 7 * 86400.0  # a week of endurance running: the longest run the bench is meant to record
RUN_WHY = "a plant step to a week of endurance running"


@dataclass(frozen=True)
class ReplayConfig:
    replay: str = param(
        "pedal trace that replaces the driver's brake (and accelerator, when it has one): "
        "CSV, candump .log, Vector .asc/.blf or .mf4; relative to the scenario file"
    )
    format: str | None = param(f"one of {', '.join(TRACE_FORMATS)} (null: from the file)", default=None, optional=True)
    dbc: str | None = param("DBC that decodes a CAN log's pressure (null: the project's)", default=None, optional=True)
    signal: str | None = param(
        "the pressure signal in a CAN log, SIGNAL or MESSAGE.SIGNAL (null: BENCH_Sensor.MasterCylPressure)",
        default=None,
        optional=True,
    )
    start_s: float | None = param(
        "replay from this trace time (null: the first sample)",
        ge=0,
        within=(0, RUN_MAX_S),
        unit="s",
        why="the first sample to a week of endurance running",
        default=None,
        optional=True,
    )
    end_s: float | None = param(
        "replay up to this trace time (null: the last sample)",
        gt=0,
        within=(1e-3, RUN_MAX_S),
        unit="s",
        why=RUN_WHY,
        default=None,
        optional=True,
    )
    resample: str = param("onto the plant rate: zoh (zero-order hold) or linear", default="zoh", optional=True)
    max_gap_s: float = param(
        "a longer gap between two samples is an error",
        gt=0,
        within=(1e-3, 60),
        unit="s",
        why="a plant step to a minute: a longer gap is no pedal recording",
        default=0.5,
        optional=True,
    )

    def __post_init__(self) -> None:
        require(
            self.format in (None, *TRACE_FORMATS),
            "format",
            f"must be one of {', '.join(TRACE_FORMATS)} or null, got {shown(self.format)}",
        )
        require(self.resample in ("zoh", "linear"), "resample", f"must be zoh or linear, got {shown(self.resample)}")
        require(
            self.start_s is None or self.end_s is None or self.start_s < self.end_s, "end_s", "must be after start_s"
        )


@dataclass(frozen=True)
class ScenarioConfig:
    name: str = param("scenario name, used in the record")
    description: str = param("what the scenario shows", default="", optional=True)
    schedule: str | None = param(
        "builtin schedule (udds, hwfet, us06, wltc3b, nedc, paper) or a CSV path "
        "relative to the scenario file (null: a replayed trace's target speed, if any)",
        default=None,
        optional=True,
    )
    vehicle: str | None = param("vehicle parameter set (null: the bench config's)", default=None, optional=True)
    algorithm: str | None = param(
        "BCU algorithm for this scenario (null: the bench config's)", default=None, optional=True
    )
    blending: str | None = param(
        "BCU blending for this scenario, closed or open (null: the bench config's)", default=None, optional=True
    )
    soc_initial_pct: float | None = param(
        "battery SOC at the start (null: the vehicle's)",
        ge=0,
        le=100,
        within=(0, 100),
        unit="%",
        why="a state of charge (checked against the battery's usable range when the run is planned)",
        default=None,
        optional=True,
    )
    duration_s: float | None = param(
        "how long to run (null: the whole schedule)",
        gt=0,
        within=(1e-3, RUN_MAX_S),
        unit="s",
        why=RUN_WHY,
        default=None,
        optional=True,
    )
    grade_pct: float = param(
        "road grade",
        ge=-30,
        le=30,
        within=(-30, 30),
        unit="%",
        why="the steepest public roads climb about 30 %",
        default=0.0,
        optional=True,
    )
    max_speed_error_kmh: float = param(
        "the run fails when the speed error exceeds this",
        gt=0,
        within=(0.1, 250),
        unit="km/h",
        why="below 0.1 km/h no driver tracks; a schedule goes up to 250 km/h, a larger error never fails",
        default=3.0,
        optional=True,
    )
    driver: ReplayConfig | None = param(
        "replay a logged pedal trace instead of the driver model's pedals (null: the driver model)",
        default=None,
        optional=True,
    )
    # parsed by hil.criteria against the recorded signals and summary keys (config_files.load_scenario)
    criteria: tuple[Any, ...] = param(
        "named checks evaluated after the run (see hil/criteria.py)", default=(), optional=True
    )
    # parsed by hil.faults against the recorded signals and the DBC (config_files.load_scenario)
    faults: tuple[Any, ...] = param(
        "faults injected during the run (see hil/faults.py and `hil-bench faults`)", default=(), optional=True
    )

    def __post_init__(self) -> None:
        require(self.algorithm in (None, "I", "II"), "algorithm", f"must be I, II or null, got {shown(self.algorithm)}")
        require(
            self.blending in (None, *BLENDINGS), "blending", f"must be closed, open or null, got {shown(self.blending)}"
        )
        require(
            self.schedule is not None or self.driver is not None,
            "schedule",
            "null needs a driver.replay trace (there is nothing else to drive the car)",
        )


def scenario_from_mapping(data: object, where: str) -> ScenarioConfig:
    return from_mapping(ScenarioConfig, data, where)


def bench_from_mapping(data: object, where: str) -> BenchConfig:
    return from_mapping(BenchConfig, data, where)


@dataclass(frozen=True)
class VehicleConfig:
    name: str = param("parameter set name, after its source (e.g. yeo2002_10kw)")
    source: str = param("where the numbers come from")
    soc_initial_pct: float = param(
        "battery SOC at the start of a run",
        ge=0,
        le=100,
        within=(0, 100),
        unit="%",
        why="a state of charge (checked against the battery's usable range)",
    )
    plant: PlantParams = param("the HEV and its brake rig")
    regen: RegenParams = param("regen weight factors and limits used by the BCU")
    driver: DriverParams = param("the driver model following a schedule")

    def __post_init__(self) -> None:
        b = self.plant.battery
        require(
            b.soc_min_pct <= self.soc_initial_pct <= b.soc_max_pct,
            "soc_initial_pct",
            f"must lie within the battery's usable range {b.soc_min_pct:g}-{b.soc_max_pct:g} %",
        )
        highest = master_cylinder_max_bar(self)
        require(
            highest <= MASTER_CYLINDER_MAX_BAR,
            "driver.brake_force_max_n",
            f"{self.driver.brake_force_max_n:g} N gives {highest:.4g} bar in the master cylinder "
            f"(plant.master_cylinder), above the {MASTER_CYLINDER_MAX_BAR:g} bar a brake circuit and the bench "
            "carry",
        )


def master_cylinder_max_bar(vehicle: VehicleConfig) -> float:
    """The highest master cylinder pressure the driver model makes: the static pressure of a full brake."""
    return static_pressure_bar(vehicle.plant.master_cylinder, vehicle.driver.brake_force_max_n)


def check_bench_fits_vehicle(bench: BenchConfig, vehicle: VehicleConfig, where: str) -> None:
    """The bench's rig against the vehicle's brakes, once both are known (a scenario may change the vehicle):
    ConfigError naming `where` (the vehicle file) and its key, with the bench key it contradicts."""
    rig, acc = bench.rig, vehicle.plant.accumulator
    highest = master_cylinder_max_bar(vehicle)
    for ok, key, message in (
        (
            highest <= rig.sensor_range_max_bar,
            "driver.brake_force_max_n",
            f"{vehicle.driver.brake_force_max_n:g} N gives {highest:.4g} bar in the master cylinder, above the "
            f"bench's sensor range (rig.sensor_range_max_bar: {rig.sensor_range_max_bar:g} bar)",
        ),
        (
            acc.precharge_bar < rig.pump_on_below_bar,
            "plant.accumulator.precharge_bar",
            f"{acc.precharge_bar:g} bar is not below the bench's pump start (rig.pump_on_below_bar: "
            f"{rig.pump_on_below_bar:g} bar): the pump would start only once the accumulator is empty",
        ),
        (
            rig.pump_off_above_bar < acc.relief_bar,
            "plant.accumulator.relief_bar",
            f"{acc.relief_bar:g} bar is not above the bench's pump stop (rig.pump_off_above_bar: "
            f"{rig.pump_off_above_bar:g} bar): the pump would never stop",
        ),
        (
            vehicle.regen.brake_detect_bar > rig.sensor_noise_bar,
            "regen.brake_detect_bar",
            f"{vehicle.regen.brake_detect_bar:g} bar is not above the bench's sensor noise (rig.sensor_noise_bar: "
            f"{rig.sensor_noise_bar:g} bar): the BCU would see braking in the noise",
        ),
    ):
        if not ok:
            raise ConfigError(f"{where}: {key}: {message}")


def vehicle_from_mapping(data: object, where: str) -> VehicleConfig:
    """Validate parsed YAML as a vehicle parameter set; ConfigError names `where` and the key."""
    return from_mapping(VehicleConfig, data, where)
