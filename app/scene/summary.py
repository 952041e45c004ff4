"""What the side panel says, in words: the waypoint table, the plan summary, the drive and
run state, a run's events, a replay. Markdown (GFM tables) built from plain values; every
text that is not the console's own goes through ``md_text`` (app/scene/text.py), so no label
or name can become markup in the panel."""

from __future__ import annotations

import html
from collections.abc import Iterable, Mapping, Sequence
from datetime import UTC, datetime
from typing import Any

from app.scene.draft import DraftState
from app.scene.live import LiveState
from app.scene.text import md_text
from cdpr_core import Plan, RobotConfig, Violation

MAX_TABLE_ROWS = 60
MAX_EVENTS = 30


def waypoint_table_md(
    state: DraftState,
    selected: int | None,
    addresses: Sequence[tuple[int, float]] | None = None,
) -> str:
    """The draft's waypoints; with ``addresses`` ((tube, elevation m) per waypoint, from the
    plant) also their tube and elevation beside x/y."""
    n = len(state.waypoints)
    head = f"**Draft mission:** {md_text(state.name)} — {n} waypoint{'s' if n != 1 else ''}"
    if not n:
        return head + "\n\nClick the wall inside the shaded feasible area to add a defect."
    shown = state.waypoints[:MAX_TABLE_ROWS]
    plant_cols = addresses is not None and len(addresses) >= len(shown)
    extra_head, extra_rule = (" tube | EL (m) |", "---:|---:|") if plant_cols else ("", "")
    rows = [
        f"| # | label | x (mm) | y (mm) |{extra_head} dwell (s) |",
        f"|---:|---|---:|---:|{extra_rule}---:|",
    ]
    for i, w in enumerate(shown):
        mark = "▶ " if i == selected else ""
        extra = ""
        if plant_cols and addresses is not None:
            tube, elevation_m = addresses[i]
            extra = f" {tube} | {elevation_m:.3f} |"
        rows.append(
            f"| {mark}{i + 1} | {md_text(w.label)} | {w.x_mm:.1f} | {w.y_mm:.1f} |{extra} "
            f"{w.dwell_s:g} |"
        )
    if n > MAX_TABLE_ROWS:
        rows.append(f"| … | {n - MAX_TABLE_ROWS} more | | | |")
    return head + "\n\n" + "\n".join(rows)


def plan_summary_md(plan: Plan, stale: bool = False) -> str:
    s = plan.summary()
    robot = plan.robot
    speed, accel = s["peak_cable_speed_mm_s"], s["peak_cable_accel_mm_s2"]
    profile = s["profile"]
    limits = ", ".join(
        f"{k.removesuffix('_mm_s').removesuffix('_mm_s2').removesuffix('_mm_s3')} {v:g}"
        for k, v in profile.items()
        if k != "kind" and v is not None
    )
    verdict = (
        "**Feasible**: ready to dispatch"
        if plan.feasible
        else f"**Infeasible**: {len(plan.violations)} limit(s) broken (red in the scene)"
    )
    lines = [
        f"**Plan** `{plan.plan_id[:12]}` of {md_text(plan.mission.name)} — {verdict}",
        "",
        "| | |",
        "|---|---:|",
        f"| total time | {s['duration_s']:.2f} s |",
        f"| segments | {s['n_segments']} ({s['path_length_mm']:.0f} mm) |",
        f"| profile | {profile['kind']} {('(' + limits + ')') if limits else ''} |",
        f"| peak cable speed L2, L3 | {speed['L2']:.1f}, {speed['L3']:.1f} mm/s "
        f"(limit {robot.cable_speed_max_mm_s:g}) |",
        f"| peak cable accel. L2, L3 | {accel['L2']:.1f}, {accel['L3']:.1f} mm/s² "
        f"(limit {robot.planned_cable_accel_max_mm_s2:g}{_headroom_words(robot)}) |",
        f"| lowest tension margin | {s['lowest_tension_margin_n']:.2f} N |",
        *settle_rows_md(s["settle"]),
    ]
    if stale:
        lines.insert(1, "\n*The draft changed since this plan: plan again before dispatching.*")
    if plan.violations:
        lines += ["", "**Violations**", ""]
        lines += [f"- {md_text(v.message)}" for v in plan.violations[:20]]
        if len(plan.violations) > 20:
            lines.append(f"- … and {len(plan.violations) - 20} more")
    if plan.warnings:
        lines += ["", "**Warnings**", ""] + [f"- {md_text(w)}" for w in plan.warnings[:10]]
    return "\n".join(lines)


def settle_rows_md(settle: Mapping[str, Any]) -> list[str]:
    """The plan's settle prediction (cdpr_core/settle.py) as summary rows: the longest wait
    for a still platform after a stop with a dwell, and the last sharp picture."""
    stops = [st for st in settle["stops"] if st["dwell_s"] > 0 and st["settle_s"] is not None]
    if not stops:
        return []
    worst = max(stops, key=lambda st: st["settle_s"])
    where = md_text(worst["label"] or f"stop {worst['segment'] + 1}")
    mode = worst["lowest_mode_hz"]
    rows = [
        f"| settle before a sharp picture | {worst['settle_s']:.2f} s at most ({where}"
        + (f", lowest mode {mode:.1f} Hz" if mode else "")
        + ") |"
    ]
    if settle["time_to_last_sharp_s"] is not None:
        extra = settle["extra_hold_s"] or 0.0
        rows.append(
            f"| last sharp picture | {settle['time_to_last_sharp_s']:.2f} s"
            + (f" ({extra:.2f} s of dwell too short to settle)" if extra > 0 else "")
            + " |"
        )
    return rows


def bad_segments(violations: Iterable[Violation]) -> list[int]:
    """Indices of the segments that break a limit (sorted, once each)."""
    return sorted({v.segment for v in violations if v.segment >= 0})


DRIVE_OFF_STATES = frozenset(
    {"not_ready_to_switch_on", "switch_on_disabled", "ready_to_switch_on", "switched_on"}
)
STEPS = ("Enable", "Home", "Dispatch")


def drive_words(live: LiveState) -> tuple[str, int | None, str]:
    """The drive's state in an operator's words, the index in STEPS of the next step (None
    when the next step is not one of them), and what to do first when that is something else.
    """
    state = live.drive_state
    if live.estop_latched_at is not None:
        return "Emergency stop latched", 0, "press Acknowledge, then "
    if state == "fault":
        return f"Fault: {live.fault or 'the drive gives no reason'}", 0, "press Fault reset, then "
    if state in ("fault_reaction_active", "quick_stop_active") or live.run_stopping:
        return "Stopping", None, "wait until the platform is at rest"
    if state in DRIVE_OFF_STATES:
        return "Drive off", 0, ""
    if state == "operation_enabled":
        return ("Ready", 2, "") if live.homed else ("Ready, not homed", 1, "")
    if state == "unknown":
        return "No drive connected", None, ""
    return f"Drive state {state}", None, ""


def next_step_md(live: LiveState) -> str:
    words, step, first = drive_words(live)
    if step is None:
        return f"Next: {first}" if first else ""
    chain = " → ".join(f"**{s}**" if i == step else s for i, s in enumerate(STEPS))
    return f"Next: {first}{chain}"


def run_label(run_id: str, mission_name: str | None, created_at: str | None) -> str:
    """How a run is named everywhere, in the scene as on the page (static/console.js
    ``runLabel``): UTC date and time to the second, mission, short id."""
    when = "time unknown"
    if created_at:
        try:
            stamp = datetime.fromisoformat(created_at).astimezone(UTC)
            when = stamp.strftime("%Y-%m-%d %H:%M:%S UTC")
        except ValueError:
            when = created_at
    return f"{when} · {mission_name or 'unnamed mission'} · {run_id[:8]}"


def progress_words(live: LiveState) -> str:
    """The run's one progress figure: the dispatcher's ``progress`` (as REST says it)."""
    if live.phase == "approach":
        return "approach to the start"
    return "" if live.progress is None else f"{100 * live.progress:.0f} %"


def run_line_md(live: LiveState) -> str:
    if not live.run_id:
        return "Run: none"
    label = run_label(live.run_id, live.mission_name, live.run_created_at)
    state = "stopping" if live.run_stopping else str(live.run_state)
    return f"Run {md_text(label)}: {md_text(state)}"


def live_md(live: LiveState, mission_name: str = "") -> str:
    """The Run tab's text under its buttons: the draft's mission, the run with its progress,
    the drive's fault, the platform, and the drive's CiA 402 state in small print."""
    where = (
        "—"
        if live.position_mm is None
        else f"({live.position_mm[0]:.1f}, {live.position_mm[1]:.1f}) mm"
    )
    tension = (
        "—"
        if live.tension_n is None
        else f"T2 {live.tension_n[0]:.1f} N, T3 {live.tension_n[1]:.1f} N"
    )
    lines = [f"Mission of the draft: {md_text(mission_name)}" if mission_name else ""]
    run = run_line_md(live)
    if live.run_id:
        run += f" — progress {progress_words(live) or '—'}"
    lines.append(run)
    if live.fault:
        lines.append(f"**Fault:** {md_text(live.fault)}")
    lines.append(f"Platform {where} — {tension}")
    lines.append(f"<small>drive state (CiA 402): {md_text(live.drive_state)}</small>")
    return "\n\n".join(line for line in lines if line)


def event_words(event: Mapping[str, Any]) -> str:
    t = event.get("t_s")
    when = f"{t:8.2f} s" if isinstance(t, int | float) else str(event.get("at", ""))
    kind = event.get("kind") or event.get("type") or ""
    message = event.get("message") or event.get("detail") or ""
    return f"`{when}` **{md_text(kind)}** {md_text(message)}"


STATUS_STYLE = "height:2.9em;line-height:1.45em;overflow:hidden;font-size:13px"


def status_html(live: LiveState) -> str:
    """The Safety window's two lines under its buttons: the drive in words (the CiA 402 name
    as tooltip) and the next step. HTML of a fixed height: the window, which floats over the
    wall, never grows, and nothing under it moves."""
    words, _, _ = drive_words(live)
    cia = html.escape(f"{words} (CiA 402 state: {live.drive_state})", quote=True)
    step = next_step_md(live).replace("**", "\0")  # bold as <b>, the rest escaped
    parts = html.escape(step).split("\0")
    step_html = "".join(f"<b>{p}</b>" if i % 2 else p for i, p in enumerate(parts))
    return (
        f'<div style="{STATUS_STYLE}" title="{cia}"><b>{html.escape(words)}</b><br>'
        f"{step_html}</div>"
    )


MESSAGE_STYLE = (
    "height:4.35em;line-height:1.45em;overflow:hidden;font-size:13px;padding:0 8px;"
    "margin-bottom:4px"
)  # three lines; the whole message is in its tooltip
MESSAGE_MARKS = {"red": "⛔", "yellow": "⚠", "green": "✔"}


def message_html(title: str, body: str, color: str) -> str:
    """The message line: a fixed height, so that a message moves no button under it."""
    if not title and not body:  # said, so the empty line does not look like a fault
        return f'<div style="{MESSAGE_STYLE};color:#999">Messages show here.</div>'
    mark = MESSAGE_MARKS.get(color, "ℹ")
    full = html.escape(f"{title}: {body}", quote=True)
    return (
        f'<div style="{MESSAGE_STYLE}" title="{full}">{mark} <b>{html.escape(title)}</b>: '
        f"{html.escape(body)}</div>"
    )


def replay_md(
    label: str, state: str, reason: str | None, n_samples: int, ended: bool = False
) -> str:
    why = f" ({md_text(reason)})" if reason else ""
    what = "Replay ended: run" if ended else "Replaying run"
    again = " Press Play to watch it again." if ended else ""
    return (
        f"{what} {md_text(label)}: {md_text(state)}{why}; "
        f"{n_samples} measured samples (white) over the planned path (black).{again}"
    )


def events_md(label: str | None, events: Sequence[Mapping[str, Any]]) -> str:
    if label is None:
        return "*No run yet: dispatch a plan to see its events.*"
    if not events:
        return f"**Events of run** {md_text(label)}: none yet"
    shown = list(events)[-MAX_EVENTS:]
    more = len(events) - len(shown)
    head = f"**Events of run** {md_text(label)}" + (
        f" (last {len(shown)} of {len(events)})" if more else ""
    )
    return head + "\n\n" + "\n".join(f"- {event_words(e)}" for e in shown)


def _headroom_words(robot: RobotConfig) -> str:
    """The plans' acceleration limit is the winch's less what its servo needs to catch up."""
    if not robot.servo_accel_headroom:
        return ""
    return (
        f" of the winch's {robot.cable_accel_max_mm_s2:g}: "
        f"{robot.servo_accel_headroom:.0%} kept for the servo"
    )
