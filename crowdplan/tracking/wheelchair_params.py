"""Settings of the wheelchair's point-P MPC tracker (:class:`~crowdplan.tracking.WheelchairMPC`).

One frozen dataclass, validated on construction (each bad field is named with
its value): the case study's model and limits (``epsilon``, ``tau``,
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
from crowdplan.tracking.base import check_params

__all__ = ["WheelchairParams"]

_EYE2 = ((1.0, 0.0), (0.0, 1.0))


@dataclass(frozen=True)
class WheelchairParams:
    """Settings of :class:`WheelchairMPC`; defaults are the case study's values.

    Attributes
    ----------
    epsilon : float
        Distance of P ahead of the axle, m (0.5: the footboard).
    tau : float
        Sampling time, s.
    N : int
        Horizon (15 steps = 3 s, longer than stopping from v_max).
    v_max : float
        Speed limit of P, m/s.
    a_max : float
        Per-axis acceleration limit of P, m/s^2 (``a_max tau`` per step).
    Q, R, P : 2x2 nested tuples
        Stage weights on the position error and on the velocity, terminal weight.
    K_theta : float
        Gain of the final-heading controller, 1/s.
    w_max_heading : float
        Yaw-rate limit of the final-heading phase, rad/s.
    goal_tolerance : float
        Distance of P to its final reference that counts as arrived, m.
    yaw_tolerance : float
        Final heading tolerance, rad.
    switch_radius : float
        Waypoint switching radius, m (see the design notes).
    robot_radius : float
        Obstacle margin around P, m (the source's half-planes on P; at least
        the Douglas-Peucker tolerance of the obstacle extraction, 0.05).
    body_radius : float or None
        Radius of the chair's disc footprint about the axle centre, m (the
        simulator's :class:`crowdplan.sim.robot.WheelchairModel` ``radius``);
        the axle is kept ``body_radius + body_hard_margin`` from every obstacle
        by hard half-planes, and ``body_radius + body_margin`` by soft ones,
        all linearised through the predicted heading (design notes).
        ``None``: P only, the source's formulation.
    body_margin : float
        Desired extra clearance of the axle, m (soft: the slack of the band
        between it and the hard margin is penalised by ``soft_quadratic`` and
        ``soft_linear``); it covers the error of the predicted heading and of
        the zero-order hold of ``(v, w)``.
    axle_weight : float
        Weight of the axle's distance to its own stage reference on the path
        (per m^2, stage and terminal; ``body_radius`` set only).  P alone
        tracking the path lets the axle cut every corner (it trails P like a
        towed trailer); this keeps the body on the path the planner cleared.
        0: P only, as the source.
    body_hard_margin : float
        Extra clearance of the axle that is never given up, m
        (``<= body_margin``).  Inside it the hard plane lets the axle move
        parallel to the obstacle or away, never closer.
    soft_quadratic, soft_linear : float
        Penalty of the stage slack of the soft body planes (per m^2, per m).
    max_obstacles : int
        Half-plane slots in the QP per protected point (P, and the axle when
        ``body_radius`` is set).
    speed_polygon_sides : int
        Faces of the speed-limit polygon.
    speed_face_halfwidth : float
        Half-angle of its front face, rad.
    approach_speed : float or None
        Speed of the stage references towards the intermediate goal, m/s;
        ``None`` for the source's constant reference.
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
    """

    epsilon: float = 0.5
    tau: float = 0.2
    N: int = 15
    v_max: float = 0.55
    a_max: float = 0.2
    Q: tuple[tuple[float, float], tuple[float, float]] = _EYE2
    R: tuple[tuple[float, float], tuple[float, float]] = ((0.1, 0.0), (0.0, 0.1))
    P: tuple[tuple[float, float], tuple[float, float]] = ((10.0, 0.0), (0.0, 10.0))
    K_theta: float = 1.0
    w_max_heading: float = 0.5
    goal_tolerance: float = 0.1
    yaw_tolerance: float = 0.05
    switch_radius: float = 1.2
    robot_radius: float = 0.4
    body_radius: float | None = 0.4
    body_margin: float = 0.05
    body_hard_margin: float = 0.02
    axle_weight: float = 0.5
    soft_quadratic: float = 1e3
    soft_linear: float = 10.0
    max_obstacles: int = 20
    speed_polygon_sides: int = 8
    speed_face_halfwidth: float = math.radians(3.0)
    approach_speed: float | None = 0.55
    align_angle: float | None = math.radians(60.0)
    align_tolerance: float = math.radians(10.0)
    solver_max_iter: int = 2000
    solver_time_limit: float = 0.0
    solver_polish: bool = False
    solver_eps: float = 2e-4
    stall_steps: int | None = 5
    stall_radius: float = 0.3
    stall_window: int = 15
    stall_move: float = 0.1
    v_reverse_max: float | None = 0.0
    turn_drift: bool = True
    fallback_robot_radius: float | None = 0.1
    fallback_speed: float = 0.2
    fallback_person_speed: float | None = 0.5

    def __post_init__(self) -> None:
        positive = (
            "epsilon",
            "tau",
            "v_max",
            "a_max",
            "K_theta",
            "w_max_heading",
            "goal_tolerance",
            "yaw_tolerance",
            "switch_radius",
            "stall_radius",
            "stall_move",
            "align_tolerance",
        )
        check_params(
            self,
            positive,
            nonnegative=("body_margin", "body_hard_margin", "axle_weight"),
            positive_or_none=("approach_speed", "body_radius", "fallback_person_speed"),
        )
        if not (self.robot_radius >= 0 and self.N >= 1 and self.max_obstacles >= 0):
            raise InvalidArgument("need robot_radius >= 0, N >= 1, max_obstacles >= 0")
        fb = self.fallback_robot_radius
        if fb is not None and not (math.isfinite(fb) and 0 <= fb < self.robot_radius):
            raise InvalidArgument(
                f"WheelchairParams.fallback_robot_radius must be in [0, robot_radius) or None,"
                f" got {fb}"
            )
        if not 0 < self.fallback_speed <= self.v_max:
            raise InvalidArgument(
                f"WheelchairParams.fallback_speed must be in (0, v_max], got {self.fallback_speed}"
            )
        if self.body_hard_margin > self.body_margin:
            raise InvalidArgument("WheelchairParams.body_hard_margin must be <= body_margin")
        if self.align_angle is not None and not self.align_tolerance < self.align_angle <= math.pi:
            raise InvalidArgument(
                "WheelchairParams.align_angle must be in (align_tolerance, pi] or None"
            )
        if not (self.solver_max_iter >= 1 and self.solver_time_limit >= 0):
            raise InvalidArgument("need solver_max_iter >= 1 and solver_time_limit >= 0")
        if not (0 < self.solver_eps < 1e-2):
            raise InvalidArgument(
                f"WheelchairParams.solver_eps must be in (0, 0.01), got {self.solver_eps}"
            )
        if not self.stall_window >= 1:
            raise InvalidArgument(
                f"WheelchairParams.stall_window must be >= 1, got {self.stall_window}"
            )
        if self.stall_steps is not None and not self.stall_steps >= 1:
            raise InvalidArgument(
                f"WheelchairParams.stall_steps must be >= 1 or None, got {self.stall_steps}"
            )
        if self.speed_polygon_sides < 4:
            raise InvalidArgument("speed_polygon_sides must be >= 4")
        rev = self.v_reverse_max
        if rev is not None and not (math.isfinite(rev) and rev >= 0):
            raise InvalidArgument(
                f"WheelchairParams.v_reverse_max must be >= 0 and finite or None, got {rev}"
            )
        gap = 2 * math.pi / self.speed_polygon_sides
        if not 0 < self.speed_face_halfwidth <= gap / 2:
            raise InvalidArgument(f"speed_face_halfwidth must be in (0, {gap / 2:.4f}]")

    @property
    def du_max(self) -> float:
        """Largest per-axis change of P's velocity in one step, m/s."""
        return self.a_max * self.tau
