"""Omnidirectional base (the mobile manipulator's platform) on the same LinearMPC.

A holonomic platform commanded in world-frame velocities is already linear:
``q(k+1) = q(k) + tau u(k)`` with ``q = (x, y, theta)`` and
``u = (v_x, v_y, w)``; no point P and no linearisation are needed.  This
adapter exists to show that :class:`~crowdplan.tracking.mpc.LinearMPC` is
generic: the same class, another model, other constraints --

* translational speed ``|(v_x, v_y)| <= v_max`` as a fixed regular polygon
  inscribed in the disc (input half-planes),
* yaw rate ``|w| <= w_max`` as an input box,
* per-axis rate limits ``a_max tau`` (translation) and ``alpha_max tau`` (yaw),
* one obstacle half-plane per polygon, at the robot centre with margin
  ``robot_radius`` (:func:`~crowdplan.tracking.obstacles.half_planes`).

References, the waypoint switching rule, timed paths and the braking
fallback are those of :mod:`crowdplan.tracking.wheelchair`, applied to the
robot centre.  The yaw follows the path's yaw when given (unwrapped to the
nearest turn), else the current heading is held.  There is no separate
heading phase: the MPC steers position and yaw together, and the task is
``done`` when the centre is within ``goal_tolerance`` of the last waypoint,
the yaw within ``yaw_tolerance`` of the last yaw (if any), and the platform
has (almost) stopped.

The command carries the body-frame velocity in ``vx, vy`` (REP-103, like a
``cmd_vel``), ``v = vx``, ``w`` the yaw rate; ``info["u"]`` is the world-frame
input.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core.fields import integer, positive
from crowdplan.robots.geometry import RobotGeometry
from crowdplan.robots.omni import world_to_body
from crowdplan.robots.unicycle import wrap_angle
from crowdplan.tracking._goals import advance_goal, approach, brake_plan, tangents, timed_reference
from crowdplan.tracking.base import (
    Command,
    MPCParams,
    PathArrays,
    as_obstacles,
    as_path,
    as_state,
    as_time,
    params_with_geometry,
)
from crowdplan.tracking.mpc import LinearMPC, LinearMPCConfig
from crowdplan.tracking.obstacles import nearest_planes, planes_unchecked

__all__ = ["OmniMPC", "OmniParams"]


@dataclass(frozen=True)
class OmniParams(MPCParams):
    """Settings of :class:`OmniMPC` (SI units).

    The limits, tolerances, horizon and references are
    :class:`~crowdplan.tracking.base.MPCParams`' fields (``v_max``, ``a_max``
    per axis, ``goal_tolerance``, ``yaw_tolerance``, ``tau``, ``N``,
    ``switch_radius``, ``approach_speed``, ``robot_radius`` the margin around
    the centre), with the platform's own defaults for ``v_max`` (0.5),
    ``a_max`` (0.5), ``goal_tolerance`` (0.05), ``switch_radius`` (1.0) and
    ``approach_speed`` (0.5).

    Attributes
    ----------
    w_max, alpha_max : float
        Yaw-rate and yaw-acceleration limits.
    q_pos, q_yaw, r_vel, r_yaw, terminal_factor : float
        Weights: ``Q = diag(q_pos, q_pos, q_yaw)``, ``R = diag(r_vel, r_vel,
        r_yaw)``, ``P = terminal_factor Q``.
    max_obstacles : int
        Half-plane slots.
    speed_polygon_sides : int
        Sides of the translational speed polygon.
    """

    # MPCParams' fields with the platform's own defaults (their rules stay MPCParams')
    v_max: float = 0.5
    a_max: float = 0.5
    goal_tolerance: float = 0.05
    switch_radius: float = 1.0
    approach_speed: float | None = 0.5
    w_max: float = positive(1.0)
    alpha_max: float = positive(1.0)
    q_pos: float = positive(1.0)
    q_yaw: float = 0.5
    r_vel: float = 0.1
    r_yaw: float = 0.05
    terminal_factor: float = positive(10.0)
    max_obstacles: int = integer(20, ge=0)
    speed_polygon_sides: int = integer(12, ge=3)

    @property
    def du_max(self) -> NDArray[np.float64]:
        """Per-axis input change per step ``(v_x, v_y, w)``."""
        return np.array([self.a_max, self.a_max, self.alpha_max]) * self.tau


def _speed_polygon(v_max: float, sides: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A regular polygon inscribed in ``|(v_x, v_y)| <= v_max`` (zero yaw column)."""
    ang = 2 * np.pi * (np.arange(sides) + 0.5) / sides
    G = np.column_stack((np.cos(ang), np.sin(ang), np.zeros(sides)))
    return G, np.full(sides, v_max * math.cos(math.pi / sides))


class OmniMPC:
    """Linear MPC for an omnidirectional base (a :class:`Tracker`).

    Parameters
    ----------
    params : OmniParams, optional

    Examples
    --------
    >>> omni = OmniMPC()
    >>> omni.set_path([[0.0, 0.0], [0.0, 2.0]])
    >>> cmd = omni.step((0.0, 0.0, 0.0), t=0.0)
    >>> cmd.status, round(cmd.vx, 3), round(cmd.vy, 3)
    ('tracking', 0.0, 0.1)
    """

    def __init__(self, params: OmniParams | None = None) -> None:
        self.params = p = params if params is not None else OmniParams()
        q = np.diag([p.q_pos, p.q_pos, p.q_yaw])
        self.mpc = LinearMPC(
            LinearMPCConfig(
                A=np.eye(3), B=p.tau * np.eye(3), N=p.N, Q=q,
                R=np.diag([p.r_vel, p.r_vel, p.r_yaw]), P=p.terminal_factor * q,
                u_min=np.array([-np.inf, -np.inf, -p.w_max]),
                u_max=np.array([np.inf, np.inf, p.w_max]),
                n_input_planes=p.speed_polygon_sides, du_max=p.du_max,
                n_state_planes=p.max_obstacles,
            )
        )  # fmt: skip
        self._speed = _speed_polygon(p.v_max, p.speed_polygon_sides)
        self.reset()

    def set_geometry(self, geometry: RobotGeometry) -> None:
        """Keep the platform's centre ``body_radius`` of the geometry from every obstacle."""
        self.params = params_with_geometry(self.params, geometry, {"robot_radius": "body_radius"})

    def set_path(
        self,
        positions: ArrayLike,
        yaw: ArrayLike | None = None,
        times: ArrayLike | None = None,
        *,
        bounds: tuple[float, float, float, float] | None = None,
    ) -> None:
        """Set a new path (see :func:`crowdplan.tracking.base.as_path`)."""
        self._path: PathArrays | None = as_path(positions, yaw, times, bounds=bounds)
        self._tangents = tangents(self._path.positions)
        self._goal = 0
        self._done = False

    def step(self, state: ArrayLike, t: float, obstacles: Sequence[ArrayLike] = ()) -> Command:
        """One control cycle.  A 5-entry state's ``(v, w)`` is read as body ``vx`` and ``w``.

        Without a measured ``vy`` the last commanded world velocity is used as
        the current one, which is what a 3-entry state gives as well.
        """
        s, t, obs = as_state(state), as_time(t), as_obstacles(obstacles)
        if self._path is None:
            return self._zero("idle")
        if self._done or self._arrived(s, t):
            self._done = True
            return self._zero("done")
        ref = self._reference(s, t)
        normals, offsets = planes_unchecked(obs, s[:2].copy(), self.params.robot_radius)
        normals, offsets = nearest_planes(normals, offsets, s[:2], self.params.max_obstacles)
        origin = s.copy()[:3]
        sol = self.mpc.solve(
            np.zeros(3), ref - origin, u_prev=self._u_cmd, input_planes=self._speed,
            state_planes=(np.column_stack((normals, np.zeros(len(offsets)))),
                          offsets - normals @ s[:2]),
        )  # fmt: skip
        info: dict = {"half_planes": (normals, offsets), "goal_index": self._goal, "mpc": sol}
        if sol.ok:
            assert sol.u is not None and sol.x is not None
            return self._emit(s, sol.u[0], "tracking", sol.solve_time_s,
                              dict(info, prediction=(sol.x + origin)[:, :2]))  # fmt: skip
        status = "braking_infeasible" if sol.status == "infeasible" else "braking_solver_failed"
        plan = brake_plan(self._u_cmd, self.params.du_max, self.params.N)
        pred = s[:2] + np.vstack((np.zeros(2), self.params.tau * np.cumsum(plan[:, :2], axis=0)))
        return self._emit(s, plan[0], status, sol.solve_time_s, dict(info, prediction=pred))

    @property
    def done(self) -> bool:
        """Whether the last waypoint (and yaw, if given) is reached."""
        return self._done

    def prepare(self) -> int:
        """Set up now the QP of every plane count a step may meet; return how many.

        See :meth:`LinearMPC.prepare`; the :class:`crowdplan.navigation.Navigator`
        calls it when it is made.
        """
        return self.mpc.prepare()

    def reset(self) -> None:
        """Forget path, progress, velocity memory and warm start."""
        self._path = None
        self._tangents = np.zeros((0, 2))
        self._goal = 0
        self._done = False
        self._u_cmd = np.zeros(3)
        self.mpc.reset()

    # -- internals ----------------------------------------------------------
    def _reference(self, s: NDArray[np.float64], t: float) -> NDArray[np.float64]:
        assert self._path is not None
        prm, path = self.params, self._path
        yaw = path.yaw
        if path.times is not None:
            ref = timed_reference(t, path.times, path.positions, prm.tau, prm.N)
            yaw_ref = (np.interp(t + prm.tau * np.arange(prm.N + 1), path.times, np.unwrap(yaw))
                       if yaw is not None else None)  # fmt: skip
        else:
            self._goal = advance_goal(s[:2], path.positions, self._tangents, self._goal,
                                      prm.switch_radius)  # fmt: skip
            goal = path.positions[self._goal]
            ref = np.broadcast_to(approach(s[:2], goal, prm.approach_speed, prm.tau, prm.N),
                                  (prm.N + 1, 2))  # fmt: skip
            yaw_ref = None if yaw is None else np.full(prm.N + 1, yaw[self._goal])
        th = np.full(prm.N + 1, s[2]) if yaw_ref is None else s[2] + wrap_angle(yaw_ref - s[2])
        return np.column_stack((ref, th))

    def _arrived(self, s: NDArray[np.float64], t: float) -> bool:
        assert self._path is not None
        prm, path = self.params, self._path
        close = float(np.hypot(*(s[:2] - path.positions[-1]))) <= prm.goal_tolerance
        aligned = (
            path.yaw is None or abs(float(wrap_angle(path.yaw[-1] - s[2]))) <= prm.yaw_tolerance
        )
        stopped = bool(np.all(np.abs(self._u_cmd) <= prm.du_max + 1e-12))
        on_time = path.times is None or t >= path.times[-1]
        return close and aligned and stopped and on_time

    def _emit(self, s, u, status: str, solve_time: float, info: dict) -> Command:
        u = np.asarray(u, dtype=float)
        vx, vy = world_to_body(u, s[2])
        self._u_cmd = u.copy()
        info["u"] = u.copy()
        return Command(vx, float(u[2]), None, status, solve_time, info, vx=vx, vy=vy)

    def _zero(self, status: str) -> Command:
        self._u_cmd = np.zeros(3)
        return replace(Command.zero(status, u=np.zeros(3)), vx=0.0, vy=0.0)
