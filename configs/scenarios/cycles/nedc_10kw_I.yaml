name: nedc_10kw_I
description: "NEDC (ECE R83), 1180 s, 11.01 km: 10 kW motor, algorithm I"
schedule: nedc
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
    description: "the car covers the schedule's 11.013 km within 1 %"
    summary: distance_km
    min: 10.9
    max: 11.12
  - name: tracking
    description: "speed error RMS within 25 % of 0.380 km/h"
    summary: speed_error_rms_kmh
    max: 0.475
  - name: braking_energy
    description: "braking at the wheels 369.4 Wh, within 3 %"
    summary: braking_energy_wh
    min: 358.3
    max: 380.5
  - name: regen_energy
    description: "regen into the battery 90.8 Wh, within 5 %"
    summary: regen_energy_wh
    min: 86.3
    max: 95.4
  - name: fuel
    description: "fuel 515.6 g, within 3 %"
    summary: fuel_g
    min: 500.2
    max: 531.1
  - name: soc_end
    description: "SOC 60 -> 57.05 %, within 0.5 points"
    summary: soc_end
    min: 56.55
    max: 57.55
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
