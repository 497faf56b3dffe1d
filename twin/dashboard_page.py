"""The dashboard's one page: HTML, CSS and a small canvas plotter, no external scripts.

It opens ``/events`` (Server-Sent Events), keeps the last 600 steps and redraws on every
update. Element ids the tests read: ``updates`` (updates received), ``steps``,
``steps-per-s``, ``received``, ``dropped``, ``late``, ``malformed``, ``last-pressure``,
``last-model-x`` .. ``last-meas-z``, ``alarm-count`` and the rows of ``alarm-list``.
"""

PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>spa-twin live</title>
<style>
body{font-family:system-ui,sans-serif;margin:12px;background:#fafafa;color:#222}
h1{font-size:18px;margin:0 0 8px}
.row{display:flex;gap:12px;flex-wrap:wrap}
.card{background:#fff;border:1px solid #ddd;border-radius:6px;padding:8px}
.stat b{display:inline-block;min-width:70px}
canvas{width:460px;height:150px}
table{border-collapse:collapse;font-size:12px}
td,th{border-bottom:1px solid #eee;padding:2px 6px;text-align:left}
.legend span{margin-right:10px;font-size:12px}
.fault{color:#c00;font-weight:bold}
</style></head><body>
<h1>spa-twin live: model, simulator and measurement</h1>
<div class="row">
 <div class="card stat" id="rates">
  <div><b>steps</b> <span id="steps">0</span></div>
  <div><b>steps/s</b> <span id="steps-per-s">0</span></div>
  <div><b>received</b> <span id="received">0</span></div>
  <div><b>dropped</b> <span id="dropped">0</span></div>
  <div><b>late</b> <span id="late">0</span></div>
  <div><b>malformed</b> <span id="malformed">0</span></div>
  <div><b>updates</b> <span id="updates">0</span> (<span id="updates-per-s">0</span>/s)</div>
  <div><b>state</b> <span id="state">connecting</span></div>
 </div>
 <div class="card stat">
  <div><b>pressure</b> <span id="last-pressure">-</span> MPa</div>
  <div><b>model</b> <span id="last-model-x">-</span> / <span id="last-model-y">-</span> /
   <span id="last-model-z">-</span> mm</div>
  <div><b>simulator</b> <span id="last-sim-x">-</span> / <span id="last-sim-y">-</span> /
   <span id="last-sim-z">-</span> mm</div>
  <div><b>measured</b> <span id="last-meas-x">-</span> / <span id="last-meas-y">-</span> /
   <span id="last-meas-z">-</span> mm</div>
  <div class="legend"><span style="color:#e67e22">&#9632; model</span>
   <span style="color:#2c7bb6">&#9632; simulator</span>
   <span style="color:#777">&#9632; measurement</span>
   <span style="color:#c00">&#9632; alarm on</span></div>
 </div>
 <div class="card" style="min-width:380px">
  <div><b>alarms</b> (<span id="alarm-count">0</span> events)</div>
  <table><thead><tr><th>step</th><th>kind</th><th>channel</th><th>lane</th>
   <th>residual mm</th><th>CUSUM</th></tr></thead><tbody id="alarm-list"></tbody></table>
 </div>
</div>
<div class="row">
 <div class="card"><div>pressure (MPa)</div>
  <canvas id="c-p" width="460" height="150"></canvas></div>
 <div class="card"><div>x (mm)</div><canvas id="c-x" width="460" height="150"></canvas></div>
 <div class="card"><div>y (mm)</div><canvas id="c-y" width="460" height="150"></canvas></div>
 <div class="card"><div>z (mm)</div><canvas id="c-z" width="460" height="150"></canvas></div>
 <div class="card"><div>model - measurement x (mm), band: normal &plusmn; 3&sigma;</div>
  <canvas id="r-x" width="460" height="150"></canvas></div>
 <div class="card"><div>model - measurement y (mm)</div>
  <canvas id="r-y" width="460" height="150"></canvas></div>
 <div class="card"><div>model - measurement z (mm)</div>
  <canvas id="r-z" width="460" height="150"></canvas></div>
</div>
<script>
const KEEP = 600, steps = [], alarms = [];
let updates = 0, t0 = performance.now();
const $ = id => document.getElementById(id);
const fmt = v => v === null || v === undefined ? "-" : v.toFixed(2);

function plot(id, series, opts) {
  const c = $(id), g = c.getContext("2d"), W = c.width, H = c.height, n = steps.length;
  g.clearRect(0, 0, W, H);
  if (!n) return;
  let lo = Infinity, hi = -Infinity;
  for (const s of series) for (const v of s.values) if (v !== null) {
    lo = Math.min(lo, v); hi = Math.max(hi, v); }
  if (!isFinite(lo)) return;
  if (hi - lo < 1e-6) { lo -= 0.5; hi += 0.5; }
  const pad = 0.06 * (hi - lo); lo -= pad; hi += pad;
  const X = i => 34 + (W - 38) * i / Math.max(KEEP - 1, 1);
  const Y = v => H - 4 - (H - 8) * (v - lo) / (hi - lo);
  g.fillStyle = "#999"; g.font = "10px sans-serif";
  g.fillText(hi.toFixed(1), 0, 10); g.fillText(lo.toFixed(1), 0, H - 4);
  g.fillStyle = "rgba(200,0,0,0.12)";
  steps.forEach((s, i) => { if (s.alarm) g.fillRect(X(i) - 1, 0, 2, H); });
  if (opts && opts.band) {
    const [blo, bhi] = opts.band; g.fillStyle = "rgba(44,123,182,0.15)"; g.beginPath();
    let started = false;
    blo.forEach((v, i) => {
      if (v === null) return;
      if (started) g.lineTo(X(i), Y(v)); else g.moveTo(X(i), Y(v));
      started = true;
    });
    for (let i = bhi.length - 1; i >= 0; i--) if (bhi[i] !== null) g.lineTo(X(i), Y(bhi[i]));
    g.fill();
  }
  for (const s of series) {
    g.strokeStyle = s.color; g.fillStyle = s.color; g.lineWidth = 1.2; g.beginPath();
    let up = false;
    s.values.forEach((v, i) => {
      if (v === null) { up = false; return; }
      if (s.dots) { g.fillRect(X(i) - 1, Y(v) - 1, 2, 2); return; }
      if (!up) { g.moveTo(X(i), Y(v)); up = true; }
      else { if (s.stairs) g.lineTo(X(i), Y(s.values[i - 1] ?? v)); g.lineTo(X(i), Y(v)); }
    });
    if (!s.dots) g.stroke();
  }
}

function redraw() {
  plot("c-p", [{values: steps.map(s => s.p), color: "#222", stairs: true}]);
  ["x", "y", "z"].forEach((a, j) => {
    plot("c-" + a, [{values: steps.map(s => s.meas[j]), color: "#777", dots: true},
                    {values: steps.map(s => s.sim[j]), color: "#2c7bb6"},
                    {values: steps.map(s => s.model[j]), color: "#e67e22"}]);
    plot("r-" + a, [{values: steps.map(s => s.res[j]), color: "#444"}],
         {band: [steps.map(s => s.lo ? s.lo[j] : null), steps.map(s => s.hi ? s.hi[j] : null)]});
  });
}

function onUpdate(u) {
  updates += 1;
  for (const s of u.steps) steps.push(s);
  if (steps.length > KEEP) steps.splice(0, steps.length - KEEP);
  const body = $("alarm-list");
  for (const e of u.events) {
    alarms.push(e);
    const tr = document.createElement("tr");
    if (e.kind === "fault") tr.className = "fault";
    tr.innerHTML = `<td>${e.k}</td><td>${e.kind}</td><td>${e.channel}</td><td>${e.lane}</td>` +
                   `<td>${fmt(e.residual_mm)}</td><td>${fmt(e.statistic)}</td>`;
    body.prepend(tr);
    while (body.children.length > 20) body.removeChild(body.lastChild);
  }
  const c = u.counts || {};
  $("steps").textContent = c.steps ?? 0;
  $("steps-per-s").textContent = u.steps_per_s.toFixed(0);
  for (const k of ["received", "dropped", "late", "malformed"]) $(k).textContent = c[k] ?? 0;
  $("updates").textContent = updates;
  $("updates-per-s").textContent = (updates / ((performance.now() - t0) / 1000)).toFixed(1);
  $("alarm-count").textContent = alarms.length;
  $("state").textContent = u.finished ? "stream ended" : "live";
  const last = steps[steps.length - 1];
  if (last) {
    $("last-pressure").textContent = fmt(last.p);
    ["x", "y", "z"].forEach((a, j) => {
      $("last-model-" + a).textContent = fmt(last.model[j]);
      $("last-sim-" + a).textContent = fmt(last.sim[j]);
      $("last-meas-" + a).textContent = fmt(last.meas[j]);
    });
  }
  if (u.steps.length || u.events.length) redraw();
}

const source = new EventSource("events");
source.onmessage = m => onUpdate(JSON.parse(m.data));
source.onerror = () => { $("state").textContent = "disconnected"; };
</script></body></html>
"""
