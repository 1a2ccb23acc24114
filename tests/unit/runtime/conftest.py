"""Fixtures of the runtime's unit tests: the DBC's codec and the embedded bench configuration."""

from __future__ import annotations

import pytest

from hil.io.can.codec import Codec
from hil.io.files.config import CONFIG_DIR, load_bench


@pytest.fixture(scope="module")
def codec():
    return Codec()


@pytest.fixture(scope="module")
def bench_cfg():
    return load_bench(CONFIG_DIR / "bench" / "embedded.yaml")
