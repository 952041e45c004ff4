"""User text never becomes markup in the scene's panel (issue 19: a 56-character label hid the
EMERGENCY STOP). Each dangerous string goes through each place where user text reaches
viser's markdown; the markdown is rendered by a CommonMark parser with raw HTML and GFM
tables on, as viser's client does, and must show exactly the text and add no element."""

from __future__ import annotations

import dataclasses
import html
import json
import re
from collections.abc import Callable
from html.parser import HTMLParser
from pathlib import Path

import pytest
from markdown_it import MarkdownIt

from app.scene.draft import DraftState, DraftWaypoint
from app.scene.live import LiveState
from app.scene.summary import (
    events_md,
    live_md,
    message_html,
    plan_summary_md,
    replay_md,
    run_label,
    status_html,
    waypoint_table_md,
)
from app.scene.text import md_text
from cdpr_core import Mission, Plan, RobotConfig, Violation, plan_mission

ROOT = Path(__file__).resolve().parents[3]

DANGEROUS = [
    "<style>button{visibility:hidden!important}</style>",
    "<img src=x onerror=alert(1)>",
    "<script>alert(1)</script>",
    "![x](http://evil.example/)",
    "[click](javascript:alert(1))",
    "<http://evil.example/>",
    "see www.evil.example or http://evil.example/x",
    "`code` and ``more``",
    "a | b || c",
    "&lt;style&gt; &#60;b&#62;",
    "**bold** _em_ ~~gone~~",
    "# heading",
    "line one\n\n<b>line two</b>\r\n- item",
    "back\\slash \\<b\\>",
]


def render(markdown: str) -> str:
    """Markdown to HTML as viser's client parses it: CommonMark, raw HTML, GFM tables."""
    parser = MarkdownIt("commonmark", {"html": True}).enable(["table", "strikethrough"])
    rendered: str = parser.render(markdown)
    return rendered


class _Tags(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append(tag)

    def handle_data(self, data: str) -> None:
        self.text.append(data)


def parse(rendered: str) -> tuple[list[str], str]:
    """The elements, in order, and the visible text (whitespace collapsed)."""
    tags = _Tags()
    tags.feed(rendered)
    return tags.tags, re.sub(r"\s+", " ", "".join(tags.text))


def _plan(name: str = "plain") -> Plan:
    robot = RobotConfig.model_validate_json((ROOT / "missions" / "robot.json").read_text())
    raw = json.loads((ROOT / "missions" / "paper_example.json").read_text())
    return plan_mission(Mission.model_validate({**raw, "name": name}), robot)


PLAN = _plan()
LIVE = LiveState(drive_state="fault", run_id="abcdef12", run_state="running", progress=0.5)


def _draft(name: str = "draft", label: str = "D1") -> DraftState:
    return DraftState(name=name, waypoints=(DraftWaypoint(label, 1000.0, 800.0, 2.0),))


def _violation(message: str) -> Plan:
    broken = Violation(1, "tension", 1.0, 5.0, 1.0, (1000.0, 800.0), 0.5, 1.5, message)
    return dataclasses.replace(PLAN, violations=[broken])


# Every place where user text reaches markdown: place(text) -> markdown.
PLACES: dict[str, Callable[[str], str]] = {
    "draft name in the table": lambda t: waypoint_table_md(_draft(name=t), None),
    "waypoint label": lambda t: waypoint_table_md(_draft(label=t), 0),
    "draft name in the Run tab": lambda t: live_md(LIVE, t),
    "mission name of a plan": lambda t: plan_summary_md(
        dataclasses.replace(PLAN, mission=PLAN.mission.model_copy(update={"name": t}))
    ),  # fmt: skip
    "violation message": lambda t: plan_summary_md(_violation(t)),
    "plan warning": lambda t: plan_summary_md(dataclasses.replace(PLAN, warnings=[t])),
    "drive fault": lambda t: live_md(dataclasses.replace(LIVE, drive_state="fault", fault=t)),
    "mission name of a run": lambda t: live_md(dataclasses.replace(LIVE, mission_name=t)),
    "event message": lambda t: events_md(
        "abcdef12", [{"t_s": 1.0, "kind": "state", "message": t}]
    ),  # fmt: skip
    "event kind": lambda t: events_md("abcdef12", [{"t_s": 1.0, "kind": t, "message": "m"}]),
    "run reason": lambda t: replay_md(run_label("abcdef12", "wall7", None), "aborted", t, 20),
    "mission name of a replay": lambda t: replay_md(
        run_label("abcdef12", t, None), "aborted", "why", 20
    ),  # fmt: skip
}


@pytest.mark.parametrize("text", DANGEROUS, ids=range(len(DANGEROUS)))
@pytest.mark.parametrize("place", list(PLACES))
def test_user_text_shows_as_itself_and_adds_no_element(place: str, text: str) -> None:
    markdown = PLACES[place](text)
    tags, visible = parse(render(markdown))
    plain_tags, _ = parse(render(PLACES[place]("plain")))
    assert tags == plain_tags, f"{place}: {text!r} changed the markup:\n{markdown}"
    assert re.sub(r"\s+", " ", text).strip() in visible, f"{place}: {text!r} is not shown as is"
    # GFM also links bare URLs (autolink literals), which this parser does not know
    assert "://" not in markdown and "www." not in markdown


def test_md_text_leaves_plain_words_readable() -> None:
    assert md_text("tube 14") == "tube 14"
    assert md_text("wall 7.2") == "wall 7\\.2"
    assert html.unescape(parse(render(md_text("a < b & c > d")))[1]).strip() == "a < b & c > d"


@pytest.mark.parametrize("text", DANGEROUS, ids=range(len(DANGEROUS)))
def test_html_lines_escape_user_text(text: str) -> None:
    """The Safety window's status and the message line are HTML of a fixed height."""
    fault = dataclasses.replace(LIVE, drive_state="fault", fault=text)
    for shown in (status_html(fault), message_html("Drive fault", text, "red")):
        assert "<" + text[1:] not in shown if text.startswith("<") else True
        assert html.escape(text) in shown
