# The BCU process killed (SIGKILL) 8 s into the first stop and started again at once (same command
# line): a BCU that resets. Needs its own process and the realtime clock: hil-bench run bcu_restarted
# --config configs/bench/udp_multicast.yaml --clock realtime --bcu spawn (in a private network namespace).
# Measured on a loaded 2-core host, three runs: detected 10-50 ms after the kill (the restart holds the
# loop for its SIGKILL, wait and spawn), regen and the valve off from 38.05 s; the new process's commands
# passed supervision 4.9-9.0 s later (42.9-47.0 s: a new Python process importing python-can and
# cantools while the bench's loop takes its CPU), with regen again (4.8-9.5 N m).
name: bcu_restarted
description: 'BCU process restarted in braking: pass-through until the new one is up, then its commands again'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 50.0  # the new BCU has 12 s to start: 9.0 s measured at worst
faults:
- target: bcu
  kind: restart
  at_s: 38.0
criteria:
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
# a new Python process imports hil-bench, python-can and cantools (3.5 s for `import hil.runtime.links`
# alone on the loaded host), opens its bus and passes its own supervision (2 good frames of each input,
# 20-40 ms) before it commands anything: nothing before 38.4 s, however fast the host
- name: no_regen_while_down
  signal: regen_torque_nm
  stat: max
  window_s: [38.1, 38.4]
  max: 0.0
- name: front_follows_master_while_down
  signal: valve_active
  stat: max
  window_s: [38.1, 38.4]
  max: 0.0
# that it regenerates again is not judged: regen fades out below V1 = 10 km/h at 48.2 s whether the BCU
# is back or not, only 1-2 s after the new process took over on a loaded host. Its commands pass
# supervision again, and with them the valve regulates again (below V1 too: to the master cylinder)
- name: bcu_back
  description: the new BCU's commands pass supervision again
  signal: bcu_healthy
  stat: max
  window_s: [38.4, 50.0]
  min: 1.0
- name: regulating_again
  description: the valve regulates on the new BCU's commands again
  signal: valve_active
  stat: max
  window_s: [38.4, 50.0]
  min: 1.0
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance of two CAN cycles and the valve's lag)
  summary: braking_deficit_s
  max: 0.05
