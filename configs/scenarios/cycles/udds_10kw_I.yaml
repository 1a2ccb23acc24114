name: udds_10kw_I
description: "EPA urban cycle (UDDS), 1369 s, 11.99 km: 10 kW motor, algorithm I"
schedule: udds
vehicle: yeo2002_10kw
algorithm: I
soc_initial_pct: 60.0
duration_s: null
grade_pct: 0.0
max_speed_error_kmh: 3
# Regression bands around the values of scripts/cycle_bands.py (2026-12-18): a change of the physics
# or the BCU that moves one beyond its band must update it on purpose, with the table.
criteria:
  - name: distance
    description: "the car covers the schedule's 11.990 km within 1 %"
    summary: distance_km
    min: 11.87
    max: 12.11
  - name: tracking
    description: "speed error RMS within 25 % of 0.480 km/h"
    summary: speed_error_rms_kmh
    max: 0.6
  - name: braking_energy
    description: "braking at the wheels 593.8 Wh, within 3 %"
    summary: braking_energy_wh
    min: 576
    max: 611.6
  - name: regen_energy
    description: "regen into the battery 107.5 Wh, within 5 %"
    summary: regen_energy_wh
    min: 102.1
    max: 112.9
  - name: fuel
    description: "fuel 552.1 g, within 3 %"
    summary: fuel_g
    min: 535.6
    max: 568.7
  - name: soc_end
    description: "SOC 60 -> 59.97 %, within 0.5 points"
    summary: soc_end
    min: 59.47
    max: 60.47
  - name: regen_at_most_half_max
    description: "never above half the motor's maximum torque (Fig. 4)"
    signal: regen_torque_nm
    stat: max
    max: 25
  - name: smooth_with_a_steady_pedal
    description: "with a steady pedal above 2 km/h, jerk stays under 5 m/s^3 (docs/energy.md#jerk)"
    signal: jerk_mps3
    stat: absmax
    when:
      - {signal: speed_kmh, gt: 2.0}
      - {signal: pedal_steady, ge: 1}
    max: 5.0
