"""A Python client of a running daemon's control API (docs/control.md), on the standard library's HTTP alone:
it imports nothing of the bench, so a test of a rig can run where the bench's own dependencies are not.

    from hil.client import Bench

    with Bench.connect("http://127.0.0.1:8470", token) as b:
        b.write("grade_pct", 5)
        cap = b.capture(["speed_kmh", "front_bar"], trigger="front_bar > 5", post_s=3)
        print(cap.trigger_s, max(cap["front_bar"]))

The URL is what the daemon printed (`hil-bench control: URL token TOKEN`), http://HOST:PORT or
unix:PATH for a Unix socket; the token may also come from the environment (HIL_CONTROL_TOKEN) or a file
(`token="@runs/daemon-.../control_token"`). A refused request raises ControlError with the API's message
and status.
"""

from __future__ import annotations

import http.client
import json
import os
import socket
import time
import urllib.parse
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Bench", "Capture", "ControlError"]

TOKEN_ENV = "HIL_CONTROL_TOKEN"
DONE = ("done", "timeout", "aborted")


class ControlError(Exception):
    """The API refused a request (status 4xx/5xx and its message), or could not be reached (status 0)."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(f"{status}: {message}" if status else message)
        self.status = status
        self.message = message


class _UnixConnection(http.client.HTTPConnection):
    def __init__(self, path: str, timeout: float) -> None:
        super().__init__("localhost", timeout=timeout)
        self._path = path

    def connect(self) -> None:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.settimeout(self.timeout)
        sock.connect(self._path)
        self.sock = sock


@dataclass
class Capture:
    """A finished capture: its state (done, timeout, aborted), when its trigger fired, the file in the record
    (relative to it) and its columns (t_s first), also as capture["front_bar"]."""

    id: int
    state: str
    trigger: str | None
    trigger_s: float | None
    file: str | None
    columns: dict[str, list[float | None]] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> list[float | None]:
        return self.columns[name]

    @property
    def t_s(self) -> list[float | None]:
        return self.columns.get("t_s", [])


def _token(token: str | None) -> str | None:
    if token is None:
        token = os.environ.get(TOKEN_ENV)
    if token and token.startswith("@"):
        with open(token[1:], encoding="utf-8") as f:
            token = f.read().strip()
    return token or None


class Bench:
    """A connection to a daemon's control API (one keep-alive HTTP connection; not for several threads)."""

    def __init__(self, url: str, token: str | None = None, timeout_s: float = 10.0) -> None:
        self.url = url
        self.token = _token(token)
        self.timeout_s = timeout_s
        if url.startswith("unix:"):
            path = url[len("unix:") :]
            self._path: str | None = path[2:] if path.startswith("//") else path
            self._host, self._port = "localhost", 0
        else:
            parts = urllib.parse.urlsplit(url if "://" in url else "http://" + url)
            if parts.scheme != "http" or not parts.hostname:
                raise ValueError(f"{url!r}: expected http://HOST:PORT or unix:PATH")
            self._path = None
            self._host, self._port = parts.hostname, parts.port or 80
        self._conn: http.client.HTTPConnection | None = None

    @classmethod
    def connect(cls, url: str, token: str | None = None, timeout_s: float = 10.0) -> Bench:
        """A client of the daemon at url, checked with a status request (ControlError if it does not answer)."""
        bench = cls(url, token, timeout_s)
        bench.status()
        return bench

    def __enter__(self) -> Bench:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    # -- the wire --------------------------------------------------------------------------------------

    def _connection(self) -> http.client.HTTPConnection:
        if self._conn is None:
            if self._path is not None:
                self._conn = _UnixConnection(self._path, self.timeout_s)
            else:
                self._conn = http.client.HTTPConnection(self._host, self._port, timeout=self.timeout_s)
        return self._conn

    def request(self, method: str, path: str, body: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """One request; the JSON answer, or ControlError. A dropped keep-alive connection is retried once
        for reads (a write is never sent twice)."""
        headers = {"Accept": "application/json"}
        data = None
        if body is not None:
            data = json.dumps(body).encode()
            headers["Content-Type"] = "application/json"
        if method != "GET" and self.token:
            headers["Authorization"] = f"Bearer {self.token}"
        for attempt in (0, 1):
            conn = self._connection()
            try:
                conn.request(method, path, body=data, headers=headers)
                response = conn.getresponse()
                raw = response.read()
                break
            except (ConnectionError, http.client.HTTPException, OSError) as e:
                self.close()
                if attempt == 1 or method != "GET":
                    raise ControlError(0, f"{self.url}: {method} {path}: {e}") from None
        try:
            answer = json.loads(raw) if raw else {}
        except ValueError:
            answer = {"error": raw[:200].decode("utf-8", "replace")}
        if response.status >= 400:
            raise ControlError(response.status, str(answer.get("error", response.reason)))
        return answer

    # -- reads -----------------------------------------------------------------------------------------

    def status(self) -> dict[str, Any]:
        return self.request("GET", "/api/status")

    def variables(self) -> dict[str, list[dict[str, Any]]]:
        """{'read': [{name, unit, doc}], 'write': [{name, unit, doc, min, max, held, boolean}]}."""
        return self.request("GET", "/api/variables")

    def read(self, *names: str) -> dict[str, float | None]:
        """The newest values (one CAN cycle's) of the named variables, all of them without names; None: NaN."""
        query = "?names=" + urllib.parse.quote(",".join(names)) if names else ""
        return self.request("GET", "/api/read" + query)["values"]

    def value(self, name: str) -> float | None:
        return self.read(name)[name]

    # -- writes ----------------------------------------------------------------------------------------

    def write(self, name: str | None = None, value: float | bool | None = None, **values: float | bool) -> float:
        """Write (hold) one variable, or several at once (write(grade_pct=5, accelerator=0.2)); returns the
        bench's time it took effect."""
        if name is not None:
            values = {name: value, **values}  # type: ignore[dict-item]
        return self.request("POST", "/api/write", {"values": values})["t_s"]

    def release(self, *names: str) -> float:
        """Give the named inputs back to the scenario (all held ones without names)."""
        return self.request("POST", "/api/release", {"variables": list(names)} if names else {})["t_s"]

    def stimulus(self, variable: str, kind: str, **params: Any) -> int:
        """A stimulus (step, ramp, sine, table) onto a writable variable; returns its id."""
        return self.request("POST", "/api/stimuli", {"variable": variable, "kind": kind, **params})["id"]

    def stop_stimulus(self, stimulus_id: int) -> None:
        self.request("DELETE", f"/api/stimuli/{stimulus_id}")

    def capture(
        self,
        variables: Iterable[str],
        trigger: str | None = None,
        pre_s: float = 0.0,
        post_s: float = 1.0,
        timeout_s: float | None = None,
        wait: bool = True,
    ) -> Capture:
        """Arm a capture of `variables` (sampled every CAN cycle) around `trigger` ('front_bar > 5'; None:
        now), keeping pre_s before it and post_s after; with wait, return it finished (else armed)."""
        body: dict[str, Any] = {"variables": list(variables), "trigger": trigger, "pre_s": pre_s, "post_s": post_s}
        if timeout_s is not None:
            body["timeout_s"] = timeout_s
        cid = self.request("POST", "/api/captures", body)["id"]
        if not wait:
            return Capture(cid, "armed", trigger, None, None)
        return self.wait_capture(cid, (timeout_s or 600.0) + post_s + pre_s + 30.0)

    def wait_capture(self, capture_id: int, timeout_s: float = 600.0, poll_s: float = 0.1) -> Capture:
        end = time.monotonic() + timeout_s
        while True:
            meta = self.request("GET", f"/api/captures/{capture_id}")
            if meta["state"] in DONE:
                data = meta.pop("data", None) or {}
                return Capture(
                    capture_id, meta["state"], meta.get("trigger"), meta.get("trigger_s"), meta.get("file"), data, meta
                )
            if time.monotonic() > end:
                raise ControlError(0, f"capture {capture_id}: still {meta['state']} after {timeout_s:g} s")
            time.sleep(poll_s)

    def start_scenario(self, scenario: str, duration_s: float | None = None) -> dict[str, Any]:
        """Start a scenario (a name under configs/scenarios/ or a path on the daemon's host) on the bench
        at rest; returns its start and end on the bench's clock."""
        body: dict[str, Any] = {"scenario": scenario}
        if duration_s is not None:
            body["duration_s"] = duration_s
        return self.request("POST", "/api/scenario/start", body)

    def stop_scenario(self) -> dict[str, Any]:
        return self.request("POST", "/api/scenario/stop", {})

    def inject_fault(self, target: str, kind: str, for_s: float | None = None, **params: Any) -> int:
        """A fault from now (or from its trigger: when={'signal': 'speed_kmh', 'lt': 20}) for for_s (None:
        until cleared); parameters as in a scenario's faults (`hil-bench faults`). Returns its id."""
        body: dict[str, Any] = {"target": target, "kind": kind, **params}
        if for_s is not None:
            body["for_s"] = for_s
        return self.request("POST", "/api/faults", body)["id"]

    def clear_fault(self, fault_id: int | None = None) -> list[int]:
        """End one fault now, or all of them; returns the ids cleared."""
        if fault_id is None:
            return self.request("POST", "/api/faults/clear", {})["cleared"]
        return self.request("DELETE", f"/api/faults/{fault_id}")["cleared"]
