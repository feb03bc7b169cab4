"use strict";
// occmap view's page: where the data comes from (the server, or the page
// itself for `occmap export x.html`), the 3D view (orbit, clip, slice,
// picking, levels of detail), the 2D view, and the hook the tests use.

const BG = [27, 30, 35];
const GRID = [70, 76, 88];
const FOV = (45 * Math.PI) / 180;
const $ = (id) => document.getElementById(id);

// ---- Where the data comes from -------------------------------------------

function fromBase64(s) {
  const bin = atob(s), out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out.buffer;
}

// The server's API; counts the bytes it receives.
class ServerSource {
  constructor() { this.bytes = 0; this.version = null; }
  async json(url) {
    const r = await fetch(url);
    const text = await r.text();
    this.bytes += text.length;
    if (r.status === 409) throw new Changed();
    if (!r.ok) throw new Error(`${url}: ${JSON.parse(text).error || r.status}`);
    return JSON.parse(text);
  }
  async binary(url) {
    const r = await fetch(url);
    if (r.status === 409) throw new Changed();
    if (!r.ok) throw new Error(`${url}: ${r.status}`);
    const buf = await r.arrayBuffer();
    this.bytes += buf.byteLength;
    return buf;
  }
  v() { return `v=${encodeURIComponent(this.version)}`; }
  async info() { const i = await this.json("/api/info"); return i; }
  cells(level) { return this.binary(`/api/cells?level=${level}&${this.v()}`); }
  detail(min, max, below, budget) {
    return this.binary(`/api/detail?min=${min.join(",")}&max=${max.join(",")}&below=${below}&budget=${budget}&${this.v()}`);
  }
  async free(budget) { return decodeCells(await this.binary(`/api/free?budget=${budget}&${this.v()}`)); }
  query(p) { return this.json(`/api/query?p=${p.join(",")}&${this.v()}`); }
  ray(o, d, maxRange) {
    return this.json(`/api/ray?o=${o.join(",")}&d=${d.join(",")}&max_range=${maxRange}&${this.v()}`);
  }
  imageUrl() { return `/api/image.png?${this.v()}`; }
}

class Changed extends Error { constructor() { super("the map file changed"); } }

// The data inside an exported page; answers `query` from its known cells as
// the server would (their probabilities and states were written by occmap).
class EmbeddedSource {
  constructor(e) {
    this.e = e; this.bytes = 0; this.version = e.info.version;
    const buf = fromBase64(e.known), n = new Uint32Array(buf, 4, 1)[0];
    this.probs = new Float64Array(buf, 8, n);
    this.keys = new Int32Array(buf, 8 + 8 * n, 3 * n);
    this.states = new Uint8Array(buf, 8 + 20 * n, n);
    this.index = new Map();
    for (let i = 0; i < n; i++) this.index.set(`${this.keys[3 * i]},${this.keys[3 * i + 1]},${this.keys[3 * i + 2]}`, i);
  }
  async info() { return this.e.info; }
  async cells() { return fromBase64(this.e.cells); }
  // The free cells among the known ones (an exported map is small: level 0).
  async free() {
    const keys = [], probs = [];
    for (let i = 0; i < this.states.length; i++) {
      if (this.states[i] !== 1) continue;
      keys.push(this.keys[3 * i], this.keys[3 * i + 1], this.keys[3 * i + 2]);
      probs.push(Math.round(this.probs[i] * 255));
    }
    return { level: 0, keys: new Int32Array(keys), probs: new Uint8Array(probs) };
  }
  async query(p) {
    const info = this.e.info, r = info.resolution;
    const cell = [0, 1, 2].map((a) => (a === 2 && info.dims === 2 ? 0 : Math.floor(p[a] / r)));
    const i = this.index.get(cell.join(","));
    return {
      point: p, cell, center: cell.map((c) => (c + 0.5) * r),
      state: i === undefined ? "unknown" : ["unknown", "free", "occupied"][this.states[i]],
      probability: i === undefined ? null : this.probs[i],
    };
  }
  imageUrl() { return `data:image/png;base64,${this.e.image}`; }
}

// `OCCV`, level, count, 0, then keys (3 i32 each) and probabilities (u8).
function decodeCells(buf) {
  const h = new Uint32Array(buf, 0, 4);
  if (h[0] !== 0x5643434f) throw new Error("not an OCCV cell block");
  const n = h[2];
  return { level: h[1], keys: new Int32Array(buf, 16, 3 * n), probs: new Uint8Array(buf, 16 + 12 * n, n) };
}

// ---- The page ---------------------------------------------------------------

const hook = { stats: { bytes: 0, firstFrameMs: null, boxes: 0 }, lastReadout: null };
window.__occmap = hook;
let markReady;
hook.ready = new Promise((res) => { markReady = res; });
const src = window.OCCMAP_EMBED ? new EmbeddedSource(window.OCCMAP_EMBED) : new ServerSource();
let info = null, view = null;

function notice(text) {
  const n = $("notice");
  n.textContent = text || "";
  n.style.display = text ? "block" : "none";
}

function showReadout(q, note) {
  hook.lastReadout = q;
  const el = $("readout");
  el.dataset.json = JSON.stringify(q);
  const f = (v) => v.toFixed(3);
  const p = q.probability === null ? "none (unknown)" : q.probability.toFixed(4);
  el.textContent = `${q.state}\ncell        (${q.cell.join(", ")})\ncentre      (${q.center.map(f).join(", ")}) m\nprobability ${p}` +
    (note ? `\n${note}` : "");
}

async function start() {
  try {
    info = await src.info();
    src.version = info.version;
    document.title = `${info.name} - occmap view`;
    $("title").textContent = `${info.name}: ${info.dims}D, ${info.resolution} m cells`;
    view = info.dims === 3 ? new View3D() : new View2D();
    await view.load();
    if (!window.OCCMAP_EMBED) setInterval(watch, 1500);
  } catch (e) {
    notice(`occmap view: ${e.message}`);
    throw e;
  }
}

// Polls the server; a new version of the file replaces everything shown.
async function watch() {
  let i;
  try { i = await src.info(); } catch (e) { notice(`server unreachable: ${e.message}`); return; }
  if (i.version !== info.version) {
    info = i; src.version = i.version;
    notice(`the map file changed: showing the new version (${i.version})`);
    await view.reload();
  } else if (i.problem) {
    notice(i.problem);
  } else if ($("notice").textContent.startsWith("server unreachable")) {
    notice("");
  }
}

async function guarded(f) {
  try { return await f(); } catch (e) {
    if (e instanceof Changed) { await watch(); return null; }
    notice(e.message);
    throw e;
  }
}

function frameCount() {
  if (hook.stats.firstFrameMs === null) {
    hook.stats.firstFrameMs = performance.now();
    markReady();
  }
}

function niceStep(x) {
  const p = Math.pow(10, Math.floor(Math.log10(x)));
  for (const m of [1, 2, 5, 10]) if (m * p >= x) return m * p;
  return 10 * p;
}

// ---- 3D ------------------------------------------------------------------

class View3D {
  constructor() {
    this.canvas = $("gl");
    this.r = new Renderer(this.canvas);
    this.base = null; this.detail = null; this.free = null;
    // ?free=1 in the page's address opens it with free space shown.
    const free = new URLSearchParams(location.search).get("free");
    this.opt = { grid: true, byProb: false, sliceAxis: -1, free: free === "1" || free === "true" };
    this.dirty = true;
    this.bindInput();
    $("controls3d").style.display = "block";
    const loop = () => { if (this.dirty) this.draw(); requestAnimationFrame(loop); };
    requestAnimationFrame(loop);
  }

  async load() {
    const r = info.resolution;
    const lo = info.bounds_min || [0, 0, 0], hi = info.bounds_max || [r, r, r];
    this.lo = lo; this.hi = hi;
    this.zRange = info.occupied_z || [lo[2], hi[2]];
    this.clip = [lo[2], hi[2]];
    this.setupSliders();
    if (!this.cam) this.resetCamera(); // a reloaded file keeps the view

    const levels = info.levels, budget = info.budget;
    // One level for the whole map within a quarter of the budget, and the
    // rest for finer cells near where the view looks.
    this.baseLevel = 0;
    if (levels[0] > budget) {
      this.baseLevel = levels.findIndex((n) => n <= budget / 4);
      if (this.baseLevel < 0) this.baseLevel = levels.length - 1;
    }
    this.detailBudget = Math.max(0, budget - levels[this.baseLevel]);
    const c = await guarded(() => src.cells(this.baseLevel));
    if (!c) return;
    this.setBase(decodeCells(c));
    this.lastRegion = null;
    if (this.opt.free) await this.loadFree();
    this.scheduleDetail();
    this.colorBar();
  }

  async reload() {
    this.r.drop(this.detail); this.detail = null;
    this.r.drop(this.free); this.free = null;
    await this.load();
  }

  // Free space takes at most a quarter of the budget, at one level.
  async loadFree() {
    const version = info.version;
    const c = await guarded(() => src.free(Math.max(1, Math.floor(info.budget / 4))));
    if (!c || version !== info.version || !this.opt.free) return;
    this.r.drop(this.free);
    this.free = Object.assign(this.r.layer(c.keys, c.probs), c, { cell: info.resolution * 2 ** c.level });
    this.status();
    this.dirty = true;
  }

  setFree(on) {
    this.opt.free = on;
    $("free").checked = on;
    if (on && !this.free) guarded(() => this.loadFree());
    this.status();
    this.dirty = true;
  }

  setBase(c) {
    this.r.drop(this.base);
    this.base = Object.assign(this.r.layer(c.keys, c.probs), c, { cell: info.resolution * 2 ** c.level });
    this.status();
    this.dirty = true;
  }

  status() {
    const b = this.base, d = this.detail, f = this.opt.free ? this.free : null;
    hook.stats.boxes = (b ? b.count : 0) + (d ? d.count : 0);
    hook.stats.freeBoxes = f ? f.count : 0;
    hook.stats.freeLevel = f ? f.level : null;
    hook.stats.baseLevel = b ? b.level : null;
    hook.stats.detailLevel = d ? d.level : null;
    hook.stats.bytes = src.bytes;
    let s = `${hook.stats.boxes.toLocaleString()} boxes; level ${b ? b.level : "-"}` +
      (b && b.level > 0 ? ` (${2 ** b.level} cells a side)` : "");
    if (d) s += `, near the centre level ${d.level}`;
    if (f) s += `; ${f.count.toLocaleString()} free, level ${f.level}`;
    $("lod").textContent = s;
  }

  resetCamera() {
    const c = V3.scale(V3.add(this.lo, this.hi), 0.5);
    const size = Math.max(Math.hypot(...V3.sub(this.hi, this.lo)), info.resolution * 4);
    this.cam = { target: c, dist: size * 1.1, yaw: -Math.PI / 3, pitch: Math.PI / 5 };
    this.dirty = true;
  }

  eye() {
    const c = this.cam, cp = Math.cos(c.pitch);
    return V3.add(c.target, V3.scale([cp * Math.cos(c.yaw), cp * Math.sin(c.yaw), Math.sin(c.pitch)], c.dist));
  }

  matrices() {
    const w = this.canvas.clientWidth, h = this.canvas.clientHeight;
    const span = Math.hypot(...V3.sub(this.hi, this.lo)) + this.cam.dist;
    const proj = M4.perspective(FOV, w / h, this.cam.dist / 500, span * 4);
    const viewM = M4.lookAt(this.eye(), this.cam.target, [0, 0, 1]);
    return { proj, view: viewM, viewProj: M4.mul(proj, viewM), w, h };
  }

  // World point -> CSS pixel of the canvas (and depth in NDC).
  project(p) {
    const m = this.matrices(), q = M4.apply(m.viewProj, [p[0], p[1], p[2], 1]);
    return [(q[0] / q[3] + 1) * 0.5 * m.w, (1 - q[1] / q[3]) * 0.5 * m.h, q[2] / q[3]];
  }

  hidden(c, cell, hide) {
    if (c[2] < this.clip[0] || c[2] > this.clip[1]) return true;
    const a = this.opt.sliceAxis;
    if (a >= 0 && Math.abs(c[a] - this.slicePos) > 0.5 * cell) return true;
    return !!hide && c.every((v, i) => v > hide[0][i] && v < hide[1][i]);
  }

  uniforms(layer, m, hide) {
    return {
      viewProj: m.viewProj, cell: layer.cell, clip: this.clip, sliceAxis: this.opt.sliceAxis,
      slicePos: this.slicePos || 0, hide, byProb: this.opt.byProb, zRange: this.zRange,
    };
  }

  draw() {
    this.dirty = false;
    const dpr = window.devicePixelRatio || 1, cv = this.canvas;
    const W = Math.round(cv.clientWidth * dpr), H = Math.round(cv.clientHeight * dpr);
    if (cv.width !== W || cv.height !== H) { cv.width = W; cv.height = H; }
    const m = this.matrices();
    this.r.begin(W, H, BG);
    if (this.opt.grid) this.r.drawLines(this.gridLines(), m.viewProj, GRID);
    if (this.opt.sliceAxis >= 0) this.r.drawLines(this.sliceOutline(), m.viewProj, [230, 120, 40]);
    if (this.base) this.r.drawBoxes(this.base, this.uniforms(this.base, m, this.detail ? this.detail.region : null));
    if (this.detail) this.r.drawBoxes(this.detail, this.uniforms(this.detail, m, null));
    if (this.opt.free && this.free) {
      const pointScale = H / (2 * Math.tan(FOV / 2));
      this.r.drawBoxes(this.free, Object.assign(this.uniforms(this.free, m, null), { flat: FREE, alpha: FREE_ALPHA, pointScale }));
    }
    this.gizmo(m.view);
    // The first frame counts once its pixels are there, not once it is sent.
    if (this.base && hook.stats.firstFrameMs === null) this.r.finish();
    if (this.base) frameCount();
    if (hook.onFrame) { const f = hook.onFrame; hook.onFrame = null; f(); }
  }

  gridLines() {
    const lo = this.lo, hi = this.hi;
    const step = niceStep(Math.max(hi[0] - lo[0], hi[1] - lo[1], 1) / 40);
    $("gridstep").textContent = `grid ${step} m`;
    const z = this.zRange[0], pts = [];
    const x0 = Math.floor(lo[0] / step) * step, x1 = Math.ceil(hi[0] / step) * step;
    const y0 = Math.floor(lo[1] / step) * step, y1 = Math.ceil(hi[1] / step) * step;
    for (let x = x0; x <= x1 + 1e-9; x += step) pts.push(x, y0, z, x, y1, z);
    for (let y = y0; y <= y1 + 1e-9; y += step) pts.push(x0, y, z, x1, y, z);
    return new Float32Array(pts);
  }

  sliceOutline() {
    const a = this.opt.sliceAxis, lo = this.lo, hi = this.hi, [b, c] = [0, 1, 2].filter((i) => i !== a);
    const corner = (u, v) => { const p = [0, 0, 0]; p[a] = this.slicePos; p[b] = u; p[c] = v; return p; };
    const q = [corner(lo[b], lo[c]), corner(hi[b], lo[c]), corner(hi[b], hi[c]), corner(lo[b], hi[c])];
    return new Float32Array([0, 1, 1, 2, 2, 3, 3, 0].flatMap((i) => q[i]));
  }

  gizmo(viewM) {
    const g = $("gizmo"), ctx = g.getContext("2d"), s = g.width / 2;
    ctx.clearRect(0, 0, g.width, g.height);
    const axes = [["x", [1, 0, 0], "#e5534b"], ["y", [0, 1, 0], "#57ab5a"], ["z", [0, 0, 1], "#539bf5"]];
    ctx.font = "12px sans-serif"; ctx.lineWidth = 2;
    for (const [name, v, col] of axes) {
      const x = viewM[0] * v[0] + viewM[4] * v[1] + viewM[8] * v[2];
      const y = viewM[1] * v[0] + viewM[5] * v[1] + viewM[9] * v[2];
      ctx.strokeStyle = col; ctx.fillStyle = col;
      ctx.beginPath(); ctx.moveTo(s, s); ctx.lineTo(s + x * s * 0.7, s - y * s * 0.7); ctx.stroke();
      ctx.fillText(name, s + x * s * 0.82 - 3, s - y * s * 0.82 + 4);
    }
  }

  colorBar() {
    const byProb = this.opt.byProb, [a, b] = byProb ? [0, 1] : this.zRange;
    $("cb-label").textContent = byProb ? "probability" : "height (m)";
    $("cb-grad").style.background = `linear-gradient(to top, ${STOPS.map((c) => `rgb(${c.join(",")})`).join(", ")})`;
    const ticks = $("cb-ticks");
    ticks.textContent = "";
    for (let i = 4; i >= 0; i--) {
      const d = document.createElement("div");
      d.textContent = (a + ((b - a) * i) / 4).toFixed(2);
      ticks.appendChild(d);
    }
  }

  setupSliders() {
    const r = info.resolution;
    for (const [id, i] of [["clip-lo", 0], ["clip-hi", 1]]) {
      const el = $(id);
      el.min = this.lo[2]; el.max = this.hi[2]; el.step = r; el.value = this.clip[i];
      el.oninput = () => { this.setClip(i, parseFloat(el.value)); };
    }
    $("slice-axis").onchange = () => this.setSlice(parseInt($("slice-axis").value, 10));
    $("slice-pos").oninput = () => { this.slicePos = parseFloat($("slice-pos").value); this.sliderText(); this.dirty = true; };
    $("color-by").onchange = () => { this.opt.byProb = $("color-by").value === "probability"; this.colorBar(); this.dirty = true; };
    $("grid").onchange = () => { this.opt.grid = $("grid").checked; this.dirty = true; };
    $("free").checked = this.opt.free;
    $("free").onchange = () => this.setFree($("free").checked);
    this.sliderText();
  }

  setClip(i, v) {
    this.clip[i] = v;
    if (this.clip[0] > this.clip[1]) this.clip[1 - i] = v;
    $("clip-lo").value = this.clip[0]; $("clip-hi").value = this.clip[1];
    this.sliderText();
    this.dirty = true;
  }

  setSlice(axis) {
    this.opt.sliceAxis = axis;
    $("slice-axis").value = axis;
    const el = $("slice-pos");
    if (axis >= 0) {
      el.min = this.lo[axis]; el.max = this.hi[axis]; el.step = info.resolution;
      if (this.slicePos === undefined || this.sliceAxisWas !== axis) this.slicePos = (this.lo[axis] + this.hi[axis]) / 2;
      el.value = this.slicePos;
      this.sliceAxisWas = axis;
    }
    el.disabled = axis < 0;
    this.sliderText();
    this.dirty = true;
  }

  sliderText() {
    $("clip-text").textContent = `${this.clip[0].toFixed(2)} to ${this.clip[1].toFixed(2)} m`;
    $("slice-text").textContent = this.opt.sliceAxis >= 0 ? `${"xyz"[this.opt.sliceAxis]} = ${this.slicePos.toFixed(2)} m` : "off";
  }

  bindInput() {
    const cv = this.canvas;
    let drag = null;
    cv.addEventListener("contextmenu", (e) => e.preventDefault());
    cv.addEventListener("pointerdown", (e) => {
      drag = { x: e.clientX, y: e.clientY, moved: 0, pan: e.button === 2 || e.shiftKey };
      cv.setPointerCapture(e.pointerId);
    });
    cv.addEventListener("pointermove", (e) => {
      if (!drag) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX; drag.y = e.clientY; drag.moved += Math.abs(dx) + Math.abs(dy);
      if (drag.pan) this.pan(dx, dy); else this.orbit(dx, dy);
    });
    cv.addEventListener("pointerup", (e) => {
      if (drag && drag.moved < 4 && !drag.pan) this.pick(e.clientX, e.clientY);
      drag = null;
    });
    cv.addEventListener("wheel", (e) => { e.preventDefault(); this.zoom(Math.exp(e.deltaY * 0.0015)); }, { passive: false });
    window.addEventListener("resize", () => { this.dirty = true; });
    window.addEventListener("keydown", (e) => this.key(e));
  }

  orbit(dx, dy) {
    this.cam.yaw -= dx * 0.006;
    this.cam.pitch = Math.min(Math.max(this.cam.pitch + dy * 0.006, -1.5705), 1.5705);
    this.moved();
  }

  pan(dx, dy) {
    const m = this.matrices(), per = (2 * this.cam.dist * Math.tan(FOV / 2)) / m.h;
    const right = [m.view[0], m.view[4], m.view[8]], up = [m.view[1], m.view[5], m.view[9]];
    this.cam.target = V3.add(this.cam.target, V3.add(V3.scale(right, -dx * per), V3.scale(up, dy * per)));
    this.moved();
  }

  zoom(f) {
    this.cam.dist = Math.max(this.cam.dist * f, info.resolution);
    this.moved();
  }

  moved() { this.dirty = true; this.scheduleDetail(); }

  key(e) {
    if (e.target.tagName === "INPUT" || e.target.tagName === "SELECT") return;
    const r = info.resolution, k = e.key;
    const act = {
      r: () => this.resetCamera(), t: () => { this.cam.pitch = 1.5705; this.moved(); },
      c: () => { $("color-by").value = this.opt.byProb ? "height" : "probability"; $("color-by").onchange(); },
      g: () => { $("grid").checked = !this.opt.grid; $("grid").onchange(); },
      f: () => this.setFree(!this.opt.free),
      "[": () => this.setClip(1, this.clip[1] - r), "]": () => this.setClip(1, this.clip[1] + r),
      "{": () => this.setClip(0, this.clip[0] - r), "}": () => this.setClip(0, this.clip[0] + r),
      x: () => this.setSlice(this.opt.sliceAxis === 0 ? -1 : 0),
      y: () => this.setSlice(this.opt.sliceAxis === 1 ? -1 : 1),
      z: () => this.setSlice(this.opt.sliceAxis === 2 ? -1 : 2),
      ",": () => this.moveSlice(-r), ".": () => this.moveSlice(r),
      "+": () => this.zoom(0.8), "=": () => this.zoom(0.8), "-": () => this.zoom(1.25),
      ArrowLeft: () => this.orbit(-20, 0), ArrowRight: () => this.orbit(20, 0),
      ArrowUp: () => this.orbit(0, 20), ArrowDown: () => this.orbit(0, -20),
    }[k];
    if (act) { act(); e.preventDefault(); } else if (!toggleHelp(k)) return;
  }

  moveSlice(d) {
    if (this.opt.sliceAxis < 0) return;
    this.slicePos += d;
    $("slice-pos").value = this.slicePos;
    this.sliderText();
    this.dirty = true;
  }

  scheduleDetail() {
    if (this.baseLevel === 0 || window.OCCMAP_EMBED) return;
    clearTimeout(this.detailTimer);
    this.detailTimer = setTimeout(() => guarded(() => this.updateDetail()), 300);
  }

  // Finer cells for a box around where the camera looks, aligned to the
  // base level's cells so that each base box is either all inside it
  // (hidden) or all outside (shown).
  async updateDetail() {
    const half = this.cam.dist * Math.tan(FOV / 2) * 1.5, cell = info.resolution * 2 ** this.baseLevel;
    const t = this.cam.target;
    const min = [t[0] - half, t[1] - half, this.lo[2]].map((v) => Math.floor(v / cell) * cell);
    const max = [t[0] + half, t[1] + half, this.hi[2]].map((v) => Math.ceil(v / cell) * cell);
    const key = min.concat(max).join(",");
    if (key === this.lastRegion) return;
    this.lastRegion = key;
    const version = info.version;
    // Free space shown takes its boxes out of the detail's share.
    const budget = Math.max(0, this.detailBudget - (this.opt.free && this.free ? this.free.count : 0));
    const c = decodeCells(await src.detail(min, max.map((v) => v - 1e-9 * cell), this.baseLevel, budget));
    if (version !== info.version || key !== this.lastRegion) return;
    this.r.drop(this.detail);
    this.detail = null;
    if (c.probs.length > 0 && c.level < this.baseLevel) {
      this.detail = Object.assign(this.r.layer(c.keys, c.probs), c, { cell: info.resolution * 2 ** c.level, region: [min, max] });
    }
    this.status();
    this.dirty = true;
  }

  // The box a click's ray meets first (among those drawn), then the
  // server's answer for it: `occmap query --point` at its centre, or for a
  // coarse box at the first occupied cell the ray meets inside it.
  async pick(x, y) {
    const m = this.matrices(), rect = this.canvas.getBoundingClientRect();
    const nx = ((x - rect.left) / m.w) * 2 - 1, ny = 1 - ((y - rect.top) / m.h) * 2;
    const inv = M4.invert(m.viewProj);
    const unp = (z) => { const q = M4.apply(inv, [nx, ny, z, 1]); return [q[0] / q[3], q[1] / q[3], q[2] / q[3]]; };
    const o = unp(-1), d = V3.norm(V3.sub(unp(1), o));
    let best = null;
    for (const layer of [this.base, this.detail]) {
      if (!layer) continue;
      const hide = layer === this.base && this.detail ? this.detail.region : null;
      const k = layer.keys, s = layer.cell;
      for (let i = 0; i < layer.count; i++) {
        const c = [(k[3 * i] + 0.5) * s, (k[3 * i + 1] + 0.5) * s, (k[3 * i + 2] + 0.5) * s];
        if (this.hidden(c, s, hide)) continue;
        let t0 = -Infinity, t1 = Infinity;
        for (let a = 0; a < 3; a++) {
          const ta = (c[a] - s / 2 - o[a]) / d[a], tb = (c[a] + s / 2 - o[a]) / d[a];
          t0 = Math.max(t0, Math.min(ta, tb)); t1 = Math.min(t1, Math.max(ta, tb));
        }
        if (t0 <= t1 && t1 > 0 && (!best || t0 < best.t)) best = { t: t0, c, level: layer.level, s };
      }
    }
    if (!best) { $("readout").textContent = "nothing drawn there"; hook.lastReadout = null; return; }
    let p = best.c, note = best.level > 0 ? `(in a level-${best.level} box)` : "";
    if (best.level > 0) {
      const entry = V3.add(o, V3.scale(d, best.t - best.s * 1e-3));
      const hit = await guarded(() => src.ray(entry, d, best.s * Math.sqrt(3)));
      if (hit && hit.hit) p = hit.center;
    }
    const q = await guarded(() => src.query(p));
    if (q) showReadout(q, note);
  }
}

// ---- 2D ------------------------------------------------------------------

class View2D {
  constructor() {
    this.canvas = $("img");
    $("gl").style.display = "none";
    this.canvas.style.display = "block";
    $("colorbar").style.display = "none";
    $("gizmo").style.display = "none";
    this.bindInput();
  }

  async load() {
    this.im = info.image;
    const img = new Image();
    await new Promise((res, rej) => {
      img.onload = res;
      img.onerror = () => rej(new Error("the map's picture did not load"));
      img.src = src.imageUrl();
    });
    this.img = img;
    this.reset();
  }

  async reload() { await this.load(); }

  reset() {
    const w = this.canvas.clientWidth, h = this.canvas.clientHeight;
    this.scale = Math.min(w / this.im.width, h / this.im.height) * 0.95;
    this.ox = (w - this.im.width * this.scale) / 2;
    this.oy = (h - this.im.height * this.scale) / 2;
    this.draw();
  }

  draw() {
    const cv = this.canvas, dpr = window.devicePixelRatio || 1;
    const W = Math.round(cv.clientWidth * dpr), H = Math.round(cv.clientHeight * dpr);
    if (cv.width !== W || cv.height !== H) { cv.width = W; cv.height = H; }
    const ctx = cv.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = `rgb(${BG.join(",")})`;
    ctx.fillRect(0, 0, cv.clientWidth, cv.clientHeight);
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(this.img, this.ox, this.oy, this.im.width * this.scale, this.im.height * this.scale);
    $("lod").textContent = `${this.im.width} x ${this.im.height} cells, zoom ${this.scale.toFixed(2)}`;
    frameCount();
    if (hook.onFrame) { const f = hook.onFrame; hook.onFrame = null; f(); }
  }

  imageToScreen(px, py) { return [this.ox + (px + 0.5) * this.scale, this.oy + (py + 0.5) * this.scale]; }

  // The world point at the centre of the picture's pixel under (x, y).
  worldAt(x, y) {
    const px = Math.floor((x - this.ox) / this.scale), py = Math.floor((y - this.oy) / this.scale);
    if (px < 0 || py < 0 || px >= this.im.width || py >= this.im.height) return null;
    const r = this.im.resolution;
    return [this.im.left + (px + 0.5) * r, this.im.top - (py + 0.5) * r, 0];
  }

  async readAt(x, y) {
    const p = this.worldAt(x, y);
    if (!p) return;
    if (this.busy) { this.pending = [x, y]; return; }
    this.busy = true;
    try {
      const q = await guarded(() => src.query(p));
      if (q) showReadout(q);
    } finally {
      this.busy = false;
      if (this.pending) { const [a, b] = this.pending; this.pending = null; this.readAt(a, b); }
    }
  }

  bindInput() {
    const cv = this.canvas;
    let drag = null;
    cv.addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY }; cv.setPointerCapture(e.pointerId); });
    cv.addEventListener("pointermove", (e) => {
      if (drag) {
        this.ox += e.clientX - drag.x; this.oy += e.clientY - drag.y;
        drag = { x: e.clientX, y: e.clientY };
        this.draw();
      } else this.readAt(e.clientX, e.clientY);
    });
    cv.addEventListener("pointerup", (e) => { drag = null; this.readAt(e.clientX, e.clientY); });
    cv.addEventListener("wheel", (e) => {
      e.preventDefault();
      const f = Math.exp(-e.deltaY * 0.0015);
      this.ox = e.clientX - (e.clientX - this.ox) * f; this.oy = e.clientY - (e.clientY - this.oy) * f;
      this.scale *= f;
      this.draw();
    }, { passive: false });
    window.addEventListener("resize", () => this.draw());
    window.addEventListener("keydown", (e) => {
      if (e.key === "r") this.reset();
      else if (e.key === "+" || e.key === "=") this.zoomCentre(1.25);
      else if (e.key === "-") this.zoomCentre(0.8);
      else toggleHelp(e.key);
    });
  }

  zoomCentre(f) {
    const cx = this.canvas.clientWidth / 2, cy = this.canvas.clientHeight / 2;
    this.ox = cx - (cx - this.ox) * f; this.oy = cy - (cy - this.oy) * f; this.scale *= f;
    this.draw();
  }
}

function toggleHelp(k) {
  const h = $("help");
  if (k === "h" || k === "?") h.style.display = h.style.display === "block" ? "none" : "block";
  else if (k === "Escape") h.style.display = "none";
  else return false;
  return true;
}

// ---- The tests' hook -------------------------------------------------------

Object.assign(hook, {
  background: BG,
  // The colour the shader gives the top face of a box centred at height z.
  colorOfHeight(z) {
    const [a, b] = view.zRange;
    return colorAt((z - a) / Math.max(b - a, 1e-9)).map(Math.round);
  },
  project: (p) => view.project(p),
  // Waits until what is drawn is on the canvas (3D).
  finish() { if (view.r) view.r.finish(); },
  imageToScreen: (px, py) => view.imageToScreen(px, py),
  // 2D: this many screen pixels a cell, the picture's top-left corner at (x, y).
  setZoom(scale, x, y) { view.scale = scale; view.ox = x; view.oy = y; view.draw(); },
  getCamera: () => JSON.parse(JSON.stringify(view.cam)),
  setCamera(c) { Object.assign(view.cam, c); view.moved(); },
  set(o) {
    if ("grid" in o) { $("grid").checked = o.grid; $("grid").onchange(); }
    // clip: [bottom, top] in metres; null keeps that end where it is.
    if ("clip" in o) {
      if (o.clip[0] !== null) view.setClip(0, o.clip[0]);
      if (o.clip[1] !== null) view.setClip(1, o.clip[1]);
    }
    if ("slice" in o) view.setSlice(o.slice);
    if ("free" in o) view.setFree(o.free);
  },
  free: FREE,
  freeAlpha: FREE_ALPHA,
  // Resolves after the next frame is drawn.
  frame() { return new Promise((res) => { hook.onFrame = res; view.dirty = true; if (view instanceof View2D) view.draw(); }); },
  overlayRects() {
    return [...document.querySelectorAll(".panel, #gizmo")].filter((e) => e.offsetParent !== null)
      .map((e) => { const r = e.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; });
  },
});

$("help-button").onclick = () => toggleHelp("h");
start();
