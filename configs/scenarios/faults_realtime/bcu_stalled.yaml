# The BCU process stopped (SIGSTOP) for 1 s 8 s into the first stop, then continued (SIGCONT): a BCU
# that hangs and comes back. Needs its own process and the realtime clock: hil-bench run bcu_stalled
# --config configs/bench/udp_multicast.yaml --clock realtime --bcu spawn (in a private network namespace).
# Measured on a loaded 2-core host: detected 60 ms after the stop, regen and the valve off from
# 38.06-38.10 s to 39.08 s, regen back 100 ms after the SIGCONT (17.4-18.6 N m in 39.1-39.2 s).
name: bcu_stalled
description: 'BCU process stopped for 1 s in braking: pass-through while it hangs, regen again once it runs'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 41.0  # 2 s after the stall: enough to show the BCU came back
faults:
- target: bcu
  kind: stall
  at_s: 38.0
  for_s: 1.0
criteria:
# as bcu_killed: 5 cycles (50 ms) and the next cycle, 60 ms measured, 40 ms for the loop's lateness
- name: detected
  description: the bench's supervision of BCU_BrakeCmd times out within 5 cycles (and the loop's lateness)
  summary: fault_reaction_max_s
  max: 0.1
- name: nothing_undetected
  summary: faults_undetected
  max: 0
- name: timed_out
  summary: bcu_timeouts
  min: 1
- name: fell_back
  summary: valve_fallbacks
  min: 1
# from the detection bound to the SIGCONT: nothing comes from a stopped BCU
- name: no_regen_while_stopped
  signal: regen_torque_nm
  stat: max
  window_s: [38.1, 39.0]
  max: 0.0
- name: front_follows_master_while_stopped
  signal: valve_active
  stat: max
  window_s: [38.1, 39.0]
  max: 0.0
# once continued the BCU's next commands pass supervision after 2 good frames: regen back at 39.1 s
# (measured 17.4-18.6 N m, the limit at 30-25 km/h is 15-19 N m); 10 N m leaves room for a busy host
- name: regen_again
  description: regen again once the BCU runs
  signal: regen_torque_nm
  stat: max
  window_s: [39.0, 41.0]
  min: 10.0
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance of two CAN cycles and the valve's lag)
  summary: braking_deficit_s
  max: 0.05
