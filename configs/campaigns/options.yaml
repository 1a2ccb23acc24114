# The options against the paper's forms (docs/model.md#hev-operating-strategy, #regen-algorithm): coast regen
# with both pedals released, the engine decoupled from the motor in fuel cut, and algorithm I accounting for
# the driveline's efficiency and the engine's drag (regen.front_axle_form), on UDDS and HWFET with the 10 kW
# car and algorithm I. Lockstep on the embedded bench; 16 runs, about eight minutes of both CPUs of a 2-core
# machine.
#
#   hil-bench campaign configs/campaigns/options.yaml      # into campaigns/options/ (again: resumes)
#
# The BCU's engine-drag estimate is its calibration of the car: a car that decouples its engine in fuel cut
# drags only with its accessories (1 N m, from idle up), so the decoupled point sets the estimate to that
# (with the paper's front_axle_form the estimate is not used).
name: options
description: "coast regen, engine decoupling in fuel cut and algorithm I with the driveline against the paper's forms, UDDS and HWFET"
bench: embedded
scenarios: [cycles/udds_10kw_I, cycles/hwfet_10kw_I]
overrides:
  plant.strategy.coast_regen_nm: [0.0, 8.0]
  engine:
    - {label: one_shaft, plant.strategy.decouple_engine_in_fuel_cut: false}
    - label: decoupled
      plant.strategy.decouple_engine_in_fuel_cut: true
      regen.engine_drag_nm: 1.0
      regen.engine_drag_per_krpm_nm: 0.0
      regen.engine_drag_per_krpm2_nm: 0.0
      regen.engine_drag_above_rpm: 800.0
      regen.engine_drag_fade_rpm: 0.0
  regen.front_axle_form: [paper, driveline]
