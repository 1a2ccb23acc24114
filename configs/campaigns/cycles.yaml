# The README's cycle table (scripts/cycle_table.py): every standard-cycle scenario of
# configs/scenarios/cycles/ (UDDS, HWFET, US06, WLTC class 3b, NEDC x the 10 kW and 30 kW cars x algorithms I
# and II), each with the car, the algorithm and the criteria bands it names itself. Lockstep on the embedded
# bench; about ten minutes of both CPUs of a 2-core machine.
#
#   hil-bench campaign configs/campaigns/cycles.yaml            # into campaigns/cycles/ (again: resumes)
#   python3 scripts/cycle_table.py                              # the same, and the table into README.md
name: cycles
description: "5 standard cycles x 2 cars x 2 algorithms: energies, fuel, SOC and tracking (README's cycle table)"
bench: embedded
scenarios: [cycles/*]
