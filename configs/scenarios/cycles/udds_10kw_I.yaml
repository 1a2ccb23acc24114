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
    description: "speed error RMS within 25 % of 0.484 km/h"
    summary: speed_error_rms_kmh
    max: 0.605
  - name: braking_energy
    description: "braking at the wheels 593.8 Wh, within 3 %"
    summary: braking_energy_wh
    min: 576
    max: 611.6
  - name: regen_energy
    description: "regen into the battery 109.0 Wh, within 5 %"
    summary: regen_energy_wh
    min: 103.5
    max: 114.4
  - name: fuel
    description: "fuel 550.6 g, within 3 %"
    summary: fuel_g
    min: 534.1
    max: 567.1
  - name: soc_end
    description: "SOC 60 -> 59.98 %, within 0.5 points"
    summary: soc_end
    min: 59.48
    max: 60.48
  - name: regen_at_most_half_max
    description: "never above half the motor's maximum torque (Fig. 4)"
    signal: regen_torque_nm
    stat: max
    max: 25
