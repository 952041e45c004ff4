"""Which profile kind and shaping reach the last sharp picture first, for one mission.

Plans the mission with each profile kind its limits can build (its own kind, trapezoid and
equal_thirds from v_max and a_max, s_curve when it has j_max, time_optimal always), each
without shaping and with ZV and ZVD, checks every plan like any other, and ranks the
feasible ones by ``time_to_last_sharp_s`` (``cdpr_core.settle``): the plan's own time plus
the waits at stops whose dwell is shorter than the settle and exposure.

Planning is the cost (a dozen plans), so this is its own call (the CLI's ``--settle``),
not part of every plan summary.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from cdpr_core.errors import CdprError, PlanningError
from cdpr_core.mission import PROFILE_KINDS, Mission
from cdpr_core.planner import plan_mission
from cdpr_core.robot import RobotConfig
from cdpr_core.settle import predict_settle

SHAPINGS: tuple[str | None, ...] = (None, "zv", "zvd")


@dataclass(frozen=True)
class SettleOption:
    """One combination: its plan's duration and time to the last sharp picture (the plan's
    end when no stop has a dwell, so no picture), or why it was refused."""

    kind: str
    shaping: str | None
    duration_s: float | None
    time_to_last_sharp_s: float | None
    extra_hold_s: float | None
    refused: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "shaping": self.shaping,
            "duration_s": self.duration_s,
            "time_to_last_sharp_s": self.time_to_last_sharp_s,
            "extra_hold_s": self.extra_hold_s,
            "refused": self.refused,
        }


def _profiles(mission: Mission) -> list[dict[str, Any]]:
    spec = mission.profile.model_dump(exclude_none=True)
    spec.pop("shaping", None)
    v, a, j = spec.get("v_max_mm_s"), spec.get("a_max_mm_s2"), spec.get("j_max_mm_s3")
    out = [spec]
    for kind in PROFILE_KINDS:
        if kind == spec["kind"]:
            continue
        if kind == "time_optimal":
            limits = {k: x for k, x in (("v_max_mm_s", v), ("a_max_mm_s2", a)) if x is not None}
            out.append({"kind": kind, **limits})
        elif v is not None and a is not None and (kind != "s_curve" or j is not None):
            extra = {"j_max_mm_s3": j} if kind == "s_curve" else {}
            out.append({"kind": kind, "v_max_mm_s": v, "a_max_mm_s2": a, **extra})
    return out


def compare_settle(mission: Mission, robot: RobotConfig) -> list[SettleOption]:
    """Every combination for ``mission`` on ``robot``, fastest to the last sharp picture
    first; refused ones (infeasible, or shaping on a pose without a mode) last, in words."""
    options = []
    for spec in _profiles(mission):
        for shaping in SHAPINGS:
            profile = spec if shaping is None else {**spec, "shaping": shaping}
            variant = mission.model_copy(update={"profile": type(mission.profile)(**profile)})
            try:
                plan = plan_mission(variant, robot)
            except PlanningError as exc:
                first = exc.violations[0]
                words = f"infeasible ({len(exc.violations)} violations): {first.message}"
                options.append(SettleOption(spec["kind"], shaping, None, None, None, words))
                continue
            except CdprError as exc:
                options.append(SettleOption(spec["kind"], shaping, None, None, None, str(exc)))
                continue
            settle = predict_settle(plan)
            last = settle.time_to_last_sharp_s
            options.append(
                SettleOption(
                    spec["kind"],
                    shaping,
                    plan.duration_s,
                    plan.duration_s if last is None else last,
                    float(settle.extra_hold_s.sum()),
                )
            )
    return sorted(
        options,
        key=lambda o: (o.time_to_last_sharp_s is None, o.time_to_last_sharp_s or 0.0),
    )


# Comparing plans about a dozen variants: a short mission's plan takes 10-20 ms, so up to
# this many waypoints the comparison stays a fraction of a second (0.2 s for the paper's).
MAX_COMPARED_WAYPOINTS = 12


def fastest_to_sharp(
    mission: Mission, robot: RobotConfig, this_plan_s: float | None
) -> dict[str, Any]:
    """Which profile kind and shaping reach the last sharp picture first, as JSON for a plan's
    answer: the winner, its figure, this plan's own figure (``this_plan_s``) and every option;
    for a mission over MAX_COMPARED_WAYPOINTS waypoints, why it was not compared."""
    n = len(mission.waypoints)
    if n > MAX_COMPARED_WAYPOINTS:
        return {
            "compared": False,
            "why": f"{n} waypoints, over the {MAX_COMPARED_WAYPOINTS} compared with each plan: "
            "python -m cdpr_core MISSION --settle compares them",
        }
    options = compare_settle(mission, robot)
    best = next((o for o in options if not o.refused), None)
    return {
        "compared": True,
        "kind": None if best is None else best.kind,
        "shaping": None if best is None else best.shaping,
        "time_to_last_sharp_s": None if best is None else best.time_to_last_sharp_s,
        "this_plan_s": this_plan_s,
        "options": [o.to_dict() for o in options],
    }
