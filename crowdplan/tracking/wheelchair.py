"""The wheelchair tracker: linear MPC on point P, as in the case study.

The wheelchair case study ("Autonomous navigation of a personal mobility device
in human crowded scenarios", *Control of Mobile Robots: case studies*): the
unicycle is feedback-linearised at a point P ``epsilon`` ahead of the axle,
which turns it into two integrators ``xi(k+1) = xi(k) + tau u(k)``; a linear MPC
(:class:`~crowdplan.tracking.mpc.LinearMPC`, OSQP) steers P with speed, comfort
and obstacle constraints; the inverse joystick model turns ``(v, w)`` into the
joystick deflection; a proportional controller sets the final heading.

:class:`WheelchairMPC` (settings in :class:`WheelchairParams`; SI units, map frame):

* **references**: P's reference for waypoint ``i`` is ``w_i + epsilon t_i``; one
  intermediate goal, advanced when P is within ``switch_radius`` of it or has
  passed it; a timed path is tracked in time;
* **limits**: ``|u| <= v_max`` as a polygon inscribed in the disc, its front face
  on the previous plan's direction; per-axis comfort ``|du| <= a_max tau``, with
  the turn of P's velocity over a step (``turn_drift``); no reversing
  (``v_reverse_max`` 0);
* **obstacles**: one half-plane per laser polygon for P (margin ``robot_radius``)
  and, with ``body_radius``, hard and soft half-planes for the chair's disc;
* **when the QP has no solution**: a fallback QP in which P's margin gives way to
  people slower than ``fallback_person_speed`` (status ``"tracking_relaxed"``),
  else braking along P's velocity within the comfort limit
  (``"braking_infeasible"``, ``"braking_solver_failed"``); a stall is answered by
  a turn in place (``"recovering"``), then :attr:`WheelchairMPC.stalled` asks the
  navigator to replan; at the goal a final-heading phase.

The step never raises for solver trouble; caller errors raise
:class:`crowdplan.core.InvalidArgument`.  Every rule, where and why it deviates
from the source, its limitations and the measurements behind the defaults:
``docs/design/wheelchair-mpc.md``.

>>> mpc = WheelchairMPC()
>>> mpc.set_path([[0.0, 0.0], [2.0, 0.0]])
>>> mpc.step((0.0, 0.0, 0.0), t=0.0).status
'tracking'
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections import deque
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.plugins import TRACKERS
from crowdplan.robots.geometry import RobotGeometry
from crowdplan.robots.unicycle import wrap_angle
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
from crowdplan.tracking._goals import (
    advance_goal,
    along_polyline,
    approach,
    approach_along,
    brake_plan,
    next_waypoint,
    tangents,
    timed_reference,
)
from crowdplan.tracking._wheelchair_qp import (
    _body_qp_data,
    _input_planes,
    _polygon_faces,
    speed_polygon,
)
from crowdplan.tracking.base import (
    Command,
    PathArrays,
    as_obstacles,
    as_path,
    as_state,
    as_time,
    params_with_geometry,
)
from crowdplan.tracking.mpc import LinearMPC, LinearMPCConfig, MPCSolution
from crowdplan.tracking.obstacles import nearest_planes, pack_polygons, planes_unchecked
from crowdplan.tracking.people_planes import people_stage_planes, time_to_contact
from crowdplan.tracking.wheelchair_params import WheelchairParams

__all__ = [
    "MU_X",
    "MU_Y_BACKWARD",
    "MU_Y_FORWARD",
    "WheelchairMPC",
    "WheelchairParams",
    "joystick_to_velocity",
    "p_velocity_to_unicycle",
    "point_p",
    "speed_polygon",
    "unicycle_to_p_velocity",
    "velocity_to_joystick",
]


def _into_half_planes(point, normals, offsets):
    """The point of ``{x: normals x <= offsets}`` (2-D) nearest ``point``; None if
    ``point`` is already in it or the set is empty.

    The exact projection: the optimum lies on one plane or on the corner of two,
    so the nearest feasible candidate among the projections onto each plane and
    the pairwise corners is it (few planes: only for the final-goal test).

    Examples
    --------
    >>> n = np.array([[1.0, 0.0], [0.0, 1.0]])
    >>> _into_half_planes(np.array([2.0, 3.0]), n, np.array([1.0, 1.0])).tolist()
    [1.0, 1.0]
    """
    x = np.asarray(point, dtype=float)
    viol = normals @ x - offsets
    if viol.size == 0 or float(viol.max()) <= 0.0:
        return None
    cands = [x - viol[:, None] * normals]
    i, j = np.triu_indices(len(offsets), 1)
    det = normals[i, 0] * normals[j, 1] - normals[i, 1] * normals[j, 0]
    ok = np.abs(det) > 1e-9
    i, j, det = i[ok], j[ok], det[ok]
    cx = (offsets[i] * normals[j, 1] - offsets[j] * normals[i, 1]) / det
    cy = (normals[i, 0] * offsets[j] - normals[j, 0] * offsets[i]) / det
    cands.append(np.column_stack((cx, cy)))
    c = np.vstack(cands)
    feasible = np.all(c @ normals.T - offsets <= 1e-9, axis=1)
    if not feasible.any():
        return None
    c = c[feasible]
    return c[int(np.argmin(np.hypot(*(c - x).T)))]


#: Scale of the people's rows when they are soft: their slack costs 10x (linear) and 100x
#: (quadratic) the body's soft band per metre.
_PEOPLE_SOFT = 1.0


def _with_stage_rows(H, h, Hq, hq):
    """Planes ``H (M, nx)`` of every stage followed by per-stage rows ``Hq (N, m, nx)``."""
    n = len(Hq)
    H3 = np.broadcast_to(H, (n, *H.shape))
    h2 = np.broadcast_to(h, (n, len(h)))
    return np.concatenate((H3, Hq), axis=1), np.concatenate((h2, hq), axis=1)


def _inf_norm(u) -> float:
    """``max |u_i|`` of a 2-vector (numpy's reduction costs more than the rest of it)."""
    return max(abs(float(u[0])), abs(float(u[1])))


def _dist(a, b) -> float:
    """``|a - b|`` of two 2-vectors, as ``np.hypot(*(a - b))`` computes it."""
    return float(np.hypot(a[0] - b[0], a[1] - b[1]))


def _stages(a, n: int) -> NDArray[np.float64]:
    """``a`` (one point, or one per stage) as a new ``(n + 1, 2)`` array."""
    out = np.empty((n + 1, 2))
    out[:] = a
    return out


@TRACKERS.register("mpc", summary="the wheelchair's point-P linear MPC (OSQP)")
class WheelchairMPC:
    """Point-P linear MPC for the wheelchair (a :class:`Tracker`).

    Parameters
    ----------
    params : WheelchairParams, optional

    Examples
    --------
    >>> mpc = WheelchairMPC()
    >>> mpc.set_path([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    >>> cmd = mpc.step((0.0, 0.0, 0.0), t=0.0)
    >>> cmd.status, round(cmd.v, 3), cmd.info["prediction"].shape
    ('tracking', 0.04, (16, 2))
    """

    def __init__(self, params: WheelchairParams | None = None) -> None:
        self.params = params if params is not None else WheelchairParams()
        p = self.params
        eye = np.eye(2)
        movers = 2 * p.max_people if p.people_planes else 0  # per stage: the axle's and P's
        if p.body_radius is None:  # the source's model: P only
            A, B, Q, P = eye, p.tau * eye, np.array(p.Q), np.array(p.P)
        else:  # state (P, axle); the axle rows of B_k are set every step
            zero = np.zeros((2, 2))
            A, B = np.eye(4), p.tau * np.vstack((eye, eye))
            wa = p.axle_weight * eye
            Q = np.block([[np.array(p.Q), zero], [zero, wa]])
            P = np.block([[np.array(p.P), zero], [zero, wa]])
        self.mpc = LinearMPC(
            LinearMPCConfig(
                A=A, B=B, N=p.N, Q=Q, R=np.array(p.R), P=P,
                n_input_planes=p.speed_polygon_sides + (p.v_reverse_max is not None),
                du_max=np.full(2, p.du_max),
                n_state_planes=p.max_obstacles * (1 if p.body_radius is None else 2) + movers,
                n_soft_state_planes=0 if p.body_radius is None else p.max_obstacles + movers,
                soft_quadratic=p.soft_quadratic, soft_linear=p.soft_linear,
                max_iter=p.solver_max_iter, time_limit=p.solver_time_limit,
                eps_abs=p.solver_eps, eps_rel=p.solver_eps,
                osqp_options={"polishing": bool(p.solver_polish)},
                time_varying_B=p.body_radius is not None,
            )
        )  # fmt: skip
        self._shift_index = np.minimum(np.arange(1, p.N + 1), p.N - 1)  # see _ubar
        self.reset()

    # -- Tracker protocol -------------------------------------------------
    def set_geometry(self, geometry: RobotGeometry) -> None:
        """Take P's margin and the body's radius from the robot's geometry.

        The navigator calls it, so the tracker keeps off obstacles the body the
        planner and the simulator use. A radius set in the params to another
        value than the geometry's raises (:func:`~crowdplan.tracking.base.params_with_geometry`);
        body planes turned off (``body_radius=None``) stay off.
        """
        self.params = params_with_geometry(
            self.params, geometry, {"robot_radius": "p_margin", "body_radius": "body_radius"}
        )

    def set_path(
        self,
        positions: ArrayLike,
        yaw: ArrayLike | None = None,
        times: ArrayLike | None = None,
        *,
        bounds: tuple[float, float, float, float] | None = None,
    ) -> None:
        """Set a new path; the chair's velocity and warm start carry over.

        So does what the stall watch knows about the chair's own motion (a
        replan does not move the chair): the steps at rest, the recent poses,
        where the last stall was, and a recovery turn under way, which
        finishes; :attr:`stalled` is cleared.  See
        :func:`crowdplan.tracking.base.as_path` for validation and ``bounds``.
        """
        self._path: PathArrays | None = as_path(positions, yaw, times, bounds=bounds)
        self._refs: NDArray[np.float64] | None = None
        self._tangents = tangents(self._path.positions)
        self._goal = 0
        self._next = 0
        self._next_axle = 0
        if self._phase != "recovering":
            self._phase = "tracking"
        self._align_checked = False
        self._stuck = False

    def step(self, state: ArrayLike, t: float, obstacles: Sequence[ArrayLike] = ()) -> Command:
        """One control cycle: returns the command to apply for ``tau`` seconds."""
        s, t, obs = as_state(state), as_time(t), pack_polygons(as_obstacles(obstacles))
        u_now = self._p_velocity_now(s)
        if self._path is None:
            return self._emit_zero("idle")
        if self._refs is None:
            self._refs = self._make_refs(s)
        p = point_p(s, self.params.epsilon)
        if self._phase == "tracking" and not self._align_checked:
            self._align_checked = True
            if self._needs_alignment(s, p, t, u_now):
                self._phase = "aligning"
        if self._phase == "aligning":
            cmd = self._align(s, p, t)
            if cmd is not None:
                return cmd
        if self._phase == "recovering":
            cmd = self._recover(s)
            if cmd is not None:
                return cmd
        if self._phase == "tracking" and self._arrived(s, p, u_now, t, obs):
            self._phase = "final_heading" if self._path.yaw is not None else "done"
        if self._phase == "final_heading":
            return self._final_heading(s)
        if self._phase == "done":
            return self._emit_zero("done")
        cmd = self._track(s, p, t, u_now, obs)
        self._watch_stall(s, p, u_now, cmd)
        return cmd

    def set_people(
        self,
        discs: ArrayLike | None,
        speeds: ArrayLike | None = None,
        velocities: ArrayLike | None = None,
    ) -> None:
        """The tracked people for the next steps: discs ``(k, 3)`` of ``x, y, r``,
        within which every point of an obstacle makes it that person's (the
        fallback QP, design notes); None: nobody.  ``speeds`` ``(k,)``, m/s: with
        the fallback on and ``fallback_person_speed`` set (then required), only
        the discs of people slower than it count.  ``velocities`` ``(k, 2)``, m/s:
        with ``people_planes`` (then required), every person's disc is kept off
        the body at its predicted position over the horizon.  Not part of the
        Tracker protocol; :class:`crowdplan.navigation.Navigator` calls it every step.

        Raises
        ------
        InvalidArgument
            Discs not finite ``(k, 3)`` rows with ``r >= 0``; speeds not finite
            ``(k,)`` values ``>= 0``, or missing while the fallback and its
            ``fallback_person_speed`` are on.
        """
        if discs is None:
            self._people = self._movers = None
            return
        d = np.asarray(discs, dtype=np.float64)
        if d.ndim != 2 or d.shape[1] != 3 or not np.all(np.isfinite(d)) or np.any(d[:, 2] < 0):
            raise InvalidArgument(
                f"people discs must be finite (k, 3) rows of x, y, r >= 0, got shape {d.shape}"
            )
        prm = self.params
        if velocities is not None:
            vel = np.asarray(velocities, dtype=np.float64)
            if vel.shape != (len(d), 2) or not np.all(np.isfinite(vel)):
                raise InvalidArgument(
                    f"people velocities must be ({len(d)}, 2) finite values, got {vel.shape}"
                )
            self._movers = np.column_stack((d[:, :2], vel, d[:, 2]))
        elif prm.people_planes:
            raise InvalidArgument(
                "WheelchairMPC.set_people needs the people's velocities: "
                "WheelchairParams.people_planes is on"
            )
        limit = prm.fallback_person_speed if prm.fallback_robot_radius is not None else None
        if speeds is not None:
            v = np.asarray(speeds, dtype=np.float64)
            if v.shape != (len(d),) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise InvalidArgument(
                    f"people speeds must be {len(d)} finite values >= 0, got shape {v.shape}"
                )
            if limit is not None:
                d = d[v < limit]
        elif limit is not None:
            raise InvalidArgument(
                "WheelchairMPC.set_people needs the people's speeds: "
                f"WheelchairParams.fallback_person_speed is {limit}"
            )
        self._people = d.copy()

    def _person_obstacles(self, obs) -> NDArray[np.bool_] | None:
        """Which packed obstacles lie wholly within one person's disc (None: no people)."""
        if self._people is None or not len(self._people) or not len(obs):
            return None
        c, r = self._people[:, :2], self._people[:, 2]
        inside = np.hypot(*(obs.verts[:, None, :] - c[None]).transpose(2, 0, 1)) <= r  # (V, k)
        per_polygon = np.logical_and.reduceat(inside, obs.starts[:-1], axis=0)  # (M, k)
        return per_polygon.any(axis=1)

    @property
    def done(self) -> bool:
        """Whether the final position and heading are reached."""
        return self._phase == "done"

    @property
    def stalled(self) -> bool:
        """Whether the path cannot be followed from here: a navigator should replan.

        Set when the chair stalls again within ``stall_radius`` of where the
        last recovery turn started, or stalls with no heading to turn to (module
        notes, "Stall recovery"); cleared by :meth:`set_path` and :meth:`reset`.
        :class:`crowdplan.navigation.Navigator` replans on it (reason
        ``"stalled"``): a plan from here starts at the nearest pose clear of the
        planning radius, which leads the chair out of the place it is stuck in.
        """
        return self._stuck

    def prepare(self) -> int:
        """Do the one-off work of a control loop's first steps now; return QPs set up.

        Sets up the QP of every slot size the obstacle rule can produce (the
        nearest ``max_obstacles`` planes for P and as many for the axle;
        :meth:`LinearMPC.prepare`) and loads the compiled kernels of a
        tracking step (once per process).  Without it, the first steps that
        meet a new plane count take a few ms more; it takes 0.08-0.11 s here
        for the default chair (about 0.35 s the first time in a process),
        before the loop.  Commands do not change.  The
        :class:`crowdplan.navigation.Navigator` calls it when it is made.

        Examples
        --------
        >>> mpc = WheelchairMPC(WheelchairParams(max_obstacles=4))
        >>> mpc.prepare() > 0, mpc.prepare()
        (True, 0)
        """
        _load_kernels(self.params)
        return self.mpc.prepare(self._slot_sizes())

    def _slot_sizes(self) -> list[tuple[int, int]]:
        """The (state, soft-state) slot sizes :meth:`step` can ask for."""
        counts = range(self.params.max_obstacles + 1)
        if self.params.body_radius is None:
            planes = {(k, 0) for k in counts}
        else:  # P's planes and the axle's are hard, the axle's also soft
            planes = {(mp + mb, mb) for mp in counts for mb in counts}
            if self.params.people_planes:  # the people's planes hard, or soft in an emergency
                people = range(1, 2 * self.params.max_people + 1)
                planes |= {(a + q, b) for a, b in planes for q in people}
                planes |= {(a, b + q) for a, b in planes for q in people}
        return sorted({self.mpc.slot_size(a, b) for a, b in planes})

    def reset(self) -> None:
        """Forget path, progress, velocity memory and warm start."""
        self._path = None
        self._refs = None
        self._tangents = np.zeros((0, 2))
        self._goal = 0
        self._next = 0
        self._next_axle = 0
        self._phase = "tracking"
        self._align_checked = False
        self._stalled = 0
        self._recover_heading: float | None = None
        self._last_stall: NDArray[np.float64] | None = None
        self._stuck = False
        self._trail: deque[NDArray[np.float64]] = deque()
        self._u_cmd = np.zeros(2)  # last commanded velocity of P, world frame
        self._w_cmd = 0.0
        self._u_plan: NDArray[np.float64] | None = None
        self._people: NDArray[np.float64] | None = None
        self._movers: NDArray[np.float64] | None = None  # (k, 5): x, y, vx, vy, r
        self._plan: NDArray[np.float64] | None = None  # the last plan's (P, axle) states, world
        self.mpc.reset()

    # -- references and switching -----------------------------------------
    def _make_refs(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        assert self._path is not None
        pos = self._path.positions
        if len(pos) == 1:  # go-to-goal: arrive along the straight line from here
            d = pos[0] - s[:2]
            n = float(np.hypot(*d))
            self._tangents = (d / n if n > 1e-9 else np.array([math.cos(s[2]), math.sin(s[2])]))[
                None, :
            ]
        return pos + self.params.epsilon * self._tangents

    def _reference(self, p: NDArray[np.float64], t: float) -> NDArray[np.float64]:
        assert self._refs is not None and self._path is not None
        prm = self.params
        if self._path.times is not None:
            return timed_reference(t, self._path.times, self._refs, prm.tau, prm.N)
        self._goal = advance_goal(p, self._refs, self._tangents, self._goal, prm.switch_radius)
        if prm.approach_speed is None:
            return approach(p, self._refs[self._goal], None, prm.tau, prm.N)
        # The stage references walk from P through the path's own waypoints up to the
        # intermediate goal (not straight at it, which cuts the corners in between).
        pos = self._path.positions
        self._next = next_waypoint(p, pos, self._tangents, self._next, self._goal)
        corners = np.concatenate((pos[self._next : self._goal], self._refs[self._goal][None]))
        return approach_along(p, corners, prm.approach_speed, prm.tau, prm.N)

    def _body_references(self, axle, t: float, p_ref):
        """Stage references of the axle on the path, and of P ``epsilon`` ahead of them.

        The axle's references walk from the axle along the path's own waypoints
        up to the intermediate goal at ``approach_speed``; P's are each of them
        plus ``epsilon`` times the direction of the path segment it lies on, so
        when the chair tracks them its body stays on the path (it turns at the
        corners instead of cutting them).  Timed paths and ``approach_speed=None``
        keep P's references ``p_ref`` and give the axle ``p_ref - epsilon t``.
        """
        assert self._path is not None
        prm = self.params
        pos, tans = self._path.positions, self._tangents
        if self._path.times is not None:
            return timed_reference(t, self._path.times, pos, prm.tau, prm.N), p_ref
        if prm.approach_speed is None:
            return pos[self._goal], p_ref
        na = next_waypoint(axle, pos, tans, self._next_axle, self._goal)
        self._next_axle = na
        pts = np.concatenate((axle[None], pos[na : self._goal + 1]))
        axle_ref, i, at_end = along_polyline(pts, prm.approach_speed * prm.tau, prm.N)
        # Segment i of pts runs along path segment na - 1 + i (the first: the axle's own).
        t_seg = tans[np.minimum(np.maximum(na - 1 + i, 0), len(tans) - 1)]
        t_seg[at_end] = tans[self._goal]  # stopped on the goal: its direction
        return axle_ref, axle_ref + prm.epsilon * t_seg

    def _arrived(
        self, s, p: NDArray[np.float64], u_now: NDArray[np.float64], t: float, obs
    ) -> bool:
        """The final-goal test of the design notes ("Final heading")."""
        assert self._refs is not None and self._path is not None
        prm = self.params
        stopped = _inf_norm(u_now) <= prm.du_max + 1e-12
        on_time = self._path.times is None or t >= self._path.times[-1]
        if not (stopped and on_time):
            return False
        ref, tol = self._refs[-1], prm.goal_tolerance
        if _dist(p, ref) <= tol:
            return True
        if _dist(s, self._path.positions[-1]) <= tol:
            return True  # the axle is on the goal (P's reference is only a means to it)
        # P's reference may lie within robot_radius of an obstacle (a goal less than
        # epsilon + robot_radius before a wall along the arrival direction): then the
        # nearest point P may reach is what it regulates to.
        if not obs:
            return False
        # Half-planes linearised at the reference itself: for one obstacle the
        # projection is exactly the nearest point at robot_radius from it.
        # (Margin applied here: planes_unchecked caps it at the distance, never
        # putting the plane beyond the point it is linearised at.)
        normals, touch = planes_unchecked(obs, ref, 0.0)
        blocked = _into_half_planes(ref, normals, touch - prm.robot_radius)
        return blocked is not None and float(np.hypot(*(p - blocked))) <= tol

    # -- the MPC step -------------------------------------------------------
    def _track(self, s, p, t: float, u_now, obs) -> Command:
        prm = self.params
        status = "tracking"
        ref = self._reference(p, t)
        normals, offsets = self._obstacle_planes(obs, p, prm.robot_radius)
        info: dict = {"half_planes": (normals, offsets)}
        rel, off = _polygon_faces(prm.speed_polygon_sides, prm.speed_face_halfwidth)
        v_rev = -1.0 if prm.v_reverse_max is None else prm.v_reverse_max
        G, g, headings, drift = _input_planes(
            s[2], self._ubar(u_now), np.reshape(ref, (-1, 2)), p, prm.tau / prm.epsilon,
            prm.v_max, rel, off, v_rev, prm.du_max, u_now,
        )  # fmt: skip
        drift = drift if prm.turn_drift else None
        # Solve in coordinates centred on P (and on the axle): the model is
        # translation invariant, and OSQP's relative tolerance scales with |z|,
        # so far from the world origin absolute positions would loosen every
        # constraint.
        if prm.body_radius is None:
            sol = self.mpc.solve(
                np.zeros(2), ref - p, u_prev=u_now, input_planes=(G, g),
                state_planes=(normals, offsets - normals @ p), rate_drift=drift,
            )  # fmt: skip
            centre = p
        else:
            movers = self._people_rows(s) if prm.people_planes else None
            sol, centre = self._solve_with_body(
                s, p, t, ref, u_now, obs, (G, g), normals, offsets, info, headings, drift,
                people=movers,
            )  # fmt: skip
            if not sol.ok and movers is not None and movers[0].shape[1]:
                info["people_planes"] = movers
                if self._contact_unavoidable(s):  # at rest before the contact: not the chair's
                    return self._brake(s, p, u_now, sol, info)
                sol, centre, status = self._emergency(
                    s, p, t, ref, u_now, obs, normals, offsets, info, movers, sol, centre
                )
            # The fallback QP (design notes, "Fallback QP"), only once P is inside its
            # margin (a chair that cannot stop outside it in time brakes, as below):
            # P's planes of people at the smaller margin, every other plane as it was.
            fallback = (
                prm.fallback_robot_radius is not None
                and not sol.ok
                and bool(np.any(offsets - normals @ p <= 1e-9))  # P inside its margin
            )
            person = self._person_obstacles(obs) if fallback else None
            if person is not None and person.any():
                relaxed = self._obstacle_planes(obs, p, prm.robot_radius, 0.0, person)
                info_r: dict = {"half_planes": relaxed, "main_qp": sol}
                g_slow = g.copy()  # the speed faces at fallback_speed, the reverse row kept
                g_slow[:, : prm.speed_polygon_sides] *= prm.fallback_speed / prm.v_max
                sol_r, centre_r = self._solve_with_body(
                    s, p, t, ref, u_now, obs, (G, g_slow), *relaxed, info_r, headings, drift
                )
                spent = sol.solve_time_s + sol_r.solve_time_s  # the step's time: both QPs
                if sol_r.ok:
                    sol, centre, status = sol_r, centre_r, "tracking_relaxed"
                    info.update(info_r)
                sol = dataclasses.replace(sol, solve_time_s=spent)
        if sol.ok:
            assert sol.x is not None
            sol = dataclasses.replace(sol, x=sol.x + centre)
        if "reference" not in info:
            info["reference"] = _stages(ref, prm.N)
        info.update(goal_index=self._goal, mpc=sol)
        if not sol.ok:
            return self._brake(s, p, u_now, sol, info)
        assert sol.u is not None and sol.x is not None
        self._u_plan = sol.u
        extra = {"prediction": sol.x[:, :2]}
        if prm.body_radius is not None:
            extra["body_prediction"] = sol.x[:, 2:]
            self._plan = sol.x
        return self._emit(s, sol.u[0], status, sol.solve_time_s, dict(info, **extra))

    def _people_rows(self, s) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The people's per-stage planes (:func:`people_stage_planes`) for the axle and P,
        linearised at the last plan's positions shifted one stage (where they are now,
        without a plan)."""
        prm = self.params
        p = point_p(s, prm.epsilon)
        now = np.concatenate((p, s[:2]))
        if self._plan is not None:  # (N + 1, 4): P and the axle, world frame
            plan = np.vstack((self._plan[2:], self._plan[-1:]))
        else:
            plan = np.repeat(now[None], prm.N, axis=0)
        movers = self._movers if self._movers is not None else np.zeros((0, 5))
        fastest = float(np.hypot(*movers[:, 2:4].T).max(initial=0.0))
        assert prm.body_radius is not None
        common = dict(
            tau=prm.tau, clearance=prm.people_clearance, growth=prm.people_growth,
            max_people=prm.max_people, reach=(prm.v_max + fastest) * prm.N * prm.tau,
        )  # fmt: skip
        # The body's disc about the axle, and P (the footboard, ahead of the disc): P's
        # rows let the QP steer the chair out of a walker's way (the axle alone moves
        # only along the predicted headings).
        Ha, ha = people_stage_planes(
            now[2:], plan[:, 2:], movers, body_radius=prm.body_radius, column=2, **common
        )
        Hp, hp = people_stage_planes(now[:2], plan[:, :2], movers, body_radius=0.0, column=0,
                                     **common)  # fmt: skip
        return np.concatenate((Ha, Hp), axis=1), np.concatenate((ha, hp), axis=1)

    def _contact_unavoidable(self, s) -> bool:
        """Whether a person reaches the body (both keeping their velocities) within the
        time the chair needs to stop at the emergency deceleration, plus one step."""
        prm = self.params
        assert self._movers is not None and prm.body_radius is not None
        v = s[3] * np.array([math.cos(s[2]), math.sin(s[2])])
        m = self._movers
        ttc = time_to_contact(m[:, :2] - s[:2], m[:, 2:4] - v, m[:, 4] + prm.body_radius)
        stop = abs(float(s[3])) / prm.emergency_decel + prm.tau
        return bool(len(ttc) and ttc.min() <= stop)

    def _emergency(self, s, p, t, ref, u_now, obs, normals, offsets, info, movers, sol, centre):
        """The QP once more with the people's planes soft, the emergency deceleration and
        reversing allowed (design notes, "Moving people"); the main QP's result if that
        too has no solution."""
        prm = self.params
        du = prm.emergency_decel * prm.tau
        rel, off = _polygon_faces(prm.speed_polygon_sides, prm.speed_face_halfwidth)
        # The harder rate limit is for braking: P may go no faster than now (or than the
        # reverse speed, to back away from rest).
        cap = min(prm.v_max, max(float(np.hypot(*u_now)), prm.emergency_reverse))
        G, g, headings, drift = _input_planes(
            s[2], self._ubar(u_now), np.reshape(ref, (-1, 2)), p, prm.tau / prm.epsilon,
            cap, rel, off, prm.emergency_reverse, du, u_now,
        )  # fmt: skip
        info_e: dict = {"half_planes": info["half_planes"], "main_qp": sol}
        sol_e, centre_e = self._solve_with_body(
            s, p, t, ref, u_now, obs, (G, g), normals, offsets, info_e, headings,
            drift if prm.turn_drift else None, people=movers, soft_people=True,
            du_max=np.full(2, du), hold=True,
        )  # fmt: skip
        spent = sol.solve_time_s + sol_e.solve_time_s
        if not sol_e.ok:
            return dataclasses.replace(sol, solve_time_s=spent), centre, "tracking"
        info.update(info_e)
        return dataclasses.replace(sol_e, solve_time_s=spent), centre_e, "emergency"

    def _solve_with_body(
        self, s, p, t, ref, u_now, obs, input_planes, normals, offsets, info, headings, drift,
        *, people=None, soft_people: bool = False, du_max=None, hold: bool = False,
    ):  # fmt: skip
        """The QP with the axle as extra state (design notes, "Footprint"); ``people``:
        the people's per-stage planes, hard or (``soft_people``) soft; ``hold``: P and the
        axle regulated to where they are now (the path given up for this step)."""
        prm = self.params
        n = prm.N
        axle = s[:2].copy()
        # b0 = bn . (closest point); the soft margin is the one that binds first
        bn, b0 = self._obstacle_planes(obs, axle, 0.0, prm.body_radius + prm.body_margin)
        B, H, h, S, s_rel, bl, soft_l = _body_qp_data(
            headings, prm.tau, normals, offsets - normals @ p, bn, b0, axle,
            prm.body_radius + prm.body_hard_margin, prm.body_radius + prm.body_margin,
        )  # fmt: skip
        ref4 = np.zeros((n + 1, 4))
        if hold:
            info["reference"] = _stages(p, n)
        else:
            if prm.axle_weight > 0:
                axle_ref, ref = self._body_references(axle, t, ref)
                ref4[:, 2:] = axle_ref - axle
                info["axle_reference"] = _stages(axle_ref, n)
                info["reference"] = _stages(ref, n)
            ref4[:, :2] = ref - p
        if people is not None and people[0].shape[1]:
            Hq, hq = people
            info["people_planes"] = people
            if soft_people:  # scaled: a metre inside a person costs 10x the body's soft band
                S, s_rel = _with_stage_rows(S, s_rel, _PEOPLE_SOFT * Hq, _PEOPLE_SOFT * hq)
            else:
                H, h = _with_stage_rows(H, h, Hq, hq)
        sol = self.mpc.solve(
            np.zeros(4), ref4, u_prev=u_now, input_planes=input_planes,
            state_planes=(H, h), soft_state_planes=(S, s_rel), B=B, rate_drift=drift,
            du_max=du_max,
        )  # fmt: skip
        info["body_half_planes"] = (bn, bl)
        info["body_soft_half_planes"] = (bn, soft_l)
        info["predicted_headings"] = headings
        return sol, np.concatenate((p, axle))

    def _obstacle_planes(self, obs, point, margin: float, extra: float = 0.0, person=None):
        """Half-planes between ``point`` and each obstacle that can bind, the nearest
        ``max_obstacles``; ``person`` (a mask over the obstacles): those at
        ``fallback_robot_radius`` instead of ``margin`` (the fallback QP).

        A plane farther from ``point`` than ``extra`` plus the whole horizon at
        ``v_max`` cannot bind on any stage (P and the axle both move at most at
        ``v_max``); leaving it out shortens the QP's work, not its solution.
        """
        prm = self.params
        normals, offsets = planes_unchecked(obs, point, margin)
        if person is not None:  # the same normals, nearer the obstacle
            assert prm.fallback_robot_radius is not None
            near_people = planes_unchecked(obs, point, prm.fallback_robot_radius)[1]
            offsets = np.where(person, near_people, offsets)
        gap = offsets - normals @ point
        reach = prm.v_max * prm.N * prm.tau + extra + 1e-6
        if len(gap) and float(gap.max()) > reach:
            near = gap <= reach
            normals, offsets = normals[near], offsets[near]
        return nearest_planes(normals, offsets, point, prm.max_obstacles)

    def _ubar(self, u_now) -> NDArray[np.float64]:
        """Per stage, the input predicted by the previous plan (shifted by one step)."""
        if self._u_plan is not None:
            return self._u_plan[self._shift_index]
        return np.repeat(u_now[None], self.params.N, axis=0)

    # -- other phases -------------------------------------------------------
    def _brake(self, s, p, u_now, sol: MPCSolution, info: dict) -> Command:
        prm = self.params
        status = "braking_infeasible" if sol.status == "infeasible" else "braking_solver_failed"
        du = prm.du_max
        if "people_planes" in info:  # people close in: brake beyond the comfort limit
            du, status = prm.emergency_decel * prm.tau, "braking_emergency"
        plan = brake_plan(u_now, np.full(2, du), prm.N)
        self._plan = None  # the people's planes are linearised where the chair is
        pred = np.vstack((p, p + prm.tau * np.cumsum(plan, axis=0)))
        self._u_plan = None  # re-linearise the speed limit about the braking velocity
        return self._emit(s, plan[0], status, sol.solve_time_s, dict(info, prediction=pred))

    def _needs_alignment(self, s, p, t: float, u_now) -> bool:
        prm = self.params
        if prm.align_angle is None or _inf_norm(u_now) > prm.du_max + 1e-12:
            return False
        return abs(self._align_error(s, p, t)) > prm.align_angle

    def _align_error(self, s, p, t: float) -> float:
        """Heading error to the direction from the axle to the current P reference."""
        ref = self._reference(p, t)
        target = np.asarray(ref)[-1] if np.ndim(ref) == 2 else ref
        d = target - s[:2]
        if float(np.hypot(*d)) < 1e-9:
            return 0.0
        return float(wrap_angle(math.atan2(d[1], d[0]) - s[2]))

    def _align(self, s, p, t: float) -> Command | None:
        """Turn in place towards the path; None once aligned (tracking resumes)."""
        err = self._align_error(s, p, t)
        if abs(err) <= self.params.align_tolerance:
            self._phase = "tracking"
            return None
        return self._turn_in_place(s, err, "aligning")

    def _turn_in_place(self, s, err: float, status: str) -> Command:
        """``v = 0``, ``w = K_theta err`` within ``w_max_heading`` and P's comfort limit."""
        prm = self.params
        w_prev = self._w_now(s)
        dw = prm.du_max / prm.epsilon
        w = float(np.clip(prm.K_theta * err, -prm.w_max_heading, prm.w_max_heading))
        w = float(np.clip(w, w_prev - dw, w_prev + dw))
        w = self._comfort_clip_turn(s, w)
        u = unicycle_to_p_velocity(0.0, w, s[2], prm.epsilon)
        self._u_plan = None  # the speed limit re-linearises about the turning velocity
        return self._emit(s, u, status, 0.0, {"heading_error": err}, vw=(0.0, w))

    def _comfort_clip_turn(self, s, w: float) -> float:
        """``w`` clipped so that P's velocity of the turn is within ``a_max tau`` per
        axis of P's velocity now (the turn also drops ``v`` to 0, so the yaw-rate
        limit alone does not bound the change of P's velocity).

        P turning at ``w`` moves at ``eps w g``, ``g = (-sin th, cos th)``; each axis
        gives an interval of ``w``; if they do not meet, 0.
        """
        prm = self.params
        u_now = self._p_velocity_now(s)
        g = np.array([-math.sin(s[2]), math.cos(s[2])]) * prm.epsilon
        lo, hi = -math.inf, math.inf
        for gi, ui in zip(g, u_now, strict=True):
            if abs(gi) > 1e-12:
                a, b = (ui - prm.du_max) / gi, (ui + prm.du_max) / gi
                lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
        if lo > hi:  # no turn is within the limit of the current velocity: stop turning
            return 0.0
        return float(np.clip(w, lo, hi))

    def _watch_stall(self, s, p, u_now, cmd: Command) -> None:
        """Count steps at rest short of the goal; arm the recovery turn when stalled."""
        prm = self.params
        assert self._refs is not None
        rest = prm.du_max + 1e-12
        at_rest = (
            _inf_norm(u_now) <= rest
            and _inf_norm(cmd.info["u_p"]) <= rest
            and _dist(p, self._refs[-1]) > prm.goal_tolerance
        )
        self._stalled = self._stalled + 1 if at_rest else 0
        if prm.stall_steps is None:
            return
        if self._stalled < prm.stall_steps and not self._dithering(s, p, cmd):
            return
        self._stalled = 0
        self._trail.clear()
        heading = self._free_heading(s, cmd)
        turn = heading is not None and abs(wrap_angle(heading - s[2])) > prm.align_tolerance
        # Stalled again where the last recovery turn started (or nothing to turn
        # to): the turn does not get the chair out; the path must change.
        again = self._last_stall is not None and _dist(s, self._last_stall) <= prm.stall_radius
        if again or not turn:
            self._stuck = True
        self._last_stall = s[:2].copy()
        if turn:
            self._recover_heading = heading
            self._phase = "recovering"

    def _dithering(self, s, p, cmd: Command) -> bool:
        """Whether the chair has moved back and forth without getting anywhere.

        The axle within ``stall_move`` of where it was ``stall_window`` steps ago,
        heading within ``align_tolerance`` of the one then (a deliberate turn on
        the spot at a corner changes it), short of the goal: a stall, although the
        command never rests (the MPC can alternate between two bad moves).
        """
        prm = self.params
        assert self._refs is not None
        self._trail.append(s[:3].copy())
        if len(self._trail) <= prm.stall_window:
            return False
        old = self._trail.popleft()
        # Only when P's velocity now and the command just given are both within one
        # step's comfort limit of rest: the recovery turn starts next step from v = 0
        # (dithering passes through rest often).
        rest = prm.du_max + 1e-12
        slow = _inf_norm(self._p_velocity_now(s)) <= rest and _inf_norm(cmd.info["u_p"]) <= rest
        return (
            slow
            and _dist(s, old) <= prm.stall_move
            and abs(wrap_angle(s[2] - old[2])) <= prm.align_tolerance
            and _dist(p, self._refs[-1]) > prm.goal_tolerance
        )

    def _free_heading(self, s, cmd: Command) -> float | None:
        """The heading nearest the direction to the reference that the axle may drive.

        The direction from the axle to its first stage reference more than
        ``goal_tolerance`` away (to P's last one without axle references), with its
        component into every hard body half-plane the axle touches (within
        1 cm) removed -- the axle moves along the heading, so that is the
        nearest heading along which it may move at all.  In a corner (nothing towards
        the reference is free), the direction away from the touched planes.
        ``None`` if no direction is defined.
        """
        axle_ref = cmd.info.get("axle_reference")
        if axle_ref is not None:  # where the body should go next: its own references
            ahead = np.hypot(*(axle_ref - s[:2]).T) > self.params.goal_tolerance
            if not np.any(ahead):
                return None
            d = axle_ref[int(np.argmax(ahead))] - s[:2]
        else:
            ref = cmd.info.get("reference")
            if ref is None:
                return None
            d = np.asarray(ref)[-1] - s[:2]
        # The soft (desired) band, not the hard planes: the chair stalls at the
        # soft margin already (the MPC does not enter the band without need), and
        # a heading that only avoids the hard planes keeps driving into the band.
        planes = cmd.info.get("body_soft_half_planes")
        if planes is not None:
            normals, offsets = planes
            touching = offsets - normals @ s[:2] <= 0.01
            for n in normals[touching]:
                into = float(d @ n)
                if into > 0:
                    d = d - into * n
            if np.any(touching) and np.any(normals[touching] @ d > 1e-9):
                # A corner: no direction towards the reference is free; face away.
                d = -normals[touching].sum(axis=0)
        if float(np.hypot(*d)) < 1e-6:
            return None
        return math.atan2(d[1], d[0])

    def _recover(self, s) -> Command | None:
        """Turn in place to the recovery heading; None once there (tracking resumes).

        The footprint is a disc about the axle, which does not move while the
        chair turns in place, so the turn cannot bring the body closer to
        anything.
        """
        assert self._recover_heading is not None
        err = float(wrap_angle(self._recover_heading - s[2]))
        if abs(err) <= self.params.align_tolerance:
            self._phase = "tracking"
            self._recover_heading = None
            return None
        return self._turn_in_place(s, err, "recovering")

    def _final_heading(self, s: NDArray[np.float64]) -> Command:
        assert self._path is not None and self._path.yaw is not None
        prm = self.params
        err = float(wrap_angle(self._path.yaw[-1] - s[2]))
        if abs(err) <= prm.yaw_tolerance:
            self._phase = "done"
            return self._emit_zero("done")
        return self._turn_in_place(s, err, "final_heading")

    # -- velocities and commands ------------------------------------------
    def _p_velocity_now(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        if len(s) == 5:
            return unicycle_to_p_velocity(s[3], s[4], s[2], self.params.epsilon)
        return self._u_cmd.copy()

    def _w_now(self, s: NDArray[np.float64]) -> float:
        return float(s[4]) if len(s) == 5 else self._w_cmd

    def _emit(self, s, u_p, status: str, solve_time: float, info: dict, vw=None) -> Command:
        u_p = np.asarray(u_p, dtype=float)
        # vw: the exact (v, w) when known (turning in place: v = 0, not 1e-17).
        v, w = p_velocity_to_unicycle(u_p, s[2], self.params.epsilon) if vw is None else vw
        self._u_cmd, self._w_cmd = u_p.copy(), w
        info["u_p"] = u_p.copy()
        return Command(v, w, velocity_to_joystick(v, w), status, solve_time, info)

    def _emit_zero(self, status: str) -> Command:
        self._u_cmd, self._w_cmd = np.zeros(2), 0.0
        return Command.zero(status, joystick=True, u_p=np.zeros(2))


@functools.lru_cache(maxsize=8)
def _load_kernels(params: WheelchairParams) -> None:
    """Step a scratch tracker past a box so numba loads a tracking step's kernels.

    numba loads each compiled kernel (from its disk cache) on its first call
    in a process, ~0.2 s in all; some are first called on the second step.
    """
    scratch = WheelchairMPC(params)
    scratch.set_path([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    box = np.array([[1.0, 1.2], [1.4, 1.2], [1.4, 1.6], [1.0, 1.6]])
    for k in range(3):
        scratch.step((0.02 * k, 0.0, 0.0), params.tau * k, [box])
