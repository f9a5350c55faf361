"""Pure pursuit: the non-MPC baseline tracker for comparisons.

A geometric path follower for a unicycle (Coulter, CMU-RI-TR-92-01): steer
on the arc through a look-ahead point on the path.  It has no model of
obstacles (``obstacles`` are accepted and ignored) and no prediction; it is
here to measure what the MPC buys.  Time stamps are accepted and ignored: the
law is purely geometric.

Law, per step
-------------
1. Progress: the closest point of the path to the robot, searched from the
   previous progress onwards (the robot never "jumps back" along a path that
   crosses itself).
2. Look-ahead point: ``lookahead`` metres further along the path (the last
   waypoint when the path ends sooner).
3. Curvature ``kappa = 2 sin(alpha) / L`` with ``alpha`` the bearing of the
   point in the robot frame and ``L`` its distance.  If the point is behind
   (``|alpha| > pi/2``) the robot turns in place towards it.
4. Speed ``v = min(v_max, sqrt(2 a_max d))`` with ``d`` the remaining path
   length (so it can stop at the goal), ``w = kappa v``; if ``|w| > w_max`` both
   are scaled down, keeping the arc.  ``v`` changes by at most ``a_max dt``
   per step (``dt`` from successive ``t``, ``dt_nominal`` on the first step).
   Progress is searched only ``search_window`` metres ahead.
5. Within ``goal_tolerance`` of the last waypoint the robot first stops in a
   straight line (``v`` down by ``a_max dt`` per step, ``w = 0``); then, if a
   final yaw was given,
   turn in place with ``w = k_theta (yaw - theta)`` (clipped to ``w_max``)
   until within ``yaw_tolerance``; then ``done``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core.fields import positive
from crowdplan.core.plugins import TRACKERS
from crowdplan.robots.unicycle import wrap_angle
from crowdplan.robots.wheelchair import velocity_to_joystick
from crowdplan.tracking.base import (
    Command,
    PathArrays,
    TrackerParams,
    as_obstacles,
    as_path,
    as_state,
    as_time,
)

__all__ = ["PurePursuit", "PurePursuitParams"]


@dataclass(frozen=True)
class PurePursuitParams(TrackerParams):
    """Settings of :class:`PurePursuit` (SI units).

    The speed and acceleration limits (the wheelchair's comfort limits) and the
    tolerances are :class:`~crowdplan.tracking.base.TrackerParams`' fields
    (``v_max``, ``a_max``, ``goal_tolerance`` of the axle centre to the last
    waypoint, ``yaw_tolerance``), with its defaults.

    Attributes
    ----------
    lookahead : float
        Look-ahead distance along the path, m.
    w_max : float
        Yaw-rate limit, rad/s.
    k_theta : float
        Gain of the final-heading controller, 1/s.
    dt_nominal : float
        Step assumed for the acceleration limit on the first call, s.
    joystick : bool
        Fill :attr:`Command.joystick` with the wheelchair's joystick model.
    search_window : float
        How far ahead along the path (m) the progress is searched each step.
    """

    lookahead: float = positive(0.8)
    w_max: float = positive(1.0)
    k_theta: float = positive(1.0)
    dt_nominal: float = positive(0.2)
    joystick: bool = True
    search_window: float = 2.0


@TRACKERS.register("pure_pursuit", summary="geometric pure pursuit, no obstacle handling")
class PurePursuit:
    """Pure-pursuit path follower for a differential drive (a :class:`Tracker`).

    Parameters
    ----------
    params : PurePursuitParams, optional

    Examples
    --------
    >>> pp = PurePursuit()
    >>> pp.set_path([[0.0, 0.0], [2.0, 0.0]])
    >>> cmd = pp.step((0.0, 0.0, 0.0), t=0.0)
    >>> cmd.status, round(cmd.v, 3), round(cmd.w, 3)
    ('tracking', 0.04, 0.0)
    """

    def __init__(self, params: PurePursuitParams | None = None) -> None:
        self.params = params if params is not None else PurePursuitParams()
        self.reset()

    # -- Tracker protocol -------------------------------------------------
    def set_path(
        self,
        positions: ArrayLike,
        yaw: ArrayLike | None = None,
        times: ArrayLike | None = None,
        *,
        bounds: tuple[float, float, float, float] | None = None,
    ) -> None:
        """Set the path to follow (see :func:`crowdplan.tracking.base.as_path`).

        Keeps the current speed (for the acceleration limit) but restarts the
        progress along the path.
        """
        path = as_path(positions, yaw, times, bounds=bounds)
        self._path: PathArrays | None = path
        seg = np.diff(path.positions, axis=0)
        self._arc = np.concatenate(([0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))))
        self._s = 0.0
        self._phase = "tracking"

    def step(self, state: ArrayLike, t: float, obstacles: Sequence[ArrayLike] = ()) -> Command:
        """One control cycle; ``obstacles`` are validated and ignored."""
        s = as_state(state)
        t = as_time(t)
        as_obstacles(obstacles)
        dt = self.params.dt_nominal if self._t_prev is None else max(t - self._t_prev, 0.0)
        self._t_prev = t
        if len(s) == 5:
            self._v_prev = float(s[3])
        if self._path is None:
            return self._emit(0.0, 0.0, "idle")
        if self._phase == "tracking" and self._at_goal(s):
            dv = self.params.a_max * dt
            if self._v_prev > dv:  # stop straight, within the acceleration limit
                return self._emit(max(self._v_prev - dv, 0.0), 0.0, "tracking")
            self._phase = "final_heading" if self._path.yaw is not None else "done"
        if self._phase == "final_heading":
            return self._final_heading(s)
        if self._phase == "done":
            return self._emit(0.0, 0.0, "done")
        v, w = self._pursue(s)
        dv = self.params.a_max * dt
        v_lim = float(np.clip(v, self._v_prev - dv, self._v_prev + dv))
        # Keep the pursuit arc when the acceleration limit changes v (not in place).
        w = v_lim * self._kappa if self._kappa != 0.0 else w
        return self._emit(v_lim, w, "tracking")

    @property
    def done(self) -> bool:
        """Whether the last waypoint (and final yaw, if given) is reached."""
        return self._phase == "done"

    def reset(self) -> None:
        """Forget the path, the progress and the last speed."""
        self._path = None
        self._arc = np.zeros(1)
        self._s = 0.0
        self._phase = "tracking"
        self._v_prev = 0.0
        self._t_prev: float | None = None
        self._kappa = 0.0

    # -- internals ----------------------------------------------------------
    def _at_goal(self, s: NDArray[np.float64]) -> bool:
        assert self._path is not None
        return bool(np.hypot(*(s[:2] - self._path.positions[-1])) <= self.params.goal_tolerance)

    def _final_heading(self, s: NDArray[np.float64]) -> Command:
        assert self._path is not None and self._path.yaw is not None
        err = float(wrap_angle(self._path.yaw[-1] - s[2]))
        if abs(err) <= self.params.yaw_tolerance:
            self._phase = "done"
            return self._emit(0.0, 0.0, "done")
        w = float(np.clip(self.params.k_theta * err, -self.params.w_max, self.params.w_max))
        return self._emit(0.0, w, "final_heading")

    def _pursue(self, s: NDArray[np.float64]) -> tuple[float, float]:
        p = self.params
        self._s = self._progress(s[:2])
        target = self._point_at(self._s + p.lookahead)
        d = target - s[:2]
        dist = float(np.hypot(*d))
        alpha = float(wrap_angle(math.atan2(d[1], d[0]) - s[2]))
        if dist < 1e-9:
            self._kappa = 0.0
            return 0.0, 0.0
        if abs(alpha) > math.pi / 2:
            # Target behind: an arc would loop; turn in place towards it.
            self._kappa = 0.0
            return 0.0, math.copysign(p.w_max, alpha)
        self._kappa = 2.0 * math.sin(alpha) / dist
        remaining = max(self._arc[-1] - self._s, dist)
        v = min(p.v_max, math.sqrt(2.0 * p.a_max * remaining))
        if abs(self._kappa) * v > p.w_max:
            v = p.w_max / abs(self._kappa)  # keep the arc, slow down
        return v, self._kappa * v

    def _progress(self, xy: NDArray[np.float64]) -> float:
        """Arc length of the closest path point at or after the current progress."""
        pos = self._path.positions if self._path is not None else np.zeros((1, 2))
        if len(pos) == 1:
            return 0.0
        a, b = pos[:-1], pos[1:]
        ab = b - a
        den = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
        lam = np.clip(np.einsum("ij,ij->i", xy - a, ab) / den, 0.0, 1.0)
        s_seg = self._arc[:-1] + lam * np.sqrt(den)
        dist = np.hypot(*(a + lam[:, None] * ab - xy).T)
        # Only forward, and only within a window: a path that comes back near
        # itself (a loop) must not make the progress jump ahead.
        window = (s_seg < self._s - 1e-9) | (s_seg > self._s + self.params.search_window)
        dist[window] = np.inf
        if not np.isfinite(dist).any():
            return self._s
        return float(max(s_seg[int(np.argmin(dist))], self._s))

    def _point_at(self, s: float) -> NDArray[np.float64]:
        assert self._path is not None
        pos = self._path.positions
        if s >= self._arc[-1] or len(pos) == 1:
            return pos[-1].copy()
        return np.array([np.interp(s, self._arc, pos[:, 0]), np.interp(s, self._arc, pos[:, 1])])

    def _emit(self, v: float, w: float, status: str) -> Command:
        self._v_prev = v
        joy = velocity_to_joystick(v, w) if self.params.joystick else None
        return Command(v=v, w=w, joystick=joy, status=status)
