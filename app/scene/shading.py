"""The feasible area's shading: by tension margin (the default) or by the lowest natural
frequency of the platform's sway (cdpr_core's workspace map carries both)."""

from __future__ import annotations

from typing import Protocol

from app.scene.colors import margin_legend_html, mode_legend_html
from app.scene.wall_geometry import mode_rgba
from cdpr_core import WorkspaceMap

SHADINGS = ("tension margin", "lowest mode")


class _View(Protocol):
    def show_workspace(self, workspace: WorkspaceMap, rgba: object = None) -> float: ...


class _Panel(Protocol):
    def show_legend(self, html: str) -> None: ...


def shade_workspace(view: _View, panel: _Panel, workspace: WorkspaceMap, shading: str) -> None:
    """Draw ``workspace`` shaded by ``shading`` (one of SHADINGS) with its legend; an unknown
    name is refused in words (the dropdown offers only these)."""
    percent = 100 * workspace.feasible_fraction
    if shading == "tension margin":
        panel.show_legend(margin_legend_html(view.show_workspace(workspace), percent))
    elif shading == "lowest mode":
        rgba, low_hz, high_hz = mode_rgba(workspace)
        view.show_workspace(workspace, rgba)
        panel.show_legend(mode_legend_html(low_hz, high_hz, percent))
    else:
        raise ValueError(f"shading must be one of {', '.join(SHADINGS)}, got {shading!r}")
