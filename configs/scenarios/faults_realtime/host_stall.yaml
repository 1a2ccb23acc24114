# The bench's own loop not scheduled for 200 ms 9 s into the first stop (a host busy elsewhere): no
# plant step, no frame for 200 ms of wall time. Needs the realtime clock: hil-bench run host_stall
# --config configs/bench/udp_multicast.yaml --clock realtime --bcu spawn (in a private network namespace).
# Measured on a loaded 2-core host: lateness max 205 ms, >= 180 skipped steps (200 behind, 20 caught
# up), the BCU fail-safe on the missing bench frames (regulation off at 39.02 s), regen back at 39.29 s,
# braking deficit 0.001 s beyond the tolerance.
name: host_stall
description: 'the bench''s loop stalls 200 ms in braking: counted as overruns, the BCU goes fail-safe and back, braking kept'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 41.0  # 2 s after the stall: enough to show regen came back
faults:
- target: host
  kind: stall
  ms: 200
  at_s: 39.0
criteria:
# the stalled step ends 200 ms after its deadline: at least that one overran (the skipped steps, 180
# of the 200 behind with max_catchup_steps 20, are in timing.json)
- name: overran
  description: the loop counts the stall
  summary: overruns
  min: 1
# the BCU's own supervision (5 cycles, 50 ms) sees the bench's frames stop and says so in BCU_Status,
# which the bench reads at its first cycle after the stall: measured 0.01 s of simulated time
- name: detected
  description: the BCU reports the missing bench frames (fail-safe) at the bench's first cycles after the stall
  summary: fault_reaction_max_s
  max: 0.1
- name: bcu_failsafe
  summary: bcu_failsafe_s
  min: 0.01
# the BCU recovers after 2 good bench frames and the bench after 2 good commands: measured at 39.29 s
- name: regen_again
  signal: regen_torque_nm
  stat: max
  window_s: [39.5, 41.0]
  min: 10.0
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance of two CAN cycles and the valve's lag)
  summary: braking_deficit_s
  max: 0.05
