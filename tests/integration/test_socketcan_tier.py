"""The SocketCAN tier (tests/socketcan) from the host: natively where vcan0 works, otherwise in one QEMU
guest with a stock Debian kernel (scripts/vcan_vm.sh), booted once for the whole folder."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import _tier_unavailable

ROOT = Path(__file__).resolve().parents[2]
TIER = "tests/socketcan"
VM = ROOT / "scripts" / "vcan_vm.sh"
EX_UNAVAILABLE = 126  # scripts/vcan_vm.sh: the VM cannot be set up on this host
SETUP_TIMEOUT_S = 900.0  # apt-get install and a 70 MB kernel download at worst
# the guest's limit (vcan_vm.sh's VM_TIMEOUT): the tier took 440 s in the guest beside a quiet host and
# over 900 s beside the other tiers under pytest-xdist, which take longer still (so it costs CI no time)
GUEST_TIMEOUT_S = float(os.environ.get("VM_TIMEOUT", "1800"))


def _native_vcan() -> bool:
    try:
        import can

        can.Bus(interface="socketcan", channel="vcan0", ignore_config=True).shutdown()
    except Exception:
        return False
    return True


def _summary(output: str) -> dict[str, int]:
    """The counts of pytest's last summary line ("3 passed, 1 skipped in 12.3s", with or without ===)."""
    for line in reversed(output.replace("\r", "").splitlines()):
        if re.search(r"\bin [\d.]+s\b", line) and (found := re.findall(r"(\d+) ([a-z]+)", line)):
            return {word: int(n) for n, word in found}
    return {}


def _tail(text: str, lines: int = 400) -> str:
    return "\n".join(text.splitlines()[-lines:])


@pytest.mark.slow
def test_socketcan_tier_passes():
    # -n 0: one process in the guest, whose tests share vcan0 (pyproject's -n is for the host's tiers);
    # -v, unbuffered: a line per test as it ends, so a guest that times out still shows how far it got
    pytest_cmd = [sys.executable, "-m", "pytest", "-v", "-n", "0", "-p", "no:cacheprovider", TIER]
    env = {
        **os.environ,
        "HIL_SOCKETCAN_TIER": "1",
        "PYTHONUNBUFFERED": "1",
        # the tier tests the bus: the guest's emulated CPU would compile the plant afresh (numba's cache is
        # per CPU) in every bench process, minutes under software emulation; the reference is the same to the bit
        "HIL_PLANT": "reference",
        "VM_ENV": "CI HIL_SOCKETCAN_TIER PYTHONUNBUFFERED HIL_PLANT",
        "VM_TIMEOUT": f"{GUEST_TIMEOUT_S:.0f}",
    }
    if _native_vcan():
        where = "natively"
        run = subprocess.run(pytest_cmd, cwd=ROOT, capture_output=True, text=True, timeout=GUEST_TIMEOUT_S, env=env)
    else:
        where = "in the QEMU guest"
        setup = subprocess.run(
            ["bash", str(VM), "setup"], cwd=ROOT, capture_output=True, text=True, timeout=SETUP_TIMEOUT_S
        )
        if setup.returncode == EX_UNAVAILABLE:
            _tier_unavailable(f"no SocketCAN here and no VM for it: {setup.stderr.strip()}")
        assert setup.returncode == 0, f"scripts/vcan_vm.sh setup exited {setup.returncode}:\n{setup.stderr}"
        run = subprocess.run(
            ["bash", str(VM), "run", shlex.join(pytest_cmd)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=GUEST_TIMEOUT_S + 120,
            env=env,
        )
    print(f"--- stdout ({where}) ---\n{_tail(run.stdout)}\n--- stderr ---\n{_tail(run.stderr)}")  # shown on failure
    rc, counts = run.returncode, _summary(run.stdout)
    assert rc == 0, f"the SocketCAN tier exited {rc} {where} (its output is under 'Captured stdout call')"
    assert counts.get("passed", 0) >= 1, f"no test of the SocketCAN tier passed {where}: {counts}"
    bad = {k: n for k, n in counts.items() if k not in ("passed", "warning", "warnings", "deselected")}
    assert not bad, f"the SocketCAN tier must pass completely {where}, got {counts}"
