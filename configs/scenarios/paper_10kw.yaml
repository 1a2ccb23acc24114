# Fig. 12 of Yeo & Kim (2002): the 10 kW motor, regen algorithm I, the PID driver on the paper's
# schedule (a gentle stop 50 -> 0 km/h over 30-53 s, a hard stop 60 -> 0 km/h over 81-87.5 s).
name: paper_10kw
description: "Fig. 12: 10 kW motor, algorithm I, the paper's two decelerations"
schedule: paper
vehicle: yeo2002_10kw
algorithm: I
blending: open           # the paper's form: the front is lowered by the regen torque requested
# The BCU's other forms are the vehicle file's (regen:, docs/model.md#regen-algorithm), the paper's:
# front_axle_form paper (eq. (2) as printed, T_R = i N T_REG) and eq3_form split (T_R over the two front
# calipers); with the reference BCU's 30 ms pressure filter and 100 N m/s regen rise.
soc_initial_pct: 60.0
duration_s: null
grade_pct: 0.0
max_speed_error_kmh: 3.0
criteria:
  - name: regen_at_most_half_max
    description: "the REGEN motor torque is limited to 25 N m, half the maximum (Fig. 12b)"
    signal: regen_torque_nm
    stat: max
    max: 25.0
  - name: regen_reaches_half_max
    description: "with the small motor the limit is what brakes the front axle (Fig. 12b)"
    signal: regen_torque_nm
    stat: max
    min: 24.5
  # The paper reads 3-5 bar. With eq. (3) as docs/model.md#eq-3-pressure-reduction states it (T_R shared by the two front wheels)
  # and its defaults (A 2.4e-3 m^2, mu 0.38, r 0.10 m), 25 N m at the CVT's overdrive ratio 0.46-0.55
  # is dP = i N T_REG / (4 A mu r) = 1.8-2.2 bar: half the paper's figure, which is what eq. (3) gives
  # with T_R applied at one wheel. The bound holds the model to its own eq. (3) instead of loosening it.
  - name: front_below_rear_by_regen
    description: "front pressure is below rear by the regen equivalent dP while regen works (Fig. 12d)"
    signal: rear_bar
    minus: front_bar
    stat: mean
    when: [{signal: regen_torque_nm, gt: 24.0}, {signal: front_bar, gt: 0.2}]
    min: 1.5
    max: 2.5
  - name: soc_rises_in_first_braking
    description: "SOC increases while the motor generates (Fig. 12c)"
    signal: soc_pct
    stat: change
    window_s: [30.0, 53.0]
    min: 0.1
  - name: soc_rises_in_second_braking
    signal: soc_pct
    stat: change
    window_s: [81.0, 87.5]
    min: 0.05
  - name: speed_follows_target
    description: "the actual speed follows the target closely (Fig. 12a)"
    summary: speed_error_rms_kmh
    max: 1.0
  - name: speed_error_bounded
    summary: speed_error_max_kmh
    max: 2.0
  - name: no_regen_below_v1
    description: "below V1 = 10 km/h there is no regen (Fig. 3b)"
    signal: regen_torque_nm
    stat: max
    when: [{signal: speed_kmh, lt: 9.5}]
    max: 0.0
  # At standstill the paper's BCU drops the front pressure to zero while the rear follows the pedal.
  # Ours regulates the front to the master cylinder pressure once regen has faded below V1 (braking is
  # never handed to one axle), so the front part of that claim is not reproduced; the rear part is.
  - name: rear_follows_pedal_at_standstill
    description: "rear pressure stays while the driver holds the pedal after the stop (Fig. 12d)"
    signal: rear_bar
    minus: master_cylinder_bar
    stat: mean  # the rear line's lags (15 ms and 12 ms in series) are seen while the pedal moves; on average it follows
    when: [{signal: speed_kmh, lt: 0.1}, {signal: master_cylinder_bar, gt: 1.0}]
    min: -0.3
    max: 0.3
  - name: smooth_with_a_steady_pedal
    description: "with a steady pedal above 2 km/h, jerk stays under 5 m/s^3 (docs/energy.md#jerk)"
    signal: jerk_mps3
    stat: absmax
    when:
      - {signal: speed_kmh, gt: 2.0}
      - {signal: pedal_steady, ge: 1}
    max: 5.0
