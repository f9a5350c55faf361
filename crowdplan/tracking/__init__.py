"""Path tracking: the :class:`Tracker` protocol, MPC trackers and a baseline.

Trackers (all implement :class:`Tracker`):

* :class:`WheelchairMPC` -- the case study's point-P linear MPC with speed,
  comfort and obstacle constraints, final-heading control and the joystick map.
* :class:`OmniMPC` -- the same :class:`LinearMPC` on an omnidirectional base.
* :class:`PurePursuit` -- geometric baseline, no obstacle handling.

Building blocks: :class:`LinearMPC` (OSQP, set up once, updated each step) and
the laser pipeline :func:`scan_to_points` -> :func:`extract_obstacles` ->
:func:`half_planes`.

Examples
--------
>>> import numpy as np
>>> from crowdplan.tracking import WheelchairMPC
>>> tracker = WheelchairMPC()
>>> tracker.set_path(np.array([[0.0, 0.0], [3.0, 0.0]]), yaw=np.array([0.0, 0.0]))
>>> cmd = tracker.step((0.0, 0.0, 0.0), t=0.0, obstacles=[np.array([[2.0, 1.0]])])
>>> cmd.status, cmd.joystick is not None
('tracking', True)
"""

from __future__ import annotations

from crowdplan.tracking.base import STATUSES, Command, Tracker
from crowdplan.tracking.mpc import LinearMPC, LinearMPCConfig, MPCSolution
from crowdplan.tracking.obstacles import extract_obstacles, half_planes, scan_to_points
from crowdplan.tracking.omni import OmniMPC, OmniParams
from crowdplan.tracking.pure_pursuit import PurePursuit, PurePursuitParams
from crowdplan.tracking.wheelchair import (
    WheelchairMPC,
    WheelchairParams,
    joystick_to_velocity,
    p_velocity_to_unicycle,
    point_p,
    unicycle_to_p_velocity,
    velocity_to_joystick,
)

__all__ = [
    "STATUSES",
    "Command",
    "LinearMPC",
    "LinearMPCConfig",
    "MPCSolution",
    "OmniMPC",
    "OmniParams",
    "PurePursuit",
    "PurePursuitParams",
    "Tracker",
    "WheelchairMPC",
    "WheelchairParams",
    "extract_obstacles",
    "half_planes",
    "joystick_to_velocity",
    "p_velocity_to_unicycle",
    "point_p",
    "scan_to_points",
    "unicycle_to_p_velocity",
    "velocity_to_joystick",
]
