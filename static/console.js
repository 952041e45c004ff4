// The operator page: sign-in, the embedded 3D scene, the runs list, a run's inspection
// report and the emergency stop. Plain DOM, no framework, nothing from the internet.
// Every request carries the http-only cdpr_token cookie set by POST /login.
"use strict";

const RUNS_PERIOD_MS = 1000; // the progress column is live during a run
const DRIVE_PERIOD_MS = 1000;
const ACTIVE = new Set(["queued", "running", "paused"]);
const $ = (id) => document.getElementById(id);
// approach: run_id -> the approach leg's length in mm (from the run's "queued" event).
// reportOf: run_id -> the state its shown report was built at (rebuilt when it changes).
// seen: run_id -> the highest progress heard (REST polls and telemetry frames interleave;
// progress only grows, so the highest is the latest).
const state = {
  role: null, chosenRun: null, timers: [], socket: null,
  approach: new Map(), reportOf: new Map(), seen: new Map(),
};

class ApiError extends Error {
  constructor(status, detail) {
    super(detail);
    this.status = status;
  }
}

async function api(path, options = {}) {
  const response = await fetch(path, {
    credentials: "same-origin",
    headers: { Accept: "application/json", ...(options.body ? { "Content-Type": "application/json" } : {}) },
    ...options,
  });
  if (response.status === 204) return null;
  let body = null;
  try {
    body = await response.json();
  } catch (_) {
    body = null;
  }
  if (!response.ok) {
    const detail = (body && (body.detail || body.title)) || `HTTP ${response.status}`;
    throw new ApiError(response.status, typeof detail === "string" ? detail : JSON.stringify(detail));
  }
  return body;
}

// One message at a time, tagged with what it is about, so that the state it describes
// clears it (a good answer from the same source), not a reload.
function say(text, isError = false, source = "") {
  const box = $("message");
  box.textContent = text;
  box.title = text; // the strip is one line high: the full text on hover
  box.dataset.source = text ? source : "";
  box.classList.toggle("error", Boolean(text) && isError);
}

function unsay(source) {
  if ($("message").dataset.source === source) say("");
}

function el(tag, text, className) {
  const node = document.createElement(tag);
  if (text !== undefined && text !== null) node.textContent = String(text);
  if (className) node.className = className;
  return node;
}

function fmt(value, digits = 1) {
  return typeof value === "number" && Number.isFinite(value) ? value.toFixed(digits) : "—";
}

const pad = (n) => String(n).padStart(2, "0");

// "YYYY-MM-DD HH:MM:SS UTC" from an ISO UTC time: UTC, as the scene (server side) says it,
// so a run reads the same on the page, in the scene and in the run record.
function when(iso) {
  if (!iso) return "—";
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return iso;
  return `${d.getUTCFullYear()}-${pad(d.getUTCMonth() + 1)}-${pad(d.getUTCDate())} ` +
    `${pad(d.getUTCHours())}:${pad(d.getUTCMinutes())}:${pad(d.getUTCSeconds())} UTC`;
}

// How a run is named everywhere, page and scene: "2026-12-18 11:50:02 UTC · east_wall · 3dca2d29",
// from its dispatch time (created_at: always there, so the name never changes).
function runLabel(run) {
  return `${when(run.created_at)} · ${run.mission_name} · ${String(run.run_id).slice(0, 8)}`;
}

// --- sign-in -----------------------------------------------------------------------

function showLogin(reason) {
  stopPolling();
  state.role = null;
  $("session").textContent = "not signed in";
  $("logout").hidden = true;
  $("scene").hidden = true;
  $("scene").removeAttribute("src");
  $("scene-note").hidden = false;
  $("scene-note").textContent = "Sign in to open the 3D scene.";
  $("login-error").textContent = reason || "";
  // Signed out, the lists are unknown, not empty.
  const body = $("runs").querySelector("tbody");
  const row = el("tr");
  const cell = el("td", "sign in to see runs", "muted");
  cell.colSpan = 3;
  row.append(cell);
  body.replaceChildren(row);
  $("report").className = "muted";
  $("report").textContent = "Sign in to see reports.";
  state.chosenRun = null;
  state.reportOf.clear();
  showDrive(null);
  const dialog = $("login");
  if (!dialog.open) dialog.showModal();
  $("token").focus();
}

function signedIn(role) {
  state.role = role;
  $("session").textContent = `signed in: ${role}`;
  $("logout").hidden = false;
  $("report").className = "muted";
  $("report").textContent = "Pick a run to see its report.";
  const frame = $("scene");
  if (role === "operator") {
    if (!frame.getAttribute("src")) frame.setAttribute("src", "/scene/");
    frame.hidden = false;
    $("scene-note").hidden = true;
  } else {
    frame.hidden = true;
    $("scene-note").hidden = false;
    $("scene-note").textContent =
      "The 3D scene moves the robot and needs the operator role; this token is a viewer's. " +
      "Runs, reports and the emergency stop work here.";
  }
  startPolling();
}

async function login(event) {
  event.preventDefault();
  const token = $("token").value.trim();
  if (!token) return;
  try {
    const session = await api("/login", { method: "POST", body: JSON.stringify({ token }) });
    $("token").value = "";
    $("login").close();
    say("");
    signedIn(session.role);
  } catch (error) {
    $("login-error").textContent = error.message;
  }
}

async function logout() {
  try {
    await api("/logout", { method: "POST" });
  } finally {
    showLogin("");
  }
}

// --- polling -----------------------------------------------------------------------

function startPolling() {
  stopPolling();
  refreshRuns();
  refreshDrive();
  state.timers.push(setInterval(refreshRuns, RUNS_PERIOD_MS));
  state.timers.push(setInterval(refreshDrive, DRIVE_PERIOD_MS));
  openTelemetry();
}

function stopPolling() {
  state.timers.forEach(clearInterval);
  state.timers.forEach(clearTimeout);
  state.timers = [];
  const socket = state.socket;
  state.socket = null;
  if (socket) socket.close();
}

// Live between polls: the telemetry socket (the login cookie, this origin) carries the
// active run with the same progress as REST, and the drive with its status and latch.
const FRAME_DRAW_MS = 200; // frames come at 25 Hz; 5 Hz is enough to read
function openTelemetry() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const socket = new WebSocket(`${scheme}://${location.host}/api/v1/telemetry`);
  state.socket = socket;
  let drawnAt = 0;
  socket.addEventListener("message", (event) => {
    if (state.socket !== socket || performance.now() - drawnAt < FRAME_DRAW_MS) return;
    drawnAt = performance.now();
    let frame;
    try {
      frame = JSON.parse(event.data);
    } catch (_) {
      return;
    }
    if (frame.status) showDrive({ ...(frame.drive || {}), estop_latched_at: frame.estop_latched_at, status: frame.status });
    if (frame.run) showProgress(frame.run);
  });
  socket.addEventListener("close", () => {
    // The polls carry on meanwhile; try the socket again while still signed in.
    if (state.socket === socket && state.role) state.timers.push(setTimeout(openTelemetry, 3000));
  });
}

// One run's state and progress cells, in place (the row itself comes from the poll).
function showProgress(run) {
  const row = document.querySelector(`#runs tr[data-run-id="${CSS.escape(run.run_id)}"]`);
  if (!row) return;
  const progress = Math.max(run.progress || 0, state.seen.get(run.run_id) || 0);
  state.seen.set(run.run_id, progress);
  const cell = row.querySelector("td.progress");
  cell.textContent = progressText({ ...run, progress });
  cell.dataset.progress = String(progress);
  const stateCell = row.querySelector("td.state");
  stateCell.textContent = run.stopping ? `${run.state}, stopping` : run.state;
  stateCell.className = `state state-${run.state}`;
}

function handle(error, source = "") {
  if (error instanceof ApiError && error.status === 401) {
    showLogin("Your session ended: sign in again.");
  } else {
    say(error.message, true, source);
  }
}

async function refreshDrive() {
  try {
    showDrive(await api("/api/v1/drive"));
    unsay("drive");
  } catch (error) {
    if (error instanceof ApiError && error.status === 401) handle(error);
  }
}

// The drive in words (GET /drive's status), the CiA 402 name in the tooltip, the next
// step beside it, and the emergency stop's latch as the server has it: a latch pressed on
// another page, or before a reload, shows too. null: nothing known (signed out).
function showDrive(drive) {
  if (drive && !state.role) return; // an answer that arrived after signing out
  const pill = $("drive-state");
  const next = $("next-step");
  const status = drive && drive.status;
  pill.textContent = status ? status.label : "drive: —";
  pill.title = status ? `CiA 402 state: ${status.cia402}` : "drive state";
  const latched = Boolean(drive && drive.estop_latched_at);
  pill.classList.toggle("fault", latched || Boolean(drive && drive.fault));
  pill.classList.toggle("ok", Boolean(status) && !latched && (status.label === "Ready" || status.label === "Moving"));
  next.textContent = status && status.next_step ? `Next: ${status.next_step}` : "";
  next.hidden = !next.textContent;
  const latch = $("latch");
  latch.hidden = !latched;
  if (!latched) unsay("ack"); // acknowledged meanwhile, here or elsewhere
  if (latched) {
    $("latch-text").textContent =
      `EMERGENCY STOP LATCHED since ${when(drive.estop_latched_at)}` +
      (status && status.next_step ? ` — ${status.next_step}` : "");
    const ack = $("acknowledge");
    ack.disabled = state.role !== "operator";
    ack.title = ack.disabled
      ? "Acknowledging needs the operator role"
      : "POST /api/v1/drive/reset: acknowledge the emergency stop (then Enable)";
    unsay("estop"); // a stop that was not accepted here was accepted since
  }
}

async function acknowledge() {
  try {
    showDrive(await api("/api/v1/drive/reset", { method: "POST" }));
    unsay("ack");
  } catch (error) {
    handle(error, "ack");
  }
}

async function refreshRuns() {
  try {
    const list = await api("/api/v1/runs?limit=20");
    const runs = list.runs || [];
    await learnApproaches(runs);
    showRuns(runs);
    unsay("runs");
    const chosen = runs.find((r) => r.run_id === state.chosenRun);
    // A report is rebuilt while its run changes, not every second.
    if (chosen && (ACTIVE.has(chosen.state) || state.reportOf.get(chosen.run_id) !== chosen.state)) {
      await showReport(chosen.run_id, false);
      state.reportOf.set(chosen.run_id, chosen.state);
    }
  } catch (error) {
    handle(error, "runs");
  }
}

// Progress counts the mission's samples only; a run that starts away from the mission's
// start drives an approach leg first, which its "queued" event states (approach_mm).
async function learnApproaches(runs) {
  for (const run of runs) {
    if (!ACTIVE.has(run.state) || state.approach.has(run.run_id)) continue;
    try {
      const { events } = await api(`/api/v1/runs/${encodeURIComponent(run.run_id)}/events`);
      const queued = (events || []).find((e) => e.kind === "state" && e.data && e.data.state === "queued");
      if (queued) state.approach.set(run.run_id, Number(queued.data.approach_mm) || 0);
    } catch (error) {
      if (error instanceof ApiError && error.status === 401) throw error;
    }
  }
}

// The run's own progress, as REST gives it; "approach" while the approach leg runs.
function progressText(run) {
  const progress = run.progress || 0;
  const approaching = (run.state === "running" || run.state === "paused") && progress === 0 &&
    (state.approach.get(run.run_id) || 0) > 0;
  return approaching ? "approach" : `${Math.floor(100 * progress)} %`;
}

function showRuns(runs) {
  if (!state.role) return; // an answer that arrived after signing out
  const body = $("runs").querySelector("tbody");
  body.replaceChildren();
  if (!runs.length) {
    const row = el("tr");
    const cell = el("td", "no runs yet: dispatch a plan in the scene", "muted");
    cell.colSpan = 3;
    row.append(cell);
    body.append(row);
    return;
  }
  for (const run of runs) {
    const row = el("tr");
    row.dataset.runId = run.run_id;
    row.tabIndex = 0;
    if (run.run_id === state.chosenRun) row.classList.add("chosen");
    const label = runLabel(run);
    row.append(el("td", label, "run-label"), el("td", "", "state"), el("td", "", "num progress"));
    row.title = run.reason ? `${label}: ${run.reason}` : label;
    const choose = () => {
      state.chosenRun = run.run_id;
      body.querySelectorAll("tr").forEach((r) => r.classList.toggle("chosen", r === row));
      showReport(run.run_id, true);
    };
    row.addEventListener("click", choose);
    row.addEventListener("keydown", (e) => e.key === "Enter" && choose());
    body.append(row);
    showProgress(run);
  }
}

async function showReport(runId, loud) {
  const box = $("report");
  try {
    const report = await api(`/api/v1/runs/${encodeURIComponent(runId)}/report`);
    box.classList.remove("muted");
    box.replaceChildren(reportView(report));
    // issue 15 (static/continue.js): the continuation links and the Continue button.
    box.prepend(continueOffer(report, { api, say, refreshRuns, role: state.role }));
    if (window.findings) window.findings.showFor(report, box); // static/findings.js
  } catch (error) {
    if (loud) handle(error);
  }
}

function reportView(report) {
  const wrap = el("div");
  const run = report.run || {};
  wrap.append(
    el("p", `${run.run_id ? runLabel(run) : report.mission_name}: ${run.state}` +
      (run.reason ? ` (${run.reason})` : ""), "report-run"),
    el("p", `Defects captured: ${report.n_captured} of ${report.n_defects}; ` +
      `largest capture error ${fmt(report.max_capture_error_mm, 2)} mm, ` +
      `largest path error ${fmt(report.max_path_error_mm, 2)} mm; ` +
      `planned ${fmt(report.duration_planned_s, 2)} s.`),
  );
  const table = el("table", null, "report-table");
  const head = el("tr");
  // Fixed columns, one line each: a long label is cut with an ellipsis, whole in its title.
  // Where it was reached is in the error's title: the error says how well.
  [["#", "num idx"], ["label", "label"], ["captured", "time"], ["target (mm)", "num xy"],
    ["error", "num err"], ["status", "status"]]
    .forEach(([h, c]) => head.append(el("th", h, c)));
  table.append(el("thead"));
  table.tHead.append(head);
  const body = el("tbody");
  for (const d of report.defects || []) {
    const row = el("tr");
    const target = d.target_mm ? `${fmt(d.target_mm[0])}, ${fmt(d.target_mm[1])}` : "—";
    const reached = d.reached_mm ? `${fmt(d.reached_mm[0])}, ${fmt(d.reached_mm[1])}` : "—";
    const error = el("td", d.error_mm === null || d.error_mm === undefined ? "—" : `${fmt(d.error_mm, 2)} mm`, "num err");
    error.title = `reached (mm): ${reached}`;
    const label = el("td", d.label || "", "label");
    label.title = d.label || "";
    const captured = el("td", d.captured_at ? when(d.captured_at).slice(11, 19) : "—", "time");
    if (d.captured_at) {
      captured.title = `${when(d.captured_at)}` + (typeof d.t_s === "number" ? `, ${fmt(d.t_s, 2)} s into the run` : "");
    }
    row.append(
      el("td", d.waypoint + 1, "num idx"),
      label,
      captured,
      el("td", target, "num xy"),
      error,
      el("td", d.status, "status"),
    );
    body.append(row);
  }
  if (!(report.defects || []).length) {
    const row = el("tr");
    const cell = el("td", "no defects with a dwell in this mission", "muted");
    cell.colSpan = 6;
    row.append(cell);
    body.append(row);
  }
  table.append(body);
  wrap.append(table);
  if ((report.faults || []).length) {
    wrap.append(el("h3", "Faults"));
    const list = el("ul");
    report.faults.forEach((f) => list.append(el("li", f.message || JSON.stringify(f))));
    wrap.append(list);
  }
  return wrap;
}

// --- the emergency stop ----------------------------------------------------------------

async function emergencyStop() {
  try {
    const result = await api("/api/v1/estop", { method: "POST" });
    // The latch strip says it from now on, until it is acknowledged: no message of its own.
    if (result && result.drive) showDrive(result.drive);
    unsay("estop");
    refreshDrive();
  } catch (error) {
    say(`EMERGENCY STOP NOT ACCEPTED: ${error.message} — cut the power at the cabinet.`, true, "estop");
    if (error instanceof ApiError && error.status === 401) showLogin("Sign in, then press the emergency stop again.");
  }
}

// --- start -----------------------------------------------------------------------------

async function main() {
  $("estop").addEventListener("click", emergencyStop);
  $("login-form").addEventListener("submit", login);
  $("logout").addEventListener("click", logout);
  $("refresh").addEventListener("click", refreshRuns);
  $("acknowledge").addEventListener("click", acknowledge);
  try {
    const session = await api("/session");
    signedIn(session.role);
  } catch (error) {
    if (error instanceof ApiError && error.status === 401) showLogin("");
    else say(error.message, true);
  }
}

document.addEventListener("DOMContentLoaded", main);
