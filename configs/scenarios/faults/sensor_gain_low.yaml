name: sensor_gain_low
# In the hard stop: the front short of 30 % of 14 bar (153 N m) less the engine's drag at the wheels
# (about 40 N m) is 11 % of the demand. In the gentle stop before it, at 2 bar, the drag covers the 22 N m.
description: 'pressure sensor gain 0.7 in the hard stop: invisible on the bus, the bench
  finds the braking lost'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 88.0
faults:
- target: pressure_sensor
  kind: gain
  factor: 0.7
  at_s: 82.0
  until_s: 84.0
criteria:
- name: bench_sees_braking_lost
  description: 'the BCU cannot tell: the bench''s integrity check finds the braking
    lost'
  summary: braking_deficit_s
  min: 0.5
- name: undetected_by_the_bcu
  summary: faults_undetected
  min: 1
