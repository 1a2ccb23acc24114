#!/usr/bin/env python3
"""Move the regression bands of configs/scenarios/cycles/*.yaml to the figures of a cycles campaign, on purpose.

A change of the physics or the BCU that moves a cycle's figure beyond its band fails that scenario; once the
change is meant, run the cycles campaign and then this on its directory:

    hil-bench campaign configs/campaigns/cycles.yaml --out /tmp/cycles
    python3 scripts/cycle_bands.py /tmp/cycles

Each band is re-centred on the run's figure with the width it had (tracking: 25 % above the RMS; braking
energy and fuel: 3 %; regen: 5 %; SOC: 0.5 points); the distance and the fixed criteria stay. The files'
comments and layout are kept: only the bands' description, min and max lines are rewritten.
"""

from __future__ import annotations

import argparse
import datetime
import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CYCLES = ROOT / "configs" / "scenarios" / "cycles"
COMMENT = (
    "# Regression bands around the values of scripts/cycle_bands.py ({date}): a change of the physics\n"
    "# or the BCU that moves one beyond its band must update it on purpose, with the table.\n"
)


def bands(s: dict) -> dict[str, tuple[str, float | None, float]]:
    """criterion name -> (description, min or None, max), from a run's summary."""
    rms, brake, regen, fuel = s["speed_error_rms_kmh"], s["braking_energy_wh"], s["regen_energy_wh"], s["fuel_g"]
    soc0, soc1 = s["soc_start"], s["soc_end"]
    return {
        "tracking": (f"speed error RMS within 25 % of {rms:.3f} km/h", None, round(1.25 * rms, 3)),
        "braking_energy": (
            f"braking at the wheels {brake:.1f} Wh, within 3 %",
            round(0.97 * brake, 1),
            round(1.03 * brake, 1),
        ),
        "regen_energy": (
            f"regen into the battery {regen:.1f} Wh, within 5 %",
            round(0.95 * regen, 1),
            round(1.05 * regen, 1),
        ),
        "fuel": (f"fuel {fuel:.1f} g, within 3 %", round(0.97 * fuel, 1), round(1.03 * fuel, 1)),
        "soc_end": (f"SOC {soc0:g} -> {soc1:.2f} %, within 0.5 points", round(soc1 - 0.5, 2), round(soc1 + 0.5, 2)),
    }


def rewrite(text: str, new: dict[str, tuple[str, float | None, float]], date: str) -> str:
    lines = text.splitlines(keepends=True)
    out, current = [], None
    for line in lines:
        m = re.match(r"\s*- name: (\S+)", line)
        if m:
            current = m.group(1)
        elif current in new and re.match(r"\s+(description|min|max):", line):
            desc, lo, hi = new[current]
            indent = line[: len(line) - len(line.lstrip())]
            key = line.split(":", 1)[0].strip()
            value = {"description": json.dumps(desc), "min": lo, "max": hi}[key]
            if value is None:
                continue
            line = f"{indent}{key}: {value:g}\n" if isinstance(value, float) else f"{indent}{key}: {value}\n"
        out.append(line)
    body = re.sub(r"(# Regression bands around[^\n]*\n# or the BCU[^\n]*\n)+", "", "".join(out))
    return body.replace("criteria:\n", COMMENT.format(date=date) + "criteria:\n", 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("campaign", type=Path, help="the cycles campaign's directory (its runs/ hold the records)")
    args = ap.parse_args()
    date = datetime.date.today().isoformat()
    for path in sorted(CYCLES.glob("*.yaml")):
        summary = args.campaign / "runs" / path.stem / "summary.json"
        if not summary.is_file():
            raise SystemExit(f"{summary}: no record of {path.stem} (did the campaign run it?)")
        s = json.loads(summary.read_text())
        path.write_text(rewrite(path.read_text(), bands(s), date))
        print(f"{path.relative_to(ROOT)}: fuel {s['fuel_g']:.1f} g, regen {s['regen_energy_wh']:.1f} Wh")


if __name__ == "__main__":
    main()
