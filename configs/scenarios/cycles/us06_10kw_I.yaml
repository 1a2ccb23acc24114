name: us06_10kw_I
description: "EPA aggressive cycle (US06), 600 s, 12.89 km: 10 kW motor, algorithm I"
schedule: us06
vehicle: yeo2002_10kw
algorithm: I
soc_initial_pct: 60.0
duration_s: null
grade_pct: 0.0
max_speed_error_kmh: 7
# Regression bands around the values of scripts/cycle_table.py (2026-12-14): a change of the physics
# or the BCU that moves one beyond its band must update it on purpose, with the table.
# Regression bands around the values of scripts/cycle_table.py (2026-12-14): a change of the physics
# or the BCU that moves one beyond its band must update it on purpose, with the table.
criteria:
  - name: distance
    description: "the car covers the schedule's 12.888 km within 1 %"
    summary: distance_km
    min: 12.76
    max: 13.02
  - name: tracking
    description: "speed error RMS within 25 % of 0.871 km/h"
    summary: speed_error_rms_kmh
    max: 1.09
  - name: braking_energy
    description: "braking at the wheels 597.0 Wh, within 3 %"
    summary: braking_energy_wh
    min: 579.1
    max: 614.9
  - name: regen_energy
    description: "regen into the battery 89.2 Wh, within 5 %"
    summary: regen_energy_wh
    min: 84.75
    max: 93.68
  - name: fuel
    description: "fuel 672.3 g, within 3 %"
    summary: fuel_g
    min: 652.1
    max: 692.5
  - name: soc_end
    description: "SOC 60 -> 57.52 %, within 0.5 points"
    summary: soc_end
    min: 57.02
    max: 58.02
  - name: regen_at_most_half_max
    description: "never above half the motor's maximum torque (Fig. 4)"
    signal: regen_torque_nm
    stat: max
    max: 25
