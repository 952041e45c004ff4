"""What the side panel says, in words: the waypoint table, the plan summary, the drive and
run state, a run's events, a replay. Markdown (GFM tables) built from plain values; every
text that is not the console's own goes through ``md_text`` (app/scene/text.py), so no label
or name can become markup in the panel."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from app.scene.draft import DraftState
from app.scene.live import LiveState
from app.scene.text import md_text
from cdpr_core import Plan, Violation

MAX_TABLE_ROWS = 60
MAX_EVENTS = 30


def waypoint_table_md(state: DraftState, selected: int | None) -> str:
    n = len(state.waypoints)
    head = f"**Draft mission:** {md_text(state.name)} — {n} waypoint{'s' if n != 1 else ''}"
    if not n:
        return head + "\n\nClick the wall inside the shaded feasible area to add a defect."
    rows = ["| # | label | x (mm) | y (mm) | dwell (s) |", "|---:|---|---:|---:|---:|"]
    for i, w in enumerate(state.waypoints[:MAX_TABLE_ROWS]):
        mark = "▶ " if i == selected else ""
        rows.append(
            f"| {mark}{i + 1} | {md_text(w.label)} | {w.x_mm:.1f} | {w.y_mm:.1f} | {w.dwell_s:g} |"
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
        f"(limit {robot.cable_accel_max_mm_s2:g}) |",
        f"| lowest tension margin | {s['lowest_tension_margin_n']:.2f} N |",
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


def bad_segments(violations: Iterable[Violation]) -> list[int]:
    """Indices of the segments that break a limit (sorted, once each)."""
    return sorted({v.segment for v in violations if v.segment >= 0})


def live_md(live: LiveState) -> str:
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
    homed = "homed" if live.homed else "not homed"
    lines = [
        f"**Drive:** `{live.drive_state}` ({homed}) — platform {where} — {tension}",
    ]
    if live.fault:
        lines.append(f"**Fault:** {md_text(live.fault)}")
    if live.run_id:
        pct = "" if live.progress is None else f" {100 * live.progress:.0f}%"
        name = f" of {md_text(live.mission_name)}" if live.mission_name else ""
        lines.append(f"**Run** `{live.run_id}`{name}: `{live.run_state}`{pct}")
    else:
        lines.append("**Run:** none")
    return "\n\n".join(lines)


def event_words(event: Mapping[str, Any]) -> str:
    t = event.get("t_s")
    when = f"{t:8.2f} s" if isinstance(t, int | float) else str(event.get("at", ""))
    kind = event.get("kind") or event.get("type") or ""
    message = event.get("message") or event.get("detail") or ""
    return f"`{when}` **{md_text(kind)}** {md_text(message)}"


def status_md(draft_name: str, live: LiveState) -> str:
    """The one line over the emergency stop: the draft, the drive, the run."""
    run = "no run"
    if live.run_id:
        pct = "" if live.progress is None else f" {100 * live.progress:.0f}%"
        run = f"run `{live.run_state}`{pct}"
    fault = " — **FAULT**" if live.fault else ""
    return f"Draft **{md_text(draft_name)}** · drive `{live.drive_state}` · {run}{fault}"


def replay_md(
    run_id: str, mission_name: str, state: str, reason: str | None, n_samples: int
) -> str:
    why = f" ({md_text(reason)})" if reason else ""
    return (
        f"Replaying run `{run_id[:8]}` of {md_text(mission_name)}: {md_text(state)}{why}; "
        f"{n_samples} measured samples (blue) over the planned path (black)."
    )


def events_md(run_id: str | None, events: Sequence[Mapping[str, Any]]) -> str:
    if run_id is None:
        return "*No run yet: dispatch a plan to see its events.*"
    if not events:
        return f"**Events of run** `{run_id}`: none yet"
    shown = list(events)[-MAX_EVENTS:]
    more = len(events) - len(shown)
    head = f"**Events of run** `{run_id}`" + (
        f" (last {len(shown)} of {len(events)})" if more else ""
    )
    return head + "\n\n" + "\n".join(f"- {event_words(e)}" for e in shown)
