# Parallel HEV with a metal-belt CVT and a 30 kW motor: Yeo & Kim (2002), Table 1 and Fig. 13.
# Values the paper gives are marked (Table 1) or (paper); every other value is an assumption of this
# project (our chosen defaults, else typical of a 1.6 l compact car of the era: docs/model.md#parameter-sources).
# Units are in the key names.
name: yeo2002_30kw
source: "Yeo H, Kim H (2002) Proc IMechE Part D 216:855-864, Table 1; open values: hil-bench docs/model.md"
soc_initial_pct: 60.0

plant:
  auxiliary_electrical_load_w: 250.0      # DC-DC to the 12 V system
  vehicle:
    mass_kg: 1380.0                       # (Table 1)
    frontal_area_m2: 1.964                # (Table 1)
    drag_coefficient: 0.346               # (Table 1)
    tyre_radius_m: 0.279                  # (Table 1)
    rolling_resistance_coefficient: 0.010 # chosen default, docs/model.md#vehicle
    air_density_kg_m3: 1.2                # chosen default, docs/model.md#vehicle
    gravity_m_s2: 9.81
    wheel_inertia_kg_m2: 2.8              # four wheels with tyres and discs
    final_drive_ratio: 5.763              # (Table 1)
    final_drive_efficiency: 0.97
    cvt_efficiency: 0.90                  # metal V-belt CVT, part load
  engine:
    displacement_l: 1.6                   # (Table 1: 1600 cm3)
    inertia_kg_m2: 0.15                   # engine, flywheel and clutch
    idle_speed_rpm: 800.0
    max_speed_rpm: 6000.0
    torque_curve_speed_rpm: [800, 1000, 1500, 2000, 2500, 3000, 3500, 4000, 4500, 5000, 5500, 6000]
    torque_curve_nm: [95, 105, 118, 126, 132, 136, 139, 140, 138, 134, 128, 120]  # (Table 1: 140 N m max)
    friction_mep_bar: 0.60                # Chen-Flynn style FMEP = a + b n + c n^2, n in 1000 r/min
    friction_mep_per_krpm_bar: 0.12
    friction_mep_per_krpm2_bar: 0.03
    indicated_efficiency: 0.38            # gross indicated efficiency at full load
    pumping_mep_closed_bar: 0.90          # throttled: manifold vacuum at idle (docs/model.md#engine)
    pumping_mep_open_bar: 0.15            # wide open: exhaust back pressure
    light_load_efficiency_loss: 0.25      # heat loss and slow combustion at light load
    fuel_lhv_mj_kg: 43.0                  # gasoline
    aux_loss_nm: 1.0                      # T_LOSS of eq. (7): alternator-free HEV accessories
    # chosen default, docs/model.md#engine: leaving fuel cut at idle, the torque returns over 0.2 s
    # (about 9 N m of drag); at once it jerked the car by 13 m/s^3 (paper_30kw_II, docs/energy.md#jerk)
    fuel_resume_rate_nm_s: 50.0
    ool_torque_fraction: 0.85
    ool_min_speed_rpm: 1200.0
    ool_max_speed_rpm: 5600.0
  motor:
    max_power_kw: 30.0                    # (paper: 30 kW motor)
    max_torque_nm: 150.0                  # (Table 1: 150 N m at 0 r/min); base speed = 200 rad/s
    max_speed_rpm: 6500.0                 # above the engine's rev limit: the two share a shaft
    inertia_kg_m2: 0.06
    torque_constant_nm_a: 0.50
    copper_loss_w_per_nm2: 0.117          # loss map scaled from the 10 kW motor
    iron_loss_w_per_rad_s: 1.5
    windage_loss_w_per_rad3_s3: 6.0e-6
    inverter_loss_w: 120.0
  battery:
    capacity_kwh: 1.5                     # chosen default: 1.5 kWh NiMH pack, 240 cells (docs/model.md#battery)
    soc_min_pct: 20.0
    soc_max_pct: 95.0
    soc_table_pct:   [0,     10,    20,    30,    40,    50,    60,    70,    80,    90,    100]
    ocv_v:           [252.0, 270.0, 278.0, 283.0, 286.0, 289.0, 292.0, 295.0, 299.0, 306.0, 320.0]
    r_discharge_ohm: [0.60,  0.45,  0.38,  0.35,  0.33,  0.32,  0.32,  0.33,  0.35,  0.40,  0.50]
    r_charge_ohm:    [0.45,  0.38,  0.34,  0.32,  0.31,  0.31,  0.32,  0.36,  0.42,  0.60,  1.00]
    voltage_min_v: 216.0                  # 0.9 V per cell
    voltage_max_v: 360.0                  # 1.5 V per cell
    current_max_a: 100.0
  cvt:
    ratio_min: 0.455                      # (Table 1)
    ratio_max: 2.47                       # (Table 1)
    shift_ratio: [0.455, 1.0, 2.47]
    shift_coefficient_per_n_rad: [3.0e-6, 2.5e-6, 2.0e-6]  # b(i), order of Ide et al.'s measurements
    thrust_gain_n: 8000.0
    thrust_limit_n: 4000.0
    max_ratio_rate_per_s: 1.5            # chosen default: the whole range in about 1.3 s (docs/model.md#cvt)
  strategy:
    assist_threshold_kw: 20.0
    target_soc_pct: 60.0
    charge_gain_kw_per_pct: 1.5
    charge_power_max_kw: 6.0
    assist_soc_floor_pct: 45.0
    coast_regen_nm: 0.0                   # the paper's form: regen only while braking
    decouple_engine_in_fuel_cut: false    # the paper's form: one shaft, the engine drags in fuel cut
  master_cylinder:
    pedal_ratio: 3.5
    booster_assist_ratio: 6.0
    booster_runout_input_n: 1500.0
    bore_mm: 22.2                         # 7/8 in
    return_spring_n: 40.0
    pressure_lag_s: 0.015
    free_travel_mm: 1.5
  stroke_simulator:                       # two springs (Fig. 6a), sized to mimic the front calipers' P-V
    piston_diameter_mm: 20.0
    preload_n: 0.0
    spring1_n_mm: 55.0
    spring2_n_mm: 241.0
    spring2_gap_mm: 5.7
    max_travel_mm: 20.0
  wheel_brakes:
    front_cylinder_area_m2: 2.4e-3        # chosen default, 55 mm piston: dP 1.8-2.2 bar (docs/model.md#eq-3-pressure-reduction)
    rear_cylinder_area_m2: 2.4e-3         # evenly distributed front/rear (paper's assumption)
    pad_friction_coefficient: 0.38        # chosen default, docs/model.md#wheel-brakes
    effective_radius_m: 0.10              # chosen default, docs/model.md#wheel-brakes
    pv_pressure_bar:   [0, 5,   10,  20,  40,  60,  100, 150]
    pv_front_axle_cm3: [0, 1.0, 1.6, 2.3, 3.1, 3.7, 4.6, 5.5]
    pv_rear_axle_cm3:  [0, 0.8, 1.3, 1.9, 2.6, 3.1, 3.9, 4.7]
    front_line_lag_s: 0.010
    rear_line_lag_s: 0.012
    ideal_distribution: false             # paper: braking evenly distributed front and rear
    front_static_load_fraction: 0.60
  reducing_valve:
    lag_s: 0.020                          # chosen default, docs/model.md#reducing-valve
    rate_limit_bar_s: 500.0
  accumulator:
    gas_volume_l: 0.30
    precharge_bar: 80.0                   # chosen default, docs/model.md#accumulator
    polytropic_index: 1.0                 # isothermal: the pump cycles over seconds
    pump_flow_cm3_s: 4.0
    relief_bar: 150.0
    leakage_cm3_s: 0.2
    initial_bar: 110.0
  clutch:
    # chosen default, docs/model.md#engine: the start clutch's torque ramps while it slips; wet start
    # clutches of belt CVTs pass their launch torque in 0.3-1 s (50-300 N m/s); at 100 N m/s the release
    # at the lowest ratio changes the deceleration by g eta rate / M_s = 3.1 m/s^3 (docs/energy.md#jerk)
    torque_rate_nm_s: 100.0

regen:
  v1_kmh: 10.0                            # chosen default, docs/model.md#weight-factors
  v2_kmh: 20.0                            # chosen default, docs/model.md#weight-factors
  soc_full_weight_pct: 80.0               # (paper, Fig. 3a)
  soc_zero_weight_pct: 90.0               # (paper, Fig. 3a)
  torque_fraction_of_max: 0.5             # (paper: half of the maximum motor torque)
  brake_detect_bar: 0.3                   # six times the sensor noise (0.05 bar)
  pressure_filter_s: 0.03                 # the BCU's filter on P_m for the regen request (docs/model.md#pressure-filter-and-rate-limit)
  regen_rise_nm_s: 100.0                  # the regen request rises at most this fast; it falls at once
  front_axle_form: paper                  # the paper's eq. (2) T_R = i N T_REG (driveline: with eta and engine drag)
  eq3_form: split                         # eq. (3) with T_R over the two front calipers (literal: the paper's print)
  driveline_efficiency: 0.873             # the BCU's eta_CVT eta_FD (front_axle_form driveline)
  engine_drag_nm: 8.639                   # the BCU's drag estimate c0 + c1 n + c2 n^2, n in 1000 r/min (driveline)
  engine_drag_per_krpm_nm: 1.528
  engine_drag_per_krpm2_nm: 0.382
  engine_drag_above_rpm: 880.0            # none below: the plant refuels below 840 r/min
  engine_drag_fade_rpm: 100.0             # the full estimate from 980 r/min: the front takes the drag back over a band

driver:
  kp_per_mps: 0.6
  ki_per_m: 0.08
  kd_s_per_m: 0.05
  feedforward_s2_per_m: 0.2
  preview_s: 0.25
  acceleration_filter_s: 0.05
  brake_force_max_n: 60.0                 # full brake effort: about 30 bar, so effort maps to deceleration as the accelerator does
  hold_brake_force_n: 25.0                # kept on at a stop (Fig. 12d: rear pressure after the stop)
