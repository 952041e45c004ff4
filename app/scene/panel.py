"""The side panel of the scene: every viser GUI handle, and the calls its widgets make.

The panel is shared by every client (server-level GUI), so all operators see the same
draft, plan, drive and run. Widgets call methods of a ``PanelActions`` (the ``Scene``)
with the client that acted; programmatic updates (client None) call nothing.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
import viser
from numpy.typing import NDArray

from app.scene.draft import DWELL_MAX_S, LIMIT_RANGES, PROFILE_KINDS, DraftState
from app.scene.live import LiveState
from app.scene.playback import SPEEDS
from app.scene.plots import SCALES, PlotSpec, length_plot, speed_plot, tension_plot
from app.scene.shading import SHADINGS
from app.scene.summary import message_html, status_html
from cdpr_core import RobotConfig

NO_WAYPOINT = "—"
NO_ENTRY = "(none)"
SAFETY_WIDTH_PX = 250
SAFETY_HEIGHT_PX = 140  # tab, stop button, two lines of status
SAFETY_LATCHED_HEIGHT_PX = 180  # ... and the Acknowledge button under them


class PanelActions(Protocol):
    """What the panel's widgets ask for; every call names the client that acted."""

    def emergency_stop(self, client: viser.ClientHandle) -> None: ...
    def select_waypoint(self, client: viser.ClientHandle, index: int) -> None: ...
    def edit_waypoint(self, client: viser.ClientHandle, field: str, value: Any) -> None: ...
    def delete_waypoint(self, client: viser.ClientHandle) -> None: ...
    def move_waypoint(self, client: viser.ClientHandle, offset: int) -> None: ...
    def undo(self, client: viser.ClientHandle) -> None: ...
    def redo(self, client: viser.ClientHandle) -> None: ...
    def clear_waypoints(self, client: viser.ClientHandle) -> None: ...
    def set_profile(self, client: viser.ClientHandle, /, **changes: Any) -> None: ...
    def set_dwell_default(self, client: viser.ClientHandle, value: Any) -> None: ...
    def plan(self, client: viser.ClientHandle) -> None: ...
    def play(self, client: viser.ClientHandle) -> None: ...
    def pause_animation(self, client: viser.ClientHandle) -> None: ...
    def seek(self, client: viser.ClientHandle, t_s: Any) -> None: ...
    def set_speed(self, client: viser.ClientHandle, name: str) -> None: ...
    def set_shading(self, client: viser.ClientHandle, name: str) -> None: ...
    def drive_command(self, client: viser.ClientHandle, command: str) -> None: ...
    def acknowledge_estop(self, client: viser.ClientHandle) -> None: ...
    def dispatch(self, client: viser.ClientHandle) -> None: ...
    def edit_address(self, client: viser.ClientHandle, tube: Any, elevation_m: Any) -> None: ...
    def run_command(self, client: viser.ClientHandle, command: str) -> None: ...
    def save_mission(self, client: viser.ClientHandle, name: str) -> None: ...
    def open_mission(self, client: viser.ClientHandle, name: str, replay: bool) -> None: ...
    def replay_run(self, client: viser.ClientHandle, run_id: str) -> None: ...
    def refresh_lists(self, client: viser.ClientHandle) -> None: ...
    def fastest_order(self, client: viser.ClientHandle) -> None: ...
    def compare_profiles(self, client: viser.ClientHandle) -> None: ...
    def continue_run(self, client: viser.ClientHandle) -> None: ...


def _from_client(callback: Callable[[viser.ClientHandle], None]) -> Callable[[Any], None]:
    """A GUI callback that acts only on a client's input (a programmatic set has no client)."""

    def handler(event: Any) -> None:
        if event.client is not None:
            callback(event.client)

    return handler


class ControlPanel:
    """Builds the side panel once; ``show_*`` methods update it in place."""

    def __init__(self, server: viser.ViserServer, robot: RobotConfig, actions: PanelActions):
        self._gui = server.gui
        self._actions = actions
        self.robot = robot
        gui = self._gui
        gui.configure_theme(
            control_width="medium", dark_mode=False, show_logo=False, show_share_button=False
        )
        gui.main_panel.dock_right()  # beside the wall, not over it
        gui.set_panel_label("Boiler-wall inspection")
        # The stop floats over the scene in its own window: it never scrolls out of view.
        safety = gui.add_panel()
        # The buttons come first and texts after them, so no text that re-wraps moves them.
        with safety.add_tab("Safety", viser.Icon.ALERT_OCTAGON):
            self.estop = gui.add_button(
                "EMERGENCY STOP",
                color="red",
                icon=viser.Icon.ALERT_OCTAGON,
                hint="Stops the robot in any state",
            )
            self.status = gui.add_html(status_html(LiveState()))
            # Shown only while a stop is latched; under the stop and the status, it moves
            # neither of them.
            self.acknowledge = gui.add_button(
                "Acknowledge emergency stop",
                color="orange",
                visible=False,
                hint="Releases a latched emergency stop (as Fault reset does); Enable after it",
            )
        self._safety = safety
        # An explicit height: the window does not grow to fit the HTML status by itself.
        safety.float(x=-12, y=12, width=SAFETY_WIDTH_PX, height=SAFETY_HEIGHT_PX)
        self.estop.on_click(_from_client(actions.emergency_stop))
        self.acknowledge.on_click(_from_client(actions.acknowledge_estop))
        # The operator's messages, in a line of fixed height over the tabs: not as notices,
        # which viser stacks over the scene's top left, over the wall.
        self.message = gui.add_html(message_html("", "", ""))
        tabs = gui.add_tab_group()
        with tabs.add_tab("Plan", viser.Icon.ROUTE):
            self._build_plan_tab()
        with tabs.add_tab("Curves"):
            self._build_curves_tab()
        with tabs.add_tab("Run", viser.Icon.SEND):
            self._build_run_tab()
        with tabs.add_tab("Missions", viser.Icon.FOLDER_OPEN):
            self._build_missions_tab()

    # -- building ----------------------------------------------------------------------------

    def _build_plan_tab(self) -> None:
        gui, actions = self._gui, self._actions
        self.legend = gui.add_html("")
        self.shading = gui.add_dropdown(
            "Shade by", SHADINGS, initial_value=SHADINGS[0],
            hint="The feasible area's colour: the tension margin, or the lowest natural "
            "frequency of the sway (where pictures wait longest after a stop)",
        )  # fmt: skip
        self.shading.on_update(_from_client(lambda c: actions.set_shading(c, self.shading.value)))
        self.waypoint_table = gui.add_markdown("")
        with gui.add_folder("Selected waypoint"):
            self.selected = gui.add_dropdown("Waypoint", (NO_WAYPOINT,))
            self.label = gui.add_text("Label", "")
            w, h = self.robot.frame_width_mm, self.robot.frame_height_mm
            self.x_mm = gui.add_number("x (mm)", 0.0, min=0.0, max=w, step=0.1)
            self.y_mm = gui.add_number("y (mm)", 0.0, min=0.0, max=h, step=0.1)
            # The plant's address of the point; typing either moves it to that tube axis.
            self.tube = gui.add_number("Tube", 0, min=0, max=1_000_000, step=1)
            self.elevation_m = gui.add_number("EL (m)", 0.0, step=0.001)
            self.dwell_s = gui.add_number("Dwell (s)", 0.0, min=0.0, max=DWELL_MAX_S, step=0.1)
            self.up = gui.add_button("Move up", icon=viser.Icon.ARROW_UP)
            self.down = gui.add_button("Move down", icon=viser.Icon.ARROW_DOWN)
            self.delete = gui.add_button("Delete", icon=viser.Icon.TRASH, color="gray")
        self.editor = (
            self.label, self.x_mm, self.y_mm, self.tube, self.elevation_m, self.dwell_s,
            self.delete,
        )  # fmt: skip
        self.selected.on_update(_from_client(self._on_select))
        self.label.on_update(
            _from_client(lambda c: actions.edit_waypoint(c, "label", self.label.value))
        )
        self.x_mm.on_update(
            _from_client(lambda c: actions.edit_waypoint(c, "x_mm", self.x_mm.value))
        )
        self.y_mm.on_update(
            _from_client(lambda c: actions.edit_waypoint(c, "y_mm", self.y_mm.value))
        )
        self.dwell_s.on_update(
            _from_client(lambda c: actions.edit_waypoint(c, "dwell_s", self.dwell_s.value))
        )
        for typed in (self.tube, self.elevation_m):
            typed.on_update(
                _from_client(
                    lambda c: actions.edit_address(c, self.tube.value, self.elevation_m.value)
                )
            )
        self.up.on_click(_from_client(lambda c: actions.move_waypoint(c, -1)))
        self.down.on_click(_from_client(lambda c: actions.move_waypoint(c, 1)))
        self.delete.on_click(_from_client(actions.delete_waypoint))
        self.history = gui.add_button_group("Edit", ("Undo", "Redo", "Clear all"))
        self.history.on_click(_from_client(self._on_history))
        with gui.add_folder("Profile"):
            self.kind = gui.add_dropdown("Profile", PROFILE_KINDS, initial_value="trapezoid")
            self.v_max = gui.add_number(
                "v_max (mm/s)", 200.0, min=1.0, max=LIMIT_RANGES["v_max_mm_s"][1], step=1.0
            )
            self.a_max = gui.add_number(
                "a_max (mm/s²)", 200.0, min=1.0, max=LIMIT_RANGES["a_max_mm_s2"][1], step=1.0
            )
            self.j_max = gui.add_number(
                "j_max (mm/s³)",
                2000.0,
                min=1.0,
                max=LIMIT_RANGES["j_max_mm_s3"][1],
                step=10.0,
                visible=False,
            )
            self.platform_limits = gui.add_checkbox(
                "Limit platform too", False, visible=False, hint="time_optimal: use v_max, a_max"
            )
            self.dwell_default = gui.add_number(
                "Default dwell (s)", 2.0, min=0.0, max=DWELL_MAX_S, step=0.5
            )
        self.kind.on_update(_from_client(lambda c: actions.set_profile(c, kind=self.kind.value)))
        self.v_max.on_update(
            _from_client(lambda c: actions.set_profile(c, v_max_mm_s=self.v_max.value))
        )
        self.a_max.on_update(
            _from_client(lambda c: actions.set_profile(c, a_max_mm_s2=self.a_max.value))
        )
        self.j_max.on_update(
            _from_client(lambda c: actions.set_profile(c, j_max_mm_s3=self.j_max.value))
        )
        self.platform_limits.on_update(
            _from_client(
                lambda c: actions.set_profile(c, platform_limits=self.platform_limits.value)
            )
        )
        self.dwell_default.on_update(
            _from_client(lambda c: actions.set_dwell_default(c, self.dwell_default.value))
        )
        self.plan_button = gui.add_button("Plan preview", icon=viser.Icon.ROUTE, color="blue")
        self.plan_button.on_click(_from_client(actions.plan))
        # issue 15: reorder the defects (the first waypoint stays first); Undo puts it back.
        self.fastest_button = gui.add_button(
            "Fastest order",
            icon=viser.Icon.ARROWS_SHUFFLE,
            color="gray",
            hint="Reorder the defects after the first to the order the planner times "
            "fastest, then preview it; Undo puts the order back",
        )
        self.fastest_button.on_click(_from_client(actions.fastest_order))
        # issue 13: which profile kind and shaping give the last sharp picture first.
        self.compare_button = gui.add_button(
            "Compare profiles",
            icon=viser.Icon.CAMERA,
            color="gray",
            hint="Plan the previewed mission with every profile kind and shaping (none, ZV, "
            "ZVD) and say which reaches the last sharp picture first",
        )
        self.compare_button.on_click(_from_client(actions.compare_profiles))
        self.summary = gui.add_markdown("*No plan yet: add waypoints, then press Plan preview.*")
        with gui.add_folder("Animation"):
            self.time = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.01, initial_value=0.0)
            self.playback = gui.add_button_group("Play", ("Play", "Pause"))
            self.speed = gui.add_dropdown("Speed", tuple(SPEEDS), initial_value="1x")
        self.time.on_update(_from_client(lambda c: actions.seek(c, self.time.value)))
        self.playback.on_click(_from_client(self._on_playback))
        self.speed.on_update(_from_client(lambda c: actions.set_speed(c, self.speed.value)))

    def _build_curves_tab(self) -> None:
        robot = self.robot
        specs = (length_plot(None), speed_plot(None, robot), tension_plot(None, robot))
        self.plots = [
            self._gui.add_uplot(
                data=spec.data,
                series=spec.series,  # type: ignore[arg-type]
                title=spec.title,
                scales=SCALES,  # type: ignore[arg-type]
                aspect=1.5,
            )
            for spec in specs
        ]

    def _build_run_tab(self) -> None:
        gui, actions = self._gui, self._actions
        self.drive_buttons = gui.add_button_group("Drive", ("Enable", "Home", "Fault reset"))
        self.drive_buttons.on_click(
            _from_client(lambda c: actions.drive_command(c, self.drive_buttons.value))
        )
        self.dispatch_button = gui.add_button(
            "Dispatch previewed plan", icon=viser.Icon.SEND, color="green"
        )
        self.dispatch_button.on_click(_from_client(actions.dispatch))
        self.run_buttons = gui.add_button_group("Run", ("Pause", "Resume", "Abort"))
        self.run_buttons.on_click(
            _from_client(lambda c: actions.run_command(c, self.run_buttons.value))
        )
        # issue 15: shown for the newest run when it stopped with defects left.
        self.continue_button = gui.add_button(
            "Continue", icon=viser.Icon.PLAYER_PLAY, color="green", visible=False
        )
        self.continue_button.on_click(_from_client(actions.continue_run))
        # Texts below the buttons: their changing length moves no button.
        self.dispatch_reason = gui.add_markdown("")
        self.progress = gui.add_progress_bar(0.0, color="green")
        self.live = gui.add_markdown("")
        with gui.add_folder("Camera"):  # the latest capture of a run (app/scene/camera_feed.py)
            self.camera_caption = gui.add_markdown("*No picture yet: one is taken at each dwell.*")
            self.camera_image = gui.add_image(
                np.zeros((24, 32, 3), dtype=np.uint8), format="jpeg", jpeg_quality=90, visible=False
            )
        self.events = gui.add_markdown("*No run yet.*")

    def _build_missions_tab(self) -> None:
        gui, actions = self._gui, self._actions
        self.name = gui.add_text("Mission name", "draft", hint="Runs are recorded under this name")
        self.save = gui.add_button("Save to missions folder", icon=viser.Icon.DEVICE_FLOPPY)
        self.save.on_click(_from_client(lambda c: actions.save_mission(c, self.name.value)))
        self.saved = gui.add_dropdown("Saved missions", (NO_ENTRY,))
        self.mission_buttons = gui.add_button_group("Mission", ("Open", "Replay"))
        self.mission_buttons.on_click(
            _from_client(
                lambda c: actions.open_mission(
                    c, self.saved.value, replay=self.mission_buttons.value == "Replay"
                )
            )
        )
        self.runs = gui.add_dropdown("Past runs", (NO_ENTRY,))
        self.replay_run_button = gui.add_button("Replay run (measured over planned)")
        self.replay_run_button.on_click(
            _from_client(lambda c: actions.replay_run(c, self.runs.value))
        )
        self.refresh = gui.add_button("Refresh lists", icon=viser.Icon.REFRESH, color="gray")
        self.refresh.on_click(_from_client(actions.refresh_lists))
        self.replay_info = gui.add_markdown("")

    # -- widget callbacks ----------------------------------------------------------------------

    def _on_select(self, client: viser.ClientHandle) -> None:
        value = self.selected.value
        if value == NO_WAYPOINT:
            return
        self._actions.select_waypoint(client, int(value.split(" ", 1)[0]) - 1)

    def _on_history(self, client: viser.ClientHandle) -> None:
        choice = self.history.value
        if choice == "Undo":
            self._actions.undo(client)
        elif choice == "Redo":
            self._actions.redo(client)
        elif choice == "Clear all":
            self._actions.clear_waypoints(client)

    def _on_playback(self, client: viser.ClientHandle) -> None:
        if self.playback.value == "Play":
            self._actions.play(client)
        else:
            self._actions.pause_animation(client)

    # -- showing -------------------------------------------------------------------------------

    def show_draft(
        self,
        state: DraftState,
        selected: int | None,
        table_md: str,
        address: tuple[int, float] | None = None,
    ) -> None:
        self.waypoint_table.content = table_md
        options = tuple(f"{i + 1} {w.label}" for i, w in enumerate(state.waypoints))
        self.selected.options = options or (NO_WAYPOINT,)
        chosen = selected is not None and 0 <= selected < len(options)
        if selected is not None and chosen:
            self.selected.value = options[selected]
            point = state.waypoints[selected]
            self.label.value = point.label
            self.x_mm.value = round(point.x_mm, 1)
            self.y_mm.value = round(point.y_mm, 1)
            if address is not None:
                self.tube.value, self.elevation_m.value = address[0], round(address[1], 3)
            self.dwell_s.value = point.dwell_s
        else:  # nothing selected: no old values, nothing to press
            self.selected.options = (NO_WAYPOINT, *options)
            self.selected.value = NO_WAYPOINT
            self.label.value = ""
        for handle in self.editor:
            handle.disabled = not chosen
        self.up.disabled = not chosen or selected == 0
        self.down.disabled = not chosen or selected == len(options) - 1
        profile = state.profile
        self.kind.value = profile.kind
        self.v_max.value = profile.v_max_mm_s
        self.a_max.value = profile.a_max_mm_s2
        self.j_max.value = profile.j_max_mm_s3
        self.platform_limits.value = profile.platform_limits
        self.j_max.visible = profile.kind == "s_curve"
        self.platform_limits.visible = profile.kind == "time_optimal"
        shows_limits = profile.kind != "time_optimal" or profile.platform_limits
        self.v_max.disabled = not shows_limits
        self.a_max.disabled = not shows_limits
        self.dwell_default.value = state.dwell_default_s
        self.name.value = state.name

    def show_legend(self, html: str) -> None:
        self.legend.content = html

    def show_summary(self, markdown: str) -> None:
        self.summary.content = markdown

    def show_plots(self, specs: Sequence[PlotSpec]) -> None:
        for handle, spec in zip(self.plots, specs, strict=True):
            handle.data = spec.data

    def show_duration(self, duration_s: float) -> None:
        self.time.max = max(duration_s, 0.01)
        self.time.value = 0.0

    def show_time(self, t_s: float) -> None:
        self.time.value = round(t_s, 2)

    def show_live(self, status_html: str, live_md: str, progress: float | None) -> None:
        self.status.content = status_html
        self.live.content = live_md
        # The same value as the text's figure: the dispatcher's progress, unrounded.
        value = 0.0 if progress is None else 100.0 * progress
        if self.progress.value != value:
            self.progress.value = value

    def show_camera(self, image: NDArray[np.uint8], caption_md: str) -> None:
        """The latest capture (a small grey image) and what it is, in words."""
        rgb = np.repeat(image[:, :, None], 3, axis=2) if image.ndim == 2 else image
        self.camera_image.image = rgb
        self.camera_image.visible = True
        self.camera_caption.content = caption_md

    def show_message(self, html: str) -> None:
        self.message.content = html

    def show_estop(self, latched: bool) -> None:
        if self.acknowledge.visible != latched:
            self.acknowledge.visible = latched
            # Taller downwards only: its top, with the stop button, stays where it is.
            height = SAFETY_LATCHED_HEIGHT_PX if latched else SAFETY_HEIGHT_PX
            self._safety.float(x=-12, y=12, width=SAFETY_WIDTH_PX, height=height)

    def show_dispatch(self, why_not: str | None) -> None:
        """Dispatch is pressable only when the dispatcher would take the plan; else why not."""
        self.dispatch_button.disabled = why_not is not None
        self.dispatch_reason.content = "" if why_not is None else f"*Dispatch: {why_not}*"

    def show_continue(self, label: str | None) -> None:
        """The Run tab's "Continue: 3 of 5 defects left" button; hidden for None."""
        if label is not None and self.continue_button.label != label:
            self.continue_button.label = label
        if self.continue_button.visible != (label is not None):
            self.continue_button.visible = label is not None

    def show_events(self, markdown: str) -> None:
        self.events.content = markdown

    def show_lists(self, missions: Sequence[str], runs: Sequence[str]) -> None:
        self.saved.options = tuple(missions) or (NO_ENTRY,)
        self.runs.options = tuple(runs) or (NO_ENTRY,)

    def show_replay_info(self, markdown: str) -> None:
        self.replay_info.content = markdown
