"""The shared draft: validated edits, refusals in words, undo and redo of every edit."""

from __future__ import annotations

import math
import threading
from typing import Any

import pytest
from pydantic import BaseModel, ValidationError

from app.scene.draft import PROFILE_KINDS, Draft, DraftError, DraftState, ProfileChoice
from cdpr_core import Mission, ProfileSpec, RobotConfig, Waypoint, plan_id_for
from cdpr_core.mission import field_bounds


@pytest.fixture
def draft(robot: RobotConfig) -> Draft:
    return Draft(robot)


def points(draft: Draft) -> list[tuple[float, float]]:
    return [(w.x_mm, w.y_mm) for w in draft.state.waypoints]


def test_a_click_inside_the_feasible_area_adds_a_labelled_waypoint(draft: Draft) -> None:
    assert draft.add(1000.0, 800.0) == 0
    assert draft.add(1500.0, 1000.0) == 1
    state = draft.state
    assert points(draft) == [(1000.0, 800.0), (1500.0, 1000.0)]
    assert [w.label for w in state.waypoints] == ["D1", "D2"]
    assert all(w.dwell_s == state.dwell_default_s for w in state.waypoints)


def test_a_click_where_a_cable_would_go_slack_says_which_and_by_how_much(draft: Draft) -> None:
    with pytest.raises(DraftError, match=r"T3 would be -?\d+\.\d N, below the 5 N minimum"):
        draft.add(150.0, 150.0)
    assert draft.state.waypoints == ()
    assert not draft.can_undo


@pytest.mark.parametrize(
    ("x", "y", "words"),
    [
        (1000.0, 1450.0, "keep-out band"),
        (1000.0, 1450.0, "above the 200 N maximum"),
        (-5.0, 700.0, "outside the 2000 x 1500 mm frame"),
        (math.nan, 700.0, "finite"),
        (1000.0, math.inf, "finite"),
        ("1000", 700.0, "must be a number"),
        (True, 700.0, "must be a number"),
    ],
)
def test_refused_points_say_why(draft: Draft, x: Any, y: Any, words: str) -> None:
    with pytest.raises(DraftError, match=words):
        draft.add(x, y)


def test_every_field_is_editable_and_validated(draft: Draft) -> None:
    draft.add(1000.0, 800.0)
    draft.set_field(0, "label", "  tube 14 crack ")
    draft.set_field(0, "dwell_s", 3.5)
    draft.set_field(0, "x_mm", 1100.0)
    draft.set_field(0, "y_mm", 900.0)
    w = draft.state.waypoints[0]
    assert (w.label, w.x_mm, w.y_mm, w.dwell_s) == ("tube 14 crack", 1100.0, 900.0, 3.5)
    for field, value, words in [
        ("dwell_s", -1.0, "between 0 and 3600"),
        ("dwell_s", math.nan, "finite"),
        ("label", "a\x00b", "control characters"),
        ("label", "x" * 101, "at most 100"),
        ("x_mm", 20.0, "keep-out band"),
        ("speed", 1.0, "no field 'speed'"),
    ]:
        with pytest.raises(DraftError, match=words):
            draft.set_field(0, field, value)
    assert draft.state.waypoints[0] == w  # a refusal changes nothing
    with pytest.raises(DraftError, match="no waypoint 3"):
        draft.set_field(2, "dwell_s", 1.0)


def test_delete_and_reorder(draft: Draft) -> None:
    for x in (600.0, 1000.0, 1400.0):
        draft.add(x, 800.0)
    assert draft.move(0, 1) == 1
    assert [p[0] for p in points(draft)] == [1000.0, 600.0, 1400.0]
    assert draft.move(2, -1) == 1
    assert [p[0] for p in points(draft)] == [1000.0, 1400.0, 600.0]
    with pytest.raises(DraftError, match="already the first"):
        draft.move(0, -1)
    with pytest.raises(DraftError, match="already the last"):
        draft.move(2, 1)
    draft.delete(1)
    assert [p[0] for p in points(draft)] == [1000.0, 600.0]


def test_undo_and_redo_walk_every_edit_back_and_forth(draft: Draft) -> None:
    history: list[DraftState] = [draft.state]

    def edit(action: Any) -> None:
        action()
        history.append(draft.state)

    edit(lambda: draft.add(1000.0, 800.0))
    edit(lambda: draft.add(1400.0, 900.0))
    edit(lambda: draft.set_field(1, "dwell_s", 4.0))
    edit(lambda: draft.move(1, -1))
    edit(lambda: draft.move_to(0, 1300.0, 950.0))
    edit(lambda: draft.set_profile(kind="equal_thirds", v_max_mm_s=150.0))
    edit(lambda: draft.set_dwell_default(1.0))
    edit(lambda: draft.set_name("wall_7"))
    edit(lambda: draft.delete(0))
    edit(lambda: draft.clear())
    for expected in reversed(history[:-1]):
        assert draft.undo() == expected
    with pytest.raises(DraftError, match="nothing to undo"):
        draft.undo()
    for expected in history[1:]:
        assert draft.redo() == expected
    with pytest.raises(DraftError, match="nothing to redo"):
        draft.redo()


def test_a_new_edit_after_undo_drops_the_redo_branch(draft: Draft) -> None:
    draft.add(1000.0, 800.0)
    draft.add(1200.0, 800.0)
    draft.undo()
    assert draft.can_redo
    draft.add(1300.0, 900.0)
    assert not draft.can_redo
    assert points(draft) == [(1000.0, 800.0), (1300.0, 900.0)]


def test_an_edit_that_changes_nothing_is_not_in_the_history(draft: Draft) -> None:
    draft.add(1000.0, 800.0)
    draft.set_field(0, "dwell_s", draft.state.waypoints[0].dwell_s)
    draft.undo()
    assert draft.state.waypoints == ()


def test_profiles_offer_every_kind_the_engine_knows(draft: Draft) -> None:
    assert {"trapezoid", "equal_thirds"} <= set(PROFILE_KINDS)
    for kind in PROFILE_KINDS:
        draft.set_profile(kind=kind)
        spec = draft.state.profile.to_spec()
        assert spec.kind == kind
    with pytest.raises(DraftError, match="unknown profile 'sine'"):
        draft.set_profile(kind="sine")
    with pytest.raises(DraftError, match="v_max must be above 0"):
        draft.set_profile(v_max_mm_s=0.0)
    with pytest.raises(DraftError, match="a_max must be between 0 and 100000"):
        draft.set_profile(a_max_mm_s2=1e9)
    with pytest.raises(DraftError, match="no setting 'jerk'"):
        draft.set_profile(jerk=1.0)


@pytest.mark.skipif("time_optimal" not in PROFILE_KINDS, reason="engine without time_optimal")
def test_time_optimal_uses_the_platform_limits_only_when_asked() -> None:
    plain = ProfileChoice(kind="time_optimal").to_spec()
    assert plain.v_max_mm_s is None
    limited = ProfileChoice(kind="time_optimal", platform_limits=True).to_spec()
    assert limited.v_max_mm_s == 200.0


def test_a_saved_mission_opens_as_the_same_mission(
    draft: Draft, paper_mission: Mission, robot: RobotConfig
) -> None:
    draft.load(DraftState.from_mission(paper_mission, version="abc"))
    again = draft.state.to_mission()
    assert again.name == paper_mission.name
    assert plan_id_for(again, robot) == plan_id_for(paper_mission, robot)
    assert draft.state.opened_version == "abc"
    draft.undo()
    assert draft.state.waypoints == ()


def test_names_must_be_file_names(draft: Draft) -> None:
    draft.set_name("wall-7_east")
    for bad in ("../etc", "robot", "", "a b"):
        with pytest.raises(DraftError):
            draft.set_name(bad)
    assert draft.state.name == "wall-7_east"


def test_an_empty_draft_is_not_a_mission(draft: Draft) -> None:
    with pytest.raises(DraftError, match="no waypoints"):
        draft.state.to_mission()


def test_listeners_hear_each_change_outside_the_lock(draft: Draft) -> None:
    heard: list[int] = []

    def listener(state: DraftState) -> None:
        # Another thread can edit while we listen: the draft's lock is not held here.
        worker = threading.Thread(target=lambda: draft.state)
        worker.start()
        worker.join(timeout=2)
        assert not worker.is_alive()
        heard.append(len(state.waypoints))

    draft.on_change(listener)
    draft.add(1000.0, 800.0)
    draft.add(1100.0, 800.0)
    draft.undo()
    assert heard == [1, 2, 1]


@pytest.mark.parametrize(
    ("setting", "model", "field"),
    [
        ("v_max_mm_s", ProfileSpec, "v_max_mm_s"),
        ("a_max_mm_s2", ProfileSpec, "a_max_mm_s2"),
        ("j_max_mm_s3", ProfileSpec, "j_max_mm_s3"),
        ("dwell", Waypoint, "dwell_s"),
    ],
)
def test_the_drafts_limits_are_the_mission_models(
    draft: Draft, setting: str, model: type[BaseModel], field: str
) -> None:
    """Change a bound in cdpr_core.mission and the draft follows: the model's highest value
    is accepted, the next float above it refused in words, as the model refuses it."""
    high = field_bounds(model, field)[1]
    assert high is not None
    above = math.nextafter(high, math.inf)
    valid: dict[str, Any] = (
        {"x_mm": 1.0, "y_mm": 1.0}
        if model is Waypoint
        else {"kind": "s_curve", "v_max_mm_s": 1.0, "a_max_mm_s2": 1.0, "j_max_mm_s3": 1.0}
    )
    model.model_validate({**valid, field: high})
    with pytest.raises(ValidationError) as refused:
        model.model_validate({**valid, field: above})
    assert [e["loc"] for e in refused.value.errors()] == [(field,)]
    draft.add(1000.0, 800.0)
    if setting == "dwell":
        draft.set_field(0, "dwell_s", high)
        with pytest.raises(DraftError, match=f"between 0 and {high:g}"):
            draft.set_field(0, "dwell_s", above)
        return
    kind = "s_curve" if setting == "j_max_mm_s3" else "trapezoid"
    draft.set_profile(kind=kind, **{setting: high})
    draft.state.profile.to_spec()  # the model takes the draft's highest value
    with pytest.raises(DraftError, match="between 0 and"):
        draft.set_profile(**{setting: above})
