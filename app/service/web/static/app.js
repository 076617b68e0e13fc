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
    ["epipolar monitor median (LEDs)", fmt(s.epipolar_median_px, 2, " px") + (s.model_degraded ? " — model degraded, recalibrate" : "")],
    ["racked stands seen", (s.stands || []).length],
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

// Error colour: green at 0, yellow at half the scale, red at the scale and above.
function errColour(v, scale) {
  const t = Math.max(0, Math.min(1, v / scale));
  const r = t < 0.5 ? Math.round(510 * t) : 255, g = t < 0.5 ? 210 : Math.round(210 * (2 - 2 * t));
  return "rgb(" + r + "," + g + ",60)";
}

// The last calibration's error map: each held-out LED drawn at its place in
// the base frame {0}, seen from above, coloured by its 3-D error.
let errorMap = null;
function drawErrorMap(m) {
  const svg = $("calib-map");
  if (!m || !m.points || !m.points.length) {
    svg.innerHTML = '<text x="10" y="24" class="note">' + (m ? "the last calibration has no held-out point" : "no calibration since the box started") + "</text>";
    svg.dataset.points = 0; $("calib-map-note").textContent = ""; return;
  }
  const W = 460, H = 300, pad = 34, ex = m.extent_m;
  const sx = (ex.x[1] - ex.x[0]) || 0.1, sy = (ex.y[1] - ex.y[0]) || 0.1;
  const k = Math.min((W - 2 * pad) / sx, (H - 2 * pad) / sy);
  const X = v => pad + (v - ex.x[0]) * k + (W - 2 * pad - sx * k) / 2, Y = v => H - pad - (v - ex.y[0]) * k - (H - 2 * pad - sy * k) / 2;
  const scale = Math.max(1e-4, m.max_kept_m);  // m
  const pts = m.points.slice().sort((a, b) => a[3] - b[3]);  // the largest errors drawn last, on top
  let out = "";
  for (let g = Math.ceil(ex.x[0] * 10) / 10; g <= ex.x[1] + 1e-9; g += 0.1) out += '<line class="grid" x1="' + X(g) + '" x2="' + X(g) + '" y1="' + (pad - 8) + '" y2="' + (H - pad + 8) + '"/><text class="tick" x="' + X(g) + '" y="' + (H - 8) + '">' + g.toFixed(1) + "</text>";
  for (let g = Math.ceil(ex.y[0] * 10) / 10; g <= ex.y[1] + 1e-9; g += 0.1) out += '<line class="grid" y1="' + Y(g) + '" y2="' + Y(g) + '" x1="' + (pad - 8) + '" x2="' + (W - pad + 8) + '"/><text class="tick" x="2" y="' + (Y(g) + 4) + '">' + g.toFixed(1) + "</text>";
  for (const p of pts) {
    const e = p[3] / 1e4, cls = p[7] ? "held left-out" : "held";
    out += '<circle class="' + cls + '" cx="' + X(p[0] / 1e3).toFixed(1) + '" cy="' + Y(p[1] / 1e3).toFixed(1) + '" r="' + (p[7] ? 4 : 3) +
      '" fill="' + (p[7] ? "none" : errColour(e, scale)) + '" data-error-mm="' + (e * 1e3).toFixed(2) + '"><title>(' + (p[0] / 1e3).toFixed(3) + ", " +
      (p[1] / 1e3).toFixed(3) + ", " + (p[2] / 1e3).toFixed(3) + ") m: " + (e * 1e3).toFixed(2) + " mm" + (p[7] ? ", left out of the test" : "") + "</title></circle>";
  }
  // Colour bar
  for (let i = 0; i < 10; i++) out += '<rect x="' + (W - 150 + i * 12) + '" y="6" width="12" height="8" fill="' + errColour((i + 0.5) / 10 * scale, scale) + '"/>';
  out += '<text class="tick" x="' + (W - 176) + '" y="14">0</text><text class="tick" x="' + (W - 28) + '" y="14">' + (scale * 1e3).toFixed(1) + " mm</text>";
  out += '<text class="tick" x="' + (W / 2 - 10) + '" y="' + (H - 20) + '">x0 (m)</text><text class="tick" x="2" y="' + (pad - 14) + '">y0 (m)</text>';
  svg.innerHTML = out;
  svg.dataset.points = pts.length;
  svg.dataset.id = m.id;
  const left = pts.filter(p => p[7]).length;
  $("calib-map-note").textContent = pts.length + " held-out LED positions of the " + m.method + " model" + (m.accepted_model ? "" : " (not installed)") +
    ", seen from above; colour: 3-D error" + (left ? "; " + left + " open circles left out of the test as failed measurements" : "");
}

function showCalibration(c) {
  $("calib-bar").style.width = Math.max(0, Math.min(100, c.progress_percent || 0)) + "%";
  const mm = (f, k) => f ? fmt(f[k] * 1e3, 1, " mm") : "—";
  const rows = [
    ["phase", (c.phase || "—").replace(/_/g, " ")],
    ["progress", fmt(c.progress_percent, 0, " %") + ", " + c.samples + " samples"],
    ["frames rejected / seen", (c.frames_rejected ?? 0) + " / " + (c.frames_seen ?? 0)],
    ["last calibration mean / max / rms", c.last ? mm(c.last, "mae_m") + " / " + mm(c.last, "max_m") + " / " + mm(c.last, "rms_m") + " (" + c.last.holdout_points + " held-out points)" : "—"],
    ["active model (" + (c.method || "none") + ") mean / max / std", c.active_model ? mm(c.active_model, "mae_m") + " / " + mm(c.active_model, "max_m") + " / " + mm(c.active_model, "std_m") + " (" + c.active_model.holdout_points + " held-out points)" : "—"],
    ["active model reprojection rms, solve samples", c.active_model ? fmt(c.active_model.rms_reproj_px, 2, " px") + ", " + c.active_model.samples : "—"],
  ];
  if (c.message) rows.push(["message", c.message]);
  $("calibration").innerHTML = rows.map(r => "<tr><td>" + r[0] + "</td><td>" + r[1] + "</td></tr>").join("");
  const m = c.error_map;
  if (!m) { if (errorMap !== false) { errorMap = false; drawErrorMap(null); } }
  else if (m.points) { errorMap = m; drawErrorMap(m); }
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
  // The stands racked beside the workspace, where the detector has seen them
  // cross the gripper plane (drawn to scale, 73 mm).
  x.strokeStyle = "#d9a066"; x.fillStyle = "rgba(217,160,102,0.35)"; x.lineWidth = 1.5;
  for (const st of s.stands || []) { x.beginPath(); x.arc(X(st.x_m), Y(st.y_m), Math.max(4, 0.0365 * k), 0, 2 * Math.PI); x.fill(); x.stroke(); }
  $("top").dataset.stands = (s.stands || []).length;
  const g = s.grab_m || [];
  if (g[0] !== null && g[0] !== undefined) { x.fillStyle = "#ff3fa4"; x.beginPath(); x.arc(X(g[0]), Y(g[1]), 6, 0, 2 * Math.PI); x.fill(); }
}

function poly(x, pts, sx, sy) { if (!pts || pts.length < 2) return; x.beginPath(); pts.forEach((p, i) => i ? x.lineTo(p[0] * sx, p[1] * sy) : x.moveTo(p[0] * sx, p[1] * sy)); x.stroke(); }

// bmp: the frame pair's image, left above right; this side's part of it.
function drawCam(canvas, bmp, ov, side) {
  const x = canvas.getContext("2d");
  const top = side === "left" ? 0 : ov.height, w = bmp.width, h = side === "left" ? ov.height : bmp.height - ov.height;
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  x.drawImage(bmp, 0, top, w, h, 0, 0, w, h);
  const o = ov.sides[side] || {}, sx = canvas.width / (ov.width || canvas.width), sy = canvas.height / (ov.height || canvas.height);
  x.lineWidth = 1; x.setLineDash([3, 5]); x.strokeStyle = "rgba(255,255,255,0.55)"; (o.silhouette || []).forEach(e => poly(x, e, sx, sy)); x.setLineDash([]);
  x.lineWidth = 2;
  x.strokeStyle = "#ffd23f"; (o.edges || []).forEach(e => poly(x, e, sx, sy));
  x.strokeStyle = "#27d3ff"; poly(x, o.axis, sx, sy);
  // Epipolar pairs: the point in the left image; in the right, the left
  // point's epipolar line and the point found, with its distance to the line.
  x.font = "12px sans-serif";
  for (const e of ov.epipolar || []) {
    const p = side === "left" ? e.left : e.right;
    x.strokeStyle = "#ff8c1a"; x.fillStyle = "#ff8c1a"; x.lineWidth = 2;
    if (side === "right") { x.setLineDash([6, 4]); x.lineWidth = 1.5; poly(x, e.line_right, sx, sy); x.setLineDash([]); x.lineWidth = 2; }
    x.beginPath(); x.moveTo(p[0] * sx, p[1] * sy - 7); x.lineTo(p[0] * sx + 7, p[1] * sy); x.lineTo(p[0] * sx, p[1] * sy + 7); x.lineTo(p[0] * sx - 7, p[1] * sy); x.closePath(); x.stroke();
    if (side === "right" && !ov.calibrating) {  // the residual beside the point, on a dark plate, clear of the pipe's band
      const label = "epipolar " + e.residual_px.toFixed(2) + " px", tw = x.measureText(label).width;
      const lx = Math.min(canvas.width - tw - 6, Math.max(4, p[0] * sx - tw / 2)), ly = Math.max(18, p[1] * sy - 16);
      x.fillStyle = "rgba(0,0,0,0.65)"; x.fillRect(lx - 3, ly - 12, tw + 6, 16);
      x.fillStyle = "#ff8c1a"; x.fillText(label, lx, ly);
    }
  }
  if (o.grab) { x.strokeStyle = "#ff3fa4"; x.lineWidth = 3; x.beginPath(); x.arc(o.grab[0] * sx, o.grab[1] * sy, 9, 0, 2 * Math.PI); x.stroke();
    x.beginPath(); x.moveTo(o.grab[0] * sx - 16, o.grab[1] * sy); x.lineTo(o.grab[0] * sx + 16, o.grab[1] * sy); x.stroke(); }
  if (o.leds) { x.strokeStyle = "#7cff4f"; x.fillStyle = "#7cff4f"; x.font = "12px sans-serif";
    o.leds.forEach((p, i) => { x.beginPath(); x.arc(p[0] * sx, p[1] * sy, 7, 0, 2 * Math.PI); x.stroke(); x.fillText(String(i + 1), p[0] * sx + 9, p[1] * sy - 6); }); }
}

async function liveLoop() {
  for (;;) {
    const t0 = performance.now();
    let wake = t0 + 100;
    try {
      if ($("hold").checked) throw null;  // the operator holds the frame to look at it
      // after=: the box answers when it hands over a frame newer than the
      // one drawn (within a second), so the page asks once per frame.
      const after = window.tdh.lastFrame ?? "";
      // image=pair: the overlays and both images (one JPEG, encoded once in
      // the box for every page) in one multipart answer.
      const res = await fetch("/api/live?image=pair&after=" + after + tq, { cache: "no-store" });
      const tAsk = performance.now();  // the head is in: the box has answered
      if (!res.ok) throw new Error("live " + res.status);
      let ov, jpeg = null;
      if ((res.headers.get("Content-Type") || "").startsWith("multipart/form-data")) {
        const form = await res.formData();
        const part = form.get("overlay");  // a string: the part has no file name
        ov = JSON.parse(typeof part === "string" ? part : await part.text());
        jpeg = form.get("image");
      } else {
        ov = await res.json();  // no frame yet, or none newer within the box's wait
        if (ov.frame !== null && ov.frame !== window.tdh.lastFrame) {  // a newer frame without its image: ask for it
          const img = await fetch("/api/image?side=pair&frame=" + ov.frame + tq, { cache: "no-store" });
          if (!img.ok) throw new Error("image " + img.status);
          jpeg = await img.blob();
        }
      }
      if (jpeg && ov.frame !== null && ov.frame !== window.tdh.lastFrame) {
        const pair = await createImageBitmap(jpeg);
        drawCam($("cam-left"), pair, ov, "left");
        drawCam($("cam-right"), pair, ov, "right");
        pair.close();
        // Painted: the second animation frame after drawing starts once the first, with the images, is on screen.
        await new Promise(res => requestAnimationFrame(() => requestAnimationFrame(() => res())));
        // Capture to pixels: the frame's age when the box answered, plus the
        // time from that answer to the frame being drawn.
        const ms = ov.age_s * 1e3 + (performance.now() - tAsk);
        latencies.push(ms); if (latencies.length > 600) latencies.shift();
        const sorted = [...latencies].sort((a, b) => a - b), q = p => sorted[Math.min(sorted.length - 1, Math.floor(p * sorted.length))];
        $("latency").textContent = "p50 " + q(0.5).toFixed(0) + " ms, p99 " + q(0.99).toFixed(0) + " ms";
        $("latency").dataset.p50 = q(0.5); $("latency").dataset.p99 = q(0.99);
        wake = performance.now();  // the next answer waits for the next frame
        window.tdh.lastFrame = ov.frame; window.tdh.lastOverlay = ov; window.tdh.frames++;
        document.body.dataset.frames = window.tdh.frames;
        $("cap-left").textContent = $("cap-right").textContent = "frame " + ov.frame;
        $("det-state").textContent = ov.calibrating ? "calibration: " + ((ov.sides.left.leds || []).length) + " of " + ov.leds_expected + " LEDs" : (ov.pipe_found ? "pipe found" : "no pipe" + (ov.why ? " (" + ov.why + ")" : ""));
        $("det-quality").textContent = fmt(ov.quality, 2);
        const what = (ov.epipolar || []).length ? (ov.calibrating ? " (" + ov.epipolar.length + " LEDs)" : " (gripper marker)") : "";
        $("det-epipolar").textContent = fmt(ov.epipolar_px, 2, " px") + what;
      } else if (ov.frame !== null) {
        wake = performance.now();  // no newer frame within the box's wait: ask again
      }
    } catch (e) {
      if (e !== null) $("det-state").textContent = String(e.message || e);
    }
    await new Promise(res => setTimeout(res, Math.max(0, wake - performance.now())));
  }
}

async function poll(fn, path, period) {
  for (;;) {
    try { fn(await getJson(typeof path === "function" ? path() : path)); } catch (e) { $("state").className = "pill unknown"; $("state").textContent = "no connection"; }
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
poll(showCalibration, () => "/api/calibration" + (errorMap ? "?map=" + errorMap.id : ""), 1000);
poll(showTrends, "/api/trends", 5000);
poll(l => { const p = $("log"); p.textContent = l.lines.slice().reverse().join("\n"); }, "/api/log", 2000);
poll(showImageLog, "/api/imagelog", 3000);
liveLoop();
