"""Opening a bus from explicit settings: whatever python-can's interface raises for settings it cannot use
is a BusError (exit 2) naming the interface, channel and options."""

from __future__ import annotations

import pytest

from hil.errors import HilError
from hil.io.can.bus import BusError, BusSettings, open_bus


@pytest.mark.parametrize(
    "options, says",
    [
        ({"port": 99999}, "port must be 0-65535"),  # OverflowError from the socket's bind()
        ({"port": -1}, "Servname not supported"),  # OSError (gaierror) from resolving the port
    ],
)
def test_options_an_interface_cannot_use_are_a_bus_error_naming_them(options, says):
    # the port is refused before any socket joins the group: nothing reaches the host's network
    settings = BusSettings("udp_multicast", "239.74.250.250", None, options)
    with pytest.raises(BusError) as e:
        open_bus(settings)
    assert isinstance(e.value, HilError)
    message = str(e.value)
    assert "udp_multicast" in message and "239.74.250.250" in message and says in message
    assert str(options) in message


def test_an_unknown_interface_lists_the_known_ones():
    with pytest.raises(BusError, match="unknown CAN interface 'nocan'.*virtual"):
        open_bus(BusSettings("nocan", "x", None, {}))
