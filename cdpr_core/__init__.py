"""cdpr_core: the pure-numpy engine of the cable-robot inspection console.

Kinematics, cable tensions, speed profiles, the mission planner, the mission
file format of the planar four-cable robot of Hong & Tan (2020), and the
plant's addressing: walls, tube numbers, elevations and the frame's station, and
the inspection camera's model (footprint, scale, exposure against the dwells).
Lengths in mm, times in s, masses in kg, forces in N.
"""

from cdpr_core.camera import CameraSpec, exposure_problems
from cdpr_core.errors import (
    CdprError,
    FieldProblem,
    InputError,
    KinematicsError,
    MissionFileError,
    PlanningError,
    PlanTooLargeError,
    Violation,
)
from cdpr_core.jerk_limited import SCurve, s_curve
from cdpr_core.kinematics import (
    AmbiguousPoseWarning,
    cable_accels_mm_s2,
    cable_lengths_mm,
    cable_speeds_mm_s,
    cable_unit_vectors,
    forward_kinematics,
    forward_kinematics_all,
    jacobian,
)
from cdpr_core.mission import MAX_WAYPOINTS, SCHEMA_VERSION, Mission, ProfileSpec, Waypoint
from cdpr_core.planner import (
    PLAN_BYTES_PER_SAMPLE,
    Plan,
    PlanState,
    Segment,
    plan_id_for,
    plan_mission,
)
from cdpr_core.plant import (
    NUMBERINGS,
    PLANT_SCHEMA_VERSION,
    Plant,
    Station,
    Wall,
    WallPoint,
    check_station,
    describe_point,
    elevation_words,
    frame_to_wall,
    station_problems,
    wall_to_frame_mm,
)
from cdpr_core.profiles import Profile, Trapezoid, equal_thirds, trapezoid
from cdpr_core.robot import GRAVITY_MM_S2, MovedToPlantWarning, RobotConfig
from cdpr_core.statics import (
    WorkspaceMap,
    driven_tensions_n,
    pose_problems,
    tension_margin_n,
    workspace_map,
)
from cdpr_core.stations import (
    StationProposal,
    feasible_in_frame,
    propose_stations,
    reach_problem,
    stations_reaching,
)
from cdpr_core.targets import Target, resolve_waypoints, targets_of
from cdpr_core.topp import TimeOptimalProfile, time_optimal, time_optimal_profiles

__all__ = [
    "GRAVITY_MM_S2",
    "MAX_WAYPOINTS",
    "NUMBERINGS",
    "PLANT_SCHEMA_VERSION",
    "PLAN_BYTES_PER_SAMPLE",
    "SCHEMA_VERSION",
    "AmbiguousPoseWarning",
    "CameraSpec",
    "CdprError",
    "FieldProblem",
    "InputError",
    "KinematicsError",
    "Mission",
    "MissionFileError",
    "MovedToPlantWarning",
    "Plan",
    "PlanState",
    "PlanTooLargeError",
    "PlanningError",
    "Plant",
    "Profile",
    "ProfileSpec",
    "RobotConfig",
    "SCurve",
    "Segment",
    "Station",
    "StationProposal",
    "Target",
    "TimeOptimalProfile",
    "Trapezoid",
    "Violation",
    "Wall",
    "WallPoint",
    "Waypoint",
    "WorkspaceMap",
    "cable_accels_mm_s2",
    "cable_lengths_mm",
    "cable_speeds_mm_s",
    "cable_unit_vectors",
    "check_station",
    "describe_point",
    "driven_tensions_n",
    "elevation_words",
    "equal_thirds",
    "exposure_problems",
    "feasible_in_frame",
    "forward_kinematics",
    "forward_kinematics_all",
    "frame_to_wall",
    "jacobian",
    "plan_id_for",
    "plan_mission",
    "pose_problems",
    "propose_stations",
    "reach_problem",
    "resolve_waypoints",
    "s_curve",
    "station_problems",
    "stations_reaching",
    "targets_of",
    "tension_margin_n",
    "time_optimal",
    "time_optimal_profiles",
    "trapezoid",
    "wall_to_frame_mm",
    "workspace_map",
]
