"""Encode and decode the bench/BCU frames through cantools from the one DBC, with AUTOSAR E2E profile 2.

Profile 2's CRC is CRC-8/AUTOSAR (poly 0x2F) over bytes 1.. and the counter's data ID, put in byte 0:
the layout cantools.autosar implements, with the CRC from fastcrc (compiled; cantools' crccheck loop
took 10 us a frame, 40 % of a lockstep cycle's CAN work). Tests hold the two equal.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import cantools
from cantools.database.can import Message
from fastcrc.crc8 import autosar as crc8_autosar

from hil.data import project_dir
from hil.errors import DbcError

DEFAULT_DBC = project_dir("dbc") / "hil_bench.dbc"
COUNTER_MODULO = 16


def profile2_crc(payload: bytes | bytearray, data_id: int) -> int:
    """E2E profile 2 CRC of a payload (byte 0, the CRC's own place, is not covered)."""
    return crc8_autosar(bytes(payload[1:]) + bytes((data_id,)))


class FrameError(ValueError):
    """A received frame that must not be used: `kind` is "dlc", "crc" or "unknown"."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class MessageSpec:
    """One DBC message, with what the codec derives from it once."""

    name: str
    frame_id: int
    length: int
    cycle_time_s: float  # GenMsgCycleTime
    message: Message
    crc_signal: str | None  # E2E profile 2 fields, by naming convention <message>_CRC / _Counter
    counter_signal: str | None
    data_ids: tuple[int, ...]  # one per counter value: (E2EDataID + k) mod 256
    payload: tuple[str, ...]  # the other signals, the ones callers set
    limits: Mapping[str, tuple[float, float]]  # DBC [min|max] of each payload signal
    sna: Mapping[str, float]  # physical value that means "signal not available", per signal

    @property
    def e2e(self) -> bool:
        return self.crc_signal is not None


class Decoded(NamedTuple):
    name: str
    values: dict[str, float]  # payload signals; NaN where the frame says "not available"
    counter: int | None
    in_range: bool  # every value available and within its DBC [min|max] (raw codes reach past it)


def _spec(message: Message) -> MessageSpec:
    names = [s.name for s in message.signals]
    crc, counter = f"{message.name}_CRC", f"{message.name}_Counter"
    e2e = crc in names and counter in names
    if e2e:
        sig_crc, sig_ctr = message.get_signal_by_name(crc), message.get_signal_by_name(counter)
        # profile 2 layout: CRC is byte 0, the counter the low nibble of byte 1
        if (sig_crc.start, sig_crc.length, sig_ctr.start, sig_ctr.length) != (0, 8, 8, 4):
            raise DbcError(f"{message.name}: E2E profile 2 needs {crc} at bits 0-7 and {counter} at 8-11")
    attrs = message.dbc.attributes if message.dbc is not None else {}
    base = int(attrs["E2EDataID"].value) if "E2EDataID" in attrs else 0
    if e2e and "E2EDataID" not in attrs:
        raise DbcError(f"{message.name}: E2E-protected message without an E2EDataID attribute")
    payload = tuple(n for n in names if not (e2e and n in (crc, counter)))
    limits = {}
    sna = {}
    for s in message.signals:
        if s.name in payload:
            lo = s.minimum if s.minimum is not None else -math.inf
            hi = s.maximum if s.maximum is not None else math.inf
            limits[s.name] = (lo, hi)
            for raw, label in (s.choices or {}).items():
                if str(label) == "SNA":
                    sna[s.name] = raw * s.scale + s.offset
    if message.cycle_time is None:
        raise DbcError(f"{message.name}: no GenMsgCycleTime in the DBC")
    return MessageSpec(
        message.name,
        message.frame_id,
        message.length,
        message.cycle_time / 1000.0,
        message,
        crc if e2e else None,
        counter if e2e else None,
        tuple((base + k) % 256 for k in range(COUNTER_MODULO)),
        payload,
        limits,
        sna,
    )


class Codec:
    """The DBC loaded once; messages cached by name and by frame id."""

    def __init__(self, dbc: str | Path = DEFAULT_DBC) -> None:
        self.path = Path(dbc)
        if not self.path.is_file():
            raise DbcError(f"{self.path}: no such DBC file")
        try:
            self.db = cantools.database.load_file(str(self.path))  # strict: overlapping signals are an error
        except (cantools.database.Error, UnicodeDecodeError) as e:
            raise DbcError(f"{self.path}: not a DBC file cantools can load: {e}") from None
        if not isinstance(self.db, cantools.database.can.Database):
            raise DbcError(f"{self.path}: not a CAN database (a diagnostics file?)")
        try:
            self._by_name = {m.name: _spec(m) for m in self.db.messages}
        except DbcError as e:
            raise DbcError(f"{self.path}: {e}") from None
        self._by_id = {s.frame_id: s for s in self._by_name.values()}
        baud = self.db.dbc.attributes.get("Baudrate") if self.db.dbc is not None else None
        self.bitrate = int(baud.value) if baud is not None else None

    @property
    def specs(self) -> tuple[MessageSpec, ...]:
        return tuple(self._by_name.values())

    def spec(self, name: str) -> MessageSpec:
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(
                f"{name!r} is not a message of {self.path.name} (known: {', '.join(self._by_name)})"
            ) from None

    def spec_by_id(self, frame_id: int) -> MessageSpec | None:
        return self._by_id.get(frame_id)

    def encode(self, name: str, values: Mapping[str, float], counter: int = 0) -> bytes:
        """Payload bytes of message `name`: every payload signal must be given; values outside the
        DBC range are clamped to it (never wrapped), NaN means "not available" where the DBC has an
        SNA value and is an error elsewhere. E2E messages get the counter and their CRC."""
        spec = self.spec(name)
        data: dict[str, float] = {}
        for sig in spec.payload:
            try:
                x = float(values[sig])
            except KeyError:
                raise ValueError(f"{name}: signal {sig} missing") from None
            if math.isnan(x):
                if sig not in spec.sna:
                    raise ValueError(f"{name}: {sig} is NaN and the DBC gives it no SNA value")
                data[sig] = spec.sna[sig]
                continue
            lo, hi = spec.limits[sig]
            data[sig] = lo if x < lo else (hi if x > hi else x)
        if spec.e2e:
            data[spec.counter_signal] = counter % COUNTER_MODULO  # type: ignore[index]
            data[spec.crc_signal] = 0  # type: ignore[index]
        # strict=False: the ranges are enforced above (2.5x faster than cantools' own checks)
        payload = spec.message.encode(data, strict=False)
        if spec.e2e:
            k = counter % COUNTER_MODULO
            payload = bytes((profile2_crc(payload, spec.data_ids[k]),)) + payload[1:]
        return payload

    def decode(self, frame_id: int, data: bytes | bytearray) -> Decoded:
        """Check length and E2E CRC, then decode; raises FrameError for a frame that must not be used."""
        spec = self._by_id.get(frame_id)
        if spec is None:
            raise FrameError("unknown", f"frame id 0x{frame_id:X} is not in {self.path.name}")
        if len(data) != spec.length:
            raise FrameError("dlc", f"{spec.name}: {len(data)} data bytes, the DBC says {spec.length}")
        counter = None
        if spec.e2e:
            counter = data[1] & 0x0F
            if data[0] != profile2_crc(data, spec.data_ids[counter]):
                raise FrameError("crc", f"{spec.name}: E2E CRC mismatch (counter {counter})")
        raw: Mapping[str, float] = spec.message.decode(bytes(data), decode_choices=False)  # type: ignore[assignment]
        values = {}
        in_range = True
        for sig in spec.payload:
            x = float(raw[sig])
            if sig in spec.sna and x == spec.sna[sig]:
                values[sig] = math.nan
                in_range = False
                continue
            values[sig] = x
            lo, hi = spec.limits[sig]
            if not lo <= x <= hi:
                in_range = False
        return Decoded(spec.name, values, counter, in_range)
