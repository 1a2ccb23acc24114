name: valve_slow
description: 'reducing valve 10 times slower in the hard stop: the front lags, within what braking tolerates'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 88.0
faults:
- target: reducing_valve
  kind: slow
  factor: 10.0
  at_s: 82.0
  until_s: 86.0
criteria:
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance of two CAN cycles and
    the valve's settling)
  summary: braking_deficit_s
  max: 0.0
