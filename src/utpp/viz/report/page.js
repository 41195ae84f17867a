// utpp report: draws the inline data (no library, nothing fetched).
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("utpp-data").textContent);
  const main = document.getElementById("main");
  const DEG = 180 / Math.PI;

  function el(tag, attrs, ...children) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (k === "class") e.className = v;
      else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
      else e.setAttribute(k, v);
    }
    for (const c of children) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
    return e;
  }

  function decode(codes, scale) {
    const out = new Float64Array(codes.length);
    let acc = 0;
    for (let i = 0; i < codes.length; i++) { acc += codes[i]; out[i] = acc / scale; }
    return out;
  }

  function fmt(value, metric, signed) {
    if (value === null || value === undefined || !isFinite(value)) return "";
    const m = D.metrics[metric];
    const v = value * m.factor;
    let s = v.toFixed(m.decimals);
    if (Number(s) === 0) s = (0).toFixed(m.decimals);
    else if (signed && v > 0) s = "+" + s;
    return s;
  }

  document.getElementById("info").textContent =
    `${D.kind} folder ${D.folder}, utpp ${D.version}. ` +
    (D.controllers ? "Drag to pan, wheel to zoom; " : "") + "click a table header to sort.";

  // --- sortable tables ------------------------------------------------------------------
  // columns: [{name, text, show(v)}]; rows: arrays of raw values (sorted on the raw value)
  function sortableTable(columns, rows, onClick) {
    const table = el("table");
    const head = el("tr");
    const body = el("tbody", onClick ? { class: "clickable" } : {});
    let order = rows.map((_, i) => i);
    let sortCol = -1, asc = true;
    function fill() {
      body.replaceChildren();
      for (const i of order) {
        const tr = el("tr");
        tr.dataset.index = i;
        columns.forEach((c, j) => {
          const v = rows[i][j];
          tr.append(el("td", c.text ? { class: "text" } : {}, c.show ? c.show(v, rows[i]) : v));
        });
        if (onClick) tr.addEventListener("click", () => onClick(rows[i], tr, body));
        body.append(tr);
      }
    }
    columns.forEach((c, j) => {
      const th = el("th", c.text ? { class: "text" } : {}, c.name);
      th.addEventListener("click", () => {
        asc = sortCol === j ? !asc : true;
        sortCol = j;
        const key = (v) => (v === null || v === undefined ? (asc ? Infinity : -Infinity) : v);
        order.sort((a, b) => {
          const x = key(rows[a][j]), y = key(rows[b][j]);
          const r = typeof x === "string" || typeof y === "string"
            ? String(x).localeCompare(String(y), undefined, { numeric: true }) : x - y;
          return asc ? r : -r;
        });
        head.querySelectorAll("th").forEach((h) => h.classList.remove("sorted-asc", "sorted-desc"));
        th.classList.add(asc ? "sorted-asc" : "sorted-desc");
        fill();
      });
      head.append(th);
    });
    table.append(el("thead", {}, head), body);
    fill();
    return table;
  }

  function metricName(m) { return `${D.metrics[m].label} [${D.metrics[m].unit}]`; }

  function summaryTables(rows, parent) {
    const means = rows.filter((r) => r[0] !== "difference");
    const diffs = rows.filter((r) => r[0] === "difference");
    if (means.length) {
      parent.append(el("h2", {}, "Mean [95% interval] per controller"));
      parent.append(el("p", { class: "note" },
        "95% Student-t intervals over the runs; the settled fraction has a 95% Wilson score " +
        "interval. Units as in summary.md (angles in degrees)."));
      const cols = [
        { name: "controller", text: true }, { name: "metric", text: true, show: metricName },
        { name: "n" },
        { name: "mean", show: (v, r) => fmt(v, r[1]) },
        { name: "95% low", show: (v, r) => fmt(v, r[1]) },
        { name: "95% high", show: (v, r) => fmt(v, r[1]) },
      ];
      parent.append(sortableTable(cols, means.map((r) => [r[1], r[3], r[4], r[5], r[6], r[7]])));
    }
    if (diffs.length) {
      parent.append(el("h2", {}, `Paired difference vs ${diffs[0][2]}: mean [95% paired interval]`));
      parent.append(el("p", { class: "note" },
        "Per-run paired differences (controller - reference) on common random numbers; " +
        "'excludes 0' = yes: significant at the 5% level."));
      const cols = [
        { name: "controller", text: true }, { name: "metric", text: true, show: metricName },
        { name: "n" },
        { name: "mean", show: (v, r) => fmt(v, r[1], true) },
        { name: "95% low", show: (v, r) => fmt(v, r[1], true) },
        { name: "95% high", show: (v, r) => fmt(v, r[1], true) },
        { name: "excludes 0", text: true },
      ];
      parent.append(sortableTable(cols, diffs.map((r) => [r[1], r[3], r[4], r[5], r[6], r[7], r[8]])));
    }
  }

  // --- the replay -----------------------------------------------------------------------
  const state = { run: 0, pos: 0, playing: false, speed: 1, follow: false };
  const api = { frames: 0 };
  window.utppReport = api;

  function replaySection() {
    const S = D.scales;
    const ctrls = D.controllers;
    const cache = new Map();
    function run(ci, ri) {
      const key = ci + ":" + ri;
      if (cache.has(key)) return cache.get(key);
      const r = ctrls[ci].runs[ri];
      const o = {
        n: r.n, run: r.run, x: decode(r.x, S.mm), y: decode(r.y, S.mm), yaw: decode(r.yaw, S.yaw),
        steer: decode(r.steer, S.steer), lat: decode(r.lat, S.mm),
        tx: r.tx ? decode(r.tx, S.mm) : null, ty: r.ty ? decode(r.ty, S.mm) : null,
        ox: r.ox ? decode(r.ox, S.mm) : null, oy: r.oy ? decode(r.oy, S.mm) : null,
        sig: r.sig ? r.sig.map((c) => (c.length ? decode(c, S.mm) : null)) : null,
      };
      cache.set(key, o);
      return o;
    }
    const R = D.road;
    const road = { cx: decode(R.cx, S.mm), cy: decode(R.cy, S.mm) };
    if (R.lx) {
      road.edges = [[decode(R.lx, S.mm), decode(R.ly, S.mm)], [decode(R.rx, S.mm), decode(R.ry, S.mm)]];
    } else if (R.band) {
      road.edges = [1, -1].map((side) => {
        const n = road.cx.length, ex = new Float64Array(n), ey = new Float64Array(n);
        for (let i = 0; i < n; i++) {
          const a = Math.max(i - 1, 0), b = Math.min(i + 1, n - 1);
          const dx = road.cx[b] - road.cx[a], dy = road.cy[b] - road.cy[a];
          const h = Math.hypot(dx, dy) || 1;
          ex[i] = road.cx[i] - side * R.band * dy / h;
          ey[i] = road.cy[i] + side * R.band * dx / h;
        }
        return [ex, ey];
      });
    }
    const nRuns = ctrls[0].runs.length;
    const maxN = () => Math.max(...ctrls.map((c, ci) => run(ci, state.run).n));

    const sec = el("section", { id: "replay" });
    sec.append(el("h2", {}, "Replay"));
    const runSel = el("select", { id: "run" });
    for (let i = 0; i < nRuns; i++) runSel.append(el("option", { value: i }, `run ${ctrls[0].runs[i].run}`));
    const playBtn = el("button", { id: "play", type: "button" }, "Play");
    const slider = el("input", { id: "slider", type: "range", min: 0, max: 0, value: 0, step: 1 });
    const tLabel = el("span", { id: "time" }, "");
    const speedSel = el("select", { id: "speed" });
    const duration = (ctrls[0].runs[0].n - 1) * D.dt;
    const speeds = [0.5, 1, 2, 5, 10, 20, 50];
    let best = speeds.find((s) => duration / s <= 40) || 50;
    for (const s of speeds) speedSel.append(el("option", { value: s }, `${s}x`));
    speedSel.value = String(best);
    state.speed = best;
    const follow = el("input", { id: "follow", type: "checkbox" });
    const fitBtn = el("button", { type: "button" }, "Fit road");
    const legend = el("div", { class: "legend" });
    ctrls.forEach((c) => {
      const i = el("i"); i.style.background = c.color;
      legend.append(el("span", {}, i, c.label));
    });
    legend.append(el("span", { class: "note" },
      "box: vehicle footprint (wheelbase long, illustrative width)" +
      (ctrls.some((c) => c.runs[0].tx) ? "; ring: look-ahead point" : "") +
      (ctrls.some((c) => c.kind === "utpp" && c.runs[0].sig) ? "; dots: the 7 sigma points' look-ahead targets (UTPP)" : "") +
      (ctrls.some((c) => c.runs[0].ox) ? "; cross: the pose the controller saw (measurement model)" : "") +
      (R.lx ? "; grey lines: lane edges" : R.band ? `; dashed: +-${R.band} m band of the lane metric` : "")));
    sec.append(el("div", { class: "controls" }, runSel, playBtn, slider, tLabel,
      el("label", {}, "speed ", speedSel), el("label", {}, follow, " follow vehicle"), fitBtn));
    sec.append(legend);
    const view = el("canvas", { id: "view" });
    sec.append(view);
    const steerPlot = el("canvas", { class: "plot", id: "steer-plot" });
    const latPlot = el("canvas", { class: "plot", id: "lateral-plot" });
    sec.append(el("h2", {}, "Steering angle [deg] and lateral offset [m] of the run"));
    sec.append(steerPlot, latPlot);
    main.append(sec);

    // view transform
    const cam = { x: 0, y: 0, scale: 1 };
    function size(c) {
      const r = c.getBoundingClientRect(), k = window.devicePixelRatio || 1;
      const w = Math.max(1, Math.round(r.width * k)), h = Math.max(1, Math.round(r.height * k));
      if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
      return k;
    }
    function fit() {
      size(view);
      let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
      const pts = [[road.cx, road.cy]];
      ctrls.forEach((c, ci) => { const r = run(ci, state.run); pts.push([r.x, r.y]); });
      for (const [xs, ys] of pts) for (let i = 0; i < xs.length; i++) {
        x0 = Math.min(x0, xs[i]); x1 = Math.max(x1, xs[i]); y0 = Math.min(y0, ys[i]); y1 = Math.max(y1, ys[i]);
      }
      cam.x = (x0 + x1) / 2; cam.y = (y0 + y1) / 2;
      cam.scale = 0.92 * Math.min(view.width / Math.max(x1 - x0, 1e-3), view.height / Math.max(y1 - y0, 1e-3));
    }
    const sx = (x) => view.width / 2 + (x - cam.x) * cam.scale;
    const sy = (y) => view.height / 2 - (y - cam.y) * cam.scale;

    function polyline(g, xs, ys, n) {
      g.beginPath();
      for (let i = 0; i < n; i++) { const X = sx(xs[i]), Y = sy(ys[i]); if (i) g.lineTo(X, Y); else g.moveTo(X, Y); }
      if (R.closed && xs === road.cx) g.closePath();
      g.stroke();
    }

    function drawView(step) {
      const k = size(view), g = view.getContext("2d");
      if (state.follow) { const r = run(0, state.run); const j = Math.min(step, r.n - 1); cam.x = r.x[j]; cam.y = r.y[j]; }
      g.fillStyle = "#fff"; g.fillRect(0, 0, view.width, view.height);
      g.lineJoin = "round";
      if (road.edges) {
        g.strokeStyle = "#9a9a9a"; g.lineWidth = 1.5 * k;
        g.setLineDash(R.lx ? [] : [6 * k, 5 * k]);
        for (const [ex, ey] of road.edges) polyline(g, ex, ey, ex.length);
      }
      g.setLineDash([10 * k, 6 * k]); g.strokeStyle = "#555"; g.lineWidth = 1.5 * k;
      polyline(g, road.cx, road.cy, road.cx.length);
      g.setLineDash([]);
      ctrls.forEach((c, ci) => {
        const r = run(ci, state.run);
        const j = Math.min(step, r.n - 1);
        g.strokeStyle = c.color; g.globalAlpha = 0.22; g.lineWidth = 1.5 * k;
        polyline(g, r.x, r.y, r.n);
        g.globalAlpha = 1; g.lineWidth = 2.2 * k;
        polyline(g, r.x, r.y, j + 1);
        // footprint: rear overhang 0.25 L, front 0.25 L past the front axle, width 0.7 L
        const L = c.wheelbase, ch = Math.cos(r.yaw[j]), sh = Math.sin(r.yaw[j]);
        const box = [[-0.25 * L, -0.35 * L], [1.25 * L, -0.35 * L], [1.25 * L, 0.35 * L], [-0.25 * L, 0.35 * L]];
        g.beginPath();
        box.forEach(([u, v], i) => {
          const X = sx(r.x[j] + ch * u - sh * v), Y = sy(r.y[j] + sh * u + ch * v);
          if (i) g.lineTo(X, Y); else g.moveTo(X, Y);
        });
        g.closePath(); g.globalAlpha = 0.25; g.fillStyle = c.color; g.fill(); g.globalAlpha = 1; g.stroke();
        // front wheel at the steering angle
        const fx = r.x[j] + ch * L, fy = r.y[j] + sh * L, a = r.yaw[j] + r.steer[j], w = 0.2 * L;
        g.beginPath();
        g.moveTo(sx(fx - w * Math.cos(a)), sy(fy - w * Math.sin(a)));
        g.lineTo(sx(fx + w * Math.cos(a)), sy(fy + w * Math.sin(a)));
        g.lineWidth = 3.5 * k; g.stroke(); g.lineWidth = 2.2 * k;
        // the pose the controller saw (measurement model): a cross, the look-ahead from it
        const ax = r.ox ? r.ox[j] : r.x[j], ay = r.oy ? r.oy[j] : r.y[j];
        if (r.ox) {
          const X = sx(ax), Y = sy(ay), h = 5 * k;
          g.beginPath(); g.moveTo(X - h, Y - h); g.lineTo(X + h, Y + h);
          g.moveTo(X - h, Y + h); g.lineTo(X + h, Y - h); g.lineWidth = 1.5 * k; g.stroke();
        }
        if (r.tx) {
          const X = sx(r.tx[j]), Y = sy(r.ty[j]);
          g.beginPath(); g.moveTo(sx(ax), sy(ay)); g.lineTo(X, Y);
          g.setLineDash([3 * k, 3 * k]); g.lineWidth = 1 * k; g.stroke(); g.setLineDash([]);
          g.beginPath(); g.arc(X, Y, 5 * k, 0, 2 * Math.PI); g.lineWidth = 2 * k; g.stroke();
          if (r.sig) {
            g.fillStyle = c.color;
            g.beginPath(); g.arc(X, Y, 2.2 * k, 0, 2 * Math.PI); g.fill();
            for (let p = 0; p < 6; p++) {
              const ox = r.sig[2 * p] ? r.sig[2 * p][j] : 0, oy = r.sig[2 * p + 1] ? r.sig[2 * p + 1][j] : 0;
              g.beginPath(); g.arc(sx(r.tx[j] + ox), sy(r.ty[j] + oy), 2.2 * k, 0, 2 * Math.PI); g.fill();
            }
          }
        }
      });
      g.fillStyle = "#222"; g.font = `${12 * k}px system-ui, sans-serif`;
      g.fillText(`t = ${(step * D.dt).toFixed(1)} s`, 10 * k, 18 * k);
      const bar = 10 ** Math.floor(Math.log10(120 * k / cam.scale));
      g.fillRect(10 * k, view.height - 14 * k, bar * cam.scale, 3 * k);
      g.fillText(`${bar} m`, 14 * k + bar * cam.scale, view.height - 10 * k);
    }

    function drawPlot(canvas, key, factor, step) {
      const k = size(canvas), g = canvas.getContext("2d");
      const W = canvas.width, H = canvas.height, left = 52 * k, right = 10 * k, top = 8 * k, bottom = 20 * k;
      g.fillStyle = "#fff"; g.fillRect(0, 0, W, H);
      let lo = Infinity, hi = -Infinity, n = 1;
      const series = ctrls.map((c, ci) => run(ci, state.run));
      for (const r of series) { n = Math.max(n, r.n); for (let i = 0; i < r.n; i++) { lo = Math.min(lo, r[key][i] * factor); hi = Math.max(hi, r[key][i] * factor); } }
      if (!(hi > lo)) { lo -= 1; hi += 1; }
      const px = (i) => left + (W - left - right) * i / Math.max(n - 1, 1);
      const py = (v) => top + (H - top - bottom) * (hi - v) / (hi - lo);
      g.strokeStyle = "#ccc"; g.lineWidth = 1 * k; g.beginPath(); g.moveTo(left, py(0)); g.lineTo(W - right, py(0)); g.stroke();
      g.fillStyle = "#444"; g.font = `${11 * k}px system-ui, sans-serif`;
      g.fillText(hi.toPrecision(3), 4 * k, top + 10 * k); g.fillText(lo.toPrecision(3), 4 * k, H - bottom);
      g.fillText(key === "steer" ? "steer [deg]" : "lateral [m]", left + 6 * k, top + 10 * k);
      g.fillText(`${((n - 1) * D.dt).toFixed(0)} s`, W - right - 30 * k, H - 5 * k);
      g.fillText("0 s", left, H - 5 * k);
      series.forEach((r, ci) => {
        g.strokeStyle = ctrls[ci].color; g.lineWidth = 1.2 * k; g.beginPath();
        for (let i = 0; i < r.n; i++) { const X = px(i), Y = py(r[key][i] * factor); if (i) g.lineTo(X, Y); else g.moveTo(X, Y); }
        g.stroke();
      });
      g.strokeStyle = "#000"; g.lineWidth = 1.5 * k; g.beginPath(); g.moveTo(px(step), top); g.lineTo(px(step), H - bottom); g.stroke();
      canvas.onclick = (e) => {
        const rect = canvas.getBoundingClientRect();
        const i = Math.round(((e.clientX - rect.left) * k - left) / (W - left - right) * (n - 1));
        seek(Math.min(Math.max(i, 0), n - 1));
      };
    }

    function draw() {
      const step = Math.floor(state.pos);
      slider.value = String(step);
      tLabel.textContent = `t = ${(step * D.dt).toFixed(1)} s / ${((maxN() - 1) * D.dt).toFixed(1)} s`;
      drawView(step);
      drawPlot(steerPlot, "steer", DEG, step);
      drawPlot(latPlot, "lat", 1, step);
      api.frames++;
    }
    function seek(step) { state.pos = step; draw(); }
    function selectRun(i) {
      state.run = i; runSel.value = String(i);
      slider.max = String(maxN() - 1);
      state.pos = Math.min(state.pos, maxN() - 1);
      draw();
    }
    let last = null;
    // the next frame: at the display's refresh, or after 50 ms where the page is not
    // rendered (a hidden or headless page gets no animation frames)
    function schedule() {
      let done = false;
      const f = () => { if (!done) { done = true; tick(performance.now()); } };
      requestAnimationFrame(f);
      setTimeout(f, 50);
    }
    function tick(now) {
      if (!state.playing) return;
      if (last !== null) state.pos = Math.min(state.pos + (now - last) / 1000 * state.speed / D.dt, maxN() - 1);
      last = now;
      draw();
      if (state.pos >= maxN() - 1) { pause(); return; }
      schedule();
    }
    function play() {
      if (state.playing) return;
      if (state.pos >= maxN() - 1) state.pos = 0;
      state.playing = true; last = null; playBtn.textContent = "Pause";
      schedule();
    }
    function pause() { state.playing = false; playBtn.textContent = "Play"; }
    playBtn.addEventListener("click", () => (state.playing ? pause() : play()));
    slider.addEventListener("input", () => { pause(); seek(Number(slider.value)); });
    runSel.addEventListener("change", () => selectRun(Number(runSel.value)));
    speedSel.addEventListener("change", () => { state.speed = Number(speedSel.value); });
    follow.addEventListener("change", () => {
      state.follow = follow.checked;
      if (state.follow) cam.scale = Math.max(cam.scale, view.width / (30 * ctrls[0].wheelbase));
      else fit();
      draw();
    });
    fitBtn.addEventListener("click", () => { follow.checked = state.follow = false; fit(); draw(); });
    let drag = null;
    view.addEventListener("mousedown", (e) => { drag = [e.clientX, e.clientY]; view.style.cursor = "grabbing"; });
    window.addEventListener("mouseup", () => { drag = null; view.style.cursor = "grab"; });
    window.addEventListener("mousemove", (e) => {
      if (!drag) return;
      const k = window.devicePixelRatio || 1;
      cam.x -= (e.clientX - drag[0]) * k / cam.scale; cam.y += (e.clientY - drag[1]) * k / cam.scale;
      drag = [e.clientX, e.clientY];
      if (!state.playing) draw();
    });
    view.addEventListener("wheel", (e) => {
      e.preventDefault();
      const k = window.devicePixelRatio || 1, rect = view.getBoundingClientRect();
      const mx = (e.clientX - rect.left) * k, my = (e.clientY - rect.top) * k;
      const wx = cam.x + (mx - view.width / 2) / cam.scale, wy = cam.y - (my - view.height / 2) / cam.scale;
      cam.scale *= Math.exp(-e.deltaY * 0.0015);
      cam.x = wx - (mx - view.width / 2) / cam.scale; cam.y = wy + (my - view.height / 2) / cam.scale;
      if (!state.playing) draw();
    }, { passive: false });
    window.addEventListener("resize", () => { if (!state.playing) draw(); });
    const sample = (ci, ri, key, j) => run(ci, ri)[key][j];  // a decoded value, for tests
    Object.assign(api, { play, pause, seek, selectRun, sample });
    Object.defineProperties(api, {  // live values (Object.assign would copy them once)
      step: { get: () => Math.floor(state.pos) },
      playing: { get: () => state.playing },
      run: { get: () => state.run },
    });
    fit();
    selectRun(0);
    return { selectRun, runs: ctrls[0].runs.map((r) => r.run) };
  }

  // --- per-run metrics ------------------------------------------------------------------
  function perRunTable(replay) {
    const labels = Object.keys(D.perrun);
    if (!labels.length) return;
    const cols = ["rms_lateral", "max_lateral", "rms_steer", "time_outside_lane"];
    const sec = el("section", { id: "runs" });
    sec.append(el("h2", {}, "Per-run metrics"));
    const all = D.perrun[labels[0]].run.length;
    sec.append(el("p", { class: "note" }, replay
      ? "Click a run to replay it" + (replay.runs.length < all
        ? ` (this page replays ${replay.runs.length} of the ${all} runs; utpp report --runs ` +
          "chooses them)." : ".")
      : ""));
    const columns = [{ name: "run" }];
    for (const l of labels) for (const m of cols) {
      columns.push({ name: `${l}: ${metricName(m)}`, show: ((mm) => (v) => fmt(v, mm))(m) });
    }
    const runs = D.perrun[labels[0]].run;
    const rows = runs.map((run, i) => [run, ...labels.flatMap((l) => cols.map((m) => D.perrun[l][m][i]))]);
    const wrap = el("div", { class: "scroll" });
    wrap.append(sortableTable(columns, rows, replay ? (row, tr, body) => {
      const i = replay.runs.indexOf(row[0]);
      if (i < 0) return;
      body.querySelectorAll("tr").forEach((t) => t.classList.remove("selected"));
      tr.classList.add("selected");
      replay.selectRun(i);
    } : null));
    sec.append(wrap);
    main.append(sec);
  }

  // --- sweep heat map -------------------------------------------------------------------
  function sweepSection() {
    const W = D.sweep;
    const sec = el("section", { id: "sweep" });
    sec.append(el("h2", {}, "Sweep"));
    const keys = W.keys, shape = W.shape, ctrls = W.controllers;
    const cols = shape[shape.length - 1];
    const rowsN = shape.slice(0, -1).reduce((a, b) => a * b, 1);
    const cellBy = new Map(W.cells.map((c) => [c.cell, c]));
    const qty = el("select", { id: "quantity" });
    const metricsList = Object.keys(D.metrics);
    for (const m of metricsList) {
      for (let c = 1; c < ctrls.length; c++) {
        if (m !== "settled") qty.append(el("option", { value: `difference|${ctrls[c]}|${m}` }, `${ctrls[c]} - ${ctrls[0]}: ${metricName(m)}`));
      }
      for (const c of ctrls) qty.append(el("option", { value: `${m === "settled" ? "proportion" : "mean"}|${c}|${m}` }, `${c}: ${metricName(m)}`));
    }
    qty.value = ctrls.length > 1 ? `difference|${ctrls[1]}|rms_lateral` : `mean|${ctrls[0]}|rms_lateral`;
    sec.append(el("div", { class: "controls" }, el("label", {}, "quantity ", qty)));
    sec.append(el("p", { class: "note" },
      "Rows: " + (keys.length > 1 ? keys.slice(0, -1).join(" x ") : "-") + "; columns: " + keys[keys.length - 1] +
      ". Differences on a blue-white-red scale centred at 0, bold with * where the 95% interval excludes 0. " +
      "Click a cell for all its metrics."));
    const heat = el("table", { class: "heat", id: "heatmap" });
    const detail = el("div", { id: "cell-detail" });
    sec.append(heat, detail);
    main.append(sec);
    function label(i) {
      const idx = []; let r = i;
      for (let k = shape.length - 1; k >= 0; k--) { idx.unshift(r % shape[k]); r = Math.floor(r / shape[k]); }
      return idx;
    }
    function value(cell, q) {
      const [kind, c, m] = q.split("|");
      return cell ? cell.rows.find((r) => r[0] === kind && r[1] === c && r[3] === m) : undefined;
    }
    function color(v, lo, hi, diverging) {
      if (v === null || !isFinite(v)) return "#eee";
      if (diverging) {
        const a = Math.max(Math.abs(lo), Math.abs(hi)) || 1, t = Math.max(-1, Math.min(1, v / a));
        const c = (x) => Math.round(255 - 200 * Math.abs(x));
        return t > 0 ? `rgb(255,${c(t)},${c(t)})` : `rgb(${c(t)},${c(t)},255)`;
      }
      const t = hi > lo ? (v - lo) / (hi - lo) : 0.5;
      return `rgb(${Math.round(255 - 180 * t)},${Math.round(255 - 120 * t)},255)`;
    }
    function showCell(i, td) {
      heat.querySelectorAll("td.active").forEach((t) => t.classList.remove("active"));
      if (td) td.classList.add("active");
      const cell = cellBy.get(i);
      detail.replaceChildren();
      if (!cell) return;
      detail.append(el("h2", {}, `Cell ${i}: ` + keys.map((k, j) => `${k} = ${cell.values[j]}`).join(", ")));
      summaryTables(cell.rows, detail);
    }
    function render() {
      const q = qty.value, diverging = q.startsWith("difference");
      const m = q.split("|")[2];
      const vals = W.cells.map((c) => { const r = value(c, q); return r ? r[5] : null; }).filter((v) => v !== null);
      const lo = Math.min(...vals), hi = Math.max(...vals);
      heat.replaceChildren();
      const head = el("tr", {}, el("th", { class: "text" }, keys.length > 1 ? keys.slice(0, -1).join(", ") + " \\ " + keys[keys.length - 1] : keys[0]));
      for (let j = 0; j < cols; j++) head.append(el("th", {}, W.values[keys.length - 1][j]));
      heat.append(head);
      for (let r = 0; r < rowsN; r++) {
        const tr = el("tr");
        const idx = label(r * cols);
        tr.append(el("th", { class: "text" }, keys.length > 1 ? idx.slice(0, -1).map((v, k) => W.values[k][v]).join(", ") : ""));
        for (let j = 0; j < cols; j++) {
          const i = r * cols + j, row = value(cellBy.get(i), q);
          const v = row ? row[5] : null;
          const sig = row && row[8] === "yes";
          const td = el("td", { class: "cell" + (sig ? " sig" : ""), "data-cell": i },
            row ? fmt(v, m, diverging) + (sig ? " *" : "") : "-");
          td.style.background = color(v, lo, hi, diverging);
          td.addEventListener("click", () => showCell(i, td));
          tr.append(td);
        }
        heat.append(tr);
      }
    }
    qty.addEventListener("change", render);
    render();
  }

  let replay = null;
  if (D.controllers) replay = replaySection();
  if (D.summary && D.summary.length) {
    const sec = el("section", { id: "summary" });
    summaryTables(D.summary, sec);
    main.append(sec);
  }
  perRunTable(replay);
  if (D.sweep) sweepSection();
  api.ready = true;
})();
