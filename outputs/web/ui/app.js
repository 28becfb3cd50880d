// vibfuse web UI: overview, channel page (live waveform over a binary WebSocket, spectrum with
// order markers, trends) and alarms with acknowledgement. Plain JS + uPlot, served by vibfused
// itself (same origin, Content-Security-Policy: no inline code). Page data is exposed on
// window.vibfuse so tests read back exactly what is plotted.
'use strict';
(() => {
  const HEALTH = new Set(['low_rate_lost', 'drift_out_of_range', 'sensors_disagree', 'flat_line',
    'clipping', 'stream_stalled']);
  const LIVE_MAGIC = 0x574C4656;
  const view = document.getElementById('view');
  const page = { timers: [], sockets: [], plots: [] };
  const exposed = { plots: {}, live: null, spectrum: null, overview: null, ack: null };
  window.vibfuse = exposed;

  function el(tag, attrs, ...kids) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (k === 'class') e.className = v; else if (k === 'text') e.textContent = v;
      else if (k.startsWith('on')) e.addEventListener(k.slice(2), v); else e.setAttribute(k, v);
    }
    for (const k of kids) e.append(k);
    return e;
  }
  const fmt = (v, d = 2) => (v === null || v === undefined || Number.isNaN(v)) ? '–' : Number(v).toFixed(d);
  const enc = encodeURIComponent;

  function clearPage() {
    page.timers.forEach(clearInterval);
    page.sockets.forEach((s) => s.close());
    page.plots.forEach((p) => p.destroy());
    page.timers = []; page.sockets = []; page.plots = [];
    exposed.plots = {}; exposed.live = null; exposed.spectrum = null;
    view.replaceChildren();
  }
  function every(ms, fn) { fn(); page.timers.push(setInterval(fn, ms)); }
  async function getJson(url) {
    const r = await fetch(url, { cache: 'no-store' });
    if (!r.ok) throw new Error(url + ': ' + r.status);
    return r.json();
  }

  // ISO 10816/20816 zones from the alarm levels: normal = A/B, alert = C, danger = D.
  function zoneOf(level) {
    if (level === null || level === undefined) return ['zone-unknown', 'no data'];
    if (level >= 2) return ['zone-danger', 'D danger'];
    if (level >= 1) return ['zone-alert', 'C alert'];
    return ['zone-ok', 'A/B normal'];
  }
  function worst(ch, health) {
    let w = null;
    for (const a of ch.alarms) {
      if (HEALTH.has(a.alarm) !== health || a.level === null) continue;
      w = Math.max(w ?? 0, a.level);
    }
    return w;
  }
  function zoneCell(level) {
    const [cls, text] = zoneOf(level);
    return el('td', {}, el('span', { class: 'zone ' + cls, text }));
  }

  // ----- overview -----
  function overview() {
    const tbody = el('tbody');
    view.append(el('h2', { text: 'Channels' }), el('table', { id: 'overview' },
      el('thead', {}, el('tr', {}, ...['channel', 'machine', 'point', 'axis', 'velocity RMS mm/s',
        'accel RMS m/s²', 'kurtosis', 'envelope m/s²', 'shaft Hz', 'vibration zone', 'sensor health',
        'fusion'].map((h) => el('th', { text: h })))), tbody));
    every(2000, async () => {
      const o = await getJson('/api/v1/overview');
      exposed.overview = o;
      tbody.replaceChildren(...o.channels.map((c) => {
        const i = c.indicators;
        return el('tr', { 'data-channel': c.name },
          el('td', {}, el('a', { href: '#/channel/' + enc(c.name), text: c.name })),
          el('td', { text: c.labels.machine ?? '' }), el('td', { text: c.labels.point ?? '' }),
          el('td', { text: c.labels.axis ?? '' }),
          el('td', { class: 'num', text: fmt(i.velocity_rms_mm_s) }),
          el('td', { class: 'num', text: fmt(i.acceleration_rms_m_s2, 3) }),
          el('td', { class: 'num', text: fmt(i.kurtosis) }),
          el('td', { class: 'num', text: fmt(i.envelope_rms_m_s2, 3) }),
          el('td', { class: 'num', text: fmt(c.shaft_speed_hz, 3) }),
          zoneCell(worst(c, false)),
          el('td', { text: c.alarms_suppressed ? 'fault: alarms held' : (worst(c, true) ? 'check' : 'ok') }),
          el('td', { text: c.degraded ? 'degraded (no low-rate)' : 'fused' }));
      }));
    });
  }

  // ----- channel page -----
  function plotWidth() { return Math.max(300, Math.min(1080, view.clientWidth - 40)); }
  function makePlot(id, title, series, xlabel, ylabel, hooks) {
    const box = el('div', { class: 'plot', id }, el('h3', { text: title }));
    view.querySelector('.plots').append(box);
    const opts = {
      width: plotWidth(), height: 260, scales: { x: { time: false } },
      series: [{ label: xlabel }, ...series], axes: [{ label: xlabel }, { label: ylabel }],
      hooks: hooks || {},
    };
    const u = new uPlot(opts, [[], ...series.map(() => [])], box);
    page.plots.push(u);
    return u;
  }

  function parseLive(buf) {
    const dv = new DataView(buf);
    if (dv.getUint32(0, true) !== LIVE_MAGIC) return null;
    const points = dv.getUint32(28, true);
    return {
      channel: dv.getUint16(6, true), fs: dv.getFloat64(8, true),
      first: Number(dv.getBigInt64(16, true)), window: dv.getUint32(24, true), points,
      time_s: dv.getFloat64(32, true),
      min: new Float32Array(buf, 40, points), max: new Float32Array(buf, 40 + 4 * points, points),
    };
  }

  // Waterfall: the spectra of the last minutes (one row per second, newest on top, colour = dB
  // below the loudest line seen), kept by the page itself.
  function waterfall(width) {
    const ROWS = 180;  // 3 minutes at one spectrum per second
    const canvas = el('canvas', { id: 'waterfall', width: String(width), height: String(ROWS) });
    const note = el('div', { class: 'muted', text: 'newest at the top; 60 dB colour range' });
    view.querySelector('.plots').append(el('div', { class: 'plot' },
      el('h3', { text: 'Waterfall, last 3 minutes (0 Hz left, fs/2 right)' }), canvas, note));
    const ctx = canvas.getContext('2d');
    let peak = 1e-12;
    const state = { rows: 0, peak_hz: null };
    exposed.waterfall = state;
    const colour = (t) => {  // t in [0, 1]: dark blue -> yellow
      const r = Math.round(255 * Math.min(1, Math.max(0, 1.8 * t - 0.5)));
      const g = Math.round(255 * Math.min(1, Math.max(0, 1.6 * t - 0.2)));
      const b = Math.round(255 * Math.min(1, Math.max(0, 0.6 - t)) + 40);
      return [r, g, Math.min(255, b)];
    };
    return {
      add(amplitude, df) {
        // Max per pixel column, like the live waveform's min/max per pixel.
        const n = amplitude.length;
        const cols = new Float64Array(width);
        for (let k = 0; k < n; k++) {
          const x = Math.min(width - 1, Math.floor(k * width / n));
          if (amplitude[k] > cols[x]) cols[x] = amplitude[k];
        }
        let best = 0;
        cols.forEach((v, x) => { if (v > cols[best]) best = x; });
        peak = Math.max(peak, cols[best]);
        ctx.drawImage(canvas, 0, 1);  // scroll down by one row
        const row = ctx.createImageData(width, 1);
        cols.forEach((v, x) => {
          const db = 20 * Math.log10(Math.max(v, 1e-12) / peak);
          const [r, g, b] = colour(Math.max(0, 1 + db / 60));
          row.data.set([r, g, b, 255], 4 * x);
        });
        ctx.putImageData(row, 0, 0);
        state.rows = Math.min(ROWS, state.rows + 1);
        state.peak_hz = (best + 0.5) * n * df / width;  // centre of the loudest column
        state.column_hz = n * df / width;
      },
    };
  }

  function channelPage(name) {
    view.append(el('p', {}, el('a', { href: '#/', text: '← overview' })),
      el('h2', { text: name }), el('div', { class: 'plots' }));
    const wave = makePlot('waveform', 'Live fused waveform (min/max per pixel)',
      [{ label: 'min', stroke: '#8fb4ec' }, { label: 'max', stroke: '#1f5fbf' }], 'ms', 'm/s²');
    exposed.plots.waveform = wave;
    const proto = location.protocol === 'https:' ? 'wss' : 'ws';
    const ws = new WebSocket(`${proto}://${location.host}/api/v1/live?channel=${enc(name)}` +
      `&points=${Math.min(4096, wave.width)}&window=4096`);
    ws.binaryType = 'arraybuffer';
    let frames = 0;
    ws.onmessage = (m) => {
      const f = parseLive(m.data);
      if (!f) return;
      const bucket_ms = 1000 * f.window / f.fs / f.points;
      const xs = Array.from({ length: f.points }, (_, i) => i * bucket_ms);
      wave.setData([xs, Array.from(f.min), Array.from(f.max)]);
      frames += 1;
      exposed.live = { frames, fs: f.fs, window: f.window, points: f.points, first: f.first,
        peak: Math.max(...f.max), trough: Math.min(...f.min) };
    };
    page.sockets.push(ws);

    let orders = [];
    let defects = [];
    const spec = makePlot('spectrum', 'Amplitude spectrum (Hann): shaft orders grey, bearing defects red',
      [{ label: 'amplitude', stroke: '#c2410c' }], 'Hz', 'm/s²', {
        draw: [(u) => {
          const ctx = u.ctx;
          ctx.save();
          ctx.setLineDash([4, 4]);
          ctx.strokeStyle = '#6b7280';
          const mark = (f, colour, label) => {
            const x = u.valToPos(f, 'x', true);
            if (x < u.bbox.left || x > u.bbox.left + u.bbox.width) return;
            ctx.strokeStyle = colour;
            ctx.beginPath(); ctx.moveTo(x, u.bbox.top); ctx.lineTo(x, u.bbox.top + u.bbox.height);
            ctx.stroke();
            ctx.fillStyle = colour;
            ctx.fillText(label, x + 3, u.bbox.top + 12);
          };
          orders.forEach((f, i) => mark(f, '#6b7280', (i + 1) + 'x'));
          defects.forEach(([name, f]) => mark(f, '#b91c1c', name.toUpperCase()));
          ctx.restore();
        }],
      });
    exposed.plots.spectrum = spec;
    const fall = waterfall(spec.width);
    every(1000, async () => {
      const s = await getJson(`/api/v1/spectrum?channel=${enc(name)}&samples=4096`);
      const xs = s.amplitude.map((_, k) => k * s.df_hz);
      spec.setData([xs, s.amplitude]);
      fall.add(s.amplitude, s.df_hz);
      let k = 0;
      s.amplitude.forEach((a, i) => { if (a > s.amplitude[k]) k = i; });
      exposed.spectrum = { df_hz: s.df_hz, n_fft: s.n_fft, peak_hz: k * s.df_hz, peak: s.amplitude[k] };
    });
    every(5000, async () => {
      const o = await getJson('/api/v1/overview');
      const c = o.channels.find((x) => x.name === name);
      const f0 = c && c.shaft_speed_hz;
      orders = f0 ? [1, 2, 3, 4, 5].map((n) => n * f0) : [];
      defects = c ? Object.entries(c.bearing_defects_hz || {}).filter(([, f]) => f > 0) : [];
      exposed.markers = { orders, defects };
    });

    const trendBox = el('div', { class: 'trends' });
    view.querySelector('.plots').append(el('div', { class: 'plot' },
      el('h3', { text: 'Trends, last hour (one point per 5 s)' }), trendBox));
    const trendPlots = {};
    for (const [key, label] of [['velocity_rms_mm_s', 'velocity RMS mm/s'],
      ['kurtosis', 'kurtosis'], ['envelope_rms_m_s2', 'envelope m/s²']]) {
      const box = el('div', { id: 'trend-' + key });
      trendBox.append(box);
      // The x range is always the last hour, however few points there are yet.
      const hour = () => { const t = Date.now() / 1000; return [t - 3600, t]; };
      const u = new uPlot({ width: Math.floor(plotWidth() / 3) - 10, height: 180,
        scales: { x: { time: true, range: hour } },
        series: [{}, { label, stroke: '#047857', points: { show: true } }], axes: [{}, { label }] },
      [[], []], box);
      page.plots.push(u);
      trendPlots[key] = u;
    }
    every(5000, async () => {
      try {
        const t = await getJson(`/api/v1/trends?channel=${enc(name)}`);
        for (const [k, u] of Object.entries(trendPlots)) u.setData([t.time_s, t.series[k] || []]);
      } catch (e) { /* no trend yet: the first sample is taken within 5 s */ }
    });
  }

  // ----- alarms -----
  const dialog = document.getElementById('token-dialog');
  function askToken() {
    return new Promise((resolve) => {
      dialog.hidden = false;
      const input = document.getElementById('token');
      input.value = '';
      input.focus();
      const form = document.getElementById('token-form');
      const done = (v) => { dialog.hidden = true; form.onsubmit = null; resolve(v); };
      form.onsubmit = (e) => { e.preventDefault(); done(input.value.trim() || null); };
      document.getElementById('token-cancel').onclick = () => done(null);
    });
  }
  async function acknowledge(channel, status) {
    let token = sessionStorage.getItem('vibfuse-token');
    if (!token) {
      token = await askToken();
      if (!token) return;
      sessionStorage.setItem('vibfuse-token', token);
    }
    const url = '/api/v1/alarms/ack' + (channel ? '?channel=' + enc(channel) : '');
    const r = await fetch(url, { method: 'POST', headers: { Authorization: 'Bearer ' + token } });
    const body = await r.json().catch(() => ({}));
    exposed.ack = { status: r.status, body };
    if (r.status === 401) sessionStorage.removeItem('vibfuse-token');  // ask again next time
    status.textContent = r.status === 202 ? `acknowledged ${channel || 'all channels'} (202)`
      : `refused (${r.status}): ${body.error || ''}`;
  }
  function alarms() {
    const status = el('span', { id: 'ack-status' });
    const tbody = el('tbody');
    view.append(el('h2', { text: 'Alarms' }),
      el('p', {}, el('button', { id: 'ack-all', onclick: () => acknowledge(null, status),
        text: 'Acknowledge all' }), status),
      el('table', { id: 'alarms' }, el('thead', {}, el('tr', {}, ...['channel', 'alarm', 'kind',
        'state', ''].map((h) => el('th', { text: h })))), tbody));
    every(2000, async () => {
      const o = await getJson('/api/v1/overview');
      const rows = [];
      for (const c of o.channels) {
        for (const a of c.alarms) {
          rows.push(el('tr', { 'data-channel': c.name, 'data-alarm': a.alarm },
            el('td', { text: c.name }), el('td', { text: a.alarm }),
            el('td', { text: HEALTH.has(a.alarm) ? 'sensor health' : 'vibration' }),
            zoneCell(a.level),
            el('td', {}, a.level > 0 ? el('button', { class: 'ack', 'data-channel': c.name,
              onclick: () => acknowledge(c.name, status), text: 'Acknowledge' }) : '')));
        }
      }
      tbody.replaceChildren(...rows);
    });
  }

  // ----- event captures (the recorder publisher's routes) -----
  function captures() {
    const tbody = el('tbody');
    const note = el('p', { class: 'muted' });
    view.append(el('h2', { text: 'Event captures' }), note, el('table', { id: 'captures' },
      el('thead', {}, el('tr', {}, ...['file', 'size', 'written', ''].map((h) => el('th', { text: h })))),
      tbody));
    every(5000, async () => {
      const r = await fetch('/api/v1/captures', { cache: 'no-store' });
      if (!r.ok) {
        note.textContent = r.status === 404 || r.status === 503
          ? 'No recorder publisher is running: no captures to list.' : 'error ' + r.status;
        tbody.replaceChildren();
        return;
      }
      const c = await r.json();
      note.textContent = c.captures.length ? '' : 'No event capture yet.';
      tbody.replaceChildren(...c.captures.map((x) => el('tr', {},
        el('td', { text: x.name }), el('td', { class: 'num', text: (x.bytes / 1024).toFixed(0) + ' KiB' }),
        el('td', { text: new Date(x.modified_s * 1000).toISOString().replace('T', ' ').slice(0, 19) }),
        el('td', {}, el('a', { href: x.url, download: x.name, text: 'WAV' })))));
    });
  }

  function route() {
    clearPage();
    const h = decodeURIComponent(location.hash.slice(1) || '/');
    if (h.startsWith('/channel/')) channelPage(h.slice(9));
    else if (h === '/alarms') alarms();
    else if (h === '/captures') captures();
    else overview();
  }
  window.addEventListener('hashchange', route);
  route();
})();
