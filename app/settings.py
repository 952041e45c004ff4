"""Settings from the environment (prefix ``CDPR_``), with an embedded default for ``make run``."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

Role = Literal["viewer", "operator"]
# The shipped examples and the default robot file: the repository's missions/ folder.
EXAMPLES_DIR = Path(__file__).resolve().parents[1] / "missions"
NAME_MAX = 64


class TokenSpec(BaseModel):
    """A token's role and the name every write it makes is recorded under (never the token)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    role: Role = Field(description="'viewer' reads; 'operator' also writes and moves the robot")
    name: str = Field(min_length=1, max_length=NAME_MAX, description="Who holds it, e.g. 'j.doe'")

    @field_validator("name")
    @classmethod
    def _printable_name(cls, value: str) -> str:
        if not value.strip():
            raise ValueError("must not be blank")
        if any(not ch.isprintable() for ch in value):
            raise ValueError("must not contain control characters")
        return value


class Settings(BaseSettings):
    """Everything the console needs to start; every field is ``CDPR_<NAME>`` in the environment."""

    model_config = SettingsConfigDict(env_prefix="CDPR_", extra="ignore")

    host: str = Field("127.0.0.1", description="Interface the HTTP server listens on")
    port: int = Field(8000, ge=0, le=65535, description="HTTP port")
    viser_port: int = Field(
        0,
        ge=0,
        le=65535,
        description="3D scene port (loopback only, admits only the console's proxy); "
        "0, the default, picks a free one each start",
    )
    data_dir: Path = Field(Path("data"), description="Run database and token file")
    missions_dir: Path | None = Field(
        None,
        description="The operators' mission files (default: data_dir/missions); the examples "
        "shipped in the repository's missions/ are listed beside them, read-only. A robot.json "
        "in this folder is the robot file",
    )
    robot_file: Path | None = Field(
        None,
        description="Robot file (default: missions_dir/robot.json when that exists, else the "
        "shipped missions/robot.json)",
    )
    plant_file: Path | None = Field(
        None,
        description="Plant file: walls and the frame's first station (default: "
        "missions_dir/plant.json when that exists, else the shipped missions/plant.json); "
        "a move of the frame is recorded in data_dir/plant_station.json, never in this file",
    )
    api_tokens: dict[str, Role | TokenSpec] = Field(
        default_factory=dict,
        description='JSON object from token to role, e.g. {"s3cret": "operator"}, or to role '
        'and name, {"s3cret": {"role": "operator", "name": "j.doe"}} (writes are recorded '
        "under the name); empty: one operator token is generated into data_dir/api_token",
    )
    clock: Literal["realtime", "simulated"] = Field(
        "realtime", description="'simulated' runs the drive as fast as the CPU allows (tests)"
    )
    max_body_bytes: int = Field(2_000_000, gt=0, description="Largest request body accepted")
    plan_cache_size: int = Field(16, ge=1, le=1000, description="Plans kept for GET and dispatch")
    plan_workers: int = Field(
        1,
        ge=0,
        le=8,
        description="Processes that plan missions, off the request and realtime threads; "
        "0 plans in the request's own thread",
    )
    request_threads: int = Field(
        8,
        ge=1,
        le=200,
        description="Threads that run blocking request handlers. Few: each competes with the "
        "realtime dispatcher loop for the interpreter (docs/load.md)",
    )
    # Memory and storage bounds (docs/storage.md).
    plan_cache_bytes: int = Field(
        500_000_000,
        ge=10_000_000,
        description="Bytes of plan arrays kept for GET and dispatch (about 184 bytes a sample); "
        "a mission whose plan alone would need more is refused in words. The default holds one "
        "plan of the longest mission allowed (2 M samples, 368 MB)",
    )
    telemetry_full_rate_days: float = Field(
        30.0,
        gt=0,
        description="Days a finished run keeps its full-rate telemetry; after that only a "
        "decimated copy (events and captures are never pruned)",
    )
    telemetry_decimated_hz: float = Field(
        1.0, gt=0, le=50, description="Rate of the decimated telemetry kept after that, Hz"
    )
    telemetry_prune_every_s: float = Field(
        3600.0, gt=0, description="Seconds between pruning passes (one runs at start)"
    )
    enable_scene: bool = Field(True, description="Start the viser 3D scene")
    enable_camera: bool = Field(
        True,
        description="Render the camera's picture at each dwell of a run, in a worker process "
        "(PNG files under data_dir/captures)",
    )
    # The HTTP boundary (docs/security.md): sign-in throttling, slow-request guards, TLS.
    auth_failures_allowed: int = Field(
        5,
        ge=1,
        le=1000,
        description="Wrong tokens one client address may send before its attempts are slowed "
        "down (429 with Retry-After); the emergency stop is never slowed down",
    )
    header_timeout_s: float = Field(
        10.0, gt=0, le=600, description="Time a connection has to send a request's headers"
    )
    body_timeout_s: float = Field(
        30.0, gt=0, le=3600, description="Time a request has to send its whole body"
    )
    max_connections: int = Field(
        1000, ge=10, le=100_000, description="Open HTTP and WebSocket connections at most"
    )
    max_waiting_connections: int = Field(
        200,
        ge=1,
        le=100_000,
        description="Connections still sending their headers (or idle between requests) at "
        "most; past it the oldest is closed, so a flood of slow clients cannot keep a fresh "
        "request (the emergency stop) out",
    )
    tls: Literal["off", "self_signed"] = Field(
        "off",
        description="'self_signed' serves https with a certificate made on the first run in "
        "data_dir/tls/ (ignored when tls_certfile is set)",
    )
    tls_certfile: Path | None = Field(None, description="PEM certificate (chain): serve https")
    tls_keyfile: Path | None = Field(None, description="PEM private key of tls_certfile")
    log_level: Literal["critical", "error", "warning", "info", "debug"] = Field(
        "info", description="The server's log level"
    )
    # Where the drive's cycle runs (docs/drive.md, "The drive link process"): a process of
    # its own, so that no request, plan or collection of this one can delay a tick.
    drive_link: Literal["process", "thread"] = Field(
        "process",
        description="'process' runs the drive and its setpoint stream in a process of its "
        "own, supervised by the console; 'thread' runs them in the console's own (tests)",
    )
    # The drive (docs/drive.md, "CANopen"): the simulator, or CiA 402 over
    # CANopen. With "canopen" on the "virtual" interface the console also starts the twin.
    drive: Literal["simulated", "canopen"] = Field(
        "simulated", description="'canopen' drives the winches over CANopen (CiA 402)"
    )
    can_interface: str = Field(
        "virtual", description="python-can interface: 'virtual' (the twin), 'socketcan', ..."
    )
    can_channel: str = Field("cdpr", description="python-can channel, e.g. 'can0' for SocketCAN")
    can_node_ids: tuple[int, int] = Field(
        (2, 3), description="CANopen node ids of the L2 and L3 winch drives (1..127), JSON list"
    )
    can_cycle_period_ms: float = Field(
        4.0, description="SYNC and interpolation period, ms (refused when the bus cannot carry it)"
    )

    @property
    def user_missions_dir(self) -> Path:
        """Where saved missions go: user data, not the git-tracked examples folder."""
        return self.missions_dir or self.data_dir / "missions"

    @property
    def robot_path(self) -> Path:
        if self.robot_file is not None:
            return self.robot_file
        own = self.user_missions_dir / "robot.json"
        return own if own.is_file() else EXAMPLES_DIR / "robot.json"

    @property
    def plant_path(self) -> Path:
        if self.plant_file is not None:
            return self.plant_file
        own = self.user_missions_dir / "plant.json"
        return own if own.is_file() else EXAMPLES_DIR / "plant.json"

    @property
    def database_path(self) -> Path:
        return self.data_dir / "runs.sqlite3"
