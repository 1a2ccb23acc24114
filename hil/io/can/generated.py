"""The codec generated from the DBC at load: per message, the Python source of one encode and one decode
function, compiled once with compile(); and the signal map's compiled field mappings (mapping(),
reader(), an encoder that takes the fields straight into the frame).

cantools stays the parser and the reference (codec.py): these functions do what its encode and decode
do, bit for bit (tests/unit/io/can/test_generated_codec.py holds them to it on every message, E2E
included), without its per-frame work, which was most of a lockstep cycle's CAN time: the generic
signal loop, the conversion objects' method calls and bitstruct's two packings per frame. Here each
signal is a few inlined operations with its DBC constants as literals. A frame of Intel integer signals
is a few struct words (the bytes its signals span, packed and unpacked in one call, small ints to
shift and mask); one with a Motorola or a float signal is one large int (`int.from_bytes`, shifts,
`int.to_bytes`). The E2E profile 2 CRC is fastcrc's over bytes 1.., with the counter's data ID folded
in after it by a table.

Whatever the generated encoder cannot take as it is (a missing signal, NaN without an SNA value, a
value that is not a number, a raw code outside its bits) it hands to the reference, which raises (or
encodes) exactly as before. A message the generator does not cover (multiplexed, a container, a float
signal that is not 32 or 64 bits, a conversion cantools adds later) keeps the reference functions.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, cast

from cantools.database.conversion import (
    BaseConversion,
    IdentityConversion,
    LinearConversion,
    LinearIntegerConversion,
    NamedSignalConversion,
)

from hil.io.can.frame import COUNTER_MODULO, Decoded, FrameError, crc8_autosar

if TYPE_CHECKING:
    from cantools.database.can import Message, Signal

__all__ = [
    "Decoder",
    "Encoder",
    "Inputs",
    "MessageSpec",
    "decoder",
    "encoder",
    "inline",
    "mapping",
    "reader",
    "supported",
]


class MessageSpec(Protocol):
    """What the generator reads of a hil.io.can.codec.MessageSpec (named here: codec imports this module)."""

    @property
    def name(self) -> str: ...
    @property
    def length(self) -> int: ...
    @property
    def message(self) -> Message: ...
    @property
    def counter_signal(self) -> str | None: ...
    @property
    def data_ids(self) -> tuple[int, ...]: ...
    @property
    def payload(self) -> tuple[str, ...]: ...
    @property
    def limits(self) -> Mapping[str, tuple[float, float]]: ...
    @property
    def sna(self) -> Mapping[str, float]: ...
    @property
    def e2e(self) -> bool: ...


Encoder = Callable[[Mapping[str, Any], int], bytes]  # (values, alive counter) -> payload
Decoder = Callable[[bytes | bytearray], Decoded]
# per payload signal: the key its value is read under, and the conversion applied to it first (None: none)
Inputs = Mapping[str, tuple[str, Callable[[Any], float] | None]]

# the builtins the functions call, among their globals: found at the first look-up, not the second
_BUILTINS = {"round": round, "float": float, "len": len, "int": int}
_RETRY = "(KeyError, TypeError, ValueError, OverflowError)"  # what the reference is asked to raise (or do)


def _f32_bits(x: float) -> int:
    """The IEEE single bits of x as bitstruct packs them: a C cast (too large: infinity)."""
    try:
        return int.from_bytes(struct.pack(">f", x), "big")
    except OverflowError:
        return int.from_bytes(struct.pack(">f", math.copysign(math.inf, x)), "big")


def _f64_bits(x: float) -> int:
    return int.from_bytes(struct.pack(">d", x), "big")


def _f32(bits: int) -> float:
    return float(struct.unpack(">f", bits.to_bytes(4, "big"))[0])


def _f64(bits: int) -> float:
    return float(struct.unpack(">d", bits.to_bytes(8, "big"))[0])


@dataclass(frozen=True)
class _Bits:
    """One signal's place in the frame and its scaling, as cantools packs it."""

    name: str
    shift: int  # of its lowest bit in the frame read as one integer: little-endian order (Intel), else big
    big: bool  # a Motorola (big-endian) signal
    length: int
    signed: bool
    is_float: bool
    kind: str  # the conversion cantools applies: "identity", "integer" (whole scale and offset) or "linear"
    scale: float
    offset: float
    conversion: BaseConversion  # cantools' own, for the raw codes worked out at build time


def _numeric(sig: Signal) -> BaseConversion | None:
    """The conversion cantools applies to a number for this signal (a value table's signal converts its
    numbers with the plain conversion of its scale and offset); None: one the generator does not know."""
    c = sig.conversion
    if isinstance(c, NamedSignalConversion):
        c = BaseConversion.factory(scale=c.scale, offset=c.offset, choices=None, is_float=c.is_float)
    return c if isinstance(c, (IdentityConversion, LinearIntegerConversion, LinearConversion)) else None


def _bits(sig: Signal, length: int) -> _Bits | None:
    c = _numeric(sig)
    if c is None or (sig.is_float and sig.length not in (32, 64)):
        return None
    kind = (
        "identity"
        if isinstance(c, IdentityConversion)
        else "integer"
        if isinstance(c, LinearIntegerConversion)
        else "linear"
    )
    big = sig.byte_order == "big_endian"
    if big:  # the bit numbering of cantools.database.utils.start_bit: 0 is byte 0's most significant
        network = 8 * (sig.start // 8) + (7 - sig.start % 8)
        shift = 8 * length - network - sig.length
    else:
        shift = sig.start
    return _Bits(sig.name, shift, big, sig.length, sig.is_signed, sig.is_float, kind, c.scale, c.offset, c)


def supported(spec: MessageSpec) -> bool:
    """Whether the generator covers the message (else the codec keeps cantools for it)."""
    m = spec.message
    if m.is_container or m.is_multiplexed():
        return False
    return all(_bits(s, spec.length) is not None for s in m.signals)


class _Source:
    """A function's source under construction, with the constants it names."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.names: dict[str, Any] = {}

    def add(self, line: str, indent: int = 1) -> None:
        self.lines.append("    " * indent + line)

    def const(self, prefix: str, value: Any) -> str:
        """A number as a literal where Python reads it back exactly (every finite float's repr does);
        anything else by a name in the function's globals."""
        if type(value) is int or (type(value) is float and math.isfinite(value)):
            return f"({value!r})"
        name = f"{prefix}{len(self.names)}"
        self.names[name] = value
        return name

    def compared(self, prefix: str, value: Any) -> str:
        """A number a float is compared with: a whole one as the float it equals exactly, where one does
        (the same comparison, and CPython's float-to-float one is a fraction of its float-to-int one)."""
        if type(value) is int and float(value) == value:
            return self.const(prefix, float(value))
        return self.const(prefix, value)

    def compile(self, name: str, where: str) -> Callable[..., Any]:
        code = "\n".join(self.lines) + "\n"
        namespace = dict(self.names)
        exec(compile(code, f"<hil.io.can.generated {where}>", "exec"), namespace)
        fn = namespace[name]
        fn.source = code  # for a reader of a failing test
        return fn


def _raw_expr(b: _Bits, src: _Source, x: str) -> str:
    """cantools' numeric_scaled_to_raw of `x` (the conversion's own arithmetic, step for step)."""
    if b.kind == "identity":
        return x if b.is_float else f"round({x})"
    sc, of = src.const("SC", b.scale), src.const("OF", b.offset)
    if b.kind == "integer":  # LinearIntegerConversion: divmod first, to lose no precision
        return f"_int_raw({x}, {sc}, {of})"
    # x - (+0) is x to the bit (-0.0 too): the subtraction of a zero offset is left out
    raw = f"({x} / {sc})" if _plus_zero(b.offset) else f"(({x} - {of}) / {sc})"
    return raw if b.is_float else f"round({raw})"


def _plus_zero(x: float) -> bool:
    return x == 0 and math.copysign(1.0, x) > 0


def _int_raw(x: float, scale: int, offset: int) -> int:
    """LinearIntegerConversion.numeric_scaled_to_raw."""
    raw = x - offset
    quotient, remainder = divmod(raw, scale)
    return round(quotient if remainder == 0 else raw / scale)


def _code_range(b: _Bits) -> tuple[int, int]:
    n = b.length
    return (-(1 << (n - 1)), (1 << (n - 1)) - 1) if b.signed else (0, (1 << n) - 1)


def _fits(b: _Bits, physical: float) -> bool:
    """Whether cantools puts `physical` into the signal's bits without overflow (checked at build time,
    so that a value within the DBC range needs no check per frame)."""
    if b.is_float:
        return True
    try:
        raw = b.conversion.numeric_scaled_to_raw(physical)
    except (ValueError, OverflowError, ZeroDivisionError):
        return False
    lo, hi = _code_range(b)
    return isinstance(raw, int) and lo <= raw <= hi


_UNIT_FORMATS = {1: "B", 2: "H", 4: "I", 8: "Q"}
# crc(M + bytes((d,))) == _CRC_OF_BYTE[crc(M) ^ d] for CRC-8/AUTOSAR (its init and xorout are both 0xFF):
# the data ID is folded in after the CRC of the frame's own bytes, without a buffer holding both
_CRC_OF_BYTE = tuple(crc8_autosar(bytes((v,))) for v in range(256))
_BYTE = tuple(bytes((v,)) for v in range(256))


def _units(spec: MessageSpec, layout: Mapping[str, _Bits | None]) -> tuple[tuple[int, int], ...] | None:
    """The frame as struct units (first byte, size in bytes): the bytes a signal spans joined, each run
    cut into 8-, 4-, 2- and 1-byte words; encoding and decoding then work on those words, small ints,
    instead of the whole frame as one large int (the E2E CRC's byte 0 a unit of its own). None: a
    Motorola or float signal, which the large-int layout takes."""
    bits = list(layout.values())
    if spec.length == 0 or any(b is None or b.big or b.is_float for b in bits):
        return None  # (an empty frame has no word to unpack: the large int, 0, takes it too)
    joined = [False] * spec.length  # joined[i]: bytes i and i + 1 hold one signal between them
    for b in bits:
        assert b is not None
        for i in range(b.shift // 8, (b.shift + b.length - 1) // 8):
            joined[i] = True
    if spec.e2e and joined[0]:
        return None
    units: list[tuple[int, int]] = []
    start = 0
    for i in range(spec.length):
        if i + 1 < spec.length and joined[i]:
            continue
        run = i + 1 - start  # bytes start..i
        while run:
            size = next(z for z in (8, 4, 2, 1) if z <= run)
            units.append((start, size))
            start, run = start + size, run - size
    return tuple(units)


def _pieces(b: _Bits, units: tuple[tuple[int, int], ...]) -> list[tuple[int, int, int, int]]:
    """Where a signal's bits are: (unit, bit offset in the unit, bits, bit offset in the signal) per unit."""
    out = []
    lo, hi = b.shift, b.shift + b.length
    for j, (first, size) in enumerate(units):
        u0, u1 = 8 * first, 8 * (first + size)
        a, z = max(lo, u0), min(hi, u1)
        if a < z:
            out.append((j, a - u0, z - a, a - lo))
    return out


def _unit_reads(b: _Bits, units: tuple[tuple[int, int], ...]) -> str:
    """The signal's raw code (unsigned) out of the unit words u0, u1, ..."""
    parts = []
    for j, off, n, at in _pieces(b, units):
        part = f"u{j} >> {off}" if off else f"u{j}"
        if off + n < 8 * units[j][1]:  # bits above it in the unit
            part = f"({part}) & {(1 << n) - 1}"
        parts.append(f"({part}) << {at}" if at else part)
    return " | ".join(f"({x})" for x in parts) if len(parts) > 1 else parts[0]


def _unit_writes(b: _Bits, units: tuple[tuple[int, int], ...], r: str, words: list[list[str]]) -> None:
    """Add the signal's raw code `r` (unsigned, within its bits) to the words it goes into."""
    for j, off, n, at in _pieces(b, units):
        part = f"{r} >> {at}" if at else r
        if at + n < b.length:  # bits of the code above this piece
            part = f"({part}) & {(1 << n) - 1}"
        words[j].append(f"({part}) << {off}" if off else part)


_INLINE: dict[Callable[[Any], Any], str] = {}  # conversions written out where they are used (inline())


def inline(convert: Callable[[Any], Any], expression: str) -> None:
    """Have the compiled mappings and readers write `convert` out as `expression` ("{x}": its argument,
    read once), which must compute exactly what it does, instead of calling it."""
    _INLINE[convert] = expression


def _converted(src: _Source, convert: Callable[[Any], Any], x: str) -> str:
    expression = _INLINE.get(convert)
    return expression.format(x=x) if expression is not None else f"{src.const('CV', convert)}({x})"


def encoder(spec: MessageSpec, fallback: Encoder, inputs: Inputs | None = None) -> Encoder:
    """The message's encoder: values (each payload signal's, under its `inputs` key and converted by its
    `inputs` conversion: default, the signal's own name as it is) and the alive counter to the payload of
    Codec.encode: clamped to the DBC range, NaN as the SNA code, E2E counter and CRC. Anything it cannot
    encode as it is goes to `fallback` (the reference, with the same arguments)."""
    m = spec.message
    layout = {s.name: _bits(s, spec.length) for s in m.signals}
    src = _Source()
    src.names.update(FALLBACK=fallback, _int_raw=_int_raw, _f32_bits=_f32_bits, _f64_bits=_f64_bits)
    src.names.update(_BUILTINS)
    src.add("def encode(values, counter):", 0)
    src.add("try:")
    units = _units(spec, layout)
    words: list[list[str]] = [[] for _ in units or ()]  # per unit word: what is or'ed into it
    little: list[str] = []  # no units: the frame as one large int, Intel signals ...
    big: list[str] = []  # ... and Motorola ones
    for i, sig in enumerate(spec.payload):
        b = layout[sig]
        assert b is not None  # supported() was asked first
        key, convert = inputs[sig] if inputs is not None else (sig, None)
        read = f"values[{key!r}]"
        if convert is not None:
            read = _converted(src, convert, read)
        src.add(f"x = float({read})", 2)
        lo, hi = spec.limits[sig]
        lo_s, hi_s = src.const("LO", lo), src.const("HI", hi)  # what the reference puts in: the DBC's own
        lo_c, hi_c = src.compared("LO", lo), src.compared("HI", hi)
        clamped = f"r{i} = {_raw_expr(b, src, f'({lo_s} if x < {lo_c} else ({hi_s} if x > {hi_c} else x))')}"
        if sig in spec.sna:  # NaN: "not available", the SNA code (not clamped)
            src.add("if x != x:", 2)
            src.add(f"r{i} = {src.const('SNA', b.conversion.numeric_scaled_to_raw(spec.sna[sig]))}", 3)
            src.add("else:", 2)
            src.add(clamped, 3)
            checked = _fits(b, spec.sna[sig])
        else:
            if b.is_float:  # NaN is the reference's error (a whole-number code's round() of it raises)
                src.add("if x != x:", 2)
                src.add("return FALLBACK(values, counter)", 3)
            src.add(clamped, 2)
            checked = True
        if b.kind == "integer" or not (checked and _fits(b, lo) and _fits(b, hi)):
            code_lo, code_hi = _code_range(b)  # bitstruct would overflow: the reference says how
            src.add(f"if not {code_lo} <= r{i} <= {code_hi}:", 2)
            src.add("return FALLBACK(values, counter)", 3)
        if b.is_float:
            field = f"_f{b.length}_bits(r{i})"
        elif b.signed:
            field = f"(r{i} & {(1 << b.length) - 1})"
        else:
            field = f"r{i}"
        if units is not None:
            _unit_writes(b, units, field, words)
        else:
            (big if b.big else little).append(f"{field} << {b.shift}" if b.shift else field)
    if spec.e2e:
        src.add(f"k = counter % {COUNTER_MODULO}", 2)
        ctr = layout[spec.counter_signal]  # type: ignore[index]
        assert ctr is not None
        if units is not None:
            _unit_writes(ctr, units, "k", words)
        else:
            little.append(f"k << {ctr.shift}")
    if units is None:
        src.add(f"n = {' | '.join(little) or '0'}", 2)
        if big:
            src.add(f"n |= int.from_bytes(({' | '.join(big)}).to_bytes({spec.length}, 'big'), 'little')", 2)
    src.add(f"except {_RETRY}:")
    src.add("return FALLBACK(values, counter)", 2)
    src.names.update(CRC=crc8_autosar, CRC_OF_BYTE=_CRC_OF_BYTE, BYTE=_BYTE, DID=spec.data_ids)
    if units is not None:
        values = [" | ".join(w) if w else "0" for w in words]
        if spec.e2e:  # byte 0, the CRC, is unit 0: the rest packed, their CRC with the data ID put before
            src.names["PACK"] = struct.Struct("<" + "".join(_UNIT_FORMATS[z] for _, z in units[1:])).pack
            src.add(f"t = PACK({', '.join(values[1:])})")
            src.add("return BYTE[CRC_OF_BYTE[CRC(t) ^ DID[k]]] + t")
        else:
            src.names["PACK"] = struct.Struct("<" + "".join(_UNIT_FORMATS[z] for _, z in units)).pack
            src.add(f"return PACK({', '.join(values)})")
    elif spec.e2e:
        # profile 2: the CRC over bytes 1.. and the counter's data ID, into byte 0
        src.names["DID_HIGH"] = tuple(d << 8 * (spec.length - 1) for d in spec.data_ids)
        src.add(f"n |= CRC(((n >> 8) | DID_HIGH[k]).to_bytes({spec.length}, 'little'))")
        src.add(f"return n.to_bytes({spec.length}, 'little')")
    else:
        src.add(f"return n.to_bytes({spec.length}, 'little')")
    return src.compile("encode", f"{spec.name} encode")


def _always_in_range(b: _Bits, lo: float, hi: float) -> bool:
    """Whether every raw code of the signal's bits decodes within [lo, hi]: its physical value is
    monotonic in the code, so its two extreme codes decide (floats: never)."""
    if b.is_float:
        return False
    ends = [float(cast(float, b.conversion.raw_to_scaled(r, False))) for r in _code_range(b)]  # a number: no table
    return all(lo <= x <= hi for x in ends)


def decoder(spec: MessageSpec, reference: Decoder) -> Decoder:
    """The message's decoder: Codec.decode for a frame of this message (length and E2E CRC checked,
    FrameError raised as there), payload values as floats, NaN for the SNA code, in_range. Data that is
    not a buffer goes to `reference`."""
    m = spec.message
    layout = {s.name: _bits(s, spec.length) for s in m.signals}
    src = _Source()
    src.names.update(NAME=spec.name, FrameError=FrameError, Decoded=Decoded, NEW=tuple.__new__, NAN=math.nan)
    src.names.update(_f32=_f32, _f64=_f64)
    src.names.update(_BUILTINS)
    length = spec.length
    dlc_error = f"raise FrameError('dlc', f'{{NAME}}: {{len(data)}} data bytes, the DBC says {length}') from None"
    src.add("def decode(data):", 0)
    units = _units(spec, layout)
    src.names.update(CRC=crc8_autosar, CRC_OF_BYTE=_CRC_OF_BYTE, DID=spec.data_ids, REFERENCE=reference)
    if units is not None:
        src.names.update(UNPACK=struct.Struct("<" + "".join(_UNIT_FORMATS[z] for _, z in units)).unpack)
        src.names.update(StructError=struct.error)
        src.add("try:")  # struct takes exactly the DBC's length: its refusal is the length check
        src.add(f"{', '.join(f'u{j}' for j in range(len(units)))}, = UNPACK(data)", 2)
        src.add("except StructError:")
        src.add(dlc_error, 2)
        src.add("except TypeError:")  # not a buffer (a list of ints): the reference takes that
        src.add("return REFERENCE(data)", 2)
    else:
        src.add(f"if len(data) != {length}:")
        src.add(dlc_error, 2)
        src.add("n = int.from_bytes(data, 'little')")
    if spec.e2e:
        ctr = layout[spec.counter_signal]  # type: ignore[index]
        assert ctr is not None
        if units is not None:  # byte 0 is u0
            src.add(f"k = {_unit_reads(ctr, units)}")
            src.add("if u0 != CRC_OF_BYTE[CRC(data[1:]) ^ DID[k]]:")
        else:
            src.names["DID_HIGH"] = tuple(d << 8 * (length - 1) for d in spec.data_ids)
            src.add(f"k = (n >> {ctr.shift}) & {(1 << ctr.length) - 1}")
            src.add(f"if n & 255 != CRC(((n >> 8) | DID_HIGH[k]).to_bytes({length}, 'little')):")
        src.add("raise FrameError('crc', f'{NAME}: E2E CRC mismatch (counter {k})')", 2)
    else:
        src.add("k = None")
    if any(layout[s] is not None and layout[s].big for s in spec.payload):  # type: ignore[union-attr]
        src.add("nb = int.from_bytes(data, 'big')")
    src.add("ok = True")
    out = []
    for i, sig in enumerate(spec.payload):
        b = layout[sig]
        assert b is not None
        if units is not None:
            r = f"({_unit_reads(b, units)})"
        else:
            whole = "nb" if b.big else "n"
            r = f"(({whole} >> {b.shift}) & {(1 << b.length) - 1})" if b.shift else f"({whole} & {(1 << b.length) - 1})"
        if b.is_float:
            src.add(f"r = _f{b.length}({r})")
            r = "r"
        elif b.signed:
            half = 1 << (b.length - 1)
            src.add(f"r = ({r} ^ {half}) - {half}")  # two's complement
            r = "r"
        if b.kind == "identity":  # float(r) of an int code; r * 1.0 is that (the same rounding), without a call
            src.add(f"x{i} = {r}" if b.is_float else f"x{i} = {r} * 1.0")
        else:  # the conversion's raw_to_scaled, in its own types (whole numbers stay whole until float())
            scaled = f"{r} * {src.const('SC', b.scale)}"
            # + (+0) changes only a -0.0, which an unsigned code times a positive scale never is
            if not (_plus_zero(b.offset) and (b.kind == "integer" or (not b.signed and b.scale > 0))):
                scaled += f" + {src.const('OF', b.offset)}"
            # a float scale makes a float of it already; a whole number's float() is its * 1.0
            src.add(f"x{i} = {scaled}" if type(b.scale) is float else f"x{i} = ({scaled}) * 1.0")
        lo, hi = spec.limits[sig]
        in_range = f"{src.compared('LO', lo)} <= x{i} <= {src.compared('HI', hi)}"
        if sig in spec.sna:
            src.add(f"if x{i} == {src.compared('SNA', spec.sna[sig])}:")
            src.add(f"x{i} = NAN", 2)
            src.add("ok = False", 2)
            src.add(f"elif not {in_range}:")
            src.add("ok = False", 2)
        elif not _always_in_range(b, lo, hi):  # a flag's or a counter's codes are all in range: no check
            src.add(f"if not {in_range}:")
            src.add("ok = False", 2)
        out.append(f"{sig!r}: x{i}")
    # Decoded(...) is a call of its Python-level __new__, which does this
    src.add(f"return NEW(Decoded, (NAME, {{{', '.join(out)}}}, k, ok))")
    return src.compile("decode", f"{spec.name} decode")


def mapping(
    items: tuple[tuple[str, str, Callable[[Any], Any] | None], ...], keep_nan: bool, where: str
) -> Callable[[Mapping[str, Any]], dict[str, Any]]:
    """A compiled `{out: convert(values[key]), ...}` for (key, out, convert) items, in their order (None:
    no conversion); with keep_nan, a NaN value passes unconverted. The signal map's to_wire and from_wire."""
    src = _Source()
    src.names.update(_BUILTINS)
    src.add("def mapping(values):", 0)
    out = []
    for key, name, convert in items:
        if convert is None:
            out.append(f"{name!r}: values[{key!r}]")
        elif keep_nan:  # read in the items' order, as a loop would (the first missing key is the one raised)
            out.append(f"{name!r}: x if (x := values[{key!r}]) != x else {_converted(src, convert, 'x')}")
        else:
            out.append(f"{name!r}: {_converted(src, convert, f'values[{key!r}]')}")
    src.add(f"return {{{', '.join(out)}}}")
    return src.compile("mapping", where)


def reader(
    items: tuple[tuple[str, str, Callable[[Any], Any] | None], ...], latest: Mapping[str, Decoded], where: str
) -> Callable[[], tuple[Any, ...] | None]:
    """A compiled `read()`: for (message, signal, convert) items, the signals' values in the newest frames
    of `latest` (a dict read at every call, never copied), each converted (NaN passes unconverted), as one
    tuple; None while a message has no frame there."""
    src = _Source()
    src.names.update(_BUILTINS)
    src.names["LATEST"] = latest
    messages = list(dict.fromkeys(m for m, _, _ in items))
    src.add("def read():", 0)
    for j, m in enumerate(messages):
        src.add(f"d{j} = LATEST.get({m!r})")
    src.add(f"if {' or '.join(f'd{j} is None' for j in range(len(messages)))}:")
    src.add("return None", 2)
    for j in range(len(messages)):
        src.add(f"v{j} = d{j}[1]")  # Decoded.values
    out = []
    for m, signal, convert in items:
        v = f"v{messages.index(m)}[{signal!r}]"
        out.append(v if convert is None else f"x if (x := {v}) != x else {_converted(src, convert, 'x')}")
    src.add(f"return ({', '.join(out)},)")
    return src.compile("read", where)
