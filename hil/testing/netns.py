"""Private network namespaces whose loopback carries multicast, so udp_multicast CAN never leaves the host."""

from __future__ import annotations

import os
import shutil
import subprocess


class NetnsError(RuntimeError):
    """A namespace could not be created."""


def unavailable_reason() -> str | None:
    """Why namespaces cannot be made here, or None."""
    if os.geteuid() != 0:
        return "creating a network namespace needs root"
    if shutil.which("ip") is None:
        return "the ip command (iproute2) is not installed"
    return None


def create(name: str) -> None:
    """A namespace whose loopback is up and routes all multicast (224.0.0.0/4); removed again if a step fails."""
    steps = (
        ["ip", "netns", "add", name],
        ["ip", "netns", "exec", name, "ip", "link", "set", "lo", "up"],
        ["ip", "netns", "exec", name, "ip", "route", "add", "224.0.0.0/4", "dev", "lo"],
    )
    for k, cmd in enumerate(steps):
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired) as e:
            r = subprocess.CompletedProcess(cmd, -1, "", str(e))
        if r.returncode != 0:
            if k > 0:
                delete(name)
            raise NetnsError(f"`{' '.join(cmd)}` failed: {r.stderr.strip() or f'exit {r.returncode}'}")


def delete(name: str) -> None:
    subprocess.run(["ip", "netns", "del", name], capture_output=True, timeout=10)


def exec_prefix(name: str) -> list[str]:
    """Prepend to a command line to run it inside the namespace."""
    return ["ip", "netns", "exec", name]
