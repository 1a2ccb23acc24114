"""Receiver-side supervision of E2E-protected input frames: timeout, DLC, CRC, counter, signal validity."""

from __future__ import annotations

import enum
import logging
from collections.abc import Iterable
from dataclasses import dataclass, field

from hil.io.can.codec import COUNTER_MODULO, MessageSpec


class Fault(enum.Flag):
    NONE = 0
    TIMEOUT = enum.auto()  # no valid frame for timeout_cycles cycle times
    CRC = enum.auto()
    COUNTER = enum.auto()  # the alive counter jumped too far: frames lost, or another sender
    STALE = enum.auto()  # the alive counter repeats more than max_repeats times: a frozen sender's frames
    DLC = enum.auto()
    INVALID = enum.auto()  # a signal the frame marks not available, or outside its physical range


def _key(f: Fault) -> str:
    """A fault's name in counts() and active_faults(): "timeout", "crc", ..."""
    return str(f.name).lower()


# Flag's truth, `in`, `&` and `|` are Python-level enum calls (a quarter of a microsecond each, several a
# frame); per frame the supervisor compares with NONE (a zero Flag is that one member) and works on the
# flags' integer values
_NONE = Fault.NONE
_KINDS = tuple((f._value_, _key(f)) for f in Fault if f)  # each fault's bit and name, in declaration order
_TIMEOUT = Fault.TIMEOUT._value_


@dataclass(slots=True)
class InputState:
    spec: MessageSpec
    timeout_s: float
    last_ok_s: float | None = None
    last_counter: int | None = None
    repeats: int = 0  # consecutive frames with an unchanged counter
    good_streak: int = 0
    fault: Fault = Fault.TIMEOUT  # nothing received yet: faulted, but not counted as an episode
    episodes: int = 0
    counts: dict[str, int] = field(default_factory=lambda: {_key(f): 0 for f in Fault if f})


class Supervisor:
    """Tracks each supervised input; `healthy` only while every one of them is.

    A fault starts an episode, logged once; the input stays faulted until recovery_frames
    consecutive good frames have arrived. A frame repeating the previous counter is not used (nor
    does it keep the input fresh): a sender tick between two application updates does that now and
    then, so up to max_repeats in a row (default: as many as fit in the timeout) are tolerated; more
    mean the sender's application froze. Time is given by the caller (the node's clock or the
    lockstep cycle count): the supervisor never reads a clock.
    """

    def __init__(
        self,
        specs: Iterable[MessageSpec],
        who: str,
        timeout_cycles: float = 5.0,
        recovery_frames: int = 2,
        max_counter_delta: int = 5,
        max_repeats: int | None = None,
        log: logging.Logger | None = None,
    ) -> None:
        if timeout_cycles <= 1 or recovery_frames < 1 or not 1 <= max_counter_delta < COUNTER_MODULO:
            raise ValueError(
                f"timeout_cycles must exceed 1, recovery_frames >= 1, 1 <= max_counter_delta < {COUNTER_MODULO}"
            )
        self.inputs = {s.name: InputState(s, timeout_cycles * s.cycle_time_s) for s in specs}
        self.who = who
        self.recovery_frames = recovery_frames
        self.max_counter_delta = max_counter_delta
        # a counter frozen for as long as the timeout is as stale as a missing frame
        self.max_repeats = int(timeout_cycles) - 1 if max_repeats is None else max_repeats
        self.log = log or logging.getLogger(f"hil.supervision.{who}")
        self._started = False
        self._faulted = len(self.inputs)  # inputs whose fault is not NONE (all, until their first frames)
        # only while every input is: an attribute, not a property (read every cycle), set where _faulted changes
        self.healthy = not self._faulted

    # -- events ------------------------------------------------------------------------------------

    def frame_ok(self, now_s: float, name: str, counter: int | None, valid: bool = True) -> bool:
        """A frame of input `name` decoded with a good CRC; returns whether its values may be used."""
        st = self.inputs[name]
        last = st.last_counter
        if counter is not None and last is not None:
            delta = (counter - last) % COUNTER_MODULO
            if delta == 0:
                # the same counter again is never fresh, however long since the last good frame: a frozen
                # sender keeps sending it, and only a new counter may count as good again
                st.repeats += 1
                if st.repeats > self.max_repeats:
                    # not corrupt, only old: a stalled sender whose kernel keeps (or, on resume, bursts)
                    # its last frame; counted per frame as stale, never as an E2E error
                    self._fault(st, Fault.STALE, f"alive counter frozen at {counter}")
                return False
            # the jump first: freshness matters only to a counter that jumped, which a healthy sender's never does
            if delta > self.max_counter_delta and st.last_ok_s is not None and now_s - st.last_ok_s <= st.timeout_s:
                self._fault(st, Fault.COUNTER, f"alive counter jumped {last} -> {counter}")
                st.last_counter = counter
                st.repeats = 0
                return False
        st.repeats = 0
        st.last_counter = counter
        if not valid:
            self._fault(st, Fault.INVALID, "a signal is not available or out of range")
            return False
        st.last_ok_s = now_s
        st.good_streak += 1
        if st.fault is not _NONE and st.good_streak >= self.recovery_frames:
            self.log.info("%s: %s recovered after %d good frames", self.who, name, st.good_streak)
            st.fault = Fault.NONE
            self._faulted -= 1
            self.healthy = not self._faulted
        return True

    def frame_bad(self, now_s: float, name: str, kind: str) -> None:
        """A frame of input `name` failed its DLC ("dlc") or CRC ("crc") check."""
        self._fault(self.inputs[name], Fault[kind.upper()], f"{kind.upper()} error")

    def poll(self, now_s: float) -> None:
        """Declare timeouts; call once per cycle."""
        for st in self.inputs.values():
            stale = st.last_ok_s is None or now_s - st.last_ok_s > st.timeout_s
            if stale and not st.fault._value_ & _TIMEOUT:
                self._fault(st, Fault.TIMEOUT, f"no valid frame for {st.timeout_s * 1e3:.0f} ms")

    def rebase(self, offset_s: float) -> None:
        """The caller's clock restarts at zero, offset_s after its old zero."""
        for st in self.inputs.values():
            if st.last_ok_s is not None:
                st.last_ok_s -= offset_s

    # -- state -------------------------------------------------------------------------------------

    @property
    def faults(self) -> Fault:
        out = 0
        for st in self.inputs.values():
            out |= st.fault._value_
        return Fault(out)

    def active_faults(self) -> frozenset[str]:
        """The names of the faults present now ("timeout", "crc", "counter", "stale", "dlc", "invalid")."""
        out = 0
        for st in self.inputs.values():
            out |= st.fault._value_
        return frozenset(key for bit, key in _KINDS if out & bit)

    def counts(self) -> dict[str, int]:
        """Fault events by kind, summed over inputs (waiting for the first frame is not counted)."""
        total: dict[str, int] = {}
        for st in self.inputs.values():
            for k, n in st.counts.items():
                total[k] = total.get(k, 0) + n
        total["episodes"] = self.episodes
        return total

    @property
    def episodes(self) -> int:
        """Fault episodes, summed over inputs: counts()["episodes"] without the rest."""
        n = 0
        for st in self.inputs.values():
            n += st.episodes
        return n

    def _fault(self, st: InputState, kind: Fault, why: str) -> None:
        st.good_streak = 0
        if kind in st.fault:
            if kind != Fault.TIMEOUT:
                st.counts[_key(kind)] += 1
            return
        st.counts[_key(kind)] += 1
        if st.fault is _NONE:  # a new episode: log it once
            st.episodes += 1
            self._faulted += 1
            self.healthy = False
            self.log.warning("%s: input %s faulted (%s): %s", self.who, st.spec.name, _key(kind), why)
        st.fault |= kind
