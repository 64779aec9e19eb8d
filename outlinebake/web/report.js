// outlinebake check report: the findings list and a WebGL2 view of where they are.
// Data: the JSON in #ob-data (outlinebake/cli/html_report.py). Everything is drawn
// in a handful of draw calls whatever the number of meshes: one for the surfaces
// of the files shown, one each for the tinted faces, the lines and the points.
"use strict";
(function () {
  const OB = window.OB;
  const data = OB.data("ob-data");
  const B = data.buffers;
  const positions = OB.decode(B.positions, Float32Array);
  const triangles = OB.decode(B.triangles, Uint32Array);
  const linePos = OB.decode(B.lines, Float32Array);
  const pointPos = OB.decode(B.points, Float32Array);
  const tintIdx = OB.decode(B.tints, Uint32Array);
  // a simplified copy of the surfaces for big reports, drawn while the camera moves
  const proxyPos = OB.decode(B.proxy_positions, Float32Array);
  const proxyTri = OB.decode(B.proxy_triangles, Uint32Array);

  // one colour per rule shown (RGB 0..255), from html_report.COLORS
  const COLORS = data.colors;
  const WHAT = { lines: "edges drawn as lines", points: "drawn as points", faces: "faces tinted" };

  // ------------------------------------------------------------ findings, flattened
  const findings = [];
  data.files.forEach((f, fi) => f.meshes.forEach((m, mi) => m.findings.forEach((x) => {
    x.file = fi; x.mesh = mi; x.id = findings.length; findings.push(x);
  })));

  // per-element colours: lines and points per vertex, tints expanded per vertex
  function colours(n, ranges) {
    const c = new Uint8Array(n * 4);
    for (const x of findings) {
      const r = x[ranges];
      if (!r) continue;
      const rgb = COLORS[x.code] || [255, 255, 255];
      for (let i = r[0]; i < r[0] + r[1]; i++) c.set([rgb[0], rgb[1], rgb[2], 255], i * 4);
    }
    return c;
  }
  const tintPos = new Float32Array(tintIdx.length * 3);
  for (let i = 0; i < tintIdx.length; i++) tintPos.set(positions.subarray(tintIdx[i] * 3, tintIdx[i] * 3 + 3), i * 3);
  const tintCol = new Uint8Array(tintIdx.length * 4);
  for (const x of findings) {
    if (!x.tints) continue;
    const rgb = COLORS[x.code] || [255, 255, 255];
    for (let i = x.tints[0] * 3; i < (x.tints[0] + x.tints[1]) * 3; i++) tintCol.set([rgb[0], rgb[1], rgb[2], 255], i * 4);
  }

  // per file: the range of its elements in each overlay buffer (files are contiguous)
  for (const f of data.files) {
    for (const key of ["lines", "points", "tints"]) {
      let lo = Infinity, hi = -Infinity;
      for (const m of f.meshes) for (const x of m.findings) if (x[key]) {
        lo = Math.min(lo, x[key][0]); hi = Math.max(hi, x[key][0] + x[key][1]);
      }
      f[key] = lo < hi ? [lo, hi - lo] : [0, 0];
    }
  }

  // ------------------------------------------------------------ the list
  const list = document.getElementById("ob-list");
  // nothing selected: every file is drawn; a selection draws its file only, unless
  // "all files" (the files of a folder may be parts of one scene, or separate assets
  // that all sit at the origin)
  const state = { file: -1, mesh: -1, finding: -1, all: false, hidden: true };
  const c = data.counts;
  document.getElementById("ob-summary").textContent =
    `${c.files} file${c.files === 1 ? "" : "s"}, ${c.meshes} mesh${c.meshes === 1 ? "" : "es"}: ` +
    `${c.error} error${c.error === 1 ? "" : "s"}, ${c.warning} warning${c.warning === 1 ? "" : "s"}, ` +
    `${c.info} info` + (c.unreadable ? `, ${c.unreadable} unreadable` : "") +
    ` \u00b7 ${(triangles.length / 3).toLocaleString("en")} triangles \u00b7 ${data.tool}`;

  const el = (tag, cls, text) => {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text;
    return e;
  };
  const items = [];
  data.files.forEach((f, fi) => {
    const n = f.meshes.reduce((s, m) => s + m.findings.length, 0);
    const box = el("details", "file" + (f.error ? " unreadable" : n ? " dirty" : " clean"));
    box.open = !!n || !!f.error;
    const head = el("summary", null);
    head.append(el("span", "path", f.path));
    head.append(el("span", "badge", f.error ? "unreadable" : n ? `${n} finding${n === 1 ? "" : "s"}` : "ok"));
    head.addEventListener("click", () => select(fi, -1, -1));
    box.append(head);
    if (f.note) box.append(el("div", "note", f.note));
    if (f.error) box.append(el("div", "error", f.error));
    f.meshes.forEach((m, mi) => {
      const mesh = el("div", "mesh" + (m.findings.length ? "" : " clean"));
      const mh = el("div", "mesh-head", `mesh '${m.name}'` + (m.nodes.length ? ` (${m.nodes.join(", ")})` : "") +
        ` \u00b7 ${m.class} \u00b7 ${m.faces.toLocaleString("en")} faces`);
      mh.addEventListener("click", () => select(fi, mi, -1));
      mesh.append(mh);
      const ul = el("ul", "findings");
      for (const x of m.findings) {
        const li = el("li", `finding sev-${x.severity}`);
        li.dataset.id = x.id;
        const sw = el("span", "swatch");
        const rgb = COLORS[x.code];
        if (rgb && x.drawn) sw.style.background = `rgb(${rgb.join(",")})`;
        li.append(sw, el("span", "sev", x.severity), el("span", "code", x.code),
          el("span", "rule", x.rule), el("span", "msg", x.message));
        const drawn = x.lines || x.points || x.tints;
        li.title = drawn ? `${WHAT[x.drawn]}; click to frame` : "not drawn (no geometry to show)";
        li.addEventListener("click", (e) => { e.stopPropagation(); select(fi, mi, x.id); });
        ul.append(li);
        items[x.id] = li;
      }
      mesh.append(ul);
      box.append(mesh);
    });
    list.append(box);
  });

  // ------------------------------------------------------------ GL
  const canvas = document.getElementById("ob-canvas");
  // no MSAA: on a CPU renderer (SwiftShader) it costs 3-4x the frame time
  const gl = canvas.getContext("webgl2", { antialias: false });
  if (!gl) {
    document.getElementById("ob-view").classList.add("nogl");
    document.getElementById("ob-nogl").hidden = false;
    window.OBReport = { ready: true, gl: false, findings: findings.length };
    return;
  }
  const SURF_VS = `#version 300 es
    layout(location = 0) in vec3 a_position;
    uniform mat4 u_mv, u_proj;
    out vec3 v_pos;
    void main() { vec4 p = u_mv * vec4(a_position, 1.0); v_pos = p.xyz; gl_Position = u_proj * p; }`;
  const SURF_FS = `#version 300 es
    precision highp float;
    in vec3 v_pos;
    uniform vec4 u_color;
    out vec4 o;
    void main() {
      vec3 n = normalize(cross(dFdx(v_pos), dFdy(v_pos)));
      float l = 0.3 + 0.7 * abs(dot(n, normalize(-v_pos)));
      o = vec4(u_color.rgb * l, u_color.a);
    }`;
  const FLAT_VS = `#version 300 es
    layout(location = 0) in vec3 a_position;
    layout(location = 1) in vec4 a_color;
    uniform mat4 u_mv, u_proj;
    uniform float u_point, u_bias;
    out vec4 v_color;
    void main() {
      gl_Position = u_proj * (u_mv * vec4(a_position, 1.0));
      gl_Position.z -= u_bias * gl_Position.w;
      gl_PointSize = u_point;
      v_color = a_color;
    }`;
  const FLAT_FS = `#version 300 es
    precision highp float;
    in vec4 v_color;
    uniform vec4 u_mul;
    out vec4 o;
    void main() { o = v_color * u_mul; }`;
  const surf = OB.program(gl, SURF_VS, SURF_FS, "surface");
  const flat = OB.program(gl, FLAT_VS, FLAT_FS, "overlay");
  const vMesh = OB.vao(gl, positions, triangles);
  const vLines = OB.vao(gl, linePos, null, colours(linePos.length / 3, "lines"));
  const vPoints = OB.vao(gl, pointPos, null, colours(pointPos.length / 3, "points"));
  const vTints = OB.vao(gl, tintPos, null, tintCol);
  const vProxy = proxyTri.length ? OB.vao(gl, proxyPos, proxyTri) : null;

  // while the camera moves (and 200 ms after): the proxy, no hidden pass
  let moving = false, still = null;
  const orbit = new OB.Orbit(canvas, () => {
    if (vProxy) {
      moving = true;
      clearTimeout(still);
      still = setTimeout(() => { moving = false; requestDraw(); }, 200);
    }
    requestDraw();
  });
  let pending = false;
  function requestDraw() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => { pending = false; draw(); });
  }

  function resize() {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
    const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  }

  function shownBounds() {
    if (state.all || state.file < 0) return data.bounds;
    const f = data.files[state.file];
    let b = null;
    for (const m of f.meshes) if (m.bounds) b = b ? [0, 1, 2].map((i) => Math.min(b[i], m.bounds[i]))
      .concat([3, 4, 5].map((i) => Math.max(b[i], m.bounds[i]))) : m.bounds.slice();
    return b || data.bounds;
  }

  function draw() {
    resize();
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(0.13, 0.14, 0.16, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    const view = orbit.view();
    const [near, far] = OB.depthRange(view, data.bounds);
    const proj = OB.perspective(orbit.fov, canvas.width / canvas.height, near, far);
    const mv = OB.f32(view), pj = OB.f32(proj);
    const file = state.all || state.file < 0 ? null : data.files[state.file];
    const lod = moving && vProxy;
    const tris = lod ? (file ? file.proxy : [0, proxyTri.length / 3])
      : file ? file.tris : [0, triangles.length / 3];
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LEQUAL);
    gl.disable(gl.CULL_FACE);
    // surfaces
    gl.useProgram(surf.program);
    gl.uniformMatrix4fv(surf.u.u_mv, false, mv);
    gl.uniformMatrix4fv(surf.u.u_proj, false, pj);
    gl.uniform4f(surf.u.u_color, 0.72, 0.72, 0.70, 1);
    gl.bindVertexArray(lod ? vProxy : vMesh);
    gl.drawElements(gl.TRIANGLES, tris[1] * 3, gl.UNSIGNED_INT, tris[0] * 12);
    gl.bindVertexArray(vMesh);
    if (state.file >= 0 && state.mesh >= 0) {
      const m = data.files[state.file].meshes[state.mesh];
      if (m.tris) {
        gl.uniform4f(surf.u.u_color, 0.55, 0.75, 1.0, 1);
        gl.drawElements(gl.TRIANGLES, m.tris[1] * 3, gl.UNSIGNED_INT, m.tris[0] * 12);
      }
    }
    // overlays: the files shown, then the selected finding again, on top
    gl.useProgram(flat.program);
    gl.uniformMatrix4fv(flat.u.u_mv, false, mv);
    gl.uniformMatrix4fv(flat.u.u_proj, false, pj);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
    const range = (key) => (file ? file[key] : [0, key === "lines" ? linePos.length / 3
      : key === "points" ? pointPos.length / 3 : tintPos.length / 3]);
    const overlay = (r, mul, point, bias) => {
      gl.uniform4f(flat.u.u_mul, 1, 1, 1, mul);
      gl.uniform1f(flat.u.u_point, point);
      gl.uniform1f(flat.u.u_bias, bias);
      gl.enable(gl.POLYGON_OFFSET_FILL);
      gl.polygonOffset(-1, -2);
      gl.bindVertexArray(vTints);
      if (r.tints[1]) gl.drawArrays(gl.TRIANGLES, r.tints[0], r.tints[1]);
      gl.disable(gl.POLYGON_OFFSET_FILL);
      gl.bindVertexArray(vLines);
      if (r.lines[1]) gl.drawArrays(gl.LINES, r.lines[0], r.lines[1]);
      gl.bindVertexArray(vPoints);
      if (r.points[1]) gl.drawArrays(gl.POINTS, r.points[0], r.points[1]);
    };
    const shown = { lines: range("lines"), points: range("points"), tints: range("tints") };
    overlay(shown, 0.7, 5, 2e-4);
    if (state.hidden && !lod) { // what the surfaces hide, faintly
      gl.disable(gl.DEPTH_TEST);
      overlay({ lines: shown.lines, points: shown.points, tints: [0, 0] }, 0.18, 4, 0);
    }
    if (state.finding >= 0) {
      const x = findings[state.finding];
      gl.disable(gl.DEPTH_TEST);
      overlay({ lines: x.lines || [0, 0], points: x.points || [0, 0], tints: [0, 0] }, 1.0, 9, 0);
      gl.enable(gl.DEPTH_TEST);
      if (x.tints) overlay({ lines: [0, 0], points: [0, 0], tints: x.tints }, 1.0, 9, 0);
    }
    gl.disable(gl.BLEND);
    gl.enable(gl.DEPTH_TEST);
    gl.bindVertexArray(null);
  }

  // ------------------------------------------------------------ selection
  function select(fi, mi, id) {
    state.file = fi; state.mesh = mi; state.finding = id;
    items.forEach((li) => li && li.classList.remove("selected"));
    if (id >= 0) items[id].classList.add("selected");
    const f = data.files[fi];
    if (id >= 0) orbit.frame(findings[id].bounds);
    else if (mi >= 0) orbit.frame(f.meshes[mi].bounds);
    else orbit.frame(shownBounds());
    document.getElementById("ob-selection").textContent = id >= 0
      ? `${f.path}: ${findings[id].code} ${findings[id].rule} (${findings[id].count.toLocaleString("en")})`
      : mi >= 0 ? `${f.path}: mesh '${f.meshes[mi].name}'` : f.path;
    requestDraw();
  }

  const allBox = document.getElementById("ob-all");
  allBox.checked = state.all;
  allBox.addEventListener("change", () => { state.all = allBox.checked; orbit.frame(shownBounds()); });
  const hidBox = document.getElementById("ob-hidden");
  hidBox.checked = state.hidden;
  hidBox.addEventListener("change", () => { state.hidden = hidBox.checked; requestDraw(); });
  canvas.addEventListener("keydown", (e) => {
    if (e.key === "f" || e.key === "F") {
      if (state.finding >= 0) orbit.frame(findings[state.finding].bounds);
      else orbit.frame(shownBounds());
    }
  });
  const legend = document.getElementById("ob-legend");
  const present = [...new Set(findings.filter((x) => x.drawn).map((x) => x.code))].sort();
  for (const code of present) {
    const x = findings.find((y) => y.code === code);
    const row = el("div", "legend-row");
    const sw = el("span", "swatch");
    sw.style.background = `rgb(${COLORS[code].join(",")})`;
    row.append(sw, el("span", null, `${code} ${x.rule}: ${WHAT[x.drawn]}`));
    legend.append(row);
  }
  window.addEventListener("resize", requestDraw);
  orbit.frame(data.bounds);
  draw();

  // for the tests and for measuring: select a finding, time frames while orbiting
  window.OBReport = {
    ready: true, gl: true, findings: findings.length,
    triangles: triangles.length / 3,
    renderer: OB.rendererName(gl),
    select: (id) => select(findings[id].file, findings[id].mesh, id),
    proxyTriangles: proxyTri.length / 3,
    // lod: time the frames drawn while the camera moves (the proxy) instead
    frameTime: (n, lod) => {
      const t = OB.timeFrames(gl, () => { orbit.yaw += 0.05; moving = !!lod; draw(); }, n || 20);
      moving = false;
      return t;
    },
    state, orbit,
  };
})();
