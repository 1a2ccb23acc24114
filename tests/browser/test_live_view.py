"""The live view in a real browser: headless Chromium against a running `hil-bench daemon --control`, the
page's speed moving with the scenario, a fault button pressed and found in the record, the scenario's stop
and start buttons; a screenshot kept under the test's tmp path and in artifacts/ at the top of the tree."""

from __future__ import annotations

import json
import re
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EMBEDDED = ROOT / "configs" / "bench" / "embedded.yaml"
ARTIFACTS = ROOT / "artifacts"
START_TIMEOUT_S = 120.0

pytestmark = pytest.mark.browser


def _daemon(out: Path) -> tuple[subprocess.Popen, str, str, list[str]]:
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hil.cli",
            "daemon",
            "--config",
            str(EMBEDDED),
            "--scenario",
            "paper",
            "--then",
            "idle",
            "--out",
            str(out),
            "--control",
            "--control-bind",
            "127.0.0.1:0",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=ROOT,
    )
    lines: list[str] = []
    got = threading.Event()

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            if line.startswith("hil-bench live view:"):
                got.set()
        got.set()

    threading.Thread(target=read, daemon=True).start()
    if not got.wait(START_TIMEOUT_S):
        proc.kill()
    text = "".join(lines)
    view = re.search(r"hil-bench live view: (\S+)", text)
    token = re.search(r"hil-bench control: \S+ token (\S+)", text)
    assert view and token, text
    return proc, view[1], token[1], lines


def test_the_live_view_follows_the_bench_and_its_buttons_drive_it(browser, tmp_path):
    out = tmp_path / "daemon"
    proc, url, token, lines = _daemon(out)
    record = out.with_name(out.name + ".partial")
    screens = tmp_path / "screens"
    screens.mkdir()
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    try:
        page.goto(url)
        page.wait_for_selector("#conn.ok", timeout=30_000)  # the WebSocket is up
        assert token not in page.url  # the page took the token out of the address bar
        first = page.inner_text("#speed")
        page.wait_for_function(
            "first => { const s = document.getElementById('speed').textContent; return s !== first && "
            "parseFloat(s) > 1; }",
            arg=first,
            timeout=60_000,
        )  # the paper schedule pulls away: the page's speed follows
        updates = int(page.inner_text("#updates"))
        assert updates > 10

        page.click("#fault-sensor-open")
        page.wait_for_selector("#faults-active li[data-fault='pressure_sensor.open_circuit']", timeout=10_000)
        assert "fault #" in page.inner_text("#message")
        page.wait_for_timeout(600)  # a few more frames on the charts with the fault in them
        page.screenshot(path=str(screens / "live_view.png"), full_page=True)

        page.click("#scenario-stop")
        page.wait_for_function("document.getElementById('message').textContent.includes('stopped')", timeout=10_000)
        page.wait_for_function("document.getElementById('scenario').textContent.startsWith('at rest')", timeout=30_000)
        page.select_option("#scenario-select", "paper")
        page.click("#scenario-start")
        page.wait_for_function(
            "document.getElementById('scenario').textContent.startsWith('paper (api)')", timeout=10_000
        )
        page.screenshot(path=str(screens / "live_view_restarted.png"))
    finally:
        page.close()
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        code = proc.wait(60)
        ARTIFACTS.mkdir(exist_ok=True)
        for shot in screens.glob("*.png"):
            shutil.copy(shot, ARTIFACTS / shot.name)  # kept beyond the test's tmp path, for a look
    assert code == 0, "".join(lines)
    assert not record.exists() and (out / "control.jsonl").is_file()
    entries = [json.loads(line) for line in (out / "control.jsonl").read_text().splitlines()]
    token_id = entries[0]["token_id"]
    writes = [e for e in entries if "request" in e]
    fault = next(e for e in writes if e["request"] == "POST /api/faults")
    assert fault["status"] == 200 and fault["token_id"] == token_id and fault["source"].startswith("127.0.0.1:")
    assert (
        fault["body"]["kind"] == "open_circuit" and fault["result"]["fault"]["name"] == "pressure_sensor.open_circuit"
    )
    requests = [e["request"] for e in writes if e["status"] == 200]
    assert "POST /api/scenario/stop" in requests and "POST /api/scenario/start" in requests
    summary = json.loads((out / "summary.json").read_text())
    names = [f["name"] for f in summary["faults"]]
    assert "pressure_sensor.open_circuit" in names  # in the scenario's summary too, taken at its (API) stop
    assert summary["interrupted"] is True  # the scenario was stopped from the page
    assert (ARTIFACTS / "live_view.png").stat().st_size > 10_000
