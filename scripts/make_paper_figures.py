#!/usr/bin/env python3
"""Run the paper's scenarios (paper_10kw, paper_30kw_I, paper_30kw_II) on the embedded bench in lockstep
and write the Fig. 12 and Fig. 13 reproductions with `hil-bench report` into docs/fig12 and docs/fig13."""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def hil(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "hil.cli", *args], check=True, cwd=ROOT, stdout=subprocess.DEVNULL)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("paper_10kw", "paper_30kw_I", "paper_30kw_II"):
            hil("run", name, "--config", str(ROOT / "configs/bench/embedded.yaml"), "--out", f"{tmp}/{name}")
        hil(
            "report",
            f"{tmp}/paper_10kw",
            "--out",
            str(ROOT / "docs/fig12"),
            "--title",
            "Fig. 12 reproduction: 10 kW motor, algorithm I",
        )
        hil(
            "report",
            f"{tmp}/paper_30kw_I",
            f"{tmp}/paper_30kw_II",
            "--out",
            str(ROOT / "docs/fig13"),
            "--title",
            "Fig. 13 reproduction: 30 kW motor, algorithm I vs II (one recorded pedal)",
        )
    print("docs/fig12, docs/fig13 written")


if __name__ == "__main__":
    main()
