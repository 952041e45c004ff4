"""The composition root: ``create_app(settings)`` builds every service in the lifespan.

Nothing is built at import time. ``python -m app`` (app/__main__.py) serves it with the
HTTP guard, TLS and the raised file limit, with settings from the environment (``CDPR_*``);
``python -m uvicorn app.main:create_app --factory`` serves the same app without them.
"""

from __future__ import annotations

import gc
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from functools import partial

from anyio import to_thread
from fastapi import FastAPI

from app.api import (
    captures,
    docs,
    drive,
    findings,
    health,
    missions,
    pages,
    plans,
    runs,
    security_headers,
    telemetry,
)
from app.api import plant as plant_api
from app.api.limits import BodySizeLimit
from app.api.problems import install_problem_handlers
from app.api.wire.openapi import install_schema_names, operation_id
from app.auth import TokenRegistry, load_or_create_tokens
from app.drive import Drive
from app.drive.build import build_drive
from app.findings.build import build_findings
from app.idempotency import IdempotencyStore
from app.link.process_link import ProcessLink
from app.missions import MissionStore
from app.plans import PlanService, PlanWorkers
from app.plant import PlantService
from app.runs import Dispatcher, RunStore
from app.runs.captures import build_captures, camera_scene
from app.runs.dispatcher import LOOKAHEAD_S, default_tick_s
from app.runs.store import Retention
from app.services import Services
from app.settings import EXAMPLES_DIR, Settings
from cdpr_core import RobotConfig
from cdpr_core.allocator import tune_allocator

log = logging.getLogger("cdpr")
API_PREFIX = "/api/v1"

DESCRIPTION = """Operator console for planar cable-driven boiler-wall inspection robots.

Every endpoint but `/health` needs `Authorization: Bearer <token>`: the `viewer` role reads,
the `operator` role also writes, plans and moves the robot. Errors are
`application/problem+json`. Lengths are mm, times s, forces N.
"""


def build_services(
    settings: Settings, *, drive: Drive | None = None, dispatcher: Dispatcher | None = None
) -> Services:
    """Everything the console runs, from settings alone; the lifespan starts and stops it.

    ``drive`` and ``dispatcher``, when given, are used instead of the ones the settings
    name (a test's stand-ins), so that every service built here holds the same ones; a
    given drive runs its cycle in the dispatcher's thread, whatever ``drive_link`` says."""
    robot = RobotConfig.load(settings.robot_path)
    plant = PlantService(settings.plant_path, robot, settings.data_dir)  # a bad file: no start
    # Files are checked before anything starts: a bad ground truth names its field.
    wall = camera_scene(settings, plant.plant) if settings.enable_camera else None
    link = None
    if drive is None and settings.drive_link == "process":
        # First: a bad drive setting starts nothing else (the link's drive refuses it there,
        # and the link process ends). The link owns the drive; ``drive`` is its stand-in.
        link = ProcessLink(
            partial(build_drive, settings, robot),
            default_tick_s(settings.clock),
            LOOKAHEAD_S,
            paced=settings.clock == "realtime",
        )
        drive = link.drive
    elif drive is None:
        drive = build_drive(settings, robot)
    tokens = TokenRegistry(load_or_create_tokens(settings.api_tokens, settings.data_dir))
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    runs = RunStore(
        settings.database_path,
        Retention(
            full_rate_s=settings.telemetry_full_rate_days * 86_400,
            decimated_hz=settings.telemetry_decimated_hz,
            every_s=settings.telemetry_prune_every_s,
        ),
    )
    cameras = (
        None
        if wall is None
        else build_captures(settings, robot, runs, wall, plant=lambda: plant.plant)
    )
    if dispatcher is None:
        dispatcher = Dispatcher(
            drive,
            runs,
            robot,
            clock=settings.clock,
            cameras=cameras,
            station=lambda: plant.station,
            link=link,
        )
    return Services(
        settings=settings,
        robot=robot,
        tokens=tokens,
        missions=MissionStore(settings.user_missions_dir, examples=EXAMPLES_DIR),
        plans=PlanService(
            robot,
            settings.plan_cache_size,
            PlanWorkers(robot, settings.plan_workers),
            cache_bytes=settings.plan_cache_bytes,
            plant=lambda: plant.plant,
        ),
        plant=plant,
        runs=runs,
        drive=drive,
        dispatcher=dispatcher,
        idempotency=IdempotencyStore(settings.data_dir / "idempotency.sqlite3"),
        findings=build_findings(settings, dispatcher, plant.plant),
        captures=cameras,
    )


def stop_services(services: Services) -> None:
    """In reverse order of dependence: the scene reads everything, the dispatcher the store."""
    if services.scene is not None:
        services.scene.stop()
    services.dispatcher.stop()  # an active run decelerates and is marked interrupted
    services.drive.close()  # after the dispatcher: a CANopen drive leaves the bus (its twin too)
    if services.captures is not None:  # after the dispatcher: it opens no more exposures
        services.captures.close()
    services.plans.close()
    services.runs.close()
    services.idempotency.close()
    services.findings.store.close()


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()
    tune_allocator()  # reuse freed multi-MB plan arrays: halves planning time on a VM

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        services = build_services(settings)
        app.state.services = services
        services.dispatcher.start()  # marks runs a dead process left active as interrupted
        if settings.enable_scene:
            from app.scene import Scene  # viser is imported only when the scene is on

            services.scene = Scene(services)
            services.scene.start()
        # What start-up made (modules, routes, models, the robot) lives as long as the process:
        # out of the collector's sight, a full collection no longer walks it. Collections stop
        # every thread, the realtime loop too: 70 ms under load before (docs/load.md).
        gc.collect()
        gc.freeze()
        # Blocking handlers run in this many threads (anyio's default: 40). Under saturation
        # 40 runnable threads left the realtime loop's thread 0.6 s behind; 8 keep it in its
        # lookahead at the same throughput (docs/load.md).
        to_thread.current_default_thread_limiter().total_tokens = settings.request_threads
        try:
            yield
        finally:
            stop_services(services)
            gc.unfreeze()  # an app started again in this process (tests) freezes afresh

    app = FastAPI(
        title="Cable-robot inspection console",
        version=health.VERSION,
        description=DESCRIPTION,
        lifespan=lifespan,
        docs_url=None,  # FastAPI's pages load from a CDN: app.api.docs serves them offline
        redoc_url=None,  # no ReDoc: its build loads a logo from its maker's CDN
        generate_unique_id_function=operation_id,  # create_mission, not ..._api_v1_missions_post
    )
    install_problem_handlers(app)
    install_schema_names(app)
    for router in (
        health.router, missions.router, plans.router, runs.router, drive.router, telemetry.router,
        captures.router, plant_api.router,
        findings.router,
    ):  # fmt: skip
        app.include_router(router, prefix=API_PREFIX)
    app.include_router(pages.router)  # the operator page and the scene, not under /api/v1
    app.include_router(docs.router)
    app.add_middleware(BodySizeLimit, max_bytes=settings.max_body_bytes)
    app.add_middleware(security_headers.SecurityHeaders)  # outermost: on 413s too
    return app
