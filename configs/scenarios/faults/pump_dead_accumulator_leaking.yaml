name: pump_dead_accumulator_leaking
description: 'pump fails to start and the accumulator leaks 4 cm3/s: it empties before the hard stop,
  the bench finds the braking lost'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 88.0
faults:
- target: pump
  kind: fails_to_start
  at_s: 0.0
- target: accumulator
  kind: leak
  cm3_per_s: 4.0
  at_s: 50.0
criteria:
- name: bench_sees_braking_lost
  description: 'the BCU cannot tell: the bench''s integrity check finds the braking lost'
  summary: braking_deficit_s
  min: 1.0
- name: undetected_by_the_bcu
  summary: faults_undetected
  min: 1
- name: accumulator_empty
  description: the accumulator has no pressure left in the hard stop
  signal: accumulator_bar
  stat: max
  window_s:
  - 82.0
  - 86.0
  max: 5.0
