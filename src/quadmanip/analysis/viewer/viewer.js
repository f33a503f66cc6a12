// quadmanip run viewer: a self-contained 3-D player drawn on a 2-D canvas (no WebGL, no
// network). The data block holds every frame's world points per agent, quantised to
// uint16 over a box, 65535 = missing (see quadmanip/analysis/viewer.py for the layout).
(function () {
  "use strict";

  const $ = (id) => document.getElementById(id);

  function fail(err) {
    const box = document.createElement("div");
    box.id = "error";
    box.textContent = "viewer error: " + (err && err.message ? err.message : err);
    document.body.prepend(box);
    window.quadmanipViewer = { ready: false, error: String(err) };
    throw err;
  }

  let D;
  try {
    D = JSON.parse($("quadmanip-data").textContent);
  } catch (err) {
    fail(err);
  }

  // ------------------------------------------------------------ data
  const times = D.times;
  const F = times.length;
  const A = D.agents.length;
  const K = D.K;
  const L = D.layout;
  const P = (function decode() {
    const bin = atob(D.points);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    const raw = new Uint16Array(bytes.buffer);
    if (raw.length !== F * A * K * 3) throw new Error("data block has the wrong length");
    const out = new Float32Array(raw.length);
    const lo = D.qlo, span = [D.qhi[0] - lo[0], D.qhi[1] - lo[1], D.qhi[2] - lo[2]];
    for (let i = 0; i < raw.length; i += 3) {
      if (raw[i] === 65535) { out[i] = out[i + 1] = out[i + 2] = NaN; continue; } // missing
      out[i] = lo[0] + (raw[i] / 65534) * span[0];
      out[i + 1] = lo[1] + (raw[i + 1] / 65534) * span[1];
      out[i + 2] = lo[2] + (raw[i + 2] / 65534) * span[2];
    }
    return out;
  })();
  const at = (f, a, k) => ((f * A + a) * K + k) * 3;

  // ------------------------------------------------------------ state
  const S = {
    frame: 0,
    simTime: times[0],
    playing: false,
    speed: D.speed || 1,
    trails: !!D.trails,
    spheres: !!D.spheres,
    scale: D.robotScale || 1,
    visible: new Array(A).fill(true),
    draws: 0,
  };
  const box = D.box;
  const centre0 = [0, 1, 2].map((c) => (box.lo[c] + box.hi[c]) / 2);
  const span0 = Math.max(box.hi[0] - box.lo[0], box.hi[1] - box.lo[1], box.hi[2] - box.lo[2]);
  const diag0 = Math.hypot(box.hi[0] - box.lo[0], box.hi[1] - box.lo[1], box.hi[2] - box.lo[2]);
  const FOV = (40 * Math.PI) / 180;
  const cam = {};
  function resetCamera() {
    cam.yaw = (-60 * Math.PI) / 180;
    cam.pitch = (28 * Math.PI) / 180;
    // Fit the box's bounding sphere (a little tighter: the box never fills it).
    cam.dist = (0.95 * (diag0 / 2)) / Math.sin(FOV / 2);
    cam.target = centre0.slice();
  }
  resetCamera();

  // ------------------------------------------------------------ projection
  const view = $("view");
  const ctx = view.getContext("2d");
  let W = 1, H = 1, dpr = 1;
  let C = null; // the camera of the frame being drawn

  function camera() {
    const cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch);
    const cy = Math.cos(cam.yaw), sy = Math.sin(cam.yaw);
    const t = cam.target;
    return {
      eye: [t[0] + cam.dist * cp * cy, t[1] + cam.dist * cp * sy, t[2] + cam.dist * sp],
      fwd: [-cp * cy, -cp * sy, -sp],
      right: [-sy, cy, 0],
      up: [-sp * cy, -sp * sy, cp],
      f: (0.5 * H) / Math.tan(FOV / 2),
      near: 1e-3 * cam.dist,
    };
  }
  const tmp = [0, 0, 0];
  // World (x, y, z) to screen; returns false behind the camera. out = [sx, sy, depth].
  function project(x, y, z, out) {
    const e = C.eye;
    const dx = x - e[0], dy = y - e[1], dz = z - e[2];
    const zc = dx * C.fwd[0] + dy * C.fwd[1] + dz * C.fwd[2];
    if (!(zc >= C.near)) return false; // behind the camera, or a missing point (NaN)
    const s = C.f / zc;
    out[0] = W / 2 + s * (dx * C.right[0] + dy * C.right[1]);
    out[1] = H / 2 - s * (dx * C.up[0] + dy * C.up[1] + dz * C.up[2]);
    out[2] = zc;
    return true;
  }
  // A polyline through world points given by a getter; breaks behind the camera.
  function strokePath(n, get) {
    ctx.beginPath();
    let pen = false;
    for (let i = 0; i < n; i++) {
      const p = get(i);
      if (project(p[0], p[1], p[2], tmp)) {
        if (pen) ctx.lineTo(tmp[0], tmp[1]);
        else ctx.moveTo(tmp[0], tmp[1]);
        pen = true;
      } else pen = false;
    }
    ctx.stroke();
  }

  // ------------------------------------------------------------ scene pieces
  function niceStep(x) {
    const p = Math.pow(10, Math.floor(Math.log10(x)));
    const m = x / p;
    return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
  }
  function fmt(v) {
    return Math.abs(v) < 1e-9 ? "0" : +v.toPrecision(4) + "";
  }
  function drawGrid() {
    const lo = box.lo, hi = box.hi, z = lo[2];
    const step = niceStep(Math.max(hi[0] - lo[0], hi[1] - lo[1]) / 8);
    ctx.lineWidth = 1;
    ctx.strokeStyle = "#e3e3e3";
    const x0 = Math.ceil(lo[0] / step) * step, y0 = Math.ceil(lo[1] / step) * step;
    for (let x = x0; x <= hi[0] + 1e-9; x += step) strokePath(2, (i) => [x, i ? hi[1] : lo[1], z]);
    for (let y = y0; y <= hi[1] + 1e-9; y += step) strokePath(2, (i) => [i ? hi[0] : lo[0], y, z]);
    ctx.strokeStyle = "#9a9a9a";
    strokePath(5, (i) => [[lo[0], lo[1], z], [hi[0], lo[1], z], [hi[0], hi[1], z], [lo[0], hi[1], z], [lo[0], lo[1], z]][i]);
    strokePath(2, (i) => [lo[0], lo[1], i ? hi[2] : z]);
    ctx.fillStyle = "#666";
    ctx.font = "11px system-ui, sans-serif";
    const label = (x, y, zz, text) => { if (project(x, y, zz, tmp)) ctx.fillText(text, tmp[0] + 3, tmp[1] - 3); };
    for (let x = x0; x <= hi[0] + 1e-9; x += step * 2) label(x, lo[1], z, fmt(x));
    for (let y = y0; y <= hi[1] + 1e-9; y += step * 2) label(hi[0], y, z, fmt(y));
    const zs = niceStep((hi[2] - lo[2]) / 4);
    for (let zz = Math.ceil(lo[2] / zs) * zs; zz <= hi[2] + 1e-9; zz += zs) label(lo[0], lo[1], zz, fmt(zz));
    ctx.fillStyle = "#333";
    ctx.font = "bold 12px system-ui, sans-serif";
    label(hi[0], lo[1], z, "x [m]");
    label(hi[0], hi[1], z, "y [m]");
    label(lo[0], lo[1], hi[2], "z [m]");
  }

  function rgba(hex, alpha) {
    const v = parseInt(hex.slice(1), 16);
    return "rgba(" + ((v >> 16) & 255) + "," + ((v >> 8) & 255) + "," + (v & 255) + "," + alpha + ")";
  }
  const fills = D.colors.map((c) => rgba(c, 0.45));
  const trailColors = D.colors.map((c) => rgba(c, 0.6));

  function drawTrails(f) {
    const stride = D.trailStride;
    ctx.lineWidth = 1.2;
    const idx = [];
    for (let g = 0; g < f; g += stride) idx.push(g);
    idx.push(f);
    for (let a = 0; a < A; a++) {
      if (!S.visible[a]) continue;
      ctx.strokeStyle = trailColors[a];
      strokePath(idx.length, (i) => { const o = at(idx[i], a, 0); return [P[o], P[o + 1], P[o + 2]]; });
    }
  }

  function drawSpheres(f) {
    const pairs = [[D.R, "rgba(120,120,120,0.55)", "rgba(120,120,120,0.04)"], [D.r, "rgba(210,30,30,0.7)", "rgba(210,30,30,0.06)"]];
    ctx.lineWidth = 1;
    for (let a = 0; a < A; a++) {
      if (!S.visible[a]) continue;
      const o = at(f, a, 0);
      if (!project(P[o], P[o + 1], P[o + 2], tmp)) continue;
      for (const [radius, stroke, fill] of pairs) {
        if (!(radius > 0)) continue;
        const rpx = (C.f * radius) / tmp[2];
        ctx.beginPath();
        ctx.arc(tmp[0], tmp[1], rpx, 0, 2 * Math.PI);
        ctx.fillStyle = fill;
        ctx.fill();
        ctx.strokeStyle = stroke;
        ctx.stroke();
      }
    }
  }

  const RING = 14;
  const ringCos = [], ringSin = [];
  for (let i = 0; i <= RING; i++) { ringCos.push(Math.cos((2 * Math.PI * i) / RING)); ringSin.push(Math.sin((2 * Math.PI * i) / RING)); }

  function drawRobot(f, a, depth) {
    const s = S.scale;
    const o = at(f, a, 0);
    const c = [P[o], P[o + 1], P[o + 2]];
    const pt = (k) => { const q = at(f, a, k); return [c[0] + s * (P[q] - c[0]), c[1] + s * (P[q + 1] - c[1]), c[2] + s * (P[q + 2] - c[2])]; };
    const ppm = C.f / depth; // pixels per metre here
    const clamp = (v, lo, hi) => Math.max(lo, Math.min(hi, v));
    const col = D.colors[a];
    if (L.plate >= 0) {
      ctx.beginPath();
      for (let k = 0; k < 4; k++) {
        const p = pt(L.plate + k);
        if (!project(p[0], p[1], p[2], tmp)) return;
        if (k) ctx.lineTo(tmp[0], tmp[1]); else ctx.moveTo(tmp[0], tmp[1]);
      }
      ctx.closePath();
      ctx.fillStyle = fills[a];
      ctx.fill();
      ctx.lineWidth = 0.8;
      ctx.strokeStyle = "#222";
      ctx.stroke();
    }
    ctx.lineCap = "round";
    ctx.lineJoin = "round";
    ctx.strokeStyle = col;
    ctx.lineWidth = clamp(0.06 * s * ppm, 1.5, 9);
    strokePath(L.nLinks, (i) => pt(L.links + i));
    // The airframe (layout.arms: hub pairs, -1 the centre) and one ring per rotor.
    const NR = L.nRotors;
    const r = [];
    for (let m = 0; m < NR; m++) r.push(pt(L.rotors + m));
    const end = (k) => (k < 0 ? c : r[k]);
    ctx.strokeStyle = "#111";
    ctx.lineWidth = clamp(0.035 * s * ppm, 1, 5);
    for (const arm of L.arms) strokePath(2, (i) => end(arm[i]));
    // Each ring in its rotor's disc: the world disc vectors from two hubs' offsets
    // e_i, e_j and e_i × e_j, by the body coordinates of layout.rotorBasis (viewer.py).
    const RB = L.rotorBasis;
    if (RB) {
      const off = (k) => { const q = at(f, a, L.rotors + k); return [P[q] - c[0], P[q + 1] - c[1], P[q + 2] - c[2]]; };
      const e1 = off(RB.i), e2 = off(RB.j);
      const e3 = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
      const rr = s * D.rotorRadius;
      const world = (w, o) => [0, 1, 2].map((d) => rr * (w[o] * e1[d] + w[o + 1] * e2[d] + w[o + 2] * e3[d]));
      ctx.strokeStyle = col;
      ctx.lineWidth = clamp(0.02 * s * ppm, 1, 3);
      for (let m = 0; m < NR; m++) {
        const h = r[m], u = world(RB.m[m], 0), v = world(RB.m[m], 3);
        strokePath(RING + 1, (i) => [
          h[0] + ringCos[i] * u[0] + ringSin[i] * v[0],
          h[1] + ringCos[i] * u[1] + ringSin[i] * v[1],
          h[2] + ringCos[i] * u[2] + ringSin[i] * v[2],
        ]);
      }
    }
    ctx.lineCap = "butt";
  }

  // The two closest bodies of different agents (issue 13): a dashed line between their
  // closest points (red where they overlap), and the HUD names them.
  function drawClosest(f) {
    const CB = D.closest;
    if (!CB || !CB.v || CB.v[f] === null || CB.v[f] === undefined) return "";
    const i = CB.a[2 * f], j = CB.a[2 * f + 1];
    if (i < 0 || !S.visible[i] || !S.visible[j]) return "";
    const s = S.scale, ends = [];
    for (let m = 0; m < 2; m++) {
      const o = at(f, m ? j : i, 0), q = 6 * f + 3 * m;
      const w = [0, 1, 2].map((d) => P[o + d] + s * (CB.p[q + d] - P[o + d]));
      if (!project(w[0], w[1], w[2], tmp)) return "";
      ends.push([tmp[0], tmp[1]]);
    }
    const hit = CB.v[f] < 0;
    ctx.strokeStyle = hit ? "#d62728" : "#ff7f0e";
    ctx.fillStyle = ctx.strokeStyle;
    ctx.lineWidth = 2;
    ctx.setLineDash([5, 3]);
    ctx.beginPath();
    ctx.moveTo(ends[0][0], ends[0][1]);
    ctx.lineTo(ends[1][0], ends[1][1]);
    ctx.stroke();
    ctx.setLineDash([]);
    for (const e of ends) ctx.fillRect(e[0] - 3, e[1] - 3, 6, 6);
    const name = (m) => CB.names[CB.b[2 * f + m]] + " of " + D.agents[m ? j : i];
    return "   closest bodies: " + name(0) + ", " + name(1) + ": " + CB.v[f].toFixed(3) + " m" + (hit ? " (overlap)" : "");
  }

  // The leader's reference (issue 14): its path, and a ring where it is now.
  function drawReference(f) {
    const R = D.reference;
    if (!R || !R.path || !R.path.length) return;
    ctx.strokeStyle = "rgba(0, 0, 0, 0.35)";
    ctx.lineWidth = 3;
    ctx.beginPath();
    let open = false;
    for (const p of R.path) {
      if (!project(p[0], p[1], p[2], tmp)) { open = false; continue; }
      if (open) ctx.lineTo(tmp[0], tmp[1]); else ctx.moveTo(tmp[0], tmp[1]);
      open = true;
    }
    ctx.stroke();
    const now = R.now[f];
    if (now && project(now[0], now[1], now[2], tmp)) {
      ctx.lineWidth = 2;
      ctx.strokeStyle = "#000000";
      ctx.beginPath();
      ctx.arc(tmp[0], tmp[1], 7, 0, 2 * Math.PI);
      ctx.stroke();
    }
  }

  function drawDots(f) {
    const size = Math.max(2, Math.min(6, W / 300));
    for (let a = 0; a < A; a++) {
      if (!S.visible[a]) continue;
      const o = at(f, a, 0);
      if (!project(P[o], P[o + 1], P[o + 2], tmp)) continue;
      ctx.fillStyle = D.colors[a];
      ctx.fillRect(tmp[0] - size / 2, tmp[1] - size / 2, size, size);
    }
  }

  // ------------------------------------------------------------ the 3-D view
  function resize() {
    dpr = window.devicePixelRatio || 1;
    W = Math.max(1, view.clientWidth);
    H = Math.max(1, view.clientHeight);
    view.width = Math.round(W * dpr);
    view.height = Math.round(H * dpr);
    const pw = Math.max(1, plot.clientWidth), ph = Math.max(1, plot.clientHeight);
    plot.width = Math.round(pw * dpr);
    plot.height = Math.round(ph * dpr);
    plotCache = null;
    dirty = true;
  }

  function draw() {
    const f = S.frame;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, W, H);
    C = camera();
    drawGrid();
    if (S.spheres) drawSpheres(f);
    if (S.trails) drawTrails(f);
    drawReference(f);
    if (D.mode === "points") drawDots(f);
    else {
      const order = [];
      for (let a = 0; a < A; a++) {
        if (!S.visible[a]) continue;
        const o = at(f, a, 0);
        if (project(P[o], P[o + 1], P[o + 2], tmp)) order.push([tmp[2], a]);
      }
      order.sort((p, q) => q[0] - p[0]); // far first
      for (const [depth, a] of order) drawRobot(f, a, depth);
    }
    const near = D.mode === "points" ? "" : drawClosest(f);
    $("hud").textContent = "t = " + times[f].toFixed(2) + " s" + (D.status && D.status !== "completed" ? "   (" + D.status + ")" : "") + near;
    $("clock").textContent = "t = " + times[f].toFixed(2) + " s";
    drawPlot();
    S.draws += 1;
  }

  // ------------------------------------------------------------ pair distances
  const plot = $("plot");
  const pctx = plot.getContext("2d");
  const dist = D.distance || { t: [], series: [] };
  let plotCache = null;
  const PM = { l: 38, r: 8, t: 8, b: 22 };
  const tMin = times[0], tMax = times[F - 1] > times[0] ? times[F - 1] : times[0] + 1;
  let yMax = 0;
  if (dist.yMax > 0) yMax = dist.yMax; // ignores a diverged run's blow-up
  else for (const s of dist.series) for (const v of s.v) if (v > yMax && isFinite(v)) yMax = v;
  if (D.R > 0) yMax = Math.max(yMax, D.R);
  yMax = yMax > 0 ? yMax * 1.08 : 1;
  const px = (t) => PM.l + ((t - tMin) / (tMax - tMin)) * (plot.width / dpr - PM.l - PM.r);
  const py = (v) => plot.height / dpr - PM.b - (v / yMax) * (plot.height / dpr - PM.t - PM.b);

  function shown(series) {
    return series.i < 0 || (S.visible[series.i] && S.visible[series.j]);
  }
  function renderPlot() {
    const c = document.createElement("canvas");
    c.width = plot.width;
    c.height = plot.height;
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    const w = plot.width / dpr, h = plot.height / dpr;
    g.fillStyle = "#fff";
    g.fillRect(0, 0, w, h);
    g.strokeStyle = "#ccc";
    g.lineWidth = 1;
    g.strokeRect(PM.l, PM.t, w - PM.l - PM.r, h - PM.t - PM.b);
    g.fillStyle = "#555";
    g.font = "10px system-ui, sans-serif";
    const ys = niceStep(yMax / 5);
    g.textAlign = "right";
    for (let v = 0; v <= yMax + 1e-9; v += ys) { g.fillText(fmt(v), PM.l - 4, py(v) + 3); g.strokeStyle = "#eee"; g.beginPath(); g.moveTo(PM.l, py(v)); g.lineTo(w - PM.r, py(v)); g.stroke(); }
    g.textAlign = "center";
    const ts = niceStep((tMax - tMin) / 6);
    for (let t = Math.ceil(tMin / ts) * ts; t <= tMax + 1e-9; t += ts) g.fillText(fmt(t), px(t), h - PM.b + 13);
    g.fillText("t [s]", w - PM.r - 12, h - 2);
    const guides = [[D.r, "#d62728", "r"], [D.R, "#888", "R"]];
    g.setLineDash([5, 4]);
    for (const [v, col, name] of guides) {
      if (!(v > 0)) continue;
      g.strokeStyle = col;
      g.beginPath(); g.moveTo(PM.l, py(v)); g.lineTo(w - PM.r, py(v)); g.stroke();
      g.fillStyle = col; g.textAlign = "left"; g.fillText(name + " = " + fmt(v), PM.l + 3, py(v) - 3);
    }
    g.setLineDash([]);
    g.save();
    g.beginPath();
    g.rect(PM.l, PM.t, w - PM.l - PM.r, h - PM.t - PM.b);
    g.clip();
    for (const s of dist.series) {
      g.strokeStyle = s.color;
      g.globalAlpha = shown(s) ? 1 : 0.15;
      g.lineWidth = s.i < 0 ? 1.8 : 1.2;
      g.beginPath();
      let pen = false;
      for (let k = 0; k < dist.t.length; k++) {
        const v = s.v[k];
        if (v === null || !isFinite(v)) { pen = false; continue; }
        if (pen) g.lineTo(px(dist.t[k]), py(v)); else g.moveTo(px(dist.t[k]), py(v));
        pen = true;
      }
      g.stroke();
    }
    g.globalAlpha = 1;
    g.restore();
    if (!dist.series.length) {
      g.fillStyle = "#888"; g.textAlign = "center";
      g.fillText(dist.note || "no pairs", w / 2, h / 2);
    }
    return c;
  }
  function drawPlot() {
    if (!plotCache) plotCache = renderPlot();
    pctx.setTransform(1, 0, 0, 1, 0, 0);
    pctx.drawImage(plotCache, 0, 0);
    pctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    const x = px(times[S.frame]);
    pctx.strokeStyle = "#000";
    pctx.lineWidth = 1;
    pctx.beginPath(); pctx.moveTo(x, PM.t); pctx.lineTo(x, plot.height / dpr - PM.b); pctx.stroke();
  }
  function legend() {
    const box = $("legend");
    box.textContent = "";
    for (const s of dist.series) {
      const span = document.createElement("span");
      const mark = document.createElement("i");
      mark.style.background = s.color;
      span.appendChild(mark);
      span.appendChild(document.createTextNode(s.label));
      box.appendChild(span);
    }
  }

  // ------------------------------------------------------------ controls
  let dirty = true;
  const slider = $("slider");
  slider.max = String(F - 1);
  function frameAt(t) {
    let lo = 0, hi = F - 1;
    while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (times[mid] <= t + 1e-9) lo = mid; else hi = mid - 1; }
    return lo;
  }
  function setFrame(k, keepTime) {
    k = Math.max(0, Math.min(F - 1, Math.round(+k) || 0));
    S.frame = k;
    if (!keepTime) S.simTime = times[k];
    if (String(slider.value) !== String(k)) slider.value = String(k);
    $("clock").textContent = "t = " + times[k].toFixed(2) + " s";
    dirty = true;
  }
  function setPlaying(on) {
    S.playing = on && F > 1;
    $("play").textContent = S.playing ? "❚❚" : "▶";
    last = null;
  }
  slider.addEventListener("input", () => { setFrame(slider.value); });
  $("play").addEventListener("click", () => {
    if (!S.playing && S.frame >= F - 1) setFrame(0);
    setPlaying(!S.playing);
  });
  function options(select, values, current, label) {
    if (values.indexOf(current) < 0) { values.push(current); values.sort((a, b) => a - b); }
    for (const v of values) {
      const o = document.createElement("option");
      o.value = String(v);
      o.textContent = label(v);
      if (v === current) o.selected = true;
      select.appendChild(o);
    }
  }
  options($("speed"), [0.25, 0.5, 1, 2, 5, 10, 20], S.speed, (v) => "×" + v);
  $("speed").addEventListener("change", (e) => { S.speed = +e.target.value; });
  options($("scale"), [1, 2, 3, 5, 10, 20, 50, 100], S.scale, (v) => String(v));
  $("scale").addEventListener("change", (e) => { S.scale = +e.target.value; dirty = true; });
  if (D.mode === "points") $("scale").disabled = true;
  $("trails").checked = S.trails;
  $("trails").addEventListener("change", (e) => { S.trails = e.target.checked; dirty = true; });
  $("spheres").checked = S.spheres;
  $("spheres").addEventListener("change", (e) => { S.spheres = e.target.checked; dirty = true; });
  $("reset").addEventListener("click", () => { resetCamera(); dirty = true; });

  const agentBoxes = [];
  function visibilityChanged() {
    agentBoxes.forEach((b, a) => { b.checked = S.visible[a]; });
    plotCache = null;
    dirty = true;
  }
  function parseList(text) {
    const want = new Set();
    for (const part of text.split(",")) {
      const m = part.trim().match(/^(\d+)(?:\s*-\s*(\d+))?$/);
      if (!m) continue;
      const lo = +m[1], hi = m[2] ? +m[2] : lo;
      for (let k = lo; k <= hi && k - lo < 1e6; k++) want.add(k);
    }
    return want;
  }
  (function agentControls() {
    const list = $("agents");
    if (A <= 64) {
      for (let a = 0; a < A; a++) {
        const label = document.createElement("label");
        const box = document.createElement("input");
        box.type = "checkbox";
        box.checked = true;
        box.dataset.agent = String(D.agents[a]);
        box.addEventListener("change", () => { S.visible[a] = box.checked; visibilityChanged(); });
        const sw = document.createElement("span");
        sw.className = "swatch";
        sw.style.background = D.colors[a];
        label.appendChild(box);
        label.appendChild(sw);
        label.appendChild(document.createTextNode(String(D.agents[a])));
        list.appendChild(label);
        agentBoxes.push(box);
      }
    } else {
      const input = document.createElement("input");
      input.type = "text";
      input.id = "agent-filter";
      input.placeholder = "agents to show, e.g. 1-50,120 (Enter)";
      input.addEventListener("change", () => {
        const want = parseList(input.value);
        for (let a = 0; a < A; a++) S.visible[a] = want.size === 0 || want.has(D.agents[a]);
        visibilityChanged();
      });
      list.appendChild(input);
    }
  })();
  $("all").addEventListener("click", () => { S.visible.fill(true); visibilityChanged(); });
  $("none").addEventListener("click", () => { S.visible.fill(false); visibilityChanged(); });

  // Orbit, pan, zoom.
  let drag = null;
  view.addEventListener("pointerdown", (e) => {
    drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 };
    view.setPointerCapture(e.pointerId);
    view.classList.add("dragging");
  });
  view.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) {
      const c = camera();
      const k = cam.dist / c.f;
      for (let i = 0; i < 3; i++) cam.target[i] += k * (-dx * c.right[i] + dy * c.up[i]);
    } else {
      cam.yaw -= dx * 0.008;
      cam.pitch = Math.max(-1.55, Math.min(1.55, cam.pitch + dy * 0.008));
    }
    dirty = true;
  });
  const endDrag = () => { drag = null; view.classList.remove("dragging"); };
  view.addEventListener("pointerup", endDrag);
  view.addEventListener("pointercancel", endDrag);
  view.addEventListener("contextmenu", (e) => e.preventDefault());
  view.addEventListener("wheel", (e) => {
    e.preventDefault();
    cam.dist = Math.max(1e-3 * span0, Math.min(50 * span0, cam.dist * Math.exp(e.deltaY * 0.0015)));
    dirty = true;
  }, { passive: false });
  view.addEventListener("dblclick", () => { resetCamera(); dirty = true; });
  document.addEventListener("keydown", (e) => {
    if (e.target && (e.target.tagName === "INPUT" && e.target.type === "text")) return;
    if (e.key === " ") { e.preventDefault(); $("play").click(); }
    else if (e.key === "ArrowRight") { setPlaying(false); setFrame(S.frame + 1); }
    else if (e.key === "ArrowLeft") { setPlaying(false); setFrame(S.frame - 1); }
  });
  function seekPlot(e) {
    const rect = plot.getBoundingClientRect();
    const t = tMin + ((e.clientX - rect.left - PM.l) / (rect.width - PM.l - PM.r)) * (tMax - tMin);
    setFrame(frameAt(Math.max(tMin, Math.min(tMax, t))));
  }
  let plotDrag = false;
  plot.addEventListener("pointerdown", (e) => { plotDrag = true; plot.setPointerCapture(e.pointerId); seekPlot(e); });
  plot.addEventListener("pointermove", (e) => { if (plotDrag) seekPlot(e); });
  plot.addEventListener("pointerup", () => { plotDrag = false; });

  // ------------------------------------------------------------ loop
  let last = null;
  function tick(now) {
    if (S.playing) {
      if (last !== null) {
        S.simTime += ((now - last) / 1000) * S.speed;
        if (S.simTime > times[F - 1]) S.simTime = times[0] + (S.simTime - times[F - 1]) % Math.max(times[F - 1] - times[0], 1e-9);
        const k = frameAt(S.simTime);
        if (k !== S.frame) setFrame(k, true);
      }
      last = now;
    }
    if (dirty) { dirty = false; draw(); }
    requestAnimationFrame(tick);
  }

  // ------------------------------------------------------------ start
  $("title").textContent = D.title;
  const meta = [];
  if (D.description) meta.push(D.description);
  meta.push(D.nTotal + " agent" + (D.nTotal === 1 ? "" : "s") + ", " + fmt(times[F - 1] - times[0]) + " s, status " + (D.status || "?"));
  $("meta").textContent = meta.join(" — ");
  $("notes").textContent = (D.notes || []).join(" ");
  legend();
  window.addEventListener("resize", resize);
  if (window.ResizeObserver) new ResizeObserver(resize).observe($("stage"));
  resize();
  draw();
  dirty = false;
  requestAnimationFrame(tick);

  window.quadmanipViewer = {
    ready: true,
    nFrames: F,
    nAgents: A,
    get frame() { return S.frame; },
    get draws() { return S.draws; },
    get playing() { return S.playing; },
    setFrame: (k) => { setFrame(k); draw(); dirty = false; },
    play: () => setPlaying(true),
    pause: () => setPlaying(false),
    setVisible: (a, on) => { S.visible[a] = !!on; visibilityChanged(); },
  };
})();
