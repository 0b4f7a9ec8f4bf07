/* xrlflight flight report: displays the explanations precomputed in Python (report-data).
 * The only computation here is the DRX of a segment, from the per-step MSX+ sets, by the rule
 * of xrlflight.explain.drx_detail; it is checked against the preset segments on load.
 * Every horizon the page carries is one record of the data (viewer/horizons.py): the opening
 * one in report-data, the others packed in horizons-gz; the selector swaps D's record. */
"use strict";
(function () {
  const D = JSON.parse(document.getElementById("report-data").textContent);
  const $ = (id) => document.getElementById(id);
  const N = D.steps.length;
  const A = D.action_names.length;
  const C = D.q_names.length;
  const DT = D.dt_s;
  const STEPS_PER_S = Math.max(1, Math.round(1 / DT));
  const COL = D.colours;
  const PLOT_CONFIG = { displaylogo: false, responsive: true,
    modeBarButtonsToRemove: ["lasso2d", "autoScale2d", "select2d"] };
  const FONT = { family: "system-ui, -apple-system, 'Segoe UI', Roboto, 'DejaVu Sans', sans-serif",
    size: 12, color: "#1a1a1a" };

  let P = null; // Plotly, once unpacked
  let cursor = Math.min(Math.max(D.initial_step | 0, 0), N - 1);
  let segment = null; // {a, b, first, end, label}
  let decisionDirty = false;
  let segmentDirty = false;
  // The horizons' records by key (viewer/horizons.py RECORD_KEYS); the packed ones once unpacked.
  const RECORD_KEYS = ["horizon", "steps", "segments", "verified", "verify_target", "n_contradicted",
    "n_comparisons", "notes"];
  const HZ = {};
  HZ[D.horizon.key] = Object.fromEntries(RECORD_KEYS.map((k) => [k, D[k]]));
  let chartError = "";
  const isStep = () => D.horizon.key === "step";

  // ---- formatting: ports of xrlflight.explain.sentences -----------------------------------
  function fmtSigned(x) {
    if (x === 0) return "0";
    const s = x > 0 ? "+" : "-";
    const a = Math.abs(x);
    if (a >= 100) return s + a.toFixed(0);
    if (a >= 1) return s + a.toFixed(1);
    if (a >= 1e-3) return s + String(Number(a.toPrecision(2)));
    return s + a.toExponential(1).replace(/e([+-])(\d)$/, "e$10$2");
  }
  function fmtTime(t) {
    const s = t.toFixed(2).replace(/0+$/, "").replace(/\.$/, "");
    return s === "" || s === "-0" ? "0" : s;
  }
  function fmtQ(x) { return Number(x.toPrecision(5)).toString(); }
  function fmtPct(x) { return (100 * x).toFixed(1) + " %"; }
  function el(tag, attrs, text) {
    const e = document.createElement(tag);
    if (attrs) for (const [k, v] of Object.entries(attrs)) {
      if (v === null || v === undefined) continue;
      if (k === "class") e.className = v; else e.setAttribute(k, v);
    }
    if (text !== undefined && text !== null) e.textContent = text;
    return e;
  }
  function swatch(colour) {
    const s = el("span", { class: "swatch" });
    s.style.background = colour;
    return s;
  }
  function names(idx) { return idx.map((i) => D.q_names[i]); }
  function setText(node, text) { node.textContent = text; }

  // ---- DRX: xrlflight.explain.drx_detail on the stored comparisons ------------------------
  function segmentSteps(a, b) {
    const duration = N * DT;
    const label = fmtG(a) + "-" + fmtG(b) + " s";
    if (!(Number.isFinite(a) && Number.isFinite(b))) throw new Error("give both ends of the segment in seconds");
    if (!(0 <= a && a < b)) throw new Error("segment " + label + ": need 0 <= start < end");
    if (b > duration + 1e-9) throw new Error("segment " + label + " ends after the flight (it lasts " + fmtG(duration) + " s)");
    const first = Math.max(0, Math.ceil(a / DT - 1e-6));
    const end = Math.min(N, Math.ceil(b / DT - 1e-6));
    if (end <= first) throw new Error("segment " + label + " holds no decision (decisions every " + fmtG(DT) + " s)");
    return [first, end];
  }
  function fmtG(x) { return String(Number(x.toPrecision(6))); }
  function drx(first, end) {
    const counts = new Array(C).fill(0);
    let nAlarms = 0, nEmpty = 0;
    for (let k = first; k < end; k++) {
      for (const c of D.steps[k].c) {
        // the alarm and the agent's uncertainty (c.u) state no reason: no count
        if (c.al || c.u) { if (c.al) nAlarms++; nEmpty++; continue; }
        if (!(c.pf === undefined ? c.pref : c.pf)) { nEmpty++; continue; }
        for (const i of c.p) counts[i]++;
      }
    }
    const nCmp = (end - first) * (A - 1);
    return { counts, shares: counts.map((x) => (nCmp ? x / nCmp : 0)), steps: end - first,
      n_comparisons: nCmp, n_alarms: nAlarms, n_empty: nEmpty };
  }

  // ---- the header ------------------------------------------------------------------------
  function renderHeader() {
    const ag = D.agent, ref = D.reference, opt = D.options;
    setText($("dt-hint"), fmtG(DT) + " s");
    $("page-title").textContent = "Why did the autopilot do that? " + ag.method + " agent on " + ref.name;
    const parts = [
      "agent: " + (ag.name || ag.path || "(in memory)") + " (" + ag.method + ", seed " + ag.seed + ", " + ag.episodes + " episodes)",
      ...(ag.aircraft ? ["aircraft: " + ag.aircraft] : []),
      "reference: " + ref.name + " (" + fmtG(ref.duration_s) + " s, " + ref.n_decisions + " decisions every " + fmtG(ref.dt_s) + " s)",
      "equal-reward alarm " + (opt.equal_reward_alarm ? "on (" + fmtG(100 * opt.alarm_rel_tol) + " %)" : "off") +
        ", MSX boundary rule " + (opt.boundary_rule ? "on (" + fmtG(100 * opt.boundary_tol) + " %)" : "off"),
      D.verified
        ? "verified values (" + (D.verify_target || "realised in this flight") + "): they contradict " + D.n_contradicted + " of " + D.n_comparisons + " explanations"
        : "realised values: not computed (--no-verify)",
    ];
    $("meta").textContent = parts.join(" · ");
    renderHorizonLine();
    const warnings = [];
    if (!ag.decomposed) warnings.push("This agent is not decomposed: it has one Q component, 'total', so its explanations show totals only, not which reward type drives a decision.");
    if (D.envelope && D.envelope.outside_envelope) warnings.push(D.envelope.text + " From there on the model, and so its explanations, no longer describe a real aircraft.");
    const mismatch = checkPresets();
    if (mismatch) warnings.push(mismatch);
    if (chartError) warnings.push(chartError);
    $("banner").textContent = warnings.join(" ");
    $("banner").hidden = !warnings.length;
  }
  function renderHorizonLine() {
    const h = D.horizon, line = $("horizon-line");
    line.textContent = "";
    const name = el("strong", { "data-testid": "horizon-name" }, h.name);
    let nU = 0, nR = 0;
    for (const st of D.steps) for (const c of st.c) { if (c.u) nU++; if (c.ur && c.ur.length) nR++; }
    const what = isStep()
      ? ": the action taken against taking each other action once, then the agent's policy (the thesis's comparison)."
      : ": the agent's plan against holding each other action for " + h.name + ", then the plan (its learned manoeuvre values).";
    const unc = h.uncertainty_total !== null && h.uncertainty_total !== undefined
      ? " Its uncertainty on a difference: ±" + fmtQ(h.uncertainty_total) + " (calibrated against simulation)." : "";
    const flagged = nU || nR
      ? " " + nU + " of " + D.n_comparisons + " comparisons lie within the agent's uncertainty (greyed: no reason stated), " +
        nR + " leave reward types unresolved (never named as reasons)." : "";
    line.append((D.horizons.length > 1 ? "" : "Comparison: "), name, what + unc + flagged);
    line.dataset.horizon = h.key;
    line.dataset.uncertain = String(nU);
    line.dataset.unresolved = String(nR);
    document.body.dataset.horizon = h.key;
  }
  function checkPresets() {
    for (const s of D.segments) {
      const r = drx(s.first_step, s.end_step);
      const ok = r.n_comparisons === s.n_comparisons && r.n_alarms === s.n_alarms && r.n_empty === s.n_empty &&
        D.q_names.every((name, i) => r.counts[i] === s.counts[name]);
      if (!ok) {
        document.body.dataset.drxMismatch = "1";
        return "Internal check failed: the page's DRX of segment " + s.label + " differs from the report's.";
      }
    }
    return null;
  }

  // ---- the time history --------------------------------------------------------------------
  // Everything drawn comes from the page data: D.panels (one row each), D.series_meta (the
  // lines, with their panel, colour and dash) and D.limits_meta (the limit lines, likewise).
  function rowDomains(rows) {
    const gap = 0.022, total = rows.reduce((s, r) => s + r.weight, 0);
    const free = 1 - gap * (rows.length - 1);
    let top = 1;
    return rows.map((r) => { const h = free * r.weight / total; const d = [Math.max(0, top - h), top]; top -= h + gap; return d; });
  }
  function timeHistory() {
    const S = D.series, t = S.t_s;
    const rows = D.panels.map((p) => ({ title: p.title, weight: p.weight }));
    const nPanels = rows.length;
    const uncertain = D.steps.some((s) => s.c.some((c) => c.u));
    const flags = D.verified || D.options.equal_reward_alarm || uncertain;
    if (flags) rows.push({ title: "flags", weight: 0.45 });
    const doms = rowDomains(rows);
    const ax = (i) => (i === 0 ? "y" : "y" + (i + 1));
    const line = (y, name, row, colour, dash, width, hover, unit, legend, group) => ({
      type: "scatter", mode: "lines", x: t, y, name, yaxis: ax(row), xaxis: "x", showlegend: !!legend,
      legendgroup: group || undefined,
      line: { color: colour, dash: dash || "solid", width: width || 1.6 },
      hovertemplate: hover ? name + ": %{y:.4g} " + unit + "<extra></extra>" : undefined,
      hoverinfo: hover ? undefined : "skip",
    });
    const flat = (v) => t.map(() => v);
    // A panel with a reference shows its lines in the legend; other signals are named by
    // their axis.
    const hasRef = new Set(D.series_meta.filter((m) => m.reference_of !== null).map((m) => m.panel));
    const traces = [];
    for (const m of D.series_meta) {
      const name = m.reward_type ? m.label + " (what " + m.reward_type + " rewards)" : m.label;
      traces.push(line(S[m.key], name, m.panel, m.colour, m.dash, m.width, true, m.unit, hasRef.has(m.panel)));
    }
    for (const lim of D.limits_meta) {
      traces.push(line(flat(lim.value), lim.legend || lim.label, lim.panel, lim.colour, lim.dash, lim.width,
        false, "", !!lim.legend, "limit " + lim.panel + " " + lim.label));
    }
    const flagRows = [];
    if (flags) {
      const tk = D.steps.map((s) => s.t);
      const strip = (name, colour, z) => ({ type: "heatmap", x: tk, y: [flagRows.length], z: [z], xaxis: "x", yaxis: ax(nPanels),
        zmin: 0, zmax: A - 1, colorscale: [[0, "rgba(255,255,255,0)"], [1, colour]], showscale: false,
        hovertemplate: name + ": %{z} of " + (A - 1) + "<extra></extra>", xgap: 0, name });
      if (D.options.equal_reward_alarm) { traces.push(strip("alarms", COL.alarm, D.steps.map((s) => s.c.filter((c) => c.al).length))); flagRows.push("alarms"); }
      if (uncertain) { traces.push(strip("uncertain", COL.uncertain || COL.alarm, D.steps.map((s) => s.c.filter((c) => c.u).length))); flagRows.push("uncertain"); }
      if (D.verified) { traces.push(strip("contradicted", COL.contradiction, D.steps.map((s) => s.c.filter((c) => c.x.length).length))); flagRows.push("contradicted"); }
    }
    const layout = {
      font: FONT, margin: { l: 88, r: 16, t: 34, b: 44 }, hovermode: "x unified", dragmode: "select",
      selectdirections: "h", showlegend: true,
      legend: { orientation: "h", x: 0, y: 1.0, yanchor: "bottom", font: { size: 11 } },
      xaxis: { title: { text: "time t [s]" }, range: [0, N * DT], anchor: ax(rows.length - 1),
        showspikes: false, zeroline: false, showgrid: true, gridcolor: "#eee" },
      plot_bgcolor: "#fff", paper_bgcolor: "#fff",
    };
    rows.forEach((r, i) => {
      layout["yaxis" + (i === 0 ? "" : i + 1)] = { domain: doms[i], title: { text: r.title, font: { size: 12 } },
        anchor: "x", zeroline: false, gridcolor: "#eee", fixedrange: true };
    });
    if (flags) Object.assign(layout["yaxis" + rows.length], { range: [flagRows.length - 0.5, -0.5],
      tickvals: flagRows.map((_, i) => i), ticktext: flagRows, showgrid: false, tickfont: { size: 10 }, title: { text: "" } });
    // shapes: 0 the selected segment, then the preset segments and the instants
    const shapes = [
      { type: "rect", xref: "x", yref: "paper", x0: 0, x1: 0, y0: 0, y1: 1, layer: "below",
        fillcolor: COL.selection, opacity: 0.35, line: { width: 0 }, visible: false },
    ];
    const annotations = [];
    D.segments.forEach((s, j) => {
      shapes.push({ type: "rect", xref: "x", yref: "paper", x0: s.t_start_s, x1: s.t_end_s, y0: 0, y1: 1,
        layer: "below", fillcolor: "#999", opacity: j % 2 === 0 ? 0.10 : 0.04, line: { width: 0 } });
      annotations.push({ xref: "x", yref: "paper", x: (s.t_start_s + s.t_end_s) / 2, y: 1.0, yanchor: "top",
        text: s.label, showarrow: false, font: { size: 11, color: "#555" } });
    });
    const seen = new Set();
    D.instants.forEach((m) => {
      if (seen.has(m.step)) return;
      seen.add(m.step);
      shapes.push({ type: "line", xref: "x", yref: "paper", x0: m.t_s, x1: m.t_s, y0: 0, y1: 1, layer: "above",
        line: { color: COL.instant, width: 2, dash: "dot" } });
      annotations.push({ xref: "x", yref: "paper", x: m.t_s, y: doms[nPanels - 1][1], yanchor: "top", xanchor: "right",
        text: fmtTime(m.t_s) + " s", showarrow: false, font: { size: 11, color: COL.instant }, bgcolor: "rgba(255,255,255,0.8)" });
    });
    layout.shapes = shapes;
    layout.annotations = annotations;
    return { traces, layout };
  }

  // The cursor is an HTML line over the chart (moving a Plotly shape redraws the whole figure).
  function xAxis() { const gd = $("ts-plot"); return gd._fullLayout && gd._fullLayout.xaxis; }
  function positionCursor() {
    const xa = xAxis(), line = $("ts-cursor");
    if (!xa || !line) return;
    const size = $("ts-plot")._fullLayout._size;
    const px = xa._offset + xa.l2p(D.steps[cursor].t);
    const inside = px >= xa._offset - 0.5 && px <= xa._offset + xa._length + 0.5;
    line.style.display = inside ? "block" : "none";
    line.style.left = px + "px";
    line.style.top = size.t + "px";
    line.style.height = size.h + "px";
  }
  function timeAtClientX(clientX) {
    const xa = xAxis();
    const rect = $("ts-plot").getBoundingClientRect();
    return xa.p2l(clientX - rect.left - xa._offset);
  }
  function initCursorDrag() {
    const line = $("ts-cursor");
    let dragging = false;
    line.addEventListener("pointerdown", (e) => {
      dragging = true;
      line.setPointerCapture(e.pointerId);
      line.classList.add("dragging");
      e.preventDefault();
      e.stopPropagation();
    });
    line.addEventListener("pointermove", (e) => { if (dragging) setCursor(stepOfTime(timeAtClientX(e.clientX))); });
    const stop = (e) => { if (!dragging) return; dragging = false; line.classList.remove("dragging");
      try { line.releasePointerCapture(e.pointerId); } catch (err) { /* already released */ } };
    line.addEventListener("pointerup", stop);
    line.addEventListener("pointercancel", stop);
  }

  function redrawTimeHistory() {
    if (!P) return;
    const { traces, layout } = timeHistory();
    const config = Object.assign({}, PLOT_CONFIG, { modeBarButtonsToRemove: ["lasso2d", "autoScale2d"] });
    P.react($("ts-plot"), traces, layout, config);
  }
  function initTimeHistory() {
    const gd = $("ts-plot");
    const { traces, layout } = timeHistory();
    const config = Object.assign({}, PLOT_CONFIG, { modeBarButtonsToRemove: ["lasso2d", "autoScale2d"] });
    P.newPlot(gd, traces, layout, config);
    gd.on("plotly_click", (ev) => {
      if (!ev || !ev.points || !ev.points.length) return;
      setCursor(stepOfTime(ev.points[0].x));
    });
    gd.on("plotly_selected", (ev) => {
      if (!ev || !ev.range || !ev.range.x) return;
      const [x0, x1] = ev.range.x;
      // Snap the ends to the decision grid so the segment can be typed back in.
      const a = Math.max(0, Math.round(Math.min(x0, x1) / DT) * DT);
      const b = Math.min(N * DT, Math.round(Math.max(x0, x1) / DT) * DT);
      P.relayout(gd, { selections: [] });
      selectSegment(roundT(a), roundT(b), "selected on the chart");
    });
    gd.on("plotly_afterplot", positionCursor);
    gd.on("plotly_relayout", positionCursor);
    window.addEventListener("resize", () => requestAnimationFrame(positionCursor));
    initCursorDrag();
    positionCursor();
  }
  function roundT(x) { return Number(x.toFixed(6)); }
  function stepOfTime(x) { return Math.min(N - 1, Math.max(0, Math.round(Number(x) / DT))); }

  // ---- the decision ------------------------------------------------------------------------
  const cards = [];
  function buildCards() {
    const box = $("comparisons");
    for (let a = 0; a < A; a++) {
      const card = el("div", { class: "card cmp", "data-testid": "comparison", "data-vs": String(a) });
      const h = el("h3");
      const title = el("span", { "data-testid": "cmp-title-" + a });
      const alarm = el("span", { class: "badge alarm", "data-testid": "alarm-" + a }, "equal-reward alarm");
      const check = el("span", { class: "badge", "data-testid": "verify-badge-" + a });
      const unsure = el("span", { class: "badge unsure", "data-testid": "uncertain-" + a }, "within the agent's uncertainty");
      h.append(title, alarm, unsure, check);
      const sentence = el("p", { class: "sentence", "data-testid": "sentence-" + a });
      const note = el("p", { class: "note", "data-testid": "uncertain-note-" + a });
      const plot = el("div", { class: "plot small", id: "rdx-plot-" + a });
      const table = el("table", { class: "numbers", "data-testid": "rdx-table-" + a });
      const sets = el("p");
      const plus = el("span", { class: "set", "data-testid": "msx-plus-" + a });
      const minus = el("span", { class: "set", "data-testid": "msx-minus-" + a });
      const unstated = el("span", { class: "muted", "data-testid": "msx-unstated-" + a }, " (neither is stated: the comparison lies within the agent's uncertainty)");
      sets.append("MSX+: ", plus, " · MSX−: ", minus, unstated);
      const verify = el("div", { class: "verify", "data-testid": "verify-" + a });
      card.append(h, sentence, note, plot, table, sets, verify);
      box.append(card);
      cards.push({ card, title, alarm, unsure, check, sentence, note, plot, table, plus, minus, unstated, verify, plotted: false });
    }
  }

  function stateLine(k) {
    const S = D.series;
    return D.series_meta.map((m) => m.label + " " + Number(Number(S[m.key][k]).toPrecision(4)) +
      (m.unit ? " " + m.unit : "")).join(", ");
  }

  function renderDecision() {
    const k = cursor, st = D.steps[k], g = st.g;
    setText($("cursor-time"), st.t.toFixed(2));
    $("cursor-time").dataset.t = String(st.t);
    setText($("cursor-step"), String(k));
    setText($("decision-time"), st.t.toFixed(2));
    const act = $("action-taken");
    setText(act, D.action_names[g]);
    act.dataset.action = String(g);
    setText($("state-line"), stateLine(k));
    const note = $("decision-note");
    if (st.f !== g) {
      note.textContent = "The flight took " + D.action_names[st.f] + " here (float32 argmax); the float64 totals favour " +
        D.action_names[g] + ": the two are tied to round-off.";
      note.hidden = false;
    } else note.hidden = true;
    const slider = $("cursor");
    if (Number(slider.value) !== k) slider.value = String(k);
    renderQTable(st);
    const byVs = new Map(st.c.map((c) => [c.vs, c]));
    for (let a = 0; a < A; a++) {
      const c = byVs.get(a), card = cards[a];
      if (!c) { card.card.hidden = true; continue; }
      card.card.hidden = false;
      renderComparison(card, st, c);
    }
    for (const b of document.querySelectorAll("#instant-buttons button")) b.classList.toggle("active", Number(b.dataset.step) === k);
  }

  function renderQTable(st) {
    const t = $("q-table");
    t.textContent = "";
    const head = el("tr");
    head.append(el("th", null, "action"));
    D.q_names.forEach((n, i) => { const th = el("th"); th.append(swatch(COL.types[i]), n); head.append(th); });
    if (C > 1) head.append(el("th", null, "total"));
    const thead = el("thead"); thead.append(head); t.append(thead);
    const body = el("tbody");
    for (let a = 0; a < A; a++) {
      const tr = el("tr", { class: a === st.g ? "taken" : null });
      const name = el("td");
      name.append(el("span", { class: "nowrap" }, isStep() || a === st.g ? D.action_names[a] : "hold " + D.action_names[a]));
      if (a === st.g) name.append(" ", el("span", { class: "nowrap" }, isStep() ? "(taken)" : "(the plan)"));
      tr.append(name);
      for (let c = 0; c < C; c++) tr.append(el("td", { "data-testid": "q-" + a + "-" + c, "data-value": String(st.q[a][c]), title: String(st.q[a][c]) }, fmtQ(st.q[a][c])));
      if (C > 1) tr.append(el("td", { "data-testid": "qtotal-" + a, "data-value": String(st.qt[a]) }, fmtQ(st.qt[a])));
      body.append(tr);
    }
    t.append(body);
  }

  // How an action is named at a decision: the action itself (one step), or the plan starting
  // with it and the manoeuvre of holding another for the horizon.
  function actionLabel(a, g) {
    const n = D.action_names[a];
    if (isStep()) return a === g ? n + " (taken)" : n;
    return a === g ? "plan (" + n + ")" : "hold " + n;
  }
  function renderComparison(card, st, c) {
    const g = st.g, a = c.vs;
    setText(card.title, isStep() ? D.action_names[g] + " vs " + D.action_names[a]
      : "plan (starting " + D.action_names[g] + ") vs holding " + D.action_names[a] + " for " + D.horizon.name);
    card.alarm.hidden = !c.al;
    card.unsure.hidden = !c.u;
    const ur = c.ur || [];
    card.card.classList.toggle("uncertain", !!c.u);
    card.card.dataset.uncertain = c.u ? "1" : "0";
    card.card.dataset.unresolved = ur.join(",");
    const notes = [];
    if (c.u) notes.push("The difference lies within the agent's own uncertainty" +
      (D.horizon.uncertainty_total !== null && D.horizon.uncertainty_total !== undefined ? " (±" + fmtQ(D.horizon.uncertainty_total) + ")" : "") +
      ": no reason is stated, and DRX counts nothing here.");
    if (ur.length) notes.push("Unresolved (their differences lie within the uncertainty, so they are never named as reasons): " + names(ur).join(", ") + ".");
    setText(card.note, notes.join(" "));
    card.note.hidden = !notes.length;
    setText(card.sentence, c.s);
    const t = card.table;
    t.textContent = "";
    const head = el("tr");
    head.append(el("th", null, "reward type"), el("th", null, D.verified ? "RDX: the agent believes" : "RDX"));
    if (D.verified) head.append(el("th", null, "simulation shows"));
    head.append(el("th", null, "role"));
    const thead = el("thead"); thead.append(head); t.append(thead);
    const body = el("tbody");
    for (let i = 0; i < C; i++) {
      const tr = el("tr", { class: ur.includes(i) ? "unresolved" : null, "data-testid": "rdx-row-" + a + "-" + i });
      const name = el("td"); name.append(swatch(COL.types[i]), D.q_names[i]);
      tr.append(name);
      tr.append(el("td", { "data-testid": "rdx-" + a + "-" + i, "data-value": String(c.rdx[i]), title: String(c.rdx[i]) }, fmtSigned(c.rdx[i])));
      if (D.verified) tr.append(el("td", { "data-testid": "rdx-real-" + a + "-" + i, "data-value": String(c.r[i]), title: String(c.r[i]) }, fmtSigned(c.r[i])));
      let role = c.p.includes(i) ? (c.ba === i ? "MSX+ (boundary rule)" : "MSX+") : (c.m.includes(i) ? "MSX−" : (ur.includes(i) ? "unresolved" : ""));
      tr.append(el("td", null, role));
      body.append(tr);
    }
    t.append(body);
    const foot = el("tfoot"), fr = el("tr");
    fr.append(el("td", null, "sum"), el("td", { "data-testid": "rdx-sum-" + a, "data-value": String(c.sum) }, fmtSigned(c.sum)));
    if (D.verified) fr.append(el("td", { "data-testid": "rdx-real-sum-" + a }, fmtSigned(c.r.reduce((s, x) => s + x, 0))));
    fr.append(el("td", null, ""));
    foot.append(fr); t.append(foot);
    setText(card.plus, c.p.length ? names(c.p).join(", ") : "none");
    setText(card.minus, c.m.length ? names(c.m).join(", ") : "none");
    card.unstated.hidden = !c.u;
    const v = card.verify;
    v.textContent = "";
    v.className = "verify";
    if (!D.verified) {
      card.check.hidden = true;
    } else {
      card.check.hidden = false;
      const realPlus = c.rp.length ? names(c.rp).join(", ") : "none";
      const samePlus = c.rp.length === c.p.length && c.rp.every((i) => c.p.includes(i));
      if (c.x) {
        card.check.className = "badge warn"; card.check.textContent = "contradicted by realised values";
        v.classList.add("warn");
        v.append(el("p", { "data-testid": "contradiction-" + c.vs }, "The realised values contradict this explanation: " + c.x + "."));
      } else {
        card.check.className = "badge ok"; card.check.textContent = "realised values agree";
        v.append(el("p", null, "The realised values support this explanation."));
      }
      v.append(el("p", null, "Realised MSX+: " + realPlus + (samePlus ? " (the same as predicted)." : " (differs from the predicted MSX+).")));
    }
    card.card.dataset.contradicted = D.verified && c.x ? "1" : "0";
  }

  function qBarsFigure(st) {
    const labels = D.action_names.map((n, a) => actionLabel(a, st.g));
    const traces = D.q_names.map((n, c) => ({ type: "bar", name: n, x: labels, y: st.q.map((r) => r[c]),
      marker: { color: COL.types[c] }, hovertemplate: n + ": %{y:.5g}<extra></extra>" }));
    if (C > 1) traces.push({ type: "scatter", mode: "markers", name: "total", x: labels, y: st.qt,
      marker: { symbol: "line-ew-open", size: 46, line: { width: 3, color: COL.total }, color: COL.total },
      hovertemplate: "total: %{y:.5g}<extra></extra>" });
    const layout = { font: FONT, margin: { l: 62, r: 8, t: 34, b: 46 }, barmode: "group", showlegend: true,
      legend: { orientation: "h", x: 0, y: 1.02, yanchor: "bottom", font: { size: 11 } },
      yaxis: { title: { text: "expected return Q [-]" }, zeroline: true, zerolinecolor: "#444", gridcolor: "#eee" },
      xaxis: { title: { text: isStep() ? "action: elevator increment Δδe" : "the plan, or holding Δδe for " + D.horizon.name },
        fixedrange: true }, hovermode: "closest" };
    layout.yaxis.fixedrange = true;
    return { traces, layout };
  }

  function rdxFigure(st, c) {
    const x = D.q_names;
    const lineW = x.map((_, i) => (c.p.includes(i) ? 3 : 0));
    const text = x.map((_, i) => (c.p.includes(i) ? "MSX+" : c.m.includes(i) ? "MSX−" : ""));
    const ur = c.ur || [];
    const opacity = x.map((_, i) => (c.u || ur.includes(i) ? 0.3 : 1));
    const traces = [{ type: "bar", name: D.verified ? "the agent believes (RDX)" : "predicted RDX", x, y: c.rdx,
      text: text.map((t, i) => (ur.includes(i) ? "unresolved" : t)), textposition: "outside",
      marker: { color: COL.types, opacity, line: { color: "#000", width: lineW } },
      hovertemplate: "%{x}: %{y:.4g} (predicted)<extra></extra>", cliponaxis: false }];
    if (D.verified) traces.push({ type: "bar", name: "simulation shows (realised RDX)", x, y: c.r,
      marker: { color: "#fff", line: { color: COL.types, width: 1.5 }, pattern: { shape: "/", fgcolor: COL.types, solidity: 0.45 } },
      hovertemplate: "%{x}: %{y:.4g} (realised)<extra></extra>" });
    const layout = { font: FONT, margin: { l: 62, r: 8, t: 34, b: 46 }, barmode: "group", showlegend: D.verified,
      legend: { orientation: "h", x: 0, y: 1.02, yanchor: "bottom", font: { size: 11 } },
      yaxis: { title: { text: "RDX ΔQ [-]" }, zeroline: true,
        zerolinecolor: "#444", gridcolor: "#eee", fixedrange: true, automargin: true },
      xaxis: { title: { text: "reward type" }, fixedrange: true }, hovermode: "closest" };
    return { traces, layout };
  }

  function drxFigure() {
    const groups = D.segments.map((s) => ({ label: s.label + " " + fmtG(s.t_start_s) + "–" + fmtG(s.t_end_s) + " s", r: drx(s.first_step, s.end_step) }));
    if (segment) groups.push({ label: "selected " + fmtG(segment.a) + "–" + fmtG(segment.b) + " s", r: segment.r });
    const traces = D.q_names.map((n, c) => ({ type: "bar", name: n, x: groups.map((g) => g.label), y: groups.map((g) => g.r.counts[c]),
      text: groups.map((g) => (g.r.counts[c] ? fmtPct(g.r.shares[c]) : "")), textposition: "outside", cliponaxis: false,
      textfont: { size: 10 }, customdata: groups.map((g) => fmtPct(g.r.shares[c])),
      marker: { color: COL.types[c] }, hovertemplate: n + ": %{y} comparisons (%{customdata})<extra></extra>" }));
    const layout = { font: FONT, margin: { l: 62, r: 8, t: 34, b: 46 }, barmode: "group", showlegend: true,
      legend: { orientation: "h", x: 0, y: 1.02, yanchor: "bottom", font: { size: 11 } },
      yaxis: { title: { text: "in MSX+ [comparisons]" }, gridcolor: "#eee", fixedrange: true, rangemode: "tozero" },
      xaxis: { title: { text: "segment" }, fixedrange: true }, hovermode: "closest" };
    return { traces, layout };
  }

  function drawDecisionCharts() {
    decisionDirty = false;
    if (!P) return;
    const st = D.steps[cursor];
    const q = qBarsFigure(st);
    P.react($("qbars-plot"), q.traces, q.layout, PLOT_CONFIG);
    const byVs = new Map(st.c.map((c) => [c.vs, c]));
    for (let a = 0; a < A; a++) {
      const c = byVs.get(a);
      if (!c) continue;
      const f = rdxFigure(st, c);
      P.react(cards[a].plot, f.traces, f.layout, PLOT_CONFIG);
    }
  }
  function drawSegmentCharts() {
    segmentDirty = false;
    if (!P) return;
    const upd = segment ? { "shapes[0].x0": segment.a, "shapes[0].x1": segment.b, "shapes[0].visible": true }
      : { "shapes[0].visible": false };
    P.relayout($("ts-plot"), upd);
    const d = drxFigure();
    P.react($("drx-plot"), d.traces, d.layout, PLOT_CONFIG);
  }
  function scheduleDecision() {
    positionCursor();
    if (decisionDirty) return;
    decisionDirty = true;
    requestAnimationFrame(drawDecisionCharts);
  }
  function scheduleSegment() {
    if (segmentDirty) return;
    segmentDirty = true;
    requestAnimationFrame(drawSegmentCharts);
  }

  function setCursor(k) {
    k = Math.min(N - 1, Math.max(0, k | 0));
    const moved = k !== cursor;
    cursor = k;
    renderDecision();
    if (moved) scheduleDecision();
    if (moved) moveTrackMarker();
  }

  // ---- the track (an environment that names one: a lander's path in the plane) -------------
  // Drawn above the time history: the whole path, and a marker where the cursor is.
  function initTrack() {
    if (!D.track) return;
    const T = D.track, S = D.series;
    const div = el("div", { id: "track-plot", class: "plot", "data-testid": "track" });
    const wrap = document.querySelector(".ts-wrap");
    wrap.parentNode.insertBefore(div, wrap);
    const traces = [
      { type: "scatter", mode: "lines", x: S[T.x], y: S[T.y], name: "track", hoverinfo: "skip",
        line: { color: "#555", width: 1.6 } },
      { type: "scatter", mode: "markers", x: [S[T.x][cursor]], y: [S[T.y][cursor]], name: "now",
        marker: { color: COL.instant, size: 11 }, hoverinfo: "skip" },
    ];
    const layout = { font: FONT, height: 320, margin: { l: 88, r: 16, t: 20, b: 44 }, showlegend: false,
      xaxis: { title: { text: T.x_title }, zeroline: true, gridcolor: "#eee" },
      yaxis: { title: { text: T.y_title }, zeroline: true, gridcolor: "#eee", scaleanchor: "x" },
      plot_bgcolor: "#fff", paper_bgcolor: "#fff" };
    P.newPlot(div, traces, layout, PLOT_CONFIG);
  }
  function moveTrackMarker() {
    const div = $("track-plot");
    if (!P || !D.track || !div) return;
    const S = D.series;
    P.restyle(div, { x: [[S[D.track.x][cursor]]], y: [[S[D.track.y][cursor]]] }, [1]);
  }

  // ---- segments ------------------------------------------------------------------------------
  function selectSegment(a, b, how) {
    const err = $("seg-error");
    let first, end;
    try { [first, end] = segmentSteps(a, b); }
    catch (e) { err.textContent = e.message; return false; }
    err.textContent = "";
    segment = { a, b, first, end, how, r: drx(first, end) };
    $("seg-start").value = String(a);
    $("seg-end").value = String(b);
    renderSegment();
    scheduleSegment();
    return true;
  }
  function renderSegment() {
    const s = segment, r = s.r;
    const range = $("drx-range");
    range.textContent = fmtG(s.a) + "–" + fmtG(s.b) + " s (decisions " + s.first + "–" + (s.end - 1) + ", " + s.how + ")";
    range.dataset.tStart = String(s.a);
    range.dataset.tEnd = String(s.b);
    const t = $("drx-table");
    t.textContent = "";
    const head = el("tr");
    head.append(el("th", null, "reward type"), el("th", null, "in MSX+ [count]"), el("th", null, "share"));
    const thead = el("thead"); thead.append(head); t.append(thead);
    const body = el("tbody");
    D.q_names.forEach((n, i) => {
      const tr = el("tr");
      const name = el("td"); name.append(swatch(COL.types[i]), n);
      tr.append(name, el("td", { "data-testid": "drx-count-" + i, "data-type": n }, String(r.counts[i])),
        el("td", { "data-testid": "drx-share-" + i }, fmtPct(r.shares[i])));
      body.append(tr);
    });
    t.append(body);
    const foot = el("tfoot");
    for (const [label, id, v] of [["decisions", "drx-steps", r.steps], ["comparisons", "drx-comparisons", r.n_comparisons],
      ["equal-reward alarms (no count)", "drx-alarms", r.n_alarms], ["comparisons adding no count", "drx-empty", r.n_empty]]) {
      const tr = el("tr");
      tr.append(el("td", null, label), el("td", { "data-testid": id }, String(v)), el("td", null, ""));
      foot.append(tr);
    }
    t.append(foot);
    let best = -1, bi = -1;
    r.counts.forEach((x, i) => { if (x > best) { best = x; bi = i; } });
    $("drx-sentence").textContent = best > 0
      ? "From " + fmtG(s.a) + " s to " + fmtG(s.b) + " s, " + D.q_names[bi] + " was most often among the deciding reasons (" +
        best + " of " + r.n_comparisons + " comparisons, " + fmtPct(r.shares[bi]) + ")."
      : "From " + fmtG(s.a) + " s to " + fmtG(s.b) + " s, no reward type decided a comparison (all near-ties or ties).";
    for (const b of document.querySelectorAll("#preset-buttons button"))
      b.classList.toggle("active", Number(b.dataset.a) === s.a && Number(b.dataset.b) === s.b);
  }

  // ---- controls ------------------------------------------------------------------------------
  function buildControls() {
    const slider = $("cursor");
    slider.max = String(N - 1);
    slider.value = String(cursor);
    slider.addEventListener("input", () => setCursor(Number(slider.value)));
    $("step-back").addEventListener("click", () => setCursor(cursor - 1));
    $("step-fwd").addEventListener("click", () => setCursor(cursor + 1));
    const ib = $("instant-buttons");
    if (D.instants.length) ib.append(el("span", { class: "muted" }, "explained in the thesis:"));
    D.instants.forEach((m) => {
      const b = el("button", { type: "button", "data-step": String(m.step), "data-testid": "instant-" + fmtTime(m.t_s) }, fmtTime(m.t_s) + " s");
      b.addEventListener("click", () => setCursor(m.step));
      ib.append(b);
    });
    const pb = $("preset-buttons");
    const presets = D.segments.map((s) => ({ label: s.label, a: s.t_start_s, b: s.t_end_s }));
    presets.push({ label: "whole flight", a: 0, b: roundT(N * DT) });
    presets.forEach((s) => {
      const b = el("button", { type: "button", "data-a": String(s.a), "data-b": String(s.b), "data-testid": "preset-" + s.label.replace(/\s+/g, "-") },
        s.label + (s.label === "whole flight" ? "" : " " + fmtG(s.a) + "–" + fmtG(s.b) + " s"));
      b.addEventListener("click", () => selectSegment(s.a, s.b, s.label === "whole flight" ? "the whole flight" : "preset segment " + s.label));
      pb.append(b);
    });
    const apply = () => selectSegment(Number($("seg-start").value === "" ? NaN : $("seg-start").value),
      Number($("seg-end").value === "" ? NaN : $("seg-end").value), "typed in");
    $("seg-apply").addEventListener("click", apply);
    for (const id of ["seg-start", "seg-end"]) $(id).addEventListener("keydown", (e) => { if (e.key === "Enter") apply(); });
    document.addEventListener("keydown", onKey);
  }
  function onKey(e) {
    const tg = e.target, tag = (tg && tg.tagName || "").toLowerCase();
    if ((tag === "input" && tg.type !== "range") || tag === "textarea" || tag === "select" || (tg && tg.isContentEditable)) return;
    if (e.altKey || e.ctrlKey || e.metaKey) return;
    let k = null;
    switch (e.key) {
      case "ArrowRight": k = cursor + (e.shiftKey ? STEPS_PER_S : 1); break;
      case "ArrowLeft": k = cursor - (e.shiftKey ? STEPS_PER_S : 1); break;
      case "PageDown": k = cursor + STEPS_PER_S; break;
      case "PageUp": k = cursor - STEPS_PER_S; break;
      case "Home": k = 0; break;
      case "End": k = N - 1; break;
      default: return;
    }
    e.preventDefault();
    setCursor(k);
  }

  function renderLegend() {
    const dl = $("legend");
    for (const item of D.legend) { dl.append(el("dt", null, item.term), el("dd", null, item.text)); }
    const key = $("colour-key");
    key.append(el("span", { class: "muted" }, "Colours, one per reward type everywhere (Okabe-Ito, colour-blind safe):"));
    D.q_names.forEach((n, i) => { const s = el("span"); s.append(swatch(COL.types[i]), n); key.append(s); });
    const inst = el("span"); inst.append(swatch(COL.instant), "instants the thesis explains (dotted)"); key.append(inst);
    const sel = el("span"); sel.append(swatch(COL.selection), "selected segment"); key.append(sel);
    if (D.verified) { const x = el("span"); x.append(swatch(COL.contradiction), "contradicted by realised values"); key.append(x); }
    if (Object.keys(HZ).length > 1 || D.horizons.length > 1) { const u = el("span"); u.append(swatch(COL.uncertain), "within the agent's uncertainty (flags strip)"); key.append(u); }
  }

  // ---- horizons ------------------------------------------------------------------------------
  function buildHorizonSelector() {
    const sel = $("horizon-select");
    $("horizon-pick").hidden = D.horizons.length < 2;
    if (D.horizons.length < 2) return;
    for (const h of D.horizons) {
      const o = el("option", { value: h.key }, h.key === "step" ? h.name + " (the thesis's)" : h.name);
      o.disabled = !HZ[h.key]; // until unpacked
      sel.append(o);
    }
    sel.value = D.horizon.key;
    sel.addEventListener("change", () => setHorizon(sel.value));
  }
  // Every panel follows: header, decision, cards, flags strip, DRX of the presets and the selection.
  function setHorizon(key) {
    const rec = HZ[key];
    if (!rec || key === D.horizon.key) return false;
    Object.assign(D, rec);
    $("horizon-select").value = key;
    renderHeader();
    renderDecision();
    scheduleDecision();
    if (segment) { segment.r = drx(segment.first, segment.end); renderSegment(); }
    redrawTimeHistory();
    scheduleSegment();
    return true;
  }
  async function loadHorizons() {
    const packed = document.getElementById("horizons-gz").textContent.trim();
    if (!packed) return;
    if (typeof DecompressionStream === "undefined") {
      $("horizon-select").title = "this browser cannot unpack the other horizons (it needs DecompressionStream)";
      return;
    }
    Object.assign(HZ, JSON.parse(await gunzipBase64(packed)));
    for (const o of $("horizon-select").options) o.disabled = !HZ[o.value];
    document.body.dataset.horizons = String(Object.keys(HZ).length);
  }
  window.xrlflightHorizon = (key) => setHorizon(String(key)); // for tests and the console

  // ---- start ----------------------------------------------------------------------------------
  async function gunzipBase64(b64) {
    const bin = atob(b64);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
    return new Response(stream).text();
  }
  async function loadPlotly() {
    if (window.Plotly) return window.Plotly;
    if (typeof DecompressionStream === "undefined") throw new Error("this browser cannot unpack the embedded chart library (it needs DecompressionStream: Chrome 80, Firefox 113, Safari 16.4 or newer)");
    const text = await gunzipBase64(document.getElementById("plotly-gz").textContent.trim());
    window.xrlflightTiming.unpacked = performance.now();
    (0, eval)(text); // defines window.Plotly
    return window.Plotly;
  }

  function start() {
    renderHeader();
    buildCards();
    buildControls();
    buildHorizonSelector();
    renderLegend();
    renderDecision();
    const presetIndex = D.segments.findIndex((s) => s.first_step <= cursor && cursor < s.end_step);
    if (presetIndex >= 0) { const s = D.segments[presetIndex]; selectSegment(s.t_start_s, s.t_end_s, "preset segment " + s.label); }
    else selectSegment(0, roundT(N * DT), "the whole flight");
    const timing = (window.xrlflightTiming = { start: performance.now() });
    const horizonsLoaded = loadHorizons().catch((err) => {
      console.error(err && err.stack ? err.stack : String(err));
      $("horizon-select").title = "the other horizons could not be unpacked: " + err.message;
    });
    loadPlotly().then((plotly) => {
      timing.plotly = performance.now();
      P = plotly;
      initTrack();
      initTimeHistory();
      timing.history = performance.now();
      drawDecisionCharts();
      drawSegmentCharts();
      timing.charts = performance.now();
      document.body.dataset.charts = "1";
    }).catch((err) => {
      console.error(err && err.stack ? err.stack : String(err));
      chartError = "The charts could not be drawn: " + err.message + ". The numbers and sentences below are complete.";
      renderHeader();
    }).finally(() => horizonsLoaded.then(() => { document.body.dataset.ready = "1"; }));
  }
  start();
})();
