// The operator page: sign-in, the embedded 3D scene, the runs list, a run's inspection
// report and the emergency stop. Plain DOM, no framework, nothing from the internet.
// Every request carries the http-only cdpr_token cookie set by POST /login.
"use strict";

const RUNS_PERIOD_MS = 2000;
const DRIVE_PERIOD_MS = 1000;
const $ = (id) => document.getElementById(id);
const state = { role: null, chosenRun: null, timers: [] };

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

function say(text, isError = false) {
  const box = $("message");
  box.textContent = text;
  box.classList.toggle("error", isError);
  box.hidden = !text;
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

function when(iso) {
  if (!iso) return "—";
  const date = new Date(iso);
  return Number.isNaN(date.getTime()) ? iso : date.toLocaleTimeString([], { hour12: false });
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
  const dialog = $("login");
  if (!dialog.open) dialog.showModal();
  $("token").focus();
}

function signedIn(role) {
  state.role = role;
  $("session").textContent = `signed in: ${role}`;
  $("logout").hidden = false;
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
}

function stopPolling() {
  state.timers.forEach(clearInterval);
  state.timers = [];
}

function handle(error) {
  if (error instanceof ApiError && error.status === 401) {
    showLogin("Your session ended: sign in again.");
  } else {
    say(error.message, true);
  }
}

async function refreshDrive() {
  try {
    const drive = await api("/api/v1/drive");
    const pill = $("drive-state");
    const fault = drive.fault ? ` — fault: ${drive.fault.message}` : "";
    pill.textContent = `drive: ${drive.state}${drive.homed ? ", homed" : ""}${fault}`;
    pill.classList.toggle("fault", Boolean(drive.fault));
    pill.classList.toggle("ok", drive.state === "operation_enabled" && !drive.fault);
  } catch (error) {
    if (error instanceof ApiError && error.status === 401) handle(error);
  }
}

async function refreshRuns() {
  try {
    const list = await api("/api/v1/runs?limit=20");
    showRuns(list.runs || []);
    if (state.chosenRun) await showReport(state.chosenRun, false);
  } catch (error) {
    handle(error);
  }
}

function showRuns(runs) {
  const body = $("runs").querySelector("tbody");
  body.replaceChildren();
  if (!runs.length) {
    const row = el("tr");
    const cell = el("td", "no runs yet: dispatch a plan in the scene", "muted");
    cell.colSpan = 4;
    row.append(cell);
    body.append(row);
    return;
  }
  for (const run of runs) {
    const row = el("tr");
    row.dataset.runId = run.run_id;
    row.tabIndex = 0;
    if (run.run_id === state.chosenRun) row.classList.add("chosen");
    row.append(
      el("td", when(run.started_at || run.created_at)),
      el("td", run.mission_name),
      el("td", run.state, `state-${run.state}`),
      el("td", `${Math.round(100 * (run.progress || 0))}%`, "num"),
    );
    row.title = run.reason || run.run_id;
    const choose = () => {
      state.chosenRun = run.run_id;
      body.querySelectorAll("tr").forEach((r) => r.classList.toggle("chosen", r === row));
      showReport(run.run_id, true);
    };
    row.addEventListener("click", choose);
    row.addEventListener("keydown", (e) => e.key === "Enter" && choose());
    body.append(row);
  }
}

async function showReport(runId, loud) {
  const box = $("report");
  try {
    const report = await api(`/api/v1/runs/${encodeURIComponent(runId)}/report`);
    box.classList.remove("muted");
    box.replaceChildren(reportView(report));
  } catch (error) {
    if (loud) handle(error);
  }
}

function reportView(report) {
  const wrap = el("div");
  const run = report.run || {};
  wrap.append(
    el("p", `Run ${run.run_id ? run.run_id.slice(0, 8) : ""} of ${report.mission_name}: ${run.state}` +
      (run.reason ? ` (${run.reason})` : "")),
    el("p", `Defects captured: ${report.n_captured} of ${report.n_defects}; ` +
      `largest capture error ${fmt(report.max_capture_error_mm, 2)} mm, ` +
      `largest path error ${fmt(report.max_path_error_mm, 2)} mm; ` +
      `planned ${fmt(report.duration_planned_s, 2)} s.`),
  );
  const table = el("table");
  const head = el("tr");
  ["#", "label", "target (mm)", "reached (mm)", "error", "status"].forEach((h) => head.append(el("th", h)));
  table.append(el("thead"));
  table.tHead.append(head);
  const body = el("tbody");
  for (const d of report.defects || []) {
    const row = el("tr");
    const target = d.target_mm ? `${fmt(d.target_mm[0])}, ${fmt(d.target_mm[1])}` : "—";
    const reached = d.reached_mm ? `${fmt(d.reached_mm[0])}, ${fmt(d.reached_mm[1])}` : "—";
    row.append(
      el("td", d.waypoint + 1, "num"),
      el("td", d.label || ""),
      el("td", target, "num"),
      el("td", reached, "num"),
      el("td", d.error_mm === null || d.error_mm === undefined ? "—" : `${fmt(d.error_mm, 2)} mm`, "num"),
      el("td", d.status),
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
    const drive = result && result.drive ? result.drive.state : "stopping";
    say(`Emergency stop accepted: the drive is ${drive}.`, true);
    refreshDrive();
  } catch (error) {
    say(`EMERGENCY STOP NOT ACCEPTED: ${error.message} — cut the power at the cabinet.`, true);
    if (error instanceof ApiError && error.status === 401) showLogin("Sign in, then press the emergency stop again.");
  }
}

// --- start -----------------------------------------------------------------------------

async function main() {
  $("estop").addEventListener("click", emergencyStop);
  $("login-form").addEventListener("submit", login);
  $("logout").addEventListener("click", logout);
  $("refresh").addEventListener("click", refreshRuns);
  try {
    const session = await api("/session");
    signedIn(session.role);
  } catch (error) {
    if (error instanceof ApiError && error.status === 401) showLogin("");
    else say(error.message, true);
  }
}

document.addEventListener("DOMContentLoaded", main);
