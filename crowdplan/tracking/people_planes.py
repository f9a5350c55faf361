"""Moving people in the wheelchair MPC: one half-plane per person and horizon stage.

Each tracked person ``i`` (centre ``c_i``, velocity ``v_i``, disc radius ``r_i``) is
predicted at constant velocity, ``c_{i,k} = c_i + v_i k tau`` at stage ``k = 1 .. N``,
and the chair's body disc (radius ``R``, about the axle) must stay outside the disc of
radius ``r_i + R + clearance + growth |v_i| k tau`` about it: the prediction's error
grows with the time ahead and with the person's speed (``growth`` per second; a
standing person's disc does not grow, so a path the planner keeps clear of them stays
feasible). The disc is not convex from outside,
so each stage keeps the half-plane tangent to it that faces the axle's predicted
position ``a_k`` (the previous plan's, shifted), the separating plane of the two discs:

``n_{i,k} . a >= n_{i,k} . c_{i,k} + rho_{i,k}``, ``rho_{i,k} = r_i + R + clearance +
growth |v_i| k tau``, ``n_{i,k} = unit(a_k - c_{i,k} + s (rho_{i,k} - |l|)^+ e)``

where ``l`` is the axle plan's signed offset from the person's line of walk and ``e``
the unit vector across that line towards the chair's side ``s`` (the person's right
when the chair is on the line): a chair in a walker's way is pushed out of it
sideways, not only backwards ahead of them, which a walker faster than the chair's
reverse speed would still reach.

Only the ``max_people`` people nearest the chair whose discs the chair or they can
reach within the horizon get planes. The rows are written for the MPC's (P, axle) state
relative to (P, axle) now, as :meth:`crowdplan.tracking.mpc.LinearMPC.solve` takes
per-stage state planes ``H x_k <= h``.

Examples
--------
>>> import numpy as np
>>> people = np.array([[3.0, 0.0, -1.0, 0.0, 0.3]])  # walking at the chair at 1 m/s
>>> H, h = people_stage_planes(np.zeros(2), np.zeros((3, 2)), people, tau=0.2,
...                            body_radius=0.4, clearance=0.1, growth=0.0, max_people=4)
>>> H.shape, h.round(3).tolist()  # 2.8, 2.6, 2.4 m ahead, planes tilted out of their way
((3, 1, 4), [[1.892], [1.685], [1.477]])
>>> round(float(-H[0, 0, 3]), 3)  # the normal -H leans to +y, the walker's right
0.275
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["people_stage_planes", "time_to_contact"]


def people_stage_planes(
    axle: NDArray[np.float64],
    axle_plan: NDArray[np.float64],
    people: NDArray[np.float64],
    *,
    tau: float,
    body_radius: float,
    clearance: float,
    growth: float,
    max_people: int,
    reach: float = np.inf,
    column: int = 2,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per-stage planes ``H (N, m, 4)``, ``h (N, m)`` keeping the body off the people.

    ``axle`` (2,) is the axle now, ``axle_plan`` (N, 2) its predicted positions at
    stages 1 .. N (world frame); ``people`` (k, 5) rows ``x, y, vx, vy, r``. People
    farther than ``reach`` (m) beyond their grown disc get no plane. ``column``: where
    the point's coordinates sit in the MPC's state (2: the axle of (P, axle); 0: P,
    with ``body_radius`` its own margin).
    """
    n = len(axle_plan)
    if len(people) == 0 or max_people == 0:
        return np.zeros((n, 0, 4)), np.zeros((n, 0))
    c, v, r = people[:, :2], people[:, 2:4], people[:, 4]
    gap = np.hypot(*(c - axle).T) - (r + body_radius + clearance)
    near = np.flatnonzero(gap <= reach)
    near = near[np.argsort(gap[near], kind="stable")][:max_people]
    m = len(near)
    H, h = np.zeros((n, m, 4)), np.zeros((n, m))
    if m == 0:
        return H, h
    k = np.arange(1, n + 1)[:, None]  # stages 1 .. N
    centres = c[near][None] + v[near][None] * (k[..., None] * tau)  # (N, m, 2)
    speeds = np.hypot(v[near, 0], v[near, 1])
    radius = (r[near] + body_radius + clearance)[None] + growth * speeds[None] * k * tau
    away = axle_plan[:, None, :] - centres
    dist = np.hypot(away[..., 0], away[..., 1])
    # Degenerate (the plan through the centre): the direction from the person to the axle now.
    fallback = axle[None, None, :] - centres
    use = dist < 1e-9
    away = np.where(use[..., None], fallback, away)
    dist = np.where(use, np.hypot(away[..., 0], away[..., 1]), dist)
    # Out of the walker's way: the normal tilted across their line of walk.
    speed = np.hypot(v[near, 0], v[near, 1])
    walk = np.where(speed[:, None] > 0.1, v[near] / np.maximum(speed, 1e-12)[:, None], 0.0)
    left = np.column_stack((-walk[:, 1], walk[:, 0]))[None]  # (1, m, 2)
    offset = (away * left).sum(axis=2)  # > 0: the chair on the walker's left
    side = np.where(offset > 0, 1.0, -1.0)
    push = np.maximum(radius - np.abs(offset), 0.0) * side
    away = away + push[..., None] * left
    dist = np.hypot(away[..., 0], away[..., 1])
    normal = away / np.maximum(dist, 1e-12)[..., None]
    # n . (axle + x_rel) >= n . c + radius  <=>  -n . x_rel <= n . (axle - c) - radius
    H[..., column : column + 2] = -normal
    h[:] = (normal * (axle[None, None, :] - centres)).sum(axis=2) - radius
    return H, h


def time_to_contact(
    rel: NDArray[np.float64], dv: NDArray[np.float64], reach: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Time until two discs touch if both keep their velocities, s (0 in contact, inf never).

    ``rel`` (..., 2): the other disc's centre relative to this one's; ``dv`` (..., 2): its
    velocity relative to this one's; ``reach``: the sum of the radii (broadcast). NaN
    entries (people not in the scene) give inf.

    Examples
    --------
    >>> time_to_contact(np.array([[3.0, 0.0]]), np.array([[-1.0, 0.0]]), 0.7).tolist()
    [2.3]
    """
    # |rel + dv s| = reach: a s^2 + 2 b s + c = 0, a = |dv|^2, b = rel.dv, c = |rel|^2 - reach^2
    a = (dv * dv).sum(axis=-1)
    b = (rel * dv).sum(axis=-1)
    c = (rel * rel).sum(axis=-1) - np.asarray(reach) ** 2
    disc = b * b - a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where((b < 0) & (disc >= 0) & (a > 0), (-b - np.sqrt(disc)) / a, np.inf)
    return np.where(c <= 0, 0.0, s)
