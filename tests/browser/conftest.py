"""The browser tier: Debian's chromium, installed here the way the SocketCAN tier installs QEMU (apt-get, as
root), driven by Playwright pointed at it (Playwright's own browser download cannot run without network)."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.conftest import _tier_unavailable

CHROMIUM = Path("/usr/bin/chromium")
APT_TIMEOUT_S = 900.0  # apt-get update and a 100 MB browser on a slow mirror


def _apt(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    return subprocess.run(["apt-get", *args], capture_output=True, text=True, timeout=APT_TIMEOUT_S, env=env)


def install_chromium() -> Path:
    """/usr/bin/chromium, installed from Debian's packages if it is not there; the tier is unavailable (a
    skip with the reason, a failure with CI=true) where it cannot be had."""
    if CHROMIUM.exists():
        return CHROMIUM
    if shutil.which("apt-get") is None:
        _tier_unavailable("no chromium, and no apt-get to install Debian's")
    if os.geteuid() != 0:
        _tier_unavailable("no chromium, and installing Debian's (apt-get install chromium) needs root")
    update = _apt("update", "-q")
    if update.returncode != 0:
        _tier_unavailable(f"apt-get update failed: {update.stderr.strip()[-500:]}")
    install = _apt("install", "-y", "-q", "--no-install-recommends", "chromium", "fonts-dejavu-core")
    if install.returncode != 0 or not CHROMIUM.exists():
        _tier_unavailable(f"apt-get install chromium failed: {install.stderr.strip()[-500:]}")
    return CHROMIUM


@pytest.fixture(scope="session")
def browser() -> Iterator[object]:
    """A headless Chromium (Debian's) under Playwright, for the session."""
    path = install_chromium()
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as e:
        _tier_unavailable(f"playwright is not installed (pip install -e '.[test]'): {e}")
    with sync_playwright() as p:
        try:
            b = p.chromium.launch(executable_path=str(path), headless=True, args=["--no-sandbox"])
        except Exception as e:  # a browser that does not start here (a missing library): the tier cannot run
            _tier_unavailable(f"{path} does not start under Playwright: {str(e).splitlines()[0]}")
        try:
            yield b
        finally:
            b.close()
