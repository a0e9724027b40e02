// Drawing the mesh the gateway's poses move: WebGL2 (Canvas 2D where WebGL2 is missing).
// The triangles come in drawing order (interior, teeth, tongue, then skin: the layers back to
// front), each corner with its texture coordinates and each triangle with its texture (the
// face photograph or the painted mouth parts), as facesynth's own renderer draws them.
//
// Everything that does not move is made once: the vertices (one per distinct node and texture
// coordinates), their texture coordinates, the index buffer and the textures.  A frame is one
// upload of the vertices' positions (a preallocated Float32Array, bufferSubData) and one draw
// call per part (each run of layers that samples the same texture), with nothing allocated.

const VERTEX = `#version 300 es
in vec2 a_pos; in vec2 a_uv;
uniform vec2 u_frame;
out vec2 v_uv;
void main() {
  v_uv = a_uv;
  gl_Position = vec4(a_pos.x / u_frame.x * 2.0 - 1.0, 1.0 - a_pos.y / u_frame.y * 2.0, 0.0, 1.0);
}`;
const FRAGMENT = `#version 300 es
precision mediump float;
in vec2 v_uv;
uniform sampler2D u_tex;
out vec4 color;
void main() { color = texture(u_tex, v_uv); }`;

// The canvas' backing store is its CSS size times devicePixelRatio, the ratio clamped to this
// (a phone's 3 or 4 would triple the pixels to fill for detail a 512×320 texture has not got).
export const MAX_PIXEL_RATIO = 2;

function loadImage(url) {
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => resolve(img);
    img.onerror = () => reject(new Error(`cannot load ${url}`));
    img.src = url;
  });
}

export async function loadMesh() {
  const mesh = await (await fetch("/face/mesh.json")).json();
  mesh.images = await Promise.all(mesh.textures.map(loadImage));
  return mesh;
}

// The mesh as the GPU wants it: distinct (node, u, v) corners as vertices, the triangles as
// indices into them, and the parts: [texture, first index, index count] per run of triangles
// (in drawing order) that sample the same texture.
export function meshBuffers(mesh) {
  const vertexOf = new Map();
  const node = [];
  const uv = [];
  const index = new Uint16Array(mesh.triangles.length * 3);
  const parts = [];
  mesh.triangles.forEach((tri, i) => {
    const tex = mesh.texture[i];
    if (!parts.length || parts[parts.length - 1][0] !== tex) parts.push([tex, i * 3, 0]);
    parts[parts.length - 1][2] += 3;
    tri.forEach((n, c) => {
      const [u, v] = mesh.uv[i][c];
      const key = `${tex}:${n}:${u}:${v}`;
      let k = vertexOf.get(key);
      if (k === undefined) {
        k = node.length;
        vertexOf.set(key, k);
        node.push(n);
        uv.push(u, v);
      }
      index[i * 3 + c] = k;
    });
  });
  return { node: Uint16Array.from(node), uv: Float32Array.from(uv), index, parts };
}

export class FaceView {
  constructor(canvas, mesh) {
    this.canvas = canvas;
    this.mesh = mesh;
    const [fw, fh] = mesh.frame_size;
    this.frame = [fw, fh];
    this.buffers = meshBuffers(mesh);
    this.positions = new Float32Array(this.buffers.node.length * 2);
    this.sized = false;
    if (typeof ResizeObserver !== "undefined") {
      // the backing size follows the canvas' CSS size, read when it changes, not per frame
      new ResizeObserver((entries) => {
        const e = entries[entries.length - 1];
        const box = e.contentBoxSize && e.contentBoxSize[0];
        this.cssSize = box ? [box.inlineSize, box.blockSize] : [e.contentRect.width, e.contentRect.height];
        this.sized = false;
      }).observe(canvas);
    }
    const want = new URLSearchParams(location.search).get("render");
    const gl = want === "2d" ? null : canvas.getContext("webgl2", {
      antialias: false, alpha: false, depth: false, stencil: false,
      preserveDrawingBuffer: false, premultipliedAlpha: true,
    });
    this.kind = gl ? "webgl2" : "canvas2d";
    if (gl) this.initGL(gl); else this.init2D(canvas.getContext("2d"));
  }

  initGL(gl) {
    this.gl = gl;
    const shader = (type, src) => {
      const s = gl.createShader(type);
      gl.shaderSource(s, src); gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
      return s;
    };
    const prog = gl.createProgram();
    gl.attachShader(prog, shader(gl.VERTEX_SHADER, VERTEX));
    gl.attachShader(prog, shader(gl.FRAGMENT_SHADER, FRAGMENT));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
    gl.useProgram(prog);
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const attrib = (name, data, usage) => {
      const buf = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, buf);
      gl.bufferData(gl.ARRAY_BUFFER, data, usage);
      const loc = gl.getAttribLocation(prog, name);
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, 2, gl.FLOAT, false, 0, 0);
      return buf;
    };
    this.posBuf = attrib("a_pos", this.positions, gl.DYNAMIC_DRAW);
    attrib("a_uv", this.buffers.uv, gl.STATIC_DRAW);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, this.buffers.index, gl.STATIC_DRAW);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.posBuf); // the one buffer a frame writes
    this.textures = this.mesh.images.map((img) => {
      const t = gl.createTexture();
      gl.bindTexture(gl.TEXTURE_2D, t);
      gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA, gl.RGBA, gl.UNSIGNED_BYTE, img);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
      return t;
    });
    gl.activeTexture(gl.TEXTURE0);
    gl.uniform1i(gl.getUniformLocation(prog, "u_tex"), 0);
    gl.uniform2f(gl.getUniformLocation(prog, "u_frame"), this.frame[0], this.frame[1]);
    gl.clearColor(0, 0, 0, 1);
  }

  // Canvas 2D: per triangle, the texture's corners in its pixels and the inverse of the
  // texture-space edge matrix, made once (the affine map of facesynth's texture renderer).
  init2D(ctx) {
    this.ctx = ctx;
    const mesh = this.mesh;
    const n = mesh.triangles.length;
    this.tex2d = new Float64Array(n * 6); // per triangle: u0 v0, then inverse [a b; c d]
    this.skip = new Uint8Array(n);
    for (let i = 0; i < n; i++) {
      const img = mesh.images[mesh.texture[i]];
      const [[u0, v0], [u1, v1], [u2, v2]] = mesh.uv[i];
      const ax = u0 * img.width, ay = v0 * img.height;
      const du1 = u1 * img.width - ax, dv1 = v1 * img.height - ay;
      const du2 = u2 * img.width - ax, dv2 = v2 * img.height - ay;
      const det = du1 * dv2 - du2 * dv1;
      if (Math.abs(det) < 1e-9) { this.skip[i] = 1; continue; }
      this.tex2d.set([ax, ay, dv2 / det, -dv1 / det, -du2 / det, du1 / det], i * 6);
    }
  }

  // The canvas' backing size: its CSS size × devicePixelRatio (clamped); the layout is read
  // only when the ResizeObserver said it changed (or where there is none, each frame).
  resize() {
    const dpr = Math.min(MAX_PIXEL_RATIO, Math.max(1, window.devicePixelRatio || 1));
    if (this.sized && dpr === this.dpr) return;
    this.dpr = dpr;
    const [cw, ch] = this.cssSize || [this.canvas.clientWidth, this.canvas.clientHeight];
    const w = Math.max(1, Math.round(cw * dpr));
    const h = Math.max(1, Math.round(ch * dpr));
    if (this.canvas.width !== w || this.canvas.height !== h) {
      this.canvas.width = w; this.canvas.height = h;
    }
    this.sized = this.cssSize !== undefined;
  }

  // nodes: Float32Array of (x, y) pairs in the mesh frame's pixels.
  draw(nodes) {
    this.resize();
    if (this.gl) this.drawGL(nodes); else this.draw2D(nodes);
  }

  drawGL(nodes) {
    const gl = this.gl, node = this.buffers.node, pos = this.positions;
    for (let k = 0; k < node.length; k++) {
      pos[2 * k] = nodes[2 * node[k]];
      pos[2 * k + 1] = nodes[2 * node[k] + 1];
    }
    gl.viewport(0, 0, this.canvas.width, this.canvas.height);
    gl.clear(gl.COLOR_BUFFER_BIT);
    gl.bufferSubData(gl.ARRAY_BUFFER, 0, pos);
    for (const [tex, first, count] of this.buffers.parts) {
      gl.bindTexture(gl.TEXTURE_2D, this.textures[tex]);
      gl.drawElements(gl.TRIANGLES, count, gl.UNSIGNED_SHORT, first * 2);
    }
  }

  // Canvas 2D: each triangle clipped and its texture drawn through the affine map from
  // texture to screen.
  draw2D(nodes) {
    const ctx = this.ctx, mesh = this.mesh, m = this.tex2d;
    const sx = this.canvas.width / this.frame[0], sy = this.canvas.height / this.frame[1];
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#000";
    ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
    const tris = mesh.triangles;
    for (let i = 0; i < tris.length; i++) {
      if (this.skip[i]) continue;
      const [n0, n1, n2] = tris[i];
      const x0 = nodes[2 * n0] * sx, y0 = nodes[2 * n0 + 1] * sy;
      const x1 = nodes[2 * n1] * sx, y1 = nodes[2 * n1 + 1] * sy;
      const x2 = nodes[2 * n2] * sx, y2 = nodes[2 * n2 + 1] * sy;
      const o = i * 6, ax = m[o], ay = m[o + 1];
      const ex1 = x1 - x0, ey1 = y1 - y0, ex2 = x2 - x0, ey2 = y2 - y0;
      // screen = M · (tex − a) + p0, M = [e1 e2] · inverse([t1 t2])
      const m11 = ex1 * m[o + 2] + ex2 * m[o + 3], m21 = ex1 * m[o + 4] + ex2 * m[o + 5];
      const m12 = ey1 * m[o + 2] + ey2 * m[o + 3], m22 = ey1 * m[o + 4] + ey2 * m[o + 5];
      ctx.save();
      ctx.beginPath();
      ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.lineTo(x2, y2); ctx.closePath();
      ctx.clip();
      ctx.setTransform(m11, m12, m21, m22, x0 - m11 * ax - m21 * ay, y0 - m12 * ax - m22 * ay);
      ctx.drawImage(mesh.images[mesh.texture[i]], 0, 0);
      ctx.restore();
    }
  }
}
