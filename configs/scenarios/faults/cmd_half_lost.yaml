name: cmd_half_lost
description: 'every other BCU_BrakeCmd lost: tolerated, regen goes on'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: can
  kind: drop
  message: BCU_BrakeCmd
  every: 2
  at_s: 38.0
  until_s: 40.0
criteria:
- name: no_failsafe
  description: the loss stays within what supervision tolerates
  summary: bcu_failsafe_s
  max: 0.0
- name: no_timeout
  summary: bcu_timeouts
  max: 0
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance
    of two CAN cycles and the valve's lag)
  summary: braking_deficit_s
  max: 0.05
