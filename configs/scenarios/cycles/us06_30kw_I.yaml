name: us06_30kw_I
description: "EPA aggressive cycle (US06), 600 s, 12.89 km: 30 kW motor, algorithm I"
schedule: us06
vehicle: yeo2002_30kw
algorithm: I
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
    description: "speed error RMS within 25 % of 0.707 km/h"
    summary: speed_error_rms_kmh
    max: 0.884
  - name: braking_energy
    description: "braking at the wheels 604.0 Wh, within 3 %"
    summary: braking_energy_wh
    min: 585.8
    max: 622.1
  - name: regen_energy
    description: "regen into the battery 169.6 Wh, within 5 %"
    summary: regen_energy_wh
    min: 161.1
    max: 178.1
  - name: fuel
    description: "fuel 725.3 g, within 3 %"
    summary: fuel_g
    min: 703.5
    max: 747.1
  - name: soc_end
    description: "SOC 60 -> 56.93 %, within 0.5 points"
    summary: soc_end
    min: 56.43
    max: 57.43
  - name: regen_at_most_half_max
    description: "never above half the motor's maximum torque (Fig. 4)"
    signal: regen_torque_nm
    stat: max
    max: 75
  - name: smooth_with_a_steady_pedal
    description: "with a steady pedal above 2 km/h, jerk stays under 5 m/s^3 (docs/energy.md#jerk)"
    signal: jerk_mps3
    stat: absmax
    when:
      - {signal: speed_kmh, gt: 2.0}
      - {signal: pedal_steady, ge: 1}
    max: 5.0
