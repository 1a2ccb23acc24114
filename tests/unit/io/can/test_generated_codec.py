"""The codec generated from the DBC at load (hil/io/can/generated.py) against cantools, the reference: bit
for bit on every message of dbc/*.dbc and of a test DBC with what the project's lacks (big-endian,
signed, float, whole-number scaling, no E2E), E2E counter and CRC included, encode and decode both ways."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import pytest
from cantools.autosar import compute_profile2_crc
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from hil.io.can.codec import DEFAULT_DBC, Codec, FrameError, MessageSpec
from hil.io.can.signals import SignalMap

# Motorola and signed signals, IEEE floats, an integer scale with an offset (cantools' LinearIntegerConversion),
# a value table on a scaled signal, a negative scale, and a message without E2E: none of them in the
# project's DBC
EXOTIC_DBC = """VERSION ""

NS_ :
    BA_DEF_
    BA_
    VAL_
    BA_DEF_DEF_

BS_:

BU_: A B

BO_ 256 Mixed: 8 A
 SG_ Mixed_CRC : 0|8@1+ (1,0) [0|255] "" B
 SG_ Mixed_Counter : 8|4@1+ (1,0) [0|15] "" B
 SG_ Flag : 12|1@1+ (1,0) [0|1] "" B
 SG_ SignedIntel : 13|11@1- (0.5,-3) [-500|500] "" B
 SG_ BigUnsigned : 31|12@0+ (0.1,0) [0|400] "" B
 SG_ BigSigned : 35|10@0- (1,0) [-512|511] "" B
 SG_ WholeScale : 48|8@1+ (2,-100) [-100|410] "" B
 SG_ Tiny : 56|3@1- (1,0) [-4|3] "" B
 SG_ Table : 59|5@1+ (0.25,1) [1|8.75] "" B

BO_ 257 Floats: 8 A
 SG_ F32 : 0|32@1- (1,0) [-1000|1000] "" B
 SG_ F32Big : 39|32@0- (0.5,2) [-1e30|1e30] "" B

BO_ 258 Double: 8 A
 SG_ F64 : 0|64@1- (1,0) [0|0] "" B

BO_ 259 Plain: 5 A
 SG_ Speed : 0|16@1+ (0.01,0) [0|300] "km/h" B
 SG_ Level : 16|8@1- (1,10) [-100|120] "" B
 SG_ Falling : 24|4@1+ (-0.5,0) [-7.5|0] "" B
 SG_ SignedHalf : 28|12@1- (0.5,0) [-1024|1023.5] "" B

BO_ 260 Empty: 0 A

BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;
BA_DEF_ BO_ "E2EDataID" INT 0 255;
BA_DEF_DEF_ "GenMsgCycleTime" 0;
BA_DEF_DEF_ "E2EDataID" 0;
BA_ "GenMsgCycleTime" BO_ 260 50;
BA_ "GenMsgCycleTime" BO_ 256 10;
BA_ "GenMsgCycleTime" BO_ 257 20;
BA_ "GenMsgCycleTime" BO_ 258 20;
BA_ "GenMsgCycleTime" BO_ 259 100;
BA_ "E2EDataID" BO_ 256 200;

SIG_VALTYPE_ 257 F32 : 1;
SIG_VALTYPE_ 257 F32Big : 1;
SIG_VALTYPE_ 258 F64 : 2;

VAL_ 256 Table 31 "SNA" 0 "Low" ;
VAL_ 259 Speed 65535 "SNA" ;
"""

DBCS = sorted(DEFAULT_DBC.parent.glob("*.dbc"))
CODECS = {p.name: Codec(p) for p in DBCS}
SPECS = [(name, spec.name) for name, c in CODECS.items() for spec in c.specs]
CHECKS = settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="module")
def exotic(tmp_path_factory: pytest.TempPathFactory) -> Codec:
    path = Path(tmp_path_factory.mktemp("dbc")) / "exotic.dbc"
    path.write_text(EXOTIC_DBC)
    return Codec(path)


def _same(a: object, b: object) -> bool:
    """Equal, floats bit for bit (NaN is NaN, -0.0 is not 0.0)."""
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or struct.pack(">d", a) == struct.pack(">d", b)
    return type(a) is type(b) and a == b


def _outcome(call):  # type: ignore[no-untyped-def]
    """What a call returns, or the exception it raises (type, message, FrameError's kind)."""
    try:
        return ("ok", call())
    except (ValueError, TypeError, KeyError, OverflowError) as e:
        return ("raised", type(e), str(e), getattr(e, "kind", None))


def _assert_same_decoded(got: object, want: object) -> None:
    assert got[0] == want[0], (got, want)  # type: ignore[index]
    if got[0] != "ok":  # type: ignore[index]
        assert got == want
        return
    g, w = got[1], want[1]  # type: ignore[index]
    assert (g.name, g.counter, g.in_range) == (w.name, w.counter, w.in_range), (g, w)
    assert list(g.values) == list(w.values)
    for sig in w.values:
        assert _same(g.values[sig], w.values[sig]), (sig, g.values[sig], w.values[sig])


def _value(spec: MessageSpec, sig: str) -> st.SearchStrategy[float]:
    """A signal's value: mostly within its DBC range (and its exact ends), else past it, NaN or infinite."""
    lo, hi = spec.limits[sig]
    finite_lo, finite_hi = max(lo, -1e300), min(hi, 1e300)
    return st.one_of(
        st.floats(finite_lo, finite_hi, allow_nan=False),
        st.sampled_from([lo, hi, 0.0, -0.0]),
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(-(2**20), 2**20).map(float),
        st.booleans(),  # the signal map's flags go out as bools
    )


@st.composite
def _values(draw: st.DrawFn, spec: MessageSpec) -> dict[str, object]:
    values: dict[str, object] = {sig: draw(_value(spec, sig)) for sig in spec.payload}
    if spec.payload and draw(st.integers(0, 30)) == 0:  # now and then a signal missing, or not a number
        sig = draw(st.sampled_from(spec.payload))
        if draw(st.booleans()):
            del values[sig]
        else:
            values[sig] = draw(st.sampled_from(["Regulate", "1.5", None]))
    return values


def _check_encode(codec: Codec, spec: MessageSpec, values: dict[str, object], counter: int) -> None:
    got = _outcome(lambda: codec.encode(spec.name, values, counter))  # type: ignore[arg-type]
    want = _outcome(lambda: codec.reference_encode(spec.name, values, counter))  # type: ignore[arg-type]
    assert got == want, (spec.name, values, counter)
    if got[0] == "ok" and spec.e2e:  # cantools' own E2E profile 2 agrees with the frame's CRC
        data = got[1]
        assert data[0] == compute_profile2_crc(data, spec.data_ids[counter % 16])
        assert data[1] & 0x0F == counter % 16


def _frame(spec: MessageSpec, raw: bytes, length: int, fix_crc: bool) -> bytearray:
    """Random bytes of a length; with fix_crc (and room for it) their E2E CRC made right."""
    data = bytearray(raw[:length].ljust(length, b"\0"))
    if fix_crc and spec.e2e and length >= 2:
        data[0] = compute_profile2_crc(bytes(data), spec.data_ids[data[1] & 0x0F])
    return data


def _check_decode(codec: Codec, spec: MessageSpec, data: bytes | bytearray) -> None:
    got = _outcome(lambda: codec.decode(spec.frame_id, data))
    want = _outcome(lambda: codec.reference_decode(spec.frame_id, data))
    _assert_same_decoded(got, want)


# -- the project's DBC files -----------------------------------------------------------------------------


@pytest.mark.parametrize(("dbc", "name"), SPECS)
@CHECKS
@given(data=st.data(), counter=st.integers(-100, 100))
def test_encode_is_cantools_bit_for_bit(dbc: str, name: str, data: st.DataObject, counter: int) -> None:
    codec = CODECS[dbc]
    spec = codec.spec(name)
    _check_encode(codec, spec, data.draw(_values(spec)), counter)


@pytest.mark.parametrize(("dbc", "name"), SPECS)
@CHECKS
@given(raw=st.binary(min_size=0, max_size=9), fix_crc=st.booleans(), wrong_length=st.integers(0, 12))
def test_decode_is_cantools_bit_for_bit(dbc: str, name: str, raw: bytes, fix_crc: bool, wrong_length: int) -> None:
    codec = CODECS[dbc]
    spec = codec.spec(name)
    length = spec.length if wrong_length > 2 else wrong_length * 4  # now and then a wrong length
    _check_decode(codec, spec, _frame(spec, raw.ljust(spec.length, b"\0"), length, fix_crc))


@pytest.mark.parametrize(("dbc", "name"), SPECS)
@CHECKS
@given(data=st.data(), counter=st.integers(0, 15))
def test_round_trip_is_cantools_round_trip(dbc: str, name: str, data: st.DataObject, counter: int) -> None:
    codec = CODECS[dbc]
    spec = codec.spec(name)
    values = {
        sig: data.draw(st.floats(*spec.limits[sig]) | (st.just(math.nan) if sig in spec.sna else st.nothing()))
        for sig in spec.payload
    }
    frame = codec.encode(name, values, counter)
    assert frame == codec.reference_encode(name, values, counter)
    _assert_same_decoded(
        _outcome(lambda: codec.decode(spec.frame_id, frame)), ("ok", codec.reference_decode(spec.frame_id, frame))
    )
    got = codec.decode(spec.frame_id, frame)
    assert got.counter == counter and got.in_range == all(not math.isnan(x) for x in values.values())


@pytest.mark.parametrize("dbc", list(CODECS))
def test_every_message_is_generated(dbc: str) -> None:
    """No message of the project's DBC is left to cantools on the hot path."""
    codec = CODECS[dbc]
    for spec in codec.specs:
        assert hasattr(codec._encoders[spec.name], "source"), spec.name
        assert hasattr(codec._decoders[spec.frame_id], "source"), spec.name


def test_unknown_frames_and_messages_fail_as_before() -> None:
    codec = CODECS[DEFAULT_DBC.name]
    with pytest.raises(FrameError) as e:
        codec.decode(0x7FF, b"\0" * 8)
    assert e.value.kind == "unknown"
    with pytest.raises(KeyError, match="no message 'Nope'"):
        codec.encode("Nope", {}, 0)


# -- the signal map's fused encoders: fields straight into the frame --------------------------------------


@pytest.mark.parametrize("name", sorted(SignalMap(CODECS[DEFAULT_DBC.name]).maps))
@CHECKS
@given(data=st.data(), counter=st.integers(0, 15))
def test_field_encoder_is_to_wire_then_cantools(name: str, data: st.DataObject, counter: int) -> None:
    codec = CODECS[DEFAULT_DBC.name]
    m = SignalMap(codec)[name]
    spec = m.spec
    by_signal = {f.signal: f.name for f in m.fields}
    values = data.draw(_values(spec))
    fields = {by_signal[sig]: x for sig, x in values.items()}
    got = _outcome(lambda: m.encode(fields, counter))
    want = _outcome(lambda: codec.reference_encode(name, m.to_wire(fields), counter))
    assert got == want, (name, fields)


# -- what the project's DBC lacks ---------------------------------------------------------------------------


EXOTIC = ("Mixed", "Floats", "Double", "Plain", "Empty")


@pytest.mark.parametrize("name", EXOTIC)
@CHECKS
@given(data=st.data(), counter=st.integers(-100, 100))
def test_exotic_encode_is_cantools_bit_for_bit(exotic: Codec, name: str, data: st.DataObject, counter: int) -> None:
    spec = exotic.spec(name)
    _check_encode(exotic, spec, data.draw(_values(spec)), counter)


@pytest.mark.parametrize("name", EXOTIC)
@CHECKS
@given(raw=st.binary(min_size=8, max_size=8), fix_crc=st.booleans(), wrong_length=st.integers(0, 12))
def test_exotic_decode_is_cantools_bit_for_bit(
    exotic: Codec, name: str, raw: bytes, fix_crc: bool, wrong_length: int
) -> None:
    spec = exotic.spec(name)
    length = spec.length if wrong_length > 2 else wrong_length * 3
    _check_decode(exotic, spec, _frame(spec, raw, length, fix_crc))


def test_exotic_messages_are_generated(exotic: Codec) -> None:
    for name in EXOTIC:
        spec = exotic.spec(name)
        assert hasattr(exotic._encoders[name], "source") and hasattr(exotic._decoders[spec.frame_id], "source")
    mixed = exotic.spec("Mixed")
    assert mixed.e2e and not exotic.spec("Plain").e2e
    kinds = {
        s.name: (s.byte_order, s.is_signed, s.is_float, type(s.conversion).__name__) for s in mixed.message.signals
    }
    assert kinds["BigSigned"][:2] == ("big_endian", True) and kinds["WholeScale"][3] == "LinearIntegerConversion"


def test_exotic_ends_and_codes(exotic: Codec) -> None:
    """The ends of every range, each signal's raw codes at its extremes, and the SNA codes, both ways."""
    for name in EXOTIC:
        spec = exotic.spec(name)
        for pick in (0, 1):
            values = {sig: spec.limits[sig][pick] for sig in spec.payload}
            for counter in (0, 7, 15):
                _check_encode(exotic, spec, values, counter)  # type: ignore[arg-type]
        for fill in (0x00, 0xFF, 0x80, 0x7F, 0x55, 0xAA):
            _check_decode(exotic, spec, _frame(spec, bytes([fill] * 8), spec.length, True))


# -- DBCs made up at random: layouts, scalings and ranges the two DBCs above do not have -------------------

_SCALES = [1, 2, 0.5, 0.01, 0.25, 3.3, -0.25, -2, 1e-6, 1e6, 0.1]
_OFFSETS = [0, 1, -40, 0.5, 1000, -1e6, 7.25]


@st.composite
def _random_dbc(draw: st.DrawFn) -> str:
    """One message: E2E or not, then signals laid out one after the other (Intel, or Motorola over whole
    bytes; now and then an IEEE float), each with a scaling and a range of its own, or none."""
    length = draw(st.integers(2, 8))
    e2e = draw(st.booleans())
    bit = 12 if e2e else 0
    lines = []
    floats = []
    for i in range(draw(st.integers(1, 5))):
        room = 8 * length - bit
        if room <= 0:
            break
        kind = draw(st.sampled_from(["intel", "intel", "intel", "motorola", "float"]))
        if kind != "intel" and bit % 8:
            bit += 8 - bit % 8  # whole bytes from here on
            room = 8 * length - bit
        if kind == "float" and room >= 32:
            size, order, sign = 32, "1", "-"
            floats.append(f"SIG_VALTYPE_ 300 S{i} : 1;")
        elif kind == "motorola" and room >= 8:
            size, order = 8 * draw(st.integers(1, min(4, room // 8))), "0"
            sign = draw(st.sampled_from("+-"))
        elif room >= 1:
            size, order, sign = draw(st.integers(1, min(24, room))), "1", draw(st.sampled_from("+-"))
        else:
            break
        start = bit if order == "1" else bit + 7  # Motorola: its most significant bit, byte bit//8's top
        scale, offset = draw(st.sampled_from(_SCALES)), draw(st.sampled_from(_OFFSETS))
        if size == 1 or sign == "+" and size < 2:
            sign = "+"
        codes = (-(2 ** (size - 1)), 2 ** (size - 1) - 1) if sign == "-" else (0, 2**size - 1)
        ends = sorted(c * scale + offset for c in codes)
        span = draw(st.sampled_from(["bits", "inner", "none"])) if kind != "float" else "none"
        if span == "bits":
            lo, hi = ends
        elif span == "inner":
            lo, hi = ends[0] + (ends[1] - ends[0]) / 4, ends[1] - (ends[1] - ends[0]) / 3
        else:
            lo = hi = 0
        lines.append(f' SG_ S{i} : {start}|{size}@{order}{sign} ({scale!r},{offset!r}) [{lo!r}|{hi!r}] "" B')
        bit += size
    head = "\n".join(
        ([' SG_ M_CRC : 0|8@1+ (1,0) [0|255] "" B', ' SG_ M_Counter : 8|4@1+ (1,0) [0|15] "" B'] if e2e else []) + lines
    )
    return (
        'VERSION ""\n\nNS_ :\n    BA_DEF_\n    BA_\n    BA_DEF_DEF_\n\nBS_:\n\nBU_: A B\n\n'
        f"BO_ 300 M: {length} A\n{head}\n\n"
        'BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;\nBA_DEF_ BO_ "E2EDataID" INT 0 255;\n'
        'BA_DEF_DEF_ "GenMsgCycleTime" 0;\nBA_DEF_DEF_ "E2EDataID" 0;\n'
        'BA_ "GenMsgCycleTime" BO_ 300 10;\nBA_ "E2EDataID" BO_ 300 77;\n' + "\n".join(floats) + "\n"
    )


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(dbc=_random_dbc(), data=st.data())
def test_a_made_up_dbc_is_generated_and_cantools_bit_for_bit(tmp_path_factory, dbc: str, data: st.DataObject) -> None:
    from hil.errors import DbcError

    path = Path(tmp_path_factory.mktemp("random")) / "random.dbc"
    path.write_text(dbc)
    try:
        codec = Codec(path)
    except DbcError:  # a range beyond its bits and the like: refused at load, as by the reference
        event("refused at load")
        return
    spec = codec.spec("M")
    event(f"{len(spec.payload)} signals, {'E2E' if spec.e2e else 'no E2E'}")
    assert hasattr(codec._encoders["M"], "source"), dbc  # every such message is generated
    for _ in range(10):
        _check_encode(codec, spec, data.draw(_values(spec)), data.draw(st.integers(0, 15)))
        raw = data.draw(st.binary(min_size=spec.length, max_size=spec.length))
        _check_decode(codec, spec, _frame(spec, raw, spec.length, data.draw(st.booleans())))
