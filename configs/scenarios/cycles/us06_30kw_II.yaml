name: us06_30kw_II
description: "EPA aggressive cycle (US06), 600 s, 12.89 km: 30 kW motor, algorithm II"
schedule: us06
vehicle: yeo2002_30kw
algorithm: II
soc_initial_pct: 60.0
duration_s: null
grade_pct: 0.0
max_speed_error_kmh: 5
# Regression bands around the values of scripts/cycle_bands.py (2026-12-18): a change of the physics
# or the BCU that moves one beyond its band must update it on purpose, with the table.
criteria:
  - name: distance
    description: "the car covers the schedule's 12.888 km within 1 %"
    summary: distance_km
    min: 12.76
    max: 13.02
  - name: tracking
    description: "speed error RMS within 25 % of 0.705 km/h"
    summary: speed_error_rms_kmh
    max: 0.881
  - name: braking_energy
    description: "braking at the wheels 606.0 Wh, within 3 %"
    summary: braking_energy_wh
    min: 587.8
    max: 624.2
  - name: regen_energy
    description: "regen into the battery 196.5 Wh, within 5 %"
    summary: regen_energy_wh
    min: 186.6
    max: 206.3
  - name: fuel
    description: "fuel 722.5 g, within 3 %"
    summary: fuel_g
    min: 700.8
    max: 744.2
  - name: soc_end
    description: "SOC 60 -> 57.44 %, within 0.5 points"
    summary: soc_end
    min: 56.94
    max: 57.94
  - name: regen_at_most_half_max
    description: "never above half the motor's maximum torque (Fig. 4)"
    signal: regen_torque_nm
    stat: max
    max: 75
  - name: regen_at_least_algorithm_I
    description: "algorithm II never recovers less than algorithm I"
    summary: regen_energy_wh
    compare: {run: us06_30kw_I, relation: ge}
  - name: smooth_with_a_steady_pedal
    description: "with a steady pedal above 2 km/h, jerk stays under 5 m/s^3 (docs/energy.md#jerk)"
    signal: jerk_mps3
    stat: absmax
    when:
      - {signal: speed_kmh, gt: 2.0}
      - {signal: pedal_steady, ge: 1}
    max: 5.0
