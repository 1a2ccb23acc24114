name: sensor_gain_low
description: 'pressure sensor gain 0.7: invisible on the bus, the bench finds the
  braking lost'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: pressure_sensor
  kind: gain
  factor: 0.7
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
