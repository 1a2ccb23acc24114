# Fig. 13 of Yeo & Kim (2002): the 30 kW motor under algorithm I. Both 30 kW scenarios replay one
# recorded pedal trace (scripts/make_paper_pedal_trace.py: the driver model's pedals under algorithm
# I), so the two algorithms see the same driver, as in the paper, instead of a closed-loop driver that
# would release the pedal whenever algorithm II over-brakes.
name: paper_30kw_I
description: "Fig. 13: 30 kW motor, algorithm I, the recorded pedals on the paper's schedule"
schedule: paper
vehicle: yeo2002_30kw
algorithm: I
blending: open           # the paper's form: the front is lowered by the regen torque requested
# The BCU's other forms are the vehicle file's (regen:, docs/model.md#regen-algorithm), the paper's:
# front_axle_form paper (eq. (2) as printed, T_R = i N T_REG) and eq3_form split (T_R over the two front
# calipers); with the reference BCU's 30 ms pressure filter and 100 N m/s regen rise.
soc_initial_pct: 60.0
duration_s: null
grade_pct: 0.0
max_speed_error_kmh: 3.0
driver:
  replay: traces/paper_30kw_pedals.csv
criteria:
  - name: regen_equals_demand_in_first_braking
    description: "first deceleration: the regen torque is the demanded braking, so no front friction (Fig. 13b, d)"
    signal: front_bar
    stat: mean
    window_s: [30.0, 52.0]
    when: [{signal: regen_torque_nm, gt: 1.0}]
    max: 0.2
  - name: tracks_target_in_first_braking
    description: "algorithm I follows the target velocity closely (Fig. 13a)"
    signal: speed_kmh
    minus: target_speed_kmh
    stat: absmax
    window_s: [30.0, 53.0]
    max: 1.0
  - name: speed_follows_target
    summary: speed_error_rms_kmh
    max: 1.0
  - name: regen_at_most_half_max
    description: "the REGEN torque is limited to half the 30 kW motor's maximum, 75 N m (Fig. 13b)"
    signal: regen_torque_nm
    stat: max
    max: 75.0
  - name: max_regen_in_second_braking
    description: "second deceleration: the demand exceeds the regen, both algorithms give the maximum (Fig. 13b)"
    signal: regen_torque_nm
    stat: max
    window_s: [81.0, 87.5]
    min: 74.5
  - name: friction_added_in_second_braking
    description: "second deceleration: friction and regen brake together, a small front pressure (Fig. 13d, e)"
    signal: front_bar
    stat: mean
    window_s: [81.0, 87.5]
    when: [{signal: regen_torque_nm, gt: 70.0}]
    min: 1.0
    max: 8.0
  - name: no_regen_below_v1
    description: "below V1 = 10 km/h the regen stops (Fig. 3b)"
    signal: regen_torque_nm
    stat: max
    when: [{signal: speed_kmh, lt: 9.5}]
    max: 0.0
  - name: friction_at_both_axles_below_v1
    description: "below V1 the brake pressure builds at the front as at the rear (Fig. 13d, e)"
    signal: front_bar
    minus: rear_bar
    stat: mean
    when: [{signal: speed_kmh, lt: 9.5}, {signal: speed_kmh, gt: 0.5}, {signal: master_cylinder_bar, gt: 1.0}]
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
