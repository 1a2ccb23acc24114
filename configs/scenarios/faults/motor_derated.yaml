name: motor_derated
description: 'motor derated to 5 N m in the gentle stop: closed-loop blending makes up the rest with friction'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: motor
  kind: derate
  max_nm: 5.0
  at_s: 38.0
  until_s: 40.0
criteria:
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance of two CAN cycles and
    the valve's settling)
  summary: braking_deficit_s
  max: 0.0
- name: regen_within_derating
  signal: regen_torque_nm
  stat: max
  window_s:
  - 38.01
  - 40.0
  max: 5.0
