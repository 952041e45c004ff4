"""A caller bounds a plan's memory: ``max_samples`` refuses a longer plan before planning it."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from cdpr_core import (
    PLAN_BYTES_PER_SAMPLE,
    InputError,
    Mission,
    PlanTooLargeError,
    RobotConfig,
    plan_mission,
)
from tests.conftest import MISSIONS

ROBOT = RobotConfig.load(MISSIONS / "robot.json")
PAPER = Mission.load(MISSIONS / "paper_example.json")


def test_bytes_per_sample_is_what_a_plan_holds() -> None:
    plan = plan_mission(PAPER, ROBOT)
    per_sample = sum(
        value.nbytes
        for value in vars(plan).values()
        if isinstance(value, np.ndarray) and value.shape[:1] == plan.t_s.shape
    )
    assert per_sample == PLAN_BYTES_PER_SAMPLE * plan.t_s.size


def test_a_plan_over_max_samples_is_refused_with_its_size_in_words() -> None:
    n = plan_mission(PAPER, ROBOT).t_s.size
    assert plan_mission(PAPER, ROBOT, max_samples=n).t_s.size == n  # exactly at the limit
    with pytest.raises(PlanTooLargeError) as caught:
        plan_mission(PAPER, ROBOT, max_samples=n - 1)
    error = caught.value
    assert isinstance(error, InputError)  # a 422 naming the field, like any bad input
    assert error.n_samples == n and error.max_samples == n - 1
    megabytes = f"{n * PLAN_BYTES_PER_SAMPLE / 1e6:.1f} MB"  # a small plan: one decimal
    assert f"would need {n:,} samples (about {megabytes}" in str(error)
    assert f"at most {n - 1:,} samples" in str(error)
    assert error.field in ("profile", "waypoints")


def test_the_refusal_crosses_a_process_boundary_intact() -> None:
    with pytest.raises(PlanTooLargeError) as caught:
        plan_mission(PAPER, ROBOT, max_samples=10)
    again = pickle.loads(pickle.dumps(caught.value))
    assert type(again) is PlanTooLargeError
    assert str(again) == str(caught.value) and again.field == caught.value.field
    assert (again.n_samples, again.max_samples) == (caught.value.n_samples, 10)
