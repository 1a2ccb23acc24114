"""Encode and decode the bench/BCU frames from the one DBC, with AUTOSAR E2E profile 2.

cantools parses the DBC and is the reference codec (`Codec.reference_encode`, `reference_decode`); the
frames themselves go through a codec generated from it at load (hil/io/can/generated.py), which
tests/unit/io/can/test_generated_codec.py holds to the reference bit for bit.

Profile 2's CRC is CRC-8/AUTOSAR (poly 0x2F) over bytes 1.. and the counter's data ID, put in byte 0:
the layout cantools.autosar implements, with the CRC from fastcrc (compiled; cantools' crccheck loop
took 10 us a frame, 40 % of a lockstep cycle's CAN work). Tests hold the two equal.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cantools
from cantools.database.can import Message, Signal

from hil.data import project_dir
from hil.errors import PATH_CHARS, DbcError, excerpt, is_file, one_line
from hil.io.can import generated
from hil.io.can.frame import COUNTER_MODULO, Decoded, FrameError, profile2_crc

__all__ = [
    "COUNTER_MODULO",
    "Codec",
    "Decoded",
    "FrameError",
    "MessageSpec",
    "UnknownMessage",
    "load_database",
    "profile2_crc",
]

DEFAULT_DBC = project_dir("dbc") / "hil_bench.dbc"


class UnknownMessage(DbcError, KeyError):
    """A message the caller needs is not in the DBC (a KeyError too: callers that look a name up catch that)."""

    def __str__(self) -> str:  # KeyError's own would show the message in quotes, as a key
        return str(self.args[0])


CANTOOLS_MESSAGE_CHARS = 200  # cantools' description of what it refused, which may quote the file


def load_database(path: str | os.PathLike[str]) -> cantools.database.can.Database:
    """A CAN database file through cantools (strict: overlapping signals are an error). Whatever stops
    cantools is a DbcError naming the file, with the line and an escaped excerpt where it shows them."""
    where = one_line(path, PATH_CHARS)
    if not is_file(path):
        raise DbcError(f"{where}: no such DBC file")
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
        if b"\0" in head:  # cantools would quote it back, raw bytes and all
            raise DbcError(f"{where}: not a DBC file: binary (a NUL byte at byte {head.index(0)})")
        db = cantools.database.load_file(str(path))
    except OSError as e:
        raise DbcError(f"{where}: cannot read: {e.strerror}") from None
    except UnicodeDecodeError as e:  # cantools reads a .dbc as cp1252, anything else as UTF-8
        raise DbcError(f"{where}: not a DBC file: byte {e.start} is not text ({e.encoding})") from None
    except cantools.database.UnsupportedDatabaseFormatError as e:
        raise DbcError(f"{where}: not a DBC file cantools can load: {_why(e)}") from None
    if not isinstance(db, cantools.database.can.Database):
        raise DbcError(f"{where}: not a CAN database (a diagnostics file?)")
    return db


def _why(e: cantools.database.UnsupportedDatabaseFormatError) -> str:
    """What cantools found wrong, in one short line: its parser's line and column and an escaped excerpt
    of the text there (its own message quotes the rest of the file, raw bytes and all)."""
    found = [x for x in (e.e_dbc, e.e_arxml, e.e_kcd, e.e_sym, e.e_cdd) if x is not None]
    if not found:
        return "unknown format"
    first = found[0]
    line, column, text = (getattr(first, a, None) for a in ("line", "column", "text"))
    if isinstance(line, int) and isinstance(column, int) and isinstance(text, str):
        lines = text.split("\n")  # as the parser counts lines
        at = lines[line - 1][column - 1 :] if 0 < line <= len(lines) else ""
        return f"invalid syntax at line {line}, column {column}: {excerpt(at)}"
    return one_line(first, CANTOOLS_MESSAGE_CHARS)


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
    dbc: str = ""  # the file it is from, for errors

    @property
    def e2e(self) -> bool:
        return self.crc_signal is not None


def _integer_attribute(message: Message, name: str, lo: int, hi: int) -> int | None:
    """A message's (or else the database's) integer attribute, checked to lie in lo..hi."""
    attrs = message.dbc.attributes if message.dbc is not None else {}
    if name not in attrs:
        return None
    value = attrs[name].value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi or value != int(value):
        raise DbcError(f"{message.name}: {name} {excerpt(str(value))} is not a whole number in {lo}..{hi}")
    return int(value)


def _limits(message: Message, s: Signal) -> tuple[float, float]:
    """A payload signal's DBC [min|max], which encode() clamps to; it must lie within what the signal's
    bits hold, or a clamped value would still wrap (or overflow cantools). No range: the bits' range."""
    if s.is_float:
        lo_hi = (-math.inf, math.inf)
    else:
        raw = (-(2 ** (s.length - 1)), 2 ** (s.length - 1) - 1) if s.is_signed else (0, 2**s.length - 1)
        ends = sorted(r * s.scale + s.offset for r in raw)
        lo_hi = (ends[0], ends[1])
    if s.minimum is None and s.maximum is None:
        return lo_hi
    lo = s.minimum if s.minimum is not None else lo_hi[0]
    hi = s.maximum if s.maximum is not None else lo_hi[1]
    tolerance = abs(s.scale) * 1e-6  # the DBC's decimal range against the binary scale
    if not (lo_hi[0] - tolerance <= lo <= hi <= lo_hi[1] + tolerance):
        raise DbcError(
            f"{message.name}.{s.name}: its range [{lo:g}|{hi:g}] is not within what its {s.length} bits hold "
            f"({lo_hi[0]:g}..{lo_hi[1]:g})"
        )
    return lo, hi


def _spec(message: Message, dbc: str) -> MessageSpec:
    names = [s.name for s in message.signals]
    crc, counter = f"{message.name}_CRC", f"{message.name}_Counter"
    e2e = crc in names and counter in names
    if e2e:
        sig_crc, sig_ctr = message.get_signal_by_name(crc), message.get_signal_by_name(counter)
        # profile 2 layout: CRC is byte 0, the counter the low nibble of byte 1, both raw codes
        layout = (sig_crc.start, sig_crc.length, sig_ctr.start, sig_ctr.length)
        raw_codes = all(
            (x.scale, x.offset, x.is_signed, x.is_float, x.byte_order) == (1, 0, False, False, "little_endian")
            for x in (sig_crc, sig_ctr)
        )
        if layout != (0, 8, 8, 4) or not raw_codes:
            raise DbcError(
                f"{message.name}: E2E profile 2 needs {crc} at bits 0-7 and {counter} at 8-11, unsigned "
                "Intel raw codes (scale 1, offset 0)"
            )
    data_id = _integer_attribute(message, "E2EDataID", 0, 255)
    if e2e and data_id is None:
        raise DbcError(f"{message.name}: E2E-protected message without an E2EDataID attribute")
    base = data_id or 0
    payload = tuple(n for n in names if not (e2e and n in (crc, counter)))
    limits = {}
    sna = {}
    for s in message.signals:
        # raw = (physical - offset) / scale: a zero or infinite scale has no raw code for a value
        if not (math.isfinite(s.scale) and s.scale != 0.0 and math.isfinite(s.offset)):
            raise DbcError(f"{message.name}.{s.name}: scale {s.scale:g} and offset {s.offset:g} map no value")
        if s.name in payload:
            limits[s.name] = _limits(message, s)
            for raw, label in (s.choices or {}).items():
                if str(label) == "SNA":
                    sna[s.name] = raw * s.scale + s.offset
    cycle_ms = message.cycle_time
    if cycle_ms is None:
        raise DbcError(f"{message.name}: no GenMsgCycleTime in the DBC")
    # cantools gives 0 as None; a negative or a text one would make a period of it (or divide by it)
    if isinstance(cycle_ms, bool) or not isinstance(cycle_ms, (int, float)) or not 0 < cycle_ms < math.inf:
        raise DbcError(f"{message.name}: GenMsgCycleTime {excerpt(str(cycle_ms))} is not a time in ms")
    return MessageSpec(
        message.name,
        message.frame_id,
        message.length,
        cycle_ms / 1000.0,
        message,
        crc if e2e else None,
        counter if e2e else None,
        tuple((base + k) % 256 for k in range(COUNTER_MODULO)),
        payload,
        limits,
        sna,
        dbc,
    )


def _reference_encode(spec: MessageSpec, values: Mapping[str, float], counter: int) -> bytes:
    """Codec.encode through cantools: the reference the generated encoder is held to."""
    name = spec.name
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


def _reference_decode(spec: MessageSpec, data: bytes | bytearray) -> Decoded:
    """Codec.decode of a frame of `spec` through cantools: the reference the generated decoder is held to."""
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


class Codec:
    """The DBC loaded once; messages cached by name and by frame id, each with its generated encoder and
    decoder (hil/io/can/generated.py; cantools' where the generator does not cover the message)."""

    def __init__(self, dbc: str | Path = DEFAULT_DBC) -> None:
        self.path = Path(dbc)
        self.db = load_database(self.path)
        where = one_line(self.path, PATH_CHARS)
        try:
            self._by_name = {m.name: _spec(m, where) for m in self.db.messages}
        except DbcError as e:
            raise DbcError(f"{where}: {e}") from None
        self._by_id = {s.frame_id: s for s in self._by_name.values()}
        if len(self._by_id) < len(self._by_name):  # frames are told apart by their id alone
            twice = sorted({s.frame_id for s in self._by_name.values() if self._by_id[s.frame_id] is not s})
            raise DbcError(f"{where}: two messages with frame id 0x{twice[0]:X}")
        baud = self.db.dbc.attributes.get("Baudrate") if self.db.dbc is not None else None
        value = baud.value if baud is not None else None
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or not 0 < value <= 10**7):
            raise DbcError(f"{where}: Baudrate {excerpt(str(value))} is not a bit rate (a whole number of bit/s)")
        self.bitrate = value
        self._encoders = {name: self.encoder(name) for name in self._by_name}
        self._decoders = {s.frame_id: self.decoder(s.name) for s in self._by_name.values()}

    @property
    def specs(self) -> tuple[MessageSpec, ...]:
        return tuple(self._by_name.values())

    def spec(self, name: str) -> MessageSpec:
        try:
            return self._by_name[name]
        except KeyError:
            known = ", ".join(list(self._by_name)[:12]) + (", ..." if len(self._by_name) > 12 else "")
            raise UnknownMessage(
                f"{one_line(self.path, PATH_CHARS)}: no message {excerpt(name)} (it has: {known or 'none'})"
            ) from None

    def spec_by_id(self, frame_id: int) -> MessageSpec | None:
        return self._by_id.get(frame_id)

    def encode(self, name: str, values: Mapping[str, float], counter: int = 0) -> bytes:
        """Payload bytes of message `name`: every payload signal must be given; values outside the
        DBC range are clamped to it (never wrapped), NaN means "not available" where the DBC has an
        SNA value and is an error elsewhere. E2E messages get the counter and their CRC."""
        encode = self._encoders.get(name)
        if encode is None:
            self.spec(name)  # raises UnknownMessage
        return encode(values, counter)  # type: ignore[misc]

    def decode(self, frame_id: int, data: bytes | bytearray) -> Decoded:
        """Check length and E2E CRC, then decode; raises FrameError for a frame that must not be used."""
        decode = self._decoders.get(frame_id)
        if decode is None:
            raise FrameError("unknown", f"frame id 0x{frame_id:X} is not in {self.path.name}")
        return decode(data)

    def reference_encode(self, name: str, values: Mapping[str, float], counter: int = 0) -> bytes:
        """encode() through cantools, the reference (tests and scripts/bench_codec.py compare the two)."""
        return _reference_encode(self.spec(name), values, counter)

    def reference_decode(self, frame_id: int, data: bytes | bytearray) -> Decoded:
        """decode() through cantools, the reference."""
        spec = self._by_id.get(frame_id)
        if spec is None:
            raise FrameError("unknown", f"frame id 0x{frame_id:X} is not in {self.path.name}")
        return _reference_decode(spec, data)

    def encoder(self, name: str, inputs: generated.Inputs | None = None) -> generated.Encoder:
        """A compiled encoder of message `name`: `encoder(values, counter)` is encode(name, values, counter)
        for values keyed by signal name; with `inputs`, each payload signal's value is read under its
        key there and converted by its function first (the signal map's fields: no dict in between).
        Whatever it cannot encode as it is goes to the reference, which raises or encodes as before."""
        spec = self.spec(name)

        def reference(values: Mapping[str, Any], counter: int) -> bytes:
            if inputs is not None:  # the fields as the signal map converts them, then the reference
                values = {
                    sig: values[key] if convert is None else convert(values[key])
                    for sig, (key, convert) in inputs.items()
                }
            return _reference_encode(spec, values, counter)

        return generated.encoder(spec, reference, inputs) if generated.supported(spec) else reference

    def decoder(self, name: str) -> generated.Decoder:
        """The compiled decoder of message `name`: `decoder(data)` is decode(its frame id, data)."""
        spec = self.spec(name)

        def reference(data: bytes | bytearray) -> Decoded:
            return _reference_decode(spec, data)

        return generated.decoder(spec, reference) if generated.supported(spec) else reference
