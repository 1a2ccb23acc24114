"""python-can's `udp_multicast` interface without its own frames' echo.

Every socket in the multicast group gets every datagram sent to it, its sender's own included (the
loopback that carries the frames to the other processes on the host carries them back too), and
python-can's bus unpacks each into a can.Message for the caller to ignore: a lockstep cycle's five
bench frames came back to the bench and the BCU's command to the BCU, half of all frames received and
about a third of a cross-process cycle's CPU time. This bus remembers the datagrams it sent and drops
their echo as it arrives, before it is unpacked; everything else is python-can's: the socket, the
msgpack wire format (other udp_multicast nodes, python-can's own, read these frames as before), the
timestamps. hil.io.can.bus.open_bus opens it for the interface name `udp_multicast`.
"""

from __future__ import annotations

import time
from collections import deque

import can
from can.interfaces.udp_multicast import UdpMulticastBus
from can.interfaces.udp_multicast.utils import pack_message, unpack_message

# datagrams sent whose echo is due: loopback delivers them in the order sent, a few at a time; one lost
# in a full receive buffer falls out of this window and is never waited for
ECHO_WINDOW = 64


class EchoFreeUdpMulticastBus(UdpMulticastBus):
    """UdpMulticastBus whose recv() never returns a frame this bus sent."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._echoes: deque[bytes] = deque(maxlen=ECHO_WINDOW)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if msg.is_fd and self._can_protocol is not can.CanProtocol.CAN_FD:
            raise can.CanOperationError("cannot send FD message over bus with CAN FD disabled")
        data = pack_message(msg)
        self._echoes.append(data)  # before sending: the echo can come back before send() returns
        self._multicast.send(data, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        end = None if timeout is None else time.monotonic() + timeout
        echoes = self._echoes
        while True:
            result = self._multicast.recv(timeout)
            if not result:
                return None, False
            data, _, timestamp = result
            if echoes and (data == echoes[0] or data in echoes):
                while echoes.popleft() != data:  # those sent before it were lost: their echo will not come
                    pass
                if end is not None:
                    timeout = max(0.0, end - time.monotonic())
                continue
            try:
                msg = unpack_message(data, replace={"timestamp": timestamp}, check=True)
            except Exception as e:  # noqa: BLE001 -- python-can's own wrapping of a bad datagram
                raise can.CanOperationError("could not unpack received message") from e
            if msg.is_fd and self._can_protocol is not can.CanProtocol.CAN_FD:
                continue
            return msg, False
