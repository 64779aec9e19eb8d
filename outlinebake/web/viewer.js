// outlinebake preview: OdSSAO live in WebGL2 from the scene and its outline side-car.
// The passes follow outlinebake/render/renderer.py and its shaders (the same
// formulas; GLSL ES 3.00 instead of GLSL 4.30, fragment shaders instead of compute):
//   gbuffer    view-space position and face normal, depth (closed meshes cull back faces)
//   count      outline faces behind the surface (depth-fail: back +1, front -1, depth
//              test GREATER against the scene depth) added into a float target
//              cleared to the number of inward outline parts
//   maskdepth  count >= 2 written into a depth buffer (the renderer's "depth" strategy)
//   masked_ao  Alchemy AO where that depth test passes, 1 elsewhere
//   full_ao    the same program everywhere: the baseline
//   blur       separable depth-aware blur; standalone: the mask itself as AO
//   display    the panel chosen; the outlines drawn over it, transparent, on request
// Only the passes the panel needs run.
"use strict";
(function () {
  const OB = window.OB;
  const data = OB.data("ob-data");
  const B = data.buffers;
  const O = data.options;
  const canvas = document.getElementById("ob-canvas");
  const gl = canvas.getContext("webgl2", { antialias: false, depth: true, stencil: false,
    preserveDrawingBuffer: true });
  const status = document.getElementById("ob-selection");
  if (!gl) {
    document.getElementById("ob-nogl").hidden = false;
    window.OBViewer = { ready: true, gl: false };
    return;
  }
  if (!gl.getExtension("EXT_color_buffer_float")) throw new Error("EXT_color_buffer_float is needed (float render targets)");
  const floatBlend = !!gl.getExtension("EXT_float_blend");
  const depthClamp = gl.getExtension("EXT_depth_clamp");

  // ------------------------------------------------------------------ shaders
  const HEAD = "#version 300 es\nprecision highp float;\nprecision highp int;\nprecision highp sampler2D;\n";
  const FULLSCREEN = HEAD + `
    uniform float u_depth;
    void main() {
      vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
      gl_Position = vec4(p * 2.0 - 1.0, u_depth, 1.0);
    }`;
  const GEOM_VS = HEAD + `
    layout(location = 0) in vec3 a_position;
    uniform mat4 u_mv, u_proj;
    out vec3 v_pos;
    void main() {
      vec4 p = u_mv * vec4(a_position, 1.0);
      v_pos = p.xyz;
      gl_Position = u_proj * p;
    }`;
  const GBUFFER_FS = HEAD + `
    in vec3 v_pos;
    layout(location = 0) out vec4 o_position;  // view space xyz, w = 1 where a surface is
    layout(location = 1) out vec4 o_normal;    // face normal, facing the camera
    void main() {
      o_position = vec4(v_pos, 1.0);
      o_normal = vec4(normalize(cross(dFdx(v_pos), dFdy(v_pos))), 0.0);
    }`;
  const COUNT_FS = HEAD + `
    out vec4 o_count;
    void main() { o_count = vec4(1.0); }  // the blend equation gives the sign`;
  // baked self-occlusion (a side-car's <mesh>_ao): a decal on the surface that adds 2
  // to the count where the interpolated accessibility is below self-ao-below
  const SELFAO_VS = HEAD + `
    layout(location = 0) in vec3 a_position;
    layout(location = 2) in float a_access;
    uniform mat4 u_mv, u_proj;
    out float v_access;
    void main() {
      v_access = a_access;
      gl_Position = u_proj * (u_mv * vec4(a_position, 1.0));
    }`;
  const SELFAO_FS = HEAD + `
    in float v_access;
    uniform float u_below;
    out vec4 o_count;
    void main() {
      if (v_access >= u_below) discard;
      o_count = vec4(2.0);
    }`;
  const ALCHEMY = `
    uniform sampler2D u_position, u_normal, u_count;
    uniform float u_radius, u_proj_scale, u_intensity, u_beta, u_k, u_turns, u_threshold;
    uniform int u_samples;
    uniform ivec2 u_size;
    const float TAU = 6.28318530717958647692;
    float ao_noise(ivec2 px) {
      return fract(52.9829189 * fract(dot(vec2(px), vec2(0.06711056, 0.00583715))));
    }
    float alchemy_ao(ivec2 px) {
      vec4 c = texelFetch(u_position, px, 0);
      if (c.w == 0.0) return 1.0;
      vec3 C = c.xyz;
      vec3 n = texelFetch(u_normal, px, 0).xyz;
      float r2 = u_radius * u_radius;
      float eps = 1e-4 * r2;
      float screen_radius = u_radius * u_proj_scale / max(-C.z, 1e-30);
      float phi = ao_noise(px) * TAU;
      float sum = 0.0;
      for (int i = 0; i < u_samples; ++i) {
        float alpha = (float(i) + 0.5) / float(u_samples);
        float h = screen_radius * alpha;
        float theta = alpha * u_turns * TAU + phi;
        ivec2 q = px + ivec2(round(h * vec2(cos(theta), sin(theta))));
        q = clamp(q, ivec2(0), u_size - 1);
        vec4 p = texelFetch(u_position, q, 0);
        vec3 v = p.xyz - C;
        float vv = dot(v, v);
        float w = (p.w != 0.0 && vv <= r2) ? 1.0 : 0.0;
        sum += w * max(0.0, dot(v, n) + C.z * u_beta) / (vv + eps);
      }
      float a = max(0.0, 1.0 - (2.0 * u_intensity * u_radius / float(u_samples)) * sum);
      return pow(a, u_k);
    }`;
  const AO_FS = HEAD + ALCHEMY + `
    out vec4 o_ao;
    void main() { o_ao = vec4(alchemy_ao(ivec2(gl_FragCoord.xy))); }`;
  const MASKDEPTH_FS = HEAD + `
    uniform sampler2D u_count;
    uniform float u_threshold;
    out vec4 o;
    void main() {
      if (texelFetch(u_count, ivec2(gl_FragCoord.xy), 0).r < u_threshold) discard;
      o = vec4(1.0);
    }`;
  const STANDALONE_FS = HEAD + `
    uniform sampler2D u_count, u_position;
    uniform float u_threshold, u_strength;
    out vec4 o_ao;
    void main() {
      ivec2 px = ivec2(gl_FragCoord.xy);
      bool masked = texelFetch(u_position, px, 0).w != 0.0 && texelFetch(u_count, px, 0).r >= u_threshold;
      o_ao = vec4(masked ? 1.0 - u_strength : 1.0);
    }`;
  const BLUR_FS = HEAD + `
    uniform sampler2D u_input, u_position;
    uniform ivec2 u_direction;
    uniform int u_blur_radius;
    uniform float u_blur_sigma, u_depth_scale;
    out vec4 o_ao;
    void main() {
      ivec2 px = ivec2(gl_FragCoord.xy);
      ivec2 size = textureSize(u_input, 0);
      vec4 c = texelFetch(u_position, px, 0);
      float centre = texelFetch(u_input, px, 0).r;
      if (c.w == 0.0) { o_ao = vec4(centre); return; }
      float sum = 0.0, wsum = 0.0;
      for (int i = -u_blur_radius; i <= u_blur_radius; ++i) {
        ivec2 q = clamp(px + i * u_direction, ivec2(0), size - 1);
        vec4 p = texelFetch(u_position, q, 0);
        float dz = (p.z - c.z) / u_depth_scale;
        float w = p.w * exp(-0.5 * float(i * i) / (u_blur_sigma * u_blur_sigma))
                  * exp(-0.6931471805599453 * dz * dz);
        sum += w * texelFetch(u_input, q, 0).r;
        wsum += w;
      }
      o_ao = vec4(sum / wsum);
    }`;
  const DISPLAY_FS = HEAD + `
    uniform sampler2D u_position, u_normal, u_count, u_depthtex, u_masked, u_full, u_masked_raw,
      u_full_raw, u_standalone;
    uniform int u_panel;
    uniform float u_threshold;
    uniform vec3 u_light;
    out vec4 o;
    vec3 shade(vec4 p, vec3 n, float ao) {   // compose.frag
      vec3 albedo = vec3(0.78, 0.76, 0.72);
      float ambient = 0.35;
      vec3 view = normalize(-p.xyz);
      vec3 h = normalize(u_light + view);
      float diffuse = max(dot(n, u_light), 0.0);
      float spec = pow(max(dot(n, h), 0.0), 32.0) * 0.15;
      vec3 c = albedo * (ambient * ao + (1.0 - ambient) * diffuse * mix(1.0, ao, 0.5)) + spec;
      return pow(clamp(c, 0.0, 1.0), vec3(1.0 / 2.2));
    }
    void main() {
      ivec2 px = ivec2(gl_FragCoord.xy);
      vec4 p = texelFetch(u_position, px, 0);
      vec3 n = texelFetch(u_normal, px, 0).xyz;
      bool vis = p.w != 0.0;
      float count = texelFetch(u_count, px, 0).r;
      bool masked = vis && count >= u_threshold;
      gl_FragDepth = texelFetch(u_depthtex, px, 0).r;
      vec3 bg = vec3(0.32, 0.34, 0.38);
      vec3 c;
      if (u_panel == 0 || u_panel == 1) {
        c = vis ? shade(p, n, 1.0) : bg;
        if (u_panel == 1 && masked) c = c * 0.45 + vec3(1.0, 0.549, 0.0) * 0.55;
      } else if (u_panel == 2) c = vec3(texelFetch(u_masked, px, 0).r);
      else if (u_panel == 3) c = vec3(texelFetch(u_full, px, 0).r);
      else if (u_panel == 4) c = vec3(texelFetch(u_standalone, px, 0).r);
      else if (u_panel == 5) {
        float d = abs(texelFetch(u_masked_raw, px, 0).r - texelFetch(u_full_raw, px, 0).r) * 10.0;
        c = vis ? vec3(clamp(d, 0.0, 1.0), 0.0, 0.0) : vec3(40.0, 40.0, 48.0) / 255.0;
      } else if (u_panel == 6) c = vis ? shade(p, n, texelFetch(u_masked, px, 0).r) : bg;
      else if (u_panel == 7) {  // count: 0 dark, 1 blue, 2+ orange
        float k = vis ? count : 0.0;
        c = k >= u_threshold ? vec3(1.0, 0.55, 0.0) * min(1.0, 0.6 + 0.2 * (k - 2.0))
          : k >= 0.5 ? vec3(0.2, 0.45, 0.9) : vis ? vec3(0.15) : vec3(0.05);
      } else c = vec3(masked ? 1.0 : 0.0);
      o = vec4(clamp(c, 0.0, 1.0), 1.0);
    }`;
  const OUTLINE_FS = HEAD + `
    in vec3 v_pos;
    out vec4 o;
    void main() {
      vec3 n = normalize(cross(dFdx(v_pos), dFdy(v_pos)));
      float l = 0.45 + 0.55 * abs(dot(n, normalize(-v_pos)));
      o = vec4((gl_FrontFacing ? vec3(0.3, 0.8, 1.0) : vec3(1.0, 0.5, 0.3)) * l, 0.22);
    }`;

  const P = {
    gbuffer: OB.program(gl, GEOM_VS, GBUFFER_FS, "gbuffer"),
    count: OB.program(gl, GEOM_VS, COUNT_FS, "count"),
    selfao: OB.program(gl, SELFAO_VS, SELFAO_FS, "selfao"),
    ao: OB.program(gl, FULLSCREEN, AO_FS, "ao"),
    maskdepth: OB.program(gl, FULLSCREEN, MASKDEPTH_FS, "maskdepth"),
    standalone: OB.program(gl, FULLSCREEN, STANDALONE_FS, "standalone"),
    blur: OB.program(gl, FULLSCREEN, BLUR_FS, "blur"),
    display: OB.program(gl, FULLSCREEN, DISPLAY_FS, "display"),
    outline: OB.program(gl, GEOM_VS, OUTLINE_FS, "outline"),
  };
  const mesh = (pos, tri) => {
    const p = OB.decode(B[pos], Float32Array), t = OB.decode(B[tri], Uint32Array);
    return { vao: OB.vao(gl, p, t), n: t.length };
  };
  const G = {
    closed: mesh("closed_positions", "closed_triangles"),
    open: mesh("open_positions", "open_triangles"),
    outline: mesh("outline_positions", "outline_triangles"),
    selfao: mesh("ao_positions", "ao_triangles"),
  };
  {  // the baked accessibility, one float per AO vertex, at attribute 2
    const values = OB.decode(B.ao_values, Float32Array);
    gl.bindVertexArray(G.selfao.vao);
    gl.bindBuffer(gl.ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ARRAY_BUFFER, values, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(2);
    gl.vertexAttribPointer(2, 1, gl.FLOAT, false, 0, 0);
    gl.bindVertexArray(null);
  }
  const empty = gl.createVertexArray();

  // ------------------------------------------------------------------ targets
  let T = null;
  function tex(w, h, internal, format, type) {
    const t = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, t);
    gl.texStorage2D(gl.TEXTURE_2D, 1, internal, w, h);
    for (const [k, v] of [[gl.TEXTURE_MIN_FILTER, gl.NEAREST], [gl.TEXTURE_MAG_FILTER, gl.NEAREST],
      [gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE], [gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE]]) gl.texParameteri(gl.TEXTURE_2D, k, v);
    return t;
  }
  function fbo(colors, depth) {
    const f = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, f);
    colors.forEach((t, i) => gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0 + i, gl.TEXTURE_2D, t, 0));
    if (depth) gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.DEPTH_ATTACHMENT, gl.TEXTURE_2D, depth, 0);
    gl.drawBuffers(colors.map((_, i) => gl.COLOR_ATTACHMENT0 + i));
    const s = gl.checkFramebufferStatus(gl.FRAMEBUFFER);
    if (s !== gl.FRAMEBUFFER_COMPLETE) throw new Error(`framebuffer incomplete: 0x${s.toString(16)}`);
    return f;
  }
  function targets(w, h) {
    if (T && T.w === w && T.h === h) return T;
    if (T) T.textures.forEach((t) => gl.deleteTexture(t));
    const f32 = () => tex(w, h, gl.R32F);
    const t = {
      w, h, position: tex(w, h, gl.RGBA32F), normal: tex(w, h, gl.RGBA32F),
      depth: tex(w, h, gl.DEPTH_COMPONENT24), count: tex(w, h, floatBlend ? gl.R32F : gl.R16F),
      maskDepth: tex(w, h, gl.DEPTH_COMPONENT24), rgba: tex(w, h, gl.RGBA8), tmp: f32(),
      ao: { masked: f32(), full: f32(), standalone: f32() },
      blurred: { masked: f32(), full: f32(), standalone: f32() },
    };
    t.textures = [t.position, t.normal, t.depth, t.count, t.maskDepth, t.rgba, t.tmp,
      ...Object.values(t.ao), ...Object.values(t.blurred)];
    t.fG = fbo([t.position, t.normal], t.depth);
    t.fCount = fbo([t.count], t.depth);
    t.fMasked = fbo([t.ao.masked], t.maskDepth);
    t.fAO = { full: fbo([t.ao.full]), standalone: fbo([t.ao.standalone]), masked: fbo([t.ao.masked]) };
    t.fBlurred = { masked: fbo([t.blurred.masked]), full: fbo([t.blurred.full]),
      standalone: fbo([t.blurred.standalone]) };
    t.fTmp = fbo([t.tmp]);
    t.fRGBA = fbo([t.rgba]);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    T = t;
    return t;
  }

  // ------------------------------------------------------------------ camera
  const up = data.up;
  const orbit = new OB.Orbit(canvas, () => { fixed = null; requestDraw(); }, up);
  let fixed = null; // an exact camera {eye, target, up, fov} until the user moves
  function camera() {
    return fixed || { eye: orbit.eye, target: orbit.target, up, fov: orbit.fov };
  }
  const state = { panel: data.panel, outlines: false, size: null, scale: 1 };

  // ------------------------------------------------------------------ passes
  const NEEDS = {
    phong: [], corners: ["count"], count: ["count"], mask: ["count"],
    masked_ao: ["count", "masked", "blur_masked"], full_ao: ["full", "blur_full"],
    standalone: ["count", "standalone"], diff: ["count", "masked", "full"],
    composed: ["count", "masked", "blur_masked"],
  };
  const PANEL_ID = { phong: 0, corners: 1, masked_ao: 2, full_ao: 3, standalone: 4, diff: 5,
    composed: 6, count: 7, mask: 8 };

  // integer uniforms (samplers included); every other number is a float
  const INTS = new Set(["u_samples", "u_panel", "u_blur_radius", "u_position", "u_normal",
    "u_count", "u_input", "u_depthtex", "u_masked", "u_full", "u_masked_raw", "u_full_raw",
    "u_standalone"]);
  function uniforms(p, values) {
    for (const [k, v] of Object.entries(values)) {
      const loc = p.u[k];
      if (loc === undefined) continue; // not used by this program
      if (Array.isArray(v)) {
        if (v.int) gl.uniform2iv(loc, v);
        else if (v.length === 2) gl.uniform2fv(loc, v);
        else gl.uniform3fv(loc, v);
      } else if (INTS.has(k)) gl.uniform1i(loc, v);
      else gl.uniform1f(loc, v);
    }
  }
  const ivec = (a) => { a.int = true; return a; };
  function bindTextures(list) {
    list.forEach((t, i) => { gl.activeTexture(gl.TEXTURE0 + i); gl.bindTexture(gl.TEXTURE_2D, t); });
  }
  function fullscreen(p, depth) {
    gl.useProgram(p.program);
    gl.uniform1f(p.u.u_depth, depth || 0);
    gl.bindVertexArray(empty);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }

  function render(target, panel) {
    const w = T.w, h = T.h;
    const cam = camera();
    const view = OB.lookAt(cam.eye, cam.target, cam.up);
    const [near, far] = OB.depthRange(view, data.bounds);
    const proj = OB.perspective(cam.fov, w / h, near, far);
    const mv = OB.f32(view), pj = OB.f32(proj);
    const projScale = h / (2 * Math.tan((cam.fov * Math.PI) / 360));
    const needs = new Set(NEEDS[panel]);
    gl.viewport(0, 0, w, h);
    gl.disable(gl.BLEND);
    // gbuffer
    gl.bindFramebuffer(gl.FRAMEBUFFER, T.fG);
    gl.depthMask(true);
    gl.clearBufferfv(gl.COLOR, 0, [0, 0, 0, 0]);
    gl.clearBufferfv(gl.COLOR, 1, [0, 0, 0, 0]);
    gl.clearBufferfv(gl.DEPTH, 0, [1]);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LESS);
    gl.useProgram(P.gbuffer.program);
    gl.uniformMatrix4fv(P.gbuffer.u.u_mv, false, mv);
    gl.uniformMatrix4fv(P.gbuffer.u.u_proj, false, pj);
    gl.frontFace(gl.CCW);
    gl.enable(gl.CULL_FACE);
    gl.cullFace(gl.BACK);
    gl.bindVertexArray(G.closed.vao);
    if (G.closed.n) gl.drawElements(gl.TRIANGLES, G.closed.n, gl.UNSIGNED_INT, 0);
    gl.disable(gl.CULL_FACE);
    gl.bindVertexArray(G.open.vao);
    if (G.open.n) gl.drawElements(gl.TRIANGLES, G.open.n, gl.UNSIGNED_INT, 0);
    // count: zfail (default) the faces behind the surface, back +1 and front -1;
    // zpass (the paper's) the faces in front of it, front +1 and back -1
    if (needs.has("count")) {
      const zfail = O.counting !== "zpass";
      gl.bindFramebuffer(gl.FRAMEBUFFER, T.fCount);
      gl.depthMask(false);
      gl.clearBufferfv(gl.COLOR, 0, [zfail ? data.inverted : 0, 0, 0, 0]);
      gl.depthFunc(zfail ? gl.GREATER : gl.LESS);
      gl.enable(gl.BLEND);
      gl.blendFunc(gl.ONE, gl.ONE);
      gl.enable(gl.CULL_FACE);
      if (G.selfao.n) {  // the baked self-occlusion first: front faces on the surface
        gl.depthFunc(gl.LEQUAL);
        gl.cullFace(gl.BACK);
        gl.enable(gl.POLYGON_OFFSET_FILL);
        gl.polygonOffset(-1, -4);
        gl.useProgram(P.selfao.program);
        gl.uniformMatrix4fv(P.selfao.u.u_mv, false, mv);
        gl.uniformMatrix4fv(P.selfao.u.u_proj, false, pj);
        gl.uniform1f(P.selfao.u.u_below, O.self_ao_below);
        gl.bindVertexArray(G.selfao.vao);
        gl.drawElements(gl.TRIANGLES, G.selfao.n, gl.UNSIGNED_INT, 0);
        gl.disable(gl.POLYGON_OFFSET_FILL);
        gl.depthFunc(zfail ? gl.GREATER : gl.LESS);
      }
      if (depthClamp && zfail) gl.enable(depthClamp.DEPTH_CLAMP_EXT);
      gl.useProgram(P.count.program);
      gl.uniformMatrix4fv(P.count.u.u_mv, false, mv);
      gl.uniformMatrix4fv(P.count.u.u_proj, false, pj);
      gl.bindVertexArray(G.outline.vao);
      const order = zfail ? [[gl.FRONT, gl.FUNC_ADD], [gl.BACK, gl.FUNC_REVERSE_SUBTRACT]]
        : [[gl.BACK, gl.FUNC_ADD], [gl.FRONT, gl.FUNC_REVERSE_SUBTRACT]];
      for (const [cull, eq] of order) {
        gl.cullFace(cull);
        gl.blendEquation(eq);
        if (G.outline.n) gl.drawElements(gl.TRIANGLES, G.outline.n, gl.UNSIGNED_INT, 0);
      }
      if (depthClamp) gl.disable(depthClamp.DEPTH_CLAMP_EXT);
      gl.blendEquation(gl.FUNC_ADD);
      gl.disable(gl.BLEND);
      gl.disable(gl.CULL_FACE);
      gl.depthMask(true);
    }
    gl.disable(gl.DEPTH_TEST);
    const aoU = { u_position: 0, u_normal: 1, u_count: 2, u_radius: O.radius, u_proj_scale: projScale,
      u_samples: O.samples, u_intensity: O.intensity, u_beta: O.beta, u_k: O.k, u_turns: O.turns,
      u_size: ivec([w, h]), u_threshold: O.threshold };
    if (needs.has("masked")) {
      gl.bindFramebuffer(gl.FRAMEBUFFER, T.fMasked);
      gl.clearBufferfv(gl.COLOR, 0, [1, 1, 1, 1]);
      gl.clearBufferfv(gl.DEPTH, 0, [0]);
      gl.enable(gl.DEPTH_TEST);
      gl.depthFunc(gl.ALWAYS);
      bindTextures([T.position, T.normal, T.count]);
      gl.useProgram(P.maskdepth.program);
      uniforms(P.maskdepth, { u_count: 2, u_threshold: O.threshold });
      fullscreen(P.maskdepth, 1.0);          // masked pixels: depth 1, the rest 0
      gl.depthMask(false);
      gl.depthFunc(gl.LESS);
      gl.useProgram(P.ao.program);
      uniforms(P.ao, aoU);
      fullscreen(P.ao, 0.0);                 // depth 0.5: runs where the mask is
      gl.depthMask(true);
      gl.disable(gl.DEPTH_TEST);
    }
    if (needs.has("full")) {
      gl.bindFramebuffer(gl.FRAMEBUFFER, T.fAO.full);
      bindTextures([T.position, T.normal, T.count]);
      gl.useProgram(P.ao.program);
      uniforms(P.ao, aoU);
      fullscreen(P.ao, 0.0);
    }
    const blur = (which) => {
      if (O.blur_radius === 0) {
        gl.bindFramebuffer(gl.READ_FRAMEBUFFER, T.fAO[which]);
        gl.bindFramebuffer(gl.DRAW_FRAMEBUFFER, T.fBlurred[which]);
        gl.blitFramebuffer(0, 0, w, h, 0, 0, w, h, gl.COLOR_BUFFER_BIT, gl.NEAREST);
        return;
      }
      gl.useProgram(P.blur.program);
      uniforms(P.blur, { u_position: 0, u_input: 1, u_blur_radius: O.blur_radius,
        u_blur_sigma: Math.max(O.blur_radius / 2, 0.5), u_depth_scale: O.radius * 0.5 });
      for (const [src, dst, dir] of [[T.ao[which], T.fTmp, [1, 0]], [T.tmp, T.fBlurred[which], [0, 1]]]) {
        gl.bindFramebuffer(gl.FRAMEBUFFER, dst);
        bindTextures([T.position, src]);
        gl.uniform2iv(P.blur.u.u_direction, dir);
        fullscreen(P.blur, 0.0);
      }
    };
    if (needs.has("blur_masked")) blur("masked");
    if (needs.has("blur_full")) blur("full");
    if (needs.has("standalone")) {
      gl.bindFramebuffer(gl.FRAMEBUFFER, T.fAO.standalone);
      bindTextures([T.position, T.normal, T.count]);
      gl.useProgram(P.standalone.program);
      uniforms(P.standalone, { u_position: 0, u_count: 2, u_threshold: O.threshold,
        u_strength: O.standalone_strength });
      fullscreen(P.standalone, 0.0);
      blur("standalone");
    }
    // display
    gl.bindFramebuffer(gl.FRAMEBUFFER, target);
    gl.viewport(0, 0, w, h);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.ALWAYS);
    gl.depthMask(true);
    bindTextures([T.position, T.normal, T.count, T.depth, T.blurred.masked, T.blurred.full,
      T.ao.masked, T.ao.full, T.blurred.standalone]);
    gl.useProgram(P.display.program);
    const l = OB.vec.norm([0.35, 0.6, 0.72]);
    uniforms(P.display, { u_position: 0, u_normal: 1, u_count: 2, u_depthtex: 3, u_masked: 4,
      u_full: 5, u_masked_raw: 6, u_full_raw: 7, u_standalone: 8, u_panel: PANEL_ID[panel],
      u_threshold: O.threshold });
    gl.uniform3fv(P.display.u.u_light, l);
    fullscreen(P.display, 0.0);
    if (state.outlines && target === null) {
      gl.depthFunc(gl.LESS);
      gl.depthMask(false);
      gl.enable(gl.BLEND);
      gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
      gl.useProgram(P.outline.program);
      gl.uniformMatrix4fv(P.outline.u.u_mv, false, mv);
      gl.uniformMatrix4fv(P.outline.u.u_proj, false, pj);
      gl.bindVertexArray(G.outline.vao);
      if (G.outline.n) gl.drawElements(gl.TRIANGLES, G.outline.n, gl.UNSIGNED_INT, 0);
      gl.disable(gl.BLEND);
      gl.depthMask(true);
    }
    gl.disable(gl.DEPTH_TEST);
    gl.bindVertexArray(null);
  }

  function resize() {
    if (state.size) {
      canvas.width = state.size[0]; canvas.height = state.size[1];
    } else {
      // fewer pixels on a slow (CPU) renderer: the page scales the canvas back up
      const dpr = (window.devicePixelRatio || 1) * state.scale;
      const w = Math.max(16, Math.round(canvas.clientWidth * dpr));
      const h = Math.max(16, Math.round(canvas.clientHeight * dpr));
      if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    }
    targets(canvas.width, canvas.height);
  }
  function draw() {
    resize();
    render(null, state.panel);
  }
  let pending = false;
  function requestDraw() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => { pending = false; draw(); });
  }

  // ------------------------------------------------------------------ UI
  const panelBox = document.getElementById("ob-panels");
  const buttons = {};
  Object.entries(data.panels).forEach(([name, caption], i) => {
    const b = document.createElement("button");
    b.textContent = `${i + 1} ${caption}`;
    b.dataset.panel = name;
    b.addEventListener("click", () => setPanel(name));
    panelBox.append(b);
    buttons[name] = b;
  });
  function setPanel(name) {
    if (!(name in NEEDS)) throw new Error(`unknown panel ${name}`);
    state.panel = name;
    Object.entries(buttons).forEach(([k, b]) => b.classList.toggle("on", k === name));
    requestDraw();
  }
  const outBox = document.getElementById("ob-outlines");
  outBox.addEventListener("change", () => { state.outlines = outBox.checked; requestDraw(); });
  const scaleSel = document.getElementById("ob-scale");
  scaleSel.addEventListener("change", () => { state.scale = Number(scaleSel.value); requestDraw(); });
  const camSel = document.getElementById("ob-camera");
  data.cameras.forEach((c, i) => {
    const opt = document.createElement("option");
    opt.value = i; opt.textContent = c.name;
    camSel.append(opt);
  });
  const freeOpt = document.createElement("option");
  freeOpt.value = -1; freeOpt.textContent = "framed";
  camSel.append(freeOpt);
  function useCamera(i) {
    camSel.value = i;
    if (i >= 0) {
      const c = data.cameras[i];
      orbit.set(c.eye, c.target, c.fov);
      fixed = { eye: c.eye, target: c.target, up: c.up, fov: c.fov };
    } else {
      orbit.frame(data.scene_bounds);
    }
    requestDraw();
  }
  camSel.addEventListener("change", () => useCamera(Number(camSel.value)));
  window.addEventListener("keydown", (e) => {
    const i = Number(e.key) - 1;
    const names = Object.keys(data.panels);
    if (i >= 0 && i < names.length && e.target.tagName !== "INPUT") setPanel(names[i]);
    if (e.key === "o" || e.key === "O") { outBox.checked = !outBox.checked; state.outlines = outBox.checked; requestDraw(); }
  });
  window.addEventListener("resize", requestDraw);
  status.textContent = `${data.counts.triangles.toLocaleString("en")} triangles, ` +
    `${data.counts.outline_triangles.toLocaleString("en")} outline triangles, ` +
    `${data.inverted} inward outline part${data.inverted === 1 ? "" : "s"} \u00b7 ` +
    `${O.counting === "zpass" ? "z-pass" : "depth-fail"} counting into ${floatBlend ? "R32F" : "R16F"}, ` +
    `depth clamp ${depthClamp ? "on" : "unavailable"} \u00b7 ` +
    OB.rendererName(gl);

  setPanel(state.panel);
  if (data.cameras.length) useCamera(0); else { camSel.value = -1; useCamera(-1); }
  draw();

  // for the tests and for measuring
  window.OBViewer = {
    ready: true, gl: true, floatBlend, depthClamp: !!depthClamp, state, orbit,
    setPanel, useCamera,
    setSize: (w, h) => { state.size = w ? [w, h] : null; draw(); },
    setCamera: (eye, target, camUp, fov) => { fixed = { eye, target, up: camUp, fov }; draw(); },
    // the mask (count >= 2 on a visible pixel) as base64 bytes 0/1, row 0 at the top
    readMask: () => {
      resize();
      render(T.fRGBA, "mask");
      const px = new Uint8Array(T.w * T.h * 4);
      gl.bindFramebuffer(gl.FRAMEBUFFER, T.fRGBA);
      gl.readPixels(0, 0, T.w, T.h, gl.RGBA, gl.UNSIGNED_BYTE, px);
      gl.bindFramebuffer(gl.FRAMEBUFFER, null);
      let s = "";
      for (let y = T.h - 1; y >= 0; y--)
        for (let x = 0; x < T.w; x++) s += px[(y * T.w + x) * 4] > 127 ? "\x01" : "\x00";
      draw();
      return btoa(s);
    },
    frameTime: (n, panel) => OB.timeFrames(gl, () => { orbit.yaw += 0.02; fixed = null; resize(); render(null, panel || state.panel); }, n || 10),
  };
})();
