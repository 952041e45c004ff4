"""The membrane wall's appearance, as functions of wall coordinates (u along, elevation up).

The wall is drawn as a sum of separable terms, ``I(e, u) = sum_k row_k(e) * col_k(u)``:

- tubes and fins depend on u only: a tube crown is a cylinder of the wall's OD lit by
  the camera's coaxial ring light, ``albedo * cos(theta) * (standoff / depth)^2`` plus
  a specular crown stripe ``cos(theta)^60``, with ``sin(theta) = across / (od / 2)``
  and ``depth = standoff + r (1 - cos(theta))``; a fin is flat (``cos = 1``), darker,
  and ``od / 2`` deeper, so it gets ``(standoff / (standoff + od / 2))^2`` of the light;
- butt welds depend on the elevation only: a bright convex bead with a heat-tinted
  band on either side; its ripples, lines across the bead, are one more term
  ``bead(e) * ripple(u)``;
- deposits and scale are low-frequency value noise on lattices fixed to the wall
  (blotches on 30 mm cells, mottling on 8 mm cells, and ash streaks running down
  the tubes on cells 2.5 mm across by 45 mm along; smoothstep interpolation), each
  the product of an interpolation matrix along e, the seeded node values, and one
  along u.

The image is ``S * (1 + T)``: ``S``, the shading of tubes, fins and welds, is a sum of
a few rank-1 terms, and ``T``, the texture, a product of a (H x n) and an (n x W)
matrix: a few BLAS calls per capture instead of a per-pixel evaluation.

The projection is the crown plane's (``cdpr_core.camera``) for every point: the fins'
smaller scale, ``standoff / (standoff + od / 2)``, is not modelled (docs/camera.md).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cdpr_core import Wall

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]

TUBE_ALBEDO = 0.50
FIN_ALBEDO = 0.42
CROWN_SPECULAR = 0.15
SPECULAR_POWER = 60.0
OFF_WALL = 0.03  # the furnace beyond the wall's edges: nearly black
WELD_BEAD_WIDTH_MM = 10.0
WELD_BEAD_GAIN = 0.30
WELD_RIPPLE_PITCH_MM = 1.3
WELD_RIPPLE_DEPTH = 0.06
HEAT_TINT_WIDTH_MM = 6.0
HEAT_TINT_DEPTH = 0.18
# (cell along u mm, cell along the elevation mm, amplitude): deposits in blotches of a
# few cm and a finer mottling, and streaks of ash down the tubes. A texture's rank is
# the number of lattice rows a picture spans, so long cells along the elevation are
# cheap: the streaks are rendered at every pose of an exposure, the others at one.
TEXTURE_OCTAVES = ((30.0, 30.0, 0.20), (8.0, 8.0, 0.12))
STREAK_OCTAVE = (2.5, 45.0, 0.10)


def hash_unit(i: NDArray[np.int64], j: NDArray[np.int64], salt: int) -> F64:
    """Deterministic values in [-1, 1) for integer lattice nodes (i, j) (splitmix64 mix)."""
    with np.errstate(over="ignore"):
        x = (i.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)) ^ (
            j.astype(np.uint64) * np.uint64(0xC2B2AE3D27D4EB4F)
        )
        x = x ^ np.uint64(salt & 0xFFFFFFFFFFFFFFFF)
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        x = x ^ (x >> np.uint64(31))
    unit: F64 = (x >> np.uint64(11)).astype(np.float64) / float(2**52) - 1.0
    return unit


def interpolation_matrix(pos_mm: F64, cell_mm: float, first: int, count: int) -> F32:
    """(len(pos), count) smoothstep weights of lattice nodes first..first+count-1."""
    scaled = pos_mm / cell_mm
    i0 = np.floor(scaled).astype(np.int64)
    t = scaled - i0
    s = t * t * (3.0 - 2.0 * t)
    out = np.zeros((pos_mm.size, count), dtype=np.float32)
    rows = np.arange(pos_mm.size)
    out[rows, i0 - first] = 1.0 - s
    out[rows, i0 + 1 - first] = s
    return out


def node_range(lo_mm: float, hi_mm: float, cell_mm: float) -> tuple[int, int]:
    """First node index and count of the lattice covering [lo, hi]."""
    first = int(np.floor(lo_mm / cell_mm))
    return first, int(np.floor(hi_mm / cell_mm)) - first + 2


@dataclass(frozen=True)
class WallLook:
    """The appearance of one wall: its geometry, welds and texture seed."""

    wall: Wall
    weld_elevations_mm: tuple[float, ...]
    seed: int

    def tube_offset(self, u_mm: F64) -> F64:
        """Signed offset of u from the nearest tube's axis, mm (vectorized)."""
        wall = self.wall
        step = wall.u_step * wall.tube_pitch_mm
        index = np.clip(np.rint((u_mm - wall.first_axis_u_mm) / step), 0, wall.tube_count - 1)
        across: F64 = u_mm - (wall.first_axis_u_mm + index * step)
        return across

    def columns(self, u_mm: F64, standoff_mm: float) -> tuple[F32, F32]:
        """Per column: shading of tubes and fins, and the weld ripple (each (W,))."""
        wall = self.wall
        r = wall.tube_od_mm / 2
        across = self.tube_offset(u_mm)
        on_tube = np.abs(across) <= r
        cos_t = np.sqrt(np.clip(1.0 - (across / r) ** 2, 0.0, 1.0))
        depth = standoff_mm + r * (1.0 - cos_t)
        tube = (standoff_mm / depth) ** 2 * (
            TUBE_ALBEDO * cos_t + CROWN_SPECULAR * cos_t**SPECULAR_POWER
        )
        fin = FIN_ALBEDO * (standoff_mm / (standoff_mm + r)) ** 2
        on_wall = (u_mm >= 0) & (u_mm <= wall.width_mm)
        shade = np.where(on_wall, np.where(on_tube, tube, fin), OFF_WALL)
        ripple = WELD_RIPPLE_DEPTH * np.cos(2 * np.pi * u_mm / WELD_RIPPLE_PITCH_MM) * shade
        return shade.astype(np.float32), ripple.astype(np.float32)

    def rows(self, e_mm: F64) -> tuple[F32, F32]:
        """Per row: the welds' brightness factor and the bead mask of the ripples (each (H,))."""
        wall = self.wall
        factor = np.ones_like(e_mm)
        bead_mask = np.zeros_like(e_mm)
        half = WELD_BEAD_WIDTH_MM / 2
        for weld in self.weld_elevations_mm:
            d = e_mm - weld
            if not np.any(np.abs(d) < half + 3 * HEAT_TINT_WIDTH_MM):
                continue
            # A convex cap: brightest on its crown line, like the tubes under a ring light.
            bead = np.sqrt(np.clip(1.0 - (d / half) ** 2, 0.0, 1.0))
            tint = np.exp(
                -(((np.abs(d) - half - HEAT_TINT_WIDTH_MM / 2) / HEAT_TINT_WIDTH_MM) ** 2)
            )
            factor *= np.where(
                np.abs(d) <= half, 1.0 + WELD_BEAD_GAIN * bead, 1.0 - HEAT_TINT_DEPTH * tint
            )
            bead_mask = np.maximum(bead_mask, bead)
        on_wall = (e_mm >= wall.elevation_bottom_mm) & (e_mm <= wall.elevation_top_mm)
        factor = np.where(on_wall, factor, OFF_WALL / TUBE_ALBEDO)
        return factor.astype(np.float32), (bead_mask * on_wall).astype(np.float32)

    def texture_nodes(self, octave: int, u_range: tuple[int, int], e_range: tuple[int, int]) -> F32:
        """Seeded node values (n_e, n_u) of one texture octave over a window of the lattice."""
        iu = np.arange(u_range[0], u_range[0] + u_range[1], dtype=np.int64)
        ie = np.arange(e_range[0], e_range[0] + e_range[1], dtype=np.int64)
        # crc32, not hash(): str hashes change from one process to the next.
        salt = self.seed * 1_000_003 + octave * 7919 + zlib.crc32(self.wall.name.encode())
        return hash_unit(iu[None, :], ie[:, None], salt).astype(np.float32)
