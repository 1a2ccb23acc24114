name: sensor_frame_crc
description: 'BENCH_Sensor with a bad CRC: the BCU rejects it -> fail-safe'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: can
  kind: corrupt_crc
  message: BENCH_Sensor
  at_s: 38.0
  until_s: 40.0
criteria:
- name: detected
  # the BCU sees it in its next cycle (10 ms) and says so in its next BCU_Status (every 50 ms, at a phase
  # a spawned or a real BCU sets itself): 60 ms at worst; the embedded BCU's phase gives 30 ms
  description: the BCU reports the fault in its next status frame, within 60 ms
  summary: fault_reaction_max_s
  max: 0.06
- name: nothing_undetected
  summary: faults_undetected
  max: 0
- name: no_regen
  description: no regen once the fault is seen
  signal: regen_request_nm
  stat: max
  window_s:
  - 38.1
  - 40.0
  max: 0.0
- name: front_follows_master
  description: the valve passes the master cylinder through
  signal: valve_active
  stat: max
  window_s:
  - 38.1
  - 40.0
  max: 0.0
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance
    of two CAN cycles and the valve's lag)
  summary: braking_deficit_s
  max: 0.05
