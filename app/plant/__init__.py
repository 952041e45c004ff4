"""The plant: walls, tube numbers, elevations, and where the robot's frame stands."""

from app.plant.service import PlantService, station_version

__all__ = ["PlantService", "station_version"]
