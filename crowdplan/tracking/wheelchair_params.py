"""Settings of the wheelchair's point-P MPC tracker (:class:`~crowdplan.tracking.WheelchairMPC`).

One frozen dataclass on the trackers' shared base
(:class:`~crowdplan.tracking.base.PointPParams`), each field's rule declared with
it and checked on construction (each bad field is named with its value): the
case study's model and limits (``epsilon``, ``tau``,
``v_max``, ``a_max``), the goal and waypoint rules, the obstacle margins of P
and of the body, the QP's size and solver settings, the stall watch, and the
fallback QP that lets the chair give way to slow people. Defaults are the
case study's values where it gives them; ``docs/design/wheelchair-mpc.md``
says why the others are what they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import integer, nonnegative, positive, real
from crowdplan.tracking.base import PointPParams

__all__ = ["WheelchairParams"]

_EYE2 = ((1.0, 0.0), (0.0, 1.0))


@dataclass(frozen=True)
class WheelchairParams(PointPParams):
    """Settings of :class:`WheelchairMPC`; defaults are the case study's values.

    The limits, tolerances, horizon, references and P's and the body's radii
    are :class:`~crowdplan.tracking.base.PointPParams`' fields (``v_max``,
    ``a_max``, ``goal_tolerance``, ``yaw_tolerance``, ``tau``, ``N``,
    ``switch_radius``, ``approach_speed``, ``robot_radius``, ``epsilon``,
    ``K_theta``, ``w_max_heading``, ``body_radius``, ``body_margin``), with
    their defaults; here ``robot_radius`` is P's margin (the source's
    half-planes on P; at least the Douglas-Peucker tolerance of the obstacle
    extraction, 0.05), ``switch_radius`` follows the design notes and
    ``approach_speed`` ``None`` is the source's constant reference.

    Attributes
    ----------
    Q, R, P : 2x2 nested tuples
        Stage weights on the position error and on the velocity, terminal weight.
    body_hard_margin : float
        Extra clearance of the axle that is never given up, m
        (``<= body_margin``): the axle is kept ``body_radius +
        body_hard_margin`` from every obstacle by hard half-planes, and
        ``body_radius + body_margin`` by soft ones, all linearised through the
        predicted heading (design notes).  Inside the hard margin the plane
        lets the axle move parallel to the obstacle or away, never closer.
        ``body_margin`` is soft: the slack of the band between it and the hard
        margin is penalised by ``soft_quadratic`` and ``soft_linear``; it
        covers the error of the predicted heading and of the zero-order hold
        of ``(v, w)``.
    axle_weight : float
        Weight of the axle's distance to its own stage reference on the path
        (per m^2, stage and terminal; ``body_radius`` set only).  P alone
        tracking the path lets the axle cut every corner (it trails P like a
        towed trailer); this keeps the body on the path the planner cleared.
        0: P only, as the source.
    soft_quadratic, soft_linear : float
        Penalty of the stage slack of the soft body planes (per m^2, per m).
    max_obstacles : int
        Half-plane slots in the QP per protected point (P, and the axle when
        ``body_radius`` is set).
    speed_polygon_sides : int
        Faces of the speed-limit polygon.
    speed_face_halfwidth : float
        Half-angle of its front face, rad.
    align_angle : float or None
        At the start of a path, with the chair at rest, a heading more than
        this far (rad) from the direction to the first intermediate goal is
        first turned in place (status ``"aligning"``); ``None`` never.
    align_tolerance : float
        The turn in place ends when the heading error is below this, rad.
    solver_max_iter : int
        OSQP iteration cap per attempt (the only stopping limit by default).
    solver_time_limit : float
        OSQP wall-clock limit per attempt, s; 0 = none (default).  Only for a
        real robot, where a bounded step matters more than reproducibility;
        with a limit a slow step is ``"braking_solver_failed"``, so results
        depend on the machine's load -- never set it in simulation or tests.
    solver_polish : bool
        OSQP solution polishing (design notes, "Solver limits"); off by default.
    solver_eps : float
        OSQP's absolute and relative tolerance of the first attempt (module
        notes, "Solver limits"); every solution is still checked to 1e-4.
    stall_steps : int or None
        Stall recovery (design notes): after this many consecutive steps with
        the chair and its command at rest (``|u|_inf <= a_max tau``) short of
        the goal, the chair turns in place towards the admissible direction
        nearest its reference (status ``"recovering"``); ``None`` never.
    stall_radius : float
        A stall within this distance (m) of the axle's position at the last
        one, or one with no heading to turn to, sets
        :attr:`WheelchairMPC.stalled` (the navigator replans).
    stall_window, stall_move : int, float
        Also a stall: while tracking, the axle within ``stall_move`` (m) of
        where it was ``stall_window`` steps before, the heading within
        ``align_tolerance`` of the one then (dithering: the command moves but
        the chair gets nowhere).
    v_reverse_max : float or None
        Largest reverse speed of the axle the MPC may plan, m/s (design notes,
        "Reverse limit"); ``None``: as fast as forwards (the source).
    turn_drift : bool
        Model the turn of P's velocity over a step in the comfort limit's
        later stages (design notes, "Turn drift"); False: the source's
        ``|u_k - u_{k-1}| <= a_max tau``.
    fallback_robot_radius : float or None
        P's margin from people in the fallback QP, m (design notes,
        "Fallback QP"), in ``[0, robot_radius)``: when the QP has no solution
        and P is inside its ``robot_radius`` margin of some obstacle, the
        tracker solves it once more with P's half-planes of the obstacles
        that are people (:meth:`WheelchairMPC.set_people`) at this margin,
        every other plane unchanged (status ``"tracking_relaxed"``), before
        it brakes.  ``body_radius`` set only; default 0.1; ``None``: brake
        at once.
    fallback_speed : float
        Speed limit of P in the fallback QP, m/s (``<= v_max``): the chair
        creeps out of a crowd; faster than this (beyond one step's comfort
        change) the fallback has no solution and the chair brakes.
    fallback_person_speed : float or None
        Only people slower than this, m/s, give way in the fallback QP
        (design notes, "Fallback QP"): a walker keeps P's full margin, since
        braking lets them pass where creeping keeps the chair in their way;
        :meth:`WheelchairMPC.set_people` then needs the people's speeds.
        Default 0.5; ``None``: every person given.
    people_planes : bool
        Keep the body off the tracked people's *predicted* positions
        (:mod:`crowdplan.tracking.people_planes`; design notes, "Moving
        people"): per stage, one half-plane per person of the
        ``max_people`` nearest, at the constant-velocity prediction, grown by
        ``people_clearance`` plus ``people_growth`` per second ahead; hard,
        then soft with the emergency limits below when the hard QP has no
        solution.  Needs ``body_radius`` and the people's velocities
        (:meth:`WheelchairMPC.set_people`).  False (default): people are the
        lasers' static half-planes only, as in the source.
    max_people : int
        People given planes, the nearest first.
    people_clearance : float
        Gap kept between the body and a person's disc, m.
    people_growth : float
        Growth of a person's disc per second ahead and per m/s of their speed, 1/s:
        0.1 grows a 1 m/s walker's disc by 0.3 m over the 3 s horizon, a standing
        person's not at all.
    emergency_decel : float
        Per-axis deceleration of P allowed when the people's hard planes have no
        solution, m/s^2 (instead of the comfort ``a_max``): 1.0 m/s^2, which stops
        the chair from 0.55 m/s in 0.55 s and 0.15 m. An assumed value for a
        powered wheelchair's service brake, to be checked against the chair's
        own braking test (ISO 7176-3 measures braking distance; no published
        figure was found in the sources here).
    emergency_reverse : float
        Reverse speed of the axle allowed in that case, m/s (backing away from a
        person walking at the chair).
    """

    Q: tuple[tuple[float, float], tuple[float, float]] = _EYE2
    R: tuple[tuple[float, float], tuple[float, float]] = ((0.1, 0.0), (0.0, 0.1))
    P: tuple[tuple[float, float], tuple[float, float]] = ((10.0, 0.0), (0.0, 10.0))
    body_hard_margin: float = nonnegative(0.02)
    axle_weight: float = nonnegative(0.5)
    soft_quadratic: float = 1e3
    soft_linear: float = 10.0
    max_obstacles: int = integer(20, ge=0)
    speed_polygon_sides: int = integer(8, ge=4)
    speed_face_halfwidth: float = positive(math.radians(3.0))
    align_angle: float | None = real(math.radians(60.0), gt=0.0, le=math.pi, none=True)
    align_tolerance: float = positive(math.radians(10.0))
    solver_max_iter: int = integer(2000, ge=1)
    solver_time_limit: float = nonnegative(0.0, finite=False)
    solver_polish: bool = False
    solver_eps: float = real(2e-4, gt=0.0, lt=1e-2)
    stall_steps: int | None = integer(5, ge=1, none=True)
    stall_radius: float = positive(0.3)
    stall_window: int = integer(15, ge=1)
    stall_move: float = positive(0.1)
    v_reverse_max: float | None = nonnegative(0.0, none=True)
    turn_drift: bool = True
    fallback_robot_radius: float | None = nonnegative(0.1, none=True)
    fallback_speed: float = positive(0.2)
    fallback_person_speed: float | None = positive(0.5, none=True)
    people_planes: bool = False
    max_people: int = integer(4, ge=1)
    people_clearance: float = nonnegative(0.1)
    people_growth: float = nonnegative(0.1)
    emergency_decel: float = positive(1.0)
    emergency_reverse: float = nonnegative(0.3)

    def __post_init__(self) -> None:
        super().__post_init__()
        name = type(self).__name__
        fb = self.fallback_robot_radius
        if fb is not None and not fb < self.robot_radius:
            raise InvalidArgument(
                f"{name}.fallback_robot_radius must be in [0, robot_radius) or None, got {fb}"
                f" (robot_radius {self.robot_radius})"
            )
        if not self.fallback_speed <= self.v_max:
            raise InvalidArgument(
                f"{name}.fallback_speed must be in (0, v_max], got {self.fallback_speed}"
                f" (v_max {self.v_max})"
            )
        if self.people_planes and self.body_radius is None:
            raise InvalidArgument(f"{name}.people_planes needs a body_radius (the body's disc)")
        if not self.emergency_decel >= self.a_max:
            raise InvalidArgument(
                f"{name}.emergency_decel must be >= a_max ({self.a_max}), got "
                f"{self.emergency_decel}"
            )
        if self.body_hard_margin > self.body_margin:
            raise InvalidArgument(f"{name}.body_hard_margin must be <= body_margin")
        if self.align_angle is not None and not self.align_tolerance < self.align_angle:
            raise InvalidArgument(
                f"{name}.align_angle must be in (align_tolerance, pi] or None,"
                f" got {self.align_angle}"
            )
        gap = 2 * math.pi / self.speed_polygon_sides
        if not self.speed_face_halfwidth <= gap / 2:
            raise InvalidArgument(
                f"{name}.speed_face_halfwidth must be in (0, {gap / 2:.4f}],"
                f" got {self.speed_face_halfwidth}"
            )
