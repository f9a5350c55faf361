"""Obstacle avoidance as a cost penalty: the arm report's MPC, on the wheelchair.

This is the *comparison* tracker for :class:`crowdplan.tracking.WheelchairMPC`,
whose obstacles are hard half-plane constraints.  It follows the robotic-arm MPC
report ("MPC for Robotic Arm Path Planning and Control", section II-B, "Cost
Function Design", and II-C): a multiple-shooting nonlinear MPC built in CasADi
and solved by IPOPT, whose stage cost is the quadratic tracking cost plus, for
every obstacle, the penalty of the report's eqs. (19)-(21)::

    min.dist(P, P0) = -||P - P0|| + (r + r0)            (<= 0 when clear)
    C(P, P0)        = S * max(min.dist(P, P0), 0)^2
    l(x, u)         = ||xi - xi_ref||_Q^2 + ||u||_R^2 + sum_obstacles C

``S`` is "a large positive weight"; the report gives no value, so it is a
parameter here (default ``1e3``; the notebook ``03_mpc_tracker`` sweeps it).
``||P - P0||`` is the distance from a protected point (P with ``robot_radius``,
the axle with ``body_radius + body_margin``) to a laser polygon's boundary.  The
model is the chair's own unicycle (midpoint rule), the speed limit the exact
disc ``|u| <= v_max``, the rate limit per axis; obstacles appear *only* in the
cost.  When IPOPT does not converge the command brakes within the comfort limit
(``"braking_solver_failed"``).

A penalty is not a guarantee: the problem is non-convex and IPOPT returns a
local minimum.  How the report's form is carried over, the limitations and the
measured comparison: ``docs/design/wheelchair-mpc.md``, "The comparison tracker".

Examples
--------
>>> import numpy as np
>>> tracker = PenaltyMPC()
>>> tracker.set_path(np.array([[0.0, 0.0], [3.0, 0.0]]))
>>> cmd = tracker.step((0.0, 0.0, 0.0), t=0.0, obstacles=[np.array([[2.0, 1.0]])])
>>> cmd.status, round(cmd.v, 3), cmd.info["prediction"].shape
('tracking', 0.04, (16, 2))
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import integer, nonnegative, positive
from crowdplan.robots.geometry import RobotGeometry
from crowdplan.robots.unicycle import wrap_angle
from crowdplan.tracking.base import (
    Command,
    PathArrays,
    PointPParams,
    as_obstacles,
    as_path,
    as_state,
    as_time,
    params_with_geometry,
)
from crowdplan.tracking.wheelchair import (
    p_velocity_to_unicycle,
    point_p,
    unicycle_to_p_velocity,
    velocity_to_joystick,
)

__all__ = ["PenaltyMPC", "PenaltyParams", "obstacle_segments", "penalty_cost"]

_FAR = 1e4  # m: where unused obstacle slots are parked (their penalty is exactly 0)


@dataclass(frozen=True)
class PenaltyParams(PointPParams):
    """Settings of :class:`PenaltyMPC`; shared ones default as :class:`WheelchairParams`.

    Point P, the limits, tolerances, horizon, references and radii are
    :class:`~crowdplan.tracking.base.PointPParams`' fields (``epsilon``,
    ``tau``, ``N``, ``v_max``, ``a_max``, ``switch_radius``,
    ``approach_speed``, ``goal_tolerance``, ``yaw_tolerance``, ``K_theta``,
    ``w_max_heading``, ``robot_radius`` the clearance ``r`` of P from every
    obstacle, ``body_radius`` and ``body_margin``: the axle's clearance is
    ``body_radius + body_margin``, and ``body_radius`` None is P only, as the
    report), with its defaults; ``approach_speed`` cannot be None here.

    Attributes
    ----------
    q, r, p_terminal : float
        Stage weight of P's position error, weight of P's velocity, terminal
        weight (isotropic: the report's ``Q``, ``R`` and terminal cost).
    S : float
        Penalty weight of the report's eq. (20), per m^2 and per stage and
        obstacle segment.
    max_segments : int
        Obstacle segments in the problem (the nearest to the axle).
    max_iter : int
        IPOPT iteration limit per step.
    """

    approach_speed: float = positive(0.55)  # a speed: the report has no constant reference
    q: float = positive(1.0)
    r: float = nonnegative(0.1)
    p_terminal: float = positive(10.0)
    S: float = nonnegative(1e3)
    max_segments: int = integer(30, ge=1)
    max_iter: int = integer(200, ge=1)


def obstacle_segments(obstacles: Sequence[ArrayLike]) -> NDArray[np.float64]:
    """The boundary segments of convex polygons, as ``(M, 4)`` rows ``(ax, ay, bx, by)``.

    A one-vertex polygon is a point (a zero-length segment), a two-vertex one a
    segment; a polygon of ``K >= 3`` vertices gives its ``K`` closed edges.

    Examples
    --------
    >>> obstacle_segments([np.array([[1.0, 2.0]]), np.array([[0, 0], [1, 0], [0, 1]])]).shape
    (4, 4)
    """
    rows = []
    for poly in obstacles:
        v = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
        if len(v) == 1:
            rows.append(np.hstack((v, v)))
        elif len(v) == 2:
            rows.append(v.reshape(1, 4))
        else:
            rows.append(np.hstack((v, np.roll(v, -1, axis=0))))
    return np.vstack(rows) if rows else np.zeros((0, 4))


def _segment_distance(p: NDArray, seg: NDArray) -> NDArray[np.float64]:
    """Distance from each point ``p (K, 2)`` to each segment ``seg (M, 4)``: ``(K, M)``."""
    a, b = seg[None, :, :2], seg[None, :, 2:]
    ab = b - a
    ap = p[:, None, :] - a
    den = np.maximum(np.sum(ab * ab, axis=-1), 1e-12)
    t = np.clip(np.sum(ap * ab, axis=-1) / den, 0.0, 1.0)
    return np.hypot(*(ap - t[..., None] * ab).transpose(2, 0, 1))


def penalty_cost(points: ArrayLike, segments: ArrayLike, clearance: float, S: float) -> float:
    """The report's eq. (20) summed: ``S sum max(clearance - d(point, segment), 0)^2``.

    Examples
    --------
    >>> penalty_cost([[0.0, 0.3]], [[-1.0, 0.0, 1.0, 0.0]], clearance=0.4, S=1e3)
    10.000000000000007
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    if len(seg) == 0 or len(p) == 0:
        return 0.0
    return float(S * np.sum(np.maximum(clearance - _segment_distance(p, seg), 0.0) ** 2))


class PenaltyMPC:
    """The arm report's penalty MPC on the wheelchair (a :class:`Tracker`).

    Module notes give the formulation.  Solve times are measured around the
    IPOPT call only.

    Parameters
    ----------
    params : PenaltyParams, optional

    Examples
    --------
    >>> tracker = PenaltyMPC(PenaltyParams(S=1e4))
    >>> tracker.set_path([[0.0, 0.0], [1.0, 0.0]], yaw=[0.0, 0.0])
    >>> tracker.step((0.0, 0.0, 0.0, 0.0, 0.0), t=0.0).joystick is not None
    True
    """

    def __init__(self, params: PenaltyParams | None = None) -> None:
        self.params = params if params is not None else PenaltyParams()
        self._build()
        self.reset()

    # -- the NLP, built once ------------------------------------------------

    def set_geometry(self, geometry: RobotGeometry) -> None:
        """Take P's margin and the body's radius from the robot's geometry (see the wheelchair MPC).

        The optimisation problem holds the radii, so it is built again when they change.
        """
        params = params_with_geometry(
            self.params, geometry, {"robot_radius": "p_margin", "body_radius": "body_radius"}
        )
        if params is not self.params:
            self.params = params
            self._build()
            self.reset()

    def _build(self) -> None:
        import casadi as ca  # imported here: only this tracker needs it at run time

        prm = self.params
        n, m = prm.N, prm.max_segments
        X = ca.MX.sym("X", 3, n + 1)  # axle x, y and heading: multiple shooting as the report
        U = ca.MX.sym("U", 2, n)  # velocity of P, world frame
        x0 = ca.MX.sym("x0", 3)
        u_prev = ca.MX.sym("u_prev", 2)
        ref = ca.MX.sym("ref", 2, n + 1)  # P's stage references
        seg = ca.MX.sym("seg", 4, m)
        S = ca.MX.sym("S")

        def p_of(x):
            return x[:2] + prm.epsilon * ca.vertcat(ca.cos(x[2]), ca.sin(x[2]))

        def step(x, u):
            c, s = ca.cos(x[2]), ca.sin(x[2])
            v = u[0] * c + u[1] * s
            w = (u[1] * c - u[0] * s) / prm.epsilon
            mid = x[2] + 0.5 * prm.tau * w  # midpoint rule: the arc of a held (v, w)
            return ca.vertcat(
                x[0] + prm.tau * v * ca.cos(mid),
                x[1] + prm.tau * v * ca.sin(mid),
                x[2] + prm.tau * w,
            )

        def penalty(pt, clearance):
            a, b = seg[:2, :], seg[2:, :]
            ab = b - a
            ap = ca.repmat(pt, 1, m) - a
            den = ca.fmax(ca.sum1(ab * ab), 1e-12)
            t = ca.fmin(ca.fmax(ca.sum1(ap * ab) / den, 0), 1)
            d_vec = ap - ca.repmat(t, 2, 1) * ab
            # +1e-12 keeps the gradient of the norm finite on a segment (d = 0).
            d = ca.sqrt(ca.sum1(d_vec * d_vec) + 1e-12)
            return S * ca.sumsqr(ca.fmax(clearance - d, 0))  # the report's eq. (20)

        body = None if prm.body_radius is None else prm.body_radius + prm.body_margin
        cost = 0
        g = [X[:, 0] - x0]
        for k in range(n):
            e = p_of(X[:, k]) - ref[:, k]
            cost += prm.q * ca.sumsqr(e) + prm.r * ca.sumsqr(U[:, k])
            g.append(X[:, k + 1] - step(X[:, k], U[:, k]))
            cost += penalty(p_of(X[:, k + 1]), prm.robot_radius)
            if body is not None:
                cost += penalty(X[:2, k + 1], body)
        cost += prm.p_terminal * ca.sumsqr(p_of(X[:, n]) - ref[:, n])
        g_eq = ca.vertcat(*g)
        du = ca.horzcat(U[:, 0] - u_prev, U[:, 1:] - U[:, :-1])
        speed = ca.sum1(U * U).T
        z = ca.vertcat(ca.vec(X), ca.vec(U))
        par = ca.vertcat(x0, u_prev, ca.vec(ref), ca.vec(seg), S)
        nlp = {"x": z, "p": par, "f": cost, "g": ca.vertcat(g_eq, ca.vec(du), speed)}
        opts = {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.max_iter": prm.max_iter,
            "ipopt.tol": 1e-6,
        }
        self._solver = ca.nlpsol("penalty_mpc", "ipopt", nlp, opts)
        n_eq, n_du = g_eq.shape[0], 2 * n
        self._lbg = np.concatenate(
            (np.zeros(n_eq), np.full(n_du, -prm.du_max), np.full(n, -np.inf))
        )
        self._ubg = np.concatenate(
            (np.zeros(n_eq), np.full(n_du, prm.du_max), np.full(n, prm.v_max**2))
        )
        self._nx = 3 * (n + 1)

    # -- Tracker protocol -------------------------------------------------
    def set_path(
        self, positions: ArrayLike, yaw: ArrayLike | None = None, times: ArrayLike | None = None
    ) -> None:
        """Set a new path (positions of the axle centre); ``times`` are not supported.

        Raises
        ------
        InvalidArgument
            Bad path (see :func:`crowdplan.tracking.base.as_path`) or ``times`` given.
        """
        if times is not None:
            raise InvalidArgument("PenaltyMPC tracks untimed paths only (times must be None)")
        path: PathArrays = as_path(positions, yaw, None)
        self._path: PathArrays | None = path
        pos = path.positions
        d = np.diff(pos, axis=0)
        if len(pos) > 1:
            t = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
            self._tangents = np.vstack((t, t[-1:]))
        else:
            self._tangents = np.zeros((1, 2))
        self._refs: NDArray[np.float64] | None = None
        self._goal = 0
        self._phase = "tracking"

    def step(self, state: ArrayLike, t: float, obstacles: Sequence[ArrayLike] = ()) -> Command:
        """One control cycle: the command to hold for ``tau`` seconds."""
        s, t, obs = as_state(state), as_time(t), as_obstacles(obstacles)
        u_now = self._p_velocity_now(s)
        if self._path is None:
            return self._emit_zero("idle")
        if self._refs is None:
            if len(self._path.positions) == 1:  # go to a point: arrive along the line from here
                d = self._path.positions[0] - s[:2]
                nd = float(np.hypot(*d))
                self._tangents = (
                    d / nd if nd > 1e-9 else np.array([math.cos(s[2]), math.sin(s[2])])
                )[None]
            self._refs = self._path.positions + self.params.epsilon * self._tangents
        p = point_p(s, self.params.epsilon)
        if self._phase == "tracking" and self._arrived(p, u_now):
            self._phase = "final_heading" if self._path.yaw is not None else "done"
        if self._phase == "final_heading":
            return self._final_heading(s)
        if self._phase == "done":
            return self._emit_zero("done")
        return self._track(s, p, u_now, obs)

    @property
    def done(self) -> bool:
        """Whether the final position (and heading, if the path has yaw) is reached."""
        return self._phase == "done"

    def reset(self) -> None:
        """Forget the path, progress, velocity memory and warm start."""
        self._path = None
        self._refs = None
        self._tangents = np.zeros((0, 2))
        self._goal = 0
        self._phase = "tracking"
        self._u_cmd = np.zeros(2)
        self._w_cmd = 0.0
        self._warm: NDArray[np.float64] | None = None

    # -- internals ----------------------------------------------------------
    def _reference(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        assert self._refs is not None
        prm = self.params
        last = len(self._refs) - 1
        while self._goal < last:
            r, tan = self._refs[self._goal], self._tangents[self._goal]
            if float(np.hypot(*(p - r))) <= prm.switch_radius or float((p - r) @ tan) >= 0:
                self._goal += 1
            else:
                break
        goal = self._refs[self._goal]
        d = goal - p
        dist = float(np.hypot(*d))
        along = np.minimum(prm.approach_speed * prm.tau * np.arange(prm.N + 1), dist)
        unit = d / dist if dist > 1e-12 else np.zeros(2)
        return p + along[:, None] * unit

    def _arrived(self, p: NDArray[np.float64], u_now: NDArray[np.float64]) -> bool:
        assert self._refs is not None
        close = float(np.hypot(*(p - self._refs[-1]))) <= self.params.goal_tolerance
        return close and float(np.max(np.abs(u_now))) <= self.params.du_max + 1e-12

    def _segments(self, obs: list[NDArray[np.float64]], axle: NDArray) -> NDArray[np.float64]:
        """The ``max_segments`` obstacle segments nearest the axle, padded far away."""
        m = self.params.max_segments
        seg = obstacle_segments(obs)
        if len(seg) > m:
            keep = np.argsort(_segment_distance(axle[None], seg)[0])[:m]
            seg = seg[keep]
        out = np.full((m, 4), _FAR)
        out[: len(seg)] = seg
        return out

    def _track(self, s, p, u_now, obs) -> Command:
        prm = self.params
        n = prm.N
        ref = self._reference(p)
        seg = self._segments(obs, s[:2])
        # Coordinates centred on the axle: IPOPT's tolerances are relative too.
        c = s[:2]
        x0 = np.array([0.0, 0.0, s[2]])
        segc = seg - np.tile(c, 2)
        par = np.concatenate(
            (x0, u_now, (ref - c).T.ravel(order="F"), segc.T.ravel(order="F"), [prm.S])
        )
        z0 = self._initial_guess(x0, u_now)
        t0 = time.perf_counter()
        sol = self._solver(x0=z0, p=par, lbg=self._lbg, ubg=self._ubg,
                           lbx=-np.inf, ubx=np.inf)  # fmt: skip
        solve_time = time.perf_counter() - t0
        stats = self._solver.stats()
        z = np.asarray(sol["x"]).ravel()
        X = z[: self._nx].reshape(n + 1, 3)
        U = z[self._nx :].reshape(n, 2)
        ok = bool(stats["success"]) or stats["return_status"] == "Solved_To_Acceptable_Level"
        info: dict[str, Any] = {
            "reference": ref,
            "goal_index": self._goal,
            "ipopt_status": stats["return_status"],
            "ipopt_iterations": int(stats["iter_count"]),
            "segments": seg[: min(len(obstacle_segments(obs)), prm.max_segments)],
        }
        if not ok or not np.all(np.isfinite(U)):
            self._warm = None
            scale = max(0.0, 1.0 - prm.du_max / max(float(np.max(np.abs(u_now))), 1e-12))
            return self._emit(s, u_now * scale, "braking_solver_failed", solve_time, info)
        X[:, :2] += c
        self._warm = np.concatenate((X.ravel(), U.ravel()))
        pred = X[:, :2] + prm.epsilon * np.column_stack((np.cos(X[:, 2]), np.sin(X[:, 2])))
        info.update(prediction=pred, body_prediction=X[:, :2].copy(), u_plan=U.copy(),
                    cost=float(sol["f"]))  # fmt: skip
        return self._emit(s, U[0], "tracking", solve_time, info)

    def _initial_guess(self, x0: NDArray, u_now: NDArray) -> NDArray[np.float64]:
        """The previous solution shifted by one step (centred), or rest at ``x0``."""
        n = self.params.N
        if self._warm is None:
            X = np.tile(x0, (n + 1, 1))
            U = np.tile(u_now, (n, 1))
        else:
            X = self._warm[: self._nx].reshape(n + 1, 3).copy()
            U = self._warm[self._nx :].reshape(n, 2)
            X = np.vstack((X[1:], X[-1:]))
            X[:, :2] -= X[0, :2]  # the new state is the origin (x0's position)
            X[:, 2] += x0[2] - X[0, 2]
            U = np.vstack((U[1:], U[-1:]))
        return np.concatenate((X.ravel(), U.ravel()))

    def _final_heading(self, s: NDArray[np.float64]) -> Command:
        assert self._path is not None and self._path.yaw is not None
        prm = self.params
        err = float(wrap_angle(self._path.yaw[-1] - s[2]))
        if abs(err) <= prm.yaw_tolerance:
            self._phase = "done"
            return self._emit_zero("done")
        w_prev = float(s[4]) if len(s) == 5 else self._w_cmd
        dw = prm.du_max / prm.epsilon  # P moves eps w: its comfort limit bounds the change of w
        w = float(np.clip(prm.K_theta * err, -prm.w_max_heading, prm.w_max_heading))
        w = float(np.clip(w, w_prev - dw, w_prev + dw))
        # The turn also drops v to 0: keep P's velocity within a_max tau per axis of
        # its velocity now (P turning at w moves at eps w (-sin th, cos th)).
        u_now = self._p_velocity_now(s)
        g = prm.epsilon * np.array([-math.sin(s[2]), math.cos(s[2])])
        lo, hi = -math.inf, math.inf
        for gi, ui in zip(g, u_now, strict=True):
            if abs(gi) > 1e-12:
                a, b = (ui - prm.du_max) / gi, (ui + prm.du_max) / gi
                lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
        w = 0.0 if lo > hi else float(np.clip(w, lo, hi))
        u = unicycle_to_p_velocity(0.0, w, s[2], prm.epsilon)
        return self._emit(s, u, "final_heading", 0.0, {"heading_error": err}, vw=(0.0, w))

    def _p_velocity_now(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        if len(s) == 5:
            return unicycle_to_p_velocity(s[3], s[4], s[2], self.params.epsilon)
        return self._u_cmd.copy()

    def _emit(self, s, u_p, status: str, solve_time: float, info: dict, vw=None) -> Command:
        u_p = np.asarray(u_p, dtype=float)
        v, w = p_velocity_to_unicycle(u_p, s[2], self.params.epsilon) if vw is None else vw
        self._u_cmd, self._w_cmd = u_p.copy(), float(w)
        info["u_p"] = u_p.copy()
        return Command(float(v), float(w), velocity_to_joystick(v, w), status, solve_time, info)

    def _emit_zero(self, status: str) -> Command:
        self._u_cmd, self._w_cmd = np.zeros(2), 0.0
        return Command.zero(status, joystick=True, u_p=np.zeros(2))
