#!/usr/bin/env python3
"""Make the README's cycle table by a campaign: configs/campaigns/cycles.yaml runs every standard-cycle scenario
(configs/scenarios/cycles/: 5 cycles x 2 cars x 2 algorithms) in lockstep on the embedded bench with
`hil-bench campaign`, and this writes the energy table into README.md between its markers.

The runs go side by side on a local Dask cluster, one worker per core (--workers N), or on an existing one
(--scheduler tcp://HOST:PORT). The campaign directory is --runs (kept, and run again it resumes: finished runs
are not run again) or a temporary one, removed afterwards; --from-records DIR makes the table of an earlier
--runs DIR. About ten minutes of both CPUs of a 2-core machine:

    python3 scripts/cycle_table.py                      # the table into README.md
    python3 scripts/cycle_table.py --runs campaigns/cycles --print-only
"""

from __future__ import annotations

import readme_table

CAMPAIGN = readme_table.ROOT / "configs" / "campaigns" / "cycles.yaml"
BEGIN, END = "<!-- cycle-table:begin (scripts/cycle_table.py) -->", "<!-- cycle-table:end -->"
ORDER = ("udds", "hwfet", "us06", "wltc3b", "nedc")


def table(summaries: dict[str, dict]) -> str:
    """A row a run (by its scenario's name, cycle_car_algorithm), in the order of ORDER."""
    rows = [
        "| cycle | motor | algorithm | distance [km] | braking at the wheels [Wh] | regen into the battery [Wh] "
        "| recovered [%] | SOC change [%] | net energy change [%] | fuel [g] | fuel [l/100 km] "
        "| SOC-corrected fuel [l/100 km] | speed error RMS / max [km/h] | verdict |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for name in sorted(summaries, key=lambda n: (ORDER.index(n.split("_")[0]), n)):
        s = summaries[name]
        cycle, car, alg = name.split("_")
        share = 100.0 * s["regen_energy_wh"] / s["braking_energy_wh"] if s["braking_energy_wh"] > 0 else 0.0
        per_100km = 1.0 / 745.0 / (s["distance_km"] / 100.0)  # gasoline, 745 g/l
        rows.append(
            f"| {cycle.upper()} | {car[:2]} kW | {alg} | {s['distance_km']:.2f} | {s['braking_energy_wh']:.0f} "
            f"| {s['regen_energy_wh']:.0f} | {share:.1f} | {s['soc_end'] - s['soc_start']:+.2f} "
            f"| {s['net_energy_change_pct']:+.2f} | {s['fuel_g']:.0f} | {s['fuel_g'] * per_100km:.2f} "
            f"| {s['fuel_soc_corrected_g'] * per_100km:.2f} | {s['speed_error_rms_kmh']:.2f} / "
            f"{s['speed_error_max_kmh']:.2f} | {s['verdict']} |"
        )
    return "\n".join(rows)


def main() -> None:
    readme_table.campaign_main(__doc__ or "", CAMPAIGN, table, BEGIN, END)


if __name__ == "__main__":
    main()
