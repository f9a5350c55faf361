"""The navigator's settings, and which of them each loop reads.

One flat :class:`NavigatorConfig` serves both loops, so that the simulator's
config, the CLI and experiment files (a ``[navigator]`` table) can build it
before the planner is chosen. Some fields only one loop can read: the replan
triggers, the planner's cost weights and budgets belong to the planner loop
(:data:`PLANNER_FIELDS`), the update rate and the invalid-path hold to the
replanner loop (:data:`REPLANNER_FIELDS`). A :class:`~crowdplan.navigation.Navigator`
refuses a config that sets a field of the other loop to anything but its
default (:meth:`NavigatorConfig.check_loop`): such a setting would otherwise be
silently ignored.

Examples
--------
>>> NavigatorConfig(proxemic_weight=2.0).check_loop("replanner", "rrtx")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
crowdplan.core.InvalidArgument: NavigatorConfig.proxemic_weight = 2.0 applies only to a planner, ...
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import integer, nonnegative, one_of, positive, validate
from crowdplan.maps.grid import UnknownPolicy

__all__ = ["PLANNER_FIELDS", "REPLANNER_FIELDS", "Loop", "NavigatorConfig", "ObstacleModel"]

#: The two ways a navigator drives its planner.
Loop = Literal["planner", "replanner"]
#: How scans become convex obstacles (:attr:`NavigatorConfig.obstacle_model`).
ObstacleModel = Literal["segments", "clusters"]

#: Fields only the planner loop reads (replan triggers, the planner's problem and cost).
PLANNER_FIELDS = frozenset(
    {
        "replan_period",
        "replan_when_blocked",
        "blocked_lookahead",
        "replan_people_cost",
        "people_cost_change",
        "proxemic_weight",
        "crowd_weight",
        "min_replan_interval",
        "obstacle_memory",
        "known_tolerance",
        "start_snap",
        "unknown",
        "planner_time_limit",
        "planner_max_iterations",
        "people_as_obstacles",
        "people_inflation",
    }
)
#: Fields only the replanner loop reads (its rate, the invalid-path hold, timed tracking).
REPLANNER_FIELDS = frozenset({"replan_rate", "invalid_hold", "timed_tracking"})


@dataclass(frozen=True)
class NavigatorConfig:
    """How the navigator plans and when it replans.

    Fields marked *planner* apply only to a planner (:data:`PLANNER_FIELDS`),
    *replanner* only to a replanner (:data:`REPLANNER_FIELDS`); the others to
    both. The loops and their triggers: :mod:`crowdplan.navigation`.

    The radius the planner inflates the map by is the robot's, not the
    navigator's: :class:`~crowdplan.robots.RobotGeometry` (``Navigator(...,
    geometry=...)``, ``SimConfig.geometry``).

    Parameters
    ----------
    waypoint_spacing : float
        Distance between the intermediate goals handed to the tracker, m (a
        replanner's path only with ``timed_tracking=False``).
    replan_period : float or None
        *Planner.* Replan every this many seconds; None never replans on a timer.
    replan_when_blocked : bool
        *Planner.* Replan when unmapped obstacles block the path ahead.
    blocked_lookahead : float
        *Planner.* How far ahead along the path the blocked test looks, m.
    replan_people_cost : bool
        *Planner.* Replan when the people's cost along the path grows by
        ``people_cost_change``.
    people_cost_change : float
        *Planner.* Threshold of the ``"people_cost"`` trigger (cost per metre).
    proxemic_weight : float
        *Planner.* Metres of path worth one metre driven through a tracked
        person's full personal-space cost (the proxemic layer); 0 leaves it out.
    crowd_weight : float
        *Planner.* Metres of detour worth avoiding one expected person met, for the
        cameras' crowd-density layer, converted at the navigator's planning radius
        and map resolution (:func:`crowdplan.costmaps.crowd_layer.crowd_layer`: the
        unit of ``crowdplan plan --crowd-weight``); 0 leaves it out.
    min_replan_interval : float
        *Planner.* Least time between two replans (except the first plan), s.
    obstacle_memory : float
        *Planner.* How long an unmapped scan point is remembered, s.
    known_tolerance : float
        *Planner.* Scan points within this distance of a mapped obstacle cell
        centre are the map's own walls, m.
    people_margin : float
        Scan points within a tracked person's radius plus this are that
        person, not an obstacle, m; a tracker with ``set_people`` (the
        wheelchair MPC's fallback QP) gets the people's discs grown by it.
    start_snap : float
        *Planner.* Farthest a start inside the inflated obstacles is moved to
        free space, m.
    unknown : {"occupied", "free"}
        *Planner.* Unknown-cell policy of planning.
    planner_time_limit : float or None
        *Planner.* Budget of each planning call, s.
    seed : int
        Seed handed to the planner (sampling planners) or the replanner's factory.
    obstacle_model : {"segments", "clusters"}
        How scans become convex obstacles, both by
        :func:`crowdplan.tracking.obstacles.extract_obstacles`: ``"segments"``
        (default; per scan, each cluster split into its Douglas-Peucker
        segments, each segment an obstacle) or ``"clusters"`` (one convex
        hull per cluster of all scans, the source's literal reading, which
        covers free space when a cluster is concave, e.g. the two walls of a
        corner).
    planner_max_iterations : int or None
        *Planner.* Iteration (sample) cap of each planning call
        (``Problem.max_iterations``); a cap rather than a time limit makes
        sampling planners' closed-loop runs independent of the machine's load.
    people_as_obstacles : bool
        *Planner.* Mark each tracked person's disc, grown by
        ``people_inflation``, occupied in the planning grid.
    people_inflation : float
        *Planner.* Margin added to each person's radius when people are
        obstacles, m.
    replan_rate : float or None
        *Replanner.* Rate of the replanner's ``update`` calls, Hz (None: the
        replanner's own, else 5 Hz).
    invalid_hold : float
        *Replanner.* How long the previous path is kept after the replanner's
        path turned invalid before the chair brakes to a hold point, s.
    final_approach : float
        Distance to the goal within which a replanner is no longer called and
        the tracker gets the straight leg to the goal, and a planner no longer
        replans (the tracker finishes the current path), m.
    timed_tracking : bool
        *Replanner.* Hand the replanner's path to the tracker with its times
        (default); False gives its positions only, as corner-keeping waypoints
        ``waypoint_spacing`` apart (repeated positions, i.e. waits, merged),
        followed geometrically.
    """

    waypoint_spacing: float = positive(1.0)
    replan_period: float | None = positive(None, none=True, finite=False, unit="s")
    replan_when_blocked: bool = True
    blocked_lookahead: float = positive(6.0)
    replan_people_cost: bool = False
    people_cost_change: float = nonnegative(0.2)
    proxemic_weight: float = nonnegative(0.0)
    crowd_weight: float = nonnegative(0.0)
    min_replan_interval: float = nonnegative(1.0)
    obstacle_memory: float = positive(3.0)
    known_tolerance: float = nonnegative(0.15)
    people_margin: float = nonnegative(0.2)
    start_snap: float = nonnegative(1.0)
    unknown: UnknownPolicy = "occupied"
    planner_time_limit: float | None = None
    seed: int = 0
    obstacle_model: ObstacleModel = one_of(ObstacleModel, default="segments")
    planner_max_iterations: int | None = integer(None, ge=1, none=True)
    people_as_obstacles: bool = False
    people_inflation: float = nonnegative(0.2)
    replan_rate: float | None = positive(None, none=True, unit="Hz")
    invalid_hold: float = nonnegative(1.0)
    final_approach: float = nonnegative(0.4)
    timed_tracking: bool = True

    def __post_init__(self) -> None:
        validate(self)
        if self.replan_people_cost and self.proxemic_weight == 0 and self.crowd_weight == 0:
            raise InvalidArgument(
                "replan_people_cost needs proxemic_weight or crowd_weight > 0: "
                "otherwise replanning cannot change the path"
            )

    def inapplicable(self, loop: Loop) -> dict[str, Any]:
        """The fields set to a non-default value that ``loop`` cannot read, with their values.

        Examples
        --------
        >>> NavigatorConfig(replan_period=2.0, replan_rate=10.0).inapplicable("planner")
        {'replan_rate': 10.0}
        """
        if loop not in ("planner", "replanner"):
            raise InvalidArgument(f"loop must be 'planner' or 'replanner', got {loop!r}")
        other = REPLANNER_FIELDS if loop == "planner" else PLANNER_FIELDS
        return {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.name in other and getattr(self, f.name) != f.default
        }

    def check_loop(self, loop: Loop, planner: str = "") -> None:
        """Raise :class:`~crowdplan.core.InvalidArgument` naming every field ``loop`` cannot read.

        ``planner`` names the planner or replanner in the message.
        """
        bad = self.inapplicable(loop)
        if not bad:
            return
        defaults = {f.name: f.default for f in dataclasses.fields(self)}
        which = f"the {loop} {planner!r}" if planner else f"a {loop}"
        owner = "a replanner" if loop == "planner" else "a planner"
        if len(bad) == 1:
            ((name, value),) = bad.items()
            raise InvalidArgument(
                f"NavigatorConfig.{name} = {value!r} applies only to {owner}, not to {which}: "
                f"leave it at its default {defaults[name]!r}"
            )
        listed = ", ".join(f"{name} = {value!r}" for name, value in bad.items())
        raise InvalidArgument(
            f"NavigatorConfig fields {listed} apply only to {owner}, not to {which}: "
            "leave them at their defaults"
        )
