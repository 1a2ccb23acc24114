name: valve_stuck_closed
description: 'reducing valve stuck closed before the hard stop: the front cannot build, the bench finds
  the braking lost'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 88.0
faults:
- target: reducing_valve
  kind: stuck_closed
  at_s: 80.5
  until_s: 86.0
criteria:
- name: bench_sees_braking_lost
  description: 'the BCU cannot tell: the bench''s integrity check finds the braking lost'
  summary: braking_deficit_s
  min: 1.0
- name: undetected_by_the_bcu
  summary: faults_undetected
  min: 1
