"""How the RRTX tree follows changes: disc obstacles, edge-cost changes, people refreshes.

RRTX keeps its shortest-path tree when the graph changes, and this module holds that
part of :class:`~crowdplan.planners.rrtx.tree.RRTX` (a mixin over the tree's arrays,
neighbour sets and queue):

* **Obstacles** (discs in the plane): :meth:`TreeRepair.add_obstacle`,
  :meth:`~TreeRepair.remove_obstacle` and :meth:`~TreeRepair.move_obstacles`, which
  repairs only the net change of the blocked edges (removals first, then additions, as
  Otte's main loop orders them). Blocked edges are kept at an infinite cost, so removing
  the obstacle restores them.
* **Cost changes** (the paper's general case): :meth:`~TreeRepair.change_edge_costs` and
  :meth:`~TreeRepair.refresh_people_costs`. A fall is handled like an obstacle removal; a
  rise of a parent edge orphans the node when it makes its ``lmc`` an underestimate by
  more than ``orphan_threshold`` (a hysteresis); a rise elsewhere needs nothing.
* **Searches**: a batch that would queue or orphan at least ``recompute_fraction`` of the
  live nodes is finished by one compiled shortest-path search from the root instead of
  the node-by-node repair (:meth:`~TreeRepair.recompute`), or, on a tree that is exact,
  by a search over the changed part only (:meth:`~TreeRepair.repair`). A lazy refresh
  stores lower bounds and lets the search cost only what it needs
  (:mod:`crowdplan.planners.rrtx.lazy`).

Every batch ends with ``propagateDescendants``, ``verifyQueue(v_bot)`` and
``reduceInconsistency`` (:meth:`~TreeRepair._finish_batch`), or with a search. The rules,
their thresholds and the measurements behind them: ``docs/design/rrtx.md``, "Widespread
changes" and "Lazy refresh".

Examples
--------
A disc across the straight line to the goal: the tree goes round it, and back once it is
removed (the edges it blocked were kept).

>>> import numpy as np
>>> from crowdplan.maps.grid import OccupancyGrid
>>> from crowdplan.planners.rrtx import RRTX, PlaneSpace, RRTXConfig
>>> space = PlaneSpace(OccupancyGrid(np.zeros((20, 40), np.int8), 0.1), robot_radius=0.1)
>>> tree = RRTX(space, [3.5, 1.0], RRTXConfig(delta=0.5, epsilon=0.0), np.random.default_rng(1))
>>> tree.grow(400); tree.set_robot([0.5, 1.0]); free = float(tree.g[tree.v_bot])
>>> oid = tree.add_obstacle([2.0, 1.0], 0.4)
>>> tree.set_robot([0.5, 1.0]); path = tree.X[tree.tree_path(tree.v_bot)]
>>> bool(tree.g[tree.v_bot] > free), bool(np.hypot(*(path - [2.0, 1.0]).T).min() > 0.5)
(True, True)
>>> tree.remove_obstacle(oid); tree.set_robot([0.5, 1.0]); float(tree.g[tree.v_bot]) == free
True
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.planners.rrtx.graph import ROOT, segments_hit, subtree_mask
from crowdplan.planners.rrtx.index import points_in_boxes
from crowdplan.planners.rrtx.lazy import lazy_shortest_paths

__all__ = ["Disc", "TreeRepair"]

INF = math.inf
Disc = tuple[NDArray[np.float64], float]  # an obstacle's centre (x, y) and radius

#: A move that changes the paths of this fraction of the nodes or more (estimated:
#: :meth:`TreeRepair._repair_region`) is finished by a whole recompute even on an exact
#: tree: the partial search would then cost more.
_REPAIR_MAX_REGION = 0.5


class TreeRepair:
    """Obstacle, cost-change and search handling of :class:`~crowdplan.planners.rrtx.tree.RRTX`.

    A mixin: it owns no state, and works on the tree's node arrays (``g``, ``lmc``,
    ``parent``, ``orphan``), its neighbour sets, queue, edge table (``edges``) and
    ``obstacles``; the node-by-node procedures it calls (``update_lmc``,
    ``verify_queue``, ``reduce_inconsistency`` ...) are the tree's.
    """

    # ------------------------------------------------------------ searches
    def recompute(self) -> None:
        """Set ``g = lmc`` to the exact cost-to-goal over the current graph, and the tree to
        shortest paths, by one Dijkstra from the root (compiled, over the edge table); the
        queue and the orphan list end empty. What a batch that touched most of the tree
        does instead of the node-by-node repair (design notes, "Widespread changes").
        Pending edges are costed only where they could be a node's best ("Lazy refresh")."""
        if self.edges.n_pending:
            dist, succ, costed = lazy_shortest_paths(
                self.edges, self.n, ROOT, self.X, self.space, self.max_edge_dt
            )
            self.counters.edges_recomputed += costed
        else:
            dist, succ = self.edges.shortest_paths(self.n, ROOT)
        live = self.alive[: self.n]
        dist[~live] = INF
        succ[~live] = -1
        self._adopt(np.arange(self.n), dist, succ)
        self.counters.recomputed += int(live.sum())

    def repair(self, lost: NDArray[np.bool_], freed: NDArray[np.int64]) -> None:
        """What :meth:`recompute` gives, by a search over the changed part of the graph
        only, for a batch of blocked and freed edges applied to an exact tree (module
        notes, "Widespread changes"): the nodes that ``lost`` their tree path (mask over
        ``0 .. n-1``: the subtrees below blocked parent edges) and those a ``freed`` row
        makes cheaper are costed anew (compiled: :meth:`EdgeTable.repair_paths`). With
        pending edges (not costed yet: "Lazy refresh") the whole lazy search runs instead."""
        if self.edges.n_pending:
            self.recompute()
            return
        n = self.n
        dist, succ = self.g[:n].copy(), self.parent[:n].copy()
        changed = np.flatnonzero(self.edges.repair_paths(dist, succ, lost, freed))
        self._adopt(changed, dist, succ)
        self.counters.repaired += len(changed)

    def _adopt(self, ids: NDArray[np.int64], dist: NDArray, succ: NDArray) -> None:
        """Shortest paths ``dist``/``succ`` (over nodes ``0 .. n-1``) become ``g = lmc`` and
        the parents of ``ids``; the queue and the orphan list end empty, the tree exact."""
        self.g[ids] = self.lmc[ids] = dist[ids]
        self.parent[ids] = succ[ids]
        self.orphan[: self.n] = False
        self._orphans = []
        self.in_queue[: self.n] = False
        self._qkey.clear()
        self._heap.clear()
        self._exact = True

    def _finish_batch(self) -> None:
        self._orphan_subtrees()
        frac = self.cfg.recompute_fraction
        if frac is not None and len(self._orphans) + len(self._qkey) >= frac * self.n_alive:
            self.recompute()
            return
        self._requeue_orphans()
        if self.v_bot >= 0:
            self.verify_queue(self.v_bot)
        self.reduce_inconsistency()

    # ------------------------------------------------------------ cost changes
    def _in_boxes(self, boxes: list[tuple[NDArray, NDArray]]) -> NDArray[np.bool_]:
        """Per node: live, indexed and inside any of the boxes (state coordinates); one
        compiled pass."""
        if not boxes:
            return np.zeros(self.n, dtype=bool)
        lo = self.space.key(np.array([b[0] for b in boxes]))
        hi = self.space.key(np.array([b[1] for b in boxes]))
        # Dead nodes and the virtual root have NaN keys: never inside.
        return points_in_boxes(self.K[: self.n], lo, hi)

    def change_edge_costs(self, edges: ArrayLike, new_base: ArrayLike) -> None:
        """General edge-cost changes: falls like removals, parent rises orphan (design notes).

        ``edges`` are ``(v, u)`` pairs (k, 2), ``new_base`` their new finite costs;
        blocked edges stay infinite, pairs not stored are ignored. A batch that would
        leave at least ``recompute_fraction`` of the nodes to repair is stored as a whole
        and finished by :meth:`recompute`.
        """
        rows = self.rows_of(edges)
        costs = np.asarray(new_base, dtype=float).reshape(-1)
        if len(costs) != len(rows):
            raise InvalidArgument(f"{len(rows)} edges but {len(costs)} costs")
        stored = rows >= 0
        self._change_costs(rows[stored], costs[stored])

    def _change_costs(self, rows: NDArray[np.int64], costs: NDArray[np.float64]) -> None:
        """:meth:`change_edge_costs` on rows of :attr:`edges`."""
        E = self.edges
        old = E.cost[rows]
        if self._widespread(rows, costs, old):
            E.store_exact(rows, costs)  # no repair: the search below makes the tree anew
            self.recompute()
            return
        changed = E.base[rows] != costs
        E.base[rows] = costs
        E.pending[rows] = False
        act = changed & (E.blockers[rows] == 0)  # blocked: the cost stays inf
        E.set_cost(rows[act], costs[act])
        for v, u, new, was in zip(
            E.v[rows[act]].tolist(), E.u[rows[act]].tolist(), costs[act].tolist(),
            old[act].tolist(),
        ):  # fmt: skip
            self._cost_changed(v, u, new, was)
        self._finish_batch()

    def _widespread(
        self, rows: NDArray[np.int64], costs: NDArray[np.float64], now: NDArray[np.float64]
    ) -> bool:
        """Whether the batch would queue or orphan at least ``recompute_fraction`` of the
        live nodes, judged from the costs before it (``now``; falls that beat ``lmc`` by
        more than epsilon, parent rises past the orphan threshold); subtrees are counted
        later, in :meth:`_finish_batch`."""
        frac = self.cfg.recompute_fraction
        if frac is None or not len(rows):
            return False
        v, u = self.edges.v[rows], self.edges.u[rows]
        via, lmc_v = costs + self.lmc[u], self.lmc[v]
        falls = (costs < now) & (via < lmc_v - self.eps)
        rises = (costs > now) & (self.parent[v] == u) & (via > lmc_v + self.orphan_threshold)
        live = now < INF  # not blocked
        touched = np.unique(v[live & (falls | rises)])
        return len(touched) >= frac * self.n_alive

    def _cost_changed(self, v: int, u: int, new: float, old: float) -> None:
        """Repair after edge ``(v, u)``'s current cost went from ``old`` to ``new``."""
        self._exact = False  # e.g. a parent rise within the orphan threshold keeps lmc
        if new < old:  # like removeObstacle, with updateLMC's guards
            if not self.orphan[u] and self.parent[u] != v and self.lmc[v] > new + self.lmc[u]:
                self.lmc[v] = new + self.lmc[u]
                self.make_parent_of(u, v)
            if self.g[v] > self.lmc[v] + self.eps:
                self.verify_queue(v)
        elif new > old and self.parent[v] == u:  # like addNewObstacle, with hysteresis
            if new + self.lmc[u] > self.lmc[v] + self.orphan_threshold:
                self.verify_orphan(v)

    def refresh_people_costs(self, boxes: list[tuple[NDArray, NDArray]]) -> int:
        """Recompute the edges near people (an end in ``boxes``, or costed by people
        before), in one pass over the edge table."""
        E = self.edges
        rows = E.live_rows()
        if not len(rows):
            return 0
        v, u = E.v[rows], E.u[rows]
        near = self._in_boxes(boxes)
        pick = near[v] | near[u] | E.sensitive[rows]
        if self.virtual_root:  # root edges cost 0 for ever
            pick &= (v != ROOT) & (u != ROOT)
        rows, v, u = rows[pick], v[pick], u[pick]
        if not len(rows):
            return 0
        if self._refresh_lazily(len(rows)):
            self.edges.defer(rows, self.space.cost_lower_bound(self.X[v], self.X[u]))
            self.counters.edges_deferred += len(rows)
            self.recompute()
            return len(rows)
        costs, sensitive = self.space.edge_costs(self.X[v], self.X[u])
        E.sensitive[rows] = sensitive
        self.counters.edges_recomputed += len(rows)
        self._change_costs(rows, costs)
        return len(rows)

    def _refresh_lazily(self, taken: int) -> bool:
        """Whether a refresh that takes ``taken`` edges stores bounds and searches lazily
        (``lazy_refresh``, design notes "Lazy refresh"): it takes at least
        ``recompute_fraction`` of the edges, and people costs have a lower bound."""
        frac = self.cfg.recompute_fraction
        if not self.cfg.lazy_refresh or frac is None or taken < frac * self.edges.n_live:
            return False
        sp = self.space
        if getattr(sp, "people_cost", None) is None:
            return False  # nothing to defer: the costs are the travel times
        # Only then is the travel time a lower bound (SpaceTimeSpace.cost_lower_bound).
        return sp.prediction_weight >= 0 and sp.proxemic_weight >= 0

    def _resolve(self, rows: NDArray[np.int64]) -> None:
        """Cost the pending edges among ``rows`` (stored as exact)."""
        E = self.edges
        rows = rows[E.pending[rows]]
        if not len(rows):
            return
        costs, sensitive = self.space.edge_costs(self.X[E.v[rows]], self.X[E.u[rows]])
        E.store_exact(rows, costs, sensitive)
        self.counters.edges_recomputed += len(rows)

    # ------------------------------------------------------------ obstacles
    def _discs(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The obstacles' centres (k, 2) and reach (obstacle plus robot radius)."""
        centres = np.array([c for c, _ in self.obstacles.values()], dtype=float).reshape(-1, 2)
        radii = np.array([r for _, r in self.obstacles.values()], dtype=float)
        return centres, radii + self.space.robot_radius

    def _blocked_mask(self, A: NDArray, B: NDArray) -> NDArray[np.bool_]:
        if not self.obstacles:
            return np.zeros(len(A), dtype=bool)
        return segments_hit(A, B, *self._discs())

    def _recount(self, changes: list[tuple[Disc | None, Disc | None]]) -> tuple[NDArray, NDArray]:
        """Apply disc changes ``(old, new)`` (``(centre, radius)`` or None: an added or a
        removed disc) to the blocker counts, in one pass over the edges near each; the
        rows they free and the rows they newly block (costs not changed yet)."""
        E = self.edges
        k = len(changes)
        old, new = np.zeros((k, 2)), np.zeros((k, 2))
        old_r, new_r = np.full(k, -1.0), np.full(k, -1.0)  # -1: no disc on that side
        robot = self.space.robot_radius
        for j, (a, b) in enumerate(changes):
            if a is not None:
                old[j], old_r[j] = a[0], a[1] + robot
            if b is not None:
                new[j], new_r[j] = b[0], b[1] + robot
        rows, change = E.disc_changes(old, old_r, new, new_r)
        before = E.blockers[rows]
        after = before + change
        E.blockers[rows] = after
        return rows[(before > 0) & (after == 0)], rows[(before == 0) & (after > 0)]

    def _block(self, rows: NDArray[np.int64], orphan: bool = True) -> None:
        """Newly blocked edges: cost inf; an edge's start is orphaned if it was its parent
        edge (``orphan=False``: before a :meth:`recompute`, which makes the tree anew)."""
        E = self.edges
        rows = rows[E.live[rows]]  # culled since they were found (a repair can cull)
        E.set_cost(rows, INF)
        if orphan:
            v = E.v[rows]
            for x in v[self.parent[v] == E.u[rows]].tolist():
                self.verify_orphan(x)

    def _unblock(self, rows: NDArray[np.int64]) -> NDArray[np.int64]:
        """Edges no obstacle blocks any more: costs restored; their start nodes."""
        E = self.edges
        rows = rows[E.live[rows]]
        E.set_cost(rows, E.base[rows])
        return E.v[rows]

    def add_obstacle(self, centre: ArrayLike, radius: float) -> int:
        """``addNewObstacle`` for a disc (x, y, radius); ``propagateDescendants``; reduce."""
        c = np.asarray(centre, dtype=float)[:2].copy()
        _, blocked = self._recount([(None, (c, float(radius)))])
        oid = self._next_obstacle
        self._next_obstacle += 1
        self.obstacles[oid] = (c, float(radius))
        self._block(blocked)
        self._finish_batch()
        return oid

    def move_obstacles(self, moves: dict[int, tuple[ArrayLike, float]]) -> None:
        """Move disc obstacles (``{id: (centre, radius)}``) in one batch, by their net change.

        A disc that moved a little blocks almost the same edges as before, so only
        the difference is repaired: edges it no longer blocks are restored as in
        ``removeObstacle`` (then ``reduceInconsistency``), edges it newly blocks are
        blocked as in ``addNewObstacle`` (then ``propagateDescendants`` and reduce), in
        Otte's order (removals first). The result equals removing and re-adding each
        obstacle, without repairing the shadow of the unchanged part twice.
        """
        changes: list[tuple[Disc | None, Disc | None]] = []
        for oid, (centre, radius) in moves.items():
            new = (np.asarray(centre, dtype=float)[:2].copy(), float(radius))
            changes.append((self.obstacles[oid], new))
            self.obstacles[oid] = new
        freed, blocked = self._recount(changes)
        lost = self._lost_for_search(freed, blocked)
        starts = self._unblock(freed)
        if lost is not None:
            self._block(blocked, orphan=False)
            region = self._repair_region(lost, freed) if self._exact else self.n_alive
            if region < _REPAIR_MAX_REGION * self.n_alive:
                self.repair(lost, freed)
            else:
                self.recompute()
            return
        self._restore_starts(starts)
        self._block(blocked)
        self._finish_batch()

    def _lost_for_search(
        self, freed: NDArray[np.int64], blocked: NDArray[np.int64]
    ) -> NDArray[np.bool_] | None:
        """The nodes whose tree path a move blocks (the subtrees below newly blocked parent
        edges), when the move is to be finished by a search: with ``recompute_fraction``
        set, always on an exact tree (a partial search, :meth:`repair`), else if it would
        repair at least that fraction of the live nodes (those and the freed edges'
        starts); None: repaired node by node."""
        frac = self.cfg.recompute_fraction
        if frac is None:
            return None
        E = self.edges
        v = E.v[blocked]
        lost = subtree_mask(self.parent, self.n, v[self.parent[v] == E.u[blocked]])
        if self._exact:
            return lost
        touched = lost.copy()
        touched[E.v[freed]] = True
        return lost if int(touched.sum()) >= frac * self.n_alive else None

    def _repair_region(self, lost: NDArray[np.bool_], freed: NDArray[np.int64]) -> int:
        """How many nodes a :meth:`repair` of a move would at least cost anew on an exact
        tree: those that ``lost`` their path, and the subtrees below the starts of the
        ``freed`` edges that now beat their cost (from an end that kept its path)."""
        E = self.edges
        v, u = E.v[freed], E.u[freed]
        cheaper = v[~lost[u] & (E.cost[freed] + self.g[u] < self.g[v])]
        return int((lost | subtree_mask(self.parent, self.n, cheaper)).sum())

    def remove_obstacle(self, oid: int) -> None:
        """``removeObstacle``: restore the edges no other obstacle blocks, ``updateLMC``, reduce."""
        freed, _ = self._recount([(self.obstacles.pop(oid), None)])
        self._restore_starts(self._unblock(freed))

    def _restore_starts(self, starts: NDArray[np.int64]) -> None:
        """``removeObstacle``'s end: restored edges' start nodes look again, then reduce."""
        r = self.radius()
        for v in set(starts.tolist()):
            if not self.alive[v]:
                continue
            self.update_lmc(v, r)
            if self.lmc[v] != self.g[v]:
                self.verify_queue(v)
        self.reduce_inconsistency()
