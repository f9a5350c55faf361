"""The closed loop: outcomes, bad input, outputs, and (slow) the closed-loop tables."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from PIL import Image

from crowdplan.core import InvalidArgument, MapNotFound
from crowdplan.costmaps.density import occupancy_probability
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.maps.ros import load_ros_map
from crowdplan.navigation import NavigatorConfig
from crowdplan.robots import RobotGeometry
from crowdplan.sim import SimConfig, simulate
from crowdplan.sim.outputs import TRAJECTORY_COLUMNS, write_metrics, write_outputs
from crowdplan.sim.world import random_start_goal, tile_cameras
from crowdplan.tracking.base import Command
from tests.conftest import ROSMAPS_DIR

REAL_MAPS = ("building_31", "willow-2010-02-18-0.10", "avz5floor_open")


class StraightAhead:
    """Test double: drives straight at 0.5 m/s, ignoring path and obstacles."""

    def set_path(self, positions, yaw=None, times=None):
        self.goal = np.asarray(positions)[-1]

    def step(self, state, t, obstacles=()):
        return Command(0.5, 0.0, None, "tracking", solve_time_s=0.001)

    @property
    def done(self):
        return False

    def reset(self):
        pass


def _room() -> OccupancyGrid:
    data = np.zeros((60, 120), np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    return OccupancyGrid(data, 0.1, name="room")


def test_pure_pursuit_reaches_the_goal():
    r = simulate(
        SimConfig(
            map=_room(),
            scenario=None,
            start=(1.5, 3.0, 0.0),
            goal=(6.0, 3.0),
            tracker="pure_pursuit",
        ),
        progress=False,
    )
    assert r.outcome == "success" and r.metrics["success"]
    assert np.hypot(*(r.states[-1, :2] - [6.0, 3.0])) <= 0.3
    assert r.metrics["time_to_goal"] == pytest.approx(r.control["t"][-1])
    assert r.t[1] - r.t[0] == pytest.approx(0.02)


def test_collision_ends_the_run_by_footprint():
    r = simulate(
        SimConfig(
            map=_room(),
            scenario=None,
            start=(8.0, 3.0, 0.0),
            goal=(6.0, 3.0),
            tracker=StraightAhead,
        ),
        progress=False,
    )
    assert r.outcome == "collision" and r.metrics["wall_collision"]
    # Wall cells start at x = 11.9: the disc (0.4) touches when the centre reaches 11.5.
    assert r.states[-1, 0] == pytest.approx(11.5, abs=0.5 * 0.02 + 1e-9)


def test_timeout():
    r = simulate(
        SimConfig(
            map=_room(),
            scenario=None,
            start=(1.5, 3.0, math.pi),
            goal=(6.0, 3.0),
            tracker=StraightAhead,
            time_limit=0.6,
            stop_on_collision=False,
        ),
        progress=False,
    )
    assert r.outcome == "timeout" and r.control["t"][-1] == pytest.approx(0.4)


def test_progress_bar_stops_at_a_time_limit_off_the_control_grid():
    """A timeout at 0.5 s (not a multiple of the 0.2 s step) warned "clamping frac" (tqdm)."""
    import warnings

    cfg = SimConfig(
        map=_room(), scenario=None, start=(1.5, 3.0, math.pi), goal=(6.0, 3.0),
        tracker=StraightAhead, time_limit=0.5, stop_on_collision=False,
    )  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = simulate(cfg, progress=True)
    assert r.outcome == "timeout" and r.control["t"][-1] == pytest.approx(0.4)


def test_mpc_with_people_in_the_corridor(tmp_path):
    cfg = SimConfig(
        map=None, scenario="corridor_flow", n_people=4, seed=1, tracker="mpc", time_limit=8.0
    )
    r = simulate(cfg, progress=False)
    assert r.metrics["n_people"] >= 1 and r.people.shape[1] == r.metrics["n_people"]
    assert r.metrics["solve_count"] > 0 and r.metrics["speed_violations"] == 0
    files = write_outputs(r, tmp_path / "run.0", animate=True)
    data = json.loads(files["metrics"].read_text())
    assert data["metrics"]["outcome"] == r.outcome
    header = files["trajectory"].read_text().splitlines()[0].split(",")
    assert header == TRAJECTORY_COLUMNS
    with Image.open(files["animation"]) as gif:
        assert gif.n_frames == len(r.frames)
    assert files["figure"].stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "run.0.csv",
        "run.0.gif",
        "run.0.json",
        "run.0.png",
    ]


def test_station_with_cameras_and_a_crowd():
    cfg = SimConfig(
        map="station",
        scenario="random_destinations",
        n_people=6,
        cameras=True,
        tracker="mpc",
        time_limit=4.0,
        record_scans=False,
    )
    r = simulate(cfg, progress=False)
    # 4 s cannot cover the 30 m trip: a timeout, with no contact, the chair under way
    # (about 1.4 m at the comfort acceleration), the cameras' layer counting people who walk.
    assert r.outcome == "timeout" and r.t[-1] == pytest.approx(4.0)
    assert r.metrics["people_collisions"] == 0 and not r.metrics["wall_collision"]
    assert 0.8 < r.metrics["path_length"] < 0.55 * 4.0
    assert r.people.shape == (len(r.t), r.metrics["n_people"], 2) and r.metrics["n_people"] == 6
    assert np.abs(np.diff(r.people, axis=0)).max() > 0  # the people move
    assert r.density is not None and r.density.max() > 0


def _camera_run(cameras, crowd_weight):
    """3 s on the station among 10 people, replanning every second."""
    nav = NavigatorConfig(crowd_weight=crowd_weight, replan_period=1.0)
    cfg = SimConfig(
        n_people=10,
        cameras=cameras,
        navigator=nav,
        tracker="pure_pursuit",
        time_limit=3.0,
        record_scans=False,
    )
    return simulate(cfg, progress=False)


def test_camera_counts_reach_the_navigator_and_its_plans():
    r = _camera_run(None, 5.0)  # cameras=None: on, since crowd_weight > 0
    assert r.config.cameras is True
    # The navigator's layer is the window mean of the per-step counts of the true people.
    cams = tile_cameras(r.planner_map, r.config.camera_size)
    window = [t for t in r.control["t"]][-10:]
    frames = [
        occupancy_probability(
            cams.count(r.people[np.flatnonzero(np.isclose(r.t, t))[0]]),
            cams.areas,
            r.planner_map.resolution**2,
        )
        for t in window
    ]
    expected = cams.probability_map(np.mean(frames, axis=0))
    assert r.density is not None and r.density.max() > 0
    np.testing.assert_allclose(r.density, expected, rtol=0, atol=1e-15)
    # Every plan, the replans included, pays the density layer's share.
    assert len(r.plans) == len(r.paths) >= 2
    for plan in r.plans:
        cost = plan.cost
        assert cost.crowd > 0
        assert cost.total == pytest.approx(cost.length + cost.crowd)


def test_without_cameras_the_crowd_weight_changes_nothing():
    weighted = _camera_run(False, 5.0)
    plain = _camera_run(False, 0.0)
    assert weighted.density is None and weighted.config.cameras is False
    assert [p.cost.crowd for p in weighted.plans] == [0.0] * len(weighted.paths)
    np.testing.assert_array_equal(weighted.states, plain.states)
    assert [t for t, _ in weighted.paths] == [t for t, _ in plain.paths]


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"scenario": "spiral"}, InvalidArgument, "no scenario named 'spiral'"),
        ({"map": "atlantis"}, MapNotFound, "no bundled map or map file 'atlantis'"),
        ({"scenario": "corridor_flow"}, InvalidArgument, "plays in its own map"),
        ({"scenario": "corridor_head_on"}, InvalidArgument, "plays in its own map"),
        ({"map": None, "scenario": "circle_crossing"}, InvalidArgument, "brings no map"),
        ({"map": None, "scenario": None}, InvalidArgument, "no map"),
        ({"crowd_simulator": "boids"}, InvalidArgument, "no crowd simulator"),
    ],
)
def test_bad_names_raise_clear_errors(kwargs, error, match):
    with pytest.raises(error, match=match):
        simulate(SimConfig(tracker="pure_pursuit", time_limit=1.0, **kwargs), progress=False)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"tracker": "lqr"},
        {"n_people": -1},
        {"crowd_dt": 0.15},
        {"control_dt": 0.0},
        {"time_limit": -1.0},
        {"lasers": ()},
    ],
)
def test_bad_config(kwargs):
    with pytest.raises(InvalidArgument):
        SimConfig(**kwargs)


def test_map_without_demo_points_needs_endpoints():
    with pytest.raises(InvalidArgument, match="give start and goal"):
        simulate(SimConfig(map=_room(), scenario=None), progress=False)


# ------------------------------------------------------------ closed-loop tables
def _real_map_runs(name: str, pairs: int) -> list[dict]:
    grid = load_ros_map(ROSMAPS_DIR / f"{name}.yaml")
    rng = np.random.default_rng(0)
    out = []
    for _ in range(pairs):
        start, goal = random_start_goal(grid, 0.6, rng, 4.0, 15.0)
        cfg = SimConfig(
            map=grid,
            scenario=None,
            start=tuple(start),
            goal=tuple(goal),
            tracker="mpc",
            geometry=RobotGeometry(planning_radius=0.6),
            record_scans=False,
        )
        out.append(simulate(cfg, progress=False).metrics)
    return out


def _check_limits(runs: list[dict]) -> None:
    for m in runs:
        assert m["peak_p_speed"] <= 0.55 + 1e-3
        assert m["peak_p_delta"] <= 0.2 * 0.2 + 1e-3
        assert m["speed_violations"] == 0 and m["acceleration_violations"] == 0


def test_real_map_limits_hold_subset():
    """Default-suite subset: two pairs on one real map; the comfort limits hold every step."""
    _check_limits(_real_map_runs("building_31", 2))


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    [
        "building_31",  # measured 20/20, no collision, limits hold
        "willow-2010-02-18-0.10",
        "avz5floor_open",  # measured 20/20, no collision, limits hold
    ],
)
def test_tracking_on_real_maps(name):
    """The issue's table: 20 pairs per map, >= 95 % success, no collision, limits hold."""
    runs = _real_map_runs(name, 20)
    _check_limits(runs)
    assert not any(m["wall_collision"] for m in runs)
    assert sum(m["success"] for m in runs) >= 0.95 * len(runs)


@pytest.mark.slow
def test_unmapped_obstacles_keep_out():
    """50 runs on the station with boxes the planner lacks: no collision with anything."""
    from crowdplan.maps.bundled import load_map
    from crowdplan.planners import Problem, make_planner
    from crowdplan.sim.world import boxes_on_path

    grid = load_map("station")
    planner = make_planner("astar", shortcut=True)
    rng = np.random.default_rng(0)
    collisions = 0
    for _ in range(50):
        start, goal = random_start_goal(grid, 0.6, rng, 6.0, 15.0)
        path = planner.plan(Problem(grid, start, goal, robot_radius=0.6)).positions
        boxes = [
            b
            for b in boxes_on_path(path, int(rng.integers(1, 4)), rng)
            if min(np.hypot(*(np.clip(p, b[:2], b[2:]) - p)) for p in (start[:2], goal)) > 1.2
        ]
        cfg = SimConfig(
            map=grid,
            scenario=None,
            start=tuple(start),
            goal=tuple(goal),
            tracker="mpc",
            boxes=tuple(boxes),
            record_scans=False,
        )
        collisions += simulate(cfg, progress=False).metrics["wall_collision"]
    assert collisions == 0


def test_one_geometry_reaches_the_chair_the_navigator_and_the_tracker(tmp_path):
    """SimConfig.geometry is the simulated body, the planning radius and the MPC's radii."""
    from crowdplan.tracking import WheelchairMPC

    built = []

    def tracker():
        built.append(WheelchairMPC())
        return built[-1]

    chair = RobotGeometry(body_radius=0.3, planning_radius=0.45, p_margin=0.35)
    cfg = SimConfig(map="station", scenario=None, tracker=tracker, geometry=chair,
                    time_limit=2.0, record_scans=False)  # fmt: skip
    result = simulate(cfg, progress=False)
    assert (built[0].params.robot_radius, built[0].params.body_radius) == (0.35, 0.3)
    written = json.loads(write_metrics(tmp_path / "run.json", result).read_text())
    settings = written["run"]
    assert (settings["robot_radius"], settings["planning_radius"]) == (0.3, 0.45)


def test_the_progress_bar_shows_its_time_limit_rounded(capsys):
    cfg = SimConfig(map="station", start=(20.0, 1.5, 1.5708), goal=(20.0, 5.0),
                    tracker="pure_pursuit", scenario=None, record_scans=False)  # fmt: skip
    simulate(cfg, progress=True)
    err = capsys.readouterr().err
    totals = re.findall(r"/(\d+(?:\.\d+)?) s sim", err)
    assert totals and all(len(t.partition(".")[2]) <= 1 for t in totals), err[-300:]
