name: vehicle_frame_delayed
description: 'BENCH_Vehicle 100 ms late: the BCU''s input timeout trips, fail-safe until the late frames
  flow'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: can
  kind: delay
  message: BENCH_Vehicle
  delay_ms: 100.0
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
  max: 0.1
