# The plant's options against the paper's forms (docs/model.md#hev-operating-strategy): coast regen with both
# pedals released, and the engine decoupled from the motor in fuel cut, on UDDS and HWFET with the 10 kW car
# and algorithm I. Lockstep on the embedded bench; 8 runs, about four minutes of both CPUs of a 2-core machine.
#
#   hil-bench campaign configs/campaigns/options.yaml      # into campaigns/options/ (again: resumes)
name: options
description: "coast regen and engine decoupling in fuel cut against the paper's forms, UDDS and HWFET"
bench: embedded
scenarios: [cycles/udds_10kw_I, cycles/hwfet_10kw_I]
overrides:
  plant.strategy.coast_regen_nm: [0.0, 8.0]
  plant.strategy.decouple_engine_in_fuel_cut: [false, true]
