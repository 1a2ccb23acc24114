name: motor_no_response_open_loop
description: 'motor applies no torque, with the paper''s open-loop blending: the front stays lowered for
  regen that never comes, the bench finds the braking lost'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
blending: open
duration_s: 45.0
faults:
- target: motor
  kind: no_response
  at_s: 38.0
  until_s: 40.0
criteria:
- name: bench_sees_braking_lost
  description: 'the BCU cannot tell: the bench''s integrity check finds the braking lost'
  summary: braking_deficit_s
  min: 0.5
- name: no_regen
  description: no regen at the wheels while the fault lasts
  signal: regen_torque_nm
  stat: max
  window_s:
  - 38.01
  - 40.0
  max: 0.0
