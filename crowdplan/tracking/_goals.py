"""Path bookkeeping shared by the MPC adapters: tangents, goal switching, braking.

The rules are documented for users in :mod:`crowdplan.tracking.wheelchair`.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "advance_goal",
    "approach",
    "approach_along",
    "brake_plan",
    "next_waypoint",
    "tangents",
    "timed_reference",
]


def tangents(pos: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit direction leaving each waypoint (arriving, for the last one).

    Zero-length segments (repeated waypoints) take the next non-zero
    direction, or the previous one at the end; a path without any length
    gets ``(1, 0)`` (the caller replaces it).

    Examples
    --------
    >>> tangents(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])).tolist()
    [[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]]
    """
    n = len(pos)
    seg = np.diff(pos, axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    ok = length > 1e-12
    if not ok.any():
        return np.tile([1.0, 0.0], (n, 1))
    dirs = np.zeros((n - 1, 2))
    dirs[ok] = seg[ok] / length[ok, None]
    idx = np.where(ok, np.arange(n - 1), n)
    nxt = np.minimum.accumulate(idx[::-1])[::-1]  # next non-zero segment
    last_ok = int(np.flatnonzero(ok)[-1])
    nxt = np.where(nxt >= n - 1, last_ok, nxt)
    return np.vstack((dirs[nxt], dirs[last_ok]))


def advance_goal(
    p: NDArray[np.float64],
    refs: NDArray[np.float64],
    tans: NDArray[np.float64],
    k: int,
    radius: float,
) -> int:
    """Switching rule: advance ``k`` while ``p`` is near ``refs[k]`` or past it.

    "Past" means beyond the line through ``refs[k]`` perpendicular to
    ``tans[k]``.  ``k`` never decreases and stops at the last waypoint.

    Examples
    --------
    >>> refs = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0]])
    >>> advance_goal(np.array([0.5, 0.3]), refs, tangents(refs), 0, 0.8)
    2
    """
    last = len(refs) - 1
    while k < last:
        d = p - refs[k]
        if float(np.hypot(*d)) > radius and float(d @ tans[k]) < 0.0:
            break
        k += 1
    return k


def approach(
    p: NDArray[np.float64], goal: NDArray[np.float64], speed: float | None, tau: float, n: int
) -> NDArray[np.float64]:
    """Stage references from ``p`` towards ``goal`` at ``speed``, stopping on it.

    ``speed=None`` returns ``goal`` itself (a constant reference: plain
    regulation).  Otherwise row ``i`` is ``p + min(i tau speed, |goal - p|) e``
    with ``e`` the unit vector to the goal, ``i = 0 .. n``.

    Examples
    --------
    >>> approach(np.zeros(2), np.array([0.3, 0.0]), 1.0, 0.2, 3)[:, 0].tolist()
    [0.0, 0.2, 0.3, 0.3]
    """
    if speed is None:
        return goal
    d = goal - p
    dist = float(np.hypot(*d))
    if dist < 1e-9:
        return np.broadcast_to(goal, (n + 1, len(goal))).copy()
    reach = np.minimum(speed * tau * np.arange(n + 1), dist)
    return p + reach[:, None] * (d / dist)


def next_waypoint(
    p: NDArray[np.float64], pos: NDArray[np.float64], tans: NDArray[np.float64], j: int, last: int
) -> int:
    """First waypoint from ``j`` (never past ``last``) that ``p`` has not passed yet.

    Two rules, the index never decreasing:

    * ``p`` is nearer a later segment ``pos[i-1] -> pos[i]`` (``j < i <= last``)
      than the one that ends at ``pos[j]`` (or than ``pos[0]`` itself for
      ``j = 0``): ``p`` is already on the later one, so ``j`` jumps to ``i``.
      A replanned path begins with a short hook from the robot's pose to the
      snapped start; the chair that has moved on past it is not on the far
      side of its perpendicular line, so the half-plane rule alone would send
      the references back to it;
    * then, while ``p`` has passed ``pos[j]`` -- ``(p - pos[j]) . tans[j] >= 0`` --
      ``j`` advances.

    Examples
    --------
    >>> pos = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    >>> next_waypoint(np.array([1.2, 0.0]), pos, tangents(pos), 0, 2)
    2

    A hook: the path starts with a step to the south-east, the chair is west
    of it on the path's main line.

    >>> pos = np.array([[0.0, 0.1], [0.1, 0.0], [-1.0, 0.0], [-2.0, 0.0]])
    >>> next_waypoint(np.array([-0.4, 0.05]), pos, tangents(pos), 0, 3)
    2
    """
    return int(_next_waypoint_kernel(p, pos, tans, j, last))


@nb.njit(cache=True, nogil=True)
def _next_waypoint_kernel(p, pos, tans, j, last):
    """:func:`next_waypoint`, compiled (a per-step hot path of the trackers)."""
    px, py = p[0], p[1]
    if j < last:
        a = max(j - 1, 0)
        abx, aby = pos[j, 0] - pos[a, 0], pos[j, 1] - pos[a, 1]
        apx, apy = px - pos[a, 0], py - pos[a, 1]
        lam = min(max((apx * abx + apy * aby) / max(abx * abx + aby * aby, 1e-18), 0.0), 1.0)
        d_now = math.hypot(lam * abx - apx, lam * aby - apy)
        best, d_best = 0, np.inf
        for i in range(j, last):  # segments pos[i] -> pos[i + 1]
            abx, aby = pos[i + 1, 0] - pos[i, 0], pos[i + 1, 1] - pos[i, 1]
            ll = abx * abx + aby * aby
            lam = min(
                max(((px - pos[i, 0]) * abx + (py - pos[i, 1]) * aby) / max(ll, 1e-18), 0.0), 1.0
            )
            d = math.hypot(pos[i, 0] + lam * abx - px, pos[i, 1] + lam * aby - py)
            if d < d_best:  # the first minimum, as np.argmin
                best, d_best = i - j, d
        if d_best < d_now - 1e-9:
            j += best + 1
    while j < last and (px - pos[j, 0]) * tans[j, 0] + (py - pos[j, 1]) * tans[j, 1] >= 0.0:
        j += 1
    return j


def _segment_distances(
    p: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distances from ``p`` to the segments ``a[i] -> b[i]``."""
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    lam = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(ll, 1e-18), 0.0, 1.0)
    q = a + lam[:, None] * ab - p
    return np.hypot(q[:, 0], q[:, 1])


def approach_along(
    p: NDArray[np.float64], corners: NDArray[np.float64], speed: float, tau: float, n: int
) -> NDArray[np.float64]:
    """Stage references from ``p`` along the polyline ``p, corners...`` at ``speed``.

    Row ``i`` is the point at arc length ``min(i tau speed, L)`` of the
    polyline, ``L`` its length: it stops on the last corner.

    Examples
    --------
    >>> corners = np.array([[0.2, 0.0], [0.2, 1.0]])
    >>> approach_along(np.zeros(2), corners, 1.0, 0.2, 3).round(9).tolist()
    [[0.0, 0.0], [0.2, 0.0], [0.2, 0.2], [0.2, 0.4]]
    """
    return along_polyline(np.concatenate((p[None], corners)), speed * tau, n)[0]


@nb.njit(cache=True, nogil=True)
def along_polyline(pts, step, n):
    """Points at arc length ``min(i step, L)``, ``i = 0 .. n``, of the polyline ``pts``.

    Returns them ``(n + 1, 2)``, the index of the segment each lies on
    (``pts[k] -> pts[k + 1]``; the last segment at the end) and whether it is
    at the end (within 1e-12 of ``L``).  Compiled: a per-step hot path.
    """
    m = len(pts)
    arc = np.zeros(m)
    for k in range(1, m):
        arc[k] = arc[k - 1] + math.hypot(pts[k, 0] - pts[k - 1, 0], pts[k, 1] - pts[k - 1, 1])
    at = np.minimum(step * np.arange(n + 1), arc[-1])
    out = np.empty((n + 1, 2))
    out[:, 0] = np.interp(at, arc, pts[:, 0])
    out[:, 1] = np.interp(at, arc, pts[:, 1])
    seg = np.searchsorted(arc, at, side="right") - 1
    seg = np.minimum(np.maximum(seg, 0), m - 2)  # as np.clip(seg, 0, m - 2)
    return out, seg, at >= arc[-1] - 1e-12


def timed_reference(
    t: float, times: NDArray[np.float64], refs: NDArray[np.float64], tau: float, n: int
) -> NDArray[np.float64]:
    """Reference rows interpolated at ``t + i tau``, ``i = 0 .. n`` (clamped).

    Examples
    --------
    >>> timed_reference(0.0, np.array([0.0, 1.0]), np.array([[0.0], [1.0]]), 0.5, 3)[:, 0].tolist()
    [0.0, 0.5, 1.0, 1.0]
    """
    ts = t + tau * np.arange(n + 1)
    return np.column_stack([np.interp(ts, times, refs[:, j]) for j in range(refs.shape[1])])


def brake_plan(
    u_now: NDArray[np.float64], du_max: NDArray[np.float64], n: int
) -> NDArray[np.float64]:
    """The safe fallback: slow down along the current velocity at the comfort limit.

    Row ``k`` is ``u_now (1 - (k + 1) f)`` clipped at 0, with ``f`` the
    largest fraction such that no axis changes by more than ``du_max`` per
    step.  The direction is kept, so the stop is in a straight line.

    Examples
    --------
    >>> brake_plan(np.array([0.1, 0.0]), np.array([0.04, 0.04]), 4)[:, 0].round(3).tolist()
    [0.06, 0.02, 0.0, 0.0]
    """
    mag = np.abs(u_now)
    with np.errstate(divide="ignore"):
        ratios = np.where(mag > 0, du_max / np.where(mag > 0, mag, 1.0), np.inf)
    f = float(min(1.0, ratios.min())) if np.isfinite(ratios.min()) else 1.0
    factors = np.maximum(0.0, 1.0 - f * np.arange(1, n + 1))
    return factors[:, None] * u_now
