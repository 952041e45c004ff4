// The camera's pictures in the inspection report: a thumbnail per defect under the report
// table, and a click opens the picture large with the target marked and the tube numbers
// along its top and bottom edges. console.js calls Captures.gallery(report) once per
// report; everything else lives here. Images come from this origin (the login cookie).
"use strict";

const Captures = (() => {
  const SVG = "http://www.w3.org/2000/svg";

  function node(tag, text, className) {
    const n = document.createElement(tag);
    if (text !== undefined && text !== null) n.textContent = String(text);
    if (className) n.className = className;
    return n;
  }

  function svg(tag, attrs, text) {
    const n = document.createElementNS(SVG, tag);
    for (const [k, v] of Object.entries(attrs)) n.setAttribute(k, String(v));
    if (text !== undefined) n.textContent = String(text);
    return n;
  }

  function num(value, digits) {
    return typeof value === "number" && Number.isFinite(value) ? value.toFixed(digits) : "—";
  }

  // Why a defect shows no picture, in words (the report never points at a missing file
  // without saying so).
  function absence(capture) {
    if (!capture) return "no picture (the camera took none here)";
    if (capture.image_present) return "";
    return capture.image_note || "no picture";
  }

  function verdict(capture) {
    if (!capture || capture.sharp === null || capture.sharp === undefined) return "";
    return capture.sharp
      ? `sharp, blur ${num(capture.blur_px, 2)} px`
      : `NOT SHARP: blur ${num(capture.blur_px, 1)} px > ${num(capture.max_blur_px, 1)} px`;
  }

  function thumb(defect) {
    const capture = defect.capture;
    const card = node("figure", null, "capture-card");
    const missing = absence(capture);
    if (missing) {
      card.append(node("div", missing, "capture-missing"));
    } else {
      const button = node("button", null, "capture-thumb");
      button.type = "button";
      button.title = `Open the picture of #${defect.waypoint + 1} ${defect.label}`;
      const img = node("img");
      img.src = capture.thumbnail_url;
      img.alt = `capture at ${defect.label}`;
      img.width = 128;
      img.height = 96;
      button.append(img);
      button.addEventListener("click", () => open(defect));
      card.append(button);
    }
    const caption = node("figcaption");
    caption.append(node("span", `#${defect.waypoint + 1} ${defect.label}`, "capture-label"));
    const v = verdict(capture);
    if (v) caption.append(node("span", v, capture.sharp ? "capture-sharp" : "capture-blurred"));
    card.append(caption);
    return card;
  }

  function gallery(report) {
    const defects = (report.defects || []).filter((d) => "capture" in d);
    const box = node("div", null, "capture-gallery");
    if (!defects.length) return box;
    box.append(node("h3", "Pictures"));
    const grid = node("div", null, "capture-grid");
    defects.forEach((d) => grid.append(thumb(d)));
    box.append(grid);
    return box;
  }

  // --- the large view ------------------------------------------------------------------

  function dialog() {
    let d = document.getElementById("capture-view");
    if (d) return d;
    d = node("dialog");
    d.id = "capture-view";
    d.className = "capture-view";
    d.addEventListener("click", (event) => { if (event.target === d) d.close(); });
    document.body.append(d);
    return d;
  }

  function overlay(capture) {
    const w = capture.width_px, h = capture.height_px;
    const layer = svg("svg", { viewBox: `0 0 ${w} ${h}`, class: "capture-overlay", "aria-hidden": "true" });
    // The tubes' axes: a tick and the tube number along the top and the bottom edge.
    for (const t of capture.tube_axes_px || []) {
      if (t.col_px < 0 || t.col_px > w) continue;
      // Near the right edge the number goes left of its tick, so it is never cut.
      const right = t.col_px > w - 160;
      const x = right ? t.col_px - 6 : t.col_px + 6;
      const anchor = right ? "end" : "start";
      layer.append(
        svg("line", { x1: t.col_px, y1: 0, x2: t.col_px, y2: 36, class: "tube-tick" }),
        svg("line", { x1: t.col_px, y1: h - 36, x2: t.col_px, y2: h, class: "tube-tick" }),
        svg("text", { x, y: 30, "text-anchor": anchor, class: "tube-number" }, `tube ${t.tube}`),
        svg("text", { x, y: h - 12, "text-anchor": anchor, class: "tube-number" }, `tube ${t.tube}`),
      );
    }
    // The target: a ring and a cross where the mission asked the camera to look.
    if (capture.target_px) {
      const [x, y] = capture.target_px;
      layer.append(
        svg("circle", { cx: x, cy: y, r: 60, class: "target-ring" }),
        svg("line", { x1: x - 90, y1: y, x2: x - 25, y2: y, class: "target-ring" }),
        svg("line", { x1: x + 25, y1: y, x2: x + 90, y2: y, class: "target-ring" }),
        svg("line", { x1: x, y1: y - 90, x2: x, y2: y - 25, class: "target-ring" }),
        svg("line", { x1: x, y1: y + 25, x2: x, y2: y + 90, class: "target-ring" }),
      );
    }
    return layer;
  }

  function facts(defect) {
    const c = defect.capture;
    const f = c.footprint_frame_mm || [];
    const el = c.elevation_mm || [];
    const err = c.position_error_xy_mm;
    return [
      `#${defect.waypoint + 1} ${defect.label} · ${c.place || ""}`,
      `${verdict(c)}; sharpness ${num(c.sharpness, 1)} (variance of the Laplacian, grey levels²; ` +
        "compare with the same place at rest)",
      `exposure ${num(c.exposure_ms, 1)} ms, ${c.n_poses} poses` +
        (c.exposure_complete === false ? " (cut short: the run ended)" : "") +
        (c.settle_s === null || c.settle_s === undefined ? ""
          : `; taken ${num(c.settle_s, 2)} s after arrival` +
            (c.settled === false ? " — NOT SETTLED by the dwell's end" : " (still)")),
      `footprint x ${num(f[0], 0)}..${num(f[2], 0)} mm, y ${num(f[1], 0)}..${num(f[3], 0)} mm; ` +
        `EL ${num(el[0] / 1000, 3)}..${num(el[1] / 1000, 3)} m; tubes ${(c.tubes || []).join(", ")}`,
      `pose ${num(c.pose_mm && c.pose_mm[0], 2)}, ${num(c.pose_mm && c.pose_mm[1], 2)} mm (true); ` +
        (err ? `sensors off by ${num(err[0], 2)}, ${num(err[1], 2)} mm (${num(c.position_error_mm, 2)} mm)`
          : "no sensor estimate"),
    ];
  }

  function open(defect) {
    const c = defect.capture;
    const d = dialog();
    const figure = node("figure", null, "capture-large");
    const frame = node("div", null, "capture-frame");
    const img = node("img");
    img.src = c.url;
    img.alt = `capture at ${defect.label}, target marked`;
    img.width = c.width_px;
    img.height = c.height_px;
    frame.append(img, overlay(c));
    const caption = node("figcaption");
    facts(defect).forEach((line) => caption.append(node("div", line)));
    const close = node("button", "Close", "capture-close");
    close.type = "button";
    close.addEventListener("click", () => d.close());
    figure.append(frame, caption, close);
    d.replaceChildren(figure);
    if (!d.open) d.showModal();
  }

  return { gallery, open };
})();
