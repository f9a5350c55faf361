"""RRTX (Otte & Frazzoli, IJRR 2016): a goal-rooted tree repaired on the fly, (x, y) or (x, y, t).

The core, :class:`RRTX`, follows the paper's procedures (``reference/algorithms.md``
section 2.3; each method's docstring names its procedure): a graph of
samples with original and running out/in-neighbour sets, a shortest-path
tree rooted at the goal with cost-to-goal ``g`` and look-ahead ``lmc``,
epsilon-consistency, a priority queue keyed ``(min(g, lmc), g)``,
``cullNeighbors``, ``rewireNeighbors``, ``reduceInconsistency``,
``updateLMC``, ``propagateDescendants`` with orphans, ``verifyQueue``,
``verifyOrphan``, ``addNewObstacle`` / ``removeObstacle``, ``updateRobot``
(the robot's target node ``v_bot`` moving along the tree, reconnecting from
the actual pose by a doubling ball search when its edge is invalidated), and
the shrinking ball ``r = min(delta, gamma (log n / n)^(1/d))``. It is generic
over a *space* (:mod:`crowdplan.planners.rrtx.spaces`): the plane (x, y) and
space-time (x, y, t).

Edges and costs
---------------
An edge ``(v, u)`` goes from ``v`` towards the goal side ``u`` (in space-time
``u`` is later). Every edge keeps its *base* cost (finite, from the space)
and a count of the disc obstacles that block it; its current cost is
infinite while blocked (blocked edges are kept, so removing the obstacle
restores them: pitfall 4 of section 2.7). Edges are created only between
states joined by a statically valid motion.

The edges live in an edge table (:class:`~crowdplan.planners.rrtx.graph.EdgeTable`):
one row of arrays per edge (ends, base and current cost, length, blocker count), so a
batch of changes is one array operation or one compiled pass rather than a loop over
Python objects; each node's four neighbour sets map a neighbour to the row of their
edge, which the node-by-node procedures read. A grid over the edges' midpoints finds the
edges a disc touches.

Moving disc obstacles go through :meth:`RRTX.move_obstacles`, which repairs only
the net change of the blocked edges (removals first, then additions, as Otte's
main loop orders them): the old and new discs are counted on the edges in one pass, and
only edges whose count leaves or reaches zero are freed or blocked (an edge one disc
leaves as another enters stays blocked, untouched).

General cost changes (section 2.8) go through :meth:`RRTX.change_edge_costs`:
a *fall* is handled like an obstacle removal (the start node may take the
cheaper edge, then is queued if epsilon-inconsistent); a *rise* of a parent
edge orphans the node when it makes its ``lmc`` an underestimate by more than
``orphan_threshold`` (a hysteresis: ``0`` orphans on every rise and keeps the
tree exact; the default, ``epsilon``, accepts a stale cost of at most epsilon
per hop); a rise of a non-parent edge needs nothing. A batch ends with
``propagateDescendants``, ``verifyQueue(v_bot)`` and ``reduceInconsistency``.

Widespread changes
------------------
When people turn, every refresh of their prediction changes the cost of nearly every
edge (the proxemic reach covers the hall), and the node-by-node repair then touches
every node of the tree: ``reduceInconsistency`` becomes a Dijkstra run in Python, one
queue operation and one neighbour scan at a time. With ``recompute_fraction`` set, a
batch that would queue or orphan at least that fraction of the live nodes is finished
instead by :meth:`RRTX.recompute`: the costs are stored and one shortest-path search from
the root over the current graph (a compiled Dijkstra over the edge table,
:meth:`~crowdplan.planners.rrtx.graph.EdgeTable.shortest_paths`) sets ``g = lmc`` and the
parents, exactly rather than within epsilon, and empties the queue. The decision is made
twice: before the batch's cost loop, from the costs before it (falls that beat a node's
``lmc`` by more than epsilon, parent rises past ``orphan_threshold``), so a widespread
batch skips the loop; and after it, in ``_finish_batch``, once the orphans' subtrees are
known (one orphaned trunk edge can orphan most of the tree). :meth:`RRTX.move_obstacles`
decides once, before anything changes, from the subtrees below the newly blocked parent
edges and the freed edges' starts; below the fraction it keeps Otte's order (restores,
then blocks).

On an *exact* tree (its last batch ended in such a search, and nothing changed it node
by node since: no growth, no pruning, no node-by-node repair) every move is finished by
a search, and a partial one, :meth:`RRTX.repair`: the nodes below the newly blocked
parent edges lose their costs, each takes its best edge to a node that kept its path,
each freed edge's start its cost through the freed edge, and a compiled Dijkstra from
those (Ramalingam and Reps' repair of a shortest-path tree,
:meth:`~crowdplan.planners.rrtx.graph.EdgeTable.repair_paths`) gives what the whole
search gives, at the cost of the part that changed. When half the nodes or more would
be costed anew (those that lost their path, and the subtrees below freed edges that beat
their start's cost: :meth:`RRTX._repair_region`, a lower bound), the whole search is
cheaper and runs instead (measured: with 20 people staying in the hall, the partial
search recosted ~60% of a 10k-node tree at 1.0-2.8x the whole search's time when only the
lost nodes were counted). In the plane with people as
discs (the replanning benchmark's part 2, where the tree stops growing at
``max_nodes``) the tree then stays exact from one update to the next. Measured there
(``benchmarks/README.md``, session 13: 20 people who stay in the hall, 3 walks of 25
updates, old and new library side by side): update median / p95 at 10,000 nodes 15.3 /
20.5 ms -> 11.9 / 19.6 ms, at 5,000 nodes 7.7 / 12.8 -> 6.1 / 10.9 ms, with the indexed
heap, the disc pass's skip of cells inside both discs and the region rule above (the
partial repair itself came in session 12, whose 60-update gains were measured on walkers
who left the hall). The closed loop in space-time grows and prunes its tree at every
update, so its refreshes take the whole search.
Everything else (single obstacles, local cost changes, the robot's reconnection,
pruning) keeps the paper's repair, and so does every batch below the fraction on a tree
that is not exact. Off by default; the navigator's closed-loop rules set 0.1 (measured,
2,000 nodes, 20 turning people: update CPU median 0.045 s against 0.07-0.09 s node by
node; 0.5 left most batches to the repair, 0.07-0.08 s). The property tests run both ways
against scipy.

Deviation from the transcribed pseudo-code: ``cullNeighbors`` drops a
running edge ``(v, u)`` from *both* ends (``Nr+(v)`` and ``u``'s in-set,
where the edge was recorded as an original in-neighbour), so every edge is
known to both of its nodes and the graph RRTX repairs is one graph; the
transcription removes it from ``Nr-(u)``, where it never is.

Space-time
----------
* States ``(x, y, t)``; an edge is admissible iff ``dt > 0`` and
  ``|dp| <= v_max dt`` (``SpaceTimeSpace.admissible``).
* **Goal: a virtual root.** Node 0 has no state and ``g = lmc = 0``; *goal
  nodes* at the goal position, every ``goal_dt`` seconds over the time window,
  are its children through zero-cost edges, so "arrive at the goal at any
  time in the horizon" is one tree. The root edges are never blocked and
  never culled. (A chain of wait-at-goal nodes would make waiting at the goal
  cost time, which the travel-time cost must not charge after arrival.)
* **Cost: travel time** (s) plus ``prediction_weight`` times the integral of
  the predicted collision probability plus ``proxemic_weight`` times the
  integral of the proxemic cost (:class:`~crowdplan.planners.rrtx.spaces.PeopleCost`).
  Travel time, not length, because with length waiting would be free and
  "wait for everyone to leave" would always be optimal.
* **Pruning**: states earlier than the current time are deleted at each
  update (their parents are later, so no live node loses its parent); new
  goal nodes are added as the window ``[t, t + time_horizon]`` slides.
* **Window fitted to the goal** (``horizon_slack``, on in the closed-loop rules):
  at the first update the window is widened to ``horizon_slack`` times the time
  the static map's shortest path (grid A*, the robot's radius) takes at ``v_max``,
  when that is longer than ``time_horizon``. A goal farther than
  ``v_max * time_horizon`` has no path in a fixed window, and the chair would hold
  where it is; the slack leaves time for detours round people and for waiting.
  The window then stays as it is (the remaining path only shrinks).
* **People moving**: at each update that refreshes the prediction, only edges
  whose end lies in a box that a person can affect (:meth:`PeopleCost.reach_boxes`,
  one compiled pass over the node keys) or whose cost involved people before are
  recomputed; an edge whose cost did not change costs no repair. When they are at
  least ``recompute_fraction`` of the edges, they are left pending at their travel time
  instead and costed by the search only where needed ("Lazy refresh" below).

People beyond the prediction horizon
------------------------------------
Past ``prediction_horizon`` (5 s) the model's prediction is frozen at its last
mean with its widest spread (about 3 m laterally at 5 s): as a cost for ever, it
made a person's last predicted spot a no-go zone for the whole time window, so
nearly every edge of the tree depended on people and every update recomputed and
repaired most of the tree. The people terms are therefore weighted by a linear
fade from 1 at the horizon to 0 ``prediction_fade`` seconds later (default 1 s;
``inf`` restores the frozen prediction): beyond ``t + horizon + fade`` an edge
costs its travel time only, and only edges in that first slab of time can change
when people move. What the planner gives up: avoiding where people will be more
than 6 s ahead, which the linear model does not know anyway; the receding horizon
brings them in as the robot gets closer (at 0.55 m/s, 6 s is 3.3 m). In closed loop
the fade made waiting the cost's optimum: the navigator's ``"rrtx"`` factory uses
``prediction_fade=inf`` (next section).

Standing people
---------------
The model (:class:`~crowdplan.humans.prediction.LinearHumanModel`) gives a standing
person the isotropic spread ``var = q tau^3 / 3`` of a walker's heading noise: 2 m of
standard deviation at 5 s, a blob that covers a 4 m corridor. ``RRTXConfig.standing_max_std``
caps a standing person's standard deviation (m; default ``inf``, the model's, which
the tests check against :class:`~crowdplan.costmaps.predicted.PredictedOccupancy`).
Measured: a 0.5 m cap did not change the closed-loop ``corridor_head_on`` run (seed
0, 10 people: still a timeout, plans still waiting 2-5 s), so the default stays the
model's.

Closed loop among people: what ended the postponement
-----------------------------------------------------
Before this, in the ``benchmarks/social_nav.py`` campaign (3 seeds per cell) RRTX reached
the goal in 3 of 27 runs (A* with inflated people 21/27, static RRT* 25/27): the chair
waited and dithered until the 60 s limit. Diagnosed causes, and what was done (the
``"rrtx"`` factory of :mod:`crowdplan.navigation` turns all three on; the
:class:`RRTXConfig` defaults keep the former behaviour, which the invariant tests
check against the library's models):

1. **The people cost rewarded waiting.** With the 1 s fade a meeting more than 6 s
   ahead cost nothing, so putting it off (waiting, backing off) always paid, and one
   update later the same held again; and the model's spread, growing as ``tau^1.5``,
   makes the future look emptier than the present. Now (``prediction_fade=inf``,
   ``people_max_std=0.5``): past the horizon the people terms keep full weight with
   the prediction frozen at its last mean, so an edge there costs the same whenever it
   is driven (``tests/test_rrtx.py::test_waiting_past_the_horizon_pays_only_while_the_
   people_cost_fades``), and every person's standard deviation per axis is capped at
   0.5 m (:class:`~crowdplan.planners.rrtx.spaces.PeopleCost` ``max_std``). The cost
   stays additive per edge and time-causal, so the tree's invariants are unchanged.
2. **No commitment.** The tree's path changed homotopy between 5 Hz updates. Now
   (``commit_margin=1.0``, "Commitment" below) the previous path, re-timed from the
   chair's pose, is kept unless the tree's is cheaper by more than 1 s.
3. **The path began with a hop to a nearby, later node** (often beside or behind the
   chair: the tree is sparse in time near the robot), which the timed MPC tracker
   turned into a stall and a recovery turn in place. Now (``join_path``, "Joining the
   path" below) the path goes from the pose straight to the best node of its tree path.

Measured (closed loop, ``benchmarks/social_nav.py`` settings, seed 0, one run each, 60 s
limit; "short" is the final distance to the goal):

=======================================  =====================  =====================
settings                                 crossing, 5 people     head_on, 10 people
=======================================  =====================  =====================
former (fade 1 s, no commitment)         timeout, 10.0 m short  timeout, 12.3 m short
no fade, spread cap                      --                     timeout, 12.3 m short
no fade, spread cap, commitment          timeout, 11.4 m short  timeout, 11.7 m short
join only (first tied node)              timeout, 7.3 m short   --
all three (first tied node)              goal at 48.4 s         timeout, 4.4 m short
all three (farthest tied node: default)  goal at 51.6 s         goal at 53.8 s
the default with ``v_max=0.5``           goal at 56.2 s         --
=======================================  =====================  =====================

All rows were run on the shared working tree, which then held other sessions'
uncommitted tracker edits; at commit 167a20b (the campaign's code) ``crossing``
5 gave the same 51.6 s, but ``head_on`` 10 timed out 4.4 m short (the result of the
first-tied-node row): closed-loop outcomes are sensitive to the tracker, and one seed is
an anecdote. No collision in any of these. Still slow: the static RRT* plan reaches the goal in
25-32 s in these cells; the RRTX schedule was planned at 0.4 m/s (now 0.5: "Plan speed
with 20 people") on a sparse tree and the
chair still starts with a turn in place (``"recovering"``) in some runs. And each update
costs more: without the fade every edge within reach of a person's frozen prediction, over
the whole time window, is recomputed at each refresh (campaign, seed 0: median update
0.08-1.1 s, 95th percentile 0.5-2.6 s, against 0.04-0.7 s and 0.16-1.5 s for the former
settings in the same cells): on the shared cores 5 Hz is not kept in wall time (the
simulator does not model computation time). The campaign beside both baselines
(``benchmarks/results/social_nav_v2.json``, commit 167a20b, 5 and 10 people, 9-10 seeds
per cell, partial): RRTX reached the goal in 30 of 56 runs (head_on 9/10 and 6/9,
crossing 5/10 and 1/9, circle 5/9 and 4/9), A* with inflated people 54/58, static RRT*
57/57, no collision for any method; formerly RRTX had 3 of 18 in these cells (3 seeds).

Commitment
----------
With ``commit_margin`` set, each update compares the tree's path with the previous
returned path from the robot's pose (:meth:`RRTXReplanner.retimed_previous`: its
states later than now, delayed all by the same amount when the chair is late, so that
the first leg is at top speed). Both are costed exactly under the prediction in use
(:meth:`RRTXReplanner.path_cost`: inf when a leg is not admissible or not free); the
previous one is returned unless the tree's is cheaper by more than the margin
(``stats["committed"]``, ``stats["new_cost"]``, ``stats["previous_cost"]``). Only the
returned path is affected, not the tree. A path from a snapped start ("A pose near a
wall") is never compared (its first leg is inside the margin by design).

Joining the path
----------------
The tree path from ``v_bot`` starts at whatever node ``updateRobot`` chose, which in a
sparse tree is often a node near the robot but seconds later (a wait, or a step aside
or back). With ``join_path`` the returned path goes from the pose straight to the node
``j`` of that tree path that minimises ``cost(pose -> j) + lmc(j)``, the last such node
within 1e-6 s (:meth:`RRTXReplanner.join_index`). Travel time does not depend on the
route to a node (a direct motion arrives when the path through the earlier nodes does),
so without people near the first hops the candidates tie and the farthest one reachable
by a free, admissible straight motion is taken: the straightest start. ``v_bot`` itself
is a candidate, so the joined path is never costlier up to the tree's epsilon. The tree
and ``v_bot`` are unchanged.

With ``RRTXConfig.join_turn_rate`` each candidate also pays the time to turn the chair
in place from its heading to the direction of the direct motion at that rate (the
chair cannot move sideways: a short first leg beside or behind it became a turn on the
spot, and with the point-P tracker a dithering stall, while a slightly costlier motion
straight ahead was at hand). The heading is ``robot_state[2]`` of the update; without
it the term is zero.

The committed path is joined the same way (:meth:`RRTXReplanner.join_states`, with
``commit_margin`` and ``join_path``): the re-timed previous path from the pose goes
straight to its state ``j`` minimising the direct motion's cost plus the rest's cost, the
last one within the tie. Without it, the chair that had driven past a state of the kept
path (beside it: the tracker cuts corners, people push it aside) was sent back to it; in
closed loop (``benchmarks/social_nav.py`` settings, crossing 5 people seed 0, the
commit before this rule) the first leg pointed more than 60 degrees off the chair's
heading for 17 of the 19 s the chair stood still while its plan said go.

Re-timing the route
-------------------
A path of a sparse tree in (x, y, t) keeps the times of its nodes, which were drawn
at random: far below top speed even where nobody is near, and with commitment the
first plan's schedule was kept to the end (closed loop, ``head_on`` 5 people seed 6,
commit dded459: the first plan arrived at 39 s, near the end of the 40 s window, and
every later update kept that arrival, the chair driving at 0.33 m/s through an
emptied corridor for the last 20 s). With
``RRTXConfig.retime_speeds`` the replanner also offers, for the tree's (joined) path
and for the committed one, the same route driven from the pose at each of these
fractions of ``v_max`` throughout (:meth:`RRTXReplanner.retimed_at`; waits in place
dropped), costs every candidate exactly under the prediction in use
(:meth:`RRTXReplanner.path_cost`) and keeps the cheapest of each pair
(:meth:`RRTXReplanner.fastest_timing`) before the commitment rule compares them. A
route that must wait for a person keeps its own timing (the hurried one costs more);
a free one is driven at top speed. Only the returned path changes, not the tree.

Sampling the robot's cone
-------------------------
``RRTXConfig.cone_bias`` (default 0) is the fraction of the samples drawn on the lower
face of the robot's reachable cone (:meth:`RRTX.sample_cone`): a free position ``p``
at ``t_robot + |p - robot| / v_max (1 + cone_slack u)``, kept when the goal is still
reachable from it in the window and within the best known cost. The space's own
sampler times its states from the robot's position *when they were drawn*; once the
chair is late, those near the face are out of reach and the tree near the robot is
sparse. ``RRTXConfig.cone_prune`` deletes, at each update, the nodes outside the
robot's cone by more than that many metres (:meth:`RRTX.prune_unreachable`): along
any motion the distance outside the cone can only fall, so every node a motion from
the robot can reach keeps its out-neighbours, parent and cost (tested), and the room
under ``max_nodes`` goes to new samples. Both are off by default (the navigator's
``RRTX_CLOSED_LOOP`` turns them on).

Measured (closed loop, ``benchmarks/social_nav.py`` settings; dev set: crossing and
circle, 5 and 10 people, seeds 0-1, 8 runs; each from a snapshot of 892e3ae/911363a
with the options given; time to goal median of the successes; the median update took
0.22 s in the first row, 0.12 s in the last but one, 0.08 s in the last, medians of
the runs' medians, wall time on the shared machine):

==========================================================  ========  ============
settings on top of the former factory rules                  success   time to goal
==========================================================  ========  ============
none (the former rules, commit dded459)                      4 / 8     50.3 s
``cone_bias=0.5, cone_prune=1, seed_straight``               3 / 8     50.6 s
committed path joined (892e3ae)                              4 / 8     47.3 s
joined, ``cone_bias=0.5, cone_prune=1``                      4 / 8     44.9 s
joined, ``retime_speeds=(1, 0.8)``                           5 / 8     42.6 s
joined, ``retime_speeds``, cone                              4 / 8     37.2 s
joined, ``retime_speeds``, ``join_turn_rate=0.5``            8 / 8     35.8 s
joined, ``retime_speeds``, ``join_turn_rate``, cone          8 / 8     38.1 s
==========================================================  ========  ============

The last row is the factory's; the same settings also reached the goal in
``head_on`` 10 seeds 0 and 3, 5 seed 4 and ``crossing`` 20 seed 0 (all four timed out
or were not run at the former rules). One run per cell and seed: the closed loop is
chaotic (the same code gave another outcome in crossing 10 seed 0 after the tracker's
refactors), so these are indications. The campaign with them
(``benchmarks/results/social_nav_v3.json``, 4219d0f, 18-19 seeds per cell, partial):
RRTX 144/164 successes, A* with inflated people 125/165, static RRT* 160/165, no
collision; on the 56 runs it shares with ``social_nav_v2.json`` RRTX 54/56 (was 30/56),
median time to goal 33-40 s per cell (was 41-52 s). Still short: 20 people (crossing
12/18, head_on 8/18), and slower than the static RRT* plan (23-30 s).

Plan speed with 20 people
-------------------------
Campaign ``social_nav_v3.json`` (4219d0f): every RRTX failure was a timeout, 16 of them
with 20 people. Diagnosis on its failing runs (rerun at 201c3a4 from a snapshot: the
same outcomes and final distances): in ``crossing`` 20, 5 of 6 timed out still driving,
0.58-4.84 m short (the 0.4 m/s schedule is too slow for the detours), one 0.01 m short
(seed 16, not traced). In ``head_on`` 20, 8 of 10 timed out with the chair 10.2-10.7 m
short, under 1 m from its start, one 4.0 m and one 0.01 m short (seed 12, not traced).
The corridor's people walk to its west 2 m, where the chair starts, and stop there
(policy ``"stop"``): traced, seed 6, the chair was at x = -4.8 when they arrived (t about
8-12 s) and 15-17 people then stood within 1.5 m of it to the end, the tracker braking
(``"braking_infeasible"``, ``"braking_solver_failed"``) at 66% of the steps, while the
tree's path kept offering sideways first legs (lateral offsets up to 1.3 m). The static
RRT* plan in the same run crept on along the centre line and was out of the crowd by
20 s. The factory's plan speed (:data:`crowdplan.navigation.RRTX_PLAN_SPEED`) is now
0.5 m/s instead of 0.4 (the tracker's top speed is 0.55 m/s). Dev set, one process, the
same snapshot of 201c3a4 for both columns (``v_max`` overridden in the factory's rules):

* the 12 v3 failures (crossing 20 seeds 1, 5, 6, 11, 14; head_on 20 seeds 0, 3, 6, 8,
  9, 13; crossing 10 seed 4): 0 / 12 at 0.4 m/s, 11 / 12 at 0.5 m/s (median time to goal
  43.8 s);
* 8 v3 successes (crossing 5 seeds 0-1, crossing 10 seed 0, head_on 5 seeds 0-1, head_on
  10 seed 0, circle 10 and 20 seed 0): 8 / 8 at 0.4 m/s (median 36.9 s), 8 / 8 at 0.5 m/s
  (median 30.9 s).

The one left is head_on 20 seed 3 (10.0 m short; the static RRT* plan times out there
too). Over the 20 runs: time in personal space median 21.9 s against 48.8 s, update
median of the runs' medians 0.062 s against 0.078 s, minimum distance to people median
0.09 m both; no collision in any run. After the tracker's turn drift (606ab84),
from a snapshot of 8a2c53d, on six of the failures (crossing 20 seeds 1, 5, 11,
head_on 20 seeds 6, 8, 9): 0.5 m/s 6 / 6 (median time to goal 43.3 s), 0.4 m/s 3 / 6
(head_on 20 seeds 6 and 9 still 10.3 m short, crossing 20 seed 5 1.4 m short); the
new tracker alone turned three of them into successes. Why the faster schedule gets
the chair through head_on 20 is not traced (the outcomes are). One run per seed: the
closed loop is chaotic.

Seeding the lower face
----------------------
Good paths run near top speed, on the lower face of the robot's cone, and the face
moves with the clock: whenever the robot falls behind a schedule, the states sampled
earlier near the face are no longer reachable, and the few samples of one update
(``samples_per_update``) rebuild it slowly. Each update
(``RRTXConfig.seed_straight``) therefore inserts the straight line from the robot to
the goal at top speed, when it is free on the static map, as a chain of states
``0.7 r / sqrt(2)`` apart (``r`` the ball radius, so consecutive states are
neighbours), from the goal end back, each through ``extend`` and ``rewire`` like a
sample (so the invariants are the same) and within ``max_nodes``
(``stats["seeded"]``). The tree still chooses: the chain is only a candidate.
Off by default: measured, it did not change the closed-loop ``corridor_head_on`` run
(seed 0: timeout either way; the first plan still waits 2 s and arrives at 36 s for a
28.5 s straight line, because the straight line costs more in people terms, not
because the tree is sparse), and it made the standing-person detour test's plan
worse (22.2 s against a 17.4 s bound), so it is an option to study, not a fix.

Keeping a prediction
--------------------
Each update normally replaces the prediction, which changes (slightly) every
edge cost within the people's reach. The replanner instead keeps its previous
prediction, and recomputes nothing for people, while all of these hold
(:meth:`RRTXReplanner.prediction_still_holds`): the same people (ids, radii,
walking or standing) are observed; the kept prediction is at most
``prediction_max_age`` (0.6 s) old; and every person's predicted mean, at every
time from now to the end of the kept horizon, is within ``prediction_tolerance``
(0.1 m) of the mean a fresh prediction from the latest observation gives (an
exact maximum: both means are piecewise linear in time). Error bound while a
prediction is kept: means off by at most the tolerance over the kept horizon;
spreads those of an observation at most ``prediction_max_age`` older (wider, by
``(tau + age)^3 / tau^3`` in lateral variance); horizon and fade ending at most
that much earlier. Every stored edge cost is always exactly the cost under the
prediction in use (``stats["prediction_age"]`` says how old it is), or, for an edge
left pending by a lazy refresh (next section), a lower bound of it, so the tree's
invariants hold as before. ``prediction_tolerance=0`` refreshes at every call.

Lazy refresh
------------
A refresh recosts every edge within the people's reach: with 20 people in the
benchmark's hall, nearly all 217,000 edges of a 10,000-node tree, and the people-cost
kernel was 88% of such an update (profiled, session 13). Yet a node's shortest path
takes one out-edge, and an edge whose travel time (a lower bound of its cost: people
only add to it) plus the cost-to-goal of its end exceeds the node's best cannot be
it. With ``recompute_fraction`` set and ``lazy_refresh`` on (the default), a refresh
that takes at least that fraction of the edges stores the travel times instead,
marks the edges *pending* (``EdgeTable.pending``, and sensitive, so that the next
refresh takes them again) and finishes with a whole search that costs a pending edge
only when it is the best candidate of the node on top of its heap
(:func:`~crowdplan.planners.rrtx.lazy.lazy_shortest_paths`; lazy evaluation as in
LazyPRM, for a whole shortest-path tree). The result is the whole search's on the
exact costs, and no parent edge is ever pending. Later steps cost a pending edge
before they could take it: ``updateLMC`` when a bound wins its comparison (it then
costs every candidate whose bound beats the node's ``lmc``, and chooses again), and
``rewireNeighbors`` for every offer whose bound passes; an eager refresh costs them
all (a pending edge is not a parent, so its rise needs nothing); the partial repair
runs the lazy whole search instead; :meth:`RRTX.edge_cost` and :meth:`RRTX.graph_edges`
cost what they return. ``stats["edges_recomputed"]`` counts the edges costed,
``stats["edges_deferred"]`` those a lazy refresh left pending.
Measured (``benchmarks/README.md``, session 14: the replanning benchmark's part 1,
``lazy_refresh`` on and off side by side): a refresh costs 17-41% of the edges it takes
(the fewer, the larger the tree) and runs 1.7-2.8x faster; at 10,000 nodes with 20
people the median refresh takes 0.41 s instead of 1.12 s (straight walkers) and 0.38 s
instead of 1.06 s (turning ones). In closed loop
(``benchmarks/rrtx_lazy_closed_loop.py``, 20 people, 9 runs) the runs are the same, and
the plan calls 1.26x faster at the median. An edge's cost is the same kernel and the
same compiled sum either way, so the trees agree with the eager refresh's to the bit
(``tests/test_rrtx_lazy.py`` checks them against it and against scipy).

A pose near a wall
------------------
The planning radius usually includes a margin over the chair's disc, so the chair
may come closer to a wall than the planning radius without touching it; its pose
is then "in collision" for the planner, and no motion from it is free. Rule (as
the A* navigator's ``start_snap``): when the pose is not free for the planning
radius, its own grid cell is free, and a free position lies within
``RRTXConfig.start_snap`` metres (searched on the grid's cells around the pose),
the replanner plans from the nearest such position ``s``, reached at
``t + |s - pose| / v_max``; the returned path is ``pose, s, ...`` (the first
leg, at most ``start_snap`` long, is the way out of the margin and is the only
part of the path not free for the planning radius). ``stats["start_snap"]`` is
``|s - pose|`` (0 when the pose was free). Farther in, or with ``start_snap=0``,
the update is not valid, as before.

Replanner rates
---------------
:class:`RRTXReplanner.update` is meant to be called at a fixed rate (5 Hz
by default, ``RRTXConfig.replan_rate``) with the latest people; the first
call grows ``initial_samples`` samples, later calls ``samples_per_update``.

Examples
--------
>>> import numpy as np
>>> from crowdplan.maps.grid import OccupancyGrid
>>> from crowdplan.planners.base import Problem
>>> data = np.zeros((30, 30), np.int8); data[0:20, 15] = 100
>>> problem = Problem(OccupancyGrid(data, 0.1), (0.5, 0.5), (2.5, 0.5), robot_radius=0.1,
...                   max_iterations=600, seed=3)
>>> result = RRTXPlanner(RRTXConfig(delta=0.6)).plan(problem)
>>> result.positions[[0, -1]].tolist(), bool(result.length > 3.0)   # around the wall
([[0.5, 0.5], [2.5, 0.5]], True)
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import chain
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import (
    GoalOccupied,
    InvalidArgument,
    NoValidPathFound,
    PlannerTimedOut,
    PlanningError,
)
from crowdplan.humans.prediction import LinearHumanModel
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.grid import OccupancyGrid, UnknownPolicy
from crowdplan.planners.base import (
    CostBreakdown,
    PlanResult,
    PlanStats,
    Problem,
    register_planner,
)
from crowdplan.planners.rrtx.graph import EdgeTable, segments_hit, subtree_mask
from crowdplan.planners.rrtx.lazy import lazy_shortest_paths
from crowdplan.planners.rrtx.spaces import _FWALK as _PROX_WALK_COLUMN
from crowdplan.planners.rrtx.spaces import _WALK as _WALK_COLUMN
from crowdplan.planners.rrtx.spaces import (
    GridIndex,
    PeopleCost,
    PlaneSpace,
    SpaceTimeSpace,
    points_in_boxes,
)

__all__ = ["RRTX", "PathParts", "RRTXConfig", "RRTXPlanner", "RRTXReplanner", "TimedPath"]

INF = math.inf
ROOT = 0
Disc = tuple[NDArray[np.float64], float]  # an obstacle's centre (x, y) and radius


@dataclass(frozen=True)
class RRTXConfig:
    """Parameters of RRTX and of its replanner.

    Parameters
    ----------
    epsilon : float
        Consistency threshold (cost units: m in the plane, s in space-time).
    orphan_threshold : float or None
        Parent-edge rise that orphans a node (None: ``epsilon``).
    recompute_fraction : float or None
        A repair batch that leaves at least this fraction of the live nodes orphaned or
        queued is finished by one shortest-path computation over the whole graph instead
        of ``propagateDescendants`` and ``reduceInconsistency`` (module notes, "Widespread
        changes"); None: always repaired node by node.
    lazy_refresh : bool
        With ``recompute_fraction`` set, a refresh of the people prediction that takes at
        least that fraction of the edges stores their travel times (lower bounds) instead
        of their costs and finishes with a search that costs only the edges that could be
        a node's best (module notes, "Lazy refresh"; :mod:`crowdplan.planners.rrtx.lazy`).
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
        window is ``time_horizon``. See "Window fitted to the goal" in the module notes.
    goal_dt : float
        Spacing of the goal nodes in time, s.
    prediction_horizon : float
        People are predicted this far; later times use the last prediction, s.
    prediction_fade : float
        Past the prediction horizon the people terms fade linearly to 0 over this many
        seconds (``0``: cut at the horizon; ``inf``: the frozen last prediction weighs
        for ever). See "People beyond the prediction horizon" in the module notes.
    prediction_tolerance, prediction_max_age : float
        The replanner keeps its previous people prediction (and so recomputes no edge)
        while every person's mean stays within ``prediction_tolerance`` m of a fresh
        prediction's and the kept one is at most ``prediction_max_age`` s old; ``0``
        tolerance refreshes at every call. See "Keeping a prediction" in the module notes.
    standing_max_std : float
        Cap on a standing person's predicted standard deviation, m (``inf``: the model's,
        which grows without bound). See "Standing people" in the module notes.
    people_max_std : float
        Cap on every person's predicted standard deviation per axis, m (``inf``: the
        model's). See "People beyond the prediction horizon" in the module notes.
    commit_margin : float or None
        Commitment of the replanner (module notes, "Commitment"): the previous path,
        re-timed from the robot's pose and costed under the current prediction, is kept
        unless the tree's path is cheaper by more than this many seconds. ``None``
        (default): every update returns the tree's path.
    join_path : bool
        The returned path goes from the robot's pose straight to the node of its tree path
        that minimises the cost of that motion plus the node's ``lmc`` (module notes,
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
        position; the returned path starts at the pose (module notes, "A pose near a
        wall"). ``0`` disables it.
    seed_straight : bool
        Off by default. Each replanner update inserts the top-speed straight line from the
        robot to the goal, when it is free on the map, as a chain of states (module notes,
        "Seeding the lower face").
    join_turn_rate : float or None
        With ``join_path``, each candidate of the join also pays the time to turn the chair
        in place from its heading to the direction of the direct motion at this rate (rad/s;
        module notes, "Joining the path"); None (default): no heading term.
    retime_speeds : tuple of float
        Fractions of ``v_max``: the replanner also offers the tree's path and the committed
        one driven along the same route at each of these uniform speeds from the pose, and
        returns the cheapest under the prediction (module notes, "Re-timing the route");
        ``()`` (default): as they are.
    cone_bias : float
        Fraction of the samples drawn on the lower face of the robot's reachable cone in
        (x, y, t) instead of from the space's sampler (module notes, "Sampling the robot's
        cone"); ``0`` (default): none, and the generator's stream is the former one.
    cone_slack : float
        A cone sample at distance ``d`` from the robot gets the time
        ``t_robot + d / v_max (1 + cone_slack u)``, ``u`` uniform in [0, 1).
    cone_prune : float or None
        Each replanner update deletes the nodes the robot can no longer reach, by more
        than this many metres at ``v_max`` (module notes, "Sampling the robot's cone");
        None (default): kept until their time passes.
    space : {"xy", "xyt"}
        State space of the one-shot :meth:`RRTXPlanner.plan`.
    seed : int
        Seed of the replanner's generator (``plan`` uses ``problem.seed``).
    """

    epsilon: float = 0.05
    orphan_threshold: float | None = None
    recompute_fraction: float | None = None
    lazy_refresh: bool = True
    delta: float = 1.5
    gamma: float | None = None
    max_nodes: int = 3000
    v_max: float = 0.55
    time_horizon: float = 60.0
    horizon_slack: float | None = None
    goal_dt: float = 1.0
    prediction_horizon: float = 5.0
    prediction_fade: float = 1.0
    prediction_tolerance: float = 0.1
    prediction_max_age: float = 0.6
    standing_max_std: float = math.inf
    people_max_std: float = math.inf
    commit_margin: float | None = None
    join_path: bool = False
    cost_dt: float = 0.2
    report_dt: float = 0.01
    prediction_weight: float = 10.0
    proxemic_weight: float = 1.0
    probability_floor: float = 1e-4
    proxemic_cutoff: float = 1e-3
    initial_samples: int = 1500
    samples_per_update: int = 100
    replan_rate: float = 5.0
    reach_tolerance: float = 0.15
    goal_tolerance: float = 0.2
    start_snap: float = 0.3
    seed_straight: bool = False
    join_turn_rate: float | None = None
    retime_speeds: tuple[float, ...] = ()
    cone_bias: float = 0.0
    cone_slack: float = 0.3
    cone_prune: float | None = None
    space: Literal["xy", "xyt"] = "xy"
    seed: int = 0

    def __post_init__(self) -> None:
        positive = ("delta", "v_max", "time_horizon", "goal_dt", "prediction_horizon", "cost_dt")
        positive += ("prediction_max_age",)
        for name in (*positive, "report_dt", "replan_rate", "reach_tolerance", "goal_tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InvalidArgument(f"RRTXConfig.{name} must be > 0, got {value!r}")
        names = ("epsilon", "prediction_weight", "proxemic_weight", "prediction_tolerance")
        for name in (*names, "start_snap"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidArgument(f"RRTXConfig.{name} must be >= 0, got {value!r}")
        if not (isinstance(self.prediction_fade, int | float) and self.prediction_fade >= 0):
            raise InvalidArgument(
                f"RRTXConfig.prediction_fade must be >= 0 (inf: no fade), "
                f"got {self.prediction_fade!r}"
            )
        if not (isinstance(self.standing_max_std, int | float) and self.standing_max_std > 0):
            raise InvalidArgument(
                f"RRTXConfig.standing_max_std must be > 0 (inf: uncapped), "
                f"got {self.standing_max_std!r}"
            )
        if not (isinstance(self.people_max_std, int | float) and self.people_max_std > 0):
            raise InvalidArgument(
                f"RRTXConfig.people_max_std must be > 0 (inf: uncapped), "
                f"got {self.people_max_std!r}"
            )
        if self.commit_margin is not None and not (
            isinstance(self.commit_margin, int | float)
            and math.isfinite(self.commit_margin)
            and self.commit_margin >= 0
        ):
            raise InvalidArgument(
                f"RRTXConfig.commit_margin must be None or a finite value >= 0 s, "
                f"got {self.commit_margin!r}"
            )
        rate = self.join_turn_rate
        if rate is not None and not (isinstance(rate, int | float) and 0 < rate < math.inf):
            raise InvalidArgument(
                f"RRTXConfig.join_turn_rate must be None or finite and > 0 rad/s, got {rate!r}"
            )
        speeds = self.retime_speeds
        if isinstance(speeds, list):  # from a TOML or JSON file: stored as a tuple
            speeds = tuple(speeds)
            object.__setattr__(self, "retime_speeds", speeds)
        if not isinstance(speeds, tuple) or not all(
            isinstance(f, int | float) and 0 < f <= 1 for f in speeds
        ):
            raise InvalidArgument(
                f"RRTXConfig.retime_speeds must be a tuple of fractions in (0, 1], got {speeds!r}"
            )
        if not (isinstance(self.cone_bias, int | float) and 0 <= self.cone_bias <= 1):
            raise InvalidArgument(f"RRTXConfig.cone_bias must be in [0, 1], got {self.cone_bias!r}")
        if not (isinstance(self.cone_slack, int | float) and 0 <= self.cone_slack < math.inf):
            raise InvalidArgument(
                f"RRTXConfig.cone_slack must be finite and >= 0, got {self.cone_slack!r}"
            )
        if self.cone_prune is not None and not (
            isinstance(self.cone_prune, int | float) and 0 <= self.cone_prune < math.inf
        ):
            raise InvalidArgument(
                f"RRTXConfig.cone_prune must be None or finite and >= 0 m, got {self.cone_prune!r}"
            )
        if self.orphan_threshold is not None and not self.orphan_threshold >= 0:
            raise InvalidArgument(f"orphan_threshold must be >= 0, got {self.orphan_threshold!r}")
        frac = self.recompute_fraction
        if frac is not None and not (isinstance(frac, int | float) and 0 <= frac <= 1):
            raise InvalidArgument(
                f"RRTXConfig.recompute_fraction must be None or in [0, 1], got {frac!r}"
            )
        slack = self.horizon_slack
        if slack is not None and not (isinstance(slack, int | float) and 1 <= slack < math.inf):
            raise InvalidArgument(
                f"RRTXConfig.horizon_slack must be None or finite and >= 1, got {slack!r}"
            )
        if self.gamma is not None and not self.gamma > 0:
            raise InvalidArgument(f"gamma must be > 0, got {self.gamma!r}")
        for name in ("max_nodes", "initial_samples", "samples_per_update"):
            if int(getattr(self, name)) != getattr(self, name) or getattr(self, name) < 0:
                raise InvalidArgument(f"RRTXConfig.{name} must be a whole number >= 0")
        if self.space not in ("xy", "xyt"):
            raise InvalidArgument(f"space must be 'xy' or 'xyt', got {self.space!r}")


#: A move that changes the paths of this fraction of the nodes or more (estimated:
#: :meth:`RRTX._repair_region`) is finished by a whole recompute even on an exact tree:
#: the partial search would then cost more.
_REPAIR_MAX_REGION = 0.5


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


class RRTX:
    """The RRTX graph, tree and queue over a space (see the module notes).

    Parameters
    ----------
    space : PlaneSpace or SpaceTimeSpace
        What a state is; see :mod:`crowdplan.planners.rrtx.spaces`.
    root : array_like or None
        The goal state (the plane), or None for a virtual root (space-time).
    config : RRTXConfig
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
        config: RRTXConfig,
        rng: np.random.Generator,
    ) -> None:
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
        # shortest-path search, false after any node-by-node change (module notes,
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

    def _discs(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The obstacles' centres (k, 2) and reach (obstacle plus robot radius)."""
        centres = np.array([c for c, _ in self.obstacles.values()], dtype=float).reshape(-1, 2)
        radii = np.array([r for _, r in self.obstacles.values()], dtype=float)
        return centres, radii + self.space.robot_radius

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

    def recompute(self) -> None:
        """Set ``g = lmc`` to the exact cost-to-goal over the current graph, and the tree to
        shortest paths, by one Dijkstra from the root (compiled, over the edge table); the
        queue and the orphan list end empty. What a batch that touched most of the tree
        does instead of the node-by-node repair (module notes, "Widespread changes").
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

    def _blocked_mask(self, A: NDArray, B: NDArray) -> NDArray[np.bool_]:
        if not self.obstacles:
            return np.zeros(len(A), dtype=bool)
        return segments_hit(A, B, *self._discs())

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
        """A state near the lower face of the robot's reachable cone (module notes,
        "Sampling the robot's cone"): a free position ``p``, at the time the robot reaches
        it at ``v_max``, later by a random fraction up to ``cone_slack`` of that travel
        time. None when the goal cannot be reached from there in the window (or within
        the best known cost), or no free position was drawn."""
        sp, cfg = self.space, self.cfg
        assert self.robot is not None and isinstance(sp, SpaceTimeSpace)
        p = sp._sample_xy(self.rng)
        if p is None:
            return None
        d = float(np.hypot(*(p - self.robot[:2])))
        t = self.robot[2] + d / cfg.v_max * (1.0 + cfg.cone_slack * self.rng.uniform())
        latest = min(sp.t_max, sp.t_now + sp.cost_bound)
        if sp.goal_xy is not None:
            latest -= float(np.hypot(*(p - sp.goal_xy))) / cfg.v_max
        if not t < latest:
            return None
        return np.array([p[0], p[1], t])

    def prune_unreachable(self, pose: NDArray, margin: float) -> int:
        """Delete the nodes the robot at ``pose`` cannot reach at ``v_max`` by more than
        ``margin`` m (space-time; the goal nodes and the virtual root stay); returns how many.

        Every state on a motion from the robot lies in its cone, so a node outside it is
        on no path the robot can take from ``pose``: deleting it changes no path from the
        robot, only frees room under ``max_nodes``. The margin keeps the nodes a chair
        ahead of its schedule (it can drive faster than the planned ``v_max``) may reach.
        """
        n = self.n
        ids = np.flatnonzero(self.alive[:n])
        ids = ids[(ids != ROOT) & (self.parent[ids] != ROOT)]
        reach = self.cfg.v_max * (self.X[ids, 2] - pose[2])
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
        path can pass (space-time: the cost is at least the travel time)."""
        bound = getattr(self.space, "set_cost_bound", None)
        if bound is None or self.robot is None:
            return
        best = INF
        if self.v_bot >= 0:
            best = float(self._robot_edge(self.robot, np.array([self.v_bot]))[0]) + float(
                self.lmc[self.v_bot]
            )
        bound(best)

    # ------------------------------------------------------------ changes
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
        """General edge-cost changes (section 2.8): falls like removals, parent rises orphan.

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
        (``lazy_refresh``, module notes "Lazy refresh"): it takes at least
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


# ---------------------------------------------------------------- results
@dataclass(frozen=True)
class PathParts:
    """A timed path's cost and its parts: ``length`` (m), ``duration`` (s), the
    unweighted ``prediction`` and ``proxemic`` integrals (s), and the ``cost`` the
    planner minimises (its edge costs summed)."""

    length: float
    duration: float
    prediction: float
    proxemic: float
    cost: float


@dataclass(frozen=True, eq=False)
class TimedPath:
    """A timed path for the tracker, with its cost parts.

    ``positions`` (N, 2) m and ``times`` (N,) s on the caller's clock, the first
    row the robot's pose at the call. ``valid`` is False when no path to the
    goal is known: then the path holds the robot where it is. ``parts_of`` is the
    :class:`PathParts` or a function that computes them: the replanner hands a function
    (the report integrates the people terms at a fine step, and the tracker never reads
    them), which :attr:`parts` calls once, on first access.
    """

    positions: NDArray[np.float64]
    times: NDArray[np.float64]
    parts_of: PathParts | Callable[[], PathParts] = field(repr=False)
    valid: bool = True
    stats: dict[str, Any] = field(default_factory=dict)

    @functools.cached_property
    def parts(self) -> PathParts:
        """The cost parts (computed on first access)."""
        parts = self.parts_of
        return parts if isinstance(parts, PathParts) else parts()

    # Typed forwards to the parts (the attributes TimedPath had before they were lazy).
    @property
    def length(self) -> float:
        """Length in the plane, m."""
        return self.parts.length

    @property
    def duration(self) -> float:
        """Last time minus first, s (0 in the plane)."""
        return self.parts.duration

    @property
    def prediction(self) -> float:
        """Integral of the predicted probability of meeting someone, s (unweighted)."""
        return self.parts.prediction

    @property
    def proxemic(self) -> float:
        """Integral of the proxemic cost, s (unweighted)."""
        return self.parts.proxemic

    @property
    def cost(self) -> float:
        """The cost the planner minimises, summed over the path's edges."""
        return self.parts.cost

    def cost_breakdown(self, prediction_weight: float, proxemic_weight: float) -> CostBreakdown:
        """The parts as :class:`CostBreakdown` (weighted people parts; total in seconds)."""
        return CostBreakdown(
            length=self.length,
            prediction=prediction_weight * self.prediction,
            proxemic=proxemic_weight * self.proxemic,
            total=self.cost,
        )


def _path_parts(space: PlaneSpace | SpaceTimeSpace, states: NDArray) -> PathParts:
    """The parts of the path through ``states`` under ``space``'s edge costs."""
    A, B = states[:-1], states[1:]
    if not len(A):
        return PathParts(0.0, 0.0, 0.0, 0.0, 0.0)
    parts = space.edge_parts(A, B)
    zero = np.zeros(1)
    return PathParts(
        length=float(parts["length"].sum()),
        duration=float(states[-1, 2] - states[0, 2]) if space.dim == 3 else 0.0,
        prediction=float(parts.get("prediction", zero).sum()),
        proxemic=float(parts.get("proxemic", zero).sum()),
        cost=float(space.parts_cost(parts)[0].sum()),  # integrated once
    )


def _path_from_states(
    space: PlaneSpace | SpaceTimeSpace, states: NDArray, valid: bool, stats: dict
) -> TimedPath:
    """A :class:`TimedPath` through ``states``. Its parts are computed from ``space`` on
    first access, so ``space`` must not change afterwards (the replanner hands a copy)."""
    times = states[:, 2] if space.dim == 3 else np.full(len(states), np.nan)
    states = states.copy()
    return TimedPath(
        positions=states[:, :2].copy(),
        times=times.copy(),
        parts_of=functools.partial(_path_parts, space, states),
        valid=valid,
        stats=stats,
    )


# -------------------------------------------------------------- replanner
# Travel time telescopes (a direct motion to a node arrives when the path through the
# nodes before it does), so joins tie up to rounding unless people costs differ.
_JOIN_TIE = 1e-6


def _last_least(total: NDArray[np.float64]) -> int | None:
    """The last index within ``_JOIN_TIE`` of the least finite ``total``; None if none is
    finite (the join's choice, module notes "Joining the path")."""
    best = float(np.min(total))
    if not math.isfinite(best):
        return None
    return int(np.flatnonzero(total <= best + _JOIN_TIE)[-1])


class RRTXReplanner:
    """RRTX in (x, y, t) among predicted people, driven by the simulator.

    Parameters
    ----------
    grid : OccupancyGrid
        The static map.
    goal : array_like
        Goal position ``(x, y)`` (a yaw, if given, is ignored).
    robot_radius : float
        Radius of the robot's disc, m.
    config : RRTXConfig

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
        robot_radius: float = 0.35,
        config: RRTXConfig | None = None,
    ) -> None:
        self.cfg = config or RRTXConfig(space="xyt")
        self.grid = grid
        self.goal = np.asarray(goal, dtype=float).reshape(-1)[:2].copy()
        self.robot_radius = float(robot_radius)
        self.rng = np.random.default_rng(self.cfg.seed)
        self.space = SpaceTimeSpace(
            grid,
            robot_radius,
            v_max=self.cfg.v_max,
            prediction_weight=self.cfg.prediction_weight,
            proxemic_weight=self.cfg.proxemic_weight,
            goal_xy=self.goal,
        )
        if not self.space.state_free(np.array([*self.goal, 0.0])):
            raise GoalOccupied(
                f"goal ({self.goal[0]:g}, {self.goal[1]:g}) is in collision for robot radius "
                f"{robot_radius:g} m on map {grid.name}"
            )
        self.tree: RRTX | None = None
        self._last_goal_t = -INF
        self._last_t = -INF
        self.updates = 0
        self._committed: NDArray[np.float64] | None = None  # states of the last path
        self._heading: float | None = None  # the chair's yaw at the last update
        #: The time window in use, s: ``config.time_horizon``, or wider from the first
        #: update on with ``config.horizon_slack``.
        self.time_horizon = self.cfg.time_horizon
        # The static map's shortest path from a pose: (pose, length or None, why none).
        self._static: tuple[NDArray[np.float64], float | None, str] | None = None

    def _people_cost(self, people: Pedestrians | None, t: float) -> PeopleCost | None:
        if people is None or len(people) == 0:
            return None
        return PeopleCost(
            people,
            t0=t,
            robot_radius=self.robot_radius,
            horizon=self.cfg.prediction_horizon,
            fade=self.cfg.prediction_fade,
            standing_max_std=self.cfg.standing_max_std,
            max_std=self.cfg.people_max_std,
            cost_dt=self.cfg.cost_dt,
            probability_floor=self.cfg.probability_floor,
            proxemic_cutoff=self.cfg.proxemic_cutoff,
            model=LinearHumanModel(speed="observed", noise="continuous"),
        )

    def _add_goal_nodes(self, t: float) -> None:
        assert self.tree is not None
        step = self.cfg.goal_dt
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
            ``stats["prediction_age"]``; module notes, "Keeping a prediction").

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
        if self.tree is None and self.cfg.horizon_slack is not None:
            self.time_horizon = _window(self.cfg, self._static_path(pose[:2])[0])
        sp = self.space
        sp.t_now, sp.t_max, sp.start_xy = float(t), float(t) + self.time_horizon, pose[:2]
        before = _counts(self.tree)
        fresh = self._people_cost(people, t)
        refreshed = True
        if self.tree is None:
            sp.people_cost = fresh
            self.tree = RRTX(sp, None, self.cfg, self.rng)
            self._add_goal_nodes(t)
            self.tree.set_robot(pose)
            samples = self.cfg.initial_samples
        else:
            self.tree.prune_before(float(t))
            if self.cfg.cone_prune is not None:
                self.tree.prune_unreachable(pose, self.cfg.cone_prune)
            self._add_goal_nodes(t)
            old = sp.people_cost
            refreshed = not self.prediction_still_holds(old, fresh, t)
            if refreshed:
                sp.people_cost = fresh
                boxes = (
                    []
                    if fresh is None
                    else fresh.reach_boxes(
                        t, sp.t_max, self.tree.max_edge_xy, self.tree.max_edge_dt
                    )
                )
                if old is not None or fresh is not None:
                    self.tree.refresh_people_costs(boxes)
            samples = self.cfg.samples_per_update
        tree = self.tree
        start = self._snap(pose)
        tree.set_robot(start)
        t_grow = time.perf_counter()
        seeded = self._seed_straight(start) if self.cfg.seed_straight else 0
        tree.grow(samples)
        tree.set_robot(start)
        self.updates += 1
        self._last_t = float(t)
        stats = _diff(before, _counts(tree))
        kept = sp.people_cost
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
        states = self._states(pose, start)
        cost = None
        if states is not None and start is pose:
            states, cost = self.fastest_timing(states, stats, "new")
        # A snapped start's first leg is inside the margin by design: no comparison then.
        if states is not None and self.cfg.commit_margin is not None and start is pose:
            states = self._commit(pose, states, stats, cost)
        self._committed = states
        return self._result(pose, stats, start, states)

    def _states(self, pose: NDArray, start: NDArray) -> NDArray[np.float64] | None:
        """The tree's path from ``pose`` as states (None: no path, or the final leg)."""
        tree = self.tree
        assert tree is not None
        if tree.v_bot < 0 or np.hypot(*(pose[:2] - self.goal)) <= self.cfg.goal_tolerance:
            return None
        nodes = np.array(tree.tree_path(tree.v_bot), dtype=np.int64)
        if start is pose and self.cfg.join_path:
            nodes = nodes[self.join_index(pose, nodes) :]
        head = pose[None] if start is pose else np.vstack([pose, start])
        return np.vstack([head, tree.X[nodes]])

    def join_index(self, pose: NDArray, nodes: NDArray[np.int64]) -> int:
        """Where the robot joins the tree path ``nodes`` (module notes, "Joining the path"):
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
        rate or a heading (module notes, "Joining the path")."""
        rate, heading = self.cfg.join_turn_rate, self._heading
        if rate is None or heading is None or len(targets) == 0:
            return np.zeros(len(targets))
        d = targets[:, :2] - pose[:2]
        off = np.arctan2(d[:, 1], d[:, 0]) - heading
        return np.abs((off + math.pi) % (2.0 * math.pi) - math.pi) / rate

    def retimed_previous(self, pose: NDArray) -> NDArray[np.float64] | None:
        """The previous path from ``pose`` (module notes, "Commitment"), or None.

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
        late = gap / self.cfg.v_max - (rest[0, 2] - pose[2])
        if late > 0:
            rest = rest.copy()
            rest[:, 2] += late * (1.0 + 1e-9) + 1e-9  # a hair slower: admissible
        return np.vstack([pose[None], rest])

    def join_states(self, states: NDArray) -> NDArray[np.float64]:
        """``states`` (from the pose, ``states[0]``) joined from the pose straight to the
        state ``j`` that minimises the direct motion's cost plus the cost of the rest from
        ``j``, the last such state within ``_JOIN_TIE`` s (module notes, "Joining the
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
        throughout (module notes, "Re-timing the route"); waits in place are dropped.
        None when the route does not move."""
        P = states[:, :2]
        keep = np.concatenate([[True], np.hypot(*np.diff(P, axis=0).T) > 1e-9])
        P = P[keep]
        if len(P) < 2:
            return None
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(P, axis=0).T))])
        # A hair slower than the speed, so every leg is admissible despite rounding.
        t = states[0, 2] + along / (fraction * self.cfg.v_max) * (1.0 + 1e-9)
        t[1:] += 1e-9 * np.arange(1, len(t))
        return np.column_stack([P, t])

    def fastest_timing(
        self, states: NDArray, stats: dict, name: str
    ) -> tuple[NDArray[np.float64], float | None]:
        """The cheapest of ``states`` and its route re-timed at each of ``retime_speeds``
        (exact costs under the prediction in use; ``stats[name + "_retimed"]`` says which
        fraction won, 0 for the path as it was), and its cost (None, not computed,
        without ``retime_speeds``)."""
        if not self.cfg.retime_speeds:
            return states, None
        best, best_cost, won = states, self.path_cost(states), 0.0
        for f in self.cfg.retime_speeds:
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
        more than ``commit_margin`` (module notes, "Commitment"); ``new_cost`` is the
        tree path's cost when already known."""
        if new_cost is None:
            new_cost = self.path_cost(states)
        old = self.retimed_previous(pose)
        if old is not None and self.cfg.join_path:
            old = self.join_states(old)
        old_cost = INF
        if old is not None:
            old, known = self.fastest_timing(old, stats, "previous")
            old_cost = self.path_cost(old) if known is None else known
        stats.update(committed=False, new_cost=new_cost, previous_cost=old_cost)
        if old is not None and math.isfinite(old_cost):
            assert self.cfg.commit_margin is not None
            if not new_cost < old_cost - self.cfg.commit_margin:
                stats["committed"] = True
                return old
        return states

    def _seed_straight(self, start: NDArray) -> int:
        """Insert the top-speed straight line from ``start`` to the goal as a chain of states
        (module notes, "Seeding the lower face"); returns how many were inserted."""
        tree, sp, cfg = self.tree, self.space, self.cfg
        assert tree is not None
        d = float(np.hypot(*(self.goal - start[:2])))
        if d <= cfg.goal_tolerance or start[2] + d / cfg.v_max > sp.t_max:
            return 0
        if tree.n_alive >= cfg.max_nodes + 1:
            return 0
        if not sp.checker.segments_free(start[None, :2], self.goal[None, :2])[0]:
            return 0
        r = tree.radius()
        spacing = 0.7 * r / math.sqrt(2.0)  # key length of a top-speed hop of this length
        k = max(math.ceil(d / spacing), 1)
        room = cfg.max_nodes + 1 - tree.n_alive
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

    def _snap(self, pose: NDArray) -> NDArray[np.float64]:
        """The state to plan from: ``pose`` if free, else the nearest free position within
        ``start_snap`` at ``t + distance / v_max`` (module notes, "A pose near a wall")."""
        sp, reach = self.space, self.cfg.start_snap
        if reach <= 0 or sp.state_free(pose):
            return pose
        if not self.grid.is_free(pose[None, :2], 0.0, sp.unknown)[0]:
            return pose  # in the wall itself: not valid (documented)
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
            return pose
        j = int(np.flatnonzero(free)[np.argmin(d[free])])
        return np.array([cand[j, 0], cand[j, 1], pose[2] + d[j] / self.cfg.v_max])

    def prediction_still_holds(
        self, kept: PeopleCost | None, fresh: PeopleCost | None, t: float
    ) -> bool:
        """Whether the kept people prediction may stand in for the fresh one at ``t``.

        The rule (module notes, "Keeping a prediction"): the same people (ids, radii,
        walking or standing), ``t - kept.t0 <= prediction_max_age``, and every person's
        predicted mean, at every time from ``t`` to the end of the kept horizon, within
        ``prediction_tolerance`` of the fresh prediction's (:meth:`PeopleCost.mean_deviation`,
        exact). A tolerance of 0 refreshes at every call.
        """
        cfg = self.cfg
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
        self,
        pose: NDArray,
        stats: dict,
        start: NDArray | None = None,
        states: NDArray | None = None,
    ) -> TimedPath:
        space = self._report_space()
        if states is not None:
            if self.tree is not None and self.tree.v_bot >= 0:
                stats["tree_cost"] = float(self.tree.lmc[self.tree.v_bot])
            return _path_from_states(space, states, True, stats)
        return self._path(pose, stats, pose if start is None else start, space)

    def _report_space(self) -> SpaceTimeSpace:
        """A shallow copy of the space whose people cost integrates at the report's fine
        step, without truncation (the planning space keeps changing; this one does not)."""
        report = copy.copy(self.space)
        planning = self.space.people_cost
        if planning is not None:
            report.people_cost = dataclasses.replace(
                planning, cost_dt=self.cfg.report_dt, probability_floor=0.0
            )
        return report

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
        cfg, window = self.cfg, self.time_horizon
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

    def _path(self, pose: NDArray, stats: dict, start: NDArray, space: SpaceTimeSpace) -> TimedPath:
        tree = self.tree
        assert tree is not None
        if np.hypot(*(pose[:2] - self.goal)) <= self.cfg.goal_tolerance:
            dt = max(float(np.hypot(*(pose[:2] - self.goal))) / self.cfg.v_max, 1e-3)
            states = np.array([pose, [*self.goal, pose[2] + dt]])
            return _path_from_states(space, states, True, stats)
        if tree.v_bot < 0:
            stats["reason"] = self.no_path_reason(pose)
            hold = np.array([pose, [pose[0], pose[1], pose[2] + self.time_horizon]])
            return _path_from_states(space, hold, False, stats)
        nodes = tree.tree_path(tree.v_bot)
        head = pose[None] if start is pose else np.vstack([pose, start])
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


def _window(cfg: RRTXConfig, length: float | None) -> float:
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


# ----------------------------------------------------------- registry planner
@register_planner(
    "rrtx", RRTXConfig, summary="RRTX: goal-rooted replanning tree (x, y) or (x, y, t)"
)
class RRTXPlanner:
    """One-shot RRTX for the registry: static (x, y), or (x, y, t) with no people.

    ``problem.max_iterations`` samples (default ``config.initial_samples``),
    optionally cut by ``problem.time_limit``; the path is the tree path from
    the start to the goal. ``problem.cost`` (per metre) is part of the edge
    cost in the plane.
    """

    name = "rrtx"

    def __init__(self, config: RRTXConfig | None = None) -> None:
        self.config = config or RRTXConfig()

    def plan(self, problem: Problem) -> PlanResult:
        """Solve ``problem`` or raise :class:`NoValidPathFound` / :class:`PlannerTimedOut`."""
        t_start = time.perf_counter()
        problem.check_endpoints()
        cfg = self.config
        rng = np.random.default_rng(problem.seed)
        start, goal = problem.start[:2], problem.goal[:2]
        samples = problem.max_iterations or cfg.initial_samples
        deadline = None if problem.time_limit is None else t_start + problem.time_limit
        if cfg.space == "xy":
            space: PlaneSpace | SpaceTimeSpace = PlaneSpace(
                problem.grid, problem.robot_radius, problem.unknown, cost_layer=problem.cost
            )
            tree = RRTX(space, goal, cfg, rng)
            pose = start.copy()
        else:
            window = cfg.time_horizon
            if cfg.horizon_slack is not None:  # no static path: RRTX says so below
                length, _ = _static_length(problem.grid, start, goal, problem.robot_radius,
                                           problem.unknown)  # fmt: skip
                window = _window(cfg, length)
            space = SpaceTimeSpace(
                problem.grid,
                problem.robot_radius,
                problem.unknown,
                v_max=cfg.v_max,
                t_now=0.0,
                t_max=window,
                start_xy=start,
                goal_xy=goal,
            )
            tree = RRTX(space, None, cfg, rng)
            for tk in np.arange(cfg.goal_dt, window + 1e-9, cfg.goal_dt):
                tree.insert_goal_node([goal[0], goal[1], float(tk)])
            pose = np.array([start[0], start[1], 0.0])
        tree.set_robot(pose)
        tree.grow(samples, deadline)
        tree.set_robot(pose)
        elapsed = time.perf_counter() - t_start
        if tree.v_bot < 0:
            err = (
                PlannerTimedOut if deadline and time.perf_counter() > deadline else NoValidPathFound
            )
            raise err(
                f"rrtx found no path from ({start[0]:g}, {start[1]:g}) to ({goal[0]:g}, "
                f"{goal[1]:g}) on map {problem.grid.name} with {tree.n_alive - 1} nodes "
                f"after {tree.counters.samples} samples"
            )
        states = np.vstack([pose[None], tree.X[tree.tree_path(tree.v_bot)]])
        parts = space.edge_parts(states[:-1], states[1:])
        stats = PlanStats(
            "rrtx",
            elapsed,
            iterations=tree.counters.samples,
            tree_size=tree.n_alive - 1,
            seed=problem.seed,
            extra={"radius": tree.radius(), "space": cfg.space},
        )
        if cfg.space == "xy":
            cost = CostBreakdown(float(parts["length"].sum()), crowd=float(parts["crowd"].sum()))
            return PlanResult(states, cost, stats)
        duration = float(states[-1, 2] - states[0, 2])
        cost = CostBreakdown(float(parts["length"].sum()), total=duration)
        return PlanResult(states[:, :2], cost, stats, time=states[:, 2])
