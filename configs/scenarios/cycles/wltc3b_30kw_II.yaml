name: wltc3b_30kw_II
description: "WLTC class 3b, 1800 s, 23.27 km: 30 kW motor, algorithm II"
schedule: wltc3b
vehicle: yeo2002_30kw
algorithm: II
soc_initial_pct: 60.0
duration_s: null
grade_pct: 0.0
max_speed_error_kmh: 3
# Regression bands around the values of scripts/cycle_bands.py (2026-12-18): a change of the physics
# or the BCU that moves one beyond its band must update it on purpose, with the table.
criteria:
  - name: distance
    description: "the car covers the schedule's 23.266 km within 1 %"
    summary: distance_km
    min: 23.03
    max: 23.5
  - name: tracking
    description: "speed error RMS within 25 % of 0.391 km/h"
    summary: speed_error_rms_kmh
    max: 0.488
  - name: braking_energy
    description: "braking at the wheels 848.9 Wh, within 3 %"
    summary: braking_energy_wh
    min: 823.4
    max: 874.3
  - name: regen_energy
    description: "regen into the battery 328.8 Wh, within 5 %"
    summary: regen_energy_wh
    min: 312.4
    max: 345.2
  - name: fuel
    description: "fuel 1096.9 g, within 3 %"
    summary: fuel_g
    min: 1064
    max: 1129.8
  - name: soc_end
    description: "SOC 60 -> 52.61 %, within 0.5 points"
    summary: soc_end
    min: 52.11
    max: 53.11
  - name: regen_at_most_half_max
    description: "never above half the motor's maximum torque (Fig. 4)"
    signal: regen_torque_nm
    stat: max
    max: 75
  - name: regen_at_least_algorithm_I
    description: "algorithm II never recovers less than algorithm I"
    summary: regen_energy_wh
    compare: {run: wltc3b_30kw_I, relation: ge}
  - name: smooth_with_a_steady_pedal
    description: "with a steady pedal above 2 km/h, jerk stays under 5 m/s^3 (docs/energy.md#jerk)"
    signal: jerk_mps3
    stat: absmax
    when:
      - {signal: speed_kmh, gt: 2.0}
      - {signal: pedal_steady, ge: 1}
    max: 5.0
