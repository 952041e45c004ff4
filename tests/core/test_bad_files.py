"""Bad mission and robot files, tried systematically: each one is refused in words.

A file that cannot be a mission raises MissionFileError naming the file and the field,
never another exception; a file that is a mission but cannot be planned (a move that
never ends, a mission too long to hold) raises InputError naming the field. The rows of
docs/bad_inputs.md's "Files" table are these tests. (test_robot_and_mission_files.py
has one example per field rule; these are the systematic ones.)
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from cdpr_core import InputError, Mission, MissionFileError, RobotConfig, plan_mission
from cdpr_core.planner import MAX_PLAN_SAMPLES

from ..conftest import MISSIONS

PAPER = (MISSIONS / "paper_example.json").read_bytes()
ROBOT = json.loads((MISSIONS / "robot.json").read_text())


def _load(tmp_path: Path, raw: bytes, model: type[Mission] | type[RobotConfig] = Mission) -> Any:
    path = tmp_path / "file.json"
    path.write_bytes(raw)
    return model.load(path)


# C1: every 7th truncation of the paper's mission file
@pytest.mark.parametrize("cut", range(1, len(PAPER.rstrip()), 7))
def test_a_truncated_mission_file_is_refused_as_invalid_json(tmp_path: Path, cut: int) -> None:
    with pytest.raises(MissionFileError, match=r"file\.json: .*(Invalid JSON|EOF)"):
        _load(tmp_path, PAPER[:cut])


# C2: a file from a newer console, with a field this one does not know
def test_a_file_from_a_newer_console_says_to_update_first(tmp_path: Path) -> None:
    newer = json.loads(PAPER)
    newer.update(schema_version=3, optics={"exposure_ms": 4})  # a field version 3 added
    with pytest.raises(MissionFileError) as info:
        _load(tmp_path, json.dumps(newer).encode())
    message = str(info.value)
    assert "schema_version" in message and "update the console to open it" in message
    assert message.index("schema_version") < message.index("optics")  # the cause comes first


# C3: hand-edited nonsense, one kind per row
@pytest.mark.parametrize(
    ("raw", "message"),
    [
        (b"\xef\xbb\xbf" + PAPER, "Invalid JSON"),  # a byte-order mark from a Windows editor
        (b"\x89PNG\r\n\x1a\n\x00\x00", "Invalid JSON"),  # not text at all
        ("\u00e9".encode("latin-1"), "Invalid JSON"),  # not UTF-8
        (b"[" * 100_000 + b"]" * 100_000, "recursion limit"),  # nested too deeply to read
        (PAPER.replace(b'"x_mm": 200', b'"x_mm": 1e400', 1), "must be a finite number"),
        (PAPER.replace(b'"x_mm": 200', b'"x_mm": Infinity', 1), "must be a finite number"),
        (PAPER.replace(b'"x_mm": 200', b'"x_mm": "200"', 1), "Input should be a valid number"),
        (PAPER.replace(b'"waypoints"', b'"wayponts"', 1), "wayponts: Extra inputs"),
        (PAPER.replace(b'"name": "paper_example"', b'"name": null', 1), "name: Input should"),
        (b'{"name": "a", "name": 7}', "name: Input should be a valid string"),  # last wins
        (b"null", "Input should be an object"),
    ],
)
def test_hand_edited_nonsense_is_refused_naming_the_field(
    tmp_path: Path, raw: bytes, message: str
) -> None:
    with pytest.raises(MissionFileError, match=message):
        _load(tmp_path, raw)


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner),
    max_leaves=6,
)


@st.composite
def _edited(draw: st.DrawFn, document: dict[str, Any]) -> dict[str, Any]:
    """The document with one value somewhere in it replaced by any JSON value."""
    edited = json.loads(json.dumps(document))
    node: Any = edited
    while True:
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        key = draw(st.sampled_from(keys))
        if isinstance(node[key], dict | list) and node[key] and draw(st.booleans()):
            node = node[key]
            continue
        node[key] = draw(JSON_VALUES)
        return edited


# C4: any one edit of a mission file
@given(_edited(json.loads(PAPER)))
def test_any_one_edit_of_a_mission_file_loads_or_is_refused_in_words(edited: dict) -> None:
    try:  # any other exception fails the test
        Mission.model_validate_json(json.dumps(edited))
    except ValidationError as exc:  # the loader turns exactly these into MissionFileError
        assert exc.errors() and str(exc).strip()


# C5: any one edit of a robot file
@given(_edited(ROBOT))
def test_any_one_edit_of_a_robot_file_gives_a_possible_robot_or_says_why(edited: dict) -> None:
    try:
        robot = RobotConfig.model_validate_json(json.dumps(edited))
    except ValidationError as exc:  # any other exception fails the test
        assert exc.errors() and str(exc).strip()
        return
    margin = robot.edge_margin_mm  # a robot that loads has a workspace and its home in it
    assert robot.tension_min_n < robot.tension_max_n
    assert 2 * margin < min(robot.frame_width_mm, robot.frame_height_mm)
    assert margin <= robot.home_x_mm <= robot.frame_width_mm - margin
    assert margin <= robot.home_y_mm <= robot.frame_height_mm - margin


# C6: a robot file whose geometry is impossible
@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("tension_min_n", 500.0, r"tension_min_n \(500.0 N\) must be below tension_max_n"),
        ("edge_margin_mm", 750.0, "edge_margin_mm .* leaves no workspace"),
        ("home_y_mm", 1450.0, r"home \(1000.0, 1450.0\) mm is outside the frame"),
        ("frame_height_mm", 0.0, "frame_height_mm: Input should be greater than 0"),
    ],
)
def test_an_impossible_robot_file_names_the_field(
    tmp_path: Path, field: str, value: float, message: str
) -> None:
    with pytest.raises(MissionFileError, match=message):
        _load(tmp_path, json.dumps({**ROBOT, field: value}).encode(), RobotConfig)


# C7: a mission that loads but whose plan could not be held
def _slow(profile: dict[str, Any], dwell_s: float = 0.0, rate_hz: float = 1000.0) -> Mission:
    return Mission.model_validate(
        {
            "name": "slow",
            "waypoints": [
                {"x_mm": 500, "y_mm": 500, "dwell_s": dwell_s},
                {"x_mm": 1500, "y_mm": 1000, "dwell_s": dwell_s},
            ],
            "profile": profile,
            "control_rate_hz": rate_hz,
        }
    )


@pytest.mark.parametrize(
    ("mission", "field", "message"),
    [
        (
            _slow({"kind": "equal_thirds", "v_max_mm_s": 1e-300, "a_max_mm_s2": 1}),
            "profile",
            "segment 0 would never end",
        ),
        (
            _slow({"kind": "trapezoid", "v_max_mm_s": 1e4, "a_max_mm_s2": 1e-310}),
            "profile",
            "the mission would need .* samples",
        ),
        (
            _slow({"kind": "trapezoid", "v_max_mm_s": 0.01, "a_max_mm_s2": 0.01}),
            "profile",
            "raise the profile's limits",
        ),
        (_slow({"kind": "time_optimal", "v_max_mm_s": 1e-6}), "profile", "samples"),
        (
            _slow({"kind": "trapezoid", "v_max_mm_s": 200, "a_max_mm_s2": 200}, 3600, 10_000),
            "waypoints",
            "shorten the dwells",
        ),
    ],
)
def test_a_plan_too_long_to_hold_is_refused_before_it_is_built(
    mission: Mission, field: str, message: str
) -> None:
    with pytest.raises(InputError, match=message) as info:
        plan_mission(mission, raise_on_violation=False)
    assert info.value.field == field


def test_the_longest_plan_allowed_is_still_planned() -> None:
    # 1000 mm at 0.51 mm/s: about 1960 s, 1.96 M samples at 1 kHz, just under the budget.
    mission = Mission.model_validate(
        {
            "name": "long",
            "waypoints": [{"x_mm": 500, "y_mm": 500}, {"x_mm": 1500, "y_mm": 500}],
            "profile": {"kind": "trapezoid", "v_max_mm_s": 0.51, "a_max_mm_s2": 100},
            "control_rate_hz": 1000,
        }
    )
    plan = plan_mission(mission, raise_on_violation=False)
    assert MAX_PLAN_SAMPLES * 0.95 < plan.t_s.size <= MAX_PLAN_SAMPLES
