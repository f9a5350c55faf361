"""Crowd simulation: scenarios, both backends, goals, walls, the robot, errors.

Tolerances (stated once, used everywhere):

* ``DISC_TOL = 0.001 m``: two people's discs may overlap by at most 1 mm. ORCA
  keeps a 5 cm margin inside RVO2, and the social-force contact projection runs
  until nothing overlaps (at most 40 sweeps), leaving sub-millimetre residues.
* ``WALL_TOL = 0.01 m``: a person's disc may reach at most 1 cm into an
  obstacle *cell square* (exact box distance, computed here independently of
  the simulators, from the obstacle cells themselves).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from shapely import union_all
from shapely.geometry import Polygon, box

from crowdplan.core import InvalidArgument
from crowdplan.humans.scenarios import (
    Scenario,
    circle_crossing,
    corridor_flow,
    make_scenario,
    random_destinations,
    scenario_names,
    square_crossing,
)
from crowdplan.humans.simulation import (
    RobotState,
    make_simulator,
    min_pairwise_gap,
    obstacle_polygons,
    simulator_names,
)
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.bundled import load_map
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.maps.station import STATION_POIS

DISC_TOL = 0.001
WALL_TOL = 0.01
DT = 0.1
BACKENDS = ["orca", "social_force"]


@pytest.fixture(scope="module")
def station() -> OccupancyGrid:
    return load_map("station")


def run(backend: str, scenario: Scenario, steps: int, seed: int = 0, robot=None, **kw):
    """States after each step (the first is the reset state) and the simulator."""
    sim = make_simulator(backend, **kw)
    states = [sim.reset(scenario, seed=seed)]
    for _ in range(steps):
        states.append(sim.step(DT, robot))
    return states, sim


def wall_gaps(grid: OccupancyGrid, people: Pedestrians) -> np.ndarray:
    """Exact distance from each disc to the nearest obstacle cell square, minus the radius."""
    obstacle_cells = np.argwhere(grid.obstacle_mask())[:, ::-1]
    centres = grid.cell_to_world(obstacle_cells)
    half = grid.resolution / 2
    # The nearest square is among the squares whose centres are nearest (within half a diagonal).
    tree = cKDTree(centres)
    gaps = np.full(len(people), np.inf)
    for k, (p, r) in enumerate(zip(people.positions, people.radii)):
        near = tree.query_ball_point(p, r + 4 * grid.resolution)
        if near:
            excess = np.maximum(np.abs(centres[near] - p) - half, 0.0)
            gaps[k] = np.hypot(excess[:, 0], excess[:, 1]).min() - r
    return gaps


# ------------------------------------------------------------------ scenarios
def test_scenario_registry_and_determinism():
    assert scenario_names() == [
        "circle_crossing",
        "square_crossing",
        "corridor_flow",
        "corridor_head_on",
        "perpendicular_crossing",
        "random_destinations",
    ]
    a, b = circle_crossing(12, 5.0, seed=3), circle_crossing(12, 5.0, seed=3)
    c = circle_crossing(12, 5.0, seed=4)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.goals, b.goals)
    assert not np.array_equal(a.positions, c.positions)
    assert np.allclose(a.goals, -a.positions)
    for sc in (a, square_crossing(15, 8.0, seed=1), corridor_flow(15, 16.0, 4.0, seed=1)):
        # Placement keeps CrowdNav's 0.2 m discomfort gap between starting discs.
        assert (
            min_pairwise_gap(Pedestrians(np.arange(sc.n), sc.positions, sc.positions, 0.3)) >= 0.2
        )
    with pytest.raises(ValueError):
        a.positions[0, 0] = 1.0  # read-only


def test_random_destinations_on_station(station):
    sc = make_scenario("random_destinations", 30, seed=5)
    assert sc.grid.name == "station" and sc.destination_policy == "random"
    assert np.array_equal(sc.destinations, np.array([p.xy for p in STATION_POIS.values()]))
    # Starts keep a person's disc plus the margin clear of every obstacle cell square.
    gaps = wall_gaps(sc.grid, Pedestrians(np.arange(sc.n), sc.positions, sc.positions, 0.3))
    assert gaps.min() >= 0.2 - station.resolution
    # Without points of interest, destinations are drawn from free space, spread out.
    free = random_destinations(station, 5, seed=1, n_destinations=6)
    assert free.destinations.shape == (6, 2) and station.is_free(free.destinations, 0.3).all()


def test_corridor_flow_is_bidirectional():
    sc = corridor_flow(10, 16.0, 4.0, seed=2)
    heading = np.sign(sc.goals[:, 0] - sc.positions[:, 0])
    assert (heading[::2] == 1).all() and (heading[1::2] == -1).all()


# ------------------------------------------------------------------ backends
@pytest.mark.parametrize("backend", BACKENDS)
def test_same_seed_same_run_and_seed_matters(backend, station):
    sc = random_destinations(station, 15, seed=0, points_of_interest=STATION_POIS)
    first, _ = run(backend, sc, 150, seed=7)
    again, _ = run(backend, sc, 150, seed=7)
    other, _ = run(backend, sc, 150, seed=8)
    assert all(np.array_equal(p.positions, q.positions) for p, q in zip(first, again))
    assert not np.array_equal(first[-1].positions, other[-1].positions)


SCENARIOS = {
    "circle_crossing": lambda: circle_crossing(20, 5.0, seed=1),
    "square_crossing": lambda: square_crossing(20, 8.0, seed=1),
    "corridor_flow": lambda: corridor_flow(20, 16.0, 4.0, seed=1),
    "random_destinations": lambda: make_scenario("random_destinations", 25, seed=1),
}


@pytest.mark.parametrize("name", list(SCENARIOS))
@pytest.mark.parametrize("backend", BACKENDS)
def test_discs_do_not_overlap(backend, name):
    states, _ = run(backend, SCENARIOS[name](), 300)
    gap = min(min_pairwise_gap(s) for s in states)
    assert gap >= -DISC_TOL, f"{backend} {name}: discs overlap by {-gap:.4f} m"


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "make", [lambda: circle_crossing(10, 4.0, seed=2), lambda: square_crossing(10, 8.0, seed=2)]
)
def test_crossing_people_reach_their_goals(backend, make):
    sc = make()
    states, sim = run(backend, sc, 300)  # 30 s for at most ~11 m at 1 m/s
    assert sim.arrivals.tolist() == [1] * sc.n
    final = np.hypot(*(states[-1].positions - sc.goals).T)
    assert final.max() <= sc.goal_tolerance  # "stop": they stay at their goals


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("where", ["station", "corridor"])
def test_walls_are_respected(backend, where):
    if where == "station":
        sc = make_scenario("random_destinations", 25, seed=3)
    else:
        # ORCA jams in dense counter-flow (no lanes form), so keep this one moderate.
        sc = corridor_flow(10, 12.0, 3.0, seed=3)
    states, sim = run(backend, sc, 300)
    for people in states[::5]:
        assert sc.grid.is_free(people.positions).all(), "a centre is in an obstacle cell"
        gap = wall_gaps(sc.grid, people).min()
        assert gap >= -WALL_TOL, f"{backend} {where}: a disc reaches {-gap:.4f} m into a wall"
    assert sim.arrivals.sum() >= sc.n // 2  # and they do get somewhere


def _robot_in_the_way():
    # Three people walk through the spot where a wheelchair stands still.
    starts = [[-5.0, 0.05], [-5.0, 1.0], [5.0, -0.6]]
    goals = [[5.0, 0.05], [5.0, 1.0], [-5.0, -0.6]]
    return Scenario("robot_in_the_way", starts, goals), RobotState([0.0, 0.0], [0.0, 0.0], 0.5)


def _robot_gap(states, robot):
    return min(
        (np.hypot(*(s.positions - robot.position).T) - s.radii - robot.radius).min() for s in states
    )


@pytest.mark.parametrize("backend", BACKENDS)
def test_visible_robot_is_avoided_invisible_is_not(backend):
    sc, robot = _robot_in_the_way()
    seen, sim_seen = run(backend, sc.with_robot_visible(True), 200, robot=robot)
    unseen, _ = run(backend, sc, 200, robot=robot)
    assert _robot_gap(seen, robot) >= -DISC_TOL
    assert sim_seen.arrivals.tolist() == [1, 1, 1]  # they walk around it
    assert _robot_gap(unseen, robot) < -0.5  # they walk through it
    # The simulator's own flag overrides the scenario's.
    forced, _ = run(backend, sc, 200, robot=robot, robot_visible=True)
    assert _robot_gap(forced, robot) >= -DISC_TOL


@pytest.mark.parametrize("backend", BACKENDS)
def test_destination_policies(backend, station):
    corridor = corridor_flow(4, 10.0, 3.0, seed=0)
    _, sim = run(backend, corridor, 400)
    assert (sim.arrivals >= 1).all() and (sim.arrivals >= 2).any()
    # "swap": after an odd number of arrivals a person heads back to its start.
    back = (sim.arrivals % 2 == 1)[:, None]
    assert np.array_equal(sim.goals, np.where(back, corridor.positions, corridor.goals))
    sc = random_destinations(station, 6, seed=0, points_of_interest=STATION_POIS)
    sim = make_simulator(backend)
    sim.reset(sc, seed=0)
    before = sim.goals
    for _ in range(400):
        sim.step(DT)
        changed = ~np.all(sim.goals == before, axis=1)
        is_destination = (np.abs(sim.goals[:, None] - sc.destinations[None]).sum(axis=2) == 0).any(
            1
        )
        assert is_destination.all()
        before = sim.goals
        if changed.any():
            break
    assert changed.any(), "nobody reached a destination in 40 s"
    assert sc.goals.flags.writeable is False


@pytest.mark.parametrize("backend", BACKENDS)
def test_empty_crowd_is_documented_behaviour(backend):
    sim = make_simulator(backend, robot_visible=True)
    for sc in (circle_crossing(0, 4.0), corridor_flow(0)):
        state = sim.reset(sc, seed=0)
        assert len(state) == 0 and sim.time == 0.0
        robot = RobotState([0.0, 0.0], [0.5, 0.0], 0.5)
        for _ in range(3):
            state = sim.step(DT, robot)
        assert len(state) == 0 and state.positions.shape == (0, 2)
        assert sim.time == pytest.approx(0.3)
        assert min_pairwise_gap(state) == float("inf")


def test_inputs_are_not_mutated():
    sc = circle_crossing(5, 3.0, seed=0)
    positions = sc.positions.copy()
    states, _ = run("social_force", sc, 20)
    assert np.array_equal(sc.positions, positions)
    assert not np.array_equal(states[-1].positions, positions)


# ------------------------------------------------------------------ obstacles
def test_obstacle_polygons_wind_and_cover():
    data = np.zeros((40, 60), np.int8)
    data[0:2, :] = data[-2:, :] = data[:, 0:2] = data[:, -2:] = 100  # a room
    data[15:25, 20:30] = 100  # a block inside it
    data[10, 45] = 100  # a single cell
    grid = OccupancyGrid(data, 0.1, origin=(-1.0, 2.0, 0.0))
    rings = obstacle_polygons(grid)
    polys = [Polygon(r) for r in rings]
    ccw = [p.exterior.is_ccw for p in polys]
    # Room walls (outer ring CCW, inner free-space ring CW), the block and the cell: CCW.
    assert sorted(ccw) == [False, True, True, True]
    shells = [Polygon(r) for r, c in zip(rings, ccw) if c]
    holes = [Polygon(r) for r, c in zip(rings, ccw) if not c]
    covered = union_all(
        [Polygon(s.exterior, [h.exterior for h in holes if s.contains(h)]) for s in shells]
    )
    cells = np.argwhere(grid.obstacle_mask())[:, ::-1]
    squares = union_all(
        [box(*(grid.grid_to_world(c)[0]), *(grid.grid_to_world(c + 1)[0])) for c in cells]
    )
    assert covered.buffer(1e-9).covers(squares)
    # Conservative by at most 0.7 res + simplify (= 1.2 res) beyond the cells.
    assert squares.buffer(1.2 * grid.resolution + 1e-9).covers(covered)


# ------------------------------------------------------------------ errors
@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Scenario("x", [[0.0, np.nan]], [[1.0, 0.0]]), "NaN"),
        (lambda: Scenario("x", [[0.0, 0.0]], [[1.0, 0.0]], radii=-0.3), "radii"),
        (lambda: Scenario("x", [[0.0, 0.0]], [[1.0, 0.0]], speeds=0.0), "speeds"),
        (lambda: Scenario("x", [[0.0, 0.0]], [[1.0, 0.0], [2, 0]]), "goals"),
        (lambda: Scenario("x", [[0, 0]], [[1, 0]], destination_policy="teleport"), "policy"),
        (lambda: Scenario("x", [[0, 0]], [[1, 0]], destination_policy="random"), "2 dest"),
        (lambda: circle_crossing(-1), "integer >= 0"),
        (lambda: circle_crossing(200, radius=2.0), "cannot place 200"),
        (lambda: circle_crossing(3, radius=np.nan), "circle radius"),
        (lambda: make_scenario("spiral", 4), "no scenario named 'spiral'"),
        (lambda: make_scenario("corridor_flow", 4, colour="red"), "colour"),
        (lambda: make_simulator("boids"), "no crowd simulator named 'boids'"),
        (lambda: RobotState([0.0, np.nan], [0.0, 0.0]), "robot position"),
        (lambda: RobotState([0.0, 0.0], [0.0, 0.0], radius=-1), "robot radius"),
    ],
)
def test_bad_inputs_raise_invalid_argument(make, message):
    with pytest.raises(InvalidArgument, match=message):
        make()


def test_map_scenario_errors(station):
    wall = [[0.1, 0.1], [20.0, 6.0]]  # the first is in the outer wall
    with pytest.raises(InvalidArgument, match=r"points of interest \[0\]"):
        random_destinations(station, 3, points_of_interest=wall)
    with pytest.raises(InvalidArgument, match="positions"):
        Scenario("x", [[0.1, 0.1]], [[20.0, 6.0]], grid=station)


@pytest.mark.parametrize("backend", BACKENDS)
def test_simulator_usage_errors(backend):
    sim = make_simulator(backend)
    with pytest.raises(InvalidArgument, match="reset"):
        sim.step(DT)
    with pytest.raises(InvalidArgument, match="Scenario"):
        sim.reset("circle_crossing")
    sim.reset(circle_crossing(3, 3.0), seed=0)
    for bad in (0.0, -0.1, np.nan, np.inf):
        with pytest.raises(InvalidArgument, match="dt"):
            sim.step(bad)
    with pytest.raises(InvalidArgument, match="RobotState"):
        sim.step(DT, robot=(0.0, 0.0, 0.5))
    with pytest.raises(InvalidArgument, match="seed"):
        sim.reset(circle_crossing(3, 3.0), seed=-1)
    assert simulator_names() == ["orca", "social_force"]


def test_scenarios_keep_their_people_for_a_seed():
    """Positions and goals recorded before the placement helpers were shared (exact floats).

    ``tests/data/scenarios/people_by_seed.json`` was written by the generators as they
    were before the refactor; a deliberate change of the sampling must rewrite it.
    """
    import json
    from pathlib import Path

    recorded = json.loads(
        (Path(__file__).parent / "data" / "scenarios" / "people_by_seed.json").read_text()
    )
    assert len(recorded) == 36
    for case in recorded:
        sc = make_scenario(case["name"], case["n"], case["seed"], **case["kwargs"])
        where = f"{case['name']} {case['kwargs']} n={case['n']} seed={case['seed']}"
        assert sc.positions.tolist() == case["positions"], where
        assert sc.goals.tolist() == case["goals"], where
