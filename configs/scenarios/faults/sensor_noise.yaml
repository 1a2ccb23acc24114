name: sensor_noise
description: '1 bar of extra sensor noise: nothing lost'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: pressure_sensor
  kind: noise
  std_bar: 1.0
  seed: 7
  at_s: 38.0
  until_s: 40.0
criteria:
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance
    of two CAN cycles and the valve's lag)
  summary: braking_deficit_s
  max: 0.05
