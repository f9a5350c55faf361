"""Models of the robots, shared by the trackers and the simulator.

==========================  ===================================================
module                      model
==========================  ===================================================
:mod:`.geometry`            the robot's body, planning and point-P radii
:mod:`.unicycle`            differential drive: exact arc, angle wrapping
:mod:`.wheelchair`          the chair's static joystick map and point P
:mod:`.omni`                the omnidirectional base: world/body velocities
==========================  ===================================================
"""

from __future__ import annotations

from crowdplan.robots.geometry import ONE_SHOT_PLANNING_RADIUS, RobotGeometry
from crowdplan.robots.omni import world_to_body
from crowdplan.robots.unicycle import unicycle_arc, wrap_angle
from crowdplan.robots.wheelchair import (
    MU_X,
    MU_Y_BACKWARD,
    MU_Y_FORWARD,
    joystick_to_velocity,
    p_velocity_to_unicycle,
    point_p,
    unicycle_to_p_velocity,
    velocity_to_joystick,
)

__all__ = [
    "MU_X",
    "MU_Y_BACKWARD",
    "MU_Y_FORWARD",
    "ONE_SHOT_PLANNING_RADIUS",
    "RobotGeometry",
    "joystick_to_velocity",
    "p_velocity_to_unicycle",
    "point_p",
    "unicycle_arc",
    "unicycle_to_p_velocity",
    "velocity_to_joystick",
    "world_to_body",
    "wrap_angle",
]
