"""The run's CAN log: python-can's writer for the format (can.Logger), frames handed over in batches, written
by a process of its own (main()).

A lockstep UDDS logs about 700 000 frames; python-can's BLFWriter packs each one with four struct calls
and list appends (about 4 us a frame here). In the bench's record thread that was taken from the loop's GIL,
so the thread hands each batch over as pickled `fields` tuples (0.3 us a frame) to this module run as a
process, which writes the log and closes it at end of input, also when the bench is killed: a SIGKILLed
run leaves a whole, readable log of every batch handed over. For BLF the batch's ordinary frames (classic
CAN, not remote, not error) are packed in one pass, one struct call each, into the very bytes
BLFWriter.on_message_received would buffer, and go through BLFWriter's own containers, compression and header;
anything else goes frame by frame through python-can, in order.
tests/unit/io/test_canlog.py holds the file to python-can's, byte for byte.
"""

from __future__ import annotations

import os
import pickle
import signal
import struct
import sys
from collections.abc import Sequence
from typing import Any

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
    """can.Logger(path) for the path's format, written by write(batch) of can.Messages (or write_fields(batch)
    of their `fields` tuples) in their order."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.writer = can.Logger(str(path))
        self._blf = self.writer if isinstance(self.writer, blf.BLFWriter) else None
        self._channels: dict[object, int] = {}
        self._default_channel = self._blf.channel if self._blf is not None else 1

    def write(self, frames: Sequence[can.Message]) -> None:
        self.write_fields([fields(m) for m in frames])

    def write_fields(self, frames: Sequence[tuple[Any, ...]]) -> None:
        """write() of frames as `fields` tuples (what the bench hands over): the ordinary ones are packed
        from the tuples, without a can.Message made of each (1.2 us a frame, a third of the log's work)."""
        if self._blf is None:
            for f in frames:
                self.writer.on_message_received(can.Message(*f))
            return
        plain: list[tuple[Any, ...]] = []
        for f in frames:
            if f[8] or f[4] or f[3] or f[6] > 8:  # is_fd, is_error_frame, is_remote_frame, dlc
                self._pack(plain)
                plain = []
                self.writer.on_message_received(can.Message(*f))
            else:
                plain.append(f)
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

    def _pack(self, frames: Sequence[tuple[Any, ...]]) -> None:
        """BLFWriter.on_message_received of every frame (`fields` tuples of classic data frames), in one pass."""
        w = self._blf
        if not frames or w is None:
            return
        if w.start_timestamp is None:
            # as BLFWriter._add_object: the start in the format's milliseconds
            w.start_timestamp = int(frames[0][0] * 1000) / 1000
        start = w.start_timestamp
        w.stop_timestamp = frames[-1][0]
        pack, chan, channels = _OBJECT.pack, self._channel, self._channels
        head = (b"LOBJ", _HEADER_SIZE, 1, _OBJ_SIZE, blf.CAN_MESSAGE, blf.TIME_ONE_NANS, 0, 0)
        ext, direction = blf.CAN_MSG_EXT, blf.DIR
        raw = b"".join(
            [
                pack(
                    *head,
                    max(int((f[0] - start) * 1e9), 0),  # as _add_object
                    channels[f[5]] if f[5] in channels else chan(f[5]),
                    0 if f[9] else direction,
                    f[6],
                    f[1] | ext if f[2] else f[1],
                    bytes(f[7]),  # the struct's 8s pads with zeros, as CAN_MSG_STRUCT's
                )
                # (timestamp, arbitration_id, is_extended_id, _, _, channel, dlc, data, _, is_rx, ...)
                for f in frames
            ]
        )
        # into BLFWriter's buffer as _add_object leaves it, and out in its containers (_flush writes the
        # first max_container_size bytes and keeps the rest, as after each object there)
        w._buffer.append(raw)
        w._buffer_size += len(raw)
        w.object_count += len(frames)
        while w._buffer_size >= w.max_container_size:
            w._flush()


def fields(m: can.Message) -> tuple[Any, ...]:
    """A frame as the tuple can.Message(*fields) makes again (its constructor's order)."""
    return (
        m.timestamp,
        m.arbitration_id,
        m.is_extended_id,
        m.is_remote_frame,
        m.is_error_frame,
        m.channel,
        m.dlc,
        m.data,
        m.is_fd,
        m.is_rx,
        m.bitrate_switch,
        m.error_state_indicator,
    )


def main(argv: Sequence[str] = ()) -> int:
    """The CAN-log process of a run record (hil/io/record/writer.py): pickled lists of `fields` tuples from
    stdin into the log at argv[0], closed at end of input. It ignores SIGINT and SIGTERM, which reach the
    whole process group: the bench ends it by closing the pipe, once everything is handed over."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    path = argv[0]
    torn = False
    try:
        log = CanLog(path)
        try:
            stdin = sys.stdin.buffer
            while True:
                try:
                    batch = pickle.load(stdin)
                except EOFError:  # the end, or a batch cut short by a killed bench: what came whole is kept
                    break
                except pickle.UnpicklingError:
                    torn = True
                    break
                log.write_fields(batch)
        finally:
            log.stop()
    except OSError as e:
        sys.stderr.write(f"{path}: {e.strerror or e}\n")
        return 1
    if torn:
        sys.stderr.write(f"{path}: the last batch of frames came torn\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
