// dualgrasp 3D grasp viewer (embedded by src/report/view3d.rs). Defines dgView(root, data) once per page.
if (!window.dgView) window.dgView = (function () {
  "use strict";
  // Base64 of zigzag LEB128 varints of differences to the value `stride` back (view3d.rs `pack`).
  function unpack(s, stride) {
    const b = atob(s), out = [];
    let z = 0, shift = 0;
    for (let i = 0; i < b.length; i++) {
      const c = b.charCodeAt(i);
      z += (c & 127) * Math.pow(2, shift);
      shift += 7;
      if (c < 128) {
        const d = z % 2 ? -(z + 1) / 2 : z / 2, k = out.length;
        out.push(d + (k >= stride ? out[k - stride] : 0));
        z = 0;
        shift = 0;
      }
    }
    return out;
  }
  function coords(s, q) { return Float32Array.from(unpack(s, 3), function (x) { return x * q; }); }
  function indices(s) { return Uint32Array.from(unpack(s, 1)); }
  // Unindexed triangles with smooth normals, except across creases sharper than ~25 degrees.
  function expand(p, f, color) {
    const nt = f.length / 3, fn = new Float32Array(3 * nt), vn = new Float32Array(p.length);
    for (let t = 0; t < nt; t++) {
      const a = 3 * f[3 * t], b = 3 * f[3 * t + 1], c = 3 * f[3 * t + 2];
      const ux = p[b] - p[a], uy = p[b + 1] - p[a + 1], uz = p[b + 2] - p[a + 2];
      const vx = p[c] - p[a], vy = p[c + 1] - p[a + 1], vz = p[c + 2] - p[a + 2];
      let nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
      const l = Math.hypot(nx, ny, nz);
      if (l > 0) { nx /= l; ny /= l; nz /= l; }
      fn[3 * t] = nx; fn[3 * t + 1] = ny; fn[3 * t + 2] = nz;
      for (const v of [a, b, c]) { vn[v] += nx; vn[v + 1] += ny; vn[v + 2] += nz; }
    }
    for (let v = 0; v < vn.length; v += 3) {
      const l = Math.hypot(vn[v], vn[v + 1], vn[v + 2]) || 1;
      vn[v] /= l; vn[v + 1] /= l; vn[v + 2] /= l;
    }
    const pos = new Float32Array(9 * nt), nor = new Float32Array(9 * nt);
    for (let t = 0; t < nt; t++) {
      for (let k = 0; k < 3; k++) {
        const v = 3 * f[3 * t + k], o = 9 * t + 3 * k;
        const smooth = vn[v] * fn[3 * t] + vn[v + 1] * fn[3 * t + 1] + vn[v + 2] * fn[3 * t + 2] > 0.9;
        for (let j = 0; j < 3; j++) { pos[o + j] = p[v + j]; nor[o + j] = smooth ? vn[v + j] : fn[3 * t + j]; }
      }
    }
    return { pos: pos, nor: nor, n: 3 * nt, color: color.map(function (x) { return x / 255; }) };
  }
  function mul(a, b) {
    const o = new Float32Array(16);
    for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[4 * k + r] * b[4 * c + k];
      o[4 * c + r] = s;
    }
    return o;
  }
  const FOV = 30 * Math.PI / 180, KEY = [0.35, 0.55, 1.0], FILL = [-0.6, -0.2, 0.4];
  // Camera on a sphere around the centre, world z up; yaw 0 looks along +y.
  function camera(s, aspect) {
    const cp = Math.cos(s.pitch), d = [Math.sin(s.yaw) * cp, -Math.cos(s.yaw) * cp, Math.sin(s.pitch)];
    const e = [0, 1, 2].map(function (k) { return s.c[k] + s.dist * d[k]; });
    const rl = Math.hypot(d[0], d[1]), r = [-d[1] / rl, d[0] / rl, 0];
    const u = [-r[1] * d[2], r[0] * d[2], r[1] * d[0] - r[0] * d[1]]; // r x (-d)
    const dot = function (a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
    const view = new Float32Array([r[0], u[0], d[0], 0, r[1], u[1], d[1], 0, r[2], u[2], d[2], 0, -dot(r, e), -dot(u, e), -dot(d, e), 1]);
    const near = Math.max(s.dist - 2 * s.r, 0.02 * s.dist), far = s.dist + 2 * s.r, f = 1 / Math.tan(FOV / 2);
    const proj = new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (near + far) / (near - far), -1, 0, 0, 2 * near * far / (near - far), 0]);
    return { view: view, proj: proj, mvp: mul(proj, view), rot: new Float32Array([r[0], u[0], d[0], r[1], u[1], d[1], r[2], u[2], d[2]]), near: near, f: f };
  }
  function unit(v) { const l = Math.hypot(v[0], v[1], v[2]); return [v[0] / l, v[1] / l, v[2] / l]; }
  function webgl(cv) {
    const gl = cv.getContext("webgl", { antialias: true, preserveDrawingBuffer: true });
    if (!gl) return null;
    const key = unit(KEY), fill = unit(FILL), half = unit([key[0], key[1], key[2] + 1]);
    const v3 = function (v) { return "vec3(" + v.map(function (x) { return x.toFixed(4); }).join(",") + ")"; };
    const vs = "attribute vec3 p;attribute vec3 n;uniform mat4 m;uniform mat3 r;varying vec3 w;" +
      "void main(){gl_Position=m*vec4(p,1.0);w=r*n;}";
    const fs = "precision mediump float;uniform vec3 c;varying vec3 w;void main(){float l=length(w);" +
      "vec3 n=l>1e-6?w/l:vec3(0.0,0.0,1.0);float k=abs(dot(n," + v3(key) + "));float f=abs(dot(n," + v3(fill) + "));" +
      "float s=pow(abs(dot(n," + v3(half) + ")),40.0);gl_FragColor=vec4(c*(0.28+0.62*k+0.18*f)+vec3(0.22*s),1.0);}";
    // Points: round sprites shaded as little spheres (eye-space normal from the sprite
    // coordinate), moved `lift` toward the eye along their line of sight, sized in
    // perspective (s = radius · f · canvas height in pixels); a point whose normal n faces
    // away from the eye is put outside the clip volume (n = 0: no normal, always drawn).
    const pvs = "attribute vec3 p;attribute vec3 n;uniform mat4 v;uniform mat3 r;uniform mat4 pr;uniform float s;" +
      "uniform float lift;uniform float mx;void main(){vec4 e=v*vec4(p,1.0);float d=length(e.xyz);" +
      "if(dot(r*n,e.xyz)>0.0){gl_Position=vec4(2.0,2.0,2.0,1.0);gl_PointSize=1.0;return;}" +
      "e.xyz*=max(d-lift,1e-6)/max(d,1e-6);gl_Position=pr*e;gl_PointSize=clamp(s/max(-e.z,1e-6),2.0,mx);}";
    const pfs = "precision mediump float;uniform vec3 c;void main(){vec2 q=gl_PointCoord*2.0-1.0;float r2=dot(q,q);" +
      "if(r2>1.0)discard;vec3 n=vec3(q.x,-q.y,sqrt(1.0-r2));float k=max(dot(n," + v3(key) + "),0.0);" +
      "float f=max(dot(n," + v3(fill) + "),0.0);float s=pow(max(dot(n," + v3(half) + "),0.0),40.0);" +
      "gl_FragColor=vec4(c*(0.28+0.62*k+0.18*f)+vec3(0.22*s),1.0);}";
    const program = function (vsrc, fsrc) {
      const prog = gl.createProgram();
      for (const [type, src] of [[gl.VERTEX_SHADER, vsrc], [gl.FRAGMENT_SHADER, fsrc]]) {
        const sh = gl.createShader(type);
        gl.shaderSource(sh, src);
        gl.compileShader(sh);
        if (!gl.getShaderParameter(sh, gl.COMPILE_STATUS)) { console.error(gl.getShaderInfoLog(sh)); return null; }
        gl.attachShader(prog, sh);
      }
      gl.linkProgram(prog);
      return gl.getProgramParameter(prog, gl.LINK_STATUS) ? prog : null;
    };
    const prog = program(vs, fs), pprog = program(pvs, pfs);
    if (!prog || !pprog) return null;
    const ap = gl.getAttribLocation(prog, "p"), an = gl.getAttribLocation(prog, "n");
    const um = gl.getUniformLocation(prog, "m"), ur = gl.getUniformLocation(prog, "r"), uc = gl.getUniformLocation(prog, "c");
    const pp = gl.getAttribLocation(pprog, "p"), pn = gl.getAttribLocation(pprog, "n"), pu = {};
    for (const name of ["v", "r", "pr", "s", "lift", "mx", "c"]) pu[name] = gl.getUniformLocation(pprog, name);
    const maxPoint = gl.getParameter(gl.ALIASED_POINT_SIZE_RANGE)[1] || 1;
    const buffer = function (data) {
      const b = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, b);
      gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
      return b;
    };
    return function (meshes, cloud, cam, bg) {
      gl.viewport(0, 0, cv.width, cv.height);
      gl.clearColor(bg[0] / 255, bg[1] / 255, bg[2] / 255, 1);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      gl.enable(gl.DEPTH_TEST);
      gl.useProgram(prog);
      gl.uniformMatrix4fv(um, false, cam.mvp);
      gl.uniformMatrix3fv(ur, false, cam.rot);
      for (const m of meshes) {
        if (!m.gl) m.gl = { p: buffer(m.pos), n: buffer(m.nor) };
        gl.bindBuffer(gl.ARRAY_BUFFER, m.gl.p);
        gl.enableVertexAttribArray(ap);
        gl.vertexAttribPointer(ap, 3, gl.FLOAT, false, 0, 0);
        gl.bindBuffer(gl.ARRAY_BUFFER, m.gl.n);
        gl.enableVertexAttribArray(an);
        gl.vertexAttribPointer(an, 3, gl.FLOAT, false, 0, 0);
        gl.uniform3fv(uc, m.color);
        gl.drawArrays(gl.TRIANGLES, 0, m.n);
      }
      gl.disableVertexAttribArray(an);
      if (!cloud) return;
      gl.useProgram(pprog);
      gl.uniformMatrix4fv(pu.v, false, cam.view);
      gl.uniformMatrix3fv(pu.r, false, cam.rot);
      gl.uniformMatrix4fv(pu.pr, false, cam.proj);
      gl.uniform1f(pu.s, cloud.radius * cam.f * cv.height);
      gl.uniform1f(pu.lift, cloud.lift);
      gl.uniform1f(pu.mx, maxPoint);
      for (const set of cloud.sets) {
        if (!set.gl) set.gl = { p: buffer(set.pos), n: set.nor && buffer(set.nor) };
        gl.bindBuffer(gl.ARRAY_BUFFER, set.gl.p);
        gl.enableVertexAttribArray(pp);
        gl.vertexAttribPointer(pp, 3, gl.FLOAT, false, 0, 0);
        if (set.gl.n) {
          gl.bindBuffer(gl.ARRAY_BUFFER, set.gl.n);
          gl.enableVertexAttribArray(pn);
          gl.vertexAttribPointer(pn, 3, gl.FLOAT, false, 0, 0);
        } else {
          gl.disableVertexAttribArray(pn);
          gl.vertexAttrib3f(pn, 0, 0, 0);
        }
        gl.uniform3fv(pu.c, set.color);
        gl.drawArrays(gl.POINTS, 0, set.pos.length / 3);
      }
      gl.disableVertexAttribArray(pp);
      gl.disableVertexAttribArray(pn);
    };
  }
  // Painter's algorithm on a 2D canvas: flat-shaded triangles, farthest first; then the
  // points that no triangle covers nearer the eye (a per-point depth test against the
  // triangles, found through 16-pixel tiles), farthest first.
  function canvas2d(cv) {
    const ctx = cv.getContext("2d"), key = unit(KEY), fill = unit(FILL);
    return function (meshes, cloud, cam, bg) {
      const w = cv.width, h = cv.height, V = cam.view, M = cam.mvp, tris = [];
      ctx.fillStyle = "rgb(" + bg.join(",") + ")";
      ctx.fillRect(0, 0, w, h);
      for (const m of meshes) {
        const p = m.pos;
        for (let t = 0; t < m.n; t += 3) {
          const s = [], e = [];
          let ok = true, z = 0;
          for (let k = 0; k < 3; k++) {
            const i = 3 * (t + k), x = p[i], y = p[i + 1], q = p[i + 2];
            const cw = M[3] * x + M[7] * y + M[11] * q + M[15];
            if (cw < cam.near) { ok = false; break; }
            s.push(((M[0] * x + M[4] * y + M[8] * q + M[12]) / cw + 1) * w / 2, (1 - (M[1] * x + M[5] * y + M[9] * q + M[13]) / cw) * h / 2);
            e.push([V[0] * x + V[4] * y + V[8] * q + V[12], V[1] * x + V[5] * y + V[9] * q + V[13], V[2] * x + V[6] * y + V[10] * q + V[14]]);
            z += e[k][2];
          }
          if (!ok) continue;
          const a = [e[1][0] - e[0][0], e[1][1] - e[0][1], e[1][2] - e[0][2]], b = [e[2][0] - e[0][0], e[2][1] - e[0][1], e[2][2] - e[0][2]];
          const n = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
          const l = Math.hypot(n[0], n[1], n[2]) || 1;
          const lk = Math.abs(n[0] * key[0] + n[1] * key[1] + n[2] * key[2]) / l, lf = Math.abs(n[0] * fill[0] + n[1] * fill[1] + n[2] * fill[2]) / l;
          const g = 0.28 + 0.62 * lk + 0.18 * lf;
          tris.push([z, s, "rgb(" + m.color.map(function (c) { return Math.min(255, Math.round(255 * c * g)); }).join(",") + ")", [-e[0][2], -e[1][2], -e[2][2]]]);
        }
      }
      tris.sort(function (a, b) { return a[0] - b[0]; });
      ctx.lineWidth = 0.6;
      ctx.lineJoin = "round";
      for (const [, s, c] of tris) {
        ctx.beginPath();
        ctx.moveTo(s[0], s[1]);
        ctx.lineTo(s[2], s[3]);
        ctx.lineTo(s[4], s[5]);
        ctx.closePath();
        ctx.fillStyle = c;
        ctx.strokeStyle = c;
        ctx.fill();
        ctx.stroke();
      }
      if (cloud) drawPoints2d(ctx, tris, cloud, cam, w, h, key, fill);
    };
  }
  function drawPoints2d(ctx, tris, cloud, cam, w, h, key, fill) {
    const T = 16, cols = Math.ceil(w / T), rows = Math.ceil(h / T), tiles = [];
    for (let i = 0; i < cols * rows; i++) tiles.push([]);
    tris.forEach(function (t, i) {
      const s = t[1];
      const x0 = Math.max(0, Math.floor(Math.min(s[0], s[2], s[4]) / T)), x1 = Math.min(cols - 1, Math.floor(Math.max(s[0], s[2], s[4]) / T));
      const y0 = Math.max(0, Math.floor(Math.min(s[1], s[3], s[5]) / T)), y1 = Math.min(rows - 1, Math.floor(Math.max(s[1], s[3], s[5]) / T));
      for (let y = y0; y <= y1; y++) for (let x = x0; x <= x1; x++) tiles[y * cols + x].push(i);
    });
    // Depth (along the view axis) of triangle t at screen point (x, y), or Infinity outside it;
    // 1/depth is linear in screen space.
    const depthAt = function (t, x, y) {
      const s = t[1], z = t[3];
      const d = (s[3] - s[5]) * (s[0] - s[4]) + (s[4] - s[2]) * (s[1] - s[5]);
      if (d === 0) return Infinity;
      const a = ((s[3] - s[5]) * (x - s[4]) + (s[4] - s[2]) * (y - s[5])) / d;
      const b = ((s[5] - s[1]) * (x - s[4]) + (s[0] - s[4]) * (y - s[5])) / d;
      const c = 1 - a - b;
      if (a < 0 || b < 0 || c < 0) return Infinity;
      return 1 / (a / z[0] + b / z[1] + c / z[2]);
    };
    const V = cam.view, M = cam.mvp, dots = [];
    const shade = 0.28 + 0.62 * Math.max(key[2], 0) + 0.18 * Math.max(fill[2], 0);
    for (const set of cloud.sets) {
      const p = set.pos, nor = set.nor;
      const color = "rgb(" + set.color.map(function (c) { return Math.min(255, Math.round(255 * c * shade)); }).join(",") + ")";
      for (let i = 0; i < p.length; i += 3) {
        const x = p[i], y = p[i + 1], q = p[i + 2];
        const cw = M[3] * x + M[7] * y + M[11] * q + M[15];
        if (cw < cam.near) continue;
        const sx = ((M[0] * x + M[4] * y + M[8] * q + M[12]) / cw + 1) * w / 2, sy = (1 - (M[1] * x + M[5] * y + M[9] * q + M[13]) / cw) * h / 2;
        if (sx < 0 || sy < 0 || sx >= w || sy >= h) continue;
        const ex = V[0] * x + V[4] * y + V[8] * q + V[12], ey = V[1] * x + V[5] * y + V[9] * q + V[13], ez = V[2] * x + V[6] * y + V[10] * q + V[14];
        if (nor) {
          const nx = nor[i], ny = nor[i + 1], nz = nor[i + 2];
          if ((V[0] * nx + V[4] * ny + V[8] * nz) * ex + (V[1] * nx + V[5] * ny + V[9] * nz) * ey + (V[2] * nx + V[6] * ny + V[10] * nz) * ez > 0) continue;
        }
        const dist = Math.hypot(ex, ey, ez), depth = -ez * Math.max(dist - cloud.lift, 1e-6) / dist;
        const tile = tiles[Math.floor(sy / T) * cols + Math.floor(sx / T)];
        let hidden = false;
        for (let k = 0; k < tile.length && !hidden; k++) hidden = depthAt(tris[tile[k]], sx, sy) < depth;
        if (!hidden) dots.push([depth, sx, sy, color]);
      }
    }
    dots.sort(function (a, b) { return b[0] - a[0]; });
    ctx.lineWidth = 0.5;
    ctx.strokeStyle = "rgba(0,0,0,0.35)";
    for (const [depth, sx, sy, color] of dots) {
      ctx.beginPath();
      ctx.arc(sx, sy, Math.max(1, cloud.radius * cam.f * h / 2 / depth), 0, 2 * Math.PI);
      ctx.fillStyle = color;
      ctx.fill();
      ctx.stroke();
    }
  }
  return function (root, data) {
    const cv = root.querySelector("canvas"), label = root.querySelector(".dgv-label"), pick = root.querySelector("select");
    const cssW = cv.width, cssH = cv.height, dpr = window.devicePixelRatio || 1;
    cv.width = Math.round(cssW * dpr);
    cv.height = Math.round(cssH * dpr);
    const force2d = /dg2d/.test(location.hash) || data.force2d;
    const render = (!force2d && webgl(cv)) || canvas2d(cv);
    const o = data.object, object = expand(coords(o.v, data.q), indices(o.i), o.color);
    const cloud = data.points ? {
      radius: data.points.radius,
      lift: data.points.lift,
      sets: data.points.sets.map(function (s) {
        return { pos: coords(s.v, data.q), nor: s.n ? coords(s.n, 0.001) : null, color: s.color.map(function (x) { return x / 255; }) };
      }),
    } : null;
    const faces = data.hands.map(function (h) { return h && indices(h.i); });
    const cache = {};
    const aspect = cssW / cssH, halfFov = Math.min(FOV / 2, Math.atan(aspect * Math.tan(FOV / 2)));
    let current = 0, pending = false, drag = null;
    // Aimed at the current frame's bounding sphere, from where it just fits the view.
    const view = function () { return (data.frames[current] || data).view; };
    const fit = function (v) { return v.radius / Math.sin(halfFov); };
    const home = function () { const v = view(); return { yaw: 0.35, pitch: 0.3, dist: fit(v), c: v.centre, r: v.radius }; };
    let state = home();
    function meshes() {
      const out = [object], f = data.frames[current];
      if (!f) return out;
      f.v.forEach(function (v, side) {
        if (!v || !faces[side]) return;
        const k = current + "/" + side;
        if (!cache[k]) cache[k] = expand(coords(v, data.q), faces[side], data.hands[side].color);
        out.push(cache[k]);
      });
      return out;
    }
    function draw() {
      pending = false;
      render(meshes(), cloud, camera(state, aspect), data.background);
      if (label && data.frames[current]) label.textContent = data.frames[current].label;
    }
    function request() {
      if (!pending) { pending = true; requestAnimationFrame(draw); }
    }
    function show(i) {
      const n = data.frames.length;
      const zoom = state.dist / fit(view());
      current = ((i % n) + n) % n;
      const v = view();
      state.c = v.centre;
      state.r = v.radius;
      state.dist = zoom * fit(v);
      if (pick) pick.value = String(current);
      request();
    }
    cv.addEventListener("pointerdown", function (e) {
      drag = [e.clientX, e.clientY];
      try { cv.setPointerCapture(e.pointerId); } catch (err) { /* a synthetic or finished pointer */ }
      cv.style.cursor = "grabbing";
    });
    cv.addEventListener("pointermove", function (e) {
      if (!drag) return;
      state.yaw -= 0.01 * (e.clientX - drag[0]);
      state.pitch = Math.max(-1.55, Math.min(1.55, state.pitch + 0.01 * (e.clientY - drag[1])));
      drag = [e.clientX, e.clientY];
      request();
    });
    const release = function () { drag = null; cv.style.cursor = ""; };
    cv.addEventListener("pointerup", release);
    cv.addEventListener("pointercancel", release);
    cv.addEventListener("wheel", function (e) {
      e.preventDefault();
      const h = fit(view());
      state.dist = Math.max(0.1 * h, Math.min(10 * h, state.dist * Math.exp(0.0015 * e.deltaY)));
      request();
    }, { passive: false });
    cv.addEventListener("dblclick", function () { state = home(); request(); });
    if (pick) {
      pick.addEventListener("change", function () { show(Number(pick.value)); });
      const buttons = root.querySelectorAll(".dgv-pick button");
      buttons[0].addEventListener("click", function () { show(current - 1); });
      buttons[1].addEventListener("click", function () { show(current + 1); });
    }
    // For scripts on the page (and tests): redraw now, or show grasp i.
    root.dgv = { draw: draw, show: show };
    draw();
  };
})();
