"""The one place a python-can bus is made, from explicit settings (never a dotfile unless asked)."""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import can

from hil.errors import HilError

AUTO = "auto"  # python-can's own configuration (config file, environment) decides


class BusError(HilError, RuntimeError):
    """The bus could not be opened: unknown interface, missing driver, bad channel."""


@dataclass(frozen=True)
class BusSettings:
    interface: str  # a python-can interface name (socketcan, virtual, udp_multicast, pcan, ...) or "auto"
    channel: str | None = None
    bitrate: int | None = None
    options: Mapping[str, Any] = field(default_factory=dict)  # interface-specific keyword arguments

    def describe(self) -> dict[str, Any]:
        """For the run record."""
        return {
            "interface": self.interface,
            "channel": self.channel,
            "bitrate": self.bitrate,
            "options": dict(self.options),
        }


def known_interfaces() -> tuple[str, ...]:
    return tuple(sorted(can.interfaces.VALID_INTERFACES))


def open_bus(settings: BusSettings) -> can.BusABC:
    """Open the bus the settings name, ignoring python-can's config files and environment unless
    settings.interface is "auto". Raises BusError with the interface and channel in the message."""
    kwargs = dict(settings.options)
    if settings.bitrate is not None:
        kwargs["bitrate"] = settings.bitrate
    where = f"interface {settings.interface!r}, channel {settings.channel!r}"
    if settings.interface == AUTO:
        try:
            return can.Bus(channel=settings.channel, **kwargs)
        except (can.CanError, ValueError, OSError, ImportError, TypeError, OverflowError) as e:
            raise BusError(f"cannot open the bus from python-can's configuration ({where}): {e}") from None
    if settings.interface not in can.interfaces.VALID_INTERFACES:
        raise BusError(
            f"unknown CAN interface {settings.interface!r} (python-can knows: "
            f"{', '.join(known_interfaces())}, or 'auto' for python-can's own configuration)"
        )
    try:
        if settings.interface == "udp_multicast" and sys.platform == "linux":  # python-can's, without its echo
            from hil.io.can.udp import EchoFreeUdpMulticastBus

            # as can.Bus(ignore_config=True) makes python-can's own
            if settings.channel is None:
                return EchoFreeUdpMulticastBus(**kwargs)
            return EchoFreeUdpMulticastBus(settings.channel, **kwargs)
        return can.Bus(channel=settings.channel, interface=settings.interface, ignore_config=True, **kwargs)
    except (can.CanError, ValueError, OSError, ImportError, TypeError, OverflowError) as e:
        # python-can's interfaces raise what their socket calls raise: an option out of range is one
        options = f" with options {dict(settings.options)}" if settings.options else ""
        raise BusError(f"cannot open {where}{options}: {e}") from None
