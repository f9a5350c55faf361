"""Closed-loop simulation of the wheelchair among people: kinematics, lasers, cameras, metrics.

:func:`simulate` runs one episode from a :class:`SimConfig`; the navigator it
drives is the same :class:`crowdplan.navigation.Navigator` that navigation code
calls. :mod:`crowdplan.sim.outputs` writes the metrics JSON, the trajectory
CSV, a picture and an animation of a run. Each module says what it models and
what it does not: :mod:`~crowdplan.sim.robot` (unicycle, joystick, lag),
:mod:`~crowdplan.sim.lidar` (ray casting), :mod:`~crowdplan.sim.world` (boxes the
planner does not know, people, cameras), :mod:`~crowdplan.sim.runner` (the loop)
and :mod:`~crowdplan.sim.metrics` (definitions).
"""

from __future__ import annotations

from crowdplan.sim.lidar import DEFAULT_MOUNTS, LaserConfig, LaserMount, LaserScanner, Scan
from crowdplan.sim.metrics import MetricLimits, compute_metrics
from crowdplan.sim.robot import Wheelchair, WheelchairModel
from crowdplan.sim.runner import SimConfig, SimResult, make_tracker, simulate, tracker_names
from crowdplan.sim.world import add_boxes, boxes_on_path, build_scenario, tile_cameras

__all__ = [
    "DEFAULT_MOUNTS",
    "LaserConfig",
    "LaserMount",
    "LaserScanner",
    "MetricLimits",
    "Scan",
    "SimConfig",
    "SimResult",
    "Wheelchair",
    "WheelchairModel",
    "add_boxes",
    "boxes_on_path",
    "build_scenario",
    "compute_metrics",
    "make_tracker",
    "simulate",
    "tile_cameras",
    "tracker_names",
]
