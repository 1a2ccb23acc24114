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
    description: "speed error RMS within 25 % of 0.743 km/h"
    summary: speed_error_rms_kmh
    max: 0.928
  - name: braking_energy
    description: "braking at the wheels 603.1 Wh, within 3 %"
    summary: braking_energy_wh
    min: 585
    max: 621.2
  - name: regen_energy
    description: "regen into the battery 177.4 Wh, within 5 %"
    summary: regen_energy_wh
    min: 168.5
    max: 186.3
  - name: fuel
    description: "fuel 725.0 g, within 3 %"
    summary: fuel_g
    min: 703.2
    max: 746.7
  - name: soc_end
    description: "SOC 60 -> 57.54 %, within 0.5 points"
    summary: soc_end
    min: 57.04
    max: 58.04
  - name: regen_at_most_half_max
    description: "never above half the motor's maximum torque (Fig. 4)"
    signal: regen_torque_nm
    stat: max
    max: 75
