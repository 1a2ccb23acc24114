"""The run's CAN log: python-can's writer for the format (can.Logger), frames handed over in batches.

A lockstep UDDS logs about 700 000 frames; python-can's BLFWriter packs each one with four struct calls
and list appends (about 4 us a frame here, the writer thread's largest cost, taken from the loop's GIL).
For BLF the batch's ordinary frames (classic CAN, not remote, not error) are packed at once with numpy
into the very bytes BLFWriter.on_message_received would buffer, and go through BLFWriter's own
containers, compression and header; anything else goes frame by frame through python-can, in order.
tests/unit/io/test_canlog.py holds the file to python-can's, byte for byte.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import can
import numpy as np
from can.io import blf

# one CAN_MESSAGE object as BLFWriter lays it out: OBJ_HEADER_BASE, OBJ_HEADER_V1, CAN_MSG (16 bytes of
# data: no padding)
_HEADER_SIZE = blf.OBJ_HEADER_BASE_STRUCT.size + blf.OBJ_HEADER_V1_STRUCT.size
_OBJ_SIZE = _HEADER_SIZE + blf.CAN_MSG_STRUCT.size
_OBJECT = np.dtype(
    [
        ("signature", "S4"),
        ("header_size", "<u2"),
        ("header_version", "<u2"),
        ("obj_size", "<u4"),
        ("obj_type", "<u4"),
        ("flags", "<u4"),
        ("client_index", "<u2"),
        ("obj_version", "<u2"),
        ("timestamp", "<u8"),
        ("channel", "<u2"),
        ("msg_flags", "u1"),
        ("dlc", "u1"),
        ("arbitration_id", "<u4"),
        ("data", "u1", (8,)),
    ]
)
assert _OBJECT.itemsize == _OBJ_SIZE == 48


class CanLog:
    """can.Logger(path) for the path's format, written by write(batch) of can.Messages in their order."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.writer = can.Logger(str(path))
        self._blf = isinstance(self.writer, blf.BLFWriter)
        self._channels: dict[object, int] = {}

    def write(self, frames: Sequence[can.Message]) -> None:
        if not self._blf:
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
            c = self.writer.channel if n is None else n + 1  # many interfaces count from 0: BLF from 1
            self._channels[channel] = c
            return c

    def _pack(self, frames: Sequence[can.Message]) -> None:
        """BLFWriter.on_message_received of every frame (classic data frames only), at once."""
        n = len(frames)
        if n == 0:
            return
        w = self.writer
        stamps = np.fromiter((m.timestamp for m in frames), np.float64, n)
        if w.start_timestamp is None:
            # as BLFWriter._add_object: the start in the format's milliseconds
            w.start_timestamp = int(float(stamps[0]) * 1000) / 1000
        w.stop_timestamp = float(stamps[-1])
        obj = np.zeros(n, _OBJECT)
        obj["signature"] = b"LOBJ"
        obj["header_size"] = _HEADER_SIZE
        obj["header_version"] = 1
        obj["obj_size"] = _OBJ_SIZE
        obj["obj_type"] = blf.CAN_MESSAGE
        obj["flags"] = blf.TIME_ONE_NANS
        ns = (stamps - w.start_timestamp) * 1e9  # int() of it, then max(., 0): as _add_object
        obj["timestamp"] = np.where(ns > 0.0, np.trunc(ns), 0.0).astype(np.uint64)
        chan = self._channel
        obj["channel"] = [chan(m.channel) for m in frames]
        obj["msg_flags"] = [0 if m.is_rx else blf.DIR for m in frames]
        obj["dlc"] = [m.dlc for m in frames]
        obj["arbitration_id"] = [
            m.arbitration_id | blf.CAN_MSG_EXT if m.is_extended_id else m.arbitration_id for m in frames
        ]
        data = b"".join(bytes(m.data).ljust(8, b"\0") for m in frames)  # CAN_MSG_STRUCT's 8s pads with zeros
        obj["data"] = np.frombuffer(data, np.uint8).reshape(n, 8)
        raw = obj.tobytes()
        # into BLFWriter's buffer as _add_object leaves it, and out in its containers (_flush writes the
        # first max_container_size bytes and keeps the rest, as after each object there)
        w._buffer.append(raw)
        w._buffer_size += len(raw)
        w.object_count += n
        while w._buffer_size >= w.max_container_size:
            w._flush()
