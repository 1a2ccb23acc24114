"""A node's CAN port: sends DBC messages with their alive counters, receives and supervises its inputs;
values cross it as named fields of the signal map (hil/io/can/signals.py)."""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import can

from hil.io.can.codec import COUNTER_MODULO, Codec, Decoded, FrameError
from hil.io.can.faults import FrameFaults
from hil.io.can.signals import SignalMap
from hil.io.can.supervision import Supervisor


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
        self._inputs = {codec.spec(n).frame_id: codec.spec(n) for n in names}
        self._monitor = {codec.spec(n).frame_id: codec.spec(n) for n in monitor}
        self.tap = tap
        self.e2e_errors = 0
        self.latest: dict[str, Decoded] = {}  # newest usable frame of each input
        self._tx_counter: dict[str, int] = {}
        self._cyclic: list[CyclicMessage] = []
        self.faults = FrameFaults(codec)
        self._babble = self.faults.babble  # the very dict: tick()'s one check
        self.frames_tx = 0
        self.frames_rx = 0
        self.frames_dropped = 0  # frames a tx fault (drop, silence) kept off the wire
        self.frames_delayed = 0  # frames send() gave a tx delay to hold (counted again in frames_tx when out)
        self.arrivals: dict[str, int] = {}  # frames of each input and monitored message, good or bad
        self.last_arrival: dict[str, bytes] = {}  # the newest one's data as received (before rx faults)

    def next_counter(self, name: str) -> int:
        """The alive counter for the next frame of `name` (and advance it)."""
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
        msg = can.Message(timestamp=timestamp, arbitration_id=frame_id, is_extended_id=False, data=data, is_rx=False)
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
        return self.send(name, self._maps[name].to_wire(fields), counter, timestamp)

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

    def receive(self, now_s: float, timeout_s: float = 0.0, until: str | None = None) -> list[Decoded]:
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
        and supervision judges its content. Whether it was usable is whether it is in the returned list."""
        got: list[Decoded] = []
        wait = timeout_s
        faults = self.faults
        arrivals = self.arrivals
        last_arrival = self.last_arrival
        if faults.held_rx:
            self._release(now_s, got)
        while True:
            msg = self.bus.recv(wait)
            if msg is None:
                break
            wait = 0.0 if until is None else timeout_s
            spec = self._inputs.get(msg.arbitration_id)
            if spec is None:
                watched = self._monitor.get(msg.arbitration_id)
                if watched is not None:
                    name = watched.name
                    arrivals[name] = arrivals.get(name, 0) + 1
                    last_arrival[name] = bytes(msg.data)
                    taken = msg if faults.idle else faults.incoming(msg, now_s)
                    if taken is not None:
                        taken.timestamp = now_s
                        self._keep_monitored(name, taken)
                    if name == until:
                        break
                continue
            if msg.is_error_frame or msg.is_remote_frame:
                continue
            name = spec.name
            arrivals[name] = arrivals.get(name, 0) + 1
            last_arrival[name] = bytes(msg.data)
            if not faults.idle:
                taken = faults.incoming(msg, now_s)
                if taken is None:
                    if name == until:
                        break
                    continue
                msg = taken
            self._take(name, msg, now_s, got)
            if name == until:
                break
        if faults.held_rx:
            self._release(now_s, got)
        return got

    def _take(self, name: str, msg: can.Message, now_s: float, got: list[Decoded]) -> None:
        """An input frame past the rx faults: tapped, decoded, supervised, kept and added to `got` if usable."""
        self.frames_rx += 1
        if self.tap is not None:
            msg.timestamp = now_s  # the node's time base, the same as its own frames'
            self.tap(msg)
        try:
            d = self.codec.decode(msg.arbitration_id, msg.data)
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
            spec = self._inputs.get(msg.arbitration_id)
            if spec is not None:
                self._take(spec.name, msg, now_s, got)
            else:
                watched = self._monitor[msg.arbitration_id]
                msg.timestamp = now_s
                self._keep_monitored(watched.name, msg)

    def _keep_monitored(self, name: str, msg: can.Message) -> None:
        self.frames_rx += 1
        if self.tap is not None:
            self.tap(msg)
        try:
            self.latest[name] = self.codec.decode(msg.arbitration_id, msg.data)
        except FrameError:
            self.e2e_errors += 1

    def close(self) -> None:
        self.stop_cyclic()
        self.bus.shutdown()
