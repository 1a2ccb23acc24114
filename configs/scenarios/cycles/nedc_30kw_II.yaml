name: nedc_30kw_II
description: "NEDC (ECE R83), 1180 s, 11.01 km: 30 kW motor, algorithm II"
schedule: nedc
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
    description: "the car covers the schedule's 11.013 km within 1 %"
    summary: distance_km
    min: 10.9
    max: 11.12
  - name: tracking
    description: "speed error RMS within 25 % of 0.340 km/h"
    summary: speed_error_rms_kmh
    max: 0.425
  - name: braking_energy
    description: "braking at the wheels 369.8 Wh, within 3 %"
    summary: braking_energy_wh
    min: 358.7
    max: 380.9
  - name: regen_energy
    description: "regen into the battery 178.4 Wh, within 5 %"
    summary: regen_energy_wh
    min: 169.5
    max: 187.3
  - name: fuel
    description: "fuel 511.9 g, within 3 %"
    summary: fuel_g
    min: 496.5
    max: 527.3
  - name: soc_end
    description: "SOC 60 -> 58.84 %, within 0.5 points"
    summary: soc_end
    min: 58.34
    max: 59.34
  - name: regen_at_most_half_max
    description: "never above half the motor's maximum torque (Fig. 4)"
    signal: regen_torque_nm
    stat: max
    max: 75
  - name: regen_at_least_algorithm_I
    description: "algorithm II never recovers less than algorithm I"
    summary: regen_energy_wh
    compare: {run: nedc_30kw_I, relation: ge}
