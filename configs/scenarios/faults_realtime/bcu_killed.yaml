# The BCU process killed (SIGKILL) 8 s into the first stop (32 km/h, ~2 bar): its frames stop for good.
# Needs its own process and the realtime clock: hil-bench run bcu_killed --config
# configs/bench/udp_multicast.yaml --clock realtime --bcu spawn (in a private network namespace).
# Measured on a loaded 2-core host (tests/integration/test_process_faults.py): detected 60 ms after
# the kill, regen and the valve off from 38.06-38.10 s on, no braking deficit (0.000 s).
name: bcu_killed
description: 'BCU process killed in braking: the bench''s supervision times out -> pass-through, friction only'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 41.0  # 3 s of braking without a BCU: enough to show the fallback holds
faults:
- target: bcu
  kind: kill
  at_s: 38.0
criteria:
# 5 cycles (50 ms) without a valid BCU_BrakeCmd, seen at the next 10 ms cycle: 60 ms (measured 0.06);
# 40 ms more for the realtime loop's lateness on a busy host
- name: detected
  description: the bench's supervision of BCU_BrakeCmd times out within 5 cycles (and the loop's lateness)
  summary: fault_reaction_max_s
  max: 0.1
- name: nothing_undetected
  summary: faults_undetected
  max: 0
- name: timed_out
  description: the bench's supervision of BCU_BrakeCmd timed out
  summary: bcu_timeouts
  min: 1
- name: fell_back
  description: the valve driver fell back to pass-through while regulation was asked for
  summary: valve_fallbacks
  min: 1
# from the detection bound on: the BCU is dead, so no regen and no regulation to the run's end
- name: no_regen
  description: no regen from 0.1 s after the kill
  signal: regen_torque_nm
  stat: max
  window_s: [38.1, 41.0]
  max: 0.0
- name: front_follows_master
  description: the valve passes the master cylinder through
  signal: valve_active
  stat: max
  window_s: [38.1, 41.0]
  max: 0.0
# the matrix's bound (configs/scenarios/faults/): pass-through restores the friction the regen gave
# within the 80 ms tolerance (measured 0.000 s beyond it)
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance of two CAN cycles and the valve's lag)
  summary: braking_deficit_s
  max: 0.05
