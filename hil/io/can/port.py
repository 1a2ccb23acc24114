"""A node's CAN port: sends DBC messages with their alive counters, receives and supervises its inputs;
values cross it as named fields of the signal map (hil/io/can/signals.py)."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import can

from hil.io.can.codec import COUNTER_MODULO, Codec, Decoded, FrameError
from hil.io.can.faults import FrameFaults
from hil.io.can.generated import Decoder
from hil.io.can.signals import MessageMap, SignalMap
from hil.io.can.supervision import Supervisor

_new_message = can.Message.__new__


def _spin_then_recv(recv: Callable[[float], can.Message | None], spin_s: float, timeout_s: float) -> can.Message | None:
    """recv(timeout_s), but polling recv(0) for the first spin_s of it."""
    spin = min(spin_s, timeout_s)
    end = time.perf_counter() + spin
    while (msg := recv(0.0)) is None:
        if time.perf_counter() >= end:
            return recv(timeout_s - spin)
    return msg


class _Tx:
    """A message a port sends by its fields: its signal map, and the alive counter of its next frame."""

    __slots__ = ("map", "counter")

    def __init__(self, m: MessageMap) -> None:
        self.map = m
        self.counter = 0


def tx_message(frame_id: int, data: bytes | bytearray, timestamp: float) -> can.Message:
    """The can.Message of a frame a port sends: `can.Message(timestamp=timestamp, arbitration_id=frame_id,
    is_extended_id=False, data=data, is_rx=False)`, its attributes set here: its __init__ (a third of a
    frame's send on the in-process bus) converts and checks what is right already."""
    msg = _new_message(can.Message)
    msg.timestamp = timestamp
    msg.arbitration_id = frame_id
    msg.is_extended_id = False
    msg.is_remote_frame = False
    msg.is_error_frame = False
    msg.channel = None
    msg.dlc = len(data)
    msg.data = bytearray(data)
    msg.is_fd = False
    msg.is_rx = False
    msg.bitrate_switch = False
    msg.error_state_indicator = False
    return msg


class CyclicMessage:
    """A message sent every DBC cycle time by python-can's send_periodic (the kernel broadcast manager
    on socketcan, python-can's timer thread elsewhere), its data replaced in place by update().

    The application advances the E2E alive counter with each update, not the sender: if the
    application hangs, the frame keeps going out with a frozen counter and the receiver's supervision
    catches it, which is what the counter is for. A sender tick between two updates repeats a counter
    now and then; the receiver tolerates isolated repeats.
    """

    def __init__(self, bus: can.BusABC, signals: SignalMap, name: str, values: Mapping[str, Any]) -> None:
        self._codec = signals.codec
        self._map = signals[name]
        self.spec = self._map.spec
        self._counter = 0
        self._task = bus.send_periodic(self._frame(values), self.spec.cycle_time_s)

    def _frame(self, values: Mapping[str, Any]) -> can.Message:
        data = self._codec.encode(self.spec.name, self._map.to_wire(values), self._counter)
        self._counter = (self._counter + 1) % COUNTER_MODULO
        return can.Message(arbitration_id=self.spec.frame_id, is_extended_id=False, data=data)

    def update(self, values: Mapping[str, Any]) -> None:
        """New field values, sent from the next tick on with the next alive counter."""
        self._task.modify_data(self._frame(values))  # type: ignore[attr-defined]

    def stop(self) -> None:
        self._task.stop()


class CanPort:
    """Bus, codec and supervision of one node. The bus is received, not made, here. Frame faults
    (hil/io/can/faults.py) are injected here, on whatever transport: `faults.start(FrameFault(...))`.
    Their frame timing follows the node's clock, the `timestamp` given to send() and tick() and the
    `now_s` given to receive(): a delay holds frames until then, tick() sends the babble."""

    def __init__(
        self,
        bus: can.BusABC,
        codec: Codec,
        inputs: Iterable[str],
        who: str,
        timeout_cycles: float = 5.0,
        recovery_frames: int = 2,
        log: logging.Logger | None = None,
        monitor: Iterable[str] = (),
        tap: Callable[[can.Message], None] | None = None,
    ) -> None:
        """inputs are supervised; monitor frames are only decoded and kept; tap sees every frame sent
        and every frame received (the run record's CAN log)."""
        self.bus = bus
        self.codec = codec
        self.signals = SignalMap(codec)
        self._maps = self.signals.maps
        self.log = log or logging.getLogger(f"hil.can.{who}")
        names = tuple(inputs)
        self.supervisor = Supervisor((codec.spec(n) for n in names), who, timeout_cycles, recovery_frames, log=self.log)
        # by frame id: the message's name and its compiled decoder (what codec.decode would dispatch to)
        self._inputs = {codec.spec(n).frame_id: (n, codec.decoder(n)) for n in names}
        self._monitor = {codec.spec(n).frame_id: (n, codec.decoder(n)) for n in monitor}
        self.tap = tap
        self.e2e_errors = 0
        self.latest: dict[str, Decoded] = {}  # newest usable frame of each input
        self._tx = {name: _Tx(m) for name, m in self._maps.items()}  # the signal map's messages
        self._tx_counter: dict[str, int] = {}  # the alive counters of any other message sent
        self._cyclic: list[CyclicMessage] = []
        self.faults = FrameFaults(codec)
        self._babble = self.faults.babble  # the very dict: tick()'s one check
        self.frames_tx = 0
        self.frames_rx = 0
        self.frames_dropped = 0  # frames a tx fault (drop, silence) kept off the wire
        self.frames_delayed = 0  # frames send() gave a tx delay to hold (counted again in frames_tx when out)
        self.arrivals: dict[str, int] = {}  # frames of each input and monitored message, good or bad
        # the newest one's data as received (before rx faults): the frame's own data object, not a copy (no
        # one changes it after: an rx fault changes a copy of the frame)
        self.last_arrival: dict[str, bytes | bytearray] = {}

    def next_counter(self, name: str) -> int:
        """The alive counter for the next frame of `name` (and advance it)."""
        tx = self._tx.get(name)
        if tx is not None:
            k = tx.counter
            tx.counter = (k + 1) % COUNTER_MODULO
            return k
        k = self._tx_counter.get(name, 0)
        self._tx_counter[name] = (k + 1) % COUNTER_MODULO
        return k

    def send(
        self, name: str, values: Mapping[str, float], counter: int | None = None, timestamp: float = 0.0
    ) -> int | None:
        """Send one frame of DBC signal values now, with the message's next alive counter (or the one
        given); returns the counter on the wire, or None if a fault dropped the frame (counted in
        frames_dropped: not sent, tapped or counted in frames_tx).

        A tx delay holds the frame (counted in frames_delayed) and puts it on the wire, with its own
        data and counter, at the first later send() of the message whose timestamp has reached the
        hold's end; then the counter returned is that of the last frame this call put on the wire, or
        None if none."""
        k = self.next_counter(name) if counter is None else counter
        spec = self.codec.spec(name)
        if self.faults.idle:
            data = self.codec.encode(name, values, k)
        else:
            frames, held = self.faults.transmit(name, values, k, timestamp)
            if held:
                self.frames_delayed += 1
            elif not frames:
                self.frames_dropped += 1
            if not frames:
                return None
            for data, _ in frames[:-1]:
                self._put(spec.frame_id, data, timestamp)
            data, k = frames[-1]
        self._put(spec.frame_id, data, timestamp)
        return k

    def _put(self, frame_id: int, data: bytes, timestamp: float) -> None:
        """One frame on the wire, counted and tapped."""
        msg = tx_message(frame_id, data, timestamp)
        self.bus.send(msg)
        self.frames_tx += 1
        if self.tap is not None:
            self.tap(msg)

    def tick(self, timestamp: float = 0.0) -> None:
        """Once per CAN cycle, after the cycle's frames: every active babble fault sends its burst (its
        message's id and DLC, seeded random bytes), counted in frames_tx and tapped; a tx silence keeps
        them off the wire (frames_dropped). Without a babble fault, one attribute check."""
        if not self._babble:
            return
        for frame_id, data in self.faults.babble_frames():
            if data is None:
                self.frames_dropped += 1
            else:
                self._put(frame_id, data, timestamp)

    def send_fields(
        self, name: str, fields: Mapping[str, Any], counter: int | None = None, timestamp: float = 0.0
    ) -> int | None:
        """send() of named field values (hil/io/can/signals.py converts them to the DBC's units)."""
        tx = self._tx[name]
        m = tx.map
        if not self.faults.idle:
            return self.send(name, m.to_wire(fields), counter, timestamp)
        # no fault: the fields go straight into the frame (MessageMap.encode), what send() would put out
        k = tx.counter if counter is None else counter
        try:
            data = m.encode(fields, k)
        except Exception:  # noqa: BLE001 -- re-raised below, by the way send() goes, with its side effects
            return self.send(name, m.to_wire(fields), counter, timestamp)
        if counter is None:
            tx.counter = (k + 1) % COUNTER_MODULO
        # _put(frame_id, data, timestamp) with tx_message() inlined: every frame of a run without faults
        msg = _new_message(can.Message)
        msg.timestamp = timestamp
        msg.arbitration_id = m.frame_id
        msg.is_extended_id = False
        msg.is_remote_frame = False
        msg.is_error_frame = False
        msg.channel = None
        msg.dlc = m.length  # len(data): the DBC's, which encode() always makes
        msg.data = bytearray(data)
        msg.is_fd = False
        msg.is_rx = False
        msg.bitrate_switch = False
        msg.error_state_indicator = False
        self.bus.send(msg)
        self.frames_tx += 1
        if self.tap is not None:
            self.tap(msg)
        return k

    def reader(self, items: Iterable[tuple[str, str]]) -> Callable[[], tuple[Any, ...] | None]:
        """A compiled read() of (message, field) items out of the newest usable frames: the tuple of the
        fields' values, as fields() gives them, or None while a message has had no usable frame."""
        return self.signals.reader(items, self.latest)

    def fields(self, name: str) -> dict[str, Any] | None:
        """The newest usable frame of `name` as named fields; None before the first one."""
        d = self.latest.get(name)
        return None if d is None else self._maps[name].from_wire(d.values)

    def start_cyclic(self, name: str, fields: Mapping[str, Any]) -> CyclicMessage:
        """Send `name` every DBC cycle time from now on, its field values replaced by update()."""
        # the frames go out from python-can's timer thread or the kernel, past send(): no tx frame fault
        # (silence, delay, drop, ...) touches them
        task = CyclicMessage(self.bus, self.signals, name, fields)
        self._cyclic.append(task)
        return task

    def stop_cyclic(self) -> None:
        """Stop every periodic frame: a node that stops must go silent on the bus."""
        for task in self._cyclic:
            task.stop()
        self._cyclic.clear()

    def receive(
        self, now_s: float, timeout_s: float = 0.0, until: str | None = None, spin_s: float = 0.0
    ) -> list[Decoded]:
        """Take every frame waiting on the bus (blocking up to timeout_s for the first one), decode and
        supervise the inputs, keep the newest usable one of each (and the newest decodable frame of
        each monitored message); other nodes' frames and our own echo are ignored. Returns the usable
        input frames taken.

        Every frame of an input or monitored message is counted in `arrivals` and its data kept in
        `last_arrival` as it came off the bus, whether it is good or bad, before the rx faults
        (`faults`) and decoding. A frame an rx fault drops is then neither tapped, counted in frames_rx
        nor decoded; one it changes goes on changed. One an rx delay holds is taken (tapped, counted,
        decoded, supervised and returned) by the first call, at its start or before it returns, whose
        now_s has reached its arrival's now_s + delay_s, with that call's now_s.

        With `until` (lockstep), wait up to timeout_s for each next frame and return as soon as a
        frame of that message has arrived, whatever its validity (bad CRC, length, counter or range,
        dropped or held by an rx fault): in a lockstep cycle the answer to the cycle is its arrival,
        and supervision judges its content. Whether it was usable is whether it is in the returned list.

        With `spin_s`, each wait for a frame first polls the bus without blocking for up to spin_s (of
        timeout_s): a lockstep peer's answer comes within a few hundred us, sooner than a blocked
        process is woken for it on a VM."""
        got: list[Decoded] = []
        wait = timeout_s
        faults = self.faults
        arrivals = self.arrivals
        last_arrival = self.last_arrival
        inputs = self._inputs
        recv = self.bus.recv
        frame_ok = self.supervisor.frame_ok
        latest = self.latest
        if faults.held_rx:
            self._release(now_s, got)
        while True:
            msg = recv(wait) if not spin_s or wait <= 0.0 else _spin_then_recv(recv, spin_s, wait)
            if msg is None:
                break
            wait = 0.0 if until is None else timeout_s
            frame_id = msg.arbitration_id
            entry = inputs.get(frame_id)
            if entry is None:
                watched = self._monitor.get(frame_id)
                if watched is not None:
                    name = watched[0]
                    arrivals[name] = arrivals.get(name, 0) + 1
                    last_arrival[name] = msg.data
                    taken = msg if faults.idle else faults.incoming(msg, now_s)
                    if taken is not None:
                        taken.timestamp = now_s
                        self._keep_monitored(watched, taken)
                    if name == until:
                        break
                continue
            if msg.is_error_frame or msg.is_remote_frame:
                continue
            name = entry[0]
            data = msg.data
            try:
                arrivals[name] += 1
            except KeyError:  # its first frame
                arrivals[name] = 1
            last_arrival[name] = data
            if not faults.idle:
                taken = faults.incoming(msg, now_s)
                if taken is None:
                    if name == until:
                        break
                    continue
                self._take(entry, taken, now_s, got)
            else:  # _take(entry, msg, now_s, got), inlined: this is every frame of a run without faults
                self.frames_rx += 1
                if self.tap is not None:
                    msg.timestamp = now_s  # the node's time base, the same as its own frames'
                    self.tap(msg)
                try:
                    d = entry[1](data)
                except FrameError as e:
                    self.e2e_errors += 1
                    self.supervisor.frame_bad(now_s, name, e.kind)
                else:
                    if frame_ok(now_s, name, d[2], d[3]):  # d.counter, d.in_range
                        latest[name] = d
                        got.append(d)
            if name == until:
                break
        if faults.held_rx:
            self._release(now_s, got)
        return got

    def _take(self, entry: tuple[str, Decoder], msg: can.Message, now_s: float, got: list[Decoded]) -> None:
        """An input frame past the rx faults: tapped, decoded, supervised, kept and added to `got` if usable."""
        self.frames_rx += 1
        if self.tap is not None:
            msg.timestamp = now_s  # the node's time base, the same as its own frames'
            self.tap(msg)
        name = entry[0]
        try:
            d = entry[1](msg.data)
        except FrameError as e:
            self.e2e_errors += 1
            self.supervisor.frame_bad(now_s, name, e.kind)
        else:
            if self.supervisor.frame_ok(now_s, name, d.counter, d.in_range):
                self.latest[name] = d
                got.append(d)

    def _release(self, now_s: float, got: list[Decoded]) -> None:
        """Take the frames an rx delay held that are due at now_s, in arrival order."""
        for msg in self.faults.release(now_s):
            entry = self._inputs.get(msg.arbitration_id)
            if entry is not None:
                self._take(entry, msg, now_s, got)
            else:
                watched = self._monitor[msg.arbitration_id]
                msg.timestamp = now_s
                self._keep_monitored(watched, msg)

    def _keep_monitored(self, entry: tuple[str, Decoder], msg: can.Message) -> None:
        self.frames_rx += 1
        if self.tap is not None:
            self.tap(msg)
        try:
            self.latest[entry[0]] = entry[1](msg.data)
        except FrameError:
            self.e2e_errors += 1

    def close(self) -> None:
        self.stop_cyclic()
        self.bus.shutdown()
