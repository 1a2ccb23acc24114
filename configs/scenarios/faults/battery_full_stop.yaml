name: battery_full_stop
description: 'battery charge-power limit drops to 0: the BCU sees it on BENCH_Battery and asks no regen'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: battery
  kind: charge_limit
  limit_w: 0.0
  at_s: 38.0
  until_s: 40.0
criteria:
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance of two CAN cycles and
    the valve's settling)
  summary: braking_deficit_s
  max: 0.0
- name: no_regen
  description: no regen at the wheels while the fault lasts
  signal: regen_request_nm
  stat: max
  window_s:
  - 38.05
  - 40.0
  max: 0.0
