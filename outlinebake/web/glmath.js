// outlinebake web: small WebGL2 helpers shared by the check report and the
// OdSSAO viewer. Matrices are column-major Float32Arrays (OpenGL conventions:
// view space looks down -z). No dependencies.
"use strict";
(function () {
  const OB = (window.OB = window.OB || {});

  // base64 of little-endian numbers -> a typed array (Float32Array, Uint32Array)
  OB.decode = function (text, Type) {
    const bin = atob(text || "");
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Type(bytes.buffer, 0, bytes.length / Type.BYTES_PER_ELEMENT);
  };

  OB.data = function (id) {
    return JSON.parse(document.getElementById(id).textContent);
  };

  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
    a[0] * b[1] - a[1] * b[0]];
  const norm = (a) => { const l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; };
  OB.vec = { sub, dot, cross, norm };

  // world -> view, as Camera.view_matrix() in outlinebake/render/camera.py
  OB.lookAt = function (eye, target, up) {
    const f = norm(sub(target, eye));
    const s = norm(cross(f, up));
    const u = cross(s, f);
    const m = new Float64Array(16);
    m[0] = s[0]; m[4] = s[1]; m[8] = s[2];
    m[1] = u[0]; m[5] = u[1]; m[9] = u[2];
    m[2] = -f[0]; m[6] = -f[1]; m[10] = -f[2];
    m[12] = -dot(s, eye); m[13] = -dot(u, eye); m[14] = dot(f, eye); m[15] = 1;
    return m;
  };

  // as Camera.projection(): fov vertical in degrees
  OB.perspective = function (fov, aspect, near, far) {
    const t = 1 / Math.tan((fov * Math.PI) / 360);
    const m = new Float64Array(16);
    m[0] = t / aspect; m[5] = t;
    m[10] = (far + near) / (near - far); m[11] = -1;
    m[14] = (2 * far * near) / (near - far);
    return m;
  };

  OB.mul = function (a, b) {
    const r = new Float64Array(16);
    for (let c = 0; c < 4; c++)
      for (let rr = 0; rr < 4; rr++) {
        let s = 0;
        for (let k = 0; k < 4; k++) s += a[k * 4 + rr] * b[c * 4 + k];
        r[c * 4 + rr] = s;
      }
    return r;
  };

  // view-space depth (-z) of a point
  OB.viewDepth = (view, p) => -(view[2] * p[0] + view[6] * p[1] + view[10] * p[2] + view[14]);

  // near and far around a box, as Renderer._setup_view(): far 2 % past the farthest
  // corner, near 2 % before the nearest, at least far / 1000
  OB.depthRange = function (view, bounds) {
    let lo = Infinity, hi = -Infinity;
    for (let i = 0; i < 8; i++) {
      const p = [bounds[i & 1 ? 3 : 0], bounds[i & 2 ? 4 : 1], bounds[i & 4 ? 5 : 2]];
      const d = OB.viewDepth(view, p);
      lo = Math.min(lo, d); hi = Math.max(hi, d);
    }
    const far = Math.max(hi * 1.02, 1e-30);
    let near = lo * 0.98;
    if (near < far * 1e-3) near = far * 1e-3;
    return [near, far];
  };

  OB.rendererName = function (gl) {
    const ext = gl.getExtension("WEBGL_debug_renderer_info");
    return ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
  };

  OB.f32 = (m) => Float32Array.from(m);

  OB.program = function (gl, vsText, fsText, name) {
    const compile = (type, text) => {
      const s = gl.createShader(type);
      gl.shaderSource(s, text);
      gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS))
        throw new Error(`${name}: shader: ${gl.getShaderInfoLog(s)}`);
      return s;
    };
    const p = gl.createProgram();
    gl.attachShader(p, compile(gl.VERTEX_SHADER, vsText));
    gl.attachShader(p, compile(gl.FRAGMENT_SHADER, fsText));
    gl.bindAttribLocation(p, 0, "a_position");
    gl.bindAttribLocation(p, 1, "a_color");
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS))
      throw new Error(`${name}: link: ${gl.getProgramInfoLog(p)}`);
    const u = {};
    const n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
    for (let i = 0; i < n; i++) {
      const info = gl.getActiveUniform(p, i);
      u[info.name.replace(/\[0\]$/, "")] = gl.getUniformLocation(p, info.name);
    }
    return { program: p, u };
  };

  // a VAO over a float32 xyz buffer (attribute 0), optional RGBA8 colours (attribute 1)
  // and optional uint32 indices
  OB.vao = function (gl, positions, indices, colors) {
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const vb = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, vb);
    gl.bufferData(gl.ARRAY_BUFFER, positions, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
    if (colors) {
      const cb = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, cb);
      gl.bufferData(gl.ARRAY_BUFFER, colors, gl.STATIC_DRAW);
      gl.enableVertexAttribArray(1);
      gl.vertexAttribPointer(1, 4, gl.UNSIGNED_BYTE, true, 0, 0);
    }
    if (indices) {
      const ib = gl.createBuffer();
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ib);
      gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
    }
    gl.bindVertexArray(null);
    return vao;
  };

  // the median of n timed frames, each drawn by draw(i) and finished with a
  // one-pixel read (so the time is the GPU's, not only the submission)
  OB.timeFrames = function (gl, draw, n) {
    const px = new Uint8Array(4);
    const times = [];
    for (let i = 0; i < n; i++) {
      const t0 = performance.now();
      draw(i);
      gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
      times.push(performance.now() - t0);
    }
    times.sort((a, b) => a - b);
    return { median: times[times.length >> 1], min: times[0], max: times[times.length - 1], n };
  };
})();
