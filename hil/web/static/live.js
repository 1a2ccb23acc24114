// hil-bench live view: the daemon's WebSocket (/ws, UPDATE_HZ messages a second) drawn on canvases, and
// buttons that POST to its control API with the token. Plain JavaScript, nothing loaded from elsewhere.
"use strict";

const WINDOW_S = 60; // seconds of history on the charts
const $ = (id) => document.getElementById(id);

// -- the token: from ?token= (then taken out of the address bar), kept for this tab only ----------------
(function takeToken() {
  const url = new URL(window.location.href);
  const given = url.searchParams.get("token");
  if (given) {
    sessionStorage.setItem("hil-token", given);
    url.searchParams.delete("token");
    window.history.replaceState(null, "", url.pathname + url.search + url.hash);
  }
  $("token").value = sessionStorage.getItem("hil-token") || "";
  $("token").addEventListener("change", () => sessionStorage.setItem("hil-token", $("token").value.trim()));
})();

function token() {
  return $("token").value.trim();
}

function say(text, bad) {
  const m = $("message");
  m.textContent = text;
  m.style.color = bad ? "var(--bad)" : "var(--ok)";
}

async function api(method, path, body) {
  const headers = { "Content-Type": "application/json" };
  if (token()) headers["Authorization"] = "Bearer " + token();
  const response = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  let data = {};
  try {
    data = await response.json();
  } catch (e) {
    data = { error: response.statusText };
  }
  if (!response.ok) {
    say(`${method} ${path}: ${response.status} ${data.error || ""}`, true);
    throw new Error(data.error || String(response.status));
  }
  return data;
}

// -- charts ---------------------------------------------------------------------------------------------
class Chart {
  constructor(canvas, series, opts) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.series = series; // [{key, label, color}]
    this.opts = opts || {};
    this.t = [];
    this.data = series.map(() => []);
  }

  push(t, values) {
    if (this.t.length && t < this.t[this.t.length - 1]) {
      // the bench's clock went back (a new daemon): start over
      this.t = [];
      this.data = this.series.map(() => []);
    }
    this.t.push(t);
    this.series.forEach((s, i) => this.data[i].push(values[s.key]));
    while (this.t.length && this.t[0] < t - WINDOW_S) {
      this.t.shift();
      this.data.forEach((d) => d.shift());
    }
  }

  draw() {
    const { ctx, canvas } = this;
    const w = canvas.width, h = canvas.height;
    const left = 44, right = 8, top = 8, bottom = 18;
    ctx.clearRect(0, 0, w, h);
    if (!this.t.length) return;
    const t1 = this.t[this.t.length - 1];
    const t0 = Math.max(t1 - WINDOW_S, this.t[0]);
    const span = Math.max(t1 - t0, 10); // the first seconds fill the width from the left
    let lo = this.opts.min !== undefined ? this.opts.min : Infinity;
    let hi = this.opts.max !== undefined ? this.opts.max : -Infinity;
    for (const d of this.data) for (const v of d) if (v !== null && isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (!isFinite(lo) || !isFinite(hi)) { lo = 0; hi = 1; }
    if (hi - lo < (this.opts.span || 1)) { const mid = (hi + lo) / 2, half = (this.opts.span || 1) / 2; lo = mid - half; hi = mid + half; }
    if (this.opts.min !== undefined && lo < this.opts.min) { hi += this.opts.min - lo; lo = this.opts.min; }
    const pad = (hi - lo) * 0.05;
    if (this.opts.min === undefined || lo < this.opts.min) lo -= pad; // a floor (0 bar, 0 km/h) stays the floor
    hi += pad;
    const x = (t) => left + ((t - t0) / span) * (w - left - right);
    const y = (v) => top + (1 - (v - lo) / (hi - lo)) * (h - top - bottom);
    ctx.font = "11px system-ui, sans-serif";
    ctx.strokeStyle = "#2a3440"; ctx.fillStyle = "#8a96a3"; ctx.lineWidth = 1;
    for (let k = 0; k <= 4; k++) {
      const v = lo + ((hi - lo) * k) / 4, yy = y(v);
      ctx.beginPath(); ctx.moveTo(left, yy); ctx.lineTo(w - right, yy); ctx.stroke();
      ctx.fillText(v.toFixed(Math.abs(hi - lo) < 10 ? 1 : 0), 2, yy + 4);
    }
    const step = span > 30 ? 10 : 2;
    for (let s = Math.ceil(t0 / step) * step; s <= t0 + span; s += step) {
      const xx = x(s);
      ctx.beginPath(); ctx.moveTo(xx, top); ctx.lineTo(xx, h - bottom); ctx.stroke();
      ctx.fillText(s.toFixed(0) + " s", xx - 10, h - 4);
    }
    this.series.forEach((s, i) => {
      const d = this.data[i];
      ctx.strokeStyle = s.color; ctx.lineWidth = s.width || 1.5; ctx.beginPath();
      let pen = false;
      for (let k = 0; k < d.length; k++) {
        const v = d[k];
        if (v === null || !isFinite(v)) { pen = false; continue; }
        const xx = x(this.t[k]), yy = y(v);
        if (pen) ctx.lineTo(xx, yy); else ctx.moveTo(xx, yy);
        pen = true;
      }
      ctx.stroke();
    });
    let lx = left + 6;
    this.series.forEach((s) => {
      ctx.fillStyle = s.color; ctx.fillRect(lx, top + 2, 10, 3);
      ctx.fillStyle = "#dde3ea"; ctx.fillText(s.label, lx + 14, top + 8);
      lx += ctx.measureText(s.label).width + 30;
    });
  }
}

const charts = [
  new Chart($("chart-speed"), [
    { key: "target_speed_kmh", label: "target", color: "#8a96a3", width: 2 },
    { key: "speed_kmh", label: "speed", color: "#58a6ff" },
  ], { min: 0, span: 10 }),
  new Chart($("chart-pressure"), [
    { key: "master_cylinder_bar", label: "master", color: "#d2a8ff" },
    { key: "front_bar", label: "front", color: "#f0883e" },
    { key: "rear_bar", label: "rear", color: "#3fb950" },
    { key: "accumulator_bar", label: "accumulator", color: "#8a96a3" },
  ], { min: 0, span: 5 }),
  new Chart($("chart-regen"), [
    { key: "regen_request_nm", label: "request", color: "#d29922" },
    { key: "regen_torque_nm", label: "actual", color: "#58a6ff" },
  ], { min: 0, span: 5 }),
  new Chart($("chart-soc"), [{ key: "soc_pct", label: "SOC", color: "#3fb950" }], { span: 0.5 }),
];

// -- the live data ----------------------------------------------------------------------------------------
let updates = 0, dirty = false, last = null;
const arrivals = [];

function fmt(v, digits) {
  return v === null || v === undefined || !isFinite(v) ? "n/a" : Number(v).toFixed(digits);
}

function show(m) {
  last = m;
  const v = m.v;
  $("t").textContent = fmt(m.t_s, 1);
  $("speed").textContent = fmt(v.speed_kmh, 1);
  $("target").textContent = fmt(v.target_speed_kmh, 1);
  $("soc").textContent = fmt(v.soc_pct, 2);
  $("plant").textContent = m.plant || "-";
  const sc = m.scenario;
  $("scenario").textContent = sc ? `${sc.name} (${sc.source})` : m.last_scenario ? `at rest (last: ${m.last_scenario.name})` : "at rest";
  const bcu = $("bcu");
  const mode = ["start-up", "active", "fail-safe"][m.bcu.mode] || String(m.bcu.mode);
  bcu.textContent = `BCU commands ${m.bcu.healthy ? "ok" : "bad"}, BCU ${mode}`;
  bcu.className = "badge " + (m.bcu.healthy && m.bcu.mode === 1 ? "ok" : m.bcu.mode === 2 || !m.bcu.healthy ? "bad" : "warn");
  const faults = m.faults || [];
  const running = faults.filter((f) => f.running);
  const fb = $("fault-badge");
  fb.textContent = running.length ? `faults: ${running.map((f) => f.name).join(", ")}` : faults.length ? `faults: ${faults.length} pending` : "no faults";
  fb.className = "badge " + (running.length ? "bad" : faults.length ? "warn" : "ok");
  const list = $("faults-active");
  list.replaceChildren(...faults.map((f) => {
    const li = document.createElement("li");
    li.textContent = `#${f.id} ${f.name} ${f.running ? "since " + fmt(f.start_s, 2) + " s" : "pending"}` + (f.for_s ? `, ${f.for_s} s` : "");
    li.dataset.fault = f.name;
    return li;
  }));
  const c = m.can;
  $("can-tx").textContent = fmt(c.tx_per_s, 0);
  $("can-rx").textContent = fmt(c.rx_per_s, 0);
  $("can-e2e").textContent = c.e2e_errors;
  $("can-timeouts").textContent = c.timeouts;
  $("can-stale").textContent = c.stale;
  $("can-dropped").textContent = c.dropped;
  const o = m.overrides || {};
  $("overrides").textContent = Object.keys(o).length ? "held: " + Object.entries(o).map(([k, x]) => `${k} ${x}`).join(", ") : "no inputs held";
  for (const chart of charts) chart.push(m.t_s, v);
  dirty = true;
}

function frame() {
  if (dirty) {
    for (const chart of charts) chart.draw();
    dirty = false;
  }
  requestAnimationFrame(frame);
}
requestAnimationFrame(frame);

function connect() {
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
  ws.onopen = () => { $("conn").textContent = "live"; $("conn").className = "badge ok"; };
  ws.onmessage = (event) => {
    updates += 1;
    const now = performance.now();
    arrivals.push(now);
    while (arrivals.length && arrivals[0] < now - 1000) arrivals.shift();
    $("updates").textContent = updates;
    $("rate").textContent = arrivals.length;
    show(JSON.parse(event.data));
  };
  ws.onclose = () => {
    $("conn").textContent = "offline"; $("conn").className = "badge bad";
    setTimeout(connect, 1000);
  };
}
connect();

// -- buttons ------------------------------------------------------------------------------------------------
const FAULTS = [
  ["sensor-open", "Sensor open circuit", { target: "pressure_sensor", kind: "open_circuit", for_s: 2 }],
  ["sensor-offset", "Sensor -3 bar", { target: "pressure_sensor", kind: "offset", bar: -3, for_s: 5 }],
  ["cmd-lost", "BCU_BrakeCmd lost", { target: "can", kind: "drop", message: "BCU_BrakeCmd", for_s: 1 }],
  ["sensor-crc", "BENCH_Sensor bad CRC", { target: "can", kind: "corrupt_crc", message: "BENCH_Sensor", for_s: 2 }],
  ["bus-silent", "Bus silent", { target: "can", kind: "silence", for_s: 1 }],
  ["motor-dead", "Motor no response", { target: "motor", kind: "no_response", for_s: 5 }],
  ["battery-full", "Battery: no charge", { target: "battery", kind: "charge_limit", limit_w: 0, for_s: 10 }],
  ["valve-stuck", "Valve stuck closed", { target: "reducing_valve", kind: "stuck_closed", for_s: 2 }],
];

for (const [id, label, fault] of FAULTS) {
  const b = document.createElement("button");
  b.id = "fault-" + id;
  b.textContent = label;
  b.title = JSON.stringify(fault);
  b.addEventListener("click", async () => {
    const r = await api("POST", "/api/faults", fault);
    say(`fault #${r.id} ${r.fault.name} at t = ${fmt(r.t_s, 2)} s`);
  });
  $("fault-buttons").appendChild(b);
}

$("fault-clear").addEventListener("click", async () => {
  const r = await api("POST", "/api/faults/clear", {});
  say(`cleared ${r.cleared.length} fault(s) at t = ${fmt(r.t_s, 2)} s`);
});
$("scenario-start").addEventListener("click", async () => {
  const r = await api("POST", "/api/scenario/start", { scenario: $("scenario-select").value });
  say(`scenario ${r.scenario} from t = ${fmt(r.start_s, 2)} s`);
});
$("scenario-stop").addEventListener("click", async () => {
  const r = await api("POST", "/api/scenario/stop", {});
  say(`scenario ${r.scenario.name} stopped at t = ${fmt(r.t_s, 2)} s`);
});
$("grade-set").addEventListener("click", async () => {
  const r = await api("POST", "/api/write", { variable: "grade_pct", value: Number($("grade").value) });
  say(`grade ${r.values.grade_pct} % at t = ${fmt(r.t_s, 2)} s`);
});
$("brake-set").addEventListener("click", async () => {
  const r = await api("POST", "/api/write", { variable: "brake_pressure_bar", value: Number($("brake").value) });
  say(`brake held at ${r.values.brake_pressure_bar} bar from t = ${fmt(r.t_s, 2)} s`);
});
$("regen").addEventListener("change", async () => {
  const r = await api("POST", "/api/write", { variable: "regen_enable", value: $("regen").checked });
  say(`regen ${r.values.regen_enable ? "enabled" : "disabled"} at t = ${fmt(r.t_s, 2)} s`);
});
$("release").addEventListener("click", async () => {
  const r = await api("POST", "/api/release", {});
  $("regen").checked = true;
  say(`released ${r.released.join(", ")} at t = ${fmt(r.t_s, 2)} s`);
});

(async function scenarios() {
  try {
    const r = await api("GET", "/api/scenarios");
    const select = $("scenario-select");
    for (const name of r.scenarios) {
      const o = document.createElement("option");
      o.value = o.textContent = name;
      if (name === "paper") o.selected = true;
      select.appendChild(o);
    }
  } catch (e) {
    /* shown by api() */
  }
})();
