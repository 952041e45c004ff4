"""The platform on elastic cables: stiffness, natural frequencies and modes.

Linearized about a static pose (``../shared/spec/INSPECTION.md``, "Sway"): the
platform is a point mass m held by the stiffness

    K = sum over driven cables of k_i u_i u_iᵀ + sum over all cables of (T_i / L_i)(I - u_i u_iᵀ)

with k_i = EA / L_i (``RobotConfig.cable_axial_stiffness_n``), u_i the unit vector
from the platform to anchor i and T_i the static tension (the string pots pull with
their constant force and add the geometric term only). K is in N/m with lengths
in metres. The natural frequencies are f = sqrt(eig(K) / m) / (2 pi); every mode
is damped at ``RobotConfig.sway_damping_ratio`` (modal damping).

The planar model has no out-of-plane mode: towards and away from the wall only
the geometric term sum T_i / L_i holds the platform (about 0.8 Hz here). Nothing
in the plane excites it, but it changes the standoff; it is not modelled.

Every function is vectorized over a leading pose axis: p_mm (N, 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr_core.errors import InputError
from cdpr_core.kinematics import as_points
from cdpr_core.robot import RobotConfig
from cdpr_core.statics import tensions_from_geometry

Array = NDArray[np.float64]

# Below this lowest frequency a pose has no usable mode to tune a shaper to: its
# stiffness is near-singular (a slack or nearly slack cable, or the platform on an edge).
MIN_MODE_HZ = 0.2


def _geometry(robot: RobotConfig, p_mm: Array) -> tuple[Array, Array, Array]:
    """Unit vectors u (N, 4, 2), lengths L (N, 4) in m, and static tensions (N, 4) in N."""
    d = robot.anchors_mm[None, :, :] - p_mm[:, None, :]
    length_mm = np.hypot(d[..., 0], d[..., 1])
    if (length_mm < 1e-9).any():
        raise InputError("a position lies on an anchor: no cable direction", field="p_mm")
    u = d / length_mm[..., None]
    driven = tensions_from_geometry(robot, u[..., 0].T, u[..., 1].T, np.zeros((2, p_mm.shape[0])))
    tension = np.empty_like(length_mm)
    tension[:, [0, 3]] = robot.passive_force_n
    tension[:, [1, 2]] = driven.T
    return u, length_mm / 1000.0, tension


def stiffness_matrix(robot: RobotConfig, p_mm: ArrayLike) -> Array:
    """The platform's 2 x 2 translational stiffness at rest at each pose, N/m.

    p_mm: (N, 2) or (2,) mm -> (N, 2, 2), symmetric. Where the statics are singular
    (the top edge) the tensions and so K are infinite.
    """
    p = as_points(p_mm, "p_mm")
    u, length_m, tension = _geometry(robot, p)
    outer = u[..., :, None] * u[..., None, :]  # (N, 4, 2, 2)
    axial = np.zeros(4)
    axial[[1, 2]] = robot.cable_axial_stiffness_n  # string pots: constant force, no EA
    with np.errstate(invalid="ignore"):  # inf tensions at the top edge stay inf
        k_axial = (axial[None, :] / length_m)[..., None, None] * outer
        k_geometric = (tension / length_m)[..., None, None] * (np.eye(2) - outer)
        stiffness: Array = (k_axial + k_geometric).sum(axis=1)
    return stiffness


@dataclass(frozen=True)
class Modes:
    """The in-plane modes at N poses, lowest first.

    omega_rad_s (N, 2): undamped natural angular frequencies (NaN where eig(K) <= 0);
    shapes (N, 2, 2): column j of shapes[n] is mode j's unit direction in the plane;
    damping_ratio: zeta of every mode; eigenvalue_n_m (N, 2): eig(K), N/m.
    """

    omega_rad_s: Array
    shapes: Array
    damping_ratio: float
    eigenvalue_n_m: Array

    @property
    def frequency_hz(self) -> Array:
        hz: Array = self.omega_rad_s / (2 * np.pi)
        return hz

    @property
    def damped_omega_rad_s(self) -> Array:
        wd: Array = self.omega_rad_s * np.sqrt(1 - self.damping_ratio**2)
        return wd

    @property
    def poles(self) -> Array:
        """lambda = -zeta omega + i omega_d of every mode, (N, 2) complex, 1/s."""
        poles: Array = -self.damping_ratio * self.omega_rad_s + 1j * self.damped_omega_rad_s
        return poles


def modes(robot: RobotConfig, p_mm: ArrayLike) -> Modes:
    """Natural frequencies and mode shapes of the platform at rest at each pose (N, 2)."""
    stiffness = stiffness_matrix(robot, p_mm)
    finite: NDArray[np.bool_] = np.asarray(np.isfinite(stiffness).all(axis=(1, 2)))
    safe = np.where(finite[:, None, None], stiffness, np.eye(2))
    eig, shapes = np.linalg.eigh(safe)
    eig = np.where(finite[:, None], eig, np.inf)
    with np.errstate(invalid="ignore"):
        omega = np.sqrt(np.where(eig > 0, eig, np.nan) / robot.platform_mass_kg)
    return Modes(omega, shapes, robot.sway_damping_ratio, eig)


def natural_frequencies_hz(robot: RobotConfig, p_mm: ArrayLike) -> Array:
    """f = sqrt(eig(K) / m) / (2 pi) at each pose, lowest first: (N, 2) Hz, NaN where
    an eigenvalue is not positive (no oscillation about that pose)."""
    return modes(robot, p_mm).frequency_hz


def lowest_mode_problem(robot: RobotConfig, p_mm: ArrayLike) -> list[str]:
    """Per pose: why it has no lowest mode to tune a shaper to, or '' when it has one."""
    m = modes(robot, p_mm)
    p = as_points(p_mm, "p_mm")
    out = []
    for (x, y), eig, f in zip(p, m.eigenvalue_n_m[:, 0], m.frequency_hz[:, 0], strict=True):
        if not np.isfinite(eig):
            out.append(
                f"the statics at ({x:.1f}, {y:.1f}) mm are singular (infinite tensions): "
                "the pose has no vibration mode to tune a shaper to"
            )
        elif not (f >= MIN_MODE_HZ):
            out.append(
                f"the stiffness at ({x:.1f}, {y:.1f}) mm is near-singular (lowest eigenvalue "
                f"{eig:.3g} N/m, below a {MIN_MODE_HZ:g} Hz mode): the pose has no vibration "
                "mode to tune a shaper to"
            )
        else:
            out.append("")
    return out
