"""The RRTX tree (Otte & Frazzoli, IJRR 2016): a shortest-path tree to the goal, kept repaired.

:class:`RRTX` follows the paper's procedures, and each method's docstring names its
procedure: a graph of samples with original and running out- and in-neighbour sets, a
shortest-path tree rooted at the goal with cost-to-goal ``g`` and look-ahead ``lmc``,
epsilon-consistency, a priority queue keyed ``(min(g, lmc), g)``, ``cullNeighbors``,
``rewireNeighbors``, ``reduceInconsistency``, ``updateLMC``, ``propagateDescendants``
with orphans, ``verifyQueue``, ``verifyOrphan``, ``updateRobot`` (the robot's target node
``v_bot`` moving along the tree, reconnecting from the actual pose by a doubling ball
search when its edge is invalidated) and the shrinking ball
``r = min(delta, gamma (log n / n)^(1/d))``. How the tree follows obstacles and cost
changes is the mixin of :mod:`crowdplan.planners.rrtx.repair`.

The tree is generic over a *space* (:mod:`crowdplan.planners.rrtx.spaces`): the plane
(x, y), rooted at the goal, or space-time (x, y, t), where node 0 (:data:`ROOT`) is a
virtual root whose children are goal nodes along the time window. An edge ``(v, u)`` goes
from ``v`` towards the goal side ``u`` and is a row of an edge table
(:class:`~crowdplan.planners.rrtx.graph.EdgeTable`); each node's neighbour sets map a
neighbour to the row of their edge. One deviation from the transcribed pseudo-code:
``cullNeighbors`` drops a running edge from *both* of its ends, so every edge is known to
both of its nodes and the graph RRTX repairs is one graph.

The tie rules, the space-time sampling (``cone_bias``) and pruning, and the measurements
behind the defaults are in ``docs/design/rrtx.md``.

Examples
--------
>>> import numpy as np
>>> from crowdplan.maps.grid import OccupancyGrid
>>> from crowdplan.planners.rrtx import PlaneSpace, RRTXConfig
>>> data = np.zeros((20, 20), np.int8); data[:14, 10] = 100   # a wall from below
>>> space = PlaneSpace(OccupancyGrid(data, 0.1), robot_radius=0.05)
>>> tree = RRTX(space, [1.5, 0.3], RRTXConfig(delta=0.5), np.random.default_rng(0))
>>> tree.grow(300)
>>> tree.set_robot([0.3, 0.3])
>>> path = tree.X[tree.tree_path(tree.v_bot)]
>>> bool(path[:, 1].max() > 1.4), path[-1].tolist()   # over the wall's end to the goal
(True, [1.5, 0.3])
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass
from itertools import chain

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.planners.rrtx.config import RRTXConfig, TreeConfig
from crowdplan.planners.rrtx.graph import ROOT, EdgeTable, subtree_mask
from crowdplan.planners.rrtx.index import GridIndex
from crowdplan.planners.rrtx.repair import Disc, TreeRepair
from crowdplan.planners.rrtx.spaces import PlaneSpace, SpaceTimeSpace

__all__ = ["ROOT", "RRTX", "RRTXCounters"]

INF = math.inf


@dataclass
class RRTXCounters:
    """Work done, cumulative (the replanner reports per-update differences)."""

    samples: int = 0
    nodes_added: int = 0
    popped: int = 0
    orphaned: int = 0
    recomputed: int = 0  # nodes set by whole-graph recomputations
    repaired: int = 0  # nodes changed by partial ones (RRTX.repair)
    rewired: int = 0
    edges_recomputed: int = 0  # edges whose cost the kernel computed
    edges_deferred: int = 0  # edges a lazy refresh left pending (their bound stored)
    pruned: int = 0
    reconnections: int = 0


class RRTX(TreeRepair):
    """The RRTX graph, tree and queue over a space (see the module docstring).

    Parameters
    ----------
    space : PlaneSpace or SpaceTimeSpace
        What a state is; see :mod:`crowdplan.planners.rrtx.spaces`.
    root : array_like or None
        The goal state (the plane), or None for a virtual root (space-time).
    config : TreeConfig or RRTXConfig
        The tree's settings (of an :class:`RRTXConfig`, its :meth:`~RRTXConfig.tree_config`);
        kept as :attr:`cfg`.
    rng : numpy.random.Generator
        Owned by the caller; the only source of randomness.

    Examples
    --------
    >>> import numpy as np
    >>> from crowdplan.maps.grid import OccupancyGrid
    >>> space = PlaneSpace(OccupancyGrid(np.zeros((20, 20), np.int8), 0.1))
    >>> tree = RRTX(space, [1.5, 1.5], RRTXConfig(delta=0.5), np.random.default_rng(0))
    >>> tree.grow(200)
    >>> tree.set_robot([0.2, 0.2]); bool(np.isfinite(tree.g[tree.v_bot]))
    True
    """

    def __init__(
        self,
        space: PlaneSpace | SpaceTimeSpace,
        root: ArrayLike | None,
        config: TreeConfig | RRTXConfig,
        rng: np.random.Generator,
    ) -> None:
        if isinstance(config, RRTXConfig):
            config = config.tree_config()
        self.space = space
        self.cfg = config
        self.rng = rng
        self.dim = space.dim
        self.eps = float(config.epsilon)
        self.orphan_threshold = (
            self.eps if config.orphan_threshold is None else float(config.orphan_threshold)
        )
        cap = 256
        self.X = np.full((cap, self.dim), np.nan)
        self.K = np.full((cap, self.dim), np.nan)
        self.g = np.full(cap, INF)
        self.lmc = np.full(cap, INF)
        self.parent = np.full(cap, -1, dtype=np.int64)
        self.alive = np.zeros(cap, dtype=bool)
        self.orphan = np.zeros(cap, dtype=bool)
        self.in_queue = np.zeros(cap, dtype=bool)
        # Neighbour sets map each neighbour to the row of the edge in self.edges.
        self.out0: list[dict[int, int]] = []  # N0+(v): original out-neighbours
        self.outr: list[dict[int, int]] = []  # Nr+(v): running out-neighbours
        self.in0: list[dict[int, int]] = []  # N0-(v)
        self.inr: list[dict[int, int]] = []  # Nr-(v)
        self.edges = EdgeTable()
        self.obstacles: dict[int, Disc] = {}
        self._next_obstacle = 0
        self.n = 0
        self.n_alive = 0
        self.index = GridIndex(config.delta, self.dim)
        self._heap: list[tuple[float, float, int, int]] = []
        self._qkey: dict[int, tuple[float, float]] = {}
        self._tick = 0
        self._orphans: list[int] = []
        # g is the exact cost-to-goal and the queue holds nothing to repair: true after a
        # shortest-path search, false after any node-by-node change (design notes,
        # "Widespread changes"); a widespread move is then repaired by a partial search.
        self._exact = False
        self.v_bot = -1
        self.robot: NDArray[np.float64] | None = None
        self.max_edge_xy = 0.0
        self.max_edge_dt = 0.0
        self.counters = RRTXCounters()
        self.virtual_root = root is None
        self.gamma = config.gamma if config.gamma is not None else self._default_gamma()
        state = np.full(self.dim, np.nan) if root is None else np.asarray(root, dtype=float)
        v = self._new_node(state, indexed=not self.virtual_root)
        self.g[v] = self.lmc[v] = 0.0

    def use_space(self, space: PlaneSpace | SpaceTimeSpace) -> None:
        """Plan from now on in ``space``: the same map and cost at another moment (the
        replanner's next clock or people prediction, :meth:`SpaceTimeSpace.at`). Costs
        already stored are not touched: the caller refreshes those that change."""
        if space.dim != self.dim or space.checker is not self.space.checker:
            raise InvalidArgument("RRTX.use_space needs the same map and state space")
        self.space = space

    # ------------------------------------------------------------ storage
    def _default_gamma(self) -> float:
        d = self.dim
        zeta = math.pi ** (d / 2) / math.gamma(d / 2 + 1)
        return 1.1 * (2 * (1 + 1 / d)) ** (1 / d) * (self.space.measure() / zeta) ** (1 / d)

    def _grow_arrays(self) -> None:
        cap = 2 * len(self.g)
        for name, fill in (("X", np.nan), ("K", np.nan)):
            old = getattr(self, name)
            new = np.full((cap, self.dim), fill)
            new[: len(old)] = old
            setattr(self, name, new)
        for name, fill in (
            ("g", INF),
            ("lmc", INF),
            ("parent", -1),
            ("alive", False),
            ("orphan", False),
            ("in_queue", False),
        ):
            old = getattr(self, name)
            new = np.full(cap, fill, dtype=old.dtype)
            new[: len(old)] = old
            setattr(self, name, new)

    def _new_node(self, state: NDArray[np.float64], indexed: bool = True) -> int:
        if self.n == len(self.g):
            self._grow_arrays()
        v = self.n
        self.n += 1
        self.X[v] = state
        self.alive[v] = True
        self.n_alive += 1
        for sets in (self.out0, self.outr, self.in0, self.inr):
            sets.append({})
        if indexed:
            self.K[v] = self.space.key(state)
            self.index.insert(v, self.K[v])
        return v

    def out(self, v: int) -> chain[int]:
        """``N+(v)``: original and running out-neighbours."""
        return chain(self.out0[v], self.outr[v])

    def into(self, v: int) -> chain[int]:
        """``N-(v)``: original and running in-neighbours."""
        return chain(self.in0[v], self.inr[v])

    def row(self, v: int, u: int) -> int:
        """The row of edge ``(v, u)`` in :attr:`edges`, or -1 when there is none."""
        r = self.out0[v].get(u)
        return self.outr[v].get(u, -1) if r is None else r

    def edge_cost(self, v: int, u: int) -> float:
        """Current cost of edge ``(v, u)`` (inf while blocked); KeyError if there is none."""
        r = self.row(v, u)
        if r < 0:
            raise KeyError((v, u))
        self._resolve(np.array([r]))
        return float(self.edges.cost[r])

    def rows_of(self, pairs: ArrayLike) -> NDArray[np.int64]:
        """Rows of the edges ``(v, u)`` in ``pairs`` (k, 2); -1 for those not stored."""
        vu = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        return np.array([self.row(v, u) for v, u in vu.tolist()], dtype=np.int64)

    def _add_edges(
        self,
        vs: NDArray[np.int64],
        us: NDArray[np.int64],
        costs: NDArray[np.float64],
        sensitive: NDArray[np.bool_],
        original_for: int,
    ) -> None:
        """Record edges ``(vs[k], us[k])``; ``original_for`` is the node being inserted
        (each edge's v or u): the edges are its original neighbours, its neighbours'
        running ones."""
        if not len(vs):
            return
        virtual = (vs == ROOT) | (us == ROOT) if self.virtual_root else np.zeros(len(vs), bool)
        length = np.where(virtual, 0.0, np.linalg.norm(self.K[us] - self.K[vs], axis=1))
        a_xy, b_xy = self.X[vs, :2], self.X[us, :2]  # NaN for the virtual root
        rows = self.edges.add(vs, us, costs, length, sensitive, a_xy, b_xy)
        if self.obstacles:
            blockers = self.edges.count_hits(rows, *self._discs())
            self.edges.blockers[rows] = blockers
            self.edges.set_cost(rows[blockers > 0], INF)
        real = ~virtual
        if real.any():
            xy = np.hypot(*(b_xy[real] - a_xy[real]).T)
            self.max_edge_xy = max(self.max_edge_xy, float(xy.max()))
            if self.dim == 3:
                dt = self.X[us[real], 2] - self.X[vs[real], 2]
                self.max_edge_dt = max(self.max_edge_dt, float(dt.max()))
        out0, outr, in0, inr = self.out0, self.outr, self.in0, self.inr
        for v, u, r in zip(vs.tolist(), us.tolist(), rows.tolist()):
            if original_for == v:
                out0[v][u] = r
                inr[u][v] = r
            else:
                outr[v][u] = r
                in0[u][v] = r

    def _drop_edge(self, v: int, u: int) -> None:
        r = self.out0[v].pop(u, None)
        if r is None:
            r = self.outr[v].pop(u)
            self.in0[u].pop(v)
        else:
            self.inr[u].pop(v)
        self.edges.drop([r])

    # ------------------------------------------------------------ queue
    def key(self, v: int) -> tuple[float, float]:
        """Queue key ``(min(g, lmc), g)``, compared lexicographically."""
        return (min(self.g[v], self.lmc[v]), self.g[v])

    def verify_queue(self, v: int) -> None:
        """``verifyQueue``: insert ``v`` or update its key (lazy entries, stale ones skipped)."""
        k = self.key(v)
        self._tick += 1
        heapq.heappush(self._heap, (k[0], k[1], self._tick, v))
        self._qkey[v] = k
        self.in_queue[v] = True

    def _queue_remove(self, v: int) -> None:
        self.in_queue[v] = False
        self._qkey.pop(v, None)

    def _top(self) -> tuple[tuple[float, float], int] | None:
        heap = self._heap
        while heap:
            k0, k1, _, v = heap[0]
            if self.in_queue[v] and self._qkey.get(v) == (k0, k1):
                return (k0, k1), v
            heapq.heappop(heap)  # stale: removed, or re-keyed since
        return None

    def verify_orphan(self, v: int) -> None:
        """``verifyOrphan``: take ``v`` out of the queue and mark it an orphan."""
        if self.in_queue[v]:
            self._queue_remove(v)
        if not self.orphan[v]:
            self.orphan[v] = True
            self._orphans.append(v)
            self._exact = False

    # ------------------------------------------------------------ tree
    def make_parent_of(self, p: int, v: int) -> None:
        """``makeParentOf``: ``p+(v) = p`` (children are read off the parent array, not
        stored: :meth:`children_of`)."""
        self.parent[v] = p

    def children_of(self, v: int) -> NDArray[np.int64]:
        """The nodes whose parent is ``v``, ascending."""
        return np.flatnonzero(self.parent[: self.n] == v)

    def radius(self) -> float:
        """``shrinkingBallRadius``: ``min(delta, gamma (log n / n)^(1/d))``, n live nodes."""
        n = max(self.n_alive, 2)
        return min(self.cfg.delta, self.gamma * (math.log(n) / n) ** (1.0 / self.dim))

    def cull_neighbors(self, v: int, r: float) -> None:
        """``cullNeighbors``: drop running out-edges longer than ``r``, except the parent edge."""
        outr = self.outr[v]
        if not outr:
            return
        length, p = self.edges.length, self.parent[v]
        for u, row in list(outr.items()):  # copy: the set shrinks while we walk it
            if length[row] > r and p != u:
                self._drop_edge(v, u)

    def rewire_neighbors(self, v: int, r: float) -> None:
        """``rewireNeighbors``: offer ``v`` as parent to its in-neighbours."""
        if not self.g[v] > self.lmc[v] + self.eps:
            return
        self.cull_neighbors(v, r)
        lmc_v = self.lmc[v]
        cost, pending = self.edges.cost, self.edges.pending
        offers = [
            (u, row)
            for u, row in chain(self.in0[v].items(), self.inr[v].items())
            if u != self.parent[v] and self.lmc[u] > cost[row] + lmc_v
        ]
        if any(pending[row] for _, row in offers):  # their bounds pass: cost them first
            self._resolve(np.array([row for _, row in offers], dtype=np.int64))
        for u, row in offers:
            c = cost[row] + lmc_v
            if self.lmc[u] > c:
                self.lmc[u] = c
                self._exact = False
                self.make_parent_of(v, u)
                self.counters.rewired += 1
                if self.g[u] > self.lmc[u] + self.eps:
                    self.verify_queue(u)

    def update_lmc(self, v: int, r: float) -> None:
        """``updateLMC``: ``v`` takes the best parent among its non-orphan out-neighbours."""
        self.cull_neighbors(v, r)
        lmc_v = self.lmc[v]
        candidates = [
            (u, row)
            for u, row in chain(self.out0[v].items(), self.outr[v].items())
            if not (self.orphan[u] or self.parent[u] == v)
        ]
        best, p, via = self._best_parent(candidates, lmc_v)
        if via >= 0 and self.edges.pending[via]:  # a bound won: cost those that beat lmc
            cost = self.edges.cost
            rows = [row for u, row in candidates if cost[row] + self.lmc[u] < lmc_v]
            self._resolve(np.array(rows, dtype=np.int64))
            best, p, via = self._best_parent(candidates, lmc_v)
        if p >= 0:
            self.lmc[v] = best
            self.make_parent_of(p, v)
            self._exact = False

    def _best_parent(
        self, candidates: list[tuple[int, int]], bound: float
    ) -> tuple[float, int, int]:
        """The first of ``candidates`` (``(u, row)``) minimising ``cost(row) + lmc(u)`` below
        ``bound``: ``(value, u, row)``, or ``(bound, -1, -1)`` when none is below it."""
        best, p, via = bound, -1, -1
        cost = self.edges.cost
        for u, row in candidates:
            c = cost[row] + self.lmc[u]
            if c < best:
                best, p, via = c, u, row
        return best, p, via

    def reduce_inconsistency(self) -> None:
        """``reduceInconsistency``: pop until ``v_bot`` is consistent and ahead of the queue."""
        r = self.radius()
        b = self.v_bot
        while True:
            top = self._top()
            if top is None:
                return
            if b >= 0:
                kb = self.key(b)
                if not (
                    top[0] < kb or self.lmc[b] != self.g[b] or self.g[b] == INF or self.in_queue[b]
                ):
                    return
            v = top[1]
            heapq.heappop(self._heap)
            self._queue_remove(v)
            self.counters.popped += 1
            if self.g[v] > self.lmc[v] + self.eps:
                self.update_lmc(v, r)
                self.rewire_neighbors(v, r)
            if self.g[v] != self.lmc[v]:
                self.g[v] = self.lmc[v]
                self._exact = False

    def _orphan_subtrees(self) -> None:
        """First half of ``propagateDescendants``: orphan the subtrees of the orphans (one
        compiled pass over the parent array)."""
        if not self._orphans:
            return
        below = subtree_mask(self.parent, self.n, np.array(self._orphans, dtype=np.int64))
        below &= ~self.orphan[: self.n]
        for c in np.flatnonzero(below).tolist():
            self.verify_orphan(c)

    def propagate_descendants(self) -> None:
        """``propagateDescendants``: orphan whole subtrees and re-queue their boundary."""
        self._orphan_subtrees()
        self._requeue_orphans()

    def _requeue_orphans(self) -> None:
        """Second half of ``propagateDescendants``: the orphans' non-orphan neighbours
        re-offer themselves, the orphans leave the tree."""
        if not self._orphans:
            return
        orphans = self._orphans
        for v in orphans:  # boundary: non-orphan parent candidates re-offer themselves
            for u in chain(self.out(v), (int(self.parent[v]),)):
                if u >= 0 and not self.orphan[u] and self.alive[u]:
                    self.g[u] = INF
                    self.verify_queue(u)
        for v in orphans:
            self.g[v] = self.lmc[v] = INF
            self.parent[v] = -1
            self.orphan[v] = False
        self.counters.orphaned += len(orphans)
        self._orphans = []

    # ------------------------------------------------------------ growth
    def near(self, state: NDArray, r: float) -> NDArray[np.int64]:
        """Live indexed nodes within key distance ``r`` of ``state``."""
        return self.index.ball(self.space.key(state), r, self.K)

    def nearest_parent(self, x: NDArray) -> int:
        """The nearest node (key metric) that ``x`` could move to; ball doubling, then a scan."""
        k = self.space.key(x)
        radius = self.cfg.delta
        for _ in range(4):
            ids = self.index.ball(k, radius, self.K)
            ids = ids[self.space.admissible(np.repeat(x[None], len(ids), 0), self.X[ids])]
            if len(ids):
                return int(ids[np.argmin(np.sum((self.K[ids] - k) ** 2, axis=1))])
            radius *= 2.0
        ids = np.flatnonzero(self.alive[: self.n] & ~np.isnan(self.K[: self.n, 0]))
        ids = ids[self.space.admissible(np.repeat(x[None], len(ids), 0), self.X[ids])]
        if len(ids) == 0:
            return -1
        return int(ids[np.argmin(np.sum((self.K[ids] - k) ** 2, axis=1))])

    def extend(self, x: NDArray, r: float, nearest: int = -1) -> int:
        """``extend`` + ``findParent``: insert ``x`` with its best parent and its neighbour sets.

        Returns the new node, or -1 when no collision-free edge leads to the tree.
        """
        near = self.near(x, r)
        if nearest >= 0 and nearest not in set(near.tolist()):
            near = np.append(near, nearest)
        if len(near) == 0:
            return -1
        xs = np.repeat(x[None], len(near), 0)
        ok_out = self.space.edges_valid(xs, self.X[near])  # x -> u
        ok_in = self.space.edges_valid(self.X[near], xs)  # u -> x
        if not ok_out.any():
            return -1
        c_out = np.full(len(near), INF)
        s_out = np.zeros(len(near), dtype=bool)
        c_out[ok_out], s_out[ok_out] = self.space.edge_costs(xs[ok_out], self.X[near[ok_out]])
        blocked = self._blocked_mask(xs, self.X[near])
        total = np.where(blocked, INF, c_out) + self.lmc[near]
        best = int(np.argmin(total))
        if not np.isfinite(total[best]):
            return -1
        v = self._new_node(x)
        self.lmc[v] = float(total[best])
        self._exact = False
        self.make_parent_of(int(near[best]), v)
        outs = near[ok_out]
        self._add_edges(np.full(len(outs), v), outs, c_out[ok_out], s_out[ok_out], v)
        if ok_in.any():
            ins = near[ok_in]
            c_in, s_in = self.space.edge_costs(self.X[ins], xs[ok_in])
            self._add_edges(ins, np.full(len(ins), v), c_in, s_in, v)
        self.counters.nodes_added += 1
        return v

    def insert_goal_node(self, state: ArrayLike) -> int:
        """Add a goal node under the virtual root (zero-cost edge) and connect it to its ball."""
        x = np.asarray(state, dtype=float)
        r = self.radius()
        near = self.near(x, r)
        v = self._new_node(x)
        self.lmc[v] = 0.0
        self._exact = False
        self.make_parent_of(ROOT, v)
        one = np.array([v])
        self._add_edges(one, np.array([ROOT]), np.zeros(1), np.zeros(1, bool), v)
        if len(near):
            xs = np.repeat(x[None], len(near), 0)
            for A, B, incoming in ((xs, self.X[near], False), (self.X[near], xs, True)):
                ok = self.space.edges_valid(A, B)
                if not ok.any():
                    continue
                c, s = self.space.edge_costs(A[ok], B[ok])
                mine = np.full(int(ok.sum()), v)
                a, b = (near[ok], mine) if incoming else (mine, near[ok])
                self._add_edges(a, b, c, s, v)
        self.rewire_neighbors(v, r)
        self.verify_queue(v)
        self.reduce_inconsistency()
        return v

    def step(self) -> int:
        """One iteration of the main loop: sample, saturate, ``extend``, rewire, reduce."""
        self.counters.samples += 1
        x = self._sample()
        if x is None:
            return -1
        u = self.nearest_parent(x)
        if u < 0:
            return -1
        x = self.space.steer(self.X[u], x, self.cfg.delta)
        if not self.space.state_free(x):
            return -1
        r = self.radius()
        v = self.extend(x, r, nearest=u)
        if v >= 0:
            self.rewire_neighbors(v, r)
            self.verify_queue(v)  # the new node's g is inf: queue it (as Otte's code does)
            self.reduce_inconsistency()
        return v

    def _sample(self) -> NDArray[np.float64] | None:
        """The space's sample, or with probability ``cone_bias`` one on the robot's cone."""
        bias = self.cfg.cone_bias
        # No draw at all without a bias: the generator's stream stays the former one.
        if bias > 0 and self.dim == 3 and self.robot is not None and self.rng.uniform() < bias:
            return self.sample_cone()
        return self.space.sample(self.rng)

    def sample_cone(self) -> NDArray[np.float64] | None:
        """A state near the lower face of the robot's reachable cone (design notes,
        "Sampling the robot's cone"): a free position ``p``, at the time the robot reaches
        it at the space's ``v_max``, later by a random fraction up to ``cone_slack`` of that travel
        time. None when the goal cannot be reached from there in the window (or within
        the best known cost), or no free position was drawn."""
        sp, cfg = self.space, self.cfg
        assert self.robot is not None and isinstance(sp, SpaceTimeSpace)
        p = sp._sample_xy(self.rng)
        if p is None:
            return None
        d = float(np.hypot(*(p - self.robot[:2])))
        t = self.robot[2] + d / sp.v_max * (1.0 + cfg.cone_slack * self.rng.uniform())
        latest = min(sp.t_max, sp.t_now + sp.cost_bound)
        if sp.goal_xy is not None:
            latest -= float(np.hypot(*(p - sp.goal_xy))) / sp.v_max
        if not t < latest:
            return None
        return np.array([p[0], p[1], t])

    def prune_unreachable(self, pose: NDArray, margin: float) -> int:
        """Delete the nodes the robot at ``pose`` cannot reach at the space's ``v_max`` by
        ``margin`` m (space-time; the goal nodes and the virtual root stay); returns how many.

        Every state on a motion from the robot lies in its cone, so a node outside it is
        on no path the robot can take from ``pose``: deleting it changes no path from the
        robot, only frees room under ``max_nodes``. The margin keeps the nodes a chair
        ahead of its schedule (it can drive faster than the planned ``v_max``) may reach.
        """
        n = self.n
        ids = np.flatnonzero(self.alive[:n])
        ids = ids[(ids != ROOT) & (self.parent[ids] != ROOT)]
        reach = self.space.v_max * (self.X[ids, 2] - pose[2])
        ids = ids[np.hypot(*(self.X[ids, :2] - pose[:2]).T) - reach > margin]
        self.remove_nodes(ids)
        self.counters.pruned += len(ids)
        self._finish_batch()
        return len(ids)

    def grow(self, samples: int, deadline: float | None = None) -> None:
        """Run ``samples`` iterations (fewer at ``max_nodes`` or past ``deadline``)."""
        for i in range(samples):
            if self.n_alive >= self.cfg.max_nodes + 1:
                return
            if deadline is not None and time.perf_counter() > deadline:
                return
            if i % 25 == 0:
                self._inform()
            self.step()

    def _inform(self) -> None:
        """Tell the space the best known cost, so it can stop sampling where no better
        path can pass (space-time: the cost is at least the travel time); the tree then
        samples in that space (:meth:`SpaceTimeSpace.with_cost_bound`)."""
        bounded = getattr(self.space, "with_cost_bound", None)
        if bounded is None or self.robot is None:
            return
        best = INF
        if self.v_bot >= 0:
            best = float(self._robot_edge(self.robot, np.array([self.v_bot]))[0]) + float(
                self.lmc[self.v_bot]
            )
        self.space = bounded(best)

    # ------------------------------------------------------------ pruning
    def remove_node(self, v: int) -> None:
        """Delete ``v`` and its edges; its children become orphans."""
        self.remove_nodes(np.array([v]))

    def remove_nodes(self, ids: ArrayLike) -> None:
        """Delete nodes ``ids`` and their edges (pruning); the children of those that
        stay become orphans."""
        ids = np.unique(np.asarray(ids, dtype=np.int64))
        if not len(ids):
            return
        n = self.n
        gone = np.zeros(n, dtype=bool)
        gone[ids] = True
        parent = self.parent[:n]
        kids = np.flatnonzero((parent >= 0) & ~gone)
        for c in kids[gone[parent[kids]]].tolist():
            self.verify_orphan(c)
        if self.orphan[ids].any():
            self.orphan[ids] = False
            self._orphans = [x for x in self._orphans if not gone[x]]
        for v in ids.tolist():
            self._drop_node(v)
        self._exact = False
        if self.v_bot >= 0 and gone[self.v_bot]:
            self.v_bot = -1

    def _drop_node(self, v: int) -> None:
        """Node ``v`` out of the graph, the queue and the index (children: the caller's)."""
        rows = []
        for u, r in chain(self.out0[v].items(), self.outr[v].items()):
            self.in0[u].pop(v, None)
            self.inr[u].pop(v, None)
            rows.append(r)
        for u, r in chain(self.in0[v].items(), self.inr[v].items()):
            self.out0[u].pop(v, None)
            self.outr[u].pop(v, None)
            rows.append(r)
        for sets in (self.out0, self.outr, self.in0, self.inr):
            sets[v] = {}
        self.edges.drop(rows)
        self.parent[v] = -1
        if self.in_queue[v]:
            self._queue_remove(v)
        self.index.remove(v, self.K[v])
        self.alive[v] = False
        self.n_alive -= 1
        self.g[v] = self.lmc[v] = INF

    def prune_before(self, t: float) -> int:
        """Delete the states earlier than ``t`` (space-time); returns how many."""
        ids = np.flatnonzero(self.alive[: self.n] & (self.X[: self.n, 2] < t))
        ids = ids[ids != ROOT]
        self.remove_nodes(ids)
        self.counters.pruned += len(ids)
        self._finish_batch()
        return len(ids)

    # ------------------------------------------------------------ robot
    def _robot_edge(self, pose: NDArray, ids: NDArray) -> NDArray[np.float64]:
        """Cost of the robot's motion ``pose -> ids`` (inf where invalid or blocked)."""
        cost = np.full(len(ids), INF)
        if len(ids) == 0:
            return cost
        ps = np.repeat(pose[None], len(ids), 0)
        ok = self.space.edges_valid(ps, self.X[ids]) & ~self._blocked_mask(ps, self.X[ids])
        if ok.any():
            cost[ok] = self.space.edge_costs(ps[ok], self.X[ids[ok]])[0]
        return cost

    def find_new_target(self, pose: NDArray) -> int:
        """``findNewTarget``: the node minimising ``d(pose, u) + lmc(u)``, ball doubling."""
        self.counters.reconnections += 1
        radius = self.radius()
        if self.v_bot >= 0 and self.alive[self.v_bot]:
            dist = float(np.linalg.norm(self.space.key(pose) - self.K[self.v_bot]))
            radius = max(radius, min(dist, self.cfg.delta))
        tried = np.zeros(0, dtype=np.int64)  # costed at a smaller radius: all infinite
        reachable, extent = -1, math.inf  # of the whole tree: found once the first ball fails
        while True:
            ids = self.near(pose, radius)
            ids = ids[np.isfinite(self.lmc[ids])]
            best = self._best_target(pose, ids[~np.isin(ids, tried)])
            if best >= 0:
                return best
            if reachable < 0:
                live = np.flatnonzero(self.alive[: self.n] & ~np.isnan(self.K[: self.n, 0]))
                reachable = int(np.count_nonzero(np.isfinite(self.lmc[live])))
                if reachable:
                    extent = float(np.linalg.norm(self.K[live].max(0) - self.K[live].min(0)))
            if len(ids) == reachable or radius > extent + self.cfg.delta:
                return -1  # a larger ball holds no other candidate
            tried = ids
            radius *= 2.0

    def _best_target(self, pose: NDArray, ids: NDArray[np.int64]) -> int:
        """The first of ``ids`` minimising robot-edge cost plus ``lmc`` (-1: none finite).

        The robot's edges (a collision check each) are costed in order of
        ``space.cost_lower_bound + lmc``, in doubling chunks, until no candidate
        left can beat or tie the best: the answer of costing them all.
        """
        if len(ids) == 0:
            return -1
        lmc = self.lmc[ids]
        bound = self.space.cost_lower_bound(np.repeat(pose[None], len(ids), 0), self.X[ids]) + lmc
        order = np.argsort(bound, kind="stable")
        best, best_at, start, chunk = INF, -1, 0, 8
        while start < len(order) and bound[order[start]] <= best:
            at = order[start : start + chunk]
            total = self._robot_edge(pose, ids[at]) + lmc[at]
            low = float(total.min())
            if low < best or (low == best and low < INF):
                ties = at[total == low]
                best_at = int(ties.min()) if low < best else min(best_at, int(ties.min()))
                best = low
            start += len(at)
            chunk *= 2
        return int(ids[best_at]) if best_at >= 0 else -1

    def set_robot(self, pose: ArrayLike) -> None:
        """``updateRobot``: move ``v_bot`` along the tree as the robot reaches it; reconnect
        from the actual pose when the robot's edge is invalid or ``v_bot`` lost its path."""
        x = np.asarray(pose, dtype=float)
        self.robot = x
        b = self.v_bot
        while b >= 0 and self._reached(x, b) and self.parent[b] >= 0:
            if self.virtual_root and self.parent[b] == ROOT:
                break
            b = int(self.parent[b])
        # A target farther than delta was a fallback of the doubling search (made while
        # the tree was sparse): look again for a nearer one.
        valid = (
            b >= 0
            and self.alive[b]
            and np.isfinite(self.lmc[b])
            and float(np.linalg.norm(self.space.key(x) - self.K[b])) <= self.cfg.delta
            and np.isfinite(self._robot_edge(x, np.array([b]))[0])
        )
        self.v_bot = b if valid else self.find_new_target(x)
        if self.v_bot >= 0:
            self.verify_queue(self.v_bot)
            self.reduce_inconsistency()

    def _reached(self, pose: NDArray, b: int) -> bool:
        if self.dim == 3 and pose[2] >= self.X[b, 2]:
            return True  # its time has come: the robot is at it or late for it
        return float(np.hypot(*(pose[:2] - self.X[b, :2]))) <= self.cfg.reach_tolerance

    def tree_path(self, v: int) -> list[int]:
        """Nodes from ``v`` along parents to the goal (virtual root excluded)."""
        path: list[int] = []
        while v >= 0 and len(path) <= self.n:
            if self.virtual_root and v == ROOT:
                break
            path.append(v)
            v = int(self.parent[v])
        return path

    def graph_edges(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
        """All edges ``(v, u, current cost)`` (for independent checks); pending edges are
        costed first ("Lazy refresh")."""
        E = self.edges
        rows = E.live_rows()
        self._resolve(rows)
        return E.v[rows], E.u[rows], E.cost[rows]
