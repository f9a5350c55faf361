"""The settings of RRTX: one flat, user-facing :class:`RRTXConfig`, and a small config per role.

Users, ``make_planner("rrtx", **fields)``, the navigator's closed-loop rules and experiment
files all name :class:`RRTXConfig`'s fields, and it validates them. Each part of RRTX reads
only the fields of its role, from a small frozen config that :class:`RRTXConfig` builds:

=======================  ==============================================================
:class:`TreeConfig`      the tree (:class:`~crowdplan.planners.rrtx.tree.RRTX`): consistency,
                         repair, growth, cone sampling (:meth:`RRTXConfig.tree_config`)
:class:`CostConfig`      the space-time cost: plan speed, weights, how people are predicted
                         and integrated (:meth:`RRTXConfig.cost_config`)
:class:`ReplanConfig`    the replanner's policy: window, samples per update, prediction
                         keeping, start snap, join, re-timing, commitment, seeding, pruning
                         (:meth:`RRTXConfig.replan_config`)
=======================  ==============================================================

``space`` belongs to the one-shot planner alone. A small config takes the field names of
:class:`RRTXConfig` and is validated by its rules (the same messages).

Examples
--------
>>> cfg = RRTXConfig(delta=0.8, v_max=0.5, commit_margin=1.0)
>>> cfg.tree_config().delta, cfg.cost_config().v_max, cfg.replan_config().commit_margin
(0.8, 0.5, 1.0)
>>> TreeConfig(**{**vars(cfg.tree_config()), "delta": -1.0})
Traceback (most recent call last):
...
crowdplan.core.InvalidArgument: RRTXConfig.delta must be > 0, got -1.0
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal, TypeVar

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import fraction, integer, nonnegative, one_of, positive, real, validate

__all__ = ["CostConfig", "RRTXConfig", "ReplanConfig", "TreeConfig"]


@dataclass(frozen=True)
class RRTXConfig:
    """Parameters of RRTX and of its replanner, in one flat set.

    Each field belongs to the tree, the cost or the replanner's policy (``space`` to the
    one-shot planner); :meth:`tree_config`, :meth:`cost_config` and :meth:`replan_config`
    give each role its part.

    Parameters
    ----------
    epsilon : float
        Consistency threshold (cost units: m in the plane, s in space-time).
    orphan_threshold : float or None
        Parent-edge rise that orphans a node (None: ``epsilon``).
    recompute_fraction : float or None
        A repair batch that leaves at least this fraction of the live nodes orphaned or
        queued is finished by one shortest-path computation over the whole graph instead
        of ``propagateDescendants`` and ``reduceInconsistency`` (design notes, "Widespread
        changes"); None: always repaired node by node.
    lazy_refresh : bool
        With ``recompute_fraction`` set, a refresh of the people prediction that takes at
        least that fraction of the edges stores their travel times (lower bounds) instead
        of their costs and finishes with a search that costs only the edges that could be
        a node's best (design notes, "Lazy refresh"; :mod:`crowdplan.planners.rrtx.lazy`).
        False: every edge taken is costed.
    delta : float
        Saturation (steer) distance and largest ball radius, key units (m).
    gamma : float or None
        Ball constant; None: ``1.1 (2 (1 + 1/d))^(1/d) (mu / zeta_d)^(1/d)``.
    max_nodes : int
        No more samples are added beyond this many live nodes.
    v_max : float
        Top speed, m/s (space-time).
    time_horizon : float
        Time window of space-time planning, s: the goal must be reached by ``t + time_horizon``
        (at least; see ``horizon_slack``).
    horizon_slack : float or None
        :class:`RRTXReplanner` (and the one-shot ``"xyt"`` plan) widens the window at the
        first update to ``horizon_slack * L / v_max`` when that is longer, ``L`` the static
        map's shortest path from the robot to the goal (grid A*); None (default): the
        window is ``time_horizon``. See "Window fitted to the goal" in the design notes.
    goal_dt : float
        Spacing of the goal nodes in time, s.
    prediction_horizon : float
        People are predicted this far; later times use the last prediction, s.
    prediction_fade : float
        Past the prediction horizon the people terms fade linearly to 0 over this many
        seconds (``0``: cut at the horizon; ``inf``: the frozen last prediction weighs
        for ever). See "People beyond the prediction horizon" in the design notes.
    prediction_tolerance, prediction_max_age : float
        The replanner keeps its previous people prediction (and so recomputes no edge)
        while every person's mean stays within ``prediction_tolerance`` m of a fresh
        prediction's and the kept one is at most ``prediction_max_age`` s old; ``0``
        tolerance refreshes at every call. See "Keeping a prediction" in the design notes.
    standing_max_std : float
        Cap on a standing person's predicted standard deviation, m (``inf``: the model's,
        which grows without bound). See "Standing people" in the design notes.
    people_max_std : float
        Cap on every person's predicted standard deviation per axis, m (``inf``: the
        model's). See "People beyond the prediction horizon" in the design notes.
    commit_margin : float or None
        Commitment of the replanner (design notes, "Commitment"): the previous path,
        re-timed from the robot's pose and costed under the current prediction, is kept
        unless the tree's path is cheaper by more than this many seconds. ``None``
        (default): every update returns the tree's path.
    join_path : bool
        The returned path goes from the robot's pose straight to the node of its tree path
        that minimises the cost of that motion plus the node's ``lmc`` (design notes,
        "Joining the path"); False (default): to ``v_bot``.
    cost_dt : float
        Integration step of the people costs along an edge while planning, s.
    report_dt : float
        Integration step of the returned path's cost parts, s (finer, and with no
        probability floor, so the reported parts are the model's integrals).
    prediction_weight, proxemic_weight : float
        Weights (s per s) of the collision-probability and proxemic integrals.
    probability_floor, proxemic_cutoff : float
        Truncations of :class:`~crowdplan.planners.rrtx.spaces.PeopleCost`.
    initial_samples, samples_per_update : int
        Samples drawn by the first and by each later :meth:`RRTXReplanner.update`.
    replan_rate : float
        Rate at which the simulator is expected to call ``update``, Hz (documentation
        and default of the simulator's wiring; the planner itself is driven by calls).
    reach_tolerance : float
        Distance (m) at which the robot counts as having reached its target node.
    goal_tolerance : float
        Within this distance (m) of the goal the replanner returns the last leg only.
    start_snap : float
        A pose that is not free for the planning radius but lies within this distance (m)
        of a free position (and whose own cell is free) is connected from the nearest such
        position; the returned path starts at the pose (design notes, "A pose near a
        wall"). ``0`` disables it.
    seed_straight : bool
        Off by default. Each replanner update inserts the top-speed straight line from the
        robot to the goal, when it is free on the map, as a chain of states (design notes,
        "Seeding the lower face").
    join_turn_rate : float or None
        With ``join_path``, each candidate of the join also pays the time to turn the chair
        in place from its heading to the direction of the direct motion at this rate (rad/s;
        design notes, "Joining the path"); None (default): no heading term.
    retime_speeds : tuple of float
        Fractions of ``v_max``: the replanner also offers the tree's path and the committed
        one driven along the same route at each of these uniform speeds from the pose, and
        returns the cheapest under the prediction (design notes, "Re-timing the route");
        ``()`` (default): as they are.
    cone_bias : float
        Fraction of the samples drawn on the lower face of the robot's reachable cone in
        (x, y, t) instead of from the space's sampler (design notes, "Sampling the robot's
        cone"); ``0`` (default): none, and the generator's stream is the former one.
    cone_slack : float
        A cone sample at distance ``d`` from the robot gets the time
        ``t_robot + d / v_max (1 + cone_slack u)``, ``u`` uniform in [0, 1).
    cone_prune : float or None
        Each replanner update deletes the nodes the robot can no longer reach, by more
        than this many metres at ``v_max`` (design notes, "Sampling the robot's cone");
        None (default): kept until their time passes.
    space : {"xy", "xyt"}
        State space of the one-shot :meth:`RRTXPlanner.plan`.
    seed : int
        Seed of the replanner's generator (``plan`` uses ``problem.seed``).
    """

    epsilon: float = nonnegative(0.05)
    orphan_threshold: float | None = nonnegative(None, none=True, finite=False)
    recompute_fraction: float | None = fraction(None, none=True)
    lazy_refresh: bool = True
    delta: float = positive(1.5)
    gamma: float | None = positive(None, none=True, finite=False)
    max_nodes: int = integer(3000, ge=0)
    v_max: float = positive(0.55)
    time_horizon: float = positive(60.0)
    horizon_slack: float | None = real(None, ge=1.0, none=True)
    goal_dt: float = positive(1.0)
    prediction_horizon: float = positive(5.0)
    prediction_fade: float = nonnegative(1.0, finite=False, note="inf: no fade")
    prediction_tolerance: float = nonnegative(0.1)
    prediction_max_age: float = positive(0.6)
    standing_max_std: float = positive(math.inf, finite=False, note="inf: uncapped")
    people_max_std: float = positive(math.inf, finite=False, note="inf: uncapped")
    commit_margin: float | None = nonnegative(None, none=True, unit="s")
    join_path: bool = False
    cost_dt: float = positive(0.2)
    report_dt: float = positive(0.01)
    prediction_weight: float = nonnegative(10.0)
    proxemic_weight: float = nonnegative(1.0)
    probability_floor: float = 1e-4
    proxemic_cutoff: float = 1e-3
    initial_samples: int = integer(1500, ge=0)
    samples_per_update: int = integer(100, ge=0)
    replan_rate: float = positive(5.0)
    reach_tolerance: float = positive(0.15)
    goal_tolerance: float = positive(0.2)
    start_snap: float = nonnegative(0.3)
    seed_straight: bool = False
    join_turn_rate: float | None = positive(None, none=True, unit="rad/s")
    retime_speeds: tuple[float, ...] = ()
    cone_bias: float = fraction(0.0)
    cone_slack: float = nonnegative(0.3)
    cone_prune: float | None = nonnegative(None, none=True, unit="m")
    space: Literal["xy", "xyt"] = one_of("xy", "xyt", default="xy")
    seed: int = 0

    def __post_init__(self) -> None:
        validate(self)
        _check_retime_speeds(self)

    def tree_config(self) -> TreeConfig:
        """The fields the tree reads."""
        return _part(TreeConfig, self)

    def cost_config(self) -> CostConfig:
        """The fields of the space-time cost and of the people prediction."""
        return _part(CostConfig, self)

    def replan_config(self) -> ReplanConfig:
        """The fields of the replanner's policy."""
        return _part(ReplanConfig, self)


@dataclass(frozen=True)
class _Part:
    """A role's part of :class:`RRTXConfig`: the same field names, meaning and rules."""

    def __post_init__(self) -> None:
        # One set of rules and messages: those of the flat config with these fields.
        validate(self, like=RRTXConfig)


@dataclass(frozen=True)
class TreeConfig(_Part):
    """What the RRTX tree reads (:class:`RRTXConfig` has each field's meaning).

    ``epsilon``, ``orphan_threshold``, ``recompute_fraction`` and ``lazy_refresh`` rule the
    repair; ``delta``, ``gamma`` and ``max_nodes`` the growth; ``reach_tolerance`` when the
    robot has reached its target node; ``cone_bias`` and ``cone_slack`` the samples on the
    robot's cone (at the space's ``v_max``).
    """

    epsilon: float
    orphan_threshold: float | None
    recompute_fraction: float | None
    lazy_refresh: bool
    delta: float
    gamma: float | None
    max_nodes: int
    reach_tolerance: float
    cone_bias: float
    cone_slack: float


@dataclass(frozen=True)
class CostConfig(_Part):
    """The space-time cost (:class:`RRTXConfig` has each field's meaning).

    ``v_max``, ``prediction_weight`` and ``proxemic_weight`` make the
    :class:`~crowdplan.planners.rrtx.spaces.SpaceTimeSpace`; the others the
    :class:`~crowdplan.costmaps.people_cost.PeopleCost` of each prediction
    (built by the replanner, with the default linear model), ``report_dt`` the
    finer one a returned path's parts are integrated with.
    """

    v_max: float
    prediction_weight: float
    proxemic_weight: float
    prediction_horizon: float
    prediction_fade: float
    standing_max_std: float
    people_max_std: float
    cost_dt: float
    report_dt: float
    probability_floor: float
    proxemic_cutoff: float


@dataclass(frozen=True)
class ReplanConfig(_Part):
    """The replanner's policy (:class:`RRTXConfig` has each field's meaning).

    The window (``time_horizon``, ``horizon_slack``, ``goal_dt``), the samples per update
    (``initial_samples``, ``samples_per_update``, at ``replan_rate``), keeping a prediction
    (``prediction_tolerance``, ``prediction_max_age``), the start snap, joining, re-timing,
    commitment, seeding and cone pruning, the goal's tolerance, the generator's ``seed``,
    and ``v_max``, the plan speed those rules time the path with.
    """

    v_max: float
    time_horizon: float
    horizon_slack: float | None
    goal_dt: float
    initial_samples: int
    samples_per_update: int
    replan_rate: float
    prediction_tolerance: float
    prediction_max_age: float
    goal_tolerance: float
    start_snap: float
    commit_margin: float | None
    join_path: bool
    join_turn_rate: float | None
    retime_speeds: tuple[float, ...]
    seed_straight: bool
    cone_prune: float | None
    seed: int

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_retime_speeds(self)


_P = TypeVar("_P", bound=_Part)


def _check_retime_speeds(cfg: RRTXConfig | ReplanConfig) -> None:
    """``retime_speeds``: a tuple of fractions in (0, 1] (a list from a file is stored as one)."""
    speeds = cfg.retime_speeds
    if isinstance(speeds, list):  # from a TOML or JSON file: stored as a tuple
        speeds = tuple(speeds)
        object.__setattr__(cfg, "retime_speeds", speeds)
    if not isinstance(speeds, tuple) or not all(
        isinstance(f, int | float) and 0 < f <= 1 for f in speeds
    ):
        raise InvalidArgument(
            f"RRTXConfig.retime_speeds must be a tuple of fractions in (0, 1], got {speeds!r}"
        )


def _part(kind: type[_P], cfg: RRTXConfig) -> _P:
    return kind(**{f.name: getattr(cfg, f.name) for f in dataclasses.fields(kind)})
