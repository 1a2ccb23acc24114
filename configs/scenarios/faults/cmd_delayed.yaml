name: cmd_delayed
description: 'BCU_BrakeCmd 30 ms late at the bench: within what braking tolerates'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: can
  kind: delay
  message: BCU_BrakeCmd
  delay_ms: 30.0
  at_s: 38.0
  until_s: 40.0
criteria:
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance of two CAN cycles and
    the valve's settling)
  summary: braking_deficit_s
  max: 0.0
- name: bench_keeps_applying
  description: 'late commands are still commands: no fall-back'
  summary: valve_fallbacks
  max: 0
