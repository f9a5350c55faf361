"""The RRTX replanner in (x, y, t) among predicted people: the policy around the tree.

:class:`RRTXReplanner` is called at a fixed rate (``RRTXConfig.replan_rate``, 5 Hz by
default) with the robot's pose and the latest people, and returns a
:class:`~crowdplan.planners.rrtx.path.TimedPath` to the goal. Each update prunes the past
states and slides the goal window, refreshes the people prediction (or keeps the previous
one while it still holds), moves the robot's node, grows the tree, and then applies the
policy that turns the tree's path into the returned one:

* **start snap**: a pose inside the planning margin of a wall is connected from the
  nearest free position (``start_snap``);
* **joining**: the path goes from the pose straight to the best node of its tree path
  (``join_path``, with a turning-time term: ``join_turn_rate``);
* **re-timing**: the same route driven at uniform fractions of the top speed, when that
  is cheaper (``retime_speeds``);
* **commitment**: the previous path, re-timed from the pose, is kept unless the tree's is
  cheaper by more than ``commit_margin``;
* **seeding** the top-speed straight line to the goal (``seed_straight``), the window
  fitted to the goal (``horizon_slack``, by grid A*) and the reason given when no path is
  known (:meth:`RRTXReplanner.no_path_reason`).

The replanner's clock and the people prediction in use are its own state, a
:class:`Moment` replaced at each update; the space the tree plans in is made from it
(:meth:`SpaceTimeSpace.at`), never written into. Why each rule exists and what it changed
in closed loop: ``docs/design/rrtx.md``, "Replanner policy" and "Closed loop among people".
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import GoalOccupied, InvalidArgument, PlanningError
from crowdplan.costmaps.people_cost import Pedestrians, PeopleCost
from crowdplan.costmaps.people_kernel import FWALK as _PROX_WALK_COLUMN
from crowdplan.costmaps.people_kernel import WALK as _WALK_COLUMN
from crowdplan.maps.grid import OccupancyGrid, UnknownPolicy
from crowdplan.planners.base import Problem
from crowdplan.planners.rrtx.config import ReplanConfig, RRTXConfig
from crowdplan.planners.rrtx.path import TimedPath, _path_from_states
from crowdplan.planners.rrtx.spaces import SpaceTimeSpace
from crowdplan.planners.rrtx.tree import RRTX

__all__ = ["Moment", "RRTXReplanner"]

INF = math.inf

# Travel time telescopes (a direct motion to a node arrives when the path through the
# nodes before it does), so joins tie up to rounding unless people costs differ.
_JOIN_TIE = 1e-6


def _last_least(total: NDArray[np.float64]) -> int | None:
    """The last index within ``_JOIN_TIE`` of the least finite ``total``; None if none is
    finite (the join's choice, design notes "Joining the path")."""
    best = float(np.min(total))
    if not math.isfinite(best):
        return None
    return int(np.flatnonzero(total <= best + _JOIN_TIE)[-1])


@dataclass(frozen=True)
class Moment:
    """The replanner's clock and people state: replaced whole at each update, never changed.

    ``t`` is the time of the update (s), ``t_max`` the end of its time window, ``robot_xy``
    the robot's position then, ``people`` the people prediction in use (kept from an
    earlier update while it holds: design notes, "Keeping a prediction"; None: nobody).
    """

    t: float
    t_max: float
    robot_xy: NDArray[np.float64] | None
    people: PeopleCost | None

    def space_from(self, space: SpaceTimeSpace) -> SpaceTimeSpace:
        """``space`` at this moment (:meth:`SpaceTimeSpace.at`)."""
        return space.at(t_now=self.t, t_max=self.t_max, start_xy=self.robot_xy,
                        people_cost=self.people)  # fmt: skip


class RRTXReplanner:
    """RRTX in (x, y, t) among predicted people, driven by the simulator.

    Parameters
    ----------
    grid : OccupancyGrid
        The static map.
    goal : array_like
        Goal position ``(x, y)`` (a yaw, if given, is ignored).
    robot_radius : float
        Radius of the robot's disc, m: the planning radius (for the wheelchair,
        :attr:`crowdplan.robots.RobotGeometry.planning_radius`, which the navigator
        passes); no default, as a planner cannot guess the robot it plans for.
    config : RRTXConfig
        The flat settings, kept as :attr:`cfg`. The replanner's rules read its policy part
        (:attr:`policy`, :meth:`RRTXConfig.replan_config`), the space and the people cost
        their part (:attr:`costs`, :meth:`RRTXConfig.cost_config`), and the tree is given
        :meth:`RRTXConfig.tree_config`.

    Notes
    -----
    Call :meth:`update` at ``config.replan_rate`` (5 Hz by default). Each
    call: prunes past states and slides the goal window; replaces the people
    prediction and recomputes only the edges near people (old or new),
    through the orphan machinery for rises and rewiring for falls; moves the
    robot's node (``updateRobot``); grows the tree; returns the timed path.

    Examples
    --------
    >>> import numpy as np
    >>> from crowdplan.humans import Pedestrians
    >>> grid = OccupancyGrid(np.zeros((40, 60), np.int8), 0.1)
    >>> cfg = RRTXConfig(initial_samples=300, samples_per_update=20, time_horizon=20.0)
    >>> planner = RRTXReplanner(grid, goal=(5.0, 2.0), robot_radius=0.3, config=cfg)
    >>> crowd = Pedestrians([1], [[3.0, 0.5]], [[0.0, 1.0]])
    >>> path = planner.update((1.0, 2.0, 0.0), crowd, t=0.0)
    >>> path.valid, path.positions[0].tolist(), path.positions[-1].tolist()
    (True, [1.0, 2.0], [5.0, 2.0])
    >>> bool(np.all(np.diff(path.times) > 0))
    True
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        goal: ArrayLike,
        robot_radius: float,
        config: RRTXConfig | None = None,
    ) -> None:
        self.cfg = config or RRTXConfig(space="xyt")
        self.policy = self.cfg.replan_config()
        self.costs = self.cfg.cost_config()
        self.grid = grid
        self.goal = np.asarray(goal, dtype=float).reshape(-1)[:2].copy()
        self.robot_radius = float(robot_radius)
        self.rng = np.random.default_rng(self.policy.seed)
        # The map and the cost; each update plans in this space at its own moment.
        self._static_space = SpaceTimeSpace(
            grid,
            robot_radius,
            v_max=self.costs.v_max,
            prediction_weight=self.costs.prediction_weight,
            proxemic_weight=self.costs.proxemic_weight,
            goal_xy=self.goal,
        )
        if not self._static_space.state_free(np.array([*self.goal, 0.0])):
            raise GoalOccupied(
                f"goal ({self.goal[0]:g}, {self.goal[1]:g}) is in collision for robot radius "
                f"{robot_radius:g} m on map {grid.name}"
            )
        self.tree: RRTX | None = None
        #: The replanner's clock and the people prediction in use (:class:`Moment`).
        self.moment = Moment(-INF, -INF, None, None)
        self._last_goal_t = -INF
        self._last_t = -INF
        self.updates = 0
        self._committed: NDArray[np.float64] | None = None  # states of the last path
        self._heading: float | None = None  # the chair's yaw at the last update
        #: The time window in use, s: ``config.time_horizon``, or wider from the first
        #: update on with ``config.horizon_slack``.
        self.time_horizon = self.policy.time_horizon
        # The static map's shortest path from a pose: (pose, length or None, why none).
        self._static: tuple[NDArray[np.float64], float | None, str] | None = None

    @property
    def space(self) -> SpaceTimeSpace:
        """The space at the replanner's moment, as the tree plans in it (it adds its best
        known cost); before the first update, the static one."""
        return self._static_space if self.tree is None else self.tree.space

    def _people_cost(self, people: Pedestrians | None, t: float) -> PeopleCost | None:
        if people is None or len(people) == 0:
            return None
        cfg = self.costs  # the prediction and integration settings; the default linear model
        return PeopleCost(
            people,
            t0=t,
            robot_radius=self.robot_radius,
            horizon=cfg.prediction_horizon,
            fade=cfg.prediction_fade,
            standing_max_std=cfg.standing_max_std,
            max_std=cfg.people_max_std,
            cost_dt=cfg.cost_dt,
            probability_floor=cfg.probability_floor,
            proxemic_cutoff=cfg.proxemic_cutoff,
        )

    def _add_goal_nodes(self, t: float) -> None:
        assert self.tree is not None
        step = self.policy.goal_dt
        first = max(self._last_goal_t + step, math.ceil(t / step) * step)
        for tk in np.arange(first, t + self.time_horizon + 1e-9, step):
            self.tree.insert_goal_node([self.goal[0], self.goal[1], float(tk)])
            self._last_goal_t = float(tk)

    def update(self, robot_state: ArrayLike, people: Pedestrians | None, t: float) -> TimedPath:
        """Replan from ``robot_state`` ``(x, y, theta[, v, w])`` at time ``t`` among ``people``.

        Returns the timed path from the robot's position at ``t`` to the goal.

        Parameters
        ----------
        robot_state : array_like
            ``(x, y, ...)``; only the position is used.
        people : Pedestrians or None
            The latest observations (None or empty: nobody). ``Pedestrians`` itself
            refuses NaN or infinite values; people outside the map are kept (they may
            walk in) and cost only where their prediction reaches the robot's motions.
        t : float
            The caller's clock, s; never earlier than at the previous call.

        Returns
        -------
        TimedPath
            ``valid`` False, with a path that holds the robot where it is for
            ``time_horizon`` seconds, when no path is known: the goal cannot be reached
            within ``t + time_horizon``, or the robot's pose is in collision, outside
            the map, or joined to no node of the tree by a free, admissible motion. The
            tree is kept; a later call from a usable pose reconnects
            (``stats["reconnections"]``). The cost parts are those under the people
            prediction in use, which may be a kept one (``stats["prediction_refreshed"]``,
            ``stats["prediction_age"]``; design notes, "Keeping a prediction").

        Raises
        ------
        InvalidArgument
            A non-finite ``robot_state`` position or ``t``, ``t`` earlier than at the
            previous call, or ``people`` that is not a ``Pedestrians``.
        """
        t0 = time.perf_counter()
        state = np.asarray(robot_state, dtype=float).reshape(-1)
        if state.shape[0] < 2 or not np.all(np.isfinite(state[:2])) or not math.isfinite(t):
            raise InvalidArgument(f"robot_state must start with finite (x, y), got {robot_state!r}")
        pose = np.array([state[0], state[1], float(t)])
        heading = float(state[2]) if len(state) > 2 and math.isfinite(state[2]) else None
        self._heading = heading
        if t < self._last_t:
            raise InvalidArgument(
                f"time went backwards: update at t = {t:g} s after t = {self._last_t:g} s"
            )
        if people is not None and not isinstance(people, Pedestrians):
            raise InvalidArgument(
                f"people must be a Pedestrians (or None), got {type(people).__name__}"
            )
        if self.tree is None and self.policy.horizon_slack is not None:
            self.time_horizon = _window(self.policy, self._static_path(pose[:2])[0])
        # The clock moves on; the people prediction is the one in use until it is replaced.
        old = self.moment.people
        self.moment = Moment(float(t), float(t) + self.time_horizon, pose[:2], old)
        before = _counts(self.tree)
        fresh = self._people_cost(people, t)
        refreshed = True
        if self.tree is None:
            self.moment = dataclasses.replace(self.moment, people=fresh)
            space = self.moment.space_from(self._static_space)
            self.tree = RRTX(space, None, self.cfg.tree_config(), self.rng)
            self._add_goal_nodes(t)
            self.tree.set_robot(pose)
            samples = self.policy.initial_samples
        else:
            self.tree.use_space(self.moment.space_from(self._static_space))
            self.tree.prune_before(float(t))
            if self.policy.cone_prune is not None:
                self.tree.prune_unreachable(pose, self.policy.cone_prune)
            self._add_goal_nodes(t)
            refreshed = not self.prediction_still_holds(old, fresh, t)
            if refreshed:
                self.moment = dataclasses.replace(self.moment, people=fresh)
                self.tree.use_space(self.moment.space_from(self._static_space))
                boxes = (
                    []
                    if fresh is None
                    else fresh.reach_boxes(
                        t, self.moment.t_max, self.tree.max_edge_xy, self.tree.max_edge_dt
                    )
                )
                if old is not None or fresh is not None:
                    self.tree.refresh_people_costs(boxes)
            samples = self.policy.samples_per_update
        tree = self.tree
        start, snapped = self._snap(pose)
        tree.set_robot(start)
        t_grow = time.perf_counter()
        seeded = self._seed_straight(start) if self.policy.seed_straight else 0
        tree.grow(samples)
        tree.set_robot(start)
        self.updates += 1
        self._last_t = float(t)
        stats = _diff(before, _counts(tree))
        kept = self.moment.people
        stats.update(
            seeded=seeded,
            start_snap=float(np.hypot(*(start[:2] - pose[:2]))),
            update_s=time.perf_counter() - t0,
            repair_s=t_grow - t0,
            tree_size=tree.n_alive - 1,
            radius=tree.radius(),
            prediction_refreshed=refreshed,
            prediction_age=0.0 if kept is None else float(t) - kept.t0,
            time_horizon=self.time_horizon,
        )
        states = self._states(pose, start, snapped)
        cost = None
        if states is not None and not snapped:
            states, cost = self.fastest_timing(states, stats, "new")
        # A snapped start's first leg is inside the margin by design: no comparison then.
        if states is not None and self.policy.commit_margin is not None and not snapped:
            states = self._commit(pose, states, stats, cost)
        self._committed = states
        return self._result(pose, stats, start, snapped, states)

    def _states(self, pose: NDArray, start: NDArray, snapped: bool) -> NDArray[np.float64] | None:
        """The tree's path from ``pose`` as states (None: no path, or the final leg); a
        ``snapped`` start (``start`` is not the pose) is its second state."""
        tree = self.tree
        assert tree is not None
        if tree.v_bot < 0 or np.hypot(*(pose[:2] - self.goal)) <= self.policy.goal_tolerance:
            return None
        nodes = np.array(tree.tree_path(tree.v_bot), dtype=np.int64)
        if not snapped and self.policy.join_path:
            nodes = nodes[self.join_index(pose, nodes) :]
        head = np.vstack([pose, start]) if snapped else pose[None]
        return np.vstack([head, tree.X[nodes]])

    def join_index(self, pose: NDArray, nodes: NDArray[np.int64]) -> int:
        """Where the robot joins the tree path ``nodes`` (design notes, "Joining the path"):
        the last index whose direct motion from ``pose`` plus ``lmc`` is least (within
        ``_JOIN_TIE`` s); 0 when no direct motion is possible."""
        tree = self.tree
        assert tree is not None
        total = tree._robot_edge(pose, nodes) + tree.lmc[nodes]
        total += self.turn_time(pose, tree.X[nodes])
        j = _last_least(total)
        return 0 if j is None else j

    def turn_time(self, pose: NDArray, targets: NDArray) -> NDArray[np.float64]:
        """Time to turn in place from the chair's heading (the last ``update``'s
        ``robot_state[2]``) towards each target at ``join_turn_rate``; zeros without a
        rate or a heading (design notes, "Joining the path")."""
        rate, heading = self.policy.join_turn_rate, self._heading
        if rate is None or heading is None or len(targets) == 0:
            return np.zeros(len(targets))
        d = targets[:, :2] - pose[:2]
        off = np.arctan2(d[:, 1], d[:, 0]) - heading
        return np.abs((off + math.pi) % (2.0 * math.pi) - math.pi) / rate

    def retimed_previous(self, pose: NDArray) -> NDArray[np.float64] | None:
        """The previous path from ``pose`` (design notes, "Commitment"), or None.

        Its states later than ``pose``'s time, after ``pose`` itself; if the first leg is
        then faster than ``v_max`` (the robot is late), all of them are delayed by the
        same amount, so the first leg is at top speed and the others keep their speeds.
        None when nothing of it is left.
        """
        old = self._committed
        if old is None:
            return None
        rest = old[old[:, 2] > pose[2]]
        if len(rest) == 0:
            return None
        gap = float(np.hypot(*(rest[0, :2] - pose[:2])))
        late = gap / self.policy.v_max - (rest[0, 2] - pose[2])
        if late > 0:
            rest = rest.copy()
            rest[:, 2] += late * (1.0 + 1e-9) + 1e-9  # a hair slower: admissible
        return np.vstack([pose[None], rest])

    def join_states(self, states: NDArray) -> NDArray[np.float64]:
        """``states`` (from the pose, ``states[0]``) joined from the pose straight to the
        state ``j`` that minimises the direct motion's cost plus the cost of the rest from
        ``j``, the last such state within ``_JOIN_TIE`` s (design notes, "Joining the
        path"): what :meth:`join_index` does for the tree path, for any path (the
        committed one). ``states`` itself when no direct motion is possible."""
        tree = self.tree
        assert tree is not None
        pose, rest = states[0], states[1:]
        if len(rest) < 2:
            return states
        legs = np.zeros(len(rest))
        legs[:-1] = self.space.edge_costs(rest[:-1], rest[1:])[0]
        suffix = np.cumsum(legs[::-1])[::-1]  # cost from each state to the end
        ps = np.repeat(pose[None], len(rest), 0)
        ok = self.space.edges_valid(ps, rest) & ~tree._blocked_mask(ps, rest)
        direct = np.full(len(rest), INF)
        if ok.any():
            direct[ok] = self.space.edge_costs(ps[ok], rest[ok])[0]
        j = _last_least(direct + suffix + self.turn_time(pose, rest))
        return states if j is None else np.vstack([pose[None], rest[j:]])

    def retimed_at(self, states: NDArray, fraction: float) -> NDArray[np.float64] | None:
        """The route of ``states`` driven from ``states[0]`` at ``fraction * v_max``
        throughout (design notes, "Re-timing the route"); waits in place are dropped.
        None when the route does not move."""
        P = states[:, :2]
        keep = np.concatenate([[True], np.hypot(*np.diff(P, axis=0).T) > 1e-9])
        P = P[keep]
        if len(P) < 2:
            return None
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(P, axis=0).T))])
        # A hair slower than the speed, so every leg is admissible despite rounding.
        t = states[0, 2] + along / (fraction * self.policy.v_max) * (1.0 + 1e-9)
        t[1:] += 1e-9 * np.arange(1, len(t))
        return np.column_stack([P, t])

    def fastest_timing(
        self, states: NDArray, stats: dict, name: str
    ) -> tuple[NDArray[np.float64], float | None]:
        """The cheapest of ``states`` and its route re-timed at each of ``retime_speeds``
        (exact costs under the prediction in use; ``stats[name + "_retimed"]`` says which
        fraction won, 0 for the path as it was), and its cost (None, not computed,
        without ``retime_speeds``)."""
        if not self.policy.retime_speeds:
            return states, None
        best, best_cost, won = states, self.path_cost(states), 0.0
        for f in self.policy.retime_speeds:
            cand = self.retimed_at(states, f)
            if cand is None:
                continue
            c = self.path_cost(cand)
            if c < best_cost:
                best, best_cost, won = cand, c, float(f)
        stats[f"{name}_retimed"] = won
        return best, best_cost

    def path_cost(self, states: NDArray) -> float:
        """Cost of the motion through ``states`` under the prediction in use (inf when a
        leg is not admissible, not free on the map or blocked)."""
        tree = self.tree
        assert tree is not None
        A, B = states[:-1], states[1:]
        if len(A) == 0:
            return 0.0
        if not np.all(self.space.edges_valid(A, B) & ~tree._blocked_mask(A, B)):
            return INF
        return float(self.space.edge_costs(A, B)[0].sum())

    def _commit(
        self, pose: NDArray, states: NDArray, stats: dict, new_cost: float | None = None
    ) -> NDArray[np.float64]:
        """The tree's path, or the re-timed previous one unless the tree's is cheaper by
        more than ``commit_margin`` (design notes, "Commitment"); ``new_cost`` is the
        tree path's cost when already known."""
        if new_cost is None:
            new_cost = self.path_cost(states)
        old = self.retimed_previous(pose)
        if old is not None and self.policy.join_path:
            old = self.join_states(old)
        old_cost = INF
        if old is not None:
            old, known = self.fastest_timing(old, stats, "previous")
            old_cost = self.path_cost(old) if known is None else known
        stats.update(committed=False, new_cost=new_cost, previous_cost=old_cost)
        if old is not None and math.isfinite(old_cost):
            assert self.policy.commit_margin is not None
            if not new_cost < old_cost - self.policy.commit_margin:
                stats["committed"] = True
                return old
        return states

    def _seed_straight(self, start: NDArray) -> int:
        """Insert the top-speed straight line from ``start`` to the goal as a chain of states
        (design notes, "Seeding the lower face"); returns how many were inserted."""
        tree, sp, cfg = self.tree, self.space, self.policy
        assert tree is not None
        d = float(np.hypot(*(self.goal - start[:2])))
        if d <= cfg.goal_tolerance or start[2] + d / cfg.v_max > sp.t_max:
            return 0
        if tree.n_alive >= tree.cfg.max_nodes + 1:
            return 0
        if not sp.checker.segments_free(start[None, :2], self.goal[None, :2])[0]:
            return 0
        r = tree.radius()
        spacing = 0.7 * r / math.sqrt(2.0)  # key length of a top-speed hop of this length
        k = max(math.ceil(d / spacing), 1)
        room = tree.cfg.max_nodes + 1 - tree.n_alive
        inserted = 0
        for j in range(k - 1, 0, -1):  # from the goal end: each state finds the next one
            if inserted >= room:
                break
            f = j / k
            # A hair slower than v_max, so every hop is admissible despite rounding.
            x = np.array([*(start[:2] + f * (self.goal - start[:2])), 0.0])
            x[2] = start[2] + f * d / cfg.v_max * (1.0 + 1e-9) + 1e-9
            v = tree.extend(x, r)
            if v >= 0:
                tree.rewire_neighbors(v, r)
                tree.verify_queue(v)
                tree.reduce_inconsistency()
                inserted += 1
        tree.set_robot(start)
        return inserted

    def _snap(self, pose: NDArray) -> tuple[NDArray[np.float64], bool]:
        """The state to plan from and whether it was snapped: ``pose`` if free, else the
        nearest free position within ``start_snap`` at ``t + distance / v_max`` (design
        notes, "A pose near a wall")."""
        sp, reach = self.space, self.policy.start_snap
        if reach <= 0 or sp.state_free(pose):
            return pose, False
        if not self.grid.is_free(pose[None, :2], 0.0, sp.unknown)[0]:
            return pose, False  # in the wall itself: not valid (documented)
        step = self.grid.resolution
        k = math.ceil(reach / step)
        offs = np.arange(-k, k + 1) * step
        ox, oy = np.meshgrid(offs, offs)
        cand = np.column_stack([ox.ravel(), oy.ravel()])
        d = np.hypot(cand[:, 0], cand[:, 1])
        keep = (d > 0) & (d <= reach + 1e-12)
        cand, d = pose[:2] + cand[keep], d[keep]
        free = sp.checker.poses_free(cand)
        if not free.any():
            return pose, False
        j = int(np.flatnonzero(free)[np.argmin(d[free])])
        return np.array([cand[j, 0], cand[j, 1], pose[2] + d[j] / self.policy.v_max]), True

    def prediction_still_holds(
        self, kept: PeopleCost | None, fresh: PeopleCost | None, t: float
    ) -> bool:
        """Whether the kept people prediction may stand in for the fresh one at ``t``.

        The rule (design notes, "Keeping a prediction"): the same people (ids, radii,
        walking or standing), ``t - kept.t0 <= prediction_max_age``, and every person's
        predicted mean, at every time from ``t`` to the end of the kept horizon, within
        ``prediction_tolerance`` of the fresh prediction's (:meth:`PeopleCost.mean_deviation`,
        exact). A tolerance of 0 refreshes at every call.
        """
        cfg = self.policy
        if kept is None or fresh is None:
            return kept is None and fresh is None
        if cfg.prediction_tolerance <= 0 or t - kept.t0 > cfg.prediction_max_age + 1e-9:
            return False
        a, b = kept.people, fresh.people
        if len(a) != len(b) or set(a.ids.tolist()) != set(b.ids.tolist()):
            return False
        order = np.argsort(a.ids)
        other = np.argsort(b.ids)
        ka, kb = kept._kernel_people[order], fresh._kernel_people[other]
        flags = [_WALK_COLUMN, _PROX_WALK_COLUMN]
        if not np.array_equal(ka[:, flags], kb[:, flags]):
            return False
        if not np.array_equal(a.radii[order], b.radii[other]):
            return False
        deviation = kept.mean_deviation(fresh, t, kept.t0 + kept.horizon)
        return bool(np.all(deviation <= cfg.prediction_tolerance))

    def _result(
        self, pose: NDArray, stats: dict, start: NDArray, snapped: bool, states: NDArray | None
    ) -> TimedPath:
        space = self._report_space()
        if states is not None:
            if self.tree is not None and self.tree.v_bot >= 0:
                stats["tree_cost"] = float(self.tree.lmc[self.tree.v_bot])
            return _path_from_states(space, states, True, stats)
        return self._path(pose, stats, start, snapped, space)

    def _report_space(self) -> SpaceTimeSpace:
        """The space of this moment with a people cost that integrates at the report's fine
        step, without truncation (a returned path's parts are computed from it, later)."""
        planning = self.moment.people
        if planning is None:
            return self.space.at()
        fine = dataclasses.replace(planning, cost_dt=self.costs.report_dt, probability_floor=0.0)
        return self.space.at(people_cost=fine)

    def no_path_reason(self, pose: ArrayLike) -> str:
        """Why no path from ``pose`` (x, y[, ...]) may be known, for the user: the static map
        is checked by grid A* (shortest path, the same robot radius; once per pose within
        a metre): no path there at all, or one longer than the window's reach
        (``v_max * time_horizon``), which no update can get round; else the people or
        the tree's size are the cause.

        Examples
        --------
        >>> grid = OccupancyGrid(np.zeros((10, 200), np.int8), 0.1)   # 20 m x 1 m
        >>> cfg = RRTXConfig(space="xyt", v_max=0.5, time_horizon=20.0)
        >>> RRTXReplanner(grid, (19.5, 0.5), 0.3, cfg).no_path_reason([0.5, 0.5])[:60]
        'the shortest path to the goal on the static map is 19.0 m, b'
        """
        xy = np.asarray(pose, dtype=float).reshape(-1)[:2]
        length, why = self._static_path(xy)
        if length is None:
            return f"no path to the goal on the static map: {why}"
        cfg, window = self.policy, self.time_horizon
        reach = cfg.v_max * window
        if length > reach:
            return (
                f"the shortest path to the goal on the static map is {length:.1f} m, beyond the "
                f"horizon's reach of {reach:.1f} m ({window:g} s at {cfg.v_max:g} m/s):"
                f" raise time_horizon (or set horizon_slack)"
            )
        return (
            f"no path within the {window:g} s horizon yet (the static map's shortest "
            f"path is {length:.1f} m of the {reach:.1f} m reach): the people's cost or too few "
            f"samples"
        )

    def _static_path(self, xy: NDArray) -> tuple[float | None, str]:
        """The static map's shortest path length from ``xy`` to the goal, or None and why
        there is none (grid A*; kept for poses within a metre)."""
        cached = self._static
        if cached is not None and float(np.hypot(*(cached[0] - xy))) <= 1.0:
            return cached[1], cached[2]
        length, why = _static_length(self.grid, xy, self.goal, self.robot_radius,
                                     self.space.unknown)  # fmt: skip
        self._static = (xy.copy(), length, why)
        return length, why

    def _path(
        self, pose: NDArray, stats: dict, start: NDArray, snapped: bool, space: SpaceTimeSpace
    ) -> TimedPath:
        tree = self.tree
        assert tree is not None
        if np.hypot(*(pose[:2] - self.goal)) <= self.policy.goal_tolerance:
            dt = max(float(np.hypot(*(pose[:2] - self.goal))) / self.policy.v_max, 1e-3)
            states = np.array([pose, [*self.goal, pose[2] + dt]])
            return _path_from_states(space, states, True, stats)
        if tree.v_bot < 0:
            stats["reason"] = self.no_path_reason(pose)
            hold = np.array([pose, [pose[0], pose[1], pose[2] + self.time_horizon]])
            return _path_from_states(space, hold, False, stats)
        nodes = tree.tree_path(tree.v_bot)
        head = np.vstack([pose, start]) if snapped else pose[None]
        states = np.vstack([head, tree.X[nodes]])
        stats["tree_cost"] = float(tree.lmc[tree.v_bot])
        return _path_from_states(space, states, True, stats)


def _static_length(
    grid: OccupancyGrid, start: NDArray, goal: NDArray, robot_radius: float, unknown: UnknownPolicy
) -> tuple[float | None, str]:
    """Length of grid A*'s path from ``start`` to ``goal``, or None and why there is none."""
    from crowdplan.planners.astar import AStar

    problem = Problem(grid, tuple(start[:2]), tuple(goal[:2]), robot_radius=robot_radius,
                      unknown=unknown)  # fmt: skip
    try:
        return AStar().plan(problem).length, ""
    except PlanningError as exc:
        return None, str(exc)


def _window(cfg: ReplanConfig, length: float | None) -> float:
    """The time window for a static shortest path of ``length`` m (None: no path)."""
    if cfg.horizon_slack is None or length is None:
        return cfg.time_horizon
    return max(cfg.time_horizon, cfg.horizon_slack * length / cfg.v_max)


def _counts(tree: RRTX | None) -> dict[str, int]:
    if tree is None:
        return {}
    return dict(vars(tree.counters))


def _diff(before: dict[str, int], after: dict[str, int]) -> dict[str, Any]:
    out: dict[str, Any] = {k: v - before.get(k, 0) for k, v in after.items()}
    out["nodes_repaired"] = sum(
        out.get(k, 0) for k in ("popped", "orphaned", "recomputed", "repaired")
    )
    return out
