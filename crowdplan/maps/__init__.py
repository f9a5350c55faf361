"""Occupancy maps: the grid type, file formats, inflation and collision checks."""

from __future__ import annotations

from crowdplan.maps.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, UnknownPolicy

__all__ = ["FREE", "OCCUPIED", "UNKNOWN", "OccupancyGrid", "UnknownPolicy"]
