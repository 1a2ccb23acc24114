"""CAN frame faults injected in a node's port, so they work on every transport (virtual, udp_multicast,
socketcan): what the port sends (tx) is changed after encoding, or what it receives (rx) before decoding.

Each fault hits every n-th frame of one DBC message counted from the fault's start (`every`), each of
those with a probability drawn from its own seeded generator: a run is reproducible. The tx kinds are
built so that exactly one of the receiver's checks catches them (supervision.py): corrupt_crc the E2E
CRC, freeze_counter and repeat the alive counter, wrong_dlc the length, sna and out_of_range the range.

Three kinds act on timing and on the bus rather than on one frame's content:

- delay (tx, rx): a hit frame is held for `delay_s`. tx: it goes on the wire, with its own data and
  counter, at the first later send of the same message whose timestamp has reached the hold's end (the
  delay rounds up to whole cycles of the message); rx: it arrives at once (`arrivals`, and the lockstep
  answer) but is decoded, supervised and kept only once the node's time has reached arrival + delay_s.
  Stopping the fault discards the frames it still holds.
- silence (tx, rx; message "*"): the bus as this node sees it goes quiet. tx: every frame the port
  sends (send() and babble) stays off the wire; rx: every frame received is counted as an arrival and
  then dropped. It takes precedence over the per-message faults while it is active. Cyclic tasks
  (CanPort.start_cyclic) run in python-can or the kernel and are not affected.
- babble (tx): a babbling node floods one identifier: CanPort.tick() sends `burst` frames of the
  message's id and DLC with bytes from the fault's seeded generator (the E2E CRC is almost never
  right). It leaves the message's real frames alone, and does not take the message's tx slot.
"""

from __future__ import annotations

import copy
import itertools
import math
import random
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

import can

from hil.errors import DbcError
from hil.io.can.codec import COUNTER_MODULO, Codec, MessageSpec, profile2_crc

TX_KINDS = (
    "drop",
    "corrupt_crc",
    "freeze_counter",
    "wrong_dlc",
    "sna",
    "out_of_range",
    "repeat",
    "delay",
    "silence",
    "babble",
)
RX_KINDS = ("drop", "corrupt_crc", "wrong_dlc", "delay", "silence")
DIRECTIONS = ("tx", "rx")
ANY_MESSAGE = "*"  # silence's message: every message
DEFAULT_BURST = 10
TIME_EPS_S = 1e-9  # a held frame is due this much before its end: float time steps do not add a cycle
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
    delay_s: float = 0.0  # delay: how long a hit frame is held (> 0, checked by FrameFaults.start)
    burst: int = DEFAULT_BURST  # babble: frames sent per CanPort.tick()

    def __post_init__(self) -> None:
        if self.message == ANY_MESSAGE and self.kind != "silence":
            raise ValueError(f"fault {self.key}: message {ANY_MESSAGE!r} (any message) is only for silence")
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
        delay = self.delay_s
        if isinstance(delay, bool) or not isinstance(delay, int | float) or not 0.0 <= delay < math.inf:
            raise ValueError(f"fault {self.key}: delay_s must be a finite number of seconds >= 0, not {delay!r}")
        if delay != 0.0 and self.kind != "delay":
            raise ValueError(f"fault {self.key}: delay_s is only given to delay")
        burst = self.burst
        if isinstance(burst, bool) or not isinstance(burst, int) or burst < 1:
            raise ValueError(f"fault {self.key}: burst must be a whole number >= 1, not {burst!r}")
        if burst != DEFAULT_BURST and self.kind != "babble":
            raise ValueError(f"fault {self.key}: burst is only given to babble")
        if self.kind == "babble" and (self.every != 1 or self.probability != 1.0):
            raise ValueError(f"fault {self.key}: every and probability do not apply to babble (a burst every tick)")

    @property
    def key(self) -> str:
        """ "<direction>:<message>:<kind>", its name in FrameFaults.hits."""
        return f"{self.direction}:{self.message}:{self.kind}"


class _Selector:
    """A started fault's frame count and generator: which frames it hits."""

    __slots__ = ("fault", "every", "probability", "rng", "seen")

    def __init__(self, fault: FrameFault) -> None:
        self.fault = fault
        self.every = fault.every
        self.probability = fault.probability
        self.rng = random.Random(fault.seed)
        self.seen = 0  # frames of the message (silence: of any message) since the start

    def select(self) -> bool:
        """Count one frame; whether the fault hits it."""
        self.seen += 1
        if self.seen % self.every:
            return False
        return self.probability >= 1.0 or self.rng.random() < self.probability


class _Active(_Selector):
    """A started fault on one message and its state: what its kind needs."""

    __slots__ = ("spec", "signal", "raw", "frozen", "last", "held")

    def __init__(self, fault: FrameFault, spec: MessageSpec, signal: str | None, raw: int | None) -> None:
        super().__init__(fault)
        self.spec = spec
        self.signal = signal  # sna / out_of_range
        self.raw = raw  # out_of_range: the raw code put in the signal's bits
        self.frozen: int | None = None  # freeze_counter: the first frame's counter
        self.last: tuple[bytes, int] | None = None  # repeat: the previous frame on the wire, its counter
        self.held: deque[tuple[float, bytes, int]] = deque()  # tx delay: (due time, data, counter), oldest first


class FrameFaults:
    """The active frame faults of one port: at most one per (direction, message), plus one babble per
    message and one silence per direction."""

    def __init__(self, codec: Codec) -> None:
        self.codec = codec
        self._tx: dict[str, _Active] = {}  # by message name
        self._rx: dict[int, _Active] = {}  # by frame id
        self.babble: dict[str, _Active] = {}  # by message name; the port keeps this very dict (never rebound)
        self._silence_tx: _Selector | None = None
        self._silence_rx: _Selector | None = None
        self.held_rx: list[tuple[float, can.Message]] = []  # rx delay: (due time, frame), in arrival order
        self.hits: dict[str, int] = {}  # frames hit, by FrameFault.key, since the port was made
        # no fault active: the port takes its fast path (an attribute, not a property: read on every frame)
        self.idle = True

    # -- control -----------------------------------------------------------------------------------

    def start(self, fault: FrameFault) -> None:
        """Activate `fault` from the next frame on, its frame count and generator reset. Raises DbcError
        for a message or signal the DBC does not have, ValueError for a fault the message cannot carry
        or a second fault on the same (direction, message)."""
        if fault.kind == "silence":
            self._start_silence(fault)
            return
        try:
            spec = self.codec.spec(fault.message)
        except KeyError as e:
            raise DbcError(f"fault {fault.key}: {e.args[0]}") from None
        if fault.kind == "babble":
            other = self.babble.get(spec.name)
        elif fault.direction == "tx":
            other = self._tx.get(spec.name)
        else:
            other = self._rx.get(spec.frame_id)
        if other is not None:
            raise ValueError(
                f"fault {fault!r}: {other.fault!r} is already active on {fault.direction} {fault.message} "
                "(one fault per direction and message)"
            )
        if fault.kind in _E2E_KINDS and not spec.e2e:
            raise ValueError(f"fault {fault.key}: {spec.name} carries no E2E CRC and alive counter")
        if fault.kind == "delay" and not fault.delay_s > 0.0:
            raise ValueError(f"fault {fault.key}: a delay needs delay_s > 0, not {fault.delay_s!r}")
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
        if fault.kind == "babble":
            self.babble[spec.name] = active
        elif fault.direction == "tx":
            self._tx[spec.name] = active
        else:
            self._rx[spec.frame_id] = active
        self.hits.setdefault(fault.key, 0)
        self._update()

    def _start_silence(self, fault: FrameFault) -> None:
        if fault.message != ANY_MESSAGE:
            raise ValueError(f"fault {fault.key}: silence is on every message: its message is {ANY_MESSAGE!r}")
        other = self._silence_tx if fault.direction == "tx" else self._silence_rx
        if other is not None:
            raise ValueError(f"fault {fault!r}: {other.fault!r} is already active on {fault.direction}")
        if fault.direction == "tx":
            self._silence_tx = _Selector(fault)
        else:
            self._silence_rx = _Selector(fault)
        self.hits.setdefault(fault.key, 0)
        self._update()

    def stop(self, fault: FrameFault) -> None:
        """Deactivate `fault`, discarding the frames it holds (delay); a fault that is not active is a no-op."""
        if fault.kind == "silence":
            if fault.direction == "tx" and self._silence_tx is not None and self._silence_tx.fault == fault:
                self._silence_tx = None
            elif fault.direction == "rx" and self._silence_rx is not None and self._silence_rx.fault == fault:
                self._silence_rx = None
            self._update()
            return
        try:
            spec = self.codec.spec(fault.message)
        except KeyError:
            return
        if fault.kind == "babble":
            b = self.babble.get(spec.name)
            if b is not None and b.fault == fault:
                del self.babble[spec.name]
        elif fault.direction == "tx":
            tx = self._tx.get(spec.name)
            if tx is not None and tx.fault == fault:
                del self._tx[spec.name]  # with the frames a delay holds
        else:
            rx = self._rx.get(spec.frame_id)
            if rx is not None and rx.fault == fault:
                del self._rx[spec.frame_id]
                if fault.kind == "delay":
                    self.held_rx = [h for h in self.held_rx if h[1].arbitration_id != spec.frame_id]
        self._update()

    def _update(self) -> None:
        self.idle = not (self._tx or self._rx or self.babble or self._silence_tx or self._silence_rx)

    def active(self) -> tuple[FrameFault, ...]:
        """The active faults: tx, rx, babble, then the silences."""
        out = tuple(a.fault for a in self._tx.values()) + tuple(a.fault for a in self._rx.values())
        out += tuple(a.fault for a in self.babble.values())
        return out + tuple(s.fault for s in (self._silence_tx, self._silence_rx) if s is not None)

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

    def transmit(
        self, name: str, values: Mapping[str, float], counter: int, timestamp: float
    ) -> tuple[list[tuple[bytes, int]], bool]:
        """What CanPort.send() puts on the wire for one frame of `name` sent at `timestamp`: the frames
        (payload, alive counter), oldest first, and whether a delay holds this frame. ([], False): it
        is dropped (or silenced); ([...], True): the frames a delay releases now, this one held."""
        if self._silenced():
            return [], False
        a = self._tx.get(name)
        if a is None or a.fault.kind != "delay":
            out = self._faulted(name, values, counter)
            return ([] if out is None else [out]), False
        frames: list[tuple[bytes, int]] = []
        held = a.held
        while held and timestamp >= held[0][0]:
            _, data, k = held.popleft()
            frames.append((data, k))
        data = self.codec.encode(name, values, counter)
        if not a.select():
            frames.append((data, counter))
            return frames, False
        self.hits[a.fault.key] += 1
        held.append((timestamp + a.fault.delay_s - TIME_EPS_S, data, counter))
        return frames, True

    def outgoing(self, name: str, values: Mapping[str, float], counter: int) -> tuple[bytes, int] | None:
        """The payload of a frame of `name` to put on the wire and the alive counter it carries; None: the
        frame is dropped. Without an active tx fault on `name`: (codec.encode(name, values, counter), counter).
        A tx silence drops it too; a delay, which needs the time, is applied by transmit() (here its
        frames pass unchanged)."""
        if self._silenced():
            return None
        return self._faulted(name, values, counter)

    def _silenced(self) -> bool:
        """Whether a tx silence keeps one more frame off the wire (counted as its hit)."""
        silence = self._silence_tx
        if silence is None or not silence.select():
            return False
        self.hits[silence.fault.key] += 1
        return True

    def _faulted(self, name: str, values: Mapping[str, float], counter: int) -> tuple[bytes, int] | None:
        """outgoing() after the silence: the frame through the tx fault on `name`."""
        a = self._tx.get(name)
        if a is None or a.fault.kind == "delay":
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

    def babble_frames(self) -> list[tuple[int, bytes | None]]:
        """One tick of every active babble: `burst` frames (arbitration id, payload) each, the payload
        bytes (the message's DBC length) from the fault's generator, each counted as its hit; a frame a
        tx silence keeps off the wire has payload None (and is the silence's hit)."""
        out: list[tuple[int, bytes | None]] = []
        hits = self.hits
        for a in self.babble.values():
            frame_id, length, key, rng = a.spec.frame_id, a.spec.length, a.fault.key, a.rng
            for _ in range(a.fault.burst):
                data = rng.randbytes(length)  # drawn even when silenced: the bytes do not shift
                if self._silenced():
                    out.append((frame_id, None))
                else:
                    hits[key] += 1
                    out.append((frame_id, data))
        return out

    def incoming(self, msg: can.Message, now_s: float = 0.0) -> can.Message | None:
        """A received frame through the rx fault on its message (by arbitration id), `now_s` the node's
        time of its arrival: the frame itself if no fault hits it, a changed copy, or None: the frame
        is dropped (or silenced), or a delay holds it (in held_rx, for release())."""
        silence = self._silence_rx
        if silence is not None and silence.select():
            self.hits[silence.fault.key] += 1
            return None
        a = self._rx.get(msg.arbitration_id)
        if a is None or not a.select():
            return msg
        kind = a.fault.kind
        data = msg.data
        if kind == "drop":
            self.hits[a.fault.key] += 1
            return None
        if kind == "delay":
            self.hits[a.fault.key] += 1
            self.held_rx.append((now_s + a.fault.delay_s - TIME_EPS_S, msg))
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

    def release(self, now_s: float) -> list[can.Message]:
        """The frames an rx delay holds that are due at the node's time `now_s`, in arrival order (taken
        out of held_rx)."""
        held = self.held_rx
        due = [m for t, m in held if now_s >= t]
        if due:
            self.held_rx = [h for h in held if now_s < h[0]]
        return due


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
