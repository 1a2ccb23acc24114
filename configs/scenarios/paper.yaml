name: paper
description: "The paper's schedule with two decelerations (Fig. 12/13): a gentle stop and a hard stop"
schedule: paper
vehicle: null
algorithm: null
blending: open           # the paper's form: the front is lowered by the regen torque requested
soc_initial_pct: null
duration_s: null
grade_pct: 0.0
max_speed_error_kmh: 3.0
