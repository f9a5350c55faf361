"""The wheelchair's models: the static joystick map and point P.

From the wheelchair case study (*Control of Mobile Robots: case studies*,
"Autonomous navigation of a personal mobility device"): the joystick
deflection ``(x_J, y_J)`` maps to ``(v, w)`` by constant gains
(``w = mu_x x_J``, ``v = mu_y y_J`` with a different ``mu_y`` backwards), and
point P, ``epsilon`` ahead of the axle, turns the unicycle into two
integrators (the feedback linearisation the MPC tracker plans on). The
unicycle itself is :mod:`crowdplan.robots.unicycle`. Shared by the trackers
and the simulated chair, so both obey one model.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument

__all__ = [
    "MU_X",
    "MU_Y_BACKWARD",
    "MU_Y_FORWARD",
    "joystick_to_velocity",
    "p_velocity_to_unicycle",
    "point_p",
    "unicycle_to_p_velocity",
    "velocity_to_joystick",
]

#: Yaw-rate gain of the static joystick model, rad/s per joystick unit.
MU_X = 0.0225
#: Forward-speed gain for v >= 0, m/s per joystick unit.
MU_Y_FORWARD = 0.007871
#: Forward-speed gain for v < 0 (reversing), m/s per joystick unit.
MU_Y_BACKWARD = 0.009444


def _finite(name: str, *values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        raise InvalidArgument(f"{name} must be finite, got {values}")


def velocity_to_joystick(v: float, w: float) -> tuple[float, float]:
    """Inverse static joystick model: the deflection ``(x_J, y_J)`` giving ``(v, w)``.

    ``x_J = w / mu_x``; ``y_J = v / mu_y`` with ``mu_y = 0.007871`` for
    ``v >= 0`` and ``0.009444`` for ``v < 0``.  No clipping: the joystick range
    of the hardware is not part of the model.

    Examples
    --------
    >>> x_j, y_j = velocity_to_joystick(0.55, 0.0225)
    >>> round(x_j, 9), round(y_j, 3)
    (1.0, 69.877)
    """
    _finite("v and w", v, w)
    mu_y = MU_Y_FORWARD if v >= 0 else MU_Y_BACKWARD
    return float(w) / MU_X, float(v) / mu_y


def joystick_to_velocity(x_j: float, y_j: float) -> tuple[float, float]:
    """Static joystick model: ``(x_J, y_J)`` to ``(v, w)``.

    ``w = mu_x x_J``; ``v = mu_y y_J`` where the sign of ``y_J`` (which is the
    sign of ``v``, both gains being positive) selects ``mu_y``.

    Examples
    --------
    >>> v, w = joystick_to_velocity(*velocity_to_joystick(-0.3, 0.4))
    >>> round(v, 12), round(w, 12)
    (-0.3, 0.4)
    """
    _finite("x_J and y_J", x_j, y_j)
    mu_y = MU_Y_FORWARD if y_j >= 0 else MU_Y_BACKWARD
    return mu_y * float(y_j), MU_X * float(x_j)


def point_p(state: ArrayLike, epsilon: float) -> NDArray[np.float64]:
    """Point P at ``epsilon`` ahead of the axle: ``(x + eps cos th, y + eps sin th)``.

    Examples
    --------
    >>> point_p((1.0, 2.0, 0.0), 0.5).tolist()
    [1.5, 2.0]
    """
    s = np.asarray(state, dtype=float)
    return np.array([s[0] + epsilon * math.cos(s[2]), s[1] + epsilon * math.sin(s[2])])


def p_velocity_to_unicycle(u_p: ArrayLike, theta: float, epsilon: float) -> tuple[float, float]:
    """The point-P law: P velocity ``(v_Px, v_Py)`` to unicycle ``(v, w)``.

    ``v = v_Px cos th + v_Py sin th``; ``w = (v_Py cos th - v_Px sin th) / eps``.
    With it, P moves exactly with velocity ``u_p`` (two integrators).

    Examples
    --------
    >>> v, w = p_velocity_to_unicycle((0.0, 0.5), 0.0, 0.5)
    >>> round(v, 12), round(w, 12)
    (0.0, 1.0)
    """
    if epsilon <= 0:
        raise InvalidArgument(f"epsilon must be > 0, got {epsilon}")
    ux, uy = (float(c) for c in np.asarray(u_p, dtype=float))
    c, s = math.cos(theta), math.sin(theta)
    return ux * c + uy * s, (uy * c - ux * s) / epsilon


def unicycle_to_p_velocity(v: float, w: float, theta: float, epsilon: float) -> NDArray[np.float64]:
    """Velocity of P for unicycle ``(v, w)``: ``v (cos, sin) + eps w (-sin, cos)``.

    The inverse of :func:`p_velocity_to_unicycle`.

    Examples
    --------
    >>> unicycle_to_p_velocity(0.0, 1.0, 0.0, 0.5).tolist()
    [0.0, 0.5]
    """
    c, s = math.cos(theta), math.sin(theta)
    return np.array([v * c - epsilon * w * s, v * s + epsilon * w * c])
