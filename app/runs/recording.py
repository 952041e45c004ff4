"""What a run's record gets from the cycles: ``Recording``.

It holds what the run store and the report need: drive time zero of the run, its progress
over the mission's samples, the defects to capture and those captured. It never looks at
the drive's sequence numbers (that is ``StreamPosition``): only at mission sample numbers.
This is the part of a run the web process will keep when the cycle moves to the drive
link process, fed from its snapshot stream.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray


@dataclass
class Recording:
    captures: dict[int, dict[str, Any]]  # mission sample -> the defect captured there
    n_samples: int  # the mission's samples: progress is the last one run over the last one
    t0_s: float = 0.0  # drive time of the run's start: record times count from here
    progress: float = 0.0  # 0..1, never goes back
    captured: set[int] = field(default_factory=set)

    def ran_samples(self, samples: NDArray[np.int64]) -> None:
        """The drive ran these mission samples: progress moves on to the furthest."""
        if samples.size:
            furthest = float(samples.max()) / max(self.n_samples - 1, 1)
            self.progress = max(self.progress, furthest)

    def pending_captures(self) -> list[int]:
        """Mission samples of defects not yet captured."""
        return [sample for sample in self.captures if sample not in self.captured]

    def take_capture(self, sample: int) -> dict[str, Any] | None:
        """The defect to capture at ``sample``, once: None when it was taken already."""
        if sample in self.captured:
            return None
        self.captured.add(sample)
        return self.captures[sample]

    def complete(self) -> None:
        self.progress = 1.0
