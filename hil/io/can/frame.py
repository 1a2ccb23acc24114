"""What a frame is to the codec: AUTOSAR E2E profile 2 (its CRC, its counter's modulo), a decoded frame,
and a frame that must not be used. Its own module so that the reference codec (codec.py, cantools) and
the generated one (generated.py) share them without importing each other."""

from __future__ import annotations

from typing import NamedTuple

from fastcrc.crc8 import autosar as crc8_autosar

__all__ = ["COUNTER_MODULO", "Decoded", "FrameError", "crc8_autosar", "profile2_crc"]

COUNTER_MODULO = 16


def profile2_crc(payload: bytes | bytearray, data_id: int) -> int:
    """E2E profile 2 CRC of a payload (byte 0, the CRC's own place, is not covered)."""
    return crc8_autosar(bytes(payload[1:]) + bytes((data_id,)))


class FrameError(ValueError):
    """A received frame that must not be used: `kind` is "dlc", "crc" or "unknown"."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


class Decoded(NamedTuple):
    name: str
    values: dict[str, float]  # payload signals; NaN where the frame says "not available"
    counter: int | None
    in_range: bool  # every value available and within its DBC [min|max] (raw codes reach past it)
