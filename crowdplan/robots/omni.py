"""The omnidirectional base of the mobile manipulator: world and body velocities.

A holonomic platform with pose ``q = (x, y, theta)`` commanded in world-frame
velocities ``u = (v_x, v_y, w)`` is linear: ``q(k+1) = q(k) + tau u(k)``. Its
drives (and a ROS ``cmd_vel``) take the translation in the body frame
(REP-103: x forward, y left), which :func:`world_to_body` gives.
"""

from __future__ import annotations

import math

from numpy.typing import ArrayLike

__all__ = ["world_to_body"]


def world_to_body(u: ArrayLike, theta: float) -> tuple[float, float]:
    """Body-frame translation ``(v_x, v_y)`` of a world-frame velocity ``u = (v_x, v_y, ...)``.

    Examples
    --------
    >>> vx, vy = world_to_body((0.0, 1.0, 0.0), math.pi / 2)  # heading +y, moving +y
    >>> round(vx, 12), round(vy, 12)
    (1.0, 0.0)
    """
    c, s = math.cos(theta), math.sin(theta)
    return float(c * u[0] + s * u[1]), float(-s * u[0] + c * u[1])
