// mathdance control page: a small WebGL renderer for stick figures (bones as
// camera-facing ribbons, joints as points, a floor grid), several views in one canvas.
'use strict';
(function () {
  const VS = `attribute vec3 a_pos; attribute vec3 a_col; uniform mat4 u_mvp; uniform float u_size;
    varying vec3 v_col; void main() { gl_Position = u_mvp * vec4(a_pos, 1.0); gl_PointSize = u_size; v_col = a_col; }`;
  const FS = `precision mediump float; varying vec3 v_col; void main() { gl_FragColor = vec4(v_col, 1.0); }`;

  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function norm(a) { const l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
    return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0];
  }
  function lookAt(eye, at, up) {
    const z = norm(sub(eye, at)), x = norm(cross(up, z)), y = cross(z, x);
    return [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0, -dot(x, eye), -dot(y, eye), -dot(z, eye), 1];
  }
  function mul(a, b) { // column-major a * b
    const o = new Array(16);
    for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
      let s = 0; for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k]; o[c * 4 + r] = s;
    }
    return o;
  }

  function compile(gl, type, src) {
    const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
  }

  /** A renderer on `canvas`; null when WebGL is not available. */
  function createRenderer(canvas) {
    const gl = canvas.getContext('webgl', { antialias: true, preserveDrawingBuffer: true });
    if (!gl) return null;
    const prog = gl.createProgram();
    gl.attachShader(prog, compile(gl, gl.VERTEX_SHADER, VS));
    gl.attachShader(prog, compile(gl, gl.FRAGMENT_SHADER, FS));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
    const loc = { pos: gl.getAttribLocation(prog, 'a_pos'), col: gl.getAttribLocation(prog, 'a_col'),
      mvp: gl.getUniformLocation(prog, 'u_mvp'), size: gl.getUniformLocation(prog, 'u_size') };
    const buf = gl.createBuffer();

    function drawArrays(mode, data, size) {
      if (!data.length) return;
      gl.bindBuffer(gl.ARRAY_BUFFER, buf);
      gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(data), gl.STREAM_DRAW);
      gl.enableVertexAttribArray(loc.pos); gl.enableVertexAttribArray(loc.col);
      gl.vertexAttribPointer(loc.pos, 3, gl.FLOAT, false, 24, 0);
      gl.vertexAttribPointer(loc.col, 3, gl.FLOAT, false, 24, 12);
      gl.uniform1f(loc.size, size);
      gl.drawArrays(mode, 0, data.length / 6);
    }

    /** Draws `views`: [{rect:[x,y,w,h] (0..1 of the canvas), center:[x,y,z], radius,
     *  bones:[[a,b,col,width]], points:[[p,col]], yaw}] */
    function draw(views) {
      const dpr = window.devicePixelRatio || 1;
      const w = Math.max(1, Math.round(canvas.clientWidth * dpr)), h = Math.max(1, Math.round(canvas.clientHeight * dpr));
      if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
      gl.useProgram(prog);
      gl.enable(gl.DEPTH_TEST);
      gl.disable(gl.SCISSOR_TEST);
      gl.viewport(0, 0, w, h);
      gl.clearColor(0.043, 0.055, 0.071, 1);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      for (const v of views) {
        const [rx, ry, rw, rh] = v.rect;
        const vx = Math.round(rx * w), vy = Math.round(ry * h), vw = Math.round(rw * w), vh = Math.round(rh * h);
        gl.viewport(vx, vy, vw, vh);
        const yaw = v.yaw, pitch = 0.28, dist = v.radius * 3.2;
        const c = v.center;
        const eye = [c[0] + dist * Math.sin(yaw) * Math.cos(pitch), c[1] + dist * Math.sin(pitch), c[2] + dist * Math.cos(yaw) * Math.cos(pitch)];
        const mvp = mul(perspective(0.65, vw / vh, 0.05, 50), lookAt(eye, c, [0, 1, 0]));
        gl.uniformMatrix4fv(loc.mvp, false, new Float32Array(mvp));
        // Floor grid around the figure (y = floor).
        const grid = [], g = v.radius * 1.4, step = g / 4, fy = v.floor;
        for (let i = -4; i <= 4; i++) {
          const col = i === 0 ? [0.3, 0.34, 0.4] : [0.17, 0.2, 0.25];
          grid.push(c[0] + i * step, fy, c[2] - g, ...col, c[0] + i * step, fy, c[2] + g, ...col);
          grid.push(c[0] - g, fy, c[2] + i * step, ...col, c[0] + g, fy, c[2] + i * step, ...col);
        }
        drawArrays(gl.LINES, grid, 1);
        // Bones: ribbons facing the camera.
        const tris = [];
        for (const [a, b, col, width] of v.bones) {
          const d = sub(b, a);
          const mid = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2];
          let s = cross(d, sub(eye, mid));
          const sl = Math.hypot(s[0], s[1], s[2]);
          if (sl < 1e-9) continue;
          s = [s[0] / sl * width, s[1] / sl * width, s[2] / sl * width];
          const p0 = [a[0] - s[0], a[1] - s[1], a[2] - s[2]], p1 = [a[0] + s[0], a[1] + s[1], a[2] + s[2]];
          const p2 = [b[0] + s[0], b[1] + s[1], b[2] + s[2]], p3 = [b[0] - s[0], b[1] - s[1], b[2] - s[2]];
          tris.push(...p0, ...col, ...p1, ...col, ...p2, ...col, ...p0, ...col, ...p2, ...col, ...p3, ...col);
        }
        drawArrays(gl.TRIANGLES, tris, 1);
        const pts = [];
        for (const [p, col] of v.points) pts.push(...p, ...col);
        drawArrays(gl.POINTS, pts, Math.max(4, Math.round(7 * dpr)));
      }
    }
    return { draw };
  }
  window.mdGL = { createRenderer };
})();
