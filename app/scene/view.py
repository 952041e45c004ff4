"""The 3D scene: the one owner of every viser scene handle.

``WallView`` draws the boiler wall, the robot's frame and anchors, the feasible area, the
live platform and cables, the preview ("ghost") platform of the animation, the waypoints,
the planned path with its offending segments, and the measured path. Other code asks it to
show things (``show_waypoints``, ``show_live``, ``show_plan_path`` ...); it hands out no
handles. Wall millimetres become scene units only through ``app.scene.units``.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from typing import Any, Literal

import numpy as np
import viser
from numpy.typing import ArrayLike, NDArray

from app.scene import colors
from app.scene.plant_layout import (
    WallLayout,
    elevation_ticks_mm,
    frame_outline_mm,
    wall_layout,
)
from app.scene.units import ClickError, length_to_scene, to_scene, wall_point_mm
from app.scene.wall_geometry import (
    WALL_BORDER_MM,
    cable_segments_mm,
    cylinder_mesh,
    frame_bars_mm,
    polyline_segments,
    rectangle_mesh,
    sphere_mesh,
    tube_axis_z_mm,
    workspace_rgba,
)
from cdpr_core import Plant, RobotConfig, WorkspaceMap

Array = NDArray[np.float64]

# z of things in front of the wall, mm: the feasible-area overlay lies on the click plane.
Z_OVERLAY_MM = 0.0
Z_PATH_MM = 3.0
Z_CABLE_MM = 6.0
Z_MARKER_MM = 10.0
CLICK_TARGET_BEHIND_MM = 5.0  # the click target's distance behind the membrane
PLATFORM_SIZE_MM = (120.0, 90.0, 50.0)
PLATFORM_OPACITY = 0.6  # the marker the platform sits on shows through it
MARKER_RADIUS_MM = 22.0
ANCHOR_RADIUS_MM = 30.0
LABEL_OFFSET_MM = np.array([20.0, 20.0])  # a waypoint label beside its marker
LABEL_BELOW_MM = np.array([20.0, -20.0])  # ... or below it, when an earlier one is there
SAME_PLACE_MM = 60.0  # waypoints this close would have overlapping labels
MAX_LABELS = 100
CAMERA_FOV_DEG = 50.0
TUBE_LABEL_Y_MM = -70.0  # tube numbers just below the frame's bottom bar
SCALE_X_MM = 60.0  # the elevation scale's ticks run from the frame's left edge to here
SCALE_LABEL_X_MM = 70.0
CORNER_LABEL_MM = 150.0  # no scale number this near the top or bottom (the P1..P4 labels)
_LOOK_AT_WALL = (0.0, 1.0, 0.0, 0.0)  # 180 degrees about x: OpenCV +z forward becomes -z

LabelAnchor = Literal["bottom-left", "top-left"]
WallClick = Callable[[viser.ClientHandle, float, float], None]
MarkerClick = Callable[[viser.ClientHandle, int], None]
MarkerDrag = Callable[[viser.ClientHandle, int, str, tuple[float, float] | None], None]


def _segments3(segments_mm: Array, z_mm: float) -> Array:
    """Segments (N, 2, 2) mm as scene segments (N, 2, 3)."""
    flat = to_scene(segments_mm.reshape(-1, 2), z_mm)
    return flat.reshape(-1, 2, 3)


class WallView:
    """Everything drawn in the 3D scene, and the clicks and drags on it."""

    def __init__(self, server: viser.ViserServer, robot: RobotConfig, plant: Plant) -> None:
        self._server = server
        self._scene = server.scene
        self.robot = robot
        self._lock = threading.RLock()
        self._wall_click: WallClick | None = None
        self._marker_click: MarkerClick | None = None
        self._click_refused: Callable[[viser.ClientHandle, str], None] | None = None
        self._marker_drag: MarkerDrag | None = None
        self._markers: Any = None
        self._marker_count = -1
        self._labels: list[tuple[Any, LabelAnchor]] = []  # (handle, anchor)
        self._plant_nodes: list[Any] = []
        self._scene.set_up_direction("+y")
        # No shadow maps: on a software renderer they cost more than the rest of the frame.
        self._scene.configure_default_lights(enabled=True, cast_shadow=False)
        self._set_camera()
        self._draw_wall(plant)
        self._draw_frame()
        self._workspace: Any = None
        self._live_platform, self._live_cables = self._add_platform(
            "/live", colors.PLATFORM, body_opacity=PLATFORM_OPACITY
        )
        self._ghost, self._ghost_cables = self._add_platform(
            "/preview", colors.PREVIEW_PLATFORM, opacity=0.55
        )
        self._ghost.visible = False
        self._ghost_cables.visible = False
        self._planned = self._add_lines("/path/planned", colors.PATH_PLANNED, 4.0)
        self._bad = self._add_lines("/path/violations", colors.SEGMENT_BAD, 12.0)
        self._measured = self._add_lines("/path/measured", colors.PATH_MEASURED, 5.0)
        self._replayed = self._add_lines("/path/replayed", colors.PATH_REPLAYED, 5.0)
        self._footprints = self._add_lines("/camera/footprints", colors.FOOTPRINT, 3.0)
        self.replayed_points = 0
        home = self.robot.home_mm
        self.show_live(home, None)

    # -- static geometry ---------------------------------------------------------------------

    def _set_camera(self) -> None:
        """Face the wall square on, the whole frame in view in a roughly square canvas."""
        w, h = self.robot.frame_width_mm, self.robot.frame_height_mm
        centre = to_scene([w / 2, h / 2])
        half_span_mm = self.half_span_mm
        distance = length_to_scene(half_span_mm / math.tan(math.radians(CAMERA_FOV_DEG) / 2))
        camera = self._server.initial_camera
        camera.fov = math.radians(CAMERA_FOV_DEG)
        camera.position = (float(centre[0]), float(centre[1]), distance)
        camera.look_at = (float(centre[0]), float(centre[1]), 0.0)
        camera.up = (0.0, 1.0, 0.0)

    @property
    def half_span_mm(self) -> float:
        """Half the width the first view shows: the frame and its anchor labels, even in a
        narrow view."""
        return 0.8 * max(self.robot.frame_width_mm, self.robot.frame_height_mm)

    def home_camera(self) -> dict[str, Any]:
        """The camera every client starts with (and returns to on Reset View)."""
        camera = self._server.initial_camera
        return {
            "position": [float(v) for v in camera.position],
            "look_at": [float(v) for v in camera.look_at],
            "fov_rad": float(camera.fov),
        }

    def _draw_wall(self, plant: Plant) -> None:
        """The station's wall around the frame: tubes where the plant file puts them, the
        membrane, tube numbers, the elevation scale, the station's outline, and the click
        target. Drawn again (``show_plant``) when the frame moves."""
        robot = self.robot
        layout = wall_layout(plant, robot, self.half_span_mm)
        self.layout = layout
        for node in self._plant_nodes:
            node.remove()
        nodes: list[Any] = []
        wall = layout.wall
        x_min, x_max, y_min, y_max = layout.x_min, layout.x_max, layout.y_min, layout.y_max
        radius = length_to_scene(wall.tube_od_mm / 2)
        height = length_to_scene(y_max - y_min)
        vertices, faces = cylinder_mesh(radius, height)
        xs = layout.tube_x_mm
        fin_z = tube_axis_z_mm(wall)
        positions = to_scene(np.stack([xs, np.full(xs.shape, y_min)], axis=1), fin_z)
        nodes.append(
            self._scene.add_batched_meshes_simple(
                "/wall/tubes",
                vertices,
                faces,
                batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (xs.size, 1)),
                batched_positions=positions,
                batched_colors=colors.TUBE,
                receive_shadow=False,
                cast_shadow=False,
            )
        )
        fin_vertices, fin_faces = rectangle_mesh(x_min, x_max, y_min, y_max, fin_z)
        nodes.append(
            self._scene.add_mesh_simple(
                "/wall/membrane",
                to_scene(fin_vertices[:, :2], fin_z),
                fin_faces,
                color=colors.MEMBRANE,
                side="double",
                cast_shadow=False,
                receive_shadow=False,
            )
        )
        nodes += self._draw_addressing(plant, layout)
        # The click target: a plane just behind the opaque membrane. viser outlines a
        # clickable node under the pointer; on a flat plane that outline covers all of it, so
        # a clickable map (or tube) tinted the whole feasible area. Behind the membrane, the
        # outline is hidden by it, and the pointer still reaches the plane, because the
        # client's ray tests only clickable nodes. The frame plus a border stays inside the
        # drawn wall, so the outline's few pixels of growth at the edges stay hidden too.
        border = WALL_BORDER_MM / 2
        target_vertices, target_faces = rectangle_mesh(
            -border, robot.frame_width_mm + border, -border, robot.frame_height_mm + border, 0.0
        )
        self._click_target = self._scene.add_mesh_simple(
            "/wall/click_target",
            to_scene(target_vertices[:, :2], fin_z - CLICK_TARGET_BEHIND_MM),
            target_faces,
            color=colors.MEMBRANE,
            side="double",
            cast_shadow=False,
            receive_shadow=False,
        )
        self._click_target.on_click(self._on_wall_click)
        nodes.append(self._click_target)
        self._plant_nodes = nodes

    def _draw_addressing(self, plant: Plant, layout: WallLayout) -> list[Any]:
        """Tube numbers below the frame, the elevation scale left of it, the station."""
        nodes: list[Any] = []
        robot, station = self.robot, plant.station
        below = TUBE_LABEL_Y_MM
        for x, number in zip(
            layout.tube_x_mm[layout.labelled], layout.tube_numbers[layout.labelled], strict=True
        ):
            nodes.append(
                self._scene.add_label(
                    f"/wall/tube_numbers/t{int(number)}",
                    str(int(number)),
                    position=tuple(to_scene([float(x), below], Z_MARKER_MM)),
                    anchor="top-center",
                )
            )
        scale_x = SCALE_X_MM
        nodes.append(
            self._scene.add_line_segments(
                "/wall/elevation_scale/ticks",
                _segments3(elevation_ticks_mm(layout, scale_x), Z_PATH_MM),
                colors.SCALE,
                thickness=length_to_scene(6.0),
            )
        )
        # The numbers stand just inside the frame's left edge (the keep-out band, where no
        # waypoint goes), so the first view shows them; none beside the corner labels.
        h = robot.frame_height_mm
        for y, metres in zip(layout.elevation_y_mm, layout.elevation_m, strict=True):
            if 0 < y < CORNER_LABEL_MM or h - CORNER_LABEL_MM < y < h:
                continue
            nodes.append(
                self._scene.add_label(
                    f"/wall/elevation_scale/el{round(metres * 1000)}",
                    f"EL {metres:.1f} m",
                    position=tuple(to_scene([SCALE_LABEL_X_MM, float(y)], Z_MARKER_MM)),
                    anchor="center-left",
                )
            )
        nodes.append(
            self._scene.add_line_segments(
                "/station/outline",
                _segments3(frame_outline_mm(robot), Z_PATH_MM),
                colors.STATION,
                thickness=length_to_scene(8.0),
            )
        )
        nodes.append(
            self._scene.add_label(
                "/station/label",
                f"station: {station.wall} wall, P1 at u {station.frame_origin_u_mm / 1000:.3f} m,"
                f" EL {station.frame_origin_elevation_mm / 1000:.3f} m "
                f"(tubes numbered every {layout.label_every})"
                if layout.label_every > 1
                else f"station: {station.wall} wall, P1 at u "
                f"{station.frame_origin_u_mm / 1000:.3f} m, "
                f"EL {station.frame_origin_elevation_mm / 1000:.3f} m",
                position=tuple(to_scene([0.0, robot.frame_height_mm + 60.0], Z_MARKER_MM)),
                anchor="bottom-left",
            )
        )
        return nodes

    def wall_labels(self) -> dict[str, Any]:
        """The tube numbers and elevation-scale texts drawn now (for the page and tests)."""
        layout = self.layout
        return {
            "wall": layout.wall.name,
            "tubes": [int(n) for n in layout.tube_numbers[layout.labelled]],
            "label_every": layout.label_every,
            "elevations": [f"EL {m:.1f} m" for m in layout.elevation_m],
        }

    def show_plant(self, plant: Plant) -> None:
        """Draw the wall again around the frame's new station."""
        with self._lock, self._server.atomic():
            self._draw_wall(plant)

    def _draw_frame(self) -> None:
        robot = self.robot
        for i, (centre, size) in enumerate(frame_bars_mm(robot)):
            self._scene.add_box(
                f"/frame/bar{i}",
                color=colors.FRAME,
                dimensions=(
                    length_to_scene(size[0]),
                    length_to_scene(size[1]),
                    length_to_scene(30.0),
                ),
                position=tuple(to_scene(centre, -5.0)),
                cast_shadow=False,
                receive_shadow=False,
            )
        # Labels sit inside the frame, beside their corner, so a narrow view keeps them.
        inside = {0: ("bottom-left", 1, 1), 1: ("top-left", 1, -1), 2: ("top-right", -1, -1)}
        for i, anchor in enumerate(robot.anchors_mm):
            name = f"P{i + 1}"
            self._scene.add_icosphere(
                f"/frame/anchor{i + 1}",
                radius=length_to_scene(ANCHOR_RADIUS_MM),
                color=colors.ANCHOR,
                position=tuple(to_scene(anchor, Z_CABLE_MM)),
            )
            placement, dx, dy = inside.get(i, ("bottom-right", -1, 1))
            self._scene.add_label(
                f"/frame/anchor{i + 1}/label",
                f"{name} ({'driven' if i in (1, 2) else 'passive'} L{i + 1})",
                position=(length_to_scene(40.0 * dx), length_to_scene(40.0 * dy), 0.0),
                anchor=placement,  # type: ignore[arg-type]
            )

    def show_workspace(self, workspace: WorkspaceMap, rgba: Any = None) -> float:
        """Shade the feasible area by tension margin, or with ``rgba`` (an image of the map
        from app/scene/wall_geometry.py); returns the margin scale's top (N)."""
        margin_rgba, top_n = workspace_rgba(workspace)
        rgba = margin_rgba if rgba is None else rgba
        w, h = self.robot.frame_width_mm, self.robot.frame_height_mm
        with self._lock:
            if self._workspace is not None:
                self._workspace.remove()
            self._workspace = self._scene.add_image(
                "/wall/feasible",
                rgba,
                render_width=length_to_scene(w),
                render_height=length_to_scene(h),
                format="png",
                position=tuple(to_scene([w / 2, h / 2], Z_OVERLAY_MM)),
                cast_shadow=False,
                receive_shadow=False,
            )
        return top_n

    def _add_platform(
        self,
        root: str,
        colour: colors.RGB,
        opacity: float | None = None,
        body_opacity: float | None = None,
    ) -> tuple[Any, Any]:
        frame = self._scene.add_frame(root + "/platform", show_axes=False)
        sx, sy, sz = (length_to_scene(v) for v in PLATFORM_SIZE_MM)
        self._scene.add_box(
            root + "/platform/body",
            color=colour,
            dimensions=(sx, sy, sz),
            position=(0.0, 0.0, sz / 2),
            opacity=opacity if body_opacity is None else body_opacity,
            cast_shadow=False,
        )
        self._scene.add_camera_frustum(
            root + "/platform/camera",
            fov=math.radians(60),
            aspect=4 / 3,
            scale=length_to_scene(60.0),
            thickness=length_to_scene(3.0),
            color=(20, 20, 20),
            wxyz=_LOOK_AT_WALL,
            position=(0.0, 0.0, -0.001),
        )
        cable_colours = self._cable_colours(preview=opacity is not None)
        cables = self._scene.add_line_segments(
            root + "/cables",
            np.zeros((4, 2, 3)),
            cable_colours,
            thickness=length_to_scene(7.0 if opacity is None else 3.0),
        )
        return frame, cables

    @staticmethod
    def _cable_colours(preview: bool) -> Array:
        driven = colors.PREVIEW_CABLE_DRIVEN if preview else colors.CABLE_DRIVEN
        passive = colors.PREVIEW_CABLE_PASSIVE if preview else colors.CABLE_PASSIVE
        per_cable = np.array([passive, driven, driven, passive], dtype=np.uint8)
        return np.repeat(per_cable[:, None, :], 2, axis=1)

    def _add_lines(self, name: str, colour: colors.RGB, thickness_mm: float) -> Any:
        return self._scene.add_line_segments(
            name,
            np.zeros((1, 2, 3)),
            colour,
            thickness=length_to_scene(thickness_mm),
            visible=False,
        )

    # -- moving things -----------------------------------------------------------------------

    def show_live(self, position_mm: ArrayLike | None, fault: str | None) -> None:
        """Put the real platform and its cables where the drive says it is."""
        if position_mm is None:
            return
        p = np.asarray(position_mm, dtype=np.float64)
        with self._server.atomic():
            self._live_platform.position = tuple(to_scene(p, Z_CABLE_MM))
            self._live_cables.points = _segments3(cable_segments_mm(self.robot, p), Z_CABLE_MM)

    def show_ghost(self, position_mm: ArrayLike | None) -> None:
        """Put the animation's platform at ``position_mm``; None hides it."""
        with self._server.atomic():
            if position_mm is None:
                self._ghost.visible = False
                self._ghost_cables.visible = False
                return
            p = np.asarray(position_mm, dtype=np.float64)
            self._ghost.position = tuple(to_scene(p, Z_CABLE_MM + 2))
            self._ghost_cables.points = _segments3(cable_segments_mm(self.robot, p), Z_CABLE_MM - 2)
            self._ghost.visible = True
            self._ghost_cables.visible = True

    @staticmethod
    def _set_lines(handle: Any, segments_mm: Array, z_mm: float) -> None:
        if segments_mm.shape[0] == 0:
            handle.visible = False
            return
        handle.points = _segments3(segments_mm, z_mm)
        handle.visible = True

    def show_plan_path(self, waypoints_mm: Array, bad_segments: Sequence[int] = ()) -> None:
        """The planned path through the waypoints, with offending segments in red."""
        segments = polyline_segments(waypoints_mm)
        bad = [i for i in bad_segments if 0 <= i < segments.shape[0]]
        with self._server.atomic():
            self._set_lines(self._planned, segments, Z_PATH_MM)
            self._set_lines(self._bad, segments[bad] if bad else segments[:0], Z_PATH_MM + 1)

    def show_measured_path(self, points_mm: Array) -> None:
        """The path the platform really took (live), side by side with the planned one."""
        self._set_lines(self._measured, polyline_segments(points_mm), Z_PATH_MM + 2)

    def show_replayed_path(self, points_mm: Array) -> None:
        """A past run's measured path (replay), over the planned one."""
        self.replayed_points = int(np.asarray(points_mm).reshape(-1, 2).shape[0])
        self._set_lines(self._replayed, polyline_segments(points_mm), Z_PATH_MM + 2)

    def show_footprints(self, boxes_mm: ArrayLike) -> None:
        """The camera's footprints (N, 4) as (x_min, y_min, x_max, y_max) mm: one rectangle
        each, all in one batched line handle; none hides them."""
        b = np.asarray(boxes_mm, dtype=np.float64).reshape(-1, 4)
        x0, y0, x1, y1 = b.T
        corners = np.stack([np.column_stack(c) for c in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))],
                           axis=1)  # fmt: skip
        segments = np.stack([corners, np.roll(corners, -1, axis=1)], axis=2).reshape(-1, 2, 2)
        self._set_lines(self._footprints, segments, Z_PATH_MM + 3)

    def show_waypoints(self, points_mm: Array, labels: Sequence[str], selected: int | None) -> None:
        """One marker per waypoint (batched), numbered labels, the selected one highlighted."""
        points = np.asarray(points_mm, dtype=np.float64).reshape(-1, 2)
        n = points.shape[0]
        colours = np.tile(np.array(colors.WAYPOINT, dtype=np.uint8), (max(n, 1), 1))
        if selected is not None and 0 <= selected < n:
            colours[selected] = colors.WAYPOINT_SELECTED
        with self._lock, self._server.atomic():
            if n != self._marker_count:
                self._rebuild_markers(n)
            if n:
                self._markers.batched_positions = to_scene(points, Z_MARKER_MM).astype(np.float32)
                self._markers.batched_colors = colours[:n]
            self._show_labels(points, labels)

    def _rebuild_markers(self, n: int) -> None:
        if self._markers is not None:
            self._markers.remove()
            self._markers = None
        self._marker_count = n
        if n == 0:
            return
        vertices, faces = sphere_mesh(length_to_scene(MARKER_RADIUS_MM))
        self._markers = self._scene.add_batched_meshes_simple(
            "/waypoints/markers",
            vertices,
            faces,
            batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
            batched_positions=np.zeros((n, 3)),
            batched_colors=np.tile(np.array(colors.WAYPOINT, dtype=np.uint8), (n, 1)),
            cast_shadow=False,
            receive_shadow=False,
        )
        self._markers.on_click(self._on_marker_click)
        self._markers.on_drag(self._on_marker_drag)

    def _show_labels(self, points: Array, labels: Sequence[str]) -> None:
        wanted = min(points.shape[0], MAX_LABELS)
        while len(self._labels) > wanted:
            self._labels.pop()[0].remove()
        for i in range(wanted):
            text = f"{i + 1} {labels[i]}" if i < len(labels) else str(i + 1)
            offset, anchor = _label_place(points, i)
            position = tuple(to_scene(points[i] + offset, Z_MARKER_MM))
            if i < len(self._labels) and self._labels[i][1] == anchor:
                self._labels[i][0].text = text
                self._labels[i][0].position = position
                continue
            label = self._scene.add_label(
                f"/waypoints/label{i}", text, position=position, anchor=anchor
            )  # a new anchor needs a new label: the anchor is fixed when it is made
            if i < len(self._labels):
                self._labels[i] = (label, anchor)
            else:
                self._labels.append((label, anchor))

    # -- pointer input -----------------------------------------------------------------------

    def on_wall_click(self, callback: WallClick) -> None:
        self._wall_click = callback

    def on_click_refused(self, callback: Callable[[viser.ClientHandle, str], None]) -> None:
        """Called with the words when a click names no point on the wall."""
        self._click_refused = callback

    def on_marker_click(self, callback: MarkerClick) -> None:
        self._marker_click = callback

    def on_marker_drag(self, callback: MarkerDrag) -> None:
        self._marker_drag = callback

    def _on_wall_click(self, event: Any) -> None:
        if self._wall_click is None:
            return
        try:
            x_mm, y_mm = wall_point_mm(event.ray_origin, event.ray_direction)
        except ClickError as exc:
            if self._click_refused is not None:
                self._click_refused(event.client, str(exc))
            return
        self._wall_click(event.client, x_mm, y_mm)

    def _on_marker_click(self, event: Any) -> None:
        if self._marker_click is not None and event.instance_index is not None:
            self._marker_click(event.client, int(event.instance_index))

    def _on_marker_drag(self, event: Any) -> None:
        if self._marker_drag is None or event.instance_index is None:
            return
        point: tuple[float, float] | None
        try:
            camera = np.asarray(event.client.camera.position, dtype=np.float64)
            direction = np.asarray(event.end_position, dtype=np.float64) - camera
            point = wall_point_mm(camera, direction)
        except ClickError:
            point = None
        index = int(event.instance_index)
        if point is not None and event.phase in ("start", "update"):
            self.move_marker(index, point)
        self._marker_drag(event.client, index, str(event.phase), point)

    def move_marker(self, index: int, point_mm: tuple[float, float]) -> None:
        """Move one marker while it is dragged (the draft changes when the drag ends)."""
        with self._lock:
            if self._markers is None or not 0 <= index < self._marker_count:
                return
            positions = np.array(self._markers.batched_positions, dtype=np.float32)
            positions[index] = to_scene(point_mm, Z_MARKER_MM)
            self._markers.batched_positions = positions
            if index < len(self._labels):
                handle, anchor = self._labels[index]
                offset = LABEL_OFFSET_MM if anchor == "bottom-left" else LABEL_BELOW_MM
                handle.position = tuple(to_scene(np.asarray(point_mm) + offset, Z_MARKER_MM))


def _label_place(points: Array, i: int) -> tuple[Array, LabelAnchor]:
    """Where waypoint ``i``'s label goes: above right of its marker, or below right when an
    earlier waypoint sits at the same place (a closed loop's end on its start)."""
    if i > 0:
        gaps = np.hypot(*(points[:i] - points[i]).T)
        if gaps.size and float(gaps.min()) < SAME_PLACE_MM:
            return LABEL_BELOW_MM, "top-left"
    return LABEL_OFFSET_MM, "bottom-left"
