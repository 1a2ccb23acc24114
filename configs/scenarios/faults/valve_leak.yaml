name: valve_leak
description: 'reducing valve leaking 200 bar/s in the hard stop: its regulation lags the leak by 4 bar,
  the bench finds the braking lost'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 88.0
faults:
- target: reducing_valve
  kind: leak
  bar_per_s: 200.0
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
