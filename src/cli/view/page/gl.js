"use strict";
// occmap view's WebGL2 side: 4x4 matrices, instanced boxes, lines.
// Matrices are column-major Float32Arrays, as WebGL takes them.

const M4 = {
  perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
    return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1,
      0, 0, 2 * far * near * nf, 0]);
  },
  lookAt(eye, at, up) {
    const z = V3.norm(V3.sub(eye, at)), x = V3.norm(V3.cross(up, z)), y = V3.cross(z, x);
    return new Float32Array([x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
      -V3.dot(x, eye), -V3.dot(y, eye), -V3.dot(z, eye), 1]);
  },
  mul(a, b) {
    const o = new Float32Array(16);
    for (let c = 0; c < 4; c++)
      for (let r = 0; r < 4; r++) {
        let s = 0;
        for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
        o[c * 4 + r] = s;
      }
    return o;
  },
  // a * [x, y, z, w]
  apply(m, v) {
    const o = [0, 0, 0, 0];
    for (let r = 0; r < 4; r++) o[r] = m[r] * v[0] + m[4 + r] * v[1] + m[8 + r] * v[2] + m[12 + r] * v[3];
    return o;
  },
  invert(m) {
    // Gauss-Jordan on a copy in doubles: exact enough for unprojecting a click.
    const a = Array.from(m), inv = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1];
    const at = (M, r, c) => M[c * 4 + r];
    const set = (M, r, c, v) => { M[c * 4 + r] = v; };
    for (let c = 0; c < 4; c++) {
      let p = c;
      for (let r = c + 1; r < 4; r++) if (Math.abs(at(a, r, c)) > Math.abs(at(a, p, c))) p = r;
      for (let k = 0; k < 4; k++) {
        let t = at(a, c, k); set(a, c, k, at(a, p, k)); set(a, p, k, t);
        t = at(inv, c, k); set(inv, c, k, at(inv, p, k)); set(inv, p, k, t);
      }
      const d = at(a, c, c);
      for (let k = 0; k < 4; k++) { set(a, c, k, at(a, c, k) / d); set(inv, c, k, at(inv, c, k) / d); }
      for (let r = 0; r < 4; r++) {
        if (r === c) continue;
        const f = at(a, r, c);
        for (let k = 0; k < 4; k++) {
          set(a, r, k, at(a, r, k) - f * at(a, c, k));
          set(inv, r, k, at(inv, r, k) - f * at(inv, c, k));
        }
      }
    }
    return inv;
  },
};

const V3 = {
  add: (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]],
  sub: (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]],
  scale: (a, s) => [a[0] * s, a[1] * s, a[2] * s],
  dot: (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2],
  cross: (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]],
  norm(a) { const l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; },
};

// Viridis at nine stops; the shader, the colour bar and the test hook all
// interpolate these linearly, so they agree.
const STOPS = [[68, 1, 84], [71, 45, 123], [59, 82, 139], [44, 114, 142], [33, 145, 140],
  [40, 174, 128], [94, 201, 98], [173, 220, 48], [253, 231, 37]];

function colorAt(t) {
  t = Math.min(Math.max(t, 0), 1) * 8;
  const i = Math.min(Math.floor(t), 7), f = t - i;
  return STOPS[i].map((c, k) => c + (STOPS[i + 1][k] - c) * f);
}

// Brightness of each face: the top at full colour, so that a box seen from
// above shows exactly its colour-bar colour.
const SHADE = { top: 1.0, bottom: 0.5, x: 0.82, y: 0.68 };

// Free space: a translucent point at each free cell's centre, one flat
// colour, so that a pixel under n points is the background moved n times by
// FREE_ALPHA towards FREE (whatever the order they are drawn in). Points,
// not boxes: translucent boxes of a room's free space cover each pixel
// dozens of times, which software GL takes seconds a frame to fill.
const FREE = [120, 200, 255];
const FREE_ALPHA = 0.35;

const BOX_VS = `#version 300 es
layout(location=0) in vec3 aPos;
layout(location=1) in float aShade;
layout(location=2) in ivec3 aKey;
layout(location=3) in float aProb;
uniform mat4 uViewProj;
uniform float uCell;
uniform vec2 uClip;
uniform int uSliceAxis;
uniform float uSlicePos;
uniform int uHide;
uniform vec3 uHideMin, uHideMax;
uniform int uByProb;
uniform vec2 uZRange;
uniform vec3 uStops[9];
uniform int uFlat;
uniform vec3 uFlatColor;
uniform int uPoints;
uniform float uPointScale;
out vec3 vColor;
vec3 cmap(float t) {
  t = clamp(t, 0.0, 1.0) * 8.0;
  int i = int(min(floor(t), 7.0));
  return mix(uStops[i], uStops[i + 1], t - float(i));
}
void main() {
  vec3 c = (vec3(aKey) + 0.5) * uCell;
  bool hide = c.z < uClip.x || c.z > uClip.y;
  if (uSliceAxis >= 0) hide = hide || abs(c[uSliceAxis] - uSlicePos) > 0.5 * uCell;
  if (uHide == 1) hide = hide || (all(greaterThan(c, uHideMin)) && all(lessThan(c, uHideMax)));
  if (hide) { gl_Position = vec4(0.0, 0.0, -2.0, 1.0); vColor = vec3(0.0); return; }
  if (uPoints == 1) {
    // A third of the cell's size on the screen, 2 to 16 pixels.
    gl_Position = uViewProj * vec4(c, 1.0);
    gl_PointSize = clamp(uCell * uPointScale / gl_Position.w / 3.0, 2.0, 16.0);
  } else {
    gl_Position = uViewProj * vec4(c + aPos * uCell, 1.0);
  }
  float t = uByProb == 1 ? aProb : (c.z - uZRange.x) / max(uZRange.y - uZRange.x, 1e-9);
  vColor = uFlat == 1 ? uFlatColor : cmap(t) * aShade;
}`;

const BOX_FS = `#version 300 es
precision highp float;
in vec3 vColor;
uniform float uAlpha;
out vec4 o;
void main() { o = vec4(vColor, uAlpha); }`;

const COLOR_FS = `#version 300 es
precision highp float;
in vec3 vColor;
out vec4 o;
void main() { o = vec4(vColor, 1.0); }`;

const LINE_VS = `#version 300 es
layout(location=0) in vec3 aPos;
uniform mat4 uViewProj;
uniform vec3 uColor;
out vec3 vColor;
void main() { gl_Position = uViewProj * vec4(aPos, 1.0); vColor = uColor; }`;

function compile(gl, vs, fs) {
  const p = gl.createProgram();
  for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    gl.attachShader(p, s);
  }
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
  const u = {};
  const n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
  for (let i = 0; i < n; i++) {
    const name = gl.getActiveUniform(p, i).name.replace(/\[0\]$/, "");
    u[name] = gl.getUniformLocation(p, name);
  }
  return { p, u };
}

// A unit cube centred on 0: 36 corners with each face's shade.
function cubeVertices() {
  const out = [];
  const face = (corners, shade) => {
    for (const i of [0, 1, 2, 0, 2, 3]) out.push(...corners[i], shade);
  };
  const h = 0.5;
  face([[-h, -h, h], [h, -h, h], [h, h, h], [-h, h, h]], SHADE.top);
  face([[-h, -h, -h], [-h, h, -h], [h, h, -h], [h, -h, -h]], SHADE.bottom);
  face([[h, -h, -h], [h, h, -h], [h, h, h], [h, -h, h]], SHADE.x);
  face([[-h, -h, -h], [-h, -h, h], [-h, h, h], [-h, h, -h]], SHADE.x);
  face([[-h, h, -h], [-h, h, h], [h, h, h], [h, h, -h]], SHADE.y);
  face([[-h, -h, -h], [h, -h, -h], [h, -h, h], [-h, -h, h]], SHADE.y);
  return new Float32Array(out);
}

class Renderer {
  constructor(canvas) {
    const gl = canvas.getContext("webgl2", { antialias: true, preserveDrawingBuffer: true });
    if (!gl) throw new Error("this browser has no WebGL2");
    this.gl = gl;
    this.box = compile(gl, BOX_VS, BOX_FS);
    this.line = compile(gl, LINE_VS, COLOR_FS);
    this.cube = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.cube);
    gl.bufferData(gl.ARRAY_BUFFER, cubeVertices(), gl.STATIC_DRAW);
    this.lineBuf = gl.createBuffer();
    this.lineVao = gl.createVertexArray();
    gl.bindVertexArray(this.lineVao);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.lineBuf);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 12, 0);
    gl.bindVertexArray(null);
    this.stops = new Float32Array(STOPS.flat().map((c) => c / 255));
  }

  // A set of boxes of one level: keys (Int32Array, 3 a box), probabilities (Uint8Array).
  layer(keys, probs) {
    const gl = this.gl, vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.cube);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 16, 0);
    gl.enableVertexAttribArray(1);
    gl.vertexAttribPointer(1, 1, gl.FLOAT, false, 16, 12);
    const kb = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, kb);
    gl.bufferData(gl.ARRAY_BUFFER, keys, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(2);
    gl.vertexAttribIPointer(2, 3, gl.INT, 12, 0);
    gl.vertexAttribDivisor(2, 1);
    const pb = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, pb);
    gl.bufferData(gl.ARRAY_BUFFER, probs, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(3);
    gl.vertexAttribPointer(3, 1, gl.UNSIGNED_BYTE, true, 1, 0);
    gl.vertexAttribDivisor(3, 1);
    gl.bindVertexArray(null);
    return { vao, buffers: [kb, pb], count: probs.length };
  }

  // Waits until the frame drawn so far is done (reading one pixel back
  // does): software GL may otherwise draw it long after draw() returns.
  finish() {
    const gl = this.gl, px = new Uint8Array(4);
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
  }

  drop(layer) {
    if (!layer) return;
    this.gl.deleteVertexArray(layer.vao);
    layer.buffers.forEach((b) => this.gl.deleteBuffer(b));
  }

  begin(width, height, bg) {
    const gl = this.gl;
    gl.viewport(0, 0, width, height);
    gl.clearColor(bg[0] / 255, bg[1] / 255, bg[2] / 255, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.enable(gl.CULL_FACE);
  }

  // u: viewProj, cell, clip [lo, hi], sliceAxis (-1 off), slicePos, hide
  // (null or [min, max]), byProb, zRange; flat (a colour, 0..255) and
  // alpha for translucent boxes of one colour, drawn after the opaque ones;
  // pointScale (pixels a metre at distance 1): a point at each centre instead.
  drawBoxes(layer, u) {
    if (!layer || layer.count === 0) return;
    const gl = this.gl, b = this.box;
    gl.useProgram(b.p);
    gl.uniformMatrix4fv(b.u.uViewProj, false, u.viewProj);
    gl.uniform1f(b.u.uCell, u.cell);
    gl.uniform2f(b.u.uClip, u.clip[0], u.clip[1]);
    gl.uniform1i(b.u.uSliceAxis, u.sliceAxis);
    gl.uniform1f(b.u.uSlicePos, u.slicePos);
    gl.uniform1i(b.u.uHide, u.hide ? 1 : 0);
    const hide = u.hide || [[0, 0, 0], [0, 0, 0]];
    gl.uniform3fv(b.u.uHideMin, hide[0]);
    gl.uniform3fv(b.u.uHideMax, hide[1]);
    gl.uniform1i(b.u.uByProb, u.byProb ? 1 : 0);
    gl.uniform2f(b.u.uZRange, u.zRange[0], u.zRange[1]);
    gl.uniform3fv(b.u.uStops, this.stops);
    const flat = u.flat || [0, 0, 0], alpha = u.alpha === undefined ? 1 : u.alpha;
    gl.uniform1i(b.u.uFlat, u.flat ? 1 : 0);
    gl.uniform3f(b.u.uFlatColor, flat[0] / 255, flat[1] / 255, flat[2] / 255);
    gl.uniform1f(b.u.uAlpha, alpha);
    gl.uniform1i(b.u.uPoints, u.pointScale ? 1 : 0);
    gl.uniform1f(b.u.uPointScale, u.pointScale || 0);
    if (alpha < 1) {
      // Blend the colour only; the canvas stays opaque.
      gl.enable(gl.BLEND);
      gl.blendFuncSeparate(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA, gl.ZERO, gl.ONE);
      gl.depthMask(false);
    }
    gl.bindVertexArray(layer.vao);
    if (u.pointScale) gl.drawArraysInstanced(gl.POINTS, 0, 1, layer.count);
    else gl.drawArraysInstanced(gl.TRIANGLES, 0, 36, layer.count);
    gl.bindVertexArray(null);
    if (alpha < 1) {
      gl.disable(gl.BLEND);
      gl.depthMask(true);
    }
  }

  // points: Float32Array of segment ends (x, y, z each).
  drawLines(points, viewProj, color) {
    if (points.length === 0) return;
    const gl = this.gl, l = this.line;
    gl.useProgram(l.p);
    gl.uniformMatrix4fv(l.u.uViewProj, false, viewProj);
    gl.uniform3f(l.u.uColor, color[0] / 255, color[1] / 255, color[2] / 255);
    gl.bindVertexArray(this.lineVao);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.lineBuf);
    gl.bufferData(gl.ARRAY_BUFFER, points, gl.DYNAMIC_DRAW);
    gl.drawArrays(gl.LINES, 0, points.length / 3);
    gl.bindVertexArray(null);
  }
}
