"""The missions folder as a store of versioned mission files."""

from app.missions.store import MissionEntry, MissionStore, validate_mission_name

__all__ = ["MissionEntry", "MissionStore", "validate_mission_name"]
