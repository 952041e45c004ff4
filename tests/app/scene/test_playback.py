"""The animation: positions by time, and the scrubber's clock at 1x, 4x and 16x."""

from __future__ import annotations

import numpy as np
import pytest

from app.scene.playback import SPEEDS, MeasuredTrack, PlanTrack, Player, decimation
from cdpr_core import Mission, RobotConfig, plan_mission


def test_a_plan_track_starts_and_ends_on_the_waypoints(
    paper_mission: Mission, robot: RobotConfig
) -> None:
    plan = plan_mission(paper_mission, robot)
    track = PlanTrack(plan)
    assert track.duration_s == pytest.approx(plan.duration_s)
    assert track.position_at(0.0).tolist() == [200.0, 1300.0]
    assert track.position_at(track.duration_s + 5).tolist() == [200.0, 1300.0]
    assert track.position_at(-1.0).tolist() == [200.0, 1300.0]
    arrival = plan.arrival_sample[1] / plan.control_rate_hz
    assert track.position_at(arrival).tolist() == [1800.0, 1250.0]
    assert track.lengths_at(arrival) == pytest.approx(plan.cable_length_mm[plan.arrival_sample[1]])


def test_a_measured_track_interpolates_between_samples() -> None:
    track = MeasuredTrack(np.array([0.0, 1.0, 2.0]), np.array([[0, 0], [10, 0], [10, 20.0]]))
    assert track.duration_s == 2.0
    assert track.position_at(0.5).tolist() == [5.0, 0.0]
    assert track.position_at(1.5).tolist() == [10.0, 10.0]
    with pytest.raises(ValueError, match="as many times as positions"):
        MeasuredTrack(np.array([0.0]), np.zeros((2, 2)))


def test_the_player_advances_at_its_speed_and_stops_at_the_end() -> None:
    frames: list[float] = []
    player = Player(frames.append)
    player.load(10.0)
    assert frames == [0.0]
    assert player.step(1.0) is None  # paused: nothing moves
    player.play()
    assert player.step(1.0) == pytest.approx(1.0)
    player.set_speed("4x")
    assert player.step(1.0) == pytest.approx(5.0)
    player.set_speed("16x")
    assert player.step(1.0) == pytest.approx(10.0)
    assert not player.playing
    player.play()  # at the end: plays again from the start
    assert player.step(0.5) == pytest.approx(8.0)
    assert set(SPEEDS) == {"1x", "4x", "16x"}
    with pytest.raises(ValueError, match="unknown speed '2x'"):
        player.set_speed("2x")


def test_seeking_clamps_and_refuses_non_numbers() -> None:
    frames: list[float] = []
    player = Player(frames.append)
    player.load(3.0)
    assert player.seek(99.0) == 3.0
    assert player.seek(-1.0) == 0.0
    with pytest.raises(ValueError, match="finite"):
        player.seek(float("nan"))


def test_decimation_keeps_the_last_sample() -> None:
    idx = decimation(10_001, 800)
    assert idx[0] == 0 and idx[-1] == 10_000
    assert idx.size <= 801
    assert decimation(5, 800).tolist() == [0, 1, 2, 3, 4]
