"""Private network namespaces for cross-process CAN over udp_multicast (traffic stays on their loopback)."""

from __future__ import annotations

import ctypes
import os
import threading
from collections.abc import Callable
from typing import TypeVar

from hil.testing.netns import create, delete, exec_prefix, unavailable_reason  # the plugin's own helper

__all__ = ["call_inside", "create", "delete", "exec_prefix", "unavailable_reason"]

T = TypeVar("T")
CLONE_NEWNET = 0x40000000


def call_inside(name: str, fn: Callable[[], T]) -> T:
    """Run fn in a thread that has joined the namespace: sockets it opens stay there, usable from any
    thread, while the rest of the test process keeps its own network."""
    result: list[T] = []
    error: list[BaseException] = []

    def run() -> None:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        fd = os.open(f"/var/run/netns/{name}", os.O_RDONLY)
        try:
            if libc.setns(fd, CLONE_NEWNET) != 0:
                raise OSError(ctypes.get_errno(), f"setns into {name} failed")
        finally:
            os.close(fd)
        try:
            result.append(fn())
        except BaseException as e:  # handed to the caller's thread
            error.append(e)

    t = threading.Thread(target=run)
    t.start()
    t.join()
    if error:
        raise error[0]
    return result[0]
