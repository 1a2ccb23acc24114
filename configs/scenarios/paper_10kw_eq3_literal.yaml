# Fig. 12 of Yeo & Kim (2002) with eq. (3) as the paper prints it (docs/model.md#eq-3-pressure-reduction):
# the BCU lowers the front by T_R as if one front wheel took it, twice the split form's reduction. It gives
# the paper's 3-5 bar between rear and front, and it under-brakes: the front loses twice what the regen
# gives back, less the engine's drag. paper_10kw.yaml is the same run with the split form (1.5-2.5 bar,
# no braking lost).
name: paper_10kw_eq3_literal
description: "Fig. 12 with eq. (3) as printed: the paper's 3-5 bar, and the braking it costs"
schedule: paper
vehicle: yeo2002_10kw_eq3_literal   # yeo2002_10kw with regen.eq3_form: literal
algorithm: I
blending: open           # the paper's form: the front is lowered by the regen torque requested
soc_initial_pct: 60.0
duration_s: null
grade_pct: 0.0
max_speed_error_kmh: 3.0
criteria:
  - name: front_below_rear_by_regen
    description: "the paper's 3-5 bar (Fig. 12d): the front below the rear by eq. (3) as printed"
    signal: rear_bar
    minus: front_bar
    stat: mean
    when: [{signal: regen_torque_nm, gt: 24.0}, {signal: front_bar, gt: 0.2}]
    min: 3.0
    max: 5.0
  # 2 T_R of friction go for T_R of regen (T_R / eta at the wheels): the front is short of T_R (2 - 1/eta)
  # = 0.85 T_R, 25 N m x i N = 71 N m at the hard stop's mean ratio 0.58, less the engine's drag in fuel
  # cut at the wheels (41 N m): 30 N m, 3 % of its 1010 N m demand (29.0 N m measured). That is under the
  # bench's 5 %: the drag, which eq. (2) ignores, hides most of it (the gentle stop's 2 bar front is at 0)
  - name: literal_form_under_brakes
    description: "the literal form lowers the front by twice the regen: the car gets less than asked"
    signal: braking_deficit_nm
    stat: mean
    when: [{signal: regen_torque_nm, gt: 24.0}, {signal: front_bar, gt: 0.2}]
    min: 15.0
    max: 45.0
  - name: smooth_with_a_steady_pedal
    description: "with a steady pedal above 2 km/h, jerk stays under 5 m/s^3 (docs/energy.md#jerk)"
    signal: jerk_mps3
    stat: absmax
    when:
      - {signal: speed_kmh, gt: 2.0}
      - {signal: pedal_steady, ge: 1}
    max: 5.0
