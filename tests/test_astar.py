"""Grid A*: optimality against scipy, hand-made cases, shortcutting, real ROS maps.

Every check here is independent of the planner's own code: the reference
graph is rebuilt with numpy and solved by ``scipy.sparse.csgraph``; paths are
checked for collision with shapely boxes and a scipy distance transform, not
with ``crowdplan.maps.collision``; reachability on real maps comes from a
4-connected labelling (with no corner cutting, a diagonal step can always be
replaced by two cardinal steps, so the 8-connected graph has the same
components).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.typing import NDArray
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from crowdplan.core import (
    GoalOccupied,
    GoalOutsideMapBounds,
    NoValidPathFound,
    PlannerTimedOut,
    StartOccupied,
    StartOutsideMapBounds,
)
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.planners import astar as astar_mod
from crowdplan.planners import available_planners, make_planner
from crowdplan.planners.astar import AStar, AStarConfig, astar_grid, clear_workspace
from crowdplan.planners.base import Problem

ROSMAPS = sorted((Path(__file__).parent / "data" / "rosmaps").glob("*.yaml"))
SQRT2 = math.sqrt(2.0)
RTOL = 1e-9  # floating-point summation order only


# ------------------------------------------------------------ the reference
def reference_graph(blocked: NDArray[np.bool_], cost: NDArray[np.float64] | None) -> csr_matrix:
    """The 8-connected, no-corner-cutting graph with the documented edge costs."""
    h, w = blocked.shape
    free = ~blocked
    c = np.zeros((h, w)) if cost is None else cost
    idx = np.arange(h * w).reshape(h, w)
    rows, cols, vals = [], [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx == 0 and dy == 0:
                continue
            # source cells (ix, iy) whose neighbour (ix + dx, iy + dy) is in the grid
            xs = slice(max(0, -dx), w - max(0, dx))
            ys = slice(max(0, -dy), h - max(0, dy))
            xd = slice(max(0, dx), w - max(0, -dx))
            yd = slice(max(0, dy), h - max(0, -dy))
            ok = free[ys, xs] & free[yd, xd]
            if dx != 0 and dy != 0:  # both side cells must be free (no corner cutting)
                ok &= free[ys, xd] & free[yd, xs]
            step = SQRT2 if dx != 0 and dy != 0 else 1.0
            weight = step * (1.0 + 0.5 * (c[ys, xs] + c[yd, xd]))
            rows.append(idx[ys, xs][ok])
            cols.append(idx[yd, xd][ok])
            vals.append(weight[ok])
    return csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(h * w, h * w)
    )


def reference_cost(blocked, cost, start, goal) -> float:
    graph = reference_graph(blocked, cost)
    w = blocked.shape[1]
    dist = dijkstra(graph, indices=start[1] * w + start[0])
    return float(dist[goal[1] * w + goal[0]])


def path_cost_in_graph(graph: csr_matrix, cells: NDArray[np.int64], w: int) -> float:
    """Sum of the reference edge weights along a cell path; inf if a step is not an edge."""
    flat = cells[:, 1] * w + cells[:, 0]
    weights = np.asarray(graph[flat[:-1], flat[1:]]).ravel()
    return float(np.inf) if np.any(weights == 0) else float(weights.sum())


# ------------------------------------------------- independent collision check
def unsafe_cells(grid: OccupancyGrid, radius: float) -> NDArray[np.bool_]:
    """Cells whose centre is within ``radius`` of an obstacle cell centre or of the outside."""
    obstacle = (grid.data >= grid.lethal_threshold) | (grid.data < 0)
    free = np.pad(~obstacle, 1, constant_values=False)  # the ring outside the map is obstacle
    dist = ndimage.distance_transform_edt(free)[1:-1, 1:-1] * grid.resolution
    return dist <= radius + 1e-9


def segments_hit(grid: OccupancyGrid, unsafe: NDArray[np.bool_], xy: NDArray[np.float64]) -> int:
    """Number of polyline segments that intersect (or touch) the square of an unsafe cell.

    Cells outside the map count as unsafe: the mask is padded with a ring of
    unsafe cells, which any segment leaving the map must cross.
    """
    padded = np.pad(unsafe, 1, constant_values=True)
    uv = grid.world_to_grid(xy) + 1.0  # padded grid coordinates
    hits = 0
    for a, b in itertools.pairwise(uv):
        x0, y0 = np.maximum(np.floor(np.minimum(a, b)).astype(int) - 1, 0)
        x1, y1 = np.floor(np.maximum(a, b)).astype(int) + 1
        iy, ix = np.nonzero(padded[y0 : y1 + 1, x0 : x1 + 1])
        if len(ix) == 0:
            continue
        gx, gy = ix + x0, iy + y0
        boxes = shapely.box(gx, gy, gx + 1.0, gy + 1.0)
        line = shapely.LineString([a, b]) if np.any(a != b) else shapely.Point(a)
        hits += int(np.any(shapely.intersects(boxes, line)))
    return hits


# ---------------------------------------------------------------- strategies
@st.composite
def grid_queries(draw, max_side: int = 12, with_cost: bool = True):
    h = draw(st.integers(1, max_side))
    w = draw(st.integers(1, max_side))
    density = draw(st.sampled_from([0.0, 0.15, 0.3, 0.45]))
    noise = draw(arrays(np.float64, (h, w), elements=st.floats(0, 1)))
    blocked = noise < density
    start = (draw(st.integers(0, w - 1)), draw(st.integers(0, h - 1)))
    goal = (draw(st.integers(0, w - 1)), draw(st.integers(0, h - 1)))
    blocked[start[1], start[0]] = False
    blocked[goal[1], goal[0]] = False
    cost = None
    if with_cost and draw(st.booleans()):
        cost = draw(
            arrays(
                np.float64,
                (h, w),
                elements=st.one_of(st.just(0.0), st.floats(0, 20, allow_subnormal=False)),
            )
        )
    return blocked, cost, start, goal


# ------------------------------------------------------- optimality vs scipy
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(query=grid_queries(), tie_break=st.sampled_from(["max_g", "min_g"]))
def test_cost_equals_scipy_shortest_path(query, tie_break):
    blocked, cost, start, goal = query
    expected = reference_cost(blocked, cost, start, goal)
    found = astar_grid(blocked, start, goal, cost, tie_break=tie_break)
    if not np.isfinite(expected):
        assert found is None
        return
    assert found is not None
    assert found.cost == pytest.approx(expected, rel=RTOL, abs=1e-12)
    cells = found.cells
    assert tuple(cells[0]) == start and tuple(cells[-1]) == goal
    graph = reference_graph(blocked, cost)
    # the path is made of edges of the reference graph and costs what A* says
    if len(cells) > 1:
        walked = path_cost_in_graph(graph, cells, blocked.shape[1])
        assert walked == pytest.approx(found.cost, rel=RTOL)
    else:
        assert found.cost == 0.0


def test_medium_random_map_with_cost_matches_scipy():
    # large enough for the heap to grow past its first allocation
    rng = np.random.default_rng(7)
    blocked = rng.random((160, 140)) < 0.3
    cost = rng.random((160, 140)) * 3.0
    start, goal = (0, 0), (139, 159)
    blocked[0, 0] = blocked[159, 139] = False
    clear_workspace()
    for c in (None, cost):
        expected = reference_cost(blocked, c, start, goal)
        for tie_break in ("max_g", "min_g"):
            found = astar_grid(blocked, start, goal, c, tie_break=tie_break)
            assert found is not None
            assert found.cost == pytest.approx(expected, rel=RTOL)


# ------------------------------------------------------------ hand-made cases
def test_no_corner_cutting_through_a_diagonal_gap():
    blocked = np.array([[False, True], [True, False]])  # only a diagonal joins the two
    assert astar_grid(blocked, (0, 0), (1, 1)) is None
    assert reference_cost(blocked, None, (0, 0), (1, 1)) == np.inf


def test_diagonal_beside_a_blocked_cell_is_forbidden():
    blocked = np.zeros((3, 3), bool)
    blocked[0, 1] = True  # cell (1, 0), east of the start
    found = astar_grid(blocked, (0, 0), (1, 1))
    assert found.cells.tolist() == [[0, 0], [0, 1], [1, 1]]
    assert found.cost == 2.0


def test_open_grid_octile_length_and_few_expansions():
    blocked = np.zeros((60, 80), bool)
    found = astar_grid(blocked, (2, 3), (70, 40))
    assert found.cost == pytest.approx(31 + 37 * SQRT2, rel=1e-12)
    # ties broken towards the deeper node: little more than the path is expanded
    assert found.expansions <= 2 * len(found.cells)


def grid_with_wall() -> OccupancyGrid:
    data = np.zeros((20, 30), np.int8)
    data[0:15, 12] = 100  # a wall from the bottom, open at the top
    return OccupancyGrid(data, resolution=0.1, name="wall-map")


def test_plan_result_endpoints_and_cell_centres():
    grid = grid_with_wall()
    start, goal = np.array([0.234, 0.512]), np.array([2.71, 0.33])
    result = AStar().plan(Problem(grid, start=start, goal=goal))
    assert np.array_equal(result.positions[0], start)
    assert np.array_equal(result.positions[-1], goal)
    inner = result.positions[1:-1]
    centres = grid.cell_to_world(grid.world_to_cell(inner))
    np.testing.assert_allclose(inner, centres, atol=1e-12)
    assert result.stats.planner == "astar"
    assert result.stats.expansions > 0
    assert result.cost.crowd == 0.0
    assert result.cost.total == pytest.approx(result.cost.length)
    # goes around the top of the wall
    assert result.positions[:, 1].max() > 1.5


def test_unreachable_raises_no_valid_path_found_naming_start_goal_map():
    data = np.zeros((10, 10), np.int8)
    data[:, 5] = 100
    grid = OccupancyGrid(data, resolution=1.0, name="split-map")
    with pytest.raises(
        NoValidPathFound, match=r"start \(1\.5, 1\.5\).*goal \(8\.5, 8\.5\).*split-map"
    ):
        AStar().plan(Problem(grid, start=(1.5, 1.5), goal=(8.5, 8.5)))


@pytest.mark.parametrize(
    ("start", "goal", "error"),
    [
        ((-0.5, 1.0), (2.5, 1.0), StartOutsideMapBounds),
        ((0.5, 1.0), (3.5, 9.0), GoalOutsideMapBounds),
        ((1.25, 0.5), (2.5, 1.0), StartOccupied),
        ((0.3, 0.3), (1.25, 1.0), GoalOccupied),
    ],
)
def test_endpoint_errors(start, goal, error):
    grid = grid_with_wall()
    with pytest.raises(error):
        AStar().plan(Problem(grid, start=start, goal=goal))


def test_inflation_blocks_narrow_gap():
    data = np.zeros((21, 21), np.int8)
    data[:, 10] = 100
    data[10, 10] = 0  # a one-cell gap
    grid = OccupancyGrid(data, resolution=0.1)
    problem = dict(start=(0.25, 1.05), goal=(1.85, 1.05))
    assert len(AStar().plan(Problem(grid, **problem)).positions) > 2
    with pytest.raises(NoValidPathFound):
        AStar().plan(Problem(grid, robot_radius=0.1, **problem))


def test_cost_layer_makes_a_detour():
    data = np.zeros((15, 30), np.int8)
    grid = OccupancyGrid(data, resolution=0.1)
    cost = np.zeros((15, 30))
    cost[0:12, 14:16] = 50.0  # an expensive band, free of cost near the top
    problem = dict(start=(0.25, 0.35), goal=(2.75, 0.35))
    plain = AStar().plan(Problem(grid, **problem))
    assert plain.positions[:, 1].max() < 0.4  # straight along the bottom
    detour = AStar().plan(Problem(grid, cost=cost, **problem))
    cells = grid.world_to_cell(detour.positions)
    assert np.all(cost[cells[:, 1], cells[:, 0]] == 0.0)
    assert detour.cost.crowd == pytest.approx(0.0, abs=1e-12)
    assert detour.cost.length > plain.cost.length
    blocked = grid.inflated_mask(0.0)
    s, g = grid.world_to_cell([problem["start"], problem["goal"]])
    expected = reference_cost(blocked, cost, tuple(s), tuple(g)) * grid.resolution
    assert detour.cost.total == pytest.approx(expected, rel=RTOL)


def test_cost_parts_add_up_with_a_cost_layer():
    rng = np.random.default_rng(3)
    grid = OccupancyGrid(np.zeros((25, 25), np.int8), resolution=0.2)
    cost = rng.random((25, 25))
    result = AStar().plan(Problem(grid, start=(0.3, 0.3), goal=(4.7, 3.9), cost=cost))
    c = result.cost
    assert c.crowd > 0
    assert c.length + c.crowd == pytest.approx(c.total, rel=1e-12)


def test_start_and_goal_in_the_same_cell():
    grid = grid_with_wall()
    result = AStar().plan(Problem(grid, start=(0.51, 0.52), goal=(0.58, 0.55)))
    assert result.positions.tolist() == [[0.51, 0.52], [0.58, 0.55]]
    assert result.cost.total == 0.0


def test_expansion_budget_raises_timed_out():
    grid = grid_with_wall()
    with pytest.raises(PlannerTimedOut):
        AStar().plan(Problem(grid, start=(0.25, 0.25), goal=(2.75, 0.25), max_iterations=5))


def test_registry():
    assert "astar" in available_planners()
    planner = make_planner("astar", shortcut=True, tie_break="min_g")
    assert isinstance(planner, AStar) and planner.config == AStarConfig(True, "min_g")
    with pytest.raises(ValueError):
        AStarConfig(tie_break="random")


# ------------------------------------------------------------- the workspace
def test_workspace_follows_changes_of_a_writable_mask():
    blocked = np.zeros((5, 7), bool)
    first = astar_grid(blocked, (0, 2), (6, 2))
    blocked[:, 3] = True  # changed in place: the next query must see the wall
    assert first is not None and astar_grid(blocked, (0, 2), (6, 2)) is None
    blocked[4, 3] = False  # a gap in the top row
    assert astar_grid(blocked, (0, 2), (6, 2)).cost == pytest.approx(2 + 4 * SQRT2)


def test_workspace_alternating_maps_and_tag_wraparound():
    rng = np.random.default_rng(11)
    masks = [rng.random((30, 40)) < 0.3, rng.random((41, 23)) < 0.2]
    for m in masks:
        m[0, 0] = m[-1, -1] = False
        m.setflags(write=False)
    ends = [((0, 0), (39, 29)), ((0, 0), (22, 40))]
    expected = [reference_cost(m, None, *e) for m, e in zip(masks, ends, strict=True)]
    for rep in range(6):
        if rep == 3:  # force the tag counter to wrap
            astar_mod._WORKSPACE.tag = astar_mod._MAX_TAG - 1
        for m, e, x in zip(masks, ends, expected, strict=True):
            found = astar_grid(m, *e)
            assert (found is None) == (not np.isfinite(x))
            if found is not None:
                assert found.cost == pytest.approx(x, rel=RTOL)


# ----------------------------------------------------------------- shortcuts
def plan_both(grid, start, goal, radius=0.0, cost=None):
    problem = Problem(grid, start=start, goal=goal, robot_radius=radius, cost=cost)
    return AStar().plan(problem), AStar(AStarConfig(shortcut=True)).plan(problem)


@st.composite
def shortcut_queries(draw):
    blocked, cost, start, goal = draw(grid_queries(max_side=16))
    data = np.where(blocked, 100, 0).astype(np.int8)
    grid = OccupancyGrid(data, resolution=0.5)
    offset = draw(arrays(np.float64, (2, 2), elements=st.floats(0.05, 0.95)))
    xy = (np.array([start, goal], float) + offset) * 0.5
    return grid, xy[0], xy[1], cost


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(query=shortcut_queries())
def test_shortcut_never_adds_collision_nor_cost(query):
    grid, start, goal, cost = query
    try:
        plain, short = plan_both(grid, start, goal, cost=cost)
    except NoValidPathFound:
        return
    unsafe = unsafe_cells(grid, 0.0)
    assert segments_hit(grid, unsafe, plain.positions) == 0
    assert segments_hit(grid, unsafe, short.positions) == 0
    assert short.cost.total <= plain.cost.total * (1 + 1e-12) + 1e-12
    assert len(short.positions) <= len(plain.positions)
    assert np.array_equal(short.positions[[0, -1]], plain.positions[[0, -1]])
    if cost is None:
        assert short.cost.total == pytest.approx(short.cost.length)


def test_shortcut_straightens_an_open_path():
    grid = OccupancyGrid(np.zeros((40, 40), np.int8), resolution=0.1)
    plain, short = plan_both(grid, (0.25, 0.25), (3.55, 1.45))
    assert len(short.positions) == 2
    assert short.cost.length == pytest.approx(math.hypot(3.3, 1.2), rel=1e-12)
    assert short.cost.length < plain.cost.length


def test_shortcut_keeps_clear_of_inflated_corner():
    grid = grid_with_wall()
    plain, short = plan_both(grid, (0.25, 0.25), (2.75, 0.25), radius=0.15)
    unsafe = unsafe_cells(grid, 0.15)
    assert segments_hit(grid, unsafe, plain.positions) == 0
    assert segments_hit(grid, unsafe, short.positions) == 0
    assert 2 < len(short.positions) < len(plain.positions)


# ---------------------------------------------------------- real ROS maps
@pytest.fixture(scope="module")
def load_ros_map():
    ros = pytest.importorskip("crowdplan.maps.ros")
    return ros.load_ros_map


@pytest.mark.parametrize("yaml_path", ROSMAPS, ids=[p.stem for p in ROSMAPS])
def test_real_ros_map_paths_are_collision_free(yaml_path, load_ros_map):
    radius, n_pairs = 0.3, 100
    grid = load_ros_map(yaml_path)
    unsafe = unsafe_cells(grid, radius)
    labels, _ = ndimage.label(~grid.inflated_mask(radius))  # 4-connected
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    main = int(np.argmax(sizes))
    iy, ix = np.nonzero(labels == main)
    rng = np.random.default_rng(sum(map(ord, yaml_path.stem)))
    pick = rng.integers(0, len(ix), size=(n_pairs, 2))
    jitter = rng.uniform(0.1, 0.9, size=(n_pairs, 2, 2))
    plain_planner, short_planner = AStar(), AStar(AStarConfig(shortcut=True))
    for k in range(n_pairs):
        cells = np.array([[ix[pick[k, 0]], iy[pick[k, 0]]], [ix[pick[k, 1]], iy[pick[k, 1]]]])
        start, goal = grid.grid_to_world(cells + jitter[k])
        problem = Problem(grid, start=start, goal=goal, robot_radius=radius)
        plain = plain_planner.plan(problem)
        short = short_planner.plan(problem)
        assert segments_hit(grid, unsafe, plain.positions) == 0, (yaml_path.name, k)
        assert segments_hit(grid, unsafe, short.positions) == 0, (yaml_path.name, k)
        assert short.cost.total <= plain.cost.total * (1 + 1e-12)
    # a free cell of another component is unreachable
    others = np.nonzero((labels != main) & (labels > 0))
    if len(others[0]):
        cell = np.array([[others[1][0], others[0][0]]]) + 0.5
        far = grid.grid_to_world(cell)[0]
        start = grid.grid_to_world(np.array([[ix[0], iy[0]]]) + 0.5)[0]
        with pytest.raises(NoValidPathFound):
            plain_planner.plan(Problem(grid, start=start, goal=far, robot_radius=radius))


def test_independent_check_detects_touching_and_crossing():
    data = np.zeros((6, 6), np.int8)
    data[2, 2] = 100  # cell (2, 2) is the square [2, 3] x [2, 3] (resolution 1)
    grid = OccupancyGrid(data, resolution=1.0)
    unsafe = unsafe_cells(grid, 0.0)
    assert segments_hit(grid, unsafe, np.array([[0.5, 2.5], [5.5, 2.5]])) == 1  # through
    assert segments_hit(grid, unsafe, np.array([[1.5, 1.5], [3.5, 3.5]])) == 1  # corner to corner
    assert segments_hit(grid, unsafe, np.array([[1.5, 3.5], [2.5, 4.5]])) == 0  # past it
    assert segments_hit(grid, unsafe, np.array([[1.0, 3.5], [2.0, 3.0]])) == 1  # touches a corner
    assert segments_hit(grid, unsafe, np.array([[0.5, 0.5], [-0.5, 0.5]])) == 1  # leaves the map
