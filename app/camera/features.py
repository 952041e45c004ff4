"""Local features drawn over the wall: the ground-truth defects and reference marks.

A feature covers a box in wall coordinates and, inside it, changes the wall's value
``v`` to ``v * mult + add`` (values in 0..1 of full scale). Its shape (a crack's
polyline, the pits' places and sizes) is drawn once from a generator seeded by the
file's seed and the defect's index, so every capture of it shows the same defect.

What each kind looks like under a coaxial ring light:

- crack: a dark thin polyline (0.25 mm wide) with a side branch;
- pitting: dark round pits, 0.25..1 mm radius, with a faint bright rim, in a disc;
- erosion_flat: a polished, flat, brighter ellipse on the crown, texture worn away;
- scale_patch: a dark irregular blotch with a lighter flaking edge;
- bulge: a swelling whose flanks turn away from the light (a dark ring round a
  bright centre);
- weld_defect: an undercut (a dark line along the weld toe) and pores in the bead;
- mark: a white disc, for tests and for pointing at a place.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.camera.defects import Defect
from app.camera.wall import WELD_BEAD_WIDTH_MM, hash_unit, interpolation_matrix, node_range

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
A = NDArray[Any]

CRACK_WIDTH_MM = 0.25
_DEFAULT_ORIENTATION_DEG = {"weld_defect": 0.0}  # the others run along the tube


@dataclass(frozen=True)
class Feature:
    """A drawn feature: its centre and half-extents in wall mm, and its parameters."""

    kind: str
    u_mm: float
    e_mm: float
    half_u_mm: float
    half_e_mm: float
    params: dict[str, F64]

    @property
    def box_mm(self) -> tuple[float, float, float, float]:
        """(u_lo, u_hi, e_lo, e_hi)."""
        return (
            self.u_mm - self.half_u_mm,
            self.u_mm + self.half_u_mm,
            self.e_mm - self.half_e_mm,
            self.e_mm + self.half_e_mm,
        )

    def layer(self, u_mm: F64, e_mm: F64) -> tuple[F32, F32]:
        """(mult, add), each of the broadcast shape of u_mm (1, w) and e_mm (h, 1)."""
        # Offsets are < 1 m: float32 keeps them to 0.1 um and halves the work.
        du = (u_mm - self.u_mm).astype(np.float32)
        de = (e_mm - self.e_mm).astype(np.float32)
        mult, add = _DRAW[self.kind](self, du, de)
        shape = np.broadcast_shapes(du.shape, de.shape)
        return (
            np.broadcast_to(mult, shape).astype(np.float32),
            np.broadcast_to(add, shape).astype(np.float32),
        )


def mark(u_mm: float, e_mm: float, radius_mm: float = 1.0) -> Feature:
    """A white disc at a wall point."""
    r = radius_mm + 0.5
    return Feature("mark", u_mm, e_mm, r, r, {"radius": np.array([radius_mm])})


def _window(du: A, de: A, box: tuple[float, float, float, float]) -> tuple[slice, slice]:
    """Rows and columns of the grid du (1, w) ascending, de (h, 1) descending in a box."""
    u_lo, u_hi, e_lo, e_hi = box
    u, minus_e = du[0], -de[:, 0]
    cols = slice(int(np.searchsorted(u, u_lo)), int(np.searchsorted(u, u_hi, "right")))
    rows = slice(
        int(np.searchsorted(minus_e, -e_hi)), int(np.searchsorted(minus_e, -e_lo, "right"))
    )
    return rows, cols


def _seg_distance(du: A, de: A, pts: F64, reach_mm: float) -> A:
    """Distance of grid points (du (1, w), de (h, 1)) to the polyline pts (n, 2), mm.

    Only points within reach_mm of a segment get their distance; the others keep
    reach_mm (each segment is evaluated in its own window, not over the whole grid).
    """
    best = np.full((de.shape[0], du.shape[1]), reach_mm, dtype=np.float32)
    for (a_u, a_e), (b_u, b_e) in zip(pts[:-1], pts[1:], strict=True):
        box = (
            min(a_u, b_u) - reach_mm,
            max(a_u, b_u) + reach_mm,
            min(a_e, b_e) - reach_mm,
            max(a_e, b_e) + reach_mm,
        )
        rows, cols = _window(du, de, box)
        u, e = du[:, cols] - np.float32(a_u), de[rows] - np.float32(a_e)
        su, se = np.float32(b_u - a_u), np.float32(b_e - a_e)
        t = np.clip((u * su + e * se) / max(float(su * su + se * se), 1e-12), 0, 1)
        d = np.hypot(u - t * su, e - t * se)
        np.minimum(best[rows, cols], d, out=best[rows, cols])
    return best


def _rotated(length_mm: float, orientation_deg: float, rng: np.random.Generator, n: int) -> F64:
    """A jagged polyline of n segments along the orientation, centred at 0."""
    along = np.linspace(-length_mm / 2, length_mm / 2, n + 1)
    lateral = np.cumsum(rng.normal(0.0, length_mm * 0.025, n + 1))
    lateral -= np.linspace(lateral[0], lateral[-1], n + 1)  # both tips on the axis
    c, s = math.cos(math.radians(orientation_deg)), math.sin(math.radians(orientation_deg))
    return np.stack([along * c - lateral * s, along * s + lateral * c], axis=-1)


def defect_feature(defect: Defect, u_mm: float, seed: int, index: int) -> Feature:
    """The feature of a ground-truth defect whose centre is at (u_mm, its elevation)."""
    rng = np.random.default_rng([seed, index, 0xDEFEC7])
    size = defect.size_mm
    orientation = defect.orientation_deg
    if orientation is None:
        orientation = _DEFAULT_ORIENTATION_DEG.get(defect.kind, 90.0)
    kind = defect.kind
    params: dict[str, F64]
    if kind == "crack":
        main = _rotated(size, orientation, rng, 12)
        start = main[int(rng.integers(3, 9))]
        branch = start + _rotated(size * 0.35, orientation + float(rng.choice([-35, 35])), rng, 5)
        branch -= branch[0] - start
        params = {"main": main, "branch": branch}
        pts = np.concatenate([main, branch])
    elif kind in ("pitting", "weld_defect"):
        if kind == "pitting":
            n = int(np.clip(round(size * size / 6), 8, 120))
            rho = size / 2 * np.sqrt(rng.random(n))
            phi = rng.random(n) * 2 * np.pi
            centres = np.stack([rho * np.cos(phi), rho * np.sin(phi)], axis=-1)
            radii = np.clip(rng.lognormal(math.log(0.45), 0.4, n), 0.2, 1.0)
        else:  # pores along the bead of a circumferential weld
            n = int(np.clip(round(size / 5), 3, 40))
            centres = np.stack(
                [rng.uniform(-size / 2, size / 2, n), rng.normal(0.0, WELD_BEAD_WIDTH_MM / 8, n)],
                axis=-1,
            )
            radii = np.clip(rng.lognormal(math.log(0.5), 0.35, n), 0.25, 1.2)
        params = {"centres": centres, "radii": radii}
        pts = centres
        if kind == "weld_defect":
            toe = WELD_BEAD_WIDTH_MM / 2 + 0.3  # undercut at the upper toe
            undercut = _rotated(size, 0.0, rng, 8) * np.array([1.0, 0.15]) + np.array([0.0, toe])
            params["undercut"] = undercut
            pts = np.concatenate([centres, undercut])
    elif kind == "erosion_flat":
        params = {"axes": np.array([size / 2, size / 5]), "angle": np.array([orientation])}
        pts = np.array([[-size / 2, -size / 2], [size / 2, size / 2]])
    elif kind == "scale_patch":
        harmonics = rng.normal(0.0, 0.12, (2, 5)) / np.arange(1, 6)
        params = {"harmonics": harmonics, "radius": np.array([size / 2]), "salt": rng.random(1)}
        pts = np.array([[-size * 0.8, -size * 0.8], [size * 0.8, size * 0.8]])
    else:  # bulge
        params = {"sigma": np.array([size / 5, size / 2.5]), "angle": np.array([orientation])}
        # 2.2 sigma each way (exp(-4.8): under 1 % of the shading change), turned with it.
        c, s = abs(math.cos(math.radians(orientation))), abs(math.sin(math.radians(orientation)))
        along, across = 2.2 * size / 2.5, 2.2 * size / 5
        pts = np.array([[along * c + across * s, along * s + across * c]])
    margin = 1.5
    half_u = float(np.max(np.abs(pts[:, 0]))) + margin
    half_e = float(np.max(np.abs(pts[:, 1]))) + margin
    return Feature(kind, u_mm, defect.elevation_mm, half_u, half_e, params)


# --- the drawings (du, de: offsets from the centre in wall mm) ----------------------------


def _draw_mark(f: Feature, du: A, de: A) -> tuple[A, A]:
    inside = (np.hypot(du, de) <= f.params["radius"][0]).astype(np.float64)
    return 1.0 - inside, inside


def _draw_crack(f: Feature, du: A, de: A) -> tuple[A, A]:
    reach = 4 * CRACK_WIDTH_MM
    d = np.minimum(
        _seg_distance(du, de, f.params["main"], reach),
        _seg_distance(du, de, f.params["branch"], reach),
    )
    return 1.0 - 0.85 * np.exp(-((d / CRACK_WIDTH_MM) ** 2)), np.zeros(1)


def _pits(du: A, de: A, centres: F64, radii: F64) -> A:
    mult = np.ones((de.shape[0], du.shape[1]), dtype=np.float32)
    for (cu, ce), r in zip(centres, radii, strict=True):
        reach = 2.2 * r  # the rim ends at 1.3 r + 3 * 0.25 r
        rows, cols = _window(du, de, (cu - reach, cu + reach, ce - reach, ce + reach))
        rho = np.hypot(du[:, cols] - np.float32(cu), de[rows] - np.float32(ce)) / np.float32(r)
        # Dark core, then a faint bright rim where the pit's lip faces the light.
        mult[rows, cols] *= (
            1.0 - 0.8 * np.exp(-(rho**4)) + 0.15 * np.exp(-(((rho - 1.3) / 0.25) ** 2))
        )
    return mult


def _draw_pitting(f: Feature, du: A, de: A) -> tuple[A, A]:
    return _pits(du, de, f.params["centres"], f.params["radii"]), np.zeros(1)


def _draw_weld_defect(f: Feature, du: A, de: A) -> tuple[A, A]:
    mult = _pits(du, de, f.params["centres"], f.params["radii"])
    d = _seg_distance(du, de, f.params["undercut"], 4 * 0.45)
    return mult * (1.0 - 0.8 * np.exp(-((d / 0.45) ** 2))), np.zeros(1)


def _local(f: Feature, du: A, de: A) -> tuple[A, A]:
    angle = math.radians(float(f.params["angle"][0]))
    c, s = math.cos(angle), math.sin(angle)
    return du * c + de * s, -du * s + de * c


def _draw_erosion_flat(f: Feature, du: A, de: A) -> tuple[A, A]:
    a, b = _local(f, du, de)
    semi_a, semi_b = f.params["axes"]
    rho = np.hypot(a / semi_a, b / semi_b)
    inside = np.clip((1.0 - rho) / 0.06, 0.0, 1.0)
    inside = inside * inside * (3 - 2 * inside)
    # Polished metal: the deposits worn off, a flat face square to the ring light, so
    # evenly bright, a little brighter towards its middle where it is deepest.
    flat = 0.60 + 0.06 * np.clip(1.0 - rho, 0.0, 1.0)
    return 1.0 - 0.9 * inside, 0.9 * inside * flat


def _draw_scale_patch(f: Feature, du: A, de: A) -> tuple[A, A]:
    radius = float(f.params["radius"][0])
    phi = np.arctan2(de, du)
    h = f.params["harmonics"]
    wobble = sum(
        h[0, k] * np.cos((k + 1) * phi) + h[1, k] * np.sin((k + 1) * phi) for k in range(5)
    )
    rho = np.hypot(du, de) / (radius * (1.0 + wobble))
    inside = np.clip((1.0 - rho) / 0.08, 0.0, 1.0)
    rim = np.exp(-(((rho - 1.0) / 0.06) ** 2))
    # Flakes: 1.5 mm mottling inside the patch, from a small lattice of its own.
    salt = int(f.params["salt"][0] * 2**31)
    u_first, u_count = node_range(float(du.min()), float(du.max()), 1.5)
    e_first, e_count = node_range(float(de.min()), float(de.max()), 1.5)
    nodes = hash_unit(
        np.arange(u_first, u_first + u_count)[None, :],
        np.arange(e_first, e_first + e_count)[:, None],
        salt,
    )
    mu = interpolation_matrix(du.ravel(), 1.5, u_first, u_count)
    me = interpolation_matrix(de.ravel(), 1.5, e_first, e_count)
    flakes = (me @ nodes.astype(np.float32) @ mu.T).astype(np.float64)
    mult = 1.0 - inside * (0.55 + 0.15 * flakes) + 0.25 * rim
    return mult, 0.02 * inside


def _draw_bulge(f: Feature, du: A, de: A) -> tuple[A, A]:
    a, b = _local(f, du, de)
    sigma_a, sigma_b = f.params["sigma"]
    height = np.exp(-((a / sigma_b) ** 2) - (b / sigma_a) ** 2)
    # Slope of a bump whose peak is 0.6 of its narrower sigma: the flanks turn away.
    amp = 0.6 * min(sigma_a, sigma_b)
    slope2 = (2 * amp * height) ** 2 * ((a / sigma_b**2) ** 2 + (b / sigma_a**2) ** 2)
    return (1.0 + slope2) ** -2 * (1.0 + 0.25 * height), np.zeros(1)


_DRAW = {
    "mark": _draw_mark,
    "crack": _draw_crack,
    "pitting": _draw_pitting,
    "weld_defect": _draw_weld_defect,
    "erosion_flat": _draw_erosion_flat,
    "scale_patch": _draw_scale_patch,
    "bulge": _draw_bulge,
}
