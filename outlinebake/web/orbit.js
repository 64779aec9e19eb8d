// outlinebake web: a camera to orbit (left drag), pan (right or shift drag),
// zoom (wheel) and fly (W A S D, Q E) around a target. Redraws on demand.
"use strict";
(function () {
  const OB = (window.OB = window.OB || {});
  const V = () => OB.vec;

  class Orbit {
    constructor(canvas, onChange, up) {
      this.canvas = canvas;
      this.onChange = onChange;
      this.up = up || [0, 1, 0];
      this.target = [0, 0, 0];
      this.distance = 1;
      this.yaw = 0.7;
      this.pitch = 0.45;
      this.fov = 50;
      this.attach();
    }

    get eye() {
      const cp = Math.cos(this.pitch), sp = Math.sin(this.pitch);
      const d = [cp * Math.sin(this.yaw), sp, cp * Math.cos(this.yaw)];
      const w = this.up[2] === 1 ? [d[0], -d[2], d[1]] : d; // Z-up scenes
      return [this.target[0] + w[0] * this.distance, this.target[1] + w[1] * this.distance,
        this.target[2] + w[2] * this.distance];
    }

    // look from eye at target (yaw, pitch and distance from the two points)
    set(eye, target, fov) {
      const v = V().sub(eye, target);
      const d = this.up[2] === 1 ? [v[0], v[2], -v[1]] : v;
      this.target = target.slice();
      this.distance = Math.hypot(d[0], d[1], d[2]) || 1;
      this.pitch = Math.asin(Math.max(-1, Math.min(1, d[1] / this.distance)));
      this.yaw = Math.atan2(d[0], d[2]);
      if (fov) this.fov = fov;
      this.onChange();
    }

    // fit a box [xmin, ymin, zmin, xmax, ymax, zmax] in view
    frame(b) {
      if (!b) return;
      this.target = [(b[0] + b[3]) / 2, (b[1] + b[4]) / 2, (b[2] + b[5]) / 2];
      const r = Math.max(Math.hypot(b[3] - b[0], b[4] - b[1], b[5] - b[2]) / 2, 1e-6);
      const aspect = Math.min(1, this.canvas.width / Math.max(this.canvas.height, 1));
      const half = Math.atan(Math.tan((this.fov * Math.PI) / 360) * aspect);
      this.distance = (r / Math.sin(half)) * 1.05;
      this.onChange();
    }

    view() {
      return OB.lookAt(this.eye, this.target, this.up);
    }

    attach() {
      const c = this.canvas;
      let last = null, mode = null;
      c.addEventListener("contextmenu", (e) => e.preventDefault());
      c.addEventListener("pointerdown", (e) => {
        last = [e.clientX, e.clientY];
        mode = e.button === 2 || e.shiftKey ? "pan" : "orbit";
        c.setPointerCapture(e.pointerId);
        c.focus();
      });
      c.addEventListener("pointerup", () => { last = null; });
      c.addEventListener("pointermove", (e) => {
        if (!last) return;
        const dx = e.clientX - last[0], dy = e.clientY - last[1];
        last = [e.clientX, e.clientY];
        if (mode === "orbit") {
          this.yaw -= dx * 0.008;
          this.pitch = Math.max(-1.55, Math.min(1.55, this.pitch + dy * 0.008));
        } else {
          const s = (2 * this.distance * Math.tan((this.fov * Math.PI) / 360)) / c.clientHeight;
          this.move(-dx * s, dy * s, 0);
        }
        this.onChange();
      });
      c.addEventListener("wheel", (e) => {
        e.preventDefault();
        this.distance *= Math.exp(Math.sign(e.deltaY) * 0.12);
        this.onChange();
      }, { passive: false });
      c.tabIndex = 0;
      c.addEventListener("keydown", (e) => {
        const step = this.distance * 0.05;
        const k = { w: [0, 0, -step], s: [0, 0, step], a: [-step, 0, 0], d: [step, 0, 0],
          q: [0, -step, 0], e: [0, step, 0] }[e.key.toLowerCase()];
        if (k) { this.move(k[0], k[1], k[2]); this.onChange(); }
      });
    }

    // move eye and target together, in view axes (right, up, back)
    move(x, y, z) {
      const m = this.view();
      for (let i = 0; i < 3; i++)
        this.target[i] += m[i * 4] * x + m[i * 4 + 1] * y + m[i * 4 + 2] * z;
    }
  }

  OB.Orbit = Orbit;
})();
