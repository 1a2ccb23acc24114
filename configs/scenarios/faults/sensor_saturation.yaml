name: sensor_saturation
# In the hard stop: the front held at the 5 bar reading less the regen's share (about 3.5 bar of 14, so
# 385 N m short) less the engine's drag at the wheels (about 40 N m) is a third of the demand. In the gentle stop, 1 bar of a 1.9 bar demand is 33 N m short,
# which the drag (48 N m) covers.
description: 'the sensor saturates at 5 bar, below the hard stop''s 14 bar: the bench
  finds the braking lost'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 88.0
faults:
- target: pressure_sensor
  kind: saturation
  max_bar: 5.0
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
