name: wltc3b_10kw_I
description: "WLTC class 3b, 1800 s, 23.27 km: 10 kW motor, algorithm I"
schedule: wltc3b
vehicle: yeo2002_10kw
algorithm: I
soc_initial_pct: 60.0
duration_s: null
grade_pct: 0.0
max_speed_error_kmh: 4
# Regression bands around the values of scripts/cycle_bands.py (2026-12-18): a change of the physics
# or the BCU that moves one beyond its band must update it on purpose, with the table.
criteria:
  - name: distance
    description: "the car covers the schedule's 23.266 km within 1 %"
    summary: distance_km
    min: 23.03
    max: 23.5
  - name: tracking
    description: "speed error RMS within 25 % of 0.506 km/h"
    summary: speed_error_rms_kmh
    max: 0.633
  - name: braking_energy
    description: "braking at the wheels 850.2 Wh, within 3 %"
    summary: braking_energy_wh
    min: 824.7
    max: 875.7
  - name: regen_energy
    description: "regen into the battery 166.0 Wh, within 5 %"
    summary: regen_energy_wh
    min: 157.7
    max: 174.3
  - name: fuel
    description: "fuel 1117.1 g, within 3 %"
    summary: fuel_g
    min: 1083.6
    max: 1150.6
  - name: soc_end
    description: "SOC 60 -> 52.69 %, within 0.5 points"
    summary: soc_end
    min: 52.19
    max: 53.19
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
