// Findings on the operator page: beside the report, the chosen defect's enlarged image,
// the form for what was seen there (kind, severity, note, size) and the previous
// outage's finding at the same place; under it the wall map (tubes across, elevation up,
// the latest finding of each place coloured by severity) and, for a clicked place, its
// history side by side. Uses console.js's api(), el(), say() and state; nothing else.
"use strict";

window.findings = (() => {
  const KINDS = {
    crack: "crack", pitting: "pitting", erosion: "erosion", corrosion: "corrosion",
    deposit_or_scale: "deposit or scale", bulge_or_swelling: "bulge or swelling",
    weld_defect: "weld defect", no_defect_found: "no defect found", other: "other",
  };
  const SEVERITIES = {
    acceptable: "acceptable", monitor: "monitor",
    repair_next_outage: "repair at next outage", repair_now: "repair now",
  };
  const COLOURS = {
    acceptable: "#2e7d32", monitor: "#f9a825", repair_next_outage: "#ef6c00", repair_now: "#c62828",
  };
  const NOTE_MAX = 2000;
  const SVG = "http://www.w3.org/2000/svg";
  const CAPTURED = new Set(["captured", "no position"]);
  let shown = null; // { report, waypoint }
  // What is typed but not saved, by "run:waypoint": the page rebuilds the report when the
  // run list says so, and a rebuild must never eat an inspector's note.
  const drafts = new Map();
  let lastPlace = null; // the wall map's clicked place: shown again when the map is redrawn

  const q = (params) => new URLSearchParams(params).toString();
  const svg = (tag, attrs = {}) => {
    const node = document.createElementNS(SVG, tag);
    for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
    return node;
  };
  const elevation = (mm) => `EL ${(mm / 1000).toFixed(3)} m`;
  const place = (d) => (d.wall ? `${d.wall} · tube ${d.tube} · ${elevation(d.elevation_mm)}` : "place unknown");
  const findingWords = (f) => `${KINDS[f.kind]} · ${SEVERITIES[f.severity]}` +
    (f.measured_size_mm ? ` · ${f.measured_size_mm} mm` : "");
  const canWrite = () => typeof state !== "undefined" && state.role === "operator";

  function picture(url, className, words = "no image") {
    if (url) {
      const img = el("img", null, className);
      img.src = url;
      img.alt = "capture";
      return img;
    }
    return el("div", words, `${className} no-image`);
  }

  // --- the report's side: exports, the editor, the previous outage ---------------------

  function showFor(report, box) {
    const runId = report.run && report.run.run_id;
    if (!runId) return;
    const links = el("p", null, "exports");
    for (const [ext, words] of [["pdf", "Report PDF"], ["csv", "Report CSV"]]) {
      const a = el("a", words);
      a.href = `/api/v1/runs/${encodeURIComponent(runId)}/report.${ext}`;
      a.setAttribute("download", "");
      links.append(a, " ");
    }
    if (report.work_order || report.started_by) {
      links.append(el("span", `work order ${report.work_order || "—"} · run by ${report.started_by || "—"}`, "muted"));
    }
    box.append(links);
    const captured = (report.defects || []).filter((d) => CAPTURED.has(d.status));
    const same = shown && shown.report.run.run_id === runId;
    const keep = same ? shown.waypoint : null;
    const before = same && shown.editor ? shown.editor : null;
    shown = { report, waypoint: keep ?? (captured[0] ? captured[0].waypoint : null), editor: null };
    // The page rebuilds the report when the run list says so: the editor being typed in
    // stays the same element (focus, caret and text kept) unless its finding changed.
    const d = (report.defects || []).find((x) => x.waypoint === shown.waypoint);
    const etag = d && d.finding ? d.finding.etag : null;
    let editor = before && before.dataset.key === `${runId}:${shown.waypoint}:${etag}` ? before : null;
    const redraw = editor === null;
    if (redraw) {
      editor = el("div", null, "finding-editor");
      editor.id = "finding-editor";
    }
    box.append(editor);
    shown.editor = editor;
    // A row of the report table chooses its defect (rows follow report.defects).
    box.querySelectorAll(".report-table tbody tr").forEach((row, i) => {
      const d = (report.defects || [])[i];
      if (!d) return;
      row.classList.add("pickable");
      row.addEventListener("click", () => { shown.waypoint = d.waypoint; drawEditor(); });
    });
    if (redraw) drawEditor();
    else markPicked();
    showMap(report);
  }

  function drawEditor() {
    const editor = shown && shown.editor;
    if (!editor) return;
    const { report } = shown;
    const d = (report.defects || []).find((x) => x.waypoint === shown.waypoint);
    if (!d) {
      editor.replaceChildren(el("p", "No defect was captured on this run: nothing to record a finding on.", "muted"));
      return;
    }
    markPicked();
    const capture = d.capture || null;
    const key = `${report.run.run_id}:${d.waypoint}`;
    editor.dataset.key = `${key}:${d.finding ? d.finding.etag : null}`;
    const draft = drafts.get(key) || {};
    const head = el("h3", `Finding at #${d.waypoint + 1}: ${d.label}`);
    const where = el("p", `${place(d)} · ${d.status}` + (capture ? ` · ${capture.sharp ? "sharp" : "blurred"}` : ""), "muted");
    const image = picture(capture && capture.image_present ? capture.url : null, "enlarged",
      capture ? "no image (the capture has none)" : "no image");

    const form = el("form", null, "finding-form");
    const kind = select("kind", KINDS, draft.kind ?? (d.finding ? d.finding.kind : ""));
    const severity = select("severity", SEVERITIES, draft.severity ?? (d.finding ? d.finding.severity : ""));
    const note = el("textarea");
    note.name = "note";
    note.maxLength = NOTE_MAX;
    note.rows = 4;
    note.placeholder = "What was seen (plain text)";
    note.value = draft.note ?? (d.finding ? d.finding.note : "");
    const size = el("input");
    size.type = "number";
    size.name = "measured_size_mm";
    size.min = "0";
    size.step = "0.1";
    size.placeholder = "size, mm (optional)";
    size.value = draft.size ?? (d.finding && d.finding.measured_size_mm !== null ? d.finding.measured_size_mm : "");
    const save = el("button", d.finding ? "Save change" : "Save finding");
    save.type = "submit";
    const status = el("p", d.finding ? `by ${d.finding.updated_by}, ${when(d.finding.updated_at)}` : "no finding yet", "muted finding-status");
    form.append(label("Kind", kind), label("Severity", severity), label("Note", note), label("Size", size), save, status);
    if (!canWrite()) {
      form.querySelectorAll("select, textarea, input, button").forEach((c) => { c.disabled = true; });
      status.textContent = "Viewers read findings; an operator records them.";
    }
    const remember = () => drafts.set(key, { kind: kind.value, severity: severity.value, note: note.value, size: size.value });
    form.addEventListener("input", remember);
    form.addEventListener("change", remember);
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      saveFinding(d, { kind: kind.value, severity: severity.value, note: note.value,
        measured_size_mm: size.value === "" ? null : Number(size.value) }, status);
    });

    const previous = el("div", null, "previous");
    previous.append(el("h4", "Previous outage, same place"));
    if (d.previous_finding) {
      const p = d.previous_finding;
      previous.append(picture(p.capture_url, "thumb"), el("p", findingWords(p), `sev-${p.severity}`),
        el("p", `${when(p.inspected_at).slice(0, 10)} · by ${p.updated_by}`, "muted"));
      if (p.note) previous.append(el("p", p.note, "note"));
    } else {
      previous.append(el("p", "none recorded", "muted"));
    }
    const side = el("div", null, "finding-side");
    side.append(image, previous);
    editor.replaceChildren(head, where, side, form);
  }

  function markPicked() {
    document.querySelectorAll(".report-table tbody tr").forEach((row, i) => {
      row.classList.toggle("picked", (shown.report.defects[i] || {}).waypoint === shown.waypoint);
    });
  }

  function select(name, words, value) {
    const node = el("select");
    node.name = name;
    node.required = true;
    const blank = el("option", `choose ${name}`);
    blank.value = "";
    node.append(blank);
    for (const [code, text] of Object.entries(words)) {
      const option = el("option", text);
      option.value = code;
      node.append(option);
    }
    node.value = value;
    return node;
  }

  function label(text, control) {
    const node = el("label", text);
    node.append(control);
    return node;
  }

  async function saveFinding(d, body, status) {
    const runId = shown.report.run.run_id;
    const headers = { "Content-Type": "application/json" };
    if (d.finding) headers["If-Match"] = `"${d.finding.etag}"`;
    else headers["If-None-Match"] = "*";
    try {
      const saved = await api(`/api/v1/runs/${encodeURIComponent(runId)}/defects/${d.waypoint}/finding`,
        { method: "PUT", headers, body: JSON.stringify(body) });
      d.finding = saved;
      // The report may have been rebuilt meanwhile: its entry takes the new ETag too.
      const current = (shown.report.defects || []).find((x) => x.waypoint === d.waypoint);
      if (current) current.finding = saved;
      drafts.delete(`${runId}:${d.waypoint}`);
      status.textContent = `saved by ${saved.updated_by}, ${when(saved.updated_at)}`;
      say(`Finding saved: #${d.waypoint + 1}, ${findingWords(saved)}.`, false, "finding");
      drawEditor();
      showMap(shown.report);
    } catch (error) {
      status.textContent = error.message;
      say(`Finding not saved: ${error.message}`, true, "finding");
    }
  }

  // --- the wall map -------------------------------------------------------------------

  function mapSection() {
    let section = document.getElementById("findings-map");
    if (!section) {
      section = el("section");
      section.id = "findings-map";
      const report = document.getElementById("report");
      report.closest("section").after(section);
    }
    return section;
  }

  async function showMap(report) {
    const wall = ((report.defects || []).find((d) => d.wall) || {}).wall || (report.station || {}).wall;
    const section = mapSection();
    if (!wall) {
      section.replaceChildren();
      return;
    }
    let page;
    try {
      page = await api(`/api/v1/findings?${q({ wall, latest_per_place: "true", limit: "500" })}`);
    } catch (error) {
      section.replaceChildren(el("p", `Wall map not available: ${error.message}`, "error"));
      return;
    }
    const title = el("h2", `Wall map: ${wall} (latest finding at each place)`);
    const history = el("div", "Click a mark to see that place's findings across outages.", "place-history muted");
    history.id = "place-history";
    section.replaceChildren(title, drawMap(wall, page.findings, report, history), legend(), history);
    if (lastPlace && lastPlace.wall === wall) showPlace(lastPlace, history);
  }

  function drawMap(wall, found, report, history) {
    const W = 410, H = 300, L = 46, B = 26, T = 8, R = 8;
    const tubes = found.map((f) => f.tube).concat((report.defects || []).filter((d) => d.wall === wall).map((d) => d.tube));
    const els = found.map((f) => f.elevation_mm).concat((report.defects || []).filter((d) => d.wall === wall).map((d) => d.elevation_mm));
    const t0 = Math.min(...tubes) - 3, t1 = Math.max(...tubes) + 3;
    const e0 = Math.min(...els) - 300, e1 = Math.max(...els) + 300;
    const x = (tube) => L + ((tube - t0) / (t1 - t0)) * (W - L - R);
    const y = (mm) => T + (1 - (mm - e0) / (e1 - e0)) * (H - T - B);
    const map = svg("svg", { viewBox: `0 0 ${W} ${H}`, width: W, height: H, class: "wall-map", role: "img",
      "aria-label": `wall map of the ${wall} wall` });
    map.append(svg("rect", { x: L, y: T, width: W - L - R, height: H - T - B, class: "wall" }));
    const step = Math.max(1, Math.ceil((t1 - t0) / 8));
    for (let t = Math.ceil(t0); t <= t1; t += step) { // tube axes and their numbers
      map.append(svg("line", { x1: x(t), x2: x(t), y1: T, y2: H - B, class: "tube" }));
      const text = svg("text", { x: x(t), y: H - B + 14, class: "tick", "text-anchor": "middle" });
      text.textContent = String(t);
      map.append(text);
    }
    for (let k = 0; k <= 4; k += 1) {
      const mm = e0 + ((e1 - e0) * k) / 4;
      const text = svg("text", { x: L - 4, y: y(mm) + 3, class: "tick", "text-anchor": "end" });
      text.textContent = (mm / 1000).toFixed(2);
      map.append(text);
    }
    const axis = svg("text", { x: 4, y: H - 4, class: "tick" });
    axis.textContent = "EL, m";
    const across = svg("text", { x: W - R, y: H - 2, class: "tick", "text-anchor": "end" });
    across.textContent = "tube";
    map.append(axis, across);
    for (const d of (report.defects || []).filter((dd) => dd.wall === wall)) { // this run's places
      map.append(svg("rect", { x: x(d.tube) - 5, y: y(d.elevation_mm) - 5, width: 10, height: 10, class: "this-run" }));
    }
    for (const f of found) {
      const mark = svg("circle", { cx: x(f.tube), cy: y(f.elevation_mm), r: 5.5, fill: COLOURS[f.severity],
        class: "finding-mark", "data-severity": f.severity, "data-tube": f.tube, "data-elevation-mm": f.elevation_mm,
        tabindex: 0 });
      const tip = svg("title");
      tip.textContent = `tube ${f.tube} · ${elevation(f.elevation_mm)} · ${findingWords(f)} · ${when(f.inspected_at).slice(0, 10)}`;
      mark.append(tip);
      mark.addEventListener("click", () => showPlace(f, history));
      map.append(mark);
    }
    return map;
  }

  function legend() {
    const box = el("div", null, "legend");
    for (const [code, words] of Object.entries(SEVERITIES)) {
      const item = el("span", null, "legend-item");
      const swatch = el("span", null, `swatch sev-bg-${code}`);
      item.append(swatch, words);
      box.append(item);
    }
    const here = el("span", null, "legend-item");
    here.append(el("span", null, "swatch this-run"), "this run's defects");
    box.append(here);
    return box;
  }

  async function showPlace(f, history) {
    lastPlace = f;
    const params = { wall: f.wall, tube_min: f.tube, tube_max: f.tube, limit: "50",
      elevation_min_mm: f.elevation_mm - 100, elevation_max_mm: f.elevation_mm + 100 };
    try {
      const page = await api(`/api/v1/findings?${q(params)}`);
      const cards = el("div", null, "trend");
      for (const g of page.findings.slice().reverse()) { // oldest first: the trend reads left to right
        const card = el("figure", null, "trend-card");
        card.append(picture(g.capture_url, "thumb"), el("figcaption", `${when(g.inspected_at).slice(0, 10)}`));
        card.append(el("p", findingWords(g), `sev-${g.severity}`));
        if (g.note) card.append(el("p", g.note, "note"));
        cards.append(card);
      }
      history.className = "place-history";
      history.replaceChildren(el("h3", `tube ${f.tube} · ${elevation(f.elevation_mm)}: ${page.findings.length} finding(s)`), cards);
    } catch (error) {
      history.replaceChildren(el("p", error.message, "error"));
    }
  }

  return { showFor };
})();
