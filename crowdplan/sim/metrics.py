"""Metrics of one closed-loop run, each defined exactly here.

Notation: the robot's poses ``(x_k, y_k, th_k)`` at the integration steps
``t_k`` (``dt`` = the simulator's fine step), people's centres ``q_{i,k}`` and
radii ``r_i`` at the same instants, the robot's footprint (a disc of radius
``R``, or a polygon), and the commands at the control instants ``t_c``
(period ``tau``).

Geometry
--------
* **Boundary distance to a person** ``d_{i,k}``: distance from the person's
  disc to the robot's footprint (``||p_k - q_{i,k}|| - R - r_i`` for a disc);
  negative when they overlap.
* **Collision with a person**: ``d_{i,k} < 0`` at a step, or, for a disc
  footprint, anywhere on the *swept* motion between two steps (both move in a
  straight line between steps; CrowdNav's point-to-segment test in the
  relative frame). Each person counts once per contact: the number of
  people collisions is the number of rising edges over all people.
* **Collision with a wall**: the footprint overlaps an obstacle cell square
  of the *world* grid (the one the lasers see, with any obstacle missing from
  the planner's map), or a cell outside the map. Exact disc-square distance
  for a disc; :class:`crowdplan.maps.collision.FootprintChecker` for a polygon.
  Touching counts. Steps are at most ``v_max * dt`` apart (1.1 cm at 0.55 m/s
  and 0.02 s), well under a cell, so steps stand for the swept motion.

Metrics (keys of :func:`compute_metrics`'s dict)
------------------------------------------------
* ``success``: the run ended at the goal with no collision; ``outcome`` is one
  of ``success``, ``collision``, ``timeout``, ``no_path`` (a partition).
* ``time_to_goal``: ``t`` when the goal was reached (``None`` otherwise), s.
* ``path_length``: ``sum ||p_{k+1} - p_k||`` of the centre, m;
  ``path_length_ratio`` divides it by the straight start-goal distance.
* ``wall_collision``, ``wall_collision_time`` (s spent overlapping walls),
  ``people_collisions`` (rising edges), ``first_collision_time`` (s or None).
* ``min_distance_to_people``: ``min d_{i,k}`` (boundary, not centre), m;
  ``min_wall_clearance``: smallest distance from the footprint to an obstacle
  square, m (0 when touching).
* ``personal_space_time``: time during which some person's *centre* is closer
  than ``personal_space`` (default Hall's 1.2 m) to the footprint, s;
  ``discomfort_fraction``: fraction of steps with some ``d_{i,k} < 0.2`` m
  (CrowdNav's danger zone).
* ``peak_acceleration``, ``rms_acceleration``, ``peak_jerk``, ``rms_jerk``:
  norms of the first and second finite differences, divided by ``tau`` and
  ``tau^2``, of the centre's velocity vector ``v (cos th, sin th)`` *at the
  control instants* (the chair holds a velocity for a whole control period
  unless it has lag, so finer differences would only measure that step);
  ``peak_angular_acceleration`` likewise from ``w``.
* ``peak_speed`` (centre), ``peak_p_speed``: ``max ||u_c||`` with
  ``u_c = (v cos th - eps w sin th, v sin th + eps w cos th)`` the velocity of
  the point P the MPC steers, from the executed ``(v, w)`` and the heading at
  each control instant; ``peak_p_delta``: the largest per-axis jump of P's
  velocity when a command takes over, ``|u_c - u_c^-|`` with ``u_c^-`` the
  previous command's ``(v, w)`` at the heading of instant ``c`` (the chair at
  rest before the first). This is the quantity the MPC's comfort constraint
  bounds; the smooth turning of P's velocity while a ``(v, w)`` is held is
  acceleration too, and is in ``peak_acceleration``.
* ``speed_violations`` / ``acceleration_violations``: control steps where
  ``||u_c|| > v_max + tol`` / a per-axis change exceeds ``a_max * tau + tol``;
  ``half_plane_violations``: control steps after which the actual P lies
  outside a half-plane the tracker reported (``h . P > l + tol``), with
  ``max_half_plane_violation`` in metres.
* ``solve_time_mean`` / ``_median`` / ``_p95`` / ``_max`` (s) and
  ``solve_count``: the tracker's reported solve times.
* ``replans``: how many times the navigator replanned; ``status_counts``:
  commands per tracker status.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from crowdplan.costmaps.proxemics import HALL_PERSONAL
from crowdplan.maps.collision import FootprintChecker
from crowdplan.maps.grid import OccupancyGrid

__all__ = [
    "MetricLimits",
    "compute_metrics",
    "disc_wall_distance",
    "people_boundary_distances",
    "point_p_velocities",
    "swept_people_contacts",
]

DISCOMFORT_DISTANCE = 0.2  # m, CrowdNav's discomfort_dist


@dataclass(frozen=True)
class MetricLimits:
    """Limits the constraint metrics check (the wheelchair case study's values)."""

    v_max: float = 0.55
    a_max: float = 0.2
    tau: float = 0.2
    epsilon: float = 0.5
    tol: float = 1e-3
    personal_space: float = HALL_PERSONAL


def disc_wall_distance(grid: OccupancyGrid, xy: ArrayLike, reach: float) -> NDArray[np.float64]:
    """Exact distance from each point (N, 2) to the nearest obstacle cell square, m.

    Only squares within ``reach`` metres are searched; farther returns ``inf``.
    Cells outside the map count as obstacles.

    Examples
    --------
    >>> data = np.zeros((10, 10), np.int8); data[:, 5] = 100  # square x in [0.5, 0.6)
    >>> disc_wall_distance(OccupancyGrid(data, 0.1), [[0.35, 0.55], [0.55, 0.5]], 1.0).round(6)
    array([0.15, 0.  ])
    """
    uv = grid.world_to_grid(xy)
    k = int(np.ceil(reach / grid.resolution)) + 1
    out = _window_distances(grid.obstacle_mask(), uv, k, float(grid.resolution))
    out[out > reach] = np.inf
    return out


@nb.njit(cache=True, nogil=True)
def _window_distances(mask, uv, k, resolution):
    """Per point, the distance to the nearest obstacle square of its (2k+1)^2 window.

    Compiled: the metrics ask it for every pose of a run with a 2.4 m reach
    (a 99 x 99 cell window on a 0.05 m map).
    """
    h, w = mask.shape
    out = np.full(len(uv), np.inf)
    for n in range(len(uv)):
        u, v = uv[n, 0], uv[n, 1]
        bu, bv = math.floor(u), math.floor(v)
        best = np.inf
        for cj in range(bv - k, bv + k + 1):
            dy = max(max(cj - v, v - (cj + 1)), 0.0)
            for ci in range(bu - k, bu + k + 1):
                inside = 0 <= ci < w and 0 <= cj < h
                if inside and not mask[cj, ci]:
                    continue  # cells outside the map count as obstacles
                dx = max(max(ci - u, u - (ci + 1)), 0.0)
                best = min(best, math.hypot(dx, dy) * resolution)
        out[n] = best
    return out


def _footprint_polygons(poses: NDArray, footprint: NDArray) -> NDArray:
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    xs = poses[:, None, 0] + c[:, None] * footprint[None, :, 0] - s[:, None] * footprint[None, :, 1]
    ys = poses[:, None, 1] + s[:, None] * footprint[None, :, 0] + c[:, None] * footprint[None, :, 1]
    return shapely.polygons(np.stack([xs, ys], axis=-1))


def people_boundary_distances(
    poses: ArrayLike,
    people: ArrayLike,
    radii: ArrayLike,
    robot_radius: float,
    footprint: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Boundary distance ``d_{i,k}`` (K, N) between the footprint at poses (K, 3) and people.

    ``people`` is (K, N, 2), ``radii`` (N,).

    Examples
    --------
    >>> people_boundary_distances([[0, 0, 0]], [[[2.0, 0.0]]], [0.3], 0.5).round(6)
    array([[1.2]])
    """
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    q = np.asarray(people, dtype=np.float64).reshape(len(poses), -1, 2)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if footprint is None:
        centre = np.linalg.norm(q - poses[:, None, :2], axis=2)
        return centre - robot_radius - r[None, :]
    polys = _footprint_polygons(poses, np.asarray(footprint, dtype=np.float64))
    pts = shapely.points(q)
    d = shapely.distance(polys[:, None], pts)
    inside = shapely.contains_xy(polys[:, None], q[..., 0], q[..., 1])
    return np.where(inside, -r[None, :], d - r[None, :])


def swept_people_contacts(
    xy: ArrayLike, people: ArrayLike, radii: ArrayLike, robot_radius: float
) -> NDArray[np.bool_]:
    """Contact on the swept motion between consecutive steps, per step and person (K, N).

    Row ``k`` covers the motion from step ``k - 1`` to ``k`` (row 0: step 0 only).
    Both move in straight lines; the closest approach of the relative motion is
    a point-to-segment distance.

    Examples
    --------
    >>> # A person crosses straight through the robot's position between two steps.
    >>> swept_people_contacts([[0, 0], [0, 0]], [[[-1.0, 0.0]], [[1.0, 0.0]]], [0.3], 0.5)
    array([[False],
           [ True]])
    """
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    q = np.asarray(people, dtype=np.float64).reshape(len(p), -1, 2)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    rel = q - p[:, None, :]  # person relative to the robot
    reach = robot_radius + r[None, :]
    out = np.zeros(rel.shape[:2], bool)
    out[0] = np.linalg.norm(rel[0], axis=1) < reach[0]
    a, b = rel[:-1], rel[1:]
    ab = b - a
    len2 = (ab * ab).sum(axis=2)
    s = np.clip(-(a * ab).sum(axis=2) / np.where(len2 > 0, len2, 1.0), 0.0, 1.0)
    closest = a + s[..., None] * ab
    out[1:] = np.linalg.norm(closest, axis=2) < reach
    return out


def point_p_velocities(
    theta: ArrayLike, v: ArrayLike, w: ArrayLike, epsilon: float = 0.5
) -> NDArray[np.float64]:
    """Velocity (K, 2) of the point ``epsilon`` ahead of the axle for ``(v, w)`` at headings.

    Examples
    --------
    >>> point_p_velocities([0.0], [0.0], [1.0]).round(6).tolist()  # turning on the spot
    [[0.0, 0.5]]
    """
    th, v, w = (np.asarray(a, dtype=np.float64).reshape(-1) for a in (theta, v, w))
    c, s = np.cos(th), np.sin(th)
    return np.column_stack([v * c - epsilon * w * s, v * s + epsilon * w * c])


def _rising_edges(flags: NDArray[np.bool_]) -> int:
    """Number of False -> True transitions along axis 0 (True at step 0 counts)."""
    if flags.size == 0:
        return 0
    padded = np.concatenate([np.zeros((1, *flags.shape[1:]), bool), flags], axis=0)
    return int((padded[1:] & ~padded[:-1]).sum())


def _stats(values: NDArray) -> dict[str, float | None]:
    vals = values[np.isfinite(values)]
    if vals.size == 0:
        return {"mean": None, "median": None, "p95": None, "max": None}
    return {
        "mean": float(vals.mean()),
        "median": float(np.median(vals)),
        "p95": float(np.percentile(vals, 95)),
        "max": float(vals.max()),
    }


def _wall_contacts(
    grid: OccupancyGrid, poses: NDArray, radius: float, footprint: NDArray | None
) -> tuple[NDArray[np.bool_], float]:
    """Per-step wall overlap and the smallest footprint-to-wall clearance."""
    reach = radius + 2.0  # clearance beyond 2 m is not interesting
    if footprint is None:
        d = disc_wall_distance(grid, poses[:, :2], reach) - radius
        return d <= 0, float(max(d.min(initial=np.inf), 0.0))
    hits = ~FootprintChecker(grid, footprint).poses_free(poses[:, :3])
    # Clearance of the polygon approximated by its circumscribed disc is not exact; report
    # the disc value (a lower bound of the true clearance).
    d = disc_wall_distance(grid, poses[:, :2], reach) - radius
    return hits, float(max(d.min(initial=np.inf), 0.0))


def compute_metrics(
    *,
    grid: OccupancyGrid,
    t: ArrayLike,
    states: ArrayLike,
    people: ArrayLike,
    people_radii: ArrayLike,
    robot_radius: float,
    start: ArrayLike,
    goal: ArrayLike,
    outcome: str,
    goal_time: float | None,
    control_t: ArrayLike,
    control_states: ArrayLike,
    executed: ArrayLike,
    statuses: Sequence[str],
    solve_times: ArrayLike,
    half_planes: Sequence[tuple[NDArray, NDArray] | None],
    replans: int,
    planned_length: float | None,
    footprint: ArrayLike | None = None,
    limits: MetricLimits | None = None,
) -> dict[str, Any]:
    """All metrics of a run (module notes) as a JSON-ready dict.

    Parameters
    ----------
    grid : OccupancyGrid
        The world (what collisions are checked against).
    t, states : array_like
        Fine steps (F,) and robot states (F, 5) ``(x, y, th, v, w)``.
    people, people_radii : array_like
        People's centres (F, N, 2) at the fine steps and radii (N,).
    control_t, control_states, executed : array_like
        Control instants (K,), states there (K, 5), executed ``(v, w)`` (K, 2).
    statuses, solve_times, half_planes : sequence
        Per control step: tracker status, solve time (s, NaN if none) and
        ``(normals (M, 2), offsets (M,))`` or None.
    """
    lim = limits or MetricLimits()
    t = np.asarray(t, dtype=np.float64)
    states = np.asarray(states, dtype=np.float64).reshape(-1, 5)
    q = np.asarray(people, dtype=np.float64).reshape(len(states), -1, 2)
    radii = np.asarray(people_radii, dtype=np.float64).reshape(-1)
    fp = None if footprint is None else np.asarray(footprint, dtype=np.float64)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0

    walls, clearance = _wall_contacts(grid, states, robot_radius, fp)
    d = people_boundary_distances(states[:, :3], q, radii, robot_radius, fp)
    contact = d < 0
    if fp is None and q.shape[1]:
        contact |= swept_people_contacts(states[:, :2], q, radii, robot_radius)
    any_person = q.shape[1] > 0
    first_hits = [t[np.argmax(flags)] for flags in (walls, contact.any(axis=1)) if flags.any()]
    seg = np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1)
    straight = float(np.hypot(*(np.asarray(goal)[:2] - np.asarray(start)[:2])))

    centre_to_fp = d + radii[None, :] if any_person else d
    out: dict[str, Any] = {
        "outcome": outcome,
        "success": outcome == "success",
        "time_to_goal": goal_time,
        "duration": float(t[-1] - t[0]) if len(t) else 0.0,
        "path_length": float(seg.sum()),
        "straight_distance": straight,
        "path_length_ratio": float(seg.sum() / straight) if straight > 0 else None,
        "planned_length": planned_length,
        "wall_collision": bool(walls.any()),
        "wall_collision_time": float(walls.sum() * dt),
        "people_collisions": _rising_edges(contact) if any_person else 0,
        "first_collision_time": float(min(first_hits)) if first_hits else None,
        "min_distance_to_people": float(d.min()) if any_person else None,
        "min_wall_clearance": clearance,
        "personal_space_time": float(
            ((centre_to_fp < lim.personal_space).any(axis=1)).sum() * dt if any_person else 0.0
        ),
        "discomfort_fraction": float((d < DISCOMFORT_DISTANCE).any(axis=1).mean())
        if any_person and len(d)
        else 0.0,
    }
    out.update(_control_metrics(control_t, control_states, executed, lim))
    out.update(_constraint_metrics(control_states, executed, half_planes, lim))
    solve = _stats(np.asarray(solve_times, dtype=np.float64))
    out.update({f"solve_time_{k}": v for k, v in solve.items()})
    out["solve_count"] = int(np.isfinite(np.asarray(solve_times, dtype=np.float64)).sum())
    out["replans"] = int(replans)
    names, counts = np.unique(np.asarray(list(statuses), dtype=str), return_counts=True)
    out["status_counts"] = {str(n): int(c) for n, c in zip(names, counts)}
    return out


def _control_metrics(
    control_t: ArrayLike, control_states: ArrayLike, executed: ArrayLike, lim: MetricLimits
) -> dict[str, float]:
    """Acceleration and jerk of the centre from the executed velocities at the control rate."""
    cs = np.asarray(control_states, dtype=np.float64).reshape(-1, 5)
    ex = np.asarray(executed, dtype=np.float64).reshape(-1, 2)
    # The velocity held over each control period, preceded by rest.
    th = cs[:, 2]
    vel = np.vstack([[0.0, 0.0], np.column_stack([ex[:, 0] * np.cos(th), ex[:, 0] * np.sin(th)])])
    w = np.concatenate([[0.0], ex[:, 1]])
    acc = np.diff(vel, axis=0) / lim.tau
    jerk = np.diff(acc, axis=0) / lim.tau
    a_norm = np.linalg.norm(acc, axis=1)
    j_norm = np.linalg.norm(jerk, axis=1)
    alpha = np.abs(np.diff(w)) / lim.tau
    return {
        "peak_speed": float(np.abs(ex[:, 0]).max(initial=0.0)),
        "peak_acceleration": float(a_norm.max(initial=0.0)),
        "rms_acceleration": float(np.sqrt((a_norm**2).mean())) if a_norm.size else 0.0,
        "peak_jerk": float(j_norm.max(initial=0.0)),
        "rms_jerk": float(np.sqrt((j_norm**2).mean())) if j_norm.size else 0.0,
        "peak_angular_acceleration": float(alpha.max(initial=0.0)),
    }


def _constraint_metrics(
    control_states: ArrayLike,
    executed: ArrayLike,
    half_planes: Sequence[tuple[NDArray, NDArray] | None],
    lim: MetricLimits,
) -> dict[str, float | int]:
    cs = np.asarray(control_states, dtype=np.float64).reshape(-1, 5)
    ex = np.asarray(executed, dtype=np.float64).reshape(-1, 2)
    u = point_p_velocities(cs[:, 2], ex[:, 0], ex[:, 1], lim.epsilon)
    speed = np.linalg.norm(u, axis=1)
    # P's velocity just before the switch: the previous command at the current heading.
    prev = np.vstack([[0.0, 0.0], ex[:-1]])
    u_before = point_p_velocities(cs[:, 2], prev[:, 0], prev[:, 1], lim.epsilon)
    du = np.abs(u - u_before).max(axis=1)
    p = cs[:, :2] + lim.epsilon * np.column_stack([np.cos(cs[:, 2]), np.sin(cs[:, 2])])
    worst, count = 0.0, 0
    for k, planes in enumerate(half_planes[: len(p) - 1]):
        if planes is None or len(planes[1]) == 0:
            continue
        normals, offsets = (np.asarray(a, dtype=np.float64) for a in planes)
        scale = np.linalg.norm(normals, axis=1)  # report metres even for non-unit normals
        excess = float(((normals @ p[k + 1] - offsets) / scale).max())
        worst = max(worst, excess)
        count += excess > lim.tol
    return {
        "peak_p_speed": float(speed.max(initial=0.0)),
        "peak_p_delta": float(du.max(initial=0.0)),
        "speed_violations": int((speed > lim.v_max + lim.tol).sum()),
        "acceleration_violations": int((du > lim.a_max * lim.tau + lim.tol).sum()),
        "half_plane_violations": int(count),
        "max_half_plane_violation": worst,
    }
