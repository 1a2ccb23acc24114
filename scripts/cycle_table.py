#!/usr/bin/env python3
"""Run every standard-cycle scenario (configs/scenarios/cycles/: 5 cycles x 2 cars x 2 algorithms) in
lockstep on the embedded bench and write the energy table into README.md between its markers.

The runs are independent: --jobs N runs N at a time (default: the number of CPUs). Records go to
--runs (default: a temporary directory, removed afterwards).
"""

from __future__ import annotations

import readme_table

CYCLES = readme_table.ROOT / "configs" / "scenarios" / "cycles"
BEGIN, END = "<!-- cycle-table:begin (scripts/cycle_table.py) -->", "<!-- cycle-table:end -->"
ORDER = ("udds", "hwfet", "us06", "wltc3b", "nedc")


def table(summaries: dict[str, dict]) -> str:
    rows = [
        "| cycle | motor | algorithm | distance [km] | braking at the wheels [Wh] | regen into the battery [Wh] "
        "| recovered [%] | SOC change [%] | fuel [g] | fuel [l/100 km] | speed error RMS / max [km/h] | verdict |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for name in sorted(summaries, key=lambda n: (ORDER.index(n.split("_")[0]), n)):
        s = summaries[name]
        cycle, car, alg = name.split("_")
        share = 100.0 * s["regen_energy_wh"] / s["braking_energy_wh"] if s["braking_energy_wh"] > 0 else 0.0
        litres = s["fuel_g"] / 745.0 / (s["distance_km"] / 100.0)  # gasoline, 745 g/l
        rows.append(
            f"| {cycle.upper()} | {car[:2]} kW | {alg} | {s['distance_km']:.2f} | {s['braking_energy_wh']:.0f} "
            f"| {s['regen_energy_wh']:.0f} | {share:.1f} | {s['soc_end'] - s['soc_start']:+.2f} "
            f"| {s['fuel_g']:.0f} | {litres:.2f} | {s['speed_error_rms_kmh']:.2f} / "
            f"{s['speed_error_max_kmh']:.2f} | {s['verdict']} |"
        )
    return "\n".join(rows)


def main() -> None:
    readme_table.main(__doc__ or "", CYCLES, table, BEGIN, END)


if __name__ == "__main__":
    main()
