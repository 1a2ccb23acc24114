"""`hil_handover`: an in-process python-can interface that hands each frame to the other buses of its
channel, for the embedded link (the bench and its embedded BCU in one process).

python-can's `virtual` interface deep-copies every frame for every receiver through the `copy` module,
and queues it through `queue.Queue` (a lock and a condition per frame): 30 us of a lockstep cycle's
CAN time, more than the frames' encoding. Here a receiver gets its own `can.Message` made directly,
with its own copy of the data bytes, through a `queue.SimpleQueue` (C, lock-free for one consumer). The
frames stay what a wire carries: the sender's encoded payload, alive counter and E2E CRC, byte for
byte; a receiver sees them as `virtual` delivers them (`is_rx`, the channel), stamped with the sender's
time (or, as `virtual` does, the wall clock's: preserve_timestamps=False).

Registered by entry point (`[project.entry-points."can.interface"]` in pyproject.toml), so that
`can.Bus(interface="hil_handover", channel=...)`, and with it hil.io.can.bus.open_bus, opens one.
"""

from __future__ import annotations

import queue
import threading
import time
from typing import Any

import can
from can import CanOperationError

__all__ = ["INTERFACE", "HandoverBus"]

INTERFACE = "hil_handover"  # its name among python-can's interfaces

_channels: dict[Any, tuple[HandoverBus, ...]] = {}  # the open buses of each channel, in the order opened
_lock = threading.Lock()  # over _channels and every bus's _peers
_new_message = can.Message.__new__


def _received(msg: can.Message, channel: Any, timestamp: float, is_rx: bool) -> can.Message:
    """A receiver's copy of a sent frame, as python-can's virtual interface makes it (the time sent, the
    channel, is_rx): every attribute of can.Message set directly (its __init__ would convert and check
    what a frame already has right), the data bytes its own."""
    out = _new_message(can.Message)
    out.timestamp = timestamp
    out.arbitration_id = msg.arbitration_id
    out.is_extended_id = msg.is_extended_id
    out.is_remote_frame = msg.is_remote_frame
    out.is_error_frame = msg.is_error_frame
    out.channel = channel
    out.dlc = msg.dlc
    out.data = bytearray(msg.data)
    out.is_fd = msg.is_fd
    out.is_rx = is_rx
    out.bitrate_switch = msg.bitrate_switch
    out.error_state_indicator = msg.error_state_indicator
    return out


def _join(channel: Any, members: tuple[HandoverBus, ...]) -> None:
    """The channel's buses are now `members`: each one's peers, the others, in that order (under _lock)."""
    if members:
        _channels[channel] = members
    else:
        _channels.pop(channel, None)
    for bus in members:
        bus._peers = tuple(b for b in members if b is not bus)


class HandoverBus(can.BusABC):
    """One node's end of an in-process channel: what one bus sends, every other bus of the channel
    receives, in order (its own too with receive_own_messages). Thread-safe: a node on its own thread
    (the embedded realtime BCU, python-can's periodic sender) may send and receive."""

    def __init__(
        self,
        channel: Any = "handover-0",
        receive_own_messages: bool = False,
        preserve_timestamps: bool = True,
        **kwargs: Any,
    ) -> None:
        """preserve_timestamps: a received frame keeps the sender's timestamp, its node's time (a lockstep
        bench's is its simulated time); False: the time it was sent, as python-can's virtual interface
        gives it."""
        self.channel_id = channel
        self.channel_info = f"hil_handover channel {channel}"
        self.receive_own_messages = receive_own_messages
        self.preserve_timestamps = preserve_timestamps
        self._queue: queue.SimpleQueue[can.Message] = queue.SimpleQueue()
        self._open = True
        self._peers: tuple[HandoverBus, ...] = ()  # the other open buses of the channel
        super().__init__(channel=channel, **kwargs)
        with _lock:  # on the channel once it is made: a bus that failed to open is on none
            _join(channel, (*_channels.get(channel, ()), self))

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Hand the frame to every other open bus of the channel (never blocks: the queues are unbounded)."""
        if not self._open:
            raise CanOperationError("Cannot operate on a closed bus")
        channel = self.channel_id
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        for bus in self._peers:
            bus._queue.put(_received(msg, channel, timestamp, True))
        if self.receive_own_messages:  # our own frame, marked as python-can's virtual interface does
            self._queue.put(_received(msg, channel, timestamp, False))

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not self._open:
            raise CanOperationError("Cannot operate on a closed bus")
        q = self._queue
        if timeout is not None and timeout <= 0.0:
            # one consumer: a queue that is not empty stays so until we take from it
            return (None if q.empty() else q.get_nowait()), False
        try:
            return q.get(timeout=timeout), False
        except queue.Empty:
            return None, False

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """BusABC.recv without filters is the next frame or None at the timeout; that, without its
        per-frame bookkeeping (a clock read, a log call). With filters: BusABC.recv."""
        if self._filters is not None or not self._open:
            return super().recv(timeout)  # a closed bus: _recv_internal raises as python-can's do
        q = self._queue
        if not q.empty():  # _recv_internal's, inlined: every frame (one consumer: it stays not empty)
            return q.get_nowait()
        if timeout is not None and timeout <= 0.0:
            return None
        return self._recv_internal(timeout)[0]

    def shutdown(self) -> None:
        super().shutdown()
        if self._open:
            self._open = False
            with _lock:
                _join(self.channel_id, tuple(b for b in _channels.get(self.channel_id, ()) if b is not self))
                self._peers = ()
