// The operator view: polls the box's JSON API and draws the live images
// with their overlays, the top view, the registers and the trends. Reads
// only; the page has no control that writes anything.
"use strict";
const token = new URLSearchParams(location.search).get("token") || "";
const tq = token ? "&token=" + encodeURIComponent(token) : "";
const $ = (id) => document.getElementById(id);
const fmt = (v, d = 3, unit = "") => (v === null || v === undefined || Number.isNaN(v)) ? "—" : Number(v).toFixed(d) + unit;
const latencies = [];
window.tdh = { latencies, frames: 0 };

async function getJson(path) {
  const r = await fetch(path, { cache: "no-store" });
  if (!r.ok) throw new Error(path + ": " + r.status);
  return r.json();
}

function words(bits) {
  return bits.filter(b => b.on).map(b => b.name.replace(/_/g, " ")).join(", ") || "none set";
}

function showStatus(s) {
  const online = s.status_bits && s.status_bits.find(b => b.name === "online");
  const valid = s.status_bits && s.status_bits.find(b => b.name === "results_valid");
  const st = $("state");
  const fault = s.fault || { code: 0, name: "none" };
  if (!online || !online.on) { st.className = "pill bad"; st.textContent = "offline"; }
  else if (fault.code !== 0) { st.className = "pill " + (fault.name === "no_calibration" ? "warn" : "bad"); st.textContent = "fault"; }
  else if (valid && valid.on) { st.className = "pill ok"; st.textContent = "results valid"; }
  else { st.className = "pill warn"; st.textContent = "no result"; }
  $("fault-text").textContent = fault.code === 0 ? "no fault" : "fault " + fault.code + ": " + fault.name.replace(/_/g, " ") + (fault.description ? " (" + fault.description + ")" : "");
  $("fault-text").dataset.code = fault.code;
  $("status-words").textContent = "status " + s.status_word + ": " + words(s.status_bits || []);
  $("status-words").dataset.word = s.status_word;
  $("map-version").textContent = "map v" + s.map_version;
  $("uptime").textContent = "up " + Math.floor(s.uptime_s) + " s";
  $("rate").textContent = fmt(s.rate_hz, 1, " Hz");
  const g = s.grab_m || [], sp = s.setpoint || [], q = s.joints || [];
  const rows = [
    ["grab point x, y, z (m)", g.map(v => fmt(v, 3)).join(", ")],
    ["set-point θ1 (rad), d2 (m), θ3 (rad)", sp.map(v => fmt(v, 3)).join(", ")],
    ["encoders θ1, d2, θ3", q.map(v => fmt(v, 3)).join(", ")],
    ["gripper plane h0 (m)", fmt(s.gripper_height_m, 3)],
    ["confidence", fmt(s.detection_quality, 2)],
    ["results / frames", (s.results ?? "—") + " / " + (s.frames ?? "—")],
    ["processing latency", fmt(s.processing_latency_s * 1e3, 2, " ms")],
    ["frame ready to snapshot p99", s.latency ? fmt(s.latency.ready_to_snapshot_p99_s * 1e3, 2, " ms") : "—"],
    ["epipolar median", fmt(s.epipolar_median_px, 2, " px") + (s.model_degraded ? " — model degraded, recalibrate" : "")],
  ];
  $("result").innerHTML = rows.map(r => "<tr><td>" + r[0] + "</td><td>" + r[1] + "</td></tr>").join("");
  drawTop(s);
}

function showRegisters(r) {
  $("reg-time").textContent = "generation " + r.generation;
  const rows = [];
  for (const [block, list] of [["input", r.input], ["holding", r.holding]]) {
    for (const e of list) {
      let v;
      if (e.bits) v = "0x" + e.code.toString(16).padStart(4, "0");
      else if (e.text !== undefined) v = e.text;
      else v = e.valid ? (Math.abs(e.value) >= 1000 || Number.isInteger(e.value) ? String(e.value) : e.value.toFixed(4)) + (e.unit ? " " + e.unit : "") : "invalid";
      rows.push('<tr class="' + block + (e.valid ? "" : " invalid") + '" data-name="' + e.name + '" data-code="' + e.code + '"><td>' +
                e.reference + "</td><td>" + e.name + "</td><td>" + v + "</td><td>" + e.code + "</td></tr>");
    }
  }
  document.querySelector("#registers tbody").innerHTML = rows.join("");
}

function showCalibration(c) {
  $("calib-bar").style.width = Math.max(0, Math.min(100, c.progress_percent || 0)) + "%";
  const mm = (f, k) => f ? fmt(f[k] * 1e3, 1, " mm") : "—";
  const rows = [
    ["phase", (c.phase || "—").replace(/_/g, " ")],
    ["progress", fmt(c.progress_percent, 0, " %") + ", " + c.samples + " samples"],
    ["frames rejected / seen", (c.frames_rejected ?? 0) + " / " + (c.frames_seen ?? 0)],
    ["last calibration mean / max / rms", c.last ? mm(c.last, "mae_m") + " / " + mm(c.last, "max_m") + " / " + mm(c.last, "rms_m") + " (" + c.last.holdout_points + " held-out points)" : "—"],
    ["active model (" + (c.method || "none") + ")", c.active_model ? mm(c.active_model, "mae_m") + " / " + mm(c.active_model, "max_m") : "—"],
  ];
  if (c.message) rows.push(["message", c.message]);
  $("calibration").innerHTML = rows.map(r => "<tr><td>" + r[0] + "</td><td>" + r[1] + "</td></tr>").join("");
}

function spark(id, t, v, scale = 1) {
  const c = $(id), x = c.getContext("2d");
  x.clearRect(0, 0, c.width, c.height);
  const pts = v.map((y, i) => [t[i], y === null ? null : y * scale]).filter(p => p[1] !== null);
  x.fillStyle = "#8a94a3"; x.font = "11px sans-serif";
  if (!pts.length) { x.fillText("no data yet", 6, 30); return; }
  let lo = Math.min(...pts.map(p => p[1])), hi = Math.max(...pts.map(p => p[1]));
  if (hi - lo < 1e-9) { hi += 1; lo -= 1; }
  x.strokeStyle = "#27d3ff"; x.lineWidth = 1.5; x.beginPath();
  pts.forEach((p, i) => { const px = c.width * (1 + p[0] / 3600), py = c.height - 4 - (c.height - 8) * (p[1] - lo) / (hi - lo); i ? x.lineTo(px, py) : x.moveTo(px, py); });
  x.stroke();
  x.fillText(pts[pts.length - 1][1].toFixed(2), c.width - 40, 12);
}

function showTrends(tr) {
  spark("tr-rate", tr.t_s, tr.rate_hz);
  spark("tr-lat", tr.t_s, tr.latency_p99_s, 1e3);
  spark("tr-epi", tr.t_s, tr.epipolar_px);
  spark("tr-conf", tr.t_s, tr.confidence);
}

function drawTop(s) {
  const c = $("top"), x = c.getContext("2d"), W = c.width, H = c.height;
  // {0}: x right, y forward; 3.2 m across, the base near the bottom.
  const span = 3.2, k = W / span, X = v => W / 2 + v * k, Y = v => H - 30 - v * k;
  x.clearRect(0, 0, W, H);
  x.strokeStyle = "#222a34"; x.lineWidth = 1;
  for (let m = -1.5; m <= 1.5; m += 0.5) { x.beginPath(); x.moveTo(X(m), 0); x.lineTo(X(m), H); x.stroke(); }
  for (let m = 0; m <= 3; m += 0.5) { x.beginPath(); x.moveTo(0, Y(m)); x.lineTo(W, Y(m)); x.stroke(); }
  x.fillStyle = "#8a94a3"; x.font = "11px sans-serif"; x.fillText("0.5 m grid", 6, 14);
  if (s.reach) {  // reach of the gripper: d2 + a3 around the base
    x.strokeStyle = "#2f3b48"; x.setLineDash([4, 4]);
    for (const r of [s.reach.d2_min_m, s.reach.d2_max_m + s.reach.a3_m]) { x.beginPath(); x.arc(X(0), Y(0), r * k, Math.PI, 2 * Math.PI); x.stroke(); }
    x.setLineDash([]);
  }
  if (s.workspace) {
    const w = s.workspace; x.fillStyle = "rgba(59,75,94,0.45)"; x.strokeStyle = "#4e6680";
    x.fillRect(X(w.x0[0]), Y(w.y0[1]), (w.x0[1] - w.x0[0]) * k, (w.y0[1] - w.y0[0]) * k);
    x.strokeRect(X(w.x0[0]), Y(w.y0[1]), (w.x0[1] - w.x0[0]) * k, (w.y0[1] - w.y0[0]) * k);
  }
  x.fillStyle = "#c9d1d9"; x.beginPath(); x.arc(X(0), Y(0), 0.12 * k, 0, 2 * Math.PI); x.fill();  // torso
  const arm = (a, col, width) => { if (!a) return; x.strokeStyle = col; x.lineWidth = width; x.beginPath(); x.moveTo(X(0), Y(0)); x.lineTo(X(a.wrist[0]), Y(a.wrist[1])); x.lineTo(X(a.gripper[0]), Y(a.gripper[1])); x.stroke();
    x.fillStyle = col; x.beginPath(); x.arc(X(a.gripper[0]), Y(a.gripper[1]), 4, 0, 2 * Math.PI); x.fill(); };
  arm(s.arm_setpoint, "#2fbf71", 2);
  arm(s.arm, "#c9d1d9", 5);
  const g = s.grab_m || [];
  if (g[0] !== null && g[0] !== undefined) { x.fillStyle = "#ff3fa4"; x.beginPath(); x.arc(X(g[0]), Y(g[1]), 6, 0, 2 * Math.PI); x.fill(); }
}

function poly(x, pts, sx, sy) { if (!pts || pts.length < 2) return; x.beginPath(); pts.forEach((p, i) => i ? x.lineTo(p[0] * sx, p[1] * sy) : x.moveTo(p[0] * sx, p[1] * sy)); x.stroke(); }

function drawCam(canvas, bmp, ov, side) {
  const x = canvas.getContext("2d");
  if (canvas.width !== bmp.width) { canvas.width = bmp.width; canvas.height = bmp.height; }
  x.drawImage(bmp, 0, 0);
  const o = ov.sides[side] || {}, sx = canvas.width / (ov.width || canvas.width), sy = canvas.height / (ov.height || canvas.height);
  x.lineWidth = 2;
  x.strokeStyle = "#ffd23f"; (o.edges || []).forEach(e => poly(x, e, sx, sy));
  x.strokeStyle = "#27d3ff"; poly(x, o.axis, sx, sy);
  if (o.grab) { x.strokeStyle = "#ff3fa4"; x.lineWidth = 3; x.beginPath(); x.arc(o.grab[0] * sx, o.grab[1] * sy, 9, 0, 2 * Math.PI); x.stroke();
    x.beginPath(); x.moveTo(o.grab[0] * sx - 16, o.grab[1] * sy); x.lineTo(o.grab[0] * sx + 16, o.grab[1] * sy); x.stroke(); }
  if (o.leds) { x.strokeStyle = "#7cff4f"; x.fillStyle = "#7cff4f"; x.font = "12px sans-serif";
    o.leds.forEach((p, i) => { x.beginPath(); x.arc(p[0] * sx, p[1] * sy, 7, 0, 2 * Math.PI); x.stroke(); x.fillText(String(i + 1), p[0] * sx + 9, p[1] * sy - 6); }); }
}

async function liveLoop() {
  for (;;) {
    const t0 = performance.now();
    try {
      const ov = await getJson("/api/live?" + tq.slice(1));
      if (ov.frame !== null && ov.frame !== window.tdh.lastFrame) {
        const tAsk = performance.now();
        const [l, r] = await Promise.all(["left", "right"].map(async side => {
          const res = await fetch("/api/image?side=" + side + "&frame=" + ov.frame + tq, { cache: "no-store" });
          if (!res.ok) throw new Error("image " + res.status);
          return createImageBitmap(await res.blob());
        }));
        drawCam($("cam-left"), l, ov, "left");
        drawCam($("cam-right"), r, ov, "right");
        await new Promise(res => requestAnimationFrame(() => res()));
        // Capture to pixels: the frame's age when the box answered, plus the
        // time from that answer to the frame being drawn.
        const ms = ov.age_s * 1e3 + (performance.now() - tAsk);
        latencies.push(ms); if (latencies.length > 600) latencies.shift();
        const sorted = [...latencies].sort((a, b) => a - b), q = p => sorted[Math.min(sorted.length - 1, Math.floor(p * sorted.length))];
        $("latency").textContent = "p50 " + q(0.5).toFixed(0) + " ms, p99 " + q(0.99).toFixed(0) + " ms";
        $("latency").dataset.p50 = q(0.5); $("latency").dataset.p99 = q(0.99);
        window.tdh.lastFrame = ov.frame; window.tdh.lastOverlay = ov; window.tdh.frames++;
        document.body.dataset.frames = window.tdh.frames;
        $("cap-left").textContent = $("cap-right").textContent = "frame " + ov.frame;
        $("det-state").textContent = ov.calibrating ? "calibration: " + ((ov.sides.left.leds || []).length) + " of " + ov.leds_expected + " LEDs" : (ov.pipe_found ? "pipe found" : "no pipe" + (ov.why ? " (" + ov.why + ")" : ""));
        $("det-quality").textContent = fmt(ov.quality, 2);
        $("det-epipolar").textContent = fmt(ov.epipolar_px, 2, " px");
      }
    } catch (e) {
      $("det-state").textContent = String(e.message || e);
    }
    await new Promise(res => setTimeout(res, Math.max(0, 100 - (performance.now() - t0))));  // at most 10 Hz
  }
}

async function poll(fn, path, period) {
  for (;;) {
    try { fn(await getJson(path)); } catch (e) { $("state").className = "pill unknown"; $("state").textContent = "no connection"; }
    await new Promise(r => setTimeout(r, period));
  }
}

function showImageLog(l) {
  if (!l.enabled) { $("imagelog-summary").textContent = "off (web.image_log.enabled)"; return; }
  $("imagelog-summary").textContent = l.entries.length + " entries, " + (l.bytes / 1048576).toFixed(1) + " of " +
    (l.quota_bytes / 1048576).toFixed(0) + " MB; " + l.written + " written, " + l.deleted + " deleted by the quota, " + l.dropped + " dropped";
  const f = (e, file) => '<a href="/api/imagelog/file?entry=' + encodeURIComponent(e.name) + "&file=" + file + tq + '">' + file + "</a>";
  $("imagelog").querySelector("tbody").innerHTML = l.entries.slice(0, 100).map(e => {
    const m = e.name.match(/^(\d{4})(\d\d)(\d\d)T(\d\d)(\d\d)(\d\d)Z\d+-(\d+)-/) || [];
    return '<tr data-entry="' + e.name + '"><td>' + (m[1] ? m[1] + "-" + m[2] + "-" + m[3] + " " + m[4] + ":" + m[5] + ":" + m[6] : e.name) +
      "</td><td>" + (m[7] || "") + "</td><td>" + e.reason.replace(/_/g, " ") + "</td><td>" + (e.bytes / 1024).toFixed(0) + " kB</td><td>" +
      [f(e, "left.png"), f(e, "right.png"), f(e, "result.json"), f(e, "model.yaml")].join(" ") + "</td></tr>";
  }).join("");
}

poll(s => { showStatus(s); document.body.dataset.statusAt = Date.now(); }, "/api/status", 500);
poll(r => { showRegisters(r); document.body.dataset.registersAt = Date.now(); }, "/api/registers", 500);
poll(showCalibration, "/api/calibration", 1000);
poll(showTrends, "/api/trends", 5000);
poll(l => { const p = $("log"); p.textContent = l.lines.slice().reverse().join("\n"); }, "/api/log", 2000);
poll(showImageLog, "/api/imagelog", 3000);
liveLoop();
