"""The SocketCAN tier: tests that need the kernel's CAN stack (vcan0, can-raw, the can-bcm broadcast
manager). Where vcan0 cannot be opened, as on hosts whose kernel has no AF_CAN, this folder is not
collected at all: tests/integration/test_socketcan_tier.py runs it, natively where vcan0 works and
otherwise in one QEMU guest (scripts/vcan_vm.sh) for the whole folder.

To run it by hand on a host with vcan:  sudo modprobe vcan && sudo ip link add dev vcan0 type vcan &&
sudo ip link set up vcan0 && HIL_SOCKETCAN_TIER=1 pytest tests/socketcan;  without:
VM_ENV=HIL_SOCKETCAN_TIER HIL_SOCKETCAN_TIER=1
scripts/vcan_vm.sh run "$PWD/.venv/bin/python -m pytest -q tests/socketcan" (one command line)
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import pytest

CHANNEL = "vcan0"
HERE = Path(__file__).resolve().parent


@functools.cache
def vcan_unavailable_reason() -> str | None:
    """Why a socketcan bus on vcan0 cannot be opened here, or None when it can."""
    try:
        import can

        bus = can.Bus(interface="socketcan", channel=CHANNEL, ignore_config=True)
    except Exception as e:  # no AF_CAN (errno 97), no vcan0 (ENODEV), python-can without socketcan
        return f"socketcan on {CHANNEL} is not usable here ({type(e).__name__}: {e})"
    bus.shutdown()
    return None


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    """Leave everything under this folder out of collection where vcan0 does not work, and out of a
    plain `pytest` run anywhere: the tier runner sets HIL_SOCKETCAN_TIER=1 for the one run it makes,
    so the tier runs once, natively or in the guest."""
    if HERE in collection_path.resolve().parents and (
        os.environ.get("HIL_SOCKETCAN_TIER") != "1" or vcan_unavailable_reason()
    ):
        return True
    return None


@pytest.fixture(autouse=True)
def _needs_vcan() -> None:
    """A file of this folder named on the command line is collected anyway: skip it with the reason."""
    reason = vcan_unavailable_reason()
    if reason:
        pytest.skip(f"{reason}; tests/integration/test_socketcan_tier.py runs this tier (in a VM if need be)")
