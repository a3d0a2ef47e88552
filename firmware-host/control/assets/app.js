// mathdance control page: the WebSocket, the panels, the controls and their keys.
'use strict';
(function () {
  const $ = (id) => document.getElementById(id);
  const token = new URLSearchParams(location.search).get('token');
  // What the page saw, for the operator's eyes and the browser tests.
  const stats = window.mdStats = { msgs: 0, rate: 0, beats: null, flashes: 0, flashTimes: [],
    estopClickMs: null, estopSeenMs: null, errors: [], state: null, opened: false };
  let hello = null, last = null, ws = null, arrivals = [];
  const LEFT = [1, 4, 7, 10, 13, 16, 18, 20, 22], RIGHT = [2, 5, 8, 11, 14, 17, 19, 21, 23];
  const COL = { left: [0.29, 0.64, 1.0], right: [1.0, 0.42, 0.36], centre: [0.9, 0.91, 0.93], joint: [1.0, 0.82, 0.25] };

  function send(cmd, value) {
    if (!ws || ws.readyState !== WebSocket.OPEN) { message('not connected'); return false; }
    ws.send(JSON.stringify({ cmd, value, sent_at_ms: performance.timeOrigin + performance.now() }));
    return true;
  }
  function message(t) { $('message').textContent = t; }

  function connect() {
    const url = (location.protocol === 'https:' ? 'wss://' : 'ws://') + location.host + '/ws' +
      (token ? '?token=' + encodeURIComponent(token) : '');
    ws = new WebSocket(url);
    ws.onopen = () => { stats.opened = true; setConn('connected', 'connected'); };
    ws.onclose = () => {
      if (!stats.opened) setConn('refused', 'refused: wrong or missing token, or a foreign origin');
      else setConn('closed', 'show ended (disconnected)');
    };
    ws.onmessage = (ev) => {
      let m; try { m = JSON.parse(ev.data); } catch (e) { return; }
      if (m.type === 'hello') onHello(m);
      else if (m.type === 'state') onState(m);
      else if (m.type === 'error') { stats.errors.push(m.message); message(m.message); }
    };
  }
  function setConn(kind, text) { document.body.dataset.conn = kind; $('conn').textContent = text; }

  function onHello(h) {
    hello = h;
    const g = $('genre');
    g.innerHTML = '<option value="none">none</option>';
    h.genres.forEach((name) => { const o = document.createElement('option'); o.value = name; o.textContent = name; g.appendChild(o); });
    const t = $('track');
    t.innerHTML = '';
    h.tracks.forEach((name, i) => { const o = document.createElement('option'); o.value = String(i); o.textContent = name; t.appendChild(o); });
    $('track-row').hidden = h.tracks.length === 0;
    const body = $('servos').tBodies[0];
    body.innerHTML = '';
    h.servos.forEach((name) => {
      const tr = document.createElement('tr');
      tr.innerHTML = `<td>${name.replace(/[<>&]/g, '')}</td><td></td><td></td><td></td><td></td><td></td>`;
      body.appendChild(tr);
    });
  }

  function fmt(v, d) { return v === null || v === undefined ? '—' : Number(v).toFixed(d); }

  function onState(s) {
    const now = performance.now();
    stats.msgs++; stats.state = s.state;
    arrivals.push(now);
    while (arrivals.length && arrivals[0] < now - 2000) arrivals.shift();
    const span = arrivals.length > 1 ? arrivals[arrivals.length - 1] - arrivals[0] : 0;
    stats.rate = span > 0 ? (arrivals.length - 1) * 1000 / span : 0;
    if (stats.beats !== null && s.beats > stats.beats) flash(now);
    stats.beats = s.beats;
    if (!s.torque_on && stats.estopClickMs !== null && stats.estopSeenMs === null) stats.estopSeenMs = now;
    last = s;
    const st = $('state'); st.textContent = s.state; st.dataset.state = s.state;
    $('tempo').textContent = fmt(s.tempo_bpm, 1);
    $('confidence').textContent = fmt(s.confidence, 2);
    $('torque').textContent = s.torque_on ? 'on' : 'off';
    $('torque').dataset.on = String(s.torque_on);
    $('balance').textContent = s.balance_margin_m === null ? '—' : fmt(s.balance_margin_m * 100, 1) + ' cm';
    $('rate').textContent = stats.rate.toFixed(0);
    document.querySelectorAll('#accent button').forEach((b) => b.classList.toggle('active', Number(b.dataset.accent) === s.accent));
    $('accent').dataset.value = String(s.accent);
    if (document.activeElement !== $('energy')) $('energy').value = s.energy;
    $('energy-value').textContent = s.energy.toFixed(2);
    if (document.activeElement !== $('genre')) $('genre').value = s.genre || 'none';
    if (document.activeElement !== $('track')) $('track').value = String(s.track);
    $('track').disabled = s.started;
    const rows = $('servos').tBodies[0].rows;
    s.servos.forEach((v, i) => {
      const r = rows[i]; if (!r) return;
      const c = r.cells;
      c[1].textContent = fmt(v.cmd, 1); c[2].textContent = fmt(v.pos, 1);
      c[3].textContent = fmt(v.load, 0); c[4].textContent = v.temp_c === null ? '—' : fmt(v.temp_c, 0) + ' °C';
      c[5].textContent = v.err ? '0x' + v.err.toString(16) : (v.ok ? (v.dropped ? 'dropped' : '—') : 'no answer');
      r.classList.toggle('fault', v.err !== 0 || !v.ok || v.dropped);
    });
  }

  function flash(now) {
    stats.flashes++; stats.flashTimes.push(now);
    if (stats.flashTimes.length > 256) stats.flashTimes.shift();
    const b = $('beat'); b.classList.add('on');
    setTimeout(() => b.classList.remove('on'), 110);
  }

  // ---- controls and keys ----
  function estop() {
    stats.estopClickMs = performance.now();
    send('estop');
    message('E-STOP sent');
  }
  $('estop').addEventListener('click', estop);
  $('start').addEventListener('click', () => send('start'));
  $('pause').addEventListener('click', () => send('pause'));
  $('stop').addEventListener('click', () => send('stop'));
  document.querySelectorAll('#accent button').forEach((b) => b.addEventListener('click', () => send('accent', Number(b.dataset.accent))));
  $('energy').addEventListener('input', (e) => send('energy', Number(e.target.value)));
  $('genre').addEventListener('change', (e) => send('genre', e.target.value));
  $('track').addEventListener('change', (e) => send('track', Number(e.target.value)));

  function stepSelect(sel, cmd, value) { const n = sel.options.length; if (!n) return; sel.selectedIndex = (sel.selectedIndex + 1) % n; send(cmd, value(sel.value)); }
  document.addEventListener('keydown', (e) => {
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    const k = e.key;
    if (k === 'Escape' || k === 'e' || k === 'E') { estop(); e.preventDefault(); return; }
    if (e.target && (e.target.tagName === 'SELECT' || e.target.tagName === 'INPUT') && k !== 'Escape') {
      if (!/^[0-4spxgnt\[\]]$/i.test(k)) return;
    }
    const energy = () => (last ? last.energy : 1);
    if (k >= '0' && k <= '4') send('accent', Number(k));
    else if (k === 's' || k === 'S') send('start');
    else if (k === 'p' || k === 'P') send('pause');
    else if (k === 'x' || k === 'X') send('stop');
    else if (k === '[') send('energy', Math.max(0, Math.round((energy() - 0.1) * 100) / 100));
    else if (k === ']') send('energy', Math.min(1, Math.round((energy() + 0.1) * 100) / 100));
    else if (k === 'g' || k === 'G') stepSelect($('genre'), 'genre', (v) => v);
    else if (k === 'n' || k === 'N') { $('genre').value = 'none'; send('genre', 'none'); }
    else if (k === 't' || k === 'T') stepSelect($('track'), 'track', Number);
    else return;
    e.preventDefault();
  });

  // ---- the 3D view ----
  const canvas = $('scene');
  let renderer = null;
  try { renderer = window.mdGL.createRenderer(canvas); } catch (e) { stats.errors.push(String(e)); }
  if (!renderer) message('WebGL is not available: no 3D view');
  let rigSide = null, rigHeight = 0.5, dancerFloor = null;

  function p3(a, i) { return [a[3 * i], a[3 * i + 1], a[3 * i + 2]]; }
  function dancerView(s) {
    const n = s.dancer.length / 3; if (!hello || n < 24) return null;
    let lo = Infinity; for (let i = 0; i < n; i++) lo = Math.min(lo, s.dancer[3 * i + 1]);
    dancerFloor = dancerFloor === null ? lo - 0.03 : Math.min(dancerFloor + 0.002, lo - 0.03);
    const root = p3(s.dancer, 0);
    const bones = [], points = [];
    for (let j = 1; j < n; j++) {
      const p = hello.dancer_parents[j]; if (p < 0) continue;
      const col = LEFT.includes(j) ? COL.left : RIGHT.includes(j) ? COL.right : COL.centre;
      bones.push([p3(s.dancer, p), p3(s.dancer, j), col, 0.018]);
    }
    for (let j = 0; j < n; j++) points.push([p3(s.dancer, j), COL.joint]);
    return { rect: [0, 0, 0.5, 1], center: [root[0], dancerFloor + 0.85, root[2]], radius: 0.95, floor: dancerFloor, bones, points, yaw: 0.45 };
  }
  function rigView(s) {
    const n = s.rig.length / 3; if (!hello || n === 0) return null;
    if (rigSide === null) {
      rigSide = []; let hi = 0;
      for (let i = 0; i < n; i++) { rigSide.push(s.rig[3 * i]); hi = Math.max(hi, s.rig[3 * i + 1], s.rig_tips[3 * i + 1]); }
      rigHeight = Math.max(0.1, hi);
    }
    const col = (i) => rigSide[i] > 0.005 ? COL.left : rigSide[i] < -0.005 ? COL.right : COL.centre;
    const bones = [], points = [], w = rigHeight * 0.02;
    for (let i = 0; i < n; i++) {
      const p = hello.rig_parents[i];
      bones.push([p >= 0 ? p3(s.rig, p) : s.rig_base, p3(s.rig, i), col(i), w]);
      const a = p3(s.rig, i), t = p3(s.rig_tips, i);
      if (Math.hypot(t[0] - a[0], t[1] - a[1], t[2] - a[2]) > 1e-4) bones.push([a, t, col(i), w]);
      points.push([a, s.servos[i] && (s.servos[i].err || !s.servos[i].ok) ? [1, 0.2, 0.2] : COL.joint]);
    }
    return { rect: [0.5, 0, 0.5, 1], center: [0, rigHeight * 0.5, 0], radius: rigHeight * 0.55, floor: 0, bones, points, yaw: 0.45 };
  }
  function frame() {
    if (renderer) {
      const views = [];
      if (last) { const d = dancerView(last), r = rigView(last); if (d) views.push(d); if (r) views.push(r); }
      renderer.draw(views);
    }
    requestAnimationFrame(frame);
  }
  requestAnimationFrame(frame);
  connect();
})();
