name: nedc_10kw_II
description: "NEDC (ECE R83), 1180 s, 11.01 km: 10 kW motor, algorithm II"
schedule: nedc
vehicle: yeo2002_10kw
algorithm: II
soc_initial_pct: 60.0
duration_s: null
grade_pct: 0.0
max_speed_error_kmh: 3
# Regression bands around the values of scripts/cycle_bands.py (2026-12-18): a change of the physics
# or the BCU that moves one beyond its band must update it on purpose, with the table.
criteria:
  - name: distance
    description: "the car covers the schedule's 11.013 km within 1 %"
    summary: distance_km
    min: 10.9
    max: 11.12
  - name: tracking
    description: "speed error RMS within 25 % of 0.381 km/h"
    summary: speed_error_rms_kmh
    max: 0.476
  - name: braking_energy
    description: "braking at the wheels 370.2 Wh, within 3 %"
    summary: braking_energy_wh
    min: 359.1
    max: 381.3
  - name: regen_energy
    description: "regen into the battery 106.9 Wh, within 5 %"
    summary: regen_energy_wh
    min: 101.6
    max: 112.3
  - name: fuel
    description: "fuel 511.9 g, within 3 %"
    summary: fuel_g
    min: 496.5
    max: 527.2
  - name: soc_end
    description: "SOC 60 -> 57.29 %, within 0.5 points"
    summary: soc_end
    min: 56.79
    max: 57.79
  - name: regen_at_most_half_max
    description: "never above half the motor's maximum torque (Fig. 4)"
    signal: regen_torque_nm
    stat: max
    max: 25
  - name: regen_at_least_algorithm_I
    description: "algorithm II never recovers less than algorithm I"
    summary: regen_energy_wh
    compare: {run: nedc_10kw_I, relation: ge}
