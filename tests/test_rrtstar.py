"""The OMPL planners (``crowdplan.planners.rrtstar``): validity, cost, determinism, errors.

Every path is checked by ``tests/oracles.py::path_is_collision_free`` (scipy
EDT + shapely), which shares no code with the planners' own checks.

Lower bounds used instead of "A* minus a discretisation slack": any path's
cost is at least the straight-line distance (the cost field is >= 0), and
any path between the two sides of a full-height band of per-metre cost ``c``
and width ``w`` pays at least ``c * w`` inside it. Both are exact, so the
tests need no slack.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from ompl import util as ou

from crowdplan.core import (
    GoalOutsideMapBounds,
    InvalidArgument,
    NoValidPathFound,
    PlannerTimedOut,
    StartOccupied,
)
from crowdplan.costmaps.compose import CostLayer, PlanningCost
from crowdplan.maps.collision import DiscChecker
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.planners import rrtstar
from crowdplan.planners.astar import AStar
from crowdplan.planners.base import Problem, available_planners, make_planner, planner_config_type
from crowdplan.planners.rrtstar import OMPLPlannerConfig, path_cost, repair_path
from tests.oracles import path_is_collision_free

NAMES = ["rrtstar", "informed-rrtstar", "bitstar", "prmstar", "fmt"]
COST_NAMES = [n for n in NAMES if n != "prmstar"]  # PRM* takes no Python objective
BUDGET = {"rrtstar": 1500, "informed-rrtstar": 1500, "bitstar": 1500, "fmt": 800}
RADIUS = 0.1


def walls_grid() -> OccupancyGrid:
    """6 m x 4 m at 0.1 m with two staggered walls: the path must zig-zag."""
    data = np.zeros((40, 60), np.int8)
    data[0:30, 20] = 100
    data[10:40, 40] = 100
    return OccupancyGrid(data, resolution=0.1, name="walls")


def budget(name: str) -> dict:
    return {"time_limit": 0.3} if name == "prmstar" else {"max_iterations": BUDGET[name]}


def walls_problem(name: str, **kw) -> Problem:
    args = {"robot_radius": RADIUS, "seed": 7, **budget(name), **kw}
    return Problem(walls_grid(), (0.35, 0.35), (5.65, 3.65), **args)


def band_problem(cost: bool, name: str = "rrtstar", **kw) -> Problem:
    """Open 6 m x 4 m map; a 1 m band of 5 per metre at x in [2.5, 3.5) except for y >= 3."""
    grid = OccupancyGrid(np.zeros((40, 60), np.int8), resolution=0.1, name="band")
    field = np.zeros(grid.shape)
    field[:30, 25:35] = 5.0
    args = {"seed": 3, **budget(name), **kw}
    return Problem(grid, (0.5, 0.5), (5.5, 0.5), cost=field if cost else None, **args)


def test_all_registered_with_one_config_type():
    names = available_planners()
    for name in NAMES:
        assert name in names
        assert planner_config_type(name) is OMPLPlannerConfig


@pytest.mark.parametrize("name", NAMES)
def test_solves_and_is_collision_free(name):
    problem = walls_problem(name)
    result = make_planner(name).plan(problem)
    pos = result.positions
    assert pos[0].tolist() == [0.35, 0.35] and pos[-1].tolist() == [5.65, 3.65]
    assert path_is_collision_free(problem.grid, pos, RADIUS)
    # Both walls must be passed around their free ends, so the path is far
    # longer than the straight line, and the reported length is the polyline's.
    assert result.length > math.dist((0.35, 0.35), (5.65, 3.65)) + 1.0
    assert result.cost.length == pytest.approx(result.length, rel=1e-12)
    assert result.cost.total == result.cost.length and result.cost.crowd == 0.0
    assert result.stats.planner == name and result.stats.tree_size > 0


@pytest.mark.parametrize("name", COST_NAMES)
def test_crowd_objective_collision_free_and_above_exact_lower_bound(name):
    problem = walls_problem(name, cost=np.full((40, 60), 0.5))
    result = make_planner(name).plan(problem)
    assert path_is_collision_free(problem.grid, result.positions, RADIUS)
    # a uniform field of 0.5 per metre: the crowd part is exactly half the length
    assert result.cost.crowd == pytest.approx(0.5 * result.cost.length, rel=1e-9)
    assert result.stats.extra["objective"] == "length+cost"


@pytest.mark.parametrize("name", COST_NAMES)
def test_crowd_cost_avoids_band_and_pays_length(name):
    with_cost = make_planner(name).plan(band_problem(True, name))
    without = make_planner(name).plan(band_problem(False, name))
    scored = band_problem(True, name)
    crowd_without = path_cost(scored, without.positions)[1]
    # length-only goes through the band (at least 5 per metre over 1 m) ...
    assert crowd_without >= 5.0 - 1e-9
    # ... the crowd objective goes around it through the gap
    assert with_cost.cost.crowd < 0.1 * crowd_without
    assert with_cost.length > without.length + 0.5
    assert with_cost.cost.total < without.length + crowd_without
    assert without.length >= 5.0 - 1e-12  # the straight-line bound


def test_band_crossing_pays_at_least_the_band_integral():
    # No gap: every path crosses the full band, so crowd >= 5 * 1 m.
    problem = band_problem(True, max_iterations=1500)
    field = np.array(problem.cost)
    field[:, 25:35] = 5.0
    closed = Problem(problem.grid, problem.start, problem.goal, cost=field, max_iterations=1500)
    result = make_planner("rrtstar").plan(closed)
    assert result.cost.crowd >= 5.0 - 1e-9
    assert result.cost.total >= 5.0 + 5.0 - 1e-9


def test_cost_matches_planning_cost_and_astar_definition():
    grid = walls_grid()
    # a smooth crowd (a Gaussian blob of occupancy probability), as camera counts give
    yy, xx = (np.indices(grid.shape) + 0.5) * grid.resolution
    blob = 0.8 * np.exp(-((xx - 3.0) ** 2 + (yy - 2.0) ** 2) / 0.5)
    layer = CostLayer("crowd", blob, weight=2.0)
    planning = PlanningCost(grid, [layer])
    problem = Problem(
        grid, (0.35, 0.35), (5.65, 3.65), RADIUS, cost=planning.per_metre(), max_iterations=1500
    )
    result = make_planner("rrtstar").plan(problem)
    parts = planning.path_parts(result.positions)
    assert result.cost.crowd == pytest.approx(parts["crowd"], rel=1e-9)
    # OMPL's own cost of its raw path agrees with ours when nothing was repaired
    if result.stats.extra["repaired_segments"] == 0:
        assert result.stats.extra["ompl_cost"] == pytest.approx(result.cost.total, rel=1e-9)
    # and it is in the same units as A*'s: within 10 % of the grid optimum
    unbounded = Problem(grid, problem.start, problem.goal, RADIUS, cost=problem.cost)
    reference = AStar().plan(unbounded).cost.total
    assert result.cost.total <= 1.10 * reference


@pytest.mark.parametrize("name", COST_NAMES)
def test_each_planner_optimises_the_crowd_objective_it_reports(name):
    # A camera-like layer (constant on 2 m squares), so the edge cost's uniform-tile
    # jumps run inside OMPL; an open map, so nothing is repaired and OMPL's own cost
    # of its path must be the exact length + crowd cost crowdplan reports.
    grid = OccupancyGrid(np.zeros((80, 120), np.int8), resolution=0.05, name="cameras")
    rng = np.random.default_rng(5)
    field = np.kron(np.where(rng.random((2, 3)) < 0.3, 0.0, rng.uniform(0.5, 3.0, (2, 3))),
                    np.ones((40, 40)))  # fmt: skip
    problem = Problem(grid, (0.3, 0.3), (5.7, 3.7), cost=field, seed=2, **budget(name))
    result = make_planner(name).plan(problem)
    assert result.stats.extra["objective"] == "length+cost"
    assert result.stats.extra["repaired_segments"] == 0
    assert result.cost.crowd > 0.0
    assert result.stats.extra["ompl_cost"] == pytest.approx(result.cost.total, rel=1e-9)


@pytest.mark.parametrize("name", ["rrtstar", "informed-rrtstar", "bitstar", "fmt"])
def test_iteration_budget_is_deterministic(name):
    first = make_planner(name).plan(walls_problem(name))
    second = make_planner(name).plan(walls_problem(name))
    np.testing.assert_array_equal(first.positions, second.positions)
    assert first.stats.extra["deterministic"]
    assert first.stats.iterations == second.stats.iterations == BUDGET[name]


def test_other_seed_other_path_and_time_budget_flagged():
    a = make_planner("rrtstar").plan(walls_problem("rrtstar", seed=1))
    b = make_planner("rrtstar").plan(walls_problem("rrtstar", seed=2))
    assert a.positions.shape != b.positions.shape or not np.array_equal(a.positions, b.positions)
    timed_problem = walls_problem("rrtstar", max_iterations=None, time_limit=0.1)
    timed = make_planner("rrtstar").plan(timed_problem)
    assert timed.stats.extra["stopped_by"] == "time" and not timed.stats.extra["deterministic"]


def test_cost_over_time_is_monotone_and_ends_at_ompl_cost():
    result = make_planner("rrtstar").plan(walls_problem("rrtstar"))
    history = result.stats.extra["cost_over_time"]
    times, costs = np.array(history).T
    assert len(history) >= 2
    assert np.all(np.diff(times) >= 0) and np.all(np.diff(costs) < 0)
    assert costs[-1] == pytest.approx(result.stats.extra["ompl_cost"], rel=1e-12)


def test_cost_threshold_stops_at_the_first_solution_that_reaches_it():
    """The same seed and iteration budget (deterministic): the run with a threshold
    follows the full run's cost history up to the first cost at or below it, and stops."""
    full = make_planner("rrtstar").plan(walls_problem("rrtstar"))
    history = full.stats.extra["cost_over_time"]
    assert len(history) >= 3
    target = history[1][1]  # reached, then beaten: the full run went on
    early = make_planner("rrtstar", cost_threshold=target).plan(walls_problem("rrtstar"))
    assert early.stats.extra["stopped_by"] == "cost" and early.stats.extra["deterministic"]
    assert [c for _, c in early.stats.extra["cost_over_time"]] == [c for _, c in history[:2]]
    assert early.stats.iterations < full.stats.iterations
    unreachable = make_planner("rrtstar", cost_threshold=0.0).plan(walls_problem("rrtstar"))
    assert unreachable.stats.extra["stopped_by"] == "iterations"


def test_simplify_never_raises_cost():
    plain = make_planner("rrtstar").plan(walls_problem("rrtstar", cost=np.full((40, 60), 0.5)))
    simple = make_planner("rrtstar", simplify=True).plan(
        walls_problem("rrtstar", cost=np.full((40, 60), 0.5))
    )
    assert simple.cost.total <= plain.cost.total + 1e-12
    assert path_is_collision_free(walls_grid(), simple.positions, RADIUS)


def test_repair_fixes_a_clipped_corner():
    grid = walls_grid()
    problem = Problem(grid, (0.35, 0.35), (5.65, 3.65), RADIUS)
    checker = DiscChecker(grid, RADIUS)
    blocked = checker.blocked
    # a corner-clipping segment over the top end of the first (inflated) wall
    top = max(r for r in range(35) if blocked[r, 20])  # the wall's top (row 39: the map edge)
    corner = grid.cell_to_world([[20, top]])[0] + 0.05  # its upper-right corner
    a, b = corner + np.array([-0.6, 0.03]), corner + np.array([0.6, -0.03])
    assert not checker.segments_free([a], [b])[0]
    assert not blocked[tuple(grid.world_to_cell([a])[0][::-1])]
    fixed, count = repair_path(problem, np.array([a, b]))
    assert count == 1
    assert fixed[0].tolist() == a.tolist() and fixed[-1].tolist() == b.tolist()
    assert path_is_collision_free(grid, fixed, RADIUS)


def test_log_level_restored():
    ou.setLogLevel(ou.LOG_WARN)
    make_planner("rrtstar").plan(walls_problem("rrtstar", max_iterations=200))
    assert ou.getLogLevel() == ou.LOG_WARN


# ------------------------------------------------------------------- errors
def test_start_inside_obstacle():
    with pytest.raises(StartOccupied, match="start"):
        make_planner("rrtstar").plan(
            Problem(walls_grid(), (2.05, 1.0), (5.65, 3.65), RADIUS, max_iterations=100)
        )


def test_goal_outside_map():
    with pytest.raises(GoalOutsideMapBounds):
        make_planner("bitstar").plan(Problem(walls_grid(), (0.35, 0.35), (9.0, 1.0)))


def test_disconnected_is_no_valid_path_without_sampling():
    data = np.zeros((20, 40), np.int8)
    data[:, 20] = 100
    problem = Problem(OccupancyGrid(data, 0.1), (0.5, 1.0), (3.5, 1.0), time_limit=100.0)
    with pytest.raises(NoValidPathFound, match="different free regions"):
        make_planner("rrtstar").plan(problem)


@pytest.mark.parametrize("name", ["rrtstar", "bitstar", "fmt"])
def test_impossible_iteration_budget(name):
    with pytest.raises(PlannerTimedOut, match="budget"):
        make_planner(name).plan(walls_problem(name, max_iterations=3))


def test_impossible_time_budget():
    with pytest.raises(PlannerTimedOut, match="1e-06 s"):
        make_planner("rrtstar").plan(walls_problem("rrtstar", max_iterations=None, time_limit=1e-6))


def test_prmstar_rejects_cost_layer():
    with pytest.raises(InvalidArgument, match="helper thread"):
        make_planner("prmstar").plan(band_problem(True, "prmstar"))


@pytest.mark.parametrize(
    "options",
    [{"goal_bias": 1.5}, {"range": 0.0}, {"check_resolution": 2.0}, {"num_samples": 0},
     {"time_limit": -1.0}, {"rewire_factor": float("nan")}, {"cost_threshold": float("inf")}],
)  # fmt: skip
def test_bad_config(options):
    with pytest.raises(InvalidArgument):
        make_planner("rrtstar", **options)


def test_unknown_option():
    with pytest.raises(InvalidArgument, match="no option"):
        make_planner("rrtstar", bogus=1)


def test_module_exports():
    assert set(rrtstar.__all__) >= {"OMPLPlannerConfig", "repair_path", "path_cost"}


# --------------------------------------------------------------- slow: quality
@pytest.mark.slow
def test_quality_subset_on_real_maps(data_dir):
    """RRT* on a ROS map and a MovingAI map: success, exact collision check, near A*+shortcut."""
    from crowdplan.maps.movingai import load_movingai_map, load_movingai_scenarios
    from crowdplan.maps.ros import load_ros_map

    cases = []
    grid = load_movingai_map(data_dir / "movingai" / "den312d.map")
    scen = load_movingai_scenarios(data_dir / "movingai" / "den312d.map.scen")
    cases += [(grid, s.start_xy, s.goal_xy, 0.0) for s in scen[-400::80]]
    ros = load_ros_map(data_dir / "rosmaps" / "depot.yaml")
    rng = np.random.default_rng(0)
    free = np.argwhere(~ros.inflated_mask(0.3))
    for _ in range(5):
        a, b = free[rng.choice(len(free), 2)]
        cases.append((ros, *ros.cell_to_world([a[::-1], b[::-1]]), 0.3))
    for grid, s, g, radius in cases:
        problem = Problem(grid, s, g, radius, time_limit=2.0, seed=1)
        try:
            reference = AStar(planner_config_type("astar")(shortcut=True)).plan(problem)
        except NoValidPathFound:
            continue
        result = make_planner("rrtstar").plan(problem)
        assert path_is_collision_free(grid, result.positions, radius)
        assert result.length <= 1.25 * reference.length + 2 * grid.resolution
