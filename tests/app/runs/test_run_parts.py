"""A run's two parts of its own: where its setpoint stream stands (the drive's sequence
numbers to program offsets) and what its record gets (progress, captures once)."""

from __future__ import annotations

import numpy as np

from app.runs.program import Piece, Program
from app.runs.recording import Recording
from app.runs.stream_position import StreamPosition
from cdpr_core import Plan


def test_sequence_numbers_become_offsets_of_the_program_streamed(dwell_plan: Plan) -> None:
    n = dwell_plan.t_s.size
    stream = StreamPosition(Program([Piece(dwell_plan, "mission", 0, n)]))
    stream.restart(stream.program, base=500, t_s=2.0)
    sequence = np.array([-1, 499, 500, 501, 500 + n - 1, 500 + n], dtype=np.int64)
    mine, offsets = stream.offsets(sequence)
    assert mine.tolist() == [False, False, True, True, True, False]  # made up, before, after
    assert offsets[mine].tolist() == [0, 1, n - 1]
    assert not stream.at_end
    stream.ended = True  # all sent (the link says so in its chunk) ...
    stream.ran(n - 1, 9.5)  # ... and the last one ran
    assert stream.at_end and stream.fed_at_s == 9.5


def test_a_restart_counts_from_the_new_program_and_forgets_the_old_position(
    dwell_plan: Plan,
) -> None:
    n = dwell_plan.t_s.size
    stream = StreamPosition(Program([Piece(dwell_plan, "mission", 0, n)]))
    stream.ran(100, 1.0)
    stream.ended, stream.settling_since_s = True, 1.5
    rest = stream.program.remainder(100, dwell_plan.position_mm[100], dwell_plan.robot,
                                    dwell_plan.mission)  # fmt: skip
    stream.restart(rest, base=2000, t_s=3.0)
    assert (stream.last_offset, stream.ended, stream.settling_since_s) == (None, False, None)
    assert stream.offsets(np.array([2000], dtype=np.int64))[1].tolist() == [0]


def test_progress_never_goes_back_and_each_defect_is_captured_once() -> None:
    recording = Recording({50: {"label": "crack"}, 80: {"label": "bulge"}}, n_samples=101)
    recording.ran_samples(np.array([10, 60], dtype=np.int64))
    assert recording.progress == 0.6
    recording.ran_samples(np.array([20], dtype=np.int64))  # a rejoin runs earlier samples
    recording.ran_samples(np.array([], dtype=np.int64))
    assert recording.progress == 0.6
    assert recording.pending_captures() == [50, 80]
    assert recording.take_capture(50) == {"label": "crack"}
    assert recording.take_capture(50) is None
    assert recording.pending_captures() == [80]
    recording.complete()
    assert recording.progress == 1.0
