"""Metrics of one closed-loop run, each defined exactly here.

Inputs: the robot's poses ``(x_k, y_k, th_k)`` at the integration steps ``t_k``
(the simulator's fine step ``dt``), people's centres ``q_{i,k}`` and radii ``r_i``
at the same instants, the robot's footprint (a disc of radius ``R``, or a
polygon) and the commands at the control instants (period ``tau``).

Geometry: the **boundary distance** ``d_{i,k}`` from a person's disc to the
footprint (negative when they overlap); a **collision with a person** is
``d_{i,k} < 0`` at a step or, for a disc, anywhere on the swept motion between
steps (CrowdNav's relative-frame test), counted once per contact; a
**collision with a wall** is an overlap with an obstacle square of the *world*
grid (or outside the map); steps are ``v_max dt`` apart (1.1 cm), well under a
cell.

:func:`compute_metrics` returns, in SI units: ``success`` / ``outcome``
(``success``, ``collision``, ``timeout``, ``no_path``), ``time_to_goal``,
``path_length`` and ``path_length_ratio``, wall and people collisions and the
first collision's time, ``min_distance_to_people`` (boundary) and
``min_wall_clearance``, ``personal_space_time`` (a centre within
``personal_space``, Hall's 1.2 m, of the footprint) and ``discomfort_fraction``
(CrowdNav's 0.2 m danger zone), peak and RMS acceleration and jerk at the
control instants, ``peak_speed``, ``peak_p_speed`` and ``peak_p_delta`` (point
P's velocity and its per-axis jump, what the MPC's comfort constraint bounds),
speed, acceleration and half-plane violations, the tracker's solve times, and
``replans`` and ``status_counts``; with :mod:`crowdplan.sim.contacts`, each contact
with its cause (the chair moving or at rest) and closing speeds, the minimum
time to collision, ``discomfort_time``, intrusions into Hall's intimate and
personal zones by who closed in, ``path_irregularity``, ``time_stalled`` and
``spl``.  People's NaN rows (a replay's absent people) are skipped.  Each key's
exact formula: ``docs/design/metrics.md``.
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

from crowdplan.costmaps.proxemics import HALL_INTIMATE, HALL_PERSONAL
from crowdplan.maps.collision import FootprintChecker
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.sim.contacts import (
    MOVING_SPEED,
    closing_speeds,
    contact_events,
    intrusions,
    min_time_to_collision,
    path_irregularity,
    people_velocities,
)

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
    intimate_space: float = HALL_INTIMATE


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


def _nanmin(values: NDArray) -> float | None:
    """Smallest finite value (NaN rows are people not in the scene), None if there is none."""
    finite = values[np.isfinite(values)]
    return float(finite.min()) if finite.size else None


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
    shortest_length: float | None = None,
) -> dict[str, Any]:
    """All metrics of a run (module docstring, docs/design/metrics.md) as a JSON-ready dict.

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
    shortest_length : float or None
        Length of the shortest collision-free path from start to goal on the world
        without people, m, for ``spl`` (None: ``spl`` is None).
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
        "min_distance_to_people": _nanmin(d) if any_person else None,
        "min_wall_clearance": clearance,
        "personal_space_time": float(
            ((centre_to_fp < lim.personal_space).any(axis=1)).sum() * dt if any_person else 0.0
        ),
        "discomfort_fraction": float((d < DISCOMFORT_DISTANCE).any(axis=1).mean())
        if any_person and len(d)
        else 0.0,
    }
    out.update(_people_metrics(t, states, q, radii, robot_radius, contact, d, centre_to_fp, lim))
    out["path_irregularity"] = path_irregularity(states, np.asarray(goal, dtype=np.float64))
    out["time_stalled"] = float((np.abs(states[:, 3]) <= MOVING_SPEED).sum() * dt)
    out["spl"] = (
        float(out["success"]) * shortest_length / max(out["path_length"], shortest_length)
        if shortest_length
        else None
    )
    out.update(_control_metrics(control_t, control_states, executed, lim))
    out.update(_constraint_metrics(control_states, executed, half_planes, lim))
    solve = _stats(np.asarray(solve_times, dtype=np.float64))
    out.update({f"solve_time_{k}": v for k, v in solve.items()})
    out["solve_count"] = int(np.isfinite(np.asarray(solve_times, dtype=np.float64)).sum())
    out["replans"] = int(replans)
    names, counts = np.unique(np.asarray(list(statuses), dtype=str), return_counts=True)
    out["status_counts"] = {str(n): int(c) for n, c in zip(names, counts)}
    return out


def _people_metrics(
    t: NDArray,
    states: NDArray,
    q: NDArray,
    radii: NDArray,
    robot_radius: float,
    contact: NDArray[np.bool_],
    d: NDArray,
    centre_to_fp: NDArray,
    lim: MetricLimits,
) -> dict[str, Any]:
    """Contacts with their cause, time to collision, discomfort time and intrusions
    (:mod:`crowdplan.sim.contacts`)."""
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    someone = q.shape[1] > 0
    vel = people_velocities(t, q) if someone else None
    # Closing speeds only where someone comes within the personal zone (both metrics' steps).
    near = someone and (contact.any() or bool((centre_to_fp < lim.personal_space).any()))
    closing = closing_speeds(t, states, q, vel) if near else None
    events = contact_events(t, states, q, contact, closing) if someone else []
    out: dict[str, Any] = {
        "collisions": events,
        "chair_caused_collisions": sum(e["at_fault"] == "chair" for e in events),
        "passive_collisions": sum(e["at_fault"] == "person" for e in events),
        "min_time_to_collision": min_time_to_collision(t, states, q, radii, robot_radius, vel),
        "discomfort_time": float((d < DISCOMFORT_DISTANCE).any(axis=1).sum() * dt)
        if someone
        else 0.0,
    }
    for zone, radius in (("intimate", lim.intimate_space), ("personal", lim.personal_space)):
        counts = intrusions(t, states, q, centre_to_fp, radius, closing) if someone else {}
        for who in ("by_chair", "by_people"):
            out[f"intrusions_{zone}_{who}"] = int(counts.get(who, 0))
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
