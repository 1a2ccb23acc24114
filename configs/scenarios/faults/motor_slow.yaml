name: motor_slow
description: 'motor''s braking torque lags its request by 200 ms: closed-loop blending lowers the front
  only as the torque comes'
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
duration_s: 45.0
faults:
- target: motor
  kind: delay
  lag_ms: 200.0
  at_s: 38.0
  until_s: 40.0
criteria:
- name: braking_kept
  description: the car gets the braking the driver asks for (beyond the tolerance of two CAN cycles and
    the valve's settling)
  summary: braking_deficit_s
  max: 0.0
