// The live view's page: plots (uPlot) and tables fed by the server's event stream
// (/events); fault injection through POST /api/fault. No build step: plain script.
"use strict";

const MAX_POINTS = 3000; // per series, the oldest dropped first
const COLORS = ["#2e6bd6", "#c0392b", "#1e8449", "#8e44ad", "#d68910", "#17a589",
  "#7f8c8d", "#a93226", "#2874a6", "#b7950b", "#6c3483", "#117864"];

const view = (window.aeaView = { updates: 0, lastT: -Infinity, plots: {}, layout: null, acks: [] });

function el(id) { return document.getElementById(id); }
function fmt(v, d) { return v === null || v === undefined || Number.isNaN(v) ? "-" : Number(v).toFixed(d); }

function makePlot(target, names, extra) {
  const series = [{ label: "t (s)" }];
  names.forEach((n, i) => series.push({ label: n, stroke: COLORS[i % COLORS.length], width: 1.5, points: { show: false }, scale: (extra && extra.scaleOf && extra.scaleOf(n)) || "y" }));
  const opts = {
    width: Math.max(520, el(target).clientWidth || 700), height: 210,
    series, legend: { live: false },
    scales: { x: { time: false } },
    axes: (extra && extra.axes) || [{}, {}],
    cursor: { drag: { x: false, y: false } },
  };
  const data = [[]].concat(names.map(() => []));
  const u = new uPlot(opts, data, el(target));
  return { u, names, data };
}

function pushRows(plot, rows, cols, extraFn) {
  for (const r of rows) {
    plot.data[0].push(r[0]);
    plot.names.forEach((n, i) => {
      const v = extraFn && extraFn(n) !== undefined ? extraFn(n) : r[cols[n]];
      plot.data[i + 1].push(v === null ? null : v);
    });
  }
  const over = plot.data[0].length - MAX_POINTS;
  if (over > 0) plot.data.forEach((s) => s.splice(0, over));
}

function table(id, pairs) {
  el(id).innerHTML = pairs.map(([k, v]) => `<tr><th>${k}</th><td>${v}</td></tr>`).join("");
}

function flags(list) {
  return list && list.length ? list.map((f) => `<span class="flag">${f}</span>`).join("") : '<span class="ok">none</span>';
}

function setup(L) {
  view.layout = L;
  el("title").textContent = "aea-hil live view: " + L.title;
  el("threshold").textContent = fmt(L.threshold_kw, 1);
  const g = L.layout;
  view.cols = {};
  g.columns.forEach((c, i) => (view.cols[c] = i));
  view.plots.power = makePlot("plot-power", g.power.concat(L.threshold_kw !== null ? ["threshold_kw"] : []));
  view.plots.channelPower = makePlot("plot-channel-power", g.channel_power);
  view.plots.channelVoltage = makePlot("plot-channel-voltage", g.channel_voltage);
  view.plots.cabin = makePlot("plot-cabin", g.cabin_temp.concat(g.cabin_pressure), {
    scaleOf: (n) => (g.cabin_pressure.includes(n) ? "mbar" : "y"),
    axes: [{}, { label: "degC" }, { side: 1, scale: "mbar", label: "mbar", grid: { show: false } }],
  });
  const sel = el("fault-kind");
  for (const k of L.fault_kinds) {
    if (k.applier === "NONE" && k.name !== "CLEAR") continue; // RESERVED: nobody applies it
    const o = document.createElement("option");
    o.value = k.name; o.textContent = `${k.name} (${k.applier.toLowerCase()})`;
    sel.appendChild(o);
  }
  el("inject").disabled = !L.can;
  el("inject").onclick = inject;
}

function onEvent(ev) {
  const m = JSON.parse(ev.data);
  const cols = view.cols;
  const rows = m.rows.filter((r) => r[0] !== null && r[0] > view.lastT);
  if (rows.length) {
    view.lastT = rows[rows.length - 1][0];
    const thr = view.layout.threshold_kw;
    pushRows(view.plots.power, rows, cols, (n) => (n === "threshold_kw" ? thr : undefined));
    pushRows(view.plots.channelPower, rows, cols);
    pushRows(view.plots.channelVoltage, rows, cols);
    pushRows(view.plots.cabin, rows, cols);
    for (const p of Object.values(view.plots)) p.u.setData(p.data);
    const last = rows[rows.length - 1];
    el("sim-t").textContent = fmt(last[0], 1);
    el("power-now").textContent = fmt(last[cols.total_power_kw], 1);
    const modes = view.layout.ecs_modes;
    const mode = (n) => (last[cols[n]] === null || last[cols[n]] === undefined ? "-" : modes[last[cols[n]]] || last[cols[n]]);
    view.ecsTrace = [
      ["mode (trace)", mode("ecs_mode")],
      ["mode commanded", mode("ecs_mode_cmd")],
      ["lowest mode allowed", mode("ecs_min_mode_allowed")],
      ["trace flags", flags(view.layout.layout.ecs.filter((c) => !c.includes("mode") && last[cols[c]] > 0.5))],
    ];
  }
  view.updates += 1;
  el("updates").textContent = view.updates;
  status(m.status);
}

function status(s) {
  const ecs = s.ecs;
  table("ecs", (view.ecsTrace || []).concat([
    ["ECS_Status mode", ecs.mode || "-"],
    ["ECS_Status flags", flags(ecs.flags)],
  ]));
  const ems = s.ems;
  const hbOk = ems.heartbeat_age_ms !== null && ems.heartbeat_age_ms < 500;
  table("ems", [
    ["state (heartbeat)", ems.state || "-"],
    ["heartbeat age ms", `<span class="${hbOk ? "ok" : "bad"}">${fmt(ems.heartbeat_age_ms, 0)}</span>`],
    ["uptime s", fmt(ems.uptime_s, 2)],
    ["degraded / overload", flags(ems.flags)],
    ["shed channels", fmt(ems.shed_channels, 0)],
    ["ECS mode commanded", ems.ecs_mode_cmd || "-"],
  ]);
  el("channels").innerHTML = s.channels.filter((c) => c.frames > 0).map((c) =>
    `<tr><td>${c.name}</td><td>${fmt(c.power_kw, 2)}</td><td>${fmt(c.voltage_v, 1)}</td><td>${fmt(c.current_a, 1)}</td></tr>`).join("");
  el("nodes").innerHTML = Object.entries(s.nodes).map(([n, h]) =>
    `<tr><td>${n}</td><td>${h.frames}</td><td class="${h.silent_ms > 1000 ? "bad" : ""}">${fmt(h.silent_ms, 0)}</td>` +
    `<td class="${h.e2e_errors ? "bad" : ""}">${h.e2e_errors}</td><td>${h.e2e_lost}</td></tr>`).join("");
  const t = s.timing;
  el("rtf").textContent = fmt(t.realtime_factor, 2);
  table("timing", [
    ["real-time factor (2 s)", fmt(t.realtime_factor, 3)],
    ["telemetry records / s", fmt(t.records_per_s, 1)],
    ["longest record gap ms", fmt(t.max_record_gap_ms, 1)],
    ["CAN frames / s", fmt(t.can_frames_per_s, 0)],
    ["records / frames in all", `${t.records} / ${t.can_frames}`],
    ["viewers", t.viewers],
    ["events sent / dropped", `${t.events_sent} / ${t.events_dropped}`],
  ].concat(s.bus_error ? [["bus", `<span class="bad">${s.bus_error}</span>`]] : [])
   .concat(s.telemetry_error ? [["telemetry", `<span class="bad">${s.telemetry_error}</span>`]] : []));
  view.acks = s.acks;
  el("faults").innerHTML = s.sent.slice().reverse().map((f) => {
    const acks = s.acks.filter((a) => a.seq === f.seq && a.kind === f.kind);
    const txt = acks.length ? acks.map((a) => `<span class="ack" data-status="${a.status}">${a.status} by ${a.applier} at ${fmt(a.at_s, 2)}</span>`).join(", ") : '<span class="muted">none yet</span>';
    return `<tr data-seq="${f.seq}"><td>${f.seq}</td><td>${f.kind}</td><td>${fmt(f.at_s, 2)}</td><td class="acks">${txt}</td></tr>`;
  }).join("");
}

async function inject() {
  const body = {
    kind: el("fault-kind").value,
    target: Number(el("fault-target").value),
    param: Number(el("fault-param").value),
    duration_s: Number(el("fault-duration").value),
  };
  const r = await fetch("/api/fault", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });
  const j = await r.json();
  el("fault-result").textContent = r.ok ? `sent ${j.kind} as FaultSeq ${j.seq}` : `refused: ${j.error}`;
  el("fault-result").className = r.ok ? "ok" : "bad";
  view.lastInjected = r.ok ? j.seq : null;
}

fetch("/api/layout").then((r) => r.json()).then((L) => {
  setup(L);
  const es = new EventSource("/events");
  es.onmessage = onEvent;
  es.onopen = () => { el("conn").textContent = "live"; el("conn").className = "ok"; };
  es.onerror = () => { el("conn").textContent = "reconnecting"; el("conn").className = "bad"; };
});
