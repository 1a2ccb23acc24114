name: clutch_opens_early
description: 'clutch opens below 30 km/h instead of at idle: no regen below it, closed-loop blending brakes
  with friction'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: clutch
  kind: opens_early
  speed_kmh: 30.0
  at_s: 36.0
criteria:
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance of two CAN cycles and
    the valve's settling)
  summary: braking_deficit_s
  max: 0.0
- name: no_regen_below_30
  signal: regen_torque_nm
  stat: max
  when:
  - signal: speed_kmh
    lt: 29.5
  max: 0.0
