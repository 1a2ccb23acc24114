name: motor_no_response
description: 'motor applies no torque in the gentle stop: closed-loop blending makes it up with front
  friction'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: motor
  kind: no_response
  at_s: 38.0
  until_s: 40.0
criteria:
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance of two CAN cycles and
    the valve's settling)
  summary: braking_deficit_s
  max: 0.0
- name: no_regen
  description: no regen at the wheels while the fault lasts
  signal: regen_torque_nm
  stat: max
  window_s:
  - 38.01
  - 40.0
  max: 0.0
- name: bcu_still_asks
  description: 'the BCU keeps requesting regen: only the motor''s actual torque tells'
  signal: regen_request_nm
  stat: max
  window_s:
  - 38.01
  - 40.0
  min: 5.0
