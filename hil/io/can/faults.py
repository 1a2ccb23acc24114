"""CAN frame faults injected in a node's port, so they work on every transport (virtual, udp_multicast,
socketcan): what the port sends (tx) is changed after encoding, or what it receives (rx) before decoding.

Each fault hits every n-th frame of one DBC message counted from the fault's start (`every`), each of
those with a probability drawn from its own seeded generator: a run is reproducible. The tx kinds are
built so that exactly one of the receiver's checks catches them (supervision.py): corrupt_crc the E2E
CRC, freeze_counter and repeat the alive counter, wrong_dlc the length, sna and out_of_range the range.
"""

from __future__ import annotations

import copy
import itertools
import math
import random
from collections.abc import Mapping
from dataclasses import dataclass

import can

from hil.errors import DbcError
from hil.io.can.codec import COUNTER_MODULO, Codec, MessageSpec, profile2_crc

TX_KINDS = ("drop", "corrupt_crc", "freeze_counter", "wrong_dlc", "sna", "out_of_range", "repeat")
RX_KINDS = ("drop", "corrupt_crc", "wrong_dlc")
DIRECTIONS = ("tx", "rx")
_SIGNAL_KINDS = ("sna", "out_of_range")
_E2E_KINDS = ("corrupt_crc", "freeze_counter")  # meaningless on a frame without E2E protection
MAX_CLASSIC_LENGTH = 8


def wrong_length(length: int) -> int:
    """The length wrong_dlc gives a frame of DBC length `length`: one byte more, or one less for an
    8-byte frame (never below the 2 bytes that hold the CRC and the counter)."""
    return length + 1 if length < MAX_CLASSIC_LENGTH else max(2, length - 1)


def _resize(data: bytes | bytearray, length: int) -> bytes:
    return bytes(data[:length]) + bytes(max(0, length - len(data)))


@dataclass(frozen=True)
class FrameFault:
    """One fault on the frames of one DBC message."""

    message: str  # a DBC message name
    kind: str  # one of TX_KINDS (direction "tx") or RX_KINDS ("rx")
    direction: str = "tx"  # "tx": frames this port sends; "rx": frames it receives
    every: int = 1  # every n-th frame of the message is hit (1: all), counted from the fault's start
    probability: float = 1.0  # each frame `every` selects is hit with this probability, from Random(seed)
    seed: int = 0
    signal: str | None = None  # sna / out_of_range: the signal (None: the message's first payload signal)

    def __post_init__(self) -> None:
        if self.direction not in DIRECTIONS:
            raise ValueError(f"fault on {self.message}: direction {self.direction!r} is not one of {DIRECTIONS}")
        kinds = TX_KINDS if self.direction == "tx" else RX_KINDS
        if self.kind not in kinds:
            raise ValueError(
                f"fault on {self.message}: {self.direction} kind {self.kind!r} is not one of {', '.join(kinds)}"
            )
        if isinstance(self.every, bool) or not isinstance(self.every, int) or self.every < 1:
            raise ValueError(f"fault {self.key}: every must be a whole number >= 1, not {self.every!r}")
        if not 0.0 < self.probability <= 1.0:
            raise ValueError(f"fault {self.key}: probability must be in (0, 1], not {self.probability!r}")
        if self.signal is not None and self.kind not in _SIGNAL_KINDS:
            raise ValueError(f"fault {self.key}: a signal is only given to {' and '.join(_SIGNAL_KINDS)}")

    @property
    def key(self) -> str:
        """ "<direction>:<message>:<kind>", its name in FrameFaults.hits."""
        return f"{self.direction}:{self.message}:{self.kind}"


class _Active:
    """A started fault and its state: the frame count, the generator, what its kind needs."""

    __slots__ = ("fault", "spec", "every", "probability", "rng", "seen", "signal", "raw", "frozen", "last")

    def __init__(self, fault: FrameFault, spec: MessageSpec, signal: str | None, raw: int | None) -> None:
        self.fault = fault
        self.spec = spec
        self.every = fault.every
        self.probability = fault.probability
        self.rng = random.Random(fault.seed)
        self.seen = 0  # frames of the message since the start
        self.signal = signal  # sna / out_of_range
        self.raw = raw  # out_of_range: the raw code put in the signal's bits
        self.frozen: int | None = None  # freeze_counter: the first frame's counter
        self.last: tuple[bytes, int] | None = None  # repeat: the previous frame on the wire, its counter

    def select(self) -> bool:
        """Count one frame; whether the fault hits it."""
        self.seen += 1
        if self.seen % self.every:
            return False
        return self.probability >= 1.0 or self.rng.random() < self.probability


class FrameFaults:
    """The active frame faults of one port: at most one per (direction, message)."""

    def __init__(self, codec: Codec) -> None:
        self.codec = codec
        self._tx: dict[str, _Active] = {}  # by message name
        self._rx: dict[int, _Active] = {}  # by frame id
        self.hits: dict[str, int] = {}  # frames hit, by FrameFault.key, since the port was made

    # -- control -----------------------------------------------------------------------------------

    def start(self, fault: FrameFault) -> None:
        """Activate `fault` from the next frame on, its frame count and generator reset. Raises DbcError
        for a message or signal the DBC does not have, ValueError for a fault the message cannot carry
        or a second fault on the same (direction, message)."""
        try:
            spec = self.codec.spec(fault.message)
        except KeyError as e:
            raise DbcError(f"fault {fault.key}: {e.args[0]}") from None
        other = self._tx.get(spec.name) if fault.direction == "tx" else self._rx.get(spec.frame_id)
        if other is not None:
            raise ValueError(
                f"fault {fault!r}: {other.fault!r} is already active on {fault.direction} {fault.message} "
                "(one fault per direction and message)"
            )
        if fault.kind in _E2E_KINDS and not spec.e2e:
            raise ValueError(f"fault {fault.key}: {spec.name} carries no E2E CRC and alive counter")
        signal: str | None = None
        raw: int | None = None
        if fault.kind in _SIGNAL_KINDS:
            signal = self._signal(fault, spec)
            if fault.kind == "sna" and signal not in spec.sna:
                raise ValueError(f"fault {fault.key}: {spec.name}.{signal} has no SNA value in the DBC")
            if fault.kind == "out_of_range":
                raw = _raw_above_max(spec, signal)
                if raw is None:
                    hi = spec.limits[signal][1]
                    raise ValueError(
                        f"fault {fault.key}: {spec.name}.{signal} has no raw code above its DBC maximum {hi:g}"
                    )
        active = _Active(fault, spec, signal, raw)
        if fault.direction == "tx":
            self._tx[spec.name] = active
        else:
            self._rx[spec.frame_id] = active
        self.hits.setdefault(fault.key, 0)

    def stop(self, fault: FrameFault) -> None:
        """Deactivate `fault`; a fault that is not active is a no-op."""
        try:
            spec = self.codec.spec(fault.message)
        except KeyError:
            return
        if fault.direction == "tx":
            tx = self._tx.get(spec.name)
            if tx is not None and tx.fault == fault:
                del self._tx[spec.name]
        else:
            rx = self._rx.get(spec.frame_id)
            if rx is not None and rx.fault == fault:
                del self._rx[spec.frame_id]

    @property
    def idle(self) -> bool:
        """No fault active: the port takes its fast path."""
        return not self._tx and not self._rx

    def active(self) -> tuple[FrameFault, ...]:
        return tuple(a.fault for a in self._tx.values()) + tuple(a.fault for a in self._rx.values())

    @staticmethod
    def _signal(fault: FrameFault, spec: MessageSpec) -> str:
        if fault.signal is None:
            if not spec.payload:
                raise ValueError(f"fault {fault.key}: {spec.name} has no payload signal")
            return spec.payload[0]
        if fault.signal not in spec.payload:
            raise DbcError(
                f"fault {fault.key}: {spec.name} has no payload signal {fault.signal!r} "
                f"(it has: {', '.join(spec.payload)})"
            )
        return fault.signal

    # -- frames ------------------------------------------------------------------------------------

    def outgoing(self, name: str, values: Mapping[str, float], counter: int) -> tuple[bytes, int] | None:
        """The payload of a frame of `name` to put on the wire and the alive counter it carries; None: the
        frame is dropped. Without an active tx fault on `name`: (codec.encode(name, values, counter), counter)."""
        a = self._tx.get(name)
        if a is None:
            return self.codec.encode(name, values, counter), counter
        kind = a.fault.kind
        if kind == "freeze_counter" and a.frozen is None:
            a.frozen = counter % COUNTER_MODULO
        hit = a.select()
        if hit and kind == "repeat" and a.last is None:
            hit = False  # nothing to repeat yet: the first frame goes out as it is
        if not hit:
            out = self.codec.encode(name, values, counter), counter
            if kind == "repeat":
                a.last = out
            return out
        self.hits[a.fault.key] += 1
        if kind == "drop":
            return None
        if kind == "repeat":
            return a.last
        if kind == "freeze_counter":
            assert a.frozen is not None
            return self.codec.encode(name, values, a.frozen), a.frozen
        if kind == "sna":
            assert a.signal is not None
            return self.codec.encode(name, {**values, a.signal: math.nan}, counter), counter
        data = self.codec.encode(name, values, counter)
        if kind == "corrupt_crc":
            return _flip_crc(data), counter
        if kind == "wrong_dlc":
            return _resize(data, wrong_length(a.spec.length)), counter
        assert kind == "out_of_range" and a.signal is not None and a.raw is not None
        return _with_raw(a.spec, data, a.signal, a.raw), counter

    def incoming(self, msg: can.Message) -> can.Message | None:
        """A received frame through the rx fault on its message (by arbitration id): the frame itself if
        no fault hits it, a changed copy, or None: the frame is dropped."""
        a = self._rx.get(msg.arbitration_id)
        if a is None or not a.select():
            return msg
        kind = a.fault.kind
        data = msg.data
        if kind == "drop":
            self.hits[a.fault.key] += 1
            return None
        if kind == "corrupt_crc":
            if not data:
                return msg  # no byte 0 to corrupt
            new = _flip_crc(data)
        else:
            assert kind == "wrong_dlc"
            new = _resize(data, wrong_length(a.spec.length))
        self.hits[a.fault.key] += 1
        out = copy.copy(msg)
        out.data = bytearray(new)
        out.dlc = len(new)
        return out


def _flip_crc(data: bytes | bytearray) -> bytes:
    return bytes((data[0] ^ 0xFF,)) + bytes(data[1:])


def _raw_above_max(spec: MessageSpec, signal: str) -> int | None:
    """The raw code nearest above the signal's DBC maximum that its bits hold (and is not its SNA code);
    None if there is none."""
    sig = spec.message.get_signal_by_name(signal)
    if sig.is_float or sig.maximum is None or sig.scale == 0:
        return None
    n = sig.length
    lo, hi = (-(1 << (n - 1)), (1 << (n - 1)) - 1) if sig.is_signed else (0, (1 << n) - 1)
    bound = (sig.maximum - sig.offset) / sig.scale
    if sig.scale > 0:
        candidates = range(max(lo, math.floor(bound)), hi + 1)
    else:
        candidates = range(min(hi, math.ceil(bound)), lo - 1, -1)
    sna = spec.sna.get(signal)
    for raw in itertools.islice(candidates, 4):  # the first one or two are at or below max
        x = raw * sig.scale + sig.offset
        if x > sig.maximum and x != sna:
            return raw
    return None


def _with_raw(spec: MessageSpec, data: bytes, signal: str, raw: int) -> bytes:
    """Encoded data with one signal's raw bits replaced, the E2E CRC recomputed for them."""
    codes = spec.message.decode(data, decode_choices=False, scaling=False)
    codes[signal] = raw  # type: ignore[index]
    payload = bytes(spec.message.encode(codes, scaling=False, strict=False))
    if spec.e2e:
        k = payload[1] & 0x0F
        payload = bytes((profile2_crc(payload, spec.data_ids[k]),)) + payload[1:]
    return payload
