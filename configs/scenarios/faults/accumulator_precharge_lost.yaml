name: accumulator_precharge_lost
description: 'accumulator pre-charge lost down to 3 bar before the hard stop: the valve has no supply,
  the bench finds the braking lost'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 88.0
faults:
- target: accumulator
  kind: precharge_loss
  bar: 3.0
  at_s: 80.0
criteria:
- name: bench_sees_braking_lost
  description: 'the BCU cannot tell: the bench''s integrity check finds the braking lost'
  summary: braking_deficit_s
  min: 1.0
- name: undetected_by_the_bcu
  summary: faults_undetected
  min: 1
