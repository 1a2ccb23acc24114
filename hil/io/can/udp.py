"""python-can's `udp_multicast` interface without its own frames' echo, and with a lean receive and send.

Every socket in the multicast group gets every datagram sent to it, its sender's own included (the
loopback that carries the frames to the other processes on the host carries them back too): a lockstep
cycle's bench frames came back to the bench and the BCU's command to the BCU, half of all datagrams
received. This bus sends from a socket of its own, outside the group, and a socket filter (classic BPF,
Linux) drops the datagrams from that socket's port in the kernel, before they are queued, woken for or
read. Its receive takes a waiting datagram without select() first, and skips BusABC.recv's filter loop
while no filter is set: on a cross-process lockstep cycle, these took the bench's CPU time from 220 to
173 us and the BCU's from 162 to 126 us. Its send packs with Packer, pack_message's bytes in a third
of its time.

Everything else is python-can's: the group socket, the msgpack wire format (other udp_multicast nodes,
python-can's own, read these frames and send to this bus as before), the kernel timestamps, the errors.
hil.io.can.bus.open_bus opens it for the interface name `udp_multicast` on Linux.
"""

from __future__ import annotations

import ctypes
import select
import socket
import struct

import can
from can.interfaces.udp_multicast import UdpMulticastBus
from can.interfaces.udp_multicast.bus import SO_TIMESTAMPNS
from can.interfaces.udp_multicast.utils import pack_message, unpack_message

SO_ATTACH_FILTER = 26  # linux/asm-generic/socket.h; not in Python's socket module
# pack_message's datagram: a map of 11 whose first key is the timestamp (a float64), whose last three
# are the FD flags (bools); the data's bytes come just before those
_HEAD = b"\x8b\xa9timestamp\xcb"
_FLAGS = 46  # len(b"\xa5is_fd" + b"\xc2" + b"\xaebitrate_switch" + b"\xc2" + b"\xb5error_state_indicator" + b"\xc2")
_DOUBLE = struct.Struct(">d").pack
SHAPES = 4096  # frame shapes (id, flags, channel, length) kept; beyond, pack_message packs the rest
_TIMESPEC = struct.Struct("@ll")
_NO_WAIT = socket.MSG_DONTWAIT


def _drop_from_port(sock: socket.socket, port: int) -> None:
    """Attach a socket filter to `sock` that drops every datagram whose UDP source port is `port`. A UDP
    socket's filter sees the datagram from its UDP header on: offset 0 is the source port."""
    program = (
        (0x28, 0, 0, 0),  # ldh [0]: the source port
        (0x15, 0, 1, port),  # jeq #port: next, else skip one
        (0x06, 0, 0, 0),  # ret #0: drop
        (0x06, 0, 0, 0xFFFFFFFF),  # ret #-1: keep all of it
    )
    code = ctypes.create_string_buffer(b"".join(struct.pack("HBBI", *op) for op in program))
    sock.setsockopt(socket.SOL_SOCKET, SO_ATTACH_FILTER, struct.pack("HL", len(program), ctypes.addressof(code)))


def _parts(msg: can.Message) -> tuple[bytes, bytes] | None:
    """What pack_message puts between a frame's timestamp and its data, and after its data; None for a
    frame whose datagram is not laid out so (its data neither bytes nor a bytearray)."""
    data = msg.data
    if type(data) not in (bytes, bytearray):
        return None
    probe = can.Message(
        timestamp=0.0,
        arbitration_id=msg.arbitration_id,
        is_extended_id=msg.is_extended_id,
        is_remote_frame=msg.is_remote_frame,
        is_error_frame=msg.is_error_frame,
        channel=msg.channel,
        dlc=msg.dlc,
        data=bytes(len(data)),
        is_fd=msg.is_fd,
        bitrate_switch=msg.bitrate_switch,
        error_state_indicator=msg.error_state_indicator,
        check=False,
    )
    probe.dlc = msg.dlc  # as given, whatever the data's length
    packed = pack_message(probe)
    cut = len(packed) - _FLAGS
    if not packed.startswith(_HEAD) or packed[cut - len(data) : cut] != bytes(len(data)):
        return None
    return packed[len(_HEAD) + 8 : cut - len(data)], packed[cut:]


class Packer:
    """python-can's pack_message, byte for byte, in a third of its time (1.7 us down to 0.5 us a frame): the
    datagram of a frame of the same shape (id, flags, channel, length) that pack_message made once, with the
    frame's timestamp and data put in."""

    def __init__(self) -> None:
        self._shapes: dict[tuple[object, ...], tuple[bytes, bytes] | None] = {}  # None: pack_message packs it

    def pack(self, msg: can.Message) -> bytes:
        """pack_message(msg), byte for byte."""
        data = msg.data
        shape = (
            msg.arbitration_id,
            msg.is_extended_id,
            msg.is_remote_frame,
            msg.is_error_frame,
            msg.channel,
            msg.dlc,
            len(data),
            msg.is_fd,
            msg.bitrate_switch,
            msg.error_state_indicator,
        )
        try:
            parts = self._shapes[shape]
        except KeyError:  # a shape's first frame
            parts = _parts(msg)
            if len(self._shapes) < SHAPES:
                self._shapes[shape] = parts
        if parts is None or type(msg.timestamp) is not float:
            return pack_message(msg)
        return b"".join((_HEAD, _DOUBLE(msg.timestamp), parts[0], data, parts[1]))


_DATA_KEY = b"\xa4data\xc4"  # the data's key and its bin 8 type; its length byte follows
_new_message = can.Message.__new__


class Unpacker:
    """python-can's unpack_message(datagram, replace={"timestamp": t}, check=True), the same frame, in 1.4 us
    against 3.5 us: a datagram laid out as pack_message lays it out (Packer) whose shape, the bytes between its
    timestamp and its data and after the data, came before gets that earlier frame's fields with its own
    data; anything else, and each shape's first datagram, goes through unpack_message."""

    def __init__(self) -> None:
        self._shapes: dict[bytes, can.Message | None] = {}  # None: unpack_message unpacks it

    def unpack(self, datagram: bytes, timestamp: float) -> can.Message:
        end = len(datagram) - _FLAGS
        at = datagram.rfind(_DATA_KEY, 0, end) + len(_DATA_KEY)
        if at < len(_DATA_KEY) or at + 1 + datagram[at] != end or not datagram.startswith(_HEAD):
            return unpack_message(datagram, replace={"timestamp": timestamp}, check=True)
        shape = datagram[len(_HEAD) + 8 : at + 1] + datagram[end:]
        try:
            proto = self._shapes[shape]
        except KeyError:  # the shape's first datagram: python-can's frame, and its fields for the rest
            msg = unpack_message(datagram, replace={"timestamp": timestamp}, check=True)
            # only where this reading of the datagram is the frame python-can reads (data that holds the
            # data key's bytes could mislead it)
            same = type(msg.data) is bytearray and msg.data == datagram[at + 1 : end]
            if len(self._shapes) < SHAPES:
                self._shapes[shape] = msg if same else None
            return msg
        if proto is None:
            return unpack_message(datagram, replace={"timestamp": timestamp}, check=True)
        msg = _new_message(can.Message)  # every attribute set here (its __init__ would check them again)
        msg.timestamp = timestamp
        msg.arbitration_id = proto.arbitration_id
        msg.is_extended_id = proto.is_extended_id
        msg.is_remote_frame = proto.is_remote_frame
        msg.is_error_frame = proto.is_error_frame
        msg.channel = proto.channel
        msg.dlc = proto.dlc
        msg.data = bytearray(datagram[at + 1 : end])
        msg.is_fd = proto.is_fd
        msg.is_rx = True
        msg.bitrate_switch = proto.bitrate_switch
        msg.error_state_indicator = proto.error_state_indicator
        return msg


class EchoFreeUdpMulticastBus(UdpMulticastBus):
    """UdpMulticastBus whose recv() never returns a frame this bus sent."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        group = self._multicast
        if not group.timestamp_nanosecond:
            raise can.CanInitializationError("udp_multicast: the socket gives no SO_TIMESTAMPNS timestamps")
        self._rx = group._socket
        family = self._rx.family
        self._tx = tx = socket.socket(family, socket.SOCK_DGRAM)
        try:
            ttl = struct.pack("@I", group.hop_limit)
            if family == socket.AF_INET:
                tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, ttl)
                tx.bind(("", 0))
            else:
                tx.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_MULTICAST_HOPS, ttl)
                tx.bind(("::", 0))
            _drop_from_port(self._rx, tx.getsockname()[1])
        except OSError as e:
            tx.close()
            group.shutdown()
            raise can.CanInitializationError(f"udp_multicast: could not set up the sending socket: {e}") from e
        self._dest = group._send_destination
        self._max = group.max_buffer
        self._ancillary = group.received_ancillary_buffer_size
        self._tx_timeout: float | None = None
        self._pack = Packer().pack
        self._unpack = Unpacker().unpack

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if msg.is_fd and self._can_protocol is not can.CanProtocol.CAN_FD:
            raise can.CanOperationError("cannot send FD message over bus with CAN FD disabled")
        data = self._pack(msg)
        if timeout != self._tx_timeout:  # as python-can's: the timeout is the socket's
            self._tx_timeout = timeout
            self._tx.settimeout(timeout)
        try:
            if self._tx.sendto(data, self._dest) < len(data):
                raise can.CanTimeoutError()
        except TimeoutError:
            raise can.CanTimeoutError() from None
        except OSError as e:
            raise can.CanOperationError("failed to send via socket") from e

    def recv(self, timeout: float | None = None) -> can.Message | None:
        if self._filters:  # python-can's filter loop only where it has work
            return super().recv(timeout)
        return self._recv_internal(timeout)[0]

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        rx = self._rx
        while True:
            try:  # a datagram already waiting needs no select()
                data, ancillary, _, _ = rx.recvmsg(self._max, self._ancillary, _NO_WAIT)
            except BlockingIOError:
                if timeout == 0.0:
                    return None, False
                try:
                    if not select.select((rx,), (), (), timeout)[0]:
                        return None, False
                    data, ancillary, _, _ = rx.recvmsg(self._max, self._ancillary, _NO_WAIT)
                except BlockingIOError:  # taken by another reader of the socket in between
                    continue
                except OSError as e:
                    raise can.CanOperationError(f"Failed to wait for IP/UDP socket: {e}") from e
            except OSError as e:
                raise can.CanOperationError(f"Failed to receive from IP/UDP socket: {e}") from e
            # the kernel's receive timestamp, as python-can's bus reads it
            if len(ancillary) != 1 or ancillary[0][0] != socket.SOL_SOCKET or ancillary[0][1] != SO_TIMESTAMPNS:
                raise can.CanOperationError("received control message type that was not requested")
            seconds, nanoseconds = _TIMESPEC.unpack(ancillary[0][2])
            try:
                msg = self._unpack(data, seconds + nanoseconds * 1.0e-9)
            except Exception as e:  # noqa: BLE001 -- python-can's own wrapping of a bad datagram
                raise can.CanOperationError("could not unpack received message") from e
            if msg.is_fd and self._can_protocol is not can.CanProtocol.CAN_FD:
                continue
            return msg, False

    def shutdown(self) -> None:
        super().shutdown()
        self._tx.close()
