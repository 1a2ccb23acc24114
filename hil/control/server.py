"""The control API's server: HTTP and WebSocket (aiohttp) on a thread of its own, never the loop's.

Reads are answered from what the loop's side publishes (hil/control/live.py: a snapshot and an info dict,
each swapped whole); writes are checked here, queued as commands, applied by the loop at its next CAN
cycle and answered with the bench's time they took effect. Every write needs the token made at start
(printed, and written 0600 into the record as control_token); every write, refused or not, goes into
the record's control.jsonl with its time, source and token id. docs/control.md is the reference.
"""

from __future__ import annotations

import asyncio
import dataclasses
import hashlib
import hmac
import ipaddress
import itertools
import json
import logging
import math
import os
import secrets
import socket
import stat
import sys
import threading
import time
from collections import deque
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from hil.control import capture, stimuli
from hil.control.live import Command, LiveBench, ScenarioStart
from hil.control.variables import EXTRA, READABLE, BadRequest, Writable, number, readable, writable, writables
from hil.errors import HilError, UsageError, one_line
from hil.faults import Fault, FaultError, parse_faults, table
from hil.io.files.config import bus_info
from hil.io.record.control import CAPTURE_DIR, TOKEN_FILE, ControlLog, write_capture, write_token
from hil.io.record.schema import COLUMNS
from hil.plant.driving_schedule import GRID_RATE_HZ
from hil.runtime.bench import DelayedSchedule
from hil.runtime.plan import SCENARIO_DIR, load_scenario_ref, plan
from hil.runtime.session import RunContext

log = logging.getLogger("hil.control")

UPDATE_HZ = 20  # the live view's WebSocket messages per second (the issue asks for at least 10)
COMMAND_WAIT_S = 2.0  # a command the loop has not taken by then is answered 503 ...
COMMAND_DEADLINE_S = 1.75  # ... and the loop does not apply it after this: nothing changes behind a 503
SCENARIO_LEAD_S = 0.2  # a scenario started through the API begins this far ahead, on the schedule's grid
MAX_BODY = 256 * 1024  # a table stimulus of 10000 points fits
CAPTURES_KEPT = 32  # finished captures whose data GET /api/captures/ID returns (the files stay in the record)
RATE_WINDOW_S = 1.0
SWITCH_INTERVAL_S = float(os.environ.get("HIL_CONTROL_SWITCH_S", "20e-6"))
LIVE = (
    "target_speed_kmh",
    "speed_kmh",
    "master_cylinder_bar",
    "sensor_bar",
    "front_bar",
    "rear_bar",
    "accumulator_bar",
    "regen_request_nm",
    "regen_torque_nm",
    "soc_pct",
    "accelerator",
    "brake_pedal_force_n",
    "valve_active",
    "pump_on",
    "bcu_healthy",
    *(r.name for r in EXTRA),
)
STATIC = {".html": "text/html", ".js": "text/javascript", ".css": "text/css", ".png": "image/png"}


# -- where it listens ------------------------------------------------------------------------------------


@dataclass
class Listen:
    """A listening socket, bound by the command line before the run (a taken port is an error before any
    record exists)."""

    sock: socket.socket
    url: str  # http://HOST:PORT/ or unix:PATH
    hosts: frozenset[str] | None  # the Host headers a loopback bind answers (DNS rebinding); None: any
    remote: bool  # bound beyond this host (--allow-remote)
    unix_path: Path | None = None


def listen(bind: str | None, socket_path: str | None, allow_remote: bool) -> Listen:
    """Bind the control API's socket: TCP HOST:PORT (default 127.0.0.1 and a free port), or a Unix socket
    with mode 0600. A non-loopback address needs allow_remote. UsageError naming the option otherwise."""
    if socket_path is not None:
        return _listen_unix(Path(socket_path))
    text = bind or "127.0.0.1:0"
    host, sep, port_text = text.rpartition(":")
    if not sep or not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise UsageError(f"--control-bind {text!r}: expected HOST:PORT, e.g. 127.0.0.1:8470 (port 0: a free one)")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    try:
        ip = ipaddress.ip_address("127.0.0.1" if host == "localhost" else host)
    except ValueError:
        raise UsageError(
            f"--control-bind {text!r}: {host!r} is not an IP address (or localhost): name the address to listen on"
        ) from None
    if not ip.is_loopback and not allow_remote:
        raise UsageError(
            f"--control-bind {text}: {ip} is not a loopback address: anyone who reaches it could read the bench "
            "(and with the token drive it, over unencrypted HTTP); add --allow-remote if that is meant"
        )
    sock = socket.socket(socket.AF_INET6 if ip.version == 6 else socket.AF_INET, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((str(ip), int(port_text)))
        sock.listen(128)
    except OSError as e:
        sock.close()
        raise UsageError(
            f"--control-bind {text}: cannot listen there: {e.strerror} (port 0 picks a free one)"
        ) from None
    port = sock.getsockname()[1]
    shown = f"[{ip}]" if ip.version == 6 else str(ip)
    hosts = None
    if ip.is_loopback:
        hosts = frozenset({f"{shown}:{port}", f"localhost:{port}", f"127.0.0.1:{port}", f"[::1]:{port}"})
    return Listen(sock, f"http://{shown}:{port}/", hosts, not ip.is_loopback)


def _listen_unix(path: Path) -> Listen:
    if path.is_symlink() or path.exists():
        if not stat.S_ISSOCK(path.lstat().st_mode):
            raise UsageError(f"--control-socket {path}: exists and is not a socket")
        probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            probe.connect(str(path))
        except OSError:
            path.unlink()  # left by a daemon that is gone: nobody answers there
        else:
            raise UsageError(f"--control-socket {path}: a running daemon listens there")
        finally:
            probe.close()
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    old = os.umask(0o177)  # the socket is made 0600 by bind itself: never a moment with more
    try:
        sock.bind(str(path))
    except OSError as e:
        sock.close()
        raise UsageError(f"--control-socket {path}: cannot listen there: {e.strerror}") from None
    finally:
        os.umask(old)
    os.chmod(path, 0o600)
    sock.listen(128)
    return Listen(sock, f"unix:{path}", None, False, path)


# -- helpers -----------------------------------------------------------------------------------------------


def _clean(x: Any) -> Any:
    """JSON has no NaN or infinity: they go out as null (a sensor's 'not available' is NaN)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return x


def _dumps(payload: Any) -> str:
    return json.dumps(_clean(payload), allow_nan=False, default=str)


def _resolve(fut: asyncio.Future[Any], result: Any) -> None:
    if not fut.done():
        fut.set_result(result)


def _int(text: str, what: str) -> int:
    if not text.isdigit():
        raise BadRequest(400, f"{what}: expected a number, got {text[:40]!r}")
    return int(text)


def _keys(body: dict[str, Any], known: tuple[str, ...], what: str) -> None:
    for key in body:
        if key not in known:
            raise BadRequest(400, f"{what}: {str(key)[:40]}: unknown key (known: {', '.join(known)})")


Handler = Callable[[web.Request], Awaitable[Any]]


class Control:
    """The control API as a session attachment (hil.runtime.session.Attachment): attach() when the bench
    and its record exist starts the server thread; detach() after the loop stops it."""

    def __init__(self, where: Listen, announce: Callable[[str], None] | None = None) -> None:
        self.where = where
        self.announce = announce or (lambda line: print(line, flush=True))
        self.token = secrets.token_urlsafe(32)
        self.token_id = hashlib.sha256(self.token.encode()).hexdigest()[:12]  # what the log names, not the token
        self._token = self.token.encode()
        self._ids = itertools.count(1)
        self._bus = bus_info()
        self._lock = threading.Lock()  # the record's files: the server's thread and detach()
        self._clients: set[web.WebSocketResponse] = set()
        self._captures: dict[int, dict[str, Any]] = {}
        self._capture_data: dict[int, dict[str, list[float]]] = {}
        self._rates: deque[tuple[float, int, int]] = deque(maxlen=4 * UPDATE_HZ)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._failed: BaseException | None = None
        self._log_file: ControlLog | None = None
        self._sent = 0
        self.run: RunContext
        self.live: LiveBench
        self.table: dict[str, Writable]

    # -- the attachment --------------------------------------------------------------------------------

    def attach(self, run: RunContext) -> None:
        self.run = run
        # the server's thread competes with the loop's for the GIL: when the loop wakes for a step, the server
        # gives the GIL back within this (the realtime loop's own 100 us is for the recorder's thread)
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch, SWITCH_INTERVAL_S))
        self.table = writables(run.core.vehicle)
        self.live = LiveBench(run, self.table)
        run.core.cycle_hooks.append(self.live.hook)
        write_token(run.record_dir, self.token)
        self._log_file = ControlLog(run.record_dir)
        self._thread = threading.Thread(target=self._serve, name="hil-control", daemon=True)
        self._thread.start()
        self._ready.wait(30.0)
        if self._failed is not None or not self._ready.is_set():
            raise UsageError(f"the control API did not start: {self._failed or 'no answer in 30 s'}")
        self._write_log(
            {"event": "listening", "url": self.where.url, "token_id": self.token_id, "remote": self.where.remote}
        )
        where = self.where.url
        self.announce(f"hil-bench control: {where} token {self.token} (also in {run.record_dir / TOKEN_FILE})")
        if where.startswith("http"):
            self.announce(f"hil-bench live view: {where}?token={self.token}")

    def detach(self) -> None:
        try:
            core = self.run.core
            if self.live.hook in core.cycle_hooks:
                core.cycle_hooks.remove(self.live.hook)
            self.live.close()
            self._drain_events()
            loop = self._loop
            if loop is not None and self._thread is not None:
                try:
                    loop.call_soon_threadsafe(loop.stop)
                except RuntimeError:
                    pass  # already closed
                self._thread.join(10.0)
            self._drain_events()
            self._write_log({"event": "closed"})
        except Exception:  # the record comes first: a control that fails to close is logged, not raised
            log.exception("the control API did not close cleanly")
        finally:
            with self._lock:
                if self._log_file is not None:
                    self._log_file.close()
                    self._log_file = None
            if self.where.unix_path is not None:
                self.where.unix_path.unlink(missing_ok=True)
            self.where.sock.close()
            sys.setswitchinterval(self._switch)

    # -- the server's thread ---------------------------------------------------------------------------

    def _serve(self) -> None:
        # at SCHED_FIFO one step below a realtime loop, as the process's other threads (loop.prepare_realtime)
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        runner: web.AppRunner | None = None
        ticker = None
        try:
            runner = web.AppRunner(self._app(), access_log=None)
            loop.run_until_complete(runner.setup())
            site = web.SockSite(runner, self.where.sock, shutdown_timeout=1.0)
            loop.run_until_complete(site.start())
            ticker = loop.create_task(self._tick())
            self._loop = loop
        except BaseException as e:
            self._failed = e
            self._ready.set()
            return
        self._ready.set()
        try:
            loop.run_forever()
        finally:
            ticker.cancel()
            for ws in list(self._clients):
                loop.run_until_complete(ws.close())
            loop.run_until_complete(runner.cleanup())
            loop.close()

    async def _tick(self) -> None:
        """UPDATE_HZ times a second: the live view's message to each WebSocket, and the loop's events
        (finished captures and scenarios) into the record."""
        period = 1.0 / UPDATE_HZ
        while True:
            await asyncio.sleep(period)
            try:
                if self.live.events:
                    await asyncio.get_running_loop().run_in_executor(None, self._drain_events)
                snap = self.live.snapshot
                if snap is not None:
                    self._rates.append((snap.wall, snap.can[0], snap.can[1]))
                if self._clients and snap is not None:
                    payload = _dumps(self._live_payload())
                    for ws in list(self._clients):
                        if ws.closed:
                            self._clients.discard(ws)
                            continue
                        try:
                            await ws.send_str(payload)
                        except (ConnectionError, RuntimeError):
                            self._clients.discard(ws)
                    self._sent += 1
            except Exception:
                log.exception("control: live update failed")

    # -- the app -----------------------------------------------------------------------------------------

    def _app(self) -> web.Application:
        app = web.Application(middlewares=[self._guard], client_max_size=MAX_BODY)
        r = app.router
        r.add_get("/", self._index)
        r.add_get("/static/{name}", self._static)
        r.add_get("/ws", self._ws)
        r.add_get("/api/status", self._json(self._status))
        r.add_get("/api/variables", self._json(self._variables))
        r.add_get("/api/read", self._json(self._read))
        r.add_get("/api/scenarios", self._json(self._scenarios))
        r.add_get("/api/faults", self._json(self._faults))
        r.add_get("/api/stimuli", self._json(self._stimuli))
        r.add_get("/api/captures", self._json(self._capture_list))
        r.add_get("/api/captures/{id}", self._json(self._capture_get))
        r.add_post("/api/write", self._json(self._write))
        r.add_post("/api/release", self._json(self._release))
        r.add_post("/api/stimuli", self._json(self._stimulus))
        r.add_delete("/api/stimuli/{id}", self._json(self._stimulus_stop))
        r.add_post("/api/captures", self._json(self._capture))
        r.add_post("/api/scenario/start", self._json(self._scenario_start))
        r.add_post("/api/scenario/stop", self._json(self._scenario_stop))
        r.add_post("/api/faults", self._json(self._fault_inject))
        r.add_post("/api/faults/clear", self._json(self._fault_clear_all))
        r.add_delete("/api/faults/{id}", self._json(self._fault_clear))
        self._files = {
            p.name: p.read_bytes()
            for p in resources.files("hil.web").joinpath("static").iterdir()
            if Path(p.name).suffix in STATIC
        }
        return app

    def _json(self, handler: Callable[[web.Request], Awaitable[dict[str, Any]]]) -> Handler:
        async def wrapped(request: web.Request) -> web.Response:
            payload = await handler(request)
            request["result"] = payload
            return web.Response(text=_dumps(payload), content_type="application/json")

        return wrapped

    @web.middleware
    async def _guard(self, request: web.Request, handler: Handler) -> web.StreamResponse:
        """The Host check (a loopback bind), the token for writes, JSON errors, and the log of every write."""
        write = request.method not in ("GET", "HEAD", "OPTIONS")
        authorized = False
        status, payload = 200, None
        try:
            hosts = self.where.hosts
            if hosts is not None and request.host not in hosts:
                raise BadRequest(
                    403,
                    f"Host {request.host[:60]!r}: this bench answers to {self.where.url} only (a DNS rebinding guard)",
                )
            if write:
                authorized = self._authorized(request)
                if not authorized:
                    raise BadRequest(
                        401,
                        "a write needs the token: 'Authorization: Bearer TOKEN' (printed at the daemon's start, "
                        f"and in its record's {TOKEN_FILE})",
                    )
            response = await handler(request)
            status = response.status
            payload = request.get("result")
        except BadRequest as e:
            status, payload = e.status, {"error": e.message}
            response = web.Response(status=status, text=_dumps(payload), content_type="application/json")
        except web.HTTPException as e:  # no such route (404), method (405), a body too large (413)
            status = e.status
            reason = e.reason if e.status != 404 else f"{request.method} {request.path[:80]}: no such endpoint"
            payload = {"error": reason}
            response = web.Response(status=status, text=_dumps(payload), content_type="application/json")
        if write:
            self._log_write(request, status, payload, authorized)
        return response

    def _authorized(self, request: web.Request) -> bool:
        given = request.headers.get("Authorization", "")
        token = given[7:].strip() if given.startswith("Bearer ") else request.headers.get("X-Hil-Token", "")
        return hmac.compare_digest(token.encode(), self._token)

    async def _body(self, request: web.Request) -> dict[str, Any]:
        raw = await request.read()
        request["body_raw"] = raw[:2000]
        if not raw.strip():
            body: Any = {}
        else:
            try:
                body = json.loads(raw)
            except (ValueError, UnicodeDecodeError) as e:
                raise BadRequest(400, f"the body is not JSON: {one_line(e, 120)}") from None
        if not isinstance(body, dict):
            raise BadRequest(400, f"the body must be a JSON object, got {type(body).__name__}")
        request["body"] = body
        return body

    async def _command(self, op: str, **args: Any) -> dict[str, Any]:
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[Any] = loop.create_future()

        def reply(result: Any) -> None:  # on the bench's loop thread
            try:
                loop.call_soon_threadsafe(_resolve, fut, result)
            except RuntimeError:
                pass  # the server has stopped: nobody waits

        self.live.submit(Command(op, args, reply, time.monotonic() + COMMAND_DEADLINE_S))
        try:
            result = await asyncio.wait_for(fut, COMMAND_WAIT_S)
        except TimeoutError:
            raise BadRequest(
                503, f"the bench's loop did not take the command within {COMMAND_WAIT_S:g} s; nothing changed"
            ) from None
        if isinstance(result, BadRequest):
            raise result
        assert isinstance(result, dict)
        return result

    # -- pages -------------------------------------------------------------------------------------------

    async def _index(self, request: web.Request) -> web.Response:
        return web.Response(body=self._files["index.html"], content_type="text/html", headers=_NO_CACHE)

    async def _static(self, request: web.Request) -> web.Response:
        name = request.match_info["name"]
        if name not in self._files:
            raise BadRequest(404, f"/static/{name[:60]}: no such file")
        return web.Response(body=self._files[name], content_type=STATIC[Path(name).suffix], headers=_NO_CACHE)

    async def _ws(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=10.0)
        await ws.prepare(request)
        self._clients.add(ws)
        try:
            if self.live.snapshot is not None:
                await ws.send_str(_dumps(self._live_payload()))
            async for msg in ws:  # read-only: what a client sends is ignored (writes go through HTTP, with the token)
                if msg.type == WSMsgType.ERROR:
                    break
        finally:
            self._clients.discard(ws)
        return ws

    # -- reads -------------------------------------------------------------------------------------------

    def _snapshot(self) -> Any:
        snap = self.live.snapshot
        if snap is None:
            raise BadRequest(503, "the bench has not run a CAN cycle yet")
        return snap

    def _scenario_now(self) -> dict[str, Any] | None:
        run = self.run
        if run.phase == "scenario" and run.scenario is not None and not run.end_scenario.is_set():
            end = run.planned_steps * run.core.dt if run.planned_steps is not None else None
            return {"name": run.scenario.name, "source": "command line", "start_s": 0.0, "end_s": end}
        return self.live.info.get("scenario")

    def _can(self, snap: Any) -> dict[str, Any]:
        tx_rate = rx_rate = None
        if self._rates:
            now = self._rates[-1]
            old = next((r for r in self._rates if now[0] - r[0] <= RATE_WINDOW_S + 1e-3), now)
            span = now[0] - old[0]
            if span > 0:
                tx_rate, rx_rate = (now[1] - old[1]) / span, (now[2] - old[2]) / span
        tx, rx, e2e, timeouts, stale, dropped = snap.can
        return {
            "tx": tx,
            "rx": rx,
            "tx_per_s": tx_rate,
            "rx_per_s": rx_rate,
            "e2e_errors": e2e,
            "timeouts": timeouts,
            "stale": stale,
            "dropped": dropped,
        }

    def _live_payload(self) -> dict[str, Any]:
        snap = self._snapshot()
        row = snap.row
        info = self.live.info
        return {
            "t_s": row[0],
            "seq": snap.seq,
            "phase": self.run.phase,
            "v": {name: row[readable(name)] for name in LIVE},
            "bcu": {"healthy": bool(row[readable("bcu_healthy")]), "mode": int(row[readable("bcu_mode")])},
            "can": self._can(snap),
            "plant": info.get("plant"),
            "overrides": info.get("overrides"),
            "faults": info.get("faults"),
            "scenario": self._scenario_now(),
            "last_scenario": info.get("last_scenario"),
            "updates_hz": UPDATE_HZ,
        }

    async def _status(self, request: web.Request) -> dict[str, Any]:
        snap = self.live.snapshot  # None before the first CAN cycle: the status says so, reads are refused
        info = self.live.info
        run = self.run
        return {
            "t_s": snap.row[0] if snap else None,
            "phase": run.phase,
            "clock": run.bench.clock,
            "plant": info.get("plant"),
            "vehicle": run.vehicle_path.stem,
            "algorithm": run.algorithm,
            "blending": run.blending,
            "bcu": {
                "mode_config": run.bench.bcu.mode,
                "healthy": bool(snap.row[readable("bcu_healthy")]) if snap else False,
                "mode": int(snap.row[readable("bcu_mode")]) if snap else None,
            },
            "can": self._can(snap) if snap else None,
            "scenario": self._scenario_now(),
            "last_scenario": info.get("last_scenario"),
            "overrides": info.get("overrides"),
            "stimuli": info.get("stimuli"),
            "captures": info.get("captures"),
            "faults": info.get("faults"),
            "control": {
                "url": self.where.url,
                "token_id": self.token_id,
                "live_clients": len(self._clients),
                "live_updates_hz": UPDATE_HZ,
                "record": str(run.record_dir),
            },
        }

    async def _variables(self, request: web.Request) -> dict[str, Any]:
        return {
            "read": [{"name": r.name, "unit": r.unit, "doc": r.doc} for r in READABLE],
            "write": [w.describe() for w in self.table.values()],
        }

    async def _read(self, request: web.Request) -> dict[str, Any]:
        names_text = request.query.get("names", "")
        names = [n for n in names_text.split(",") if n] if names_text else [r.name for r in READABLE]
        cells = [readable(n) for n in names]
        snap = self._snapshot()
        row = snap.row
        return {"t_s": row[0], "values": {n: row[i] for n, i in zip(names, cells)}}

    async def _scenarios(self, request: web.Request) -> dict[str, Any]:
        names = sorted(p.relative_to(SCENARIO_DIR).with_suffix("").as_posix() for p in SCENARIO_DIR.rglob("*.yaml"))
        return {"scenarios": names}

    async def _faults(self, request: web.Request) -> dict[str, Any]:
        kinds = [{"name": name, "doc": doc, "params": params} for name, doc, params in table()]
        return {"kinds": kinds, "active": self.live.info.get("faults")}

    async def _stimuli(self, request: web.Request) -> dict[str, Any]:
        return {"stimuli": self.live.info.get("stimuli")}

    async def _capture_list(self, request: web.Request) -> dict[str, Any]:
        return {"captures": [self._capture_state(cid, False) for cid in self._captures]}

    async def _capture_get(self, request: web.Request) -> dict[str, Any]:
        cid = _int(request.match_info["id"], "capture id")
        if cid not in self._captures:
            raise BadRequest(404, f"capture {cid}: there is none")
        return self._capture_state(cid, request.query.get("data", "1") != "0")

    def _capture_state(self, cid: int, data: bool) -> dict[str, Any]:
        meta = dict(self._captures[cid])
        if meta["state"] in ("armed", "triggered"):
            live = next((c for c in self.live.info.get("captures") or () if c["id"] == cid), None)
            if live is not None:
                meta["state"], meta["trigger_s"] = live["state"], live["trigger_s"]
        if data and cid in self._capture_data:
            meta["data"] = self._capture_data[cid]
        return meta

    # -- writes ------------------------------------------------------------------------------------------

    async def _write(self, request: web.Request) -> dict[str, Any]:
        body = await self._body(request)
        _keys(body, ("variable", "value", "values"), "write")
        if "values" in body:
            if "variable" in body or "value" in body:
                raise BadRequest(400, "write: give variable and value, or values, not both")
            given = body["values"]
            if not isinstance(given, dict) or not given:
                raise BadRequest(400, "write: values: expected an object of variable: value")
        elif "variable" in body and "value" in body:
            given = {body["variable"]: body["value"]}
        else:
            raise BadRequest(400, "write: expected {variable: NAME, value: NUMBER} or {values: {NAME: NUMBER, ...}}")
        values = {}
        for name, value in given.items():
            w = writable(self.table, name)
            values[w.name] = number(w, value)
        brakes = {"brake_force_n", "brake_pressure_bar"} & values.keys()
        if len(brakes) > 1:
            raise BadRequest(400, "write: brake_force_n and brake_pressure_bar are one brake: write one of them")
        return await self._command("write", values=values)

    async def _release(self, request: web.Request) -> dict[str, Any]:
        body = await self._body(request)
        _keys(body, ("variable", "variables"), "release")
        names: list[str] | None = None
        if "variable" in body:
            names = [body["variable"]]
        elif "variables" in body:
            if not isinstance(body["variables"], list):
                raise BadRequest(400, "release: variables: expected a list of names")
            names = body["variables"]
        if names is not None:
            for i, name in enumerate(names):
                w = writable(self.table, name)
                if not w.held:
                    raise BadRequest(400, f"{w.name}: set once, not held: there is nothing to release")
                names[i] = w.name
        return await self._command("release", names=names)

    async def _stimulus(self, request: web.Request) -> dict[str, Any]:
        body = await self._body(request)
        w = writable(self.table, body.get("variable"))
        stim = stimuli.parse(body, w)
        return await self._command("stimulus", id=next(self._ids), stimulus=stim)

    async def _stimulus_stop(self, request: web.Request) -> dict[str, Any]:
        return await self._command("stop_stimulus", id=_int(request.match_info["id"], "stimulus id"))

    async def _capture(self, request: web.Request) -> dict[str, Any]:
        body = await self._body(request)
        spec = capture.parse(body)
        cid = next(self._ids)
        result = await self._command("capture", id=cid, spec=spec)
        self._captures[cid] = {
            "id": cid,
            "state": "armed",
            "armed_s": result["t_s"],
            "trigger_s": None,
            **spec.describe(),
        }
        return {**result, "state": "armed"}

    async def _scenario_start(self, request: web.Request) -> dict[str, Any]:
        body = await self._body(request)
        start = await asyncio.get_running_loop().run_in_executor(None, self._resolve_scenario, body)
        return await self._command("start_scenario", start=start)

    def _resolve_scenario(self, body: dict[str, Any]) -> ScenarioStart:
        """The scenario, resolved and checked here (files read, the schedule laid on the bench's clock), so
        the loop only swaps it in."""
        _keys(body, ("scenario", "duration_s"), "scenario start")
        ref = body.get("scenario")
        if not isinstance(ref, str) or not ref:
            raise BadRequest(400, "scenario start: scenario: expected a name under configs/scenarios/ or a path")
        run = self.run
        try:
            scenario, where = load_scenario_ref(ref)
            if "duration_s" in body:
                d = body["duration_s"]
                if isinstance(d, bool) or not isinstance(d, (int, float)) or not 0 < d <= 1e7:
                    raise BadRequest(400, f"scenario start: duration_s: expected seconds > 0, got {d!r}")
                scenario = dataclasses.replace(scenario, duration_s=float(d))
            if scenario.driver is not None:
                raise BadRequest(
                    409,
                    f"scenario {scenario.name} replays a pedal trace, which runs on the bench's clock from its "
                    f"start: run it with `hil-bench daemon --scenario {ref}`",
                )
            p = plan(run.bench, scenario, where)
        except HilError as e:
            missing = "no such file" in str(e).lower()
            raise BadRequest(404 if missing else 400, f"scenario {ref[:80]}: {one_line(e, 300)}") from None
        if p.vehicle_path.resolve() != run.vehicle_path.resolve():
            raise BadRequest(
                409,
                f"scenario {scenario.name} is for {p.vehicle_path.stem}; this bench runs {run.vehicle_path.stem} "
                f"(run it with `hil-bench daemon --scenario {ref}`)",
            )
        if run.bench.bcu.mode != "external" and (p.algorithm, p.blending) != (run.algorithm, run.blending):
            raise BadRequest(
                409,
                f"scenario {scenario.name} asks for algorithm {p.algorithm}, {p.blending} blending; this bench's "
                f"BCU runs {run.algorithm}, {run.blending} (run it with `hil-bench daemon --scenario {ref}`)",
            )
        assert p.schedule is not None and p.steps is not None
        now = self._snapshot().row[0]
        start_s = math.ceil((now + SCENARIO_LEAD_S) * GRID_RATE_HZ) / GRID_RATE_HZ
        schedule = DelayedSchedule.of(p.schedule, start_s)
        schedule.prepare()
        faults = tuple(
            dataclasses.replace(
                f,
                at_s=None if f.at_s is None else f.at_s + start_s,
                until_s=None if f.until_s is None else f.until_s + start_s,
            )
            for f in scenario.faults
        )
        duration = p.steps / run.bench.plant_rate_hz
        return ScenarioStart(scenario.name, schedule, duration, p.soc_pct, p.grade_rad, faults)

    async def _scenario_stop(self, request: web.Request) -> dict[str, Any]:
        await self._body(request)
        return await self._command("stop_scenario")

    async def _fault_inject(self, request: web.Request) -> dict[str, Any]:
        body = await self._body(request)
        for key in ("at_s", "until_s"):
            if key in body:
                raise BadRequest(
                    400,
                    f"fault: {key}: a fault through the API starts now (or when: its trigger) and lasts for_s "
                    "(or until it is cleared)",
                )
        item = dict(body)
        if "when" not in item:
            item["at_s"] = 0.0  # a placeholder: the loop starts it at its next cycle's time
        try:
            (fault,) = parse_faults([item], "fault", COLUMNS, self._bus)
        except FaultError as e:
            raise BadRequest(400, str(e)) from None
        except ValueError as e:
            raise BadRequest(400, f"fault: {one_line(e, 200)}") from None
        return await self._command("inject_fault", fault=fault)

    async def _fault_clear(self, request: web.Request) -> dict[str, Any]:
        await self._body(request)
        return await self._command("clear_fault", id=_int(request.match_info["id"], "fault id"))

    async def _fault_clear_all(self, request: web.Request) -> dict[str, Any]:
        await self._body(request)
        return await self._command("clear_fault", id=None)

    # -- the record ------------------------------------------------------------------------------------

    def _write_log(self, entry: dict[str, Any]) -> None:
        line = _dumps({"wall": _wall(), **entry})
        with self._lock:
            if self._log_file is not None:
                self._log_file.write(line)

    def _log_write(self, request: web.Request, status: int, payload: Any, authorized: bool) -> None:
        peer = request.transport.get_extra_info("peername") if request.transport is not None else None
        source = f"{peer[0]}:{peer[1]}" if isinstance(peer, tuple) and len(peer) >= 2 else "unix"
        body: Any = request.get("body")
        if body is None and request.get("body_raw"):
            body = request["body_raw"].decode("utf-8", "replace")
        ok = 200 <= status < 300
        entry: dict[str, Any] = {
            "t_s": payload.get("t_s") if ok and isinstance(payload, dict) else None,
            "source": source,
            "token_id": self.token_id if authorized else None,
            "request": f"{request.method} {request.path}",
            "body": body,
            "status": status,
        }
        entry["result" if ok else "error"] = payload if ok else (payload or {}).get("error")
        self._write_log(entry)

    def _drain_events(self) -> None:
        """The loop's events into the record (any thread; one at a time)."""
        events = self.live.events
        while events:
            event = events.popleft()
            if isinstance(event, capture.Result):
                self._finish_capture(event)
            else:
                self._write_log(event)

    def _finish_capture(self, r: capture.Result) -> None:
        meta = self._captures.setdefault(r.id, {"id": r.id, **r.spec.describe()})
        meta.update(state=r.state, armed_s=r.armed_s, trigger_s=r.trigger_s, rows=len(r.rows))
        if r.rows:
            cols = r.columns()
            path = write_capture(self.run.record_dir, r.id, cols)
            meta["file"] = f"{CAPTURE_DIR}/{path.name}"
            meta["path"] = str(path)
            self._capture_data[r.id] = cols
            while len(self._capture_data) > CAPTURES_KEPT:
                del self._capture_data[next(iter(self._capture_data))]
        self._write_log({"event": "capture", **meta})


_NO_CACHE = {"Cache-Control": "no-store"}


def _wall() -> str:
    now = time.time()
    return (
        time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(now))
        + f".{int(now % 1 * 1000):03d}"
        + time.strftime("%z", time.localtime(now))
    )


__all__ = ["Control", "Fault", "Listen", "listen"]
