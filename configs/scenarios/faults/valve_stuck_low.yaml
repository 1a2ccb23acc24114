name: valve_stuck_low
description: 'reducing valve stuck at 1 bar in the hard stop: the bench finds the braking lost'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 88.0
faults:
- target: reducing_valve
  kind: stuck_at
  bar: 1.0
  at_s: 82.0
  until_s: 86.0
criteria:
- name: bench_sees_braking_lost
  description: 'the BCU cannot tell: the bench''s integrity check finds the braking lost'
  summary: braking_deficit_s
  min: 1.0
- name: undetected_by_the_bcu
  summary: faults_undetected
  min: 1
