"""The run's CAN log: python-can's writer for the format (can.Logger), frames handed over in batches.

A lockstep UDDS logs about 700 000 frames; python-can's BLFWriter packs each one with four struct calls
and list appends (about 4 us a frame here, the writer thread's largest cost, taken from the loop's GIL).
For BLF the batch's ordinary frames (classic CAN, not remote, not error) are packed in one pass, one
struct call each, into the very bytes BLFWriter.on_message_received would buffer, and go through BLFWriter's own
containers, compression and header; anything else goes frame by frame through python-can, in order.
tests/unit/io/test_canlog.py holds the file to python-can's, byte for byte.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Sequence

import can
from can.io import blf

# one CAN_MESSAGE object as BLFWriter lays it out, in one struct: OBJ_HEADER_BASE, OBJ_HEADER_V1, CAN_MSG
# (16 bytes of data: no padding)
_HEADER_SIZE = blf.OBJ_HEADER_BASE_STRUCT.size + blf.OBJ_HEADER_V1_STRUCT.size
_OBJECT = struct.Struct(
    "<"
    + "".join(s.format.lstrip("<") for s in (blf.OBJ_HEADER_BASE_STRUCT, blf.OBJ_HEADER_V1_STRUCT, blf.CAN_MSG_STRUCT))
)
_OBJ_SIZE = _OBJECT.size
assert _OBJ_SIZE == _HEADER_SIZE + blf.CAN_MSG_STRUCT.size == 48


class CanLog:
    """can.Logger(path) for the path's format, written by write(batch) of can.Messages in their order."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.writer = can.Logger(str(path))
        self._blf = self.writer if isinstance(self.writer, blf.BLFWriter) else None
        self._channels: dict[object, int] = {}
        self._default_channel = self._blf.channel if self._blf is not None else 1

    def write(self, frames: Sequence[can.Message]) -> None:
        if self._blf is None:
            for msg in frames:
                self.writer.on_message_received(msg)
            return
        plain: list[can.Message] = []
        for msg in frames:
            if msg.is_fd or msg.is_error_frame or msg.is_remote_frame or msg.dlc > 8:
                self._pack(plain)
                plain = []
                self.writer.on_message_received(msg)
            else:
                plain.append(msg)
        self._pack(plain)

    def stop(self) -> None:
        self.writer.stop()

    def _channel(self, channel: object) -> int:
        """BLFWriter's channel number of a message's channel."""
        try:
            return self._channels[channel]
        except KeyError:
            n = blf.channel2int(channel)  # type: ignore[arg-type]
            c = self._default_channel if n is None else n + 1  # many interfaces count from 0, BLF from 1
            self._channels[channel] = c
            return c

    def _pack(self, frames: Sequence[can.Message]) -> None:
        """BLFWriter.on_message_received of every frame (classic data frames only), in one pass."""
        w = self._blf
        if not frames or w is None:
            return
        if w.start_timestamp is None:
            # as BLFWriter._add_object: the start in the format's milliseconds
            w.start_timestamp = int(frames[0].timestamp * 1000) / 1000
        start = w.start_timestamp
        w.stop_timestamp = frames[-1].timestamp
        pack, chan, channels = _OBJECT.pack, self._channel, self._channels
        head = (b"LOBJ", _HEADER_SIZE, 1, _OBJ_SIZE, blf.CAN_MESSAGE, blf.TIME_ONE_NANS, 0, 0)
        ext, direction = blf.CAN_MSG_EXT, blf.DIR
        raw = b"".join(
            [
                pack(
                    *head,
                    max(int((m.timestamp - start) * 1e9), 0),  # as _add_object
                    channels[m.channel] if m.channel in channels else chan(m.channel),
                    0 if m.is_rx else direction,
                    m.dlc,
                    m.arbitration_id | ext if m.is_extended_id else m.arbitration_id,
                    bytes(m.data),  # the struct's 8s pads with zeros, as CAN_MSG_STRUCT's
                )
                for m in frames
            ]
        )
        # into BLFWriter's buffer as _add_object leaves it, and out in its containers (_flush writes the
        # first max_container_size bytes and keeps the rest, as after each object there)
        w._buffer.append(raw)
        w._buffer_size += len(raw)
        w.object_count += len(frames)
        while w._buffer_size >= w.max_container_size:
            w._flush()
