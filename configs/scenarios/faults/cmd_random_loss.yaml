name: cmd_random_loss
description: '30 % of BCU_BrakeCmd lost at random (seeded): tolerated, regen goes
  on'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: can
  kind: drop
  message: BCU_BrakeCmd
  probability: 0.3
  seed: 11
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
