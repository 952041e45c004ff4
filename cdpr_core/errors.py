"""The engine's error hierarchy, drawn once here.

    CdprError                  base of every error the engine raises on purpose
    ├── InputError             bad input: carries the field path and the reason
    │   ├── MissionFileError   a mission or robot file that cannot be read (carries the path)
    │   └── PlanTooLargeError  a plan with more samples than may be held (carries both counts)
    ├── KinematicsError        lengths no pose can have (circles that do not meet)
    └── PlanningError          an infeasible mission: carries every Violation found

Expected outcomes of planning are values (`Violation`), not exceptions; a
`PlanningError` only bundles them when the caller asked for a feasible plan.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from cdpr_core.planner import Plan


class CdprError(Exception):
    """Base of every error the engine raises on purpose."""


@dataclass(frozen=True)
class FieldProblem:
    """One bad field: its dotted path (``waypoints.3.x_mm``) and the reason in words."""

    field: str
    reason: str

    def __str__(self) -> str:
        return f"{self.field}: {self.reason}" if self.field else self.reason


class InputError(CdprError, ValueError):
    """Bad input. ``problems`` lists every bad field with its reason."""

    def __init__(self, problems: Sequence[FieldProblem] | str, field: str = "") -> None:
        if isinstance(problems, str):
            problems = [FieldProblem(field, problems)]
        self.problems: list[FieldProblem] = list(problems)
        super().__init__("; ".join(str(p) for p in self.problems))

    @property
    def field(self) -> str:
        return self.problems[0].field if self.problems else ""


class MissionFileError(InputError):
    """A mission or robot file that cannot be read or does not validate."""

    def __init__(self, path: str, problems: Sequence[FieldProblem] | str) -> None:
        self.path = path
        super().__init__(problems)
        self.args = (f"{path}: {self.args[0]}",)

    def __reduce__(self) -> tuple[Any, ...]:  # rebuilt from its fields, not from its message
        return (type(self), (self.path, self.problems))


class PlanTooLargeError(InputError):
    """A mission whose plan would hold more samples than allowed, refused before planning.

    ``n_samples`` the plan would need (may be infinite); ``max_samples`` allowed.
    """

    def __init__(
        self, message: str, field: str = "", *, n_samples: float, max_samples: int
    ) -> None:
        self.n_samples = n_samples
        self.max_samples = max_samples
        super().__init__(message, field)

    def __reduce__(self) -> tuple[Any, ...]:  # it crosses from the planning worker process
        reason = self.problems[0].reason
        return (_rebuild_too_large, (reason, self.field, self.n_samples, self.max_samples))


def _rebuild_too_large(
    message: str, field: str, n_samples: float, max_samples: int
) -> PlanTooLargeError:
    return PlanTooLargeError(message, field, n_samples=n_samples, max_samples=max_samples)


class KinematicsError(CdprError, ValueError):
    """Cable lengths that no pose inside the frame can have.

    ``samples`` holds the indices of the offending rows.
    """

    def __init__(self, message: str, samples: Sequence[int] = ()) -> None:
        self.samples = list(samples)
        super().__init__(message)


@dataclass(frozen=True)
class Violation:
    """One broken limit in a plan: where, when, what, how much, against what.

    ``t_s`` and ``position_mm`` are those of the worst sample of a contiguous
    run of offending samples, which lasts from ``t_start_s`` to ``t_end_s``.
    """

    segment: int
    quantity: str
    value: float
    limit: float
    t_s: float
    position_mm: tuple[float, float]
    t_start_s: float
    t_end_s: float
    message: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "segment": self.segment,
            # Segment i joins waypoints i and i + 1 (after merging repeated ones).
            "from_waypoint": max(self.segment, 0),
            "to_waypoint": self.segment + 1 if self.segment >= 0 else 0,
            "quantity": self.quantity,
            "value": self.value,
            "limit": self.limit,
            "t_s": self.t_s,
            "x_mm": self.position_mm[0],
            "y_mm": self.position_mm[1],
            "t_start_s": self.t_start_s,
            "t_end_s": self.t_end_s,
            "message": self.message,
        }


@dataclass
class PlanningError(CdprError):
    """An infeasible mission. ``violations`` lists every problem; ``plan`` is the
    infeasible plan itself, so a preview can still draw it and mark the faults."""

    violations: list[Violation]
    plan: Plan | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        n = len(self.violations)
        lines = [v.message for v in self.violations[:20]]
        more = f" (and {n - 20} more)" if n > 20 else ""
        super().__init__(f"mission is infeasible: {n} violation(s){more}:\n  " + "\n  ".join(lines))

    def __str__(self) -> str:
        return str(self.args[0])

    def __reduce__(self) -> tuple[Any, ...]:  # it crosses from the planning worker process
        return (type(self), (self.violations, self.plan))
