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
    description: "speed error RMS within 25 % of 0.328 km/h"
    summary: speed_error_rms_kmh
    max: 0.41
  - name: braking_energy
    description: "braking at the wheels 369.1 Wh, within 3 %"
    summary: braking_energy_wh
    min: 358
    max: 380.1
  - name: regen_energy
    description: "regen into the battery 149.4 Wh, within 5 %"
    summary: regen_energy_wh
    min: 141.9
    max: 156.9
  - name: fuel
    description: "fuel 517.2 g, within 3 %"
    summary: fuel_g
    min: 501.6
    max: 532.7
  - name: soc_end
    description: "SOC 60 -> 58.39 %, within 0.5 points"
    summary: soc_end
    min: 57.89
    max: 58.89
  - name: regen_at_most_half_max
    description: "never above half the motor's maximum torque (Fig. 4)"
    signal: regen_torque_nm
    stat: max
    max: 75
  - name: regen_at_least_algorithm_I
    description: "algorithm II never recovers less than algorithm I"
    summary: regen_energy_wh
    compare: {run: nedc_30kw_I, relation: ge}
  - name: smooth_with_a_steady_pedal
    description: "with a steady pedal above 2 km/h, jerk stays under 5 m/s^3 (docs/energy.md#jerk)"
    signal: jerk_mps3
    stat: absmax
    when:
      - {signal: speed_kmh, gt: 2.0}
      - {signal: pedal_steady, ge: 1}
    max: 5.0
