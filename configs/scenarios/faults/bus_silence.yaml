name: bus_silence
description: 'the bus goes silent for the bench: both sides time out, pass-through, no regen'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: can
  kind: silence
  at_s: 38.0
  until_s: 40.0
criteria:
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance of two CAN cycles and
    the valve's settling)
  summary: braking_deficit_s
  max: 0.0
- name: detected
  summary: fault_reaction_max_s
  max: 0.06
- name: bench_falls_back
  summary: valve_fallbacks
  min: 1
- name: no_regen
  description: no regen at the wheels while the fault lasts
  signal: regen_torque_nm
  stat: max
  window_s:
  - 38.06
  - 40.0
  max: 0.0
