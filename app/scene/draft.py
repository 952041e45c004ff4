"""The draft mission the operators edit together, with undo and redo of every edit.

There is one draft at a time, shared by every client of the scene. It is a sequence of
immutable ``DraftState`` values: every edit validates its input (finite, in range, a pose
the platform can hold), builds the next state and pushes the previous one on the undo
stack. A refused edit raises ``DraftError`` with the reason in words and changes nothing.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from pydantic import BaseModel, ValidationError

from app.missions.store import MissionNameError, validate_mission_name
from app.scene.errors import SceneError
from cdpr_core import MAX_WAYPOINTS, Mission, ProfileSpec, RobotConfig, Waypoint, pose_problems
from cdpr_core.mission import NEEDED_LIMITS, field_bounds, max_length_of
from cdpr_core.mission import PROFILE_KINDS as MISSION_PROFILE_KINDS

# Every limit below is the mission model's own (cdpr_core.mission), read from its fields:
# the draft refuses in words what the model would refuse, and can never drift from it.
PROFILE_KINDS: tuple[str, ...] = MISSION_PROFILE_KINDS
# The limits each kind uses; time_optimal uses v_max and a_max only when asked to.
KIND_LIMITS: dict[str, tuple[str, ...]] = {kind: n for kind, n in NEEDED_LIMITS.items()}
# name -> (words, unit) as the panel says them; the highest value is the model's.
_LIMIT_WORDS: dict[str, tuple[str, str]] = {
    "v_max_mm_s": ("v_max", "mm/s"),
    "a_max_mm_s2": ("a_max", "mm/s^2"),
    "j_max_mm_s3": ("j_max", "mm/s^3"),
}


def _range(model: type[BaseModel], name: str) -> tuple[float, float]:
    low, high = field_bounds(model, name)
    if low is None or high is None:
        raise TypeError(f"{model.__name__}.{name} has no bounds for the draft to take")
    return low, high


# name -> (words, highest value, unit); every limit must be above 0
LIMIT_RANGES: dict[str, tuple[str, float, str]] = {
    name: (words, _range(ProfileSpec, name)[1], unit)
    for name, (words, unit) in _LIMIT_WORDS.items()
}
DWELL_MAX_S = _range(Waypoint, "dwell_s")[1]
COORDINATE_RANGE_MM = _range(Waypoint, "x_mm")  # a typo beyond, not a place (the model's)
LABEL_MAX = max_length_of(Waypoint, "label")
HISTORY_LIMIT = 500


class DraftError(SceneError):
    """An edit of the draft that was refused; the message says why."""


@dataclass(frozen=True)
class DraftWaypoint:
    """One defect to visit."""

    label: str
    x_mm: float
    y_mm: float
    dwell_s: float


@dataclass(frozen=True)
class ProfileChoice:
    """The profile as the panel shows it: every limit has a value, the kind picks which count."""

    kind: str = "trapezoid"
    v_max_mm_s: float = 200.0
    a_max_mm_s2: float = 200.0
    j_max_mm_s3: float = 2000.0
    platform_limits: bool = False  # time_optimal: also limit the platform by v_max, a_max

    def used_limits(self) -> tuple[str, ...]:
        if self.kind == "time_optimal" and self.platform_limits:
            return ("v_max_mm_s", "a_max_mm_s2")
        return KIND_LIMITS.get(self.kind, ("v_max_mm_s", "a_max_mm_s2"))

    def to_spec(self) -> ProfileSpec:
        values = {name: float(getattr(self, name)) for name in self.used_limits()}
        try:
            return ProfileSpec(kind=self.kind, **values)
        except ValidationError as exc:
            raise DraftError(f"the profile is not valid: {_words(exc)}") from exc

    @classmethod
    def from_spec(cls, spec: ProfileSpec, base: ProfileChoice | None = None) -> ProfileChoice:
        base = base or cls()
        values: dict[str, Any] = {"kind": spec.kind}
        for name in ("v_max_mm_s", "a_max_mm_s2", "j_max_mm_s3"):
            value = getattr(spec, name, None)
            if value is not None:
                values[name] = float(value)
        if spec.kind == "time_optimal":
            values["platform_limits"] = spec.v_max_mm_s is not None
        return replace(base, **values)


@dataclass(frozen=True)
class DraftState:
    """The whole draft: name, waypoints in visiting order, profile, defaults."""

    name: str = "draft"
    waypoints: tuple[DraftWaypoint, ...] = ()
    profile: ProfileChoice = field(default_factory=ProfileChoice)
    dwell_default_s: float = 2.0
    control_rate_hz: float = 1000.0
    opened_version: str | None = None  # version of the saved file this draft was opened from

    def to_mission(self) -> Mission:
        """The draft as a mission; DraftError when it cannot be one (no waypoints, ...)."""
        if not self.waypoints:
            raise DraftError("the draft has no waypoints: click the wall to add defects")
        try:
            return Mission(
                name=self.name,
                waypoints=[
                    Waypoint(x_mm=w.x_mm, y_mm=w.y_mm, dwell_s=w.dwell_s, label=w.label or None)
                    for w in self.waypoints
                ],
                profile=self.profile.to_spec(),
                control_rate_hz=self.control_rate_hz,
            )
        except ValidationError as exc:
            raise DraftError(f"the draft is not a valid mission: {_words(exc)}") from exc

    @classmethod
    def from_mission(
        cls, mission: Mission, version: str | None = None, base: DraftState | None = None
    ) -> DraftState:
        base = base or cls()
        waypoints = tuple(
            DraftWaypoint(
                label=w.label or "",
                x_mm=float(w.frame_mm[0]),
                y_mm=float(w.frame_mm[1]),
                dwell_s=float(w.dwell_s),
            )
            for w in mission.waypoints
        )
        return replace(
            base,
            name=mission.name,
            waypoints=waypoints,
            profile=ProfileChoice.from_spec(mission.profile, base.profile),
            control_rate_hz=float(mission.control_rate_hz),
            opened_version=version,
        )


def _words(exc: ValidationError) -> str:
    parts = []
    for err in exc.errors()[:5]:
        where = ".".join(str(p) for p in err.get("loc", ()))
        parts.append(f"{where}: {err.get('msg', 'invalid')}" if where else str(err.get("msg")))
    return "; ".join(parts)


def finite_number(value: Any, what: str, unit: str, low: float, high: float) -> float:
    """value as a float in [low, high]; DraftError naming ``what`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DraftError(f"{what} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise DraftError(f"{what} must be a finite number, got {number}")
    if not low <= number <= high:
        raise DraftError(f"{what} must be between {low:g} and {high:g} {unit}, got {number:g}")
    return number


def positive_number(value: Any, what: str, unit: str, high: float) -> float:
    number = finite_number(value, what, unit, 0.0, high)
    if number <= 0:
        raise DraftError(f"{what} must be above 0 {unit}, got {number:g}")
    return number


def clean_label(value: Any) -> str:
    if not isinstance(value, str):
        raise DraftError(f"a label must be text, got {value!r}")
    label = value.strip()
    if len(label) > LABEL_MAX:
        raise DraftError(f"a label is at most {LABEL_MAX} characters, got {len(label)}")
    if any(not ch.isprintable() for ch in label):
        raise DraftError("a label must not contain control characters")
    return label


class Draft:
    """The shared draft with its history. Thread-safe; listeners hear every change."""

    def __init__(self, robot: RobotConfig, state: DraftState | None = None) -> None:
        self.robot = robot
        self._state = state or DraftState()
        self._undo: list[DraftState] = []
        self._redo: list[DraftState] = []
        self._lock = threading.RLock()
        self._listeners: list[Callable[[DraftState], None]] = []

    # -- reading ---------------------------------------------------------------------------

    @property
    def state(self) -> DraftState:
        with self._lock:
            return self._state

    @property
    def can_undo(self) -> bool:
        with self._lock:
            return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        with self._lock:
            return bool(self._redo)

    def on_change(self, listener: Callable[[DraftState], None]) -> None:
        self._listeners.append(listener)

    # -- checks ------------------------------------------------------------------------------

    def check_pose(self, x_mm: Any, y_mm: Any) -> tuple[float, float]:
        """(x, y) as floats when the platform can hold still there; DraftError saying why not."""
        x = finite_number(x_mm, "x", "mm", *COORDINATE_RANGE_MM)
        y = finite_number(y_mm, "y", "mm", *COORDINATE_RANGE_MM)
        problems = pose_problems(self.robot, x, y)
        if problems:
            raise DraftError("the platform cannot hold still there: " + "; ".join(problems))
        return x, y

    def _index(self, state: DraftState, index: Any) -> int:
        if isinstance(index, bool) or not isinstance(index, int):
            raise DraftError(f"a waypoint number must be an integer, got {index!r}")
        if not 0 <= index < len(state.waypoints):
            raise DraftError(
                f"there is no waypoint {index + 1}: the draft has {len(state.waypoints)}"
            )
        return index

    # -- edits -------------------------------------------------------------------------------

    def _edit(self, change: Callable[[DraftState], DraftState]) -> DraftState:
        """Apply ``change`` to the current state under the lock; tell listeners outside it."""
        with self._lock:
            new = change(self._state)
            if new == self._state:
                return new
            self._undo.append(self._state)
            del self._undo[:-HISTORY_LIMIT]
            self._redo.clear()
            self._state = new
        self._notify(new)
        return new

    def _notify(self, state: DraftState) -> None:
        for listener in list(self._listeners):
            listener(state)

    def add(self, x_mm: Any, y_mm: Any, label: str | None = None, dwell_s: Any = None) -> int:
        """Append a waypoint at (x, y); returns its index. Refused outside the feasible area."""
        x, y = self.check_pose(x_mm, y_mm)
        name = None if label is None else clean_label(label)

        def change(state: DraftState) -> DraftState:
            if len(state.waypoints) >= MAX_WAYPOINTS:
                raise DraftError(f"a mission has at most {MAX_WAYPOINTS} waypoints")
            dwell = state.dwell_default_s if dwell_s is None else dwell_s
            point = DraftWaypoint(
                label=name if name is not None else self._next_label(state),
                x_mm=x,
                y_mm=y,
                dwell_s=finite_number(dwell, "dwell", "s", 0.0, DWELL_MAX_S),
            )
            return replace(state, waypoints=(*state.waypoints, point))

        return len(self._edit(change).waypoints) - 1

    @staticmethod
    def _next_label(state: DraftState) -> str:
        taken = {w.label for w in state.waypoints}
        n = len(state.waypoints) + 1
        while f"D{n}" in taken:
            n += 1
        return f"D{n}"

    def _change_point(
        self, index: Any, update: Callable[[DraftWaypoint], DraftWaypoint]
    ) -> DraftState:
        def change(state: DraftState) -> DraftState:
            i = self._index(state, index)
            points = list(state.waypoints)
            points[i] = update(points[i])
            return replace(state, waypoints=tuple(points))

        return self._edit(change)

    def move_to(self, index: Any, x_mm: Any, y_mm: Any) -> DraftState:
        """Put waypoint ``index`` at (x, y) (a drag or typed coordinates)."""
        x, y = self.check_pose(x_mm, y_mm)
        return self._change_point(index, lambda p: replace(p, x_mm=x, y_mm=y))

    def set_field(self, index: Any, name: str, value: Any) -> DraftState:
        """Edit one field of one waypoint: 'label', 'x_mm', 'y_mm' or 'dwell_s'."""
        if name == "label":
            label = clean_label(value)
            return self._change_point(index, lambda p: replace(p, label=label))
        if name == "dwell_s":
            dwell = finite_number(value, "dwell", "s", 0.0, DWELL_MAX_S)
            return self._change_point(index, lambda p: replace(p, dwell_s=dwell))
        if name in ("x_mm", "y_mm"):
            point = self.state.waypoints[self._index(self.state, index)]
            x = value if name == "x_mm" else point.x_mm
            y = value if name == "y_mm" else point.y_mm
            return self.move_to(index, x, y)
        raise DraftError(f"a waypoint has no field '{name}' (label, x_mm, y_mm, dwell_s)")

    def delete(self, index: Any) -> DraftState:
        def change(state: DraftState) -> DraftState:
            i = self._index(state, index)
            return replace(state, waypoints=state.waypoints[:i] + state.waypoints[i + 1 :])

        return self._edit(change)

    def move(self, index: Any, offset: int) -> int:
        """Move waypoint ``index`` up (offset -1) or down (+1) the visiting order; new index."""
        moved_to = 0

        def change(state: DraftState) -> DraftState:
            nonlocal moved_to
            i = self._index(state, index)
            j = i + offset
            if not 0 <= j < len(state.waypoints):
                where = "first" if j < 0 else "last"
                raise DraftError(f"waypoint {i + 1} is already the {where}")
            points = list(state.waypoints)
            points[i], points[j] = points[j], points[i]
            moved_to = j
            return replace(state, waypoints=tuple(points))

        self._edit(change)
        return moved_to

    def reorder(self, order: Any) -> DraftState:
        """Visit the waypoints in ``order`` (indices, the first waypoint first: the fastest
        order of the plan service); one edit, undone like any other."""

        def change(state: DraftState) -> DraftState:
            n = len(state.waypoints)
            whole = isinstance(order, list | tuple) and all(type(i) is int for i in order)
            if not whole or sorted(order) != list(range(n)):
                raise DraftError(f"an order names every one of the {n} waypoints once")
            if n and order[0] != 0:
                raise DraftError("the first waypoint stays first: it is the start")
            return replace(state, waypoints=tuple(state.waypoints[i] for i in order))

        return self._edit(change)

    def clear(self) -> DraftState:
        return self._edit(lambda state: replace(state, waypoints=()))

    def set_name(self, name: Any) -> DraftState:
        if not isinstance(name, str):
            raise DraftError(f"a mission name must be text, got {name!r}")
        try:
            clean = validate_mission_name(name.strip())
        except MissionNameError as exc:
            raise DraftError(exc.reason) from exc
        return self._edit(
            lambda state: (
                state if state.name == clean else replace(state, name=clean, opened_version=None)
            )
        )

    def set_profile(self, **changes: Any) -> DraftState:
        """Change the profile: kind, v_max_mm_s, a_max_mm_s2, j_max_mm_s3, platform_limits."""
        clean: dict[str, Any] = {}
        for name, value in changes.items():
            if name == "kind":
                if value not in PROFILE_KINDS:
                    raise DraftError(
                        f"unknown profile '{value}': choose one of {', '.join(PROFILE_KINDS)}"
                    )
                clean[name] = value
            elif name in LIMIT_RANGES:
                words, high, unit = LIMIT_RANGES[name]
                clean[name] = positive_number(value, words, unit, high)
            elif name == "platform_limits":
                clean[name] = bool(value)
            else:
                raise DraftError(f"a profile has no setting '{name}'")
        return self._edit(lambda state: replace(state, profile=replace(state.profile, **clean)))

    def set_dwell_default(self, value: Any) -> DraftState:
        dwell = finite_number(value, "the default dwell", "s", 0.0, DWELL_MAX_S)
        return self._edit(lambda state: replace(state, dwell_default_s=dwell))

    def load(self, state: DraftState) -> DraftState:
        """Replace the whole draft (open a saved mission); undoable like any edit."""
        return self._edit(lambda _: state)

    def mark_saved(self, version: str) -> None:
        """Remember the saved file's version (not an edit: no history entry)."""
        with self._lock:
            self._state = replace(self._state, opened_version=version)
            state = self._state
        self._notify(state)

    # -- history -----------------------------------------------------------------------------

    def undo(self) -> DraftState:
        with self._lock:
            if not self._undo:
                raise DraftError("nothing to undo")
            self._redo.append(self._state)
            self._state = self._undo.pop()
            state = self._state
        self._notify(state)
        return state

    def redo(self) -> DraftState:
        with self._lock:
            if not self._redo:
                raise DraftError("nothing to redo")
            self._undo.append(self._state)
            self._state = self._redo.pop()
            state = self._state
        self._notify(state)
        return state
