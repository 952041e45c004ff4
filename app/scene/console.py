"""The operator's 3D scene: ``Scene(services)`` owns the viser server, the view, the panel,
the shared draft mission, the animation and the live feed.

It runs in the console's process and calls the same services as the REST API, so a mission
saved over REST opens here and a run dispatched here shows over REST. viser listens on
loopback only; the console's pages router serves its client and proxies its WebSocket. viser's
port admits only that proxy: each start makes a secret key the proxy sends (app/scene/gate.py).

Every operator action (a click, a button) is a method taking the client that acted; what
it says (a refusal in words, a result) shows in the Safety panel's message line, which hides
nothing of the wall and clears itself. Only rare events (a drive fault, an emergency stop)
also pop up as notifications to every client.
"""

from __future__ import annotations

import functools
import gzip
import json
import logging
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Concatenate, ParamSpec, Protocol, TypeVar

import numpy as np
import viser

from app.drive.errors import DriveError
from app.drive.protocol import DriveTelemetry
from app.errors import AppError, ConflictError, NotFoundError
from app.plans.settle_choice import fastest_for
from app.runs.continuation import continue_run
from app.runs.snapshot import Snapshot
from app.scene import gate
from app.scene.addressing import addresses, default_label, frame_of, in_frame_form, where_words
from app.scene.camera_feed import CameraFeed
from app.scene.colors import NoticeColor, margin_legend_html
from app.scene.draft import Draft, DraftError, DraftState
from app.scene.errors import SceneError, inside_error_words
from app.scene.live import LiveFeed, LiveState
from app.scene.needs import SceneServices
from app.scene.panel import NO_ENTRY, ControlPanel
from app.scene.playback import MeasuredTrack, PlanTrack, Player, Track
from app.scene.plots import length_plot, speed_plot, tension_plot
from app.scene.routing_actions import (
    compare_words,
    continue_offer,
    fastest_words,
    progress_teller,
)
from app.scene.shading import shade_workspace
from app.scene.summary import (
    bad_segments,
    drive_words,
    message_html,
    plan_summary_md,
    replay_md,
    run_label,
    waypoint_table_md,
)
from app.scene.view import WallView
from app.scene.watch import RunWatch
from app.scene.who import operator_of
from cdpr_core import (
    CdprError,
    Mission,
    Plan,
    PlanningError,
    Plant,
    WorkspaceMap,
    plan_id_for,
    workspace_map,
)

log = logging.getLogger("cdpr.scene")
NO_PLAN_MD = "*No plan yet: add waypoints, then press Plan preview.*"

LOOPBACK = "127.0.0.1"
WORKSPACE_RESOLUTION_MM = 20.0
RUN_LIST_LIMIT = 30
TOLD_KEPT = 50
MESSAGE_SHOWN_S = 15.0  # the message line clears itself after this
DEFAULT_NAME = "draft"  # the draft's name until the operator gives one

P = ParamSpec("P")
R = TypeVar("R")


class Notifiable(Protocol):
    def add_notification(self, title: str, body: str, **kwargs: Any) -> Any: ...


def client_html_path() -> Path:
    """viser's prebuilt, self-contained client page (no internet needed)."""
    return Path(viser.__file__).resolve().parent / "client" / "build" / "index.html"


def _action(
    title: str,
) -> Callable[
    [Callable[Concatenate[Scene, Any, P], None]], Callable[Concatenate[Scene, Any, P], None]
]:
    """Run an operator action; a refusal becomes a notification to that client, in words."""

    def wrap(
        method: Callable[Concatenate[Scene, Any, P], None],
    ) -> Callable[Concatenate[Scene, Any, P], None]:
        @functools.wraps(method)
        def run(self: Scene, client: Any, /, *args: P.args, **kwargs: P.kwargs) -> None:
            try:
                method(self, client, *args, **kwargs)
            except SceneError as exc:  # the scene's own refusals (app/scene/errors.py)
                self.tell(client, title, str(exc), "yellow")
            except (AppError, DriveError) as exc:
                self.tell(client, title, exc.detail, "red")
            except CdprError as exc:
                self.tell(client, title, str(exc), "red")
            except Exception as exc:  # a fault inside, never a refusal: the log says where
                log.exception("scene action %r failed", title)
                self.tell(client, title, inside_error_words(exc), "red")

        return run

    return wrap


@dataclass(frozen=True)
class Preview:
    """The plan on show: the previewed draft (dispatchable) or a replayed mission or run."""

    plan: Plan
    source: str  # "draft", "mission <name>", "run <id>"


class Scene:
    """The 3D scene of the console (see the module docstring)."""

    def __init__(
        self, services: SceneServices, *, workspace_resolution_mm: float = WORKSPACE_RESOLUTION_MM
    ):
        self.services = services
        self.robot = services.robot
        self.draft = Draft(self.robot)
        self._resolution_mm = workspace_resolution_mm
        self._lock = threading.RLock()
        self._server: viser.ViserServer | None = None
        self._view: WallView | None = None
        self._panel: ControlPanel | None = None
        self._workspace: WorkspaceMap | None = None  # the feasible area, shaded (start)
        self._player = Player(self._show_frame)
        self._feed = LiveFeed(self._read_live, self._show_live)
        self._selected: int | None = None
        self._preview: Preview | None = None
        self._track: Track | None = None
        self._drag_origin: dict[int, tuple[float, float]] = {}
        self._client_page: dict[str, bytes] = {}
        self._lists_shown: tuple[list[str], list[str]] = ([], [])
        self._watch: RunWatch | None = None
        self._told_all: deque[dict[str, str]] = deque(maxlen=TOLD_KEPT)
        self._told: deque[dict[str, str]] = deque(maxlen=TOLD_KEPT)
        self._message: dict[str, str] | None = None
        self._message_timer: threading.Timer | None = None
        self._run_labels: dict[str, str] = {}  # label in the past-runs list -> run id
        self._replay: tuple[str, str, str | None, int] | None = None  # label, state, reason, n
        self._dispatch_shown: tuple[str | None] | None = None
        self._match_cache: tuple[tuple[int, str], DraftState, bool] | None = None
        self._key: str | None = None

    # -- lifecycle ---------------------------------------------------------------------------

    def start(self) -> None:
        """Start viser on loopback, draw the wall and the panel, start the feeds."""
        settings = self.services.settings
        self._key = gate.new_key()  # before viser listens: its port admits only this key
        server = viser.ViserServer(host=LOOPBACK, port=settings.viser_port, verbose=False)
        self._server = server
        try:
            gate.verify_refuses(server.get_port())
        except Exception:
            self.stop()  # never leave an ungated port listening
            raise
        self._view = WallView(server, self.robot, self.services.plant.plant)
        self.services.plant.on_move(self._station_moved)
        workspace = workspace_map(self.robot, self._resolution_mm)
        self._workspace = workspace
        top_n = self._view.show_workspace(workspace)
        self._panel = ControlPanel(server, self.robot, self)
        self._panel.show_legend(margin_legend_html(top_n, 100 * workspace.feasible_fraction))
        self._view.on_wall_click(self.click_wall)
        self._view.on_click_refused(
            lambda c, words: self.tell(c, "Click not used", words, "yellow")
        )
        self._view.on_marker_click(self.select_waypoint)
        self._view.on_marker_drag(self.drag_waypoint)
        self.draft.on_change(self._draft_changed)
        self._draft_changed(self.draft.state)
        self._watch = RunWatch(
            self.services.dispatcher,
            self.services.drive,
            self._view,
            self._panel,
            tell_all=lambda *args, **kwargs: self.tell_all(*args, **kwargs),
            draft_name=lambda: self.draft.state.name,
            refresh_lists=self._refresh_lists,
        )
        cameras = self.services.captures
        if cameras is not None:  # footprints on the wall, the latest picture in the Run tab
            feed = CameraFeed(self._view, self._panel, cameras.data_dir)
            cameras.add_listener(feed.captured)
        self._update_dispatch()
        self._refresh_lists()
        self._player.start()
        self._feed.start()
        log.info("scene: viser on %s:%d (loopback only)", LOOPBACK, server.get_port())

    def stop(self) -> None:
        with self._lock:
            if self._message_timer is not None:
                self._message_timer.cancel()
        self._feed.stop()
        self._player.stop()
        if self._server is not None:
            self._server.stop()
            self._server = None
        if self._key is not None:
            gate.forget(self._key)
            self._key = None

    @property
    def port(self) -> int:
        if self._server is None:
            raise RuntimeError("the scene is not started")
        return self._server.get_port()

    @property
    def upstream_headers(self) -> dict[str, str]:
        """What the console's proxy sends on its handshake to viser's port (the key)."""
        if self._key is None:
            raise RuntimeError("the scene is not started")
        return {gate.KEY_HEADER: self._key}

    def client_html(self, gzipped: bool = False) -> bytes:
        """viser's client page (about 800 kB), read and gzipped once."""
        with self._lock:
            if not self._client_page:
                raw = client_html_path().read_bytes()
                self._client_page = {"raw": raw, "gzip": gzip.compress(raw, compresslevel=6)}
            return self._client_page["gzip" if gzipped else "raw"]

    @property
    def server(self) -> viser.ViserServer:
        if self._server is None:
            raise RuntimeError("the scene is not started")
        return self._server

    @property
    def view(self) -> WallView:
        assert self._view is not None, "the scene is not started"
        return self._view

    @property
    def panel(self) -> ControlPanel:
        assert self._panel is not None, "the scene is not started"
        return self._panel

    def state(self) -> dict[str, Any]:
        """The scene's shared state, for the page and for tests (no handles)."""
        draft = self.draft.state
        preview = self._preview
        clients = [] if self._server is None else list(self._server.get_clients().values())
        return {
            "draft": {
                "name": draft.name,
                "waypoints": [
                    {"label": w.label, "x_mm": w.x_mm, "y_mm": w.y_mm, "dwell_s": w.dwell_s}
                    for w in draft.waypoints
                ],
                "profile": {
                    "kind": draft.profile.kind,
                    "v_max_mm_s": draft.profile.v_max_mm_s,
                    "a_max_mm_s2": draft.profile.a_max_mm_s2,
                    "j_max_mm_s3": draft.profile.j_max_mm_s3,
                    "platform_limits": draft.profile.platform_limits,
                },
                "dwell_default_s": draft.dwell_default_s,
                "can_undo": self.draft.can_undo,
                "can_redo": self.draft.can_redo,
            },
            "selected": self._selected,
            "preview": None
            if preview is None
            else {
                "plan_id": preview.plan.plan_id,
                "source": preview.source,
                "feasible": preview.plan.feasible,
                "duration_s": preview.plan.duration_s,
                "dispatchable": self._dispatchable(preview) is None,
                "violations": [v.message for v in preview.plan.violations],
            },
            "animation": {
                "t_s": self._player.t_s,
                "duration_s": self._player.duration_s,
                "playing": self._player.playing,
                "speed": self._player.speed,
            },
            "live": self._feed.last.__dict__,
            "home_camera": None if self._view is None else self._view.home_camera(),
            "clients": [_camera_of(c) for c in clients],
            # who is in the scene: the signed-in names behind its clients (app/scene/who.py)
            "operators": sorted(operator_of(self._server, c) for c in clients),
            "told_everyone": list(self._told_all),  # the last messages told to all
            "told": list(self._told),  # the last messages of the message line
            "message": self._message,  # what the message line says now (None: nothing)
            "replay": None if self._replay is None else self._replay[0],
            "dispatch_blocked": None if self._dispatch_shown is None else self._dispatch_shown[0],
            "measured_points": 0 if self._watch is None else self._watch.trail_points,
            "replayed_points": 0 if self._view is None else self._view.replayed_points,
            "wall_labels": None if self._view is None else self._view.wall_labels(),
        }

    # -- telling operators -------------------------------------------------------------------

    def tell(
        self, client: Notifiable | None, title: str, body: str, color: NoticeColor = "blue"
    ) -> None:
        """Say something in the message line (every operator shares the panel)."""
        log.info("scene: %s: %s", title, body)
        self._show_message(title, body, color)

    def tell_all(
        self, title: str, body: str, color: NoticeColor = "blue", notify: bool = False
    ) -> None:
        """Say something to everyone; ``notify`` also pops it up (rare events only: notices
        stack over the scene's top left, where the wall is)."""
        log.info("scene (all): %s: %s", title, body)
        with self._lock:
            self._told_all.append({"title": title, "body": body, "color": color})
        self._show_message(title, body, color)
        if self._server is None or not notify:
            return
        for client in list(self._server.get_clients().values()):
            client.add_notification(title, body, color=color, auto_close_seconds=10.0)

    def _show_message(self, title: str, body: str, color: str) -> None:
        message = {"title": title, "body": body, "color": color}
        with self._lock:
            self._told.append(message)
            self._message = message
            if self._message_timer is not None:
                self._message_timer.cancel()
            timer = threading.Timer(MESSAGE_SHOWN_S, self._clear_message, args=(message,))
            timer.daemon = True
            self._message_timer = timer
        timer.start()
        if self._panel is not None:
            self._panel.show_message(message_html(title, body, color))

    def _clear_message(self, message: dict[str, str]) -> None:
        with self._lock:
            if self._message is not message:
                return  # a newer message replaced it
            self._message = None
        if self._panel is not None:
            self._panel.show_message(message_html("", "", ""))

    # -- the draft ---------------------------------------------------------------------------

    def _draft_changed(self, state: DraftState) -> None:
        with self._lock:
            n = len(state.waypoints)
            if self._selected is not None and self._selected >= n:
                self._selected = n - 1 if n else None
            selected = self._selected
            points = np.array([[w.x_mm, w.y_mm] for w in state.waypoints]).reshape(-1, 2)
            if self._view is not None:
                self._view.show_waypoints(points, [w.label for w in state.waypoints], selected)
                self._show_path()
            if self._panel is not None:
                where = addresses(self.services.plant.plant, [tuple(p) for p in points])
                table = waypoint_table_md(state, selected, where)
                chosen = where[selected] if selected is not None and selected < len(where) else None
                self._panel.show_draft(state, selected, table, chosen)
                if self._preview is not None:
                    stale = self._preview.source == "draft" and not self._matches_draft(
                        self._preview.plan
                    )
                    self._panel.show_summary(plan_summary_md(self._preview.plan, stale=stale))
        self._update_dispatch()

    def _draft_mission(self) -> Mission | None:
        try:
            return self.draft.state.to_mission()
        except DraftError:
            return None

    def _matches_draft(self, plan: Plan) -> bool:
        state = self.draft.state
        key = (id(state), plan.plan_id)
        cached = self._match_cache
        if cached is not None and cached[0] == key and cached[1] is state:
            return cached[2]  # asked at 25 Hz by the Dispatch button; the draft rarely changes
        mission = self._draft_mission()
        station = self.services.plant.station
        matches = mission is not None and plan_id_for(mission, self.robot, station) == plan.plan_id
        self._match_cache = (key, state, matches)
        return matches

    def _show_path(self) -> None:
        """Straight segments through the draft's waypoints; red where the current plan fails."""
        preview = self._preview
        if preview is not None and (preview.source != "draft" or self._matches_draft(preview.plan)):
            path = np.array([w.frame_mm for w in preview.plan.waypoints]).reshape(-1, 2)
            self.view.show_plan_path(path, bad_segments(preview.plan.violations))
            return
        state = self.draft.state
        path = np.array([[w.x_mm, w.y_mm] for w in state.waypoints]).reshape(-1, 2)
        self.view.show_plan_path(path)

    def _select(self, index: int | None) -> None:
        with self._lock:
            self._selected = index
        self._draft_changed(self.draft.state)

    @_action("Waypoint refused")
    def click_wall(self, client: Any, x_mm: float, y_mm: float) -> None:
        """A click on the wall: a new defect waypoint there, if the platform can hold still,
        labelled with its tube and elevation; the message line says where it is."""
        plant = self.services.plant.plant
        where = where_words(plant, x_mm, y_mm)
        try:
            index = self.draft.add(x_mm, y_mm, label=default_label(plant, x_mm, y_mm))
        except DraftError as exc:
            raise DraftError(f"{where}: {exc}") from exc
        self.tell(client, "Waypoint added", where)
        self._select(index)

    @_action("Waypoint not moved")
    def edit_address(self, client: Any, tube: Any, elevation_m: Any) -> None:
        """A typed tube and elevation: the selected waypoint moves to that tube's axis."""
        try:
            x, y = frame_of(self.services.plant.plant, tube, elevation_m)
            self.draft.move_to(self._selected_index(), x, y)
        finally:
            self._draft_changed(self.draft.state)  # show the kept values after a refusal

    def _station_moved(self, plant: Plant) -> None:
        """The frame moved (PUT /plant/station): the wall is drawn around the new station,
        and the draft's points are on other tubes now."""
        if self._view is None:
            return
        self._view.show_plant(plant)
        station = plant.station
        self.tell_all(
            "Frame moved",
            f"now on the {station.wall} wall, P1 at u {station.frame_origin_u_mm / 1000:.3f} m, "
            f"EL {station.frame_origin_elevation_mm / 1000:.3f} m: plan again before dispatching",
        )
        self._draft_changed(self.draft.state)

    @_action("Waypoint")
    def select_waypoint(self, client: Any, index: int) -> None:
        n = len(self.draft.state.waypoints)
        if not isinstance(index, int) or not 0 <= index < n:
            raise DraftError(
                f"there is no waypoint {index + 1 if isinstance(index, int) else index}"
            )
        self._select(index)

    @_action("Waypoint not moved")
    def drag_waypoint(
        self, client: Any, index: int, phase: str, point_mm: tuple[float, float] | None
    ) -> None:
        """A drag of a marker: it follows the pointer; on release the waypoint moves there."""
        state = self.draft.state
        if not 0 <= index < len(state.waypoints):
            return
        if phase == "start":
            point = state.waypoints[index]
            self._drag_origin[index] = (point.x_mm, point.y_mm)
            return
        if phase != "end":
            return
        self._drag_origin.pop(index, None)
        try:
            if point_mm is None:
                raise DraftError("the drag ended off the wall")
            self.draft.move_to(index, *point_mm)
            self._select(index)
        finally:
            self._draft_changed(self.draft.state)  # snap the marker back if refused

    def _selected_index(self) -> int:
        if self._selected is None:
            raise DraftError("select a waypoint first (click its marker or pick it in the list)")
        return self._selected

    @_action("Waypoint not changed")
    def edit_waypoint(self, client: Any, field: str, value: Any) -> None:
        try:
            self.draft.set_field(self._selected_index(), field, value)
        finally:
            self._draft_changed(self.draft.state)  # show the kept value after a refusal

    @_action("Waypoint not deleted")
    def delete_waypoint(self, client: Any) -> None:
        self.draft.delete(self._selected_index())

    @_action("Waypoint not moved")
    def move_waypoint(self, client: Any, offset: int) -> None:
        self._select(self.draft.move(self._selected_index(), offset))

    @_action("Undo")
    def undo(self, client: Any) -> None:
        self.draft.undo()

    @_action("Redo")
    def redo(self, client: Any) -> None:
        self.draft.redo()

    @_action("Clear")
    def clear_waypoints(self, client: Any) -> None:
        """An empty draft, and nothing left of earlier work: no plan, replay or past path."""
        self.draft.clear()
        self._forget_shown()
        self._select(None)

    def _forget_shown(self) -> None:
        """Drop the preview, the animation, the replay and an ended run's measured path, so
        that what is drawn and said is only the new draft's (and an active run's)."""
        with self._lock:
            self._preview = None
            self._track = None
            self._replay = None
        self._player.load(0.0)
        view, panel = self.view, self.panel
        view.show_ghost(None)
        view.show_replayed_path(np.zeros((0, 2)))
        if self._watch is not None:
            self._watch.forget_ended_trail()
        panel.show_summary(NO_PLAN_MD)
        panel.show_plots(
            (length_plot(None), speed_plot(None, self.robot), tension_plot(None, self.robot))
        )
        panel.show_duration(0.0)
        panel.show_replay_info("")
        self._show_path()
        self._update_dispatch()

    @_action("Profile not changed")
    def set_profile(self, client: Any, /, **changes: Any) -> None:
        try:
            self.draft.set_profile(**changes)
        finally:
            self._draft_changed(self.draft.state)

    @_action("Default dwell not changed")
    def set_dwell_default(self, client: Any, value: Any) -> None:
        try:
            self.draft.set_dwell_default(value)
        finally:
            self._draft_changed(self.draft.state)

    # -- planning and the animation ------------------------------------------------------------

    @_action("Plan")
    def plan(self, client: Any) -> None:
        """Plan the draft through the plan service (cached by plan_id for dispatch). An
        unnamed draft is named by the time first, so that its runs can be told apart."""
        if self.draft.state.name == DEFAULT_NAME and self.draft.state.waypoints:
            self.draft.set_name(f"draft-{datetime.now(UTC):%Y%m%d-%H%M}")
        plan = self._plan_mission(self.draft.state.to_mission())
        self._show_preview(Preview(plan, "draft"))
        if plan.feasible:
            self.tell(client, "Plan", f"feasible, {plan.duration_s:.2f} s: ready to dispatch")
        else:
            self.tell(
                client,
                "Plan is infeasible",
                f"{len(plan.violations)} limit(s) broken; first: {plan.violations[0].message}",
                "red",
            )

    @_action("Fastest order")
    def fastest_order(self, client: Any) -> None:
        """Reorder the draft's defects (the first waypoint stays first) to the order the
        plan service times fastest, as one undoable edit, and preview its plan."""
        mission = self.draft.state.to_mission()
        hear = progress_teller(
            len(mission.waypoints) - 1, lambda words: self.tell(client, "Fastest order", words)
        )
        plan, route = self.services.plans.plan_ordered(mission, "fastest", on_progress=hear)
        self.draft.reorder(route["order"])
        self._show_preview(Preview(plan, "draft"))
        self.tell(client, "Fastest order", fastest_words(route), "green")

    @_action("Compare profiles")
    def compare_profiles(self, client: Any) -> None:
        """Which profile kind and shaping reach the previewed plan's last sharp picture
        first (a dozen plans in a plan worker, kept per plan), in the message line."""
        preview = self._preview
        if preview is None:
            raise DraftError("no plan to compare: press Plan preview first")
        self.tell(client, "Compare profiles", "planning each profile kind and shaping ...")
        answer = fastest_for(preview.plan, self.services.plans.workers)
        self.tell(client, "Compare profiles", compare_words(answer), "green")

    @_action("Continue refused")
    def continue_run(self, client: Any) -> None:
        """Continue the newest stopped run over its defects left (POST /runs/{id}/continue)."""
        offer = continue_offer(self.services.dispatcher)
        if offer is None:
            raise DraftError("no stopped run with defects left to continue")
        run = continue_run(
            offer[0],
            dispatcher=self._dispatcher(),
            plans=self.services.plans,
            missions=self.services.missions,
        )
        who = self._record(client, "run.continue", run.run_id, {"continues": offer[0]})
        if self.services.findings is not None:
            meta = self.services.findings.store.run_meta(offer[0]) or {}
            self.services.findings.store.record_run(run.run_id, who, meta.get("work_order"))
        if self._watch is not None:
            self._watch.watch(run.run_id)
        self.panel.show_continue(None)
        self.tell_all("Run dispatched", f"continuing run {offer[0][:8]}: run {run.run_id[:8]}")

    def _plan_mission(self, mission: Mission) -> Plan:
        try:
            plan: Plan = self.services.plans.plan(mission)
        except PlanningError as exc:
            if exc.plan is None:
                raise
            plan = exc.plan
        return plan

    def _show_preview(self, preview: Preview, track: Track | None = None) -> None:
        plan = preview.plan
        if not preview.source.startswith("run "):
            self._forget_shown()  # an earlier replay or ended run is not this plan's
        with self._lock:
            self._preview = preview
            self._track = track or PlanTrack(plan)
        panel = self.panel
        panel.show_summary(plan_summary_md(plan))
        panel.show_plots(
            (length_plot(plan), speed_plot(plan, self.robot), tension_plot(plan, self.robot))
        )
        self._show_path()
        panel.show_duration(self._track.duration_s)
        self._player.load(self._track.duration_s)
        self._update_dispatch()

    def _show_frame(self, t_s: float) -> None:
        track = self._track
        if track is None or self._view is None:
            return
        self._view.show_ghost(track.position_at(t_s))
        if self._panel is not None:
            self._panel.show_time(t_s)
            replay = self._replay
            if replay is not None and not self._player.playing:
                ended = t_s >= self._player.duration_s  # the text says when the replay is over
                self._panel.show_replay_info(replay_md(*replay, ended=ended))

    @_action("Animation")
    def play(self, client: Any) -> None:
        if self._track is None:
            raise DraftError("plan a preview first: there is nothing to animate")
        self._player.play()

    @_action("Animation")
    def pause_animation(self, client: Any) -> None:
        self._player.pause()

    @_action("Animation")
    def seek(self, client: Any, t_s: Any) -> None:
        if isinstance(t_s, bool) or not isinstance(t_s, int | float):
            raise DraftError(f"the time must be a number of seconds, got {t_s!r}")
        self._player.seek(float(t_s))

    @_action("Animation")
    def set_speed(self, client: Any, name: str) -> None:
        self._player.set_speed(name)

    def set_shading(self, client: Any, name: str) -> None:
        """Shade the feasible area by tension margin or lowest mode (app/scene/shading.py)."""
        if self._view is not None and self._panel is not None and self._workspace is not None:
            shade_workspace(self._view, self._panel, self._workspace, name)

    # -- the drive and runs --------------------------------------------------------------------

    def _record(
        self, client: Any, action: str, subject: str, data: dict[str, Any] | None = None
    ) -> str:
        """Put a write done in the scene into the record of who did what, under the
        signed-in name behind ``client`` (app/scene/who.py); the name, for the caller."""
        who = operator_of(self._server, client)
        findings = self.services.findings
        if findings is not None:
            findings.store.record_action(who, action, subject, data)
        return who

    def _dispatcher(self) -> Any:
        dispatcher = self.services.dispatcher
        if dispatcher is None:
            raise ConflictError("no dispatcher is running in this console")
        return dispatcher

    def _dispatchable(self, preview: Preview) -> str | None:
        """None when ``preview`` may be dispatched, else why not."""
        plan = preview.plan
        if not self._matches_draft(plan):
            return "the draft changed since the preview: press Plan preview again"
        if not plan.feasible:
            return (
                f"the previewed plan breaks {len(plan.violations)} limit(s) "
                f"(first: {plan.violations[0].message}); change the draft and plan again"
            )
        return None

    def _dispatch_blocked(self) -> str | None:
        """Why Dispatch would be refused now, in words; None when it would be taken."""
        preview = self._preview
        if preview is None or preview.source.startswith("run "):
            return "press Plan preview first: only a previewed draft is dispatched"
        why = self._dispatchable(preview)
        if why is not None:
            return why
        if self.services.dispatcher is None:
            return "no dispatcher is running in this console"
        live = self._feed.last
        if live.run_active or live.run_stopping:
            return "a run is still going: wait for it to end, or abort it"
        words, step, first = drive_words(live)
        if step == 2:
            return None
        if step == 1:
            return "the drive is not homed: press Home"
        if step == 0:
            return f"{words}: {first}Enable, then Home"
        return f"{words}: {first or 'wait for the drive'}"

    def _update_dispatch(self) -> None:
        if self._panel is None:
            return
        why = self._dispatch_blocked()
        with self._lock:
            if self._dispatch_shown == (why,):
                return
            self._dispatch_shown = (why,)
        self._panel.show_dispatch(why)

    @_action("Dispatch refused")
    def dispatch(self, client: Any) -> None:
        """Send exactly the previewed plan (by its plan_id) to the dispatcher."""
        preview = self._preview
        if preview is None:
            raise DraftError("press Plan preview first: only a previewed plan is dispatched")
        why = self._dispatchable(preview)
        if why is not None:
            raise DraftError(why)
        try:
            plan = self.services.plans.get(preview.plan.plan_id)
        except NotFoundError:  # evicted from the cache: the same plan, by content hash
            self.services.plans.remember(preview.plan)
            plan = self.services.plans.get(preview.plan.plan_id)
        run = self._dispatcher().dispatch(plan, move_to_start=True)
        work_order = plan.mission.work_order
        who = self._record(
            client, "run.dispatch", run.run_id, {"plan_id": plan.plan_id, "work_order": work_order}
        )
        if self.services.findings is not None:
            self.services.findings.store.record_run(run.run_id, who, work_order)
        if self._watch is not None:
            self._watch.watch(run.run_id)
        self.view.show_replayed_path(np.zeros((0, 2)))
        self.tell_all(
            "Run dispatched", f"run {run_label(run.run_id, run.mission_name, _created(run))}"
        )

    @_action("Run command refused")
    def run_command(self, client: Any, command: str) -> None:
        dispatcher = self._dispatcher()
        run = dispatcher.current_run()
        if run is None:
            raise ConflictError("no run is active")
        actions = {
            "Pause": dispatcher.pause,
            "Resume": dispatcher.resume,
            "Abort": dispatcher.abort,
        }
        if command not in actions:
            raise DraftError(f"unknown run command '{command}'")
        info = actions[command](run.run_id)
        self._record(client, f"run.{command.lower()}", run.run_id)
        label = run_label(info.run_id, info.mission_name, _created(info))
        self.tell(client, f"Run {command.lower()}", f"run {label} is {info.state}")

    @_action("Drive command refused")
    def drive_command(self, client: Any, command: str) -> None:
        drive = self.services.drive
        if drive is None:
            raise ConflictError("no drive is connected to this console")
        dispatcher = self._dispatcher()  # refuses enable and home during a run
        actions = {
            "Enable": dispatcher.enable,
            "Home": dispatcher.home,
            "Fault reset": dispatcher.fault_reset,
        }
        if command not in actions:
            raise DraftError(f"unknown drive command '{command}'")
        actions[command]()
        words = {"Enable": "drive.enable", "Home": "drive.home", "Fault reset": "drive.reset"}
        self._record(client, words[command], "drive")
        self.tell(client, command, f"{command}: done")

    @_action("Acknowledge refused")
    def acknowledge_estop(self, client: Any) -> None:
        """Release a latched emergency stop, through the dispatcher as REST does
        (POST /api/v1/drive/reset)."""
        dispatcher = self._dispatcher()
        if dispatcher.estop_latched_at is None:
            raise DraftError("no emergency stop is latched")
        dispatcher.fault_reset()
        self._record(client, "drive.reset", "drive")
        self.tell_all("Emergency stop acknowledged", "press Enable, then Home", "green")

    def emergency_stop(self, client: Any) -> None:
        """Stop in every state: the dispatcher's emergency stop, else the drive's quick stop."""
        try:
            self._dispatcher().emergency_stop()
        except Exception as exc:
            log.exception("scene: emergency stop through the dispatcher failed")
            try:
                self.services.drive.quick_stop("emergency stop")
            except Exception:
                log.exception("scene: quick stop of the drive failed too")
                self.tell(client, "EMERGENCY STOP FAILED", f"{exc}: cut the power", "red")
                return
        try:  # after the stop: recording never delays it
            self._record(client, "estop", "drive")
        except Exception:
            log.exception("scene: the emergency stop was not recorded")
        self.tell_all(
            "EMERGENCY STOP",
            "pressed in the scene: latched until acknowledged",
            "red",
            notify=True,
        )

    # -- missions and replays ----------------------------------------------------------------

    @_action("Mission not saved")
    def save_mission(self, client: Any, name: str) -> None:
        """Save the draft as ``<name>.json``; an existing file only if it is the one opened."""
        if name != self.draft.state.name:
            self.draft.set_name(name)
        state = self.draft.state
        mission = state.to_mission()
        missions = self.services.missions
        action = "mission.create"
        try:
            entry = missions.create(mission)
        except ConflictError:
            if state.opened_version is None:
                raise ConflictError(
                    f"a mission named '{mission.name}' exists already: open it first to "
                    "replace it, or choose another name"
                ) from None
            entry = missions.replace(mission.name, mission, if_match=state.opened_version)
            action = "mission.replace"
        self._record(client, action, entry.name, {"version": entry.version})
        self.draft.mark_saved(entry.version)
        self._refresh_lists()
        self.tell(client, "Mission saved", f"'{entry.name}' (version {entry.version})", "green")

    @_action("Mission not opened")
    def open_mission(self, client: Any, name: str, replay: bool = False) -> None:
        if name == NO_ENTRY:
            raise DraftError("pick a saved mission first (Refresh lists if it is new)")
        entry = self.services.missions.get(name)
        if entry.mission is None:
            raise DraftError(f"mission '{name}' is not valid: {entry.error}")
        frame_form = in_frame_form(entry.mission, self.robot, self.services.plant.plant)
        self.draft.load(DraftState.from_mission(frame_form, entry.version, self.draft.state))
        self._forget_shown()
        self._select(0)
        if replay:
            plan = self._plan_mission(entry.mission)
            self._show_preview(Preview(plan, "draft"))
            self._player.play()
        self.tell(client, "Mission opened", f"'{name}': {len(entry.mission.waypoints)} waypoints")

    @_action("Run not replayed")
    def replay_run(self, client: Any, run_id: str) -> None:
        """Animate a past run: its planned path with the measured one over it."""
        if run_id == NO_ENTRY:
            raise DraftError("pick a past run first (Refresh lists if it is new)")
        run_id = self._run_labels.get(run_id, run_id)
        dispatcher = self._dispatcher()
        run = dispatcher.get_run(run_id)
        record = self.services.runs.run_record(run.run_id)
        mission = Mission.model_validate_json(json.dumps(record["mission"]))
        plan = self._plan_mission(mission)
        rows = dispatcher.telemetry(run.run_id)
        measured = _measured_points(rows)
        track: Track = PlanTrack(plan)
        if measured.shape[0] >= 2:
            track = MeasuredTrack(measured[:, 0], measured[:, 1:])
        self._forget_shown()
        replay = (
            run_label(run.run_id, run.mission_name, _created(run)),
            str(run.state),
            run.reason,
            int(measured.shape[0]),
        )
        with self._lock:
            self._replay = replay
        self._show_preview(Preview(plan, f"run {run.run_id}"), track)
        self.view.show_replayed_path(measured[:, 1:])
        self.panel.show_replay_info(replay_md(*replay))
        self._player.play()

    @_action("Lists")
    def refresh_lists(self, client: Any) -> None:
        self._refresh_lists()

    def _refresh_lists(self) -> None:
        missions = [e.name for e in self.services.missions.list() if e.mission is not None]
        runs: list[str] = []
        labels: dict[str, str] = {}
        if self.services.dispatcher is not None:
            for info in self.services.dispatcher.list_runs(RUN_LIST_LIMIT, 0):
                label = (
                    f"{run_label(info.run_id, info.mission_name, _created(info))} ({info.state})"
                )
                labels[label] = info.run_id
                runs.append(label)
        try:
            offer = continue_offer(self.services.dispatcher)
        except Exception:  # a report that cannot be read must not stop the lists' refresh
            log.exception("scene: the continue offer of the newest run could not be read")
            offer = None
        self.panel.show_continue(None if offer is None else offer[1])
        with self._lock:
            self._run_labels = labels
            if (missions, runs) == self._lists_shown:
                return
            self._lists_shown = (missions, runs)
        self.panel.show_lists(missions, runs)

    # -- the live feed: its effects are app.scene.watch's ------------------------------------

    def _read_live(self) -> Snapshot | DriveTelemetry | None:
        return None if self._watch is None else self._watch.read()

    def _show_live(self, live: LiveState) -> None:
        if self._watch is not None:
            self._watch.show(self._watch.with_phase(live))
        if self._panel is not None:
            self._panel.show_estop(live.estop_latched_at is not None)
        self._update_dispatch()


def _created(info: Any) -> str | None:
    created = getattr(info, "created_at", None)
    return None if created is None else str(created)


def _camera_of(client: viser.ClientHandle) -> dict[str, Any]:
    camera = client.camera
    return {
        "client_id": client.client_id,
        "position": [float(v) for v in camera.position],
        "look_at": [float(v) for v in camera.look_at],
        "fov_rad": float(camera.fov),
        "image_width": int(camera.image_width),
        "image_height": int(camera.image_height),
    }


def _measured_points(rows: list[dict[str, Any]]) -> np.ndarray:
    """(t_s, x_mm, y_mm) rows of a run's telemetry where the position is known, (N, 3)."""
    points = [
        (float(r["t_s"]), float(r["x_mm"]), float(r["y_mm"]))
        for r in rows
        if r.get("x_mm") is not None and r.get("y_mm") is not None and r.get("t_s") is not None
    ]
    out = np.array(points, dtype=np.float64).reshape(-1, 3)
    if out.shape[0]:
        out[:, 0] -= out[0, 0]
    return out
