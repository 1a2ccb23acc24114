name: sensor_saturation
description: 'the sensor saturates at 1 bar, below the demand (1.9 bar): the bench
  finds the braking lost'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: pressure_sensor
  kind: saturation
  max_bar: 1.0
  at_s: 38.0
  until_s: 40.0
criteria:
- name: bench_sees_braking_lost
  description: 'the BCU cannot tell: the bench''s integrity check finds the braking
    lost'
  summary: braking_deficit_s
  min: 0.5
- name: undetected_by_the_bcu
  summary: faults_undetected
  min: 1
