"""Navigator: planning on start, replanning policy, perception, errors."""

from __future__ import annotations

import numpy as np
import pytest

from crowdplan.core import InvalidArgument, InvalidPlanner, NoValidPathFound, StartOccupied
from crowdplan.costmaps.density import Camera, CameraLayout
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.navigation import Navigator, NavigatorConfig, scan_segments
from crowdplan.robots import RobotGeometry
from crowdplan.tracking.base import Command
from crowdplan.tracking.obstacles import extract_obstacles


class RecordingTracker:
    """Test double: remembers the paths and obstacles it was given, commands nothing."""

    def __init__(self) -> None:
        self.paths: list[np.ndarray] = []
        self.obstacles: list = []
        self.resets = 0
        self.finished = False  # what done reports

    def set_path(self, positions, yaw=None, times=None) -> None:
        self.paths.append(np.asarray(positions))
        self.yaw = yaw

    def step(self, state, t, obstacles=()):
        self.obstacles.append(list(obstacles))
        return Command(0.0, 0.0, (0.0, 0.0), "tracking")

    @property
    def done(self) -> bool:
        return self.finished

    def reset(self) -> None:
        self.resets += 1


def _room() -> OccupancyGrid:
    data = np.zeros((60, 120), np.int8)  # 12 m x 6 m, walls on the border
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    return OccupancyGrid(data, 0.1, name="room")


def _nav(**cfg) -> tuple[Navigator, RecordingTracker]:
    tracker = RecordingTracker()
    nav = Navigator(
        _room(),
        tracker,
        "astar",
        NavigatorConfig(**cfg),
        planner_options={"shortcut": True},
        geometry=RobotGeometry(planning_radius=0.5),
    )
    nav.set_goal((10.0, 3.0, 0.0))
    return nav, tracker


def _scan_of(points: np.ndarray):
    """A scan from a sensor at the origin whose returns are exactly ``points``."""
    ranges = np.hypot(points[:, 0], points[:, 1])
    angles = np.arctan2(points[:, 1], points[:, 0])
    return (ranges, angles, np.zeros(3))


def test_plans_on_start_with_waypoints_about_one_metre_apart():
    nav, tracker = _nav()
    out = nav.step((1.0, 3.0, 0.0), 0.0)
    assert out.replanned and out.replan_reason == "start" and out.replan_error is None
    wp = out.waypoints
    assert wp[0].tolist() == [1.0, 3.0] and wp[-1].tolist() == [10.0, 3.0]
    steps = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    assert np.allclose(steps, 1.0)
    assert np.array_equal(tracker.paths[-1], wp)
    assert tracker.yaw[-1] == 0.0  # the goal's heading ends the tracker's path
    again = nav.step((1.1, 3.0, 0.0), 0.2)
    assert not again.replanned and again.replan_reason is None


def test_the_trackers_prepare_is_called_once_when_made_and_is_optional():
    class Preparing(RecordingTracker):
        prepared = 0

        def prepare(self) -> int:
            self.prepared += 1
            return 0

    tracker = Preparing()
    nav = Navigator(_room(), tracker, "astar", geometry=RobotGeometry(planning_radius=0.5))
    nav.set_goal((10.0, 3.0, 0.0))
    nav.step((1.0, 3.0, 0.0), 0.0)
    assert tracker.prepared == 1
    _nav()  # RecordingTracker has no prepare(): accepted


def test_a_tracker_with_set_people_gets_the_grown_discs_every_step():
    handed: list = []

    class PeopleAware(RecordingTracker):
        def set_people(self, discs, speeds=None, velocities=None) -> None:
            handed.append(None if discs is None else (np.array(discs), np.array(speeds)))

    tracker = PeopleAware()
    nav = Navigator(_room(), tracker, "astar", geometry=RobotGeometry(planning_radius=0.5))
    nav.set_goal((10.0, 3.0, 0.0))
    crowd = Pedestrians([0, 1], [[5.0, 3.0], [6.0, 2.0]], [[0.0, 0.0], [0.3, 0.4]], [0.3, 0.25])
    nav.step((1.0, 3.0, 0.0), 0.0, people=crowd)
    nav.step((1.0, 3.0, 0.0), 0.2)
    margin = nav.config.people_margin
    discs, speeds = handed[0]
    assert np.array_equal(discs, [[5.0, 3.0, 0.3 + margin], [6.0, 2.0, 0.25 + margin]])
    np.testing.assert_allclose(speeds, [0.0, 0.5])
    assert handed[1] is None  # nobody tracked this step: nobody handed over
    _nav()[0].step((1.0, 3.0, 0.0), 0.0, people=crowd)  # no set_people: nothing to hand


def test_replans_every_period():
    nav, tracker = _nav(replan_period=1.0)
    reasons = [nav.step((1.0 + 0.1 * k, 3.0, 0.0), 0.2 * k).replan_reason for k in range(12)]
    assert reasons[0] == "start"
    assert [k for k, r in enumerate(reasons) if r == "period"] == [5, 10]
    assert nav.replans == 3 and len(tracker.paths) == 3


def test_no_replans_near_the_goal_or_once_the_tracker_is_done():
    """Within ``final_approach`` of the goal the tracker finishes the current path: a
    replan from a pose on the goal hands it a path of a few millimetres, whose last
    direction (the tracker's final reference) is arbitrary. Nor once it is done."""
    nav, tracker = _nav(replan_period=0.2, min_replan_interval=0.2, final_approach=0.4)
    xs = (8.0, 9.0, 9.5, 9.65, 9.99, 10.02)
    reasons = [nav.step((x, 3.0, 0.0), round(0.2 * k, 9)).replan_reason for k, x in enumerate(xs)]
    assert reasons == ["start", "period", "period", None, None, None]
    assert len(tracker.paths) == 3 and tracker.paths[-1][0].tolist() == [9.5, 3.0]
    # Back out of reach of the goal: replanning resumes; a tracker that is done stops it.
    assert nav.step((9.0, 3.0, 0.0), 1.2).replan_reason == "period"
    tracker.finished = True
    assert nav.step((8.0, 3.0, 0.0), 1.4).replan_reason is None


def test_blocked_path_replans_around_the_unmapped_obstacle():
    nav, _ = _nav()
    first = nav.step((1.0, 3.0, 0.0), 0.0)
    assert np.allclose(first.path[:, 1], 3.0)  # straight along y = 3
    box = np.array([[5.0, y] for y in np.linspace(2.6, 3.4, 9)])  # a wall piece across it
    out = nav.step((1.2, 3.0, 0.0), 1.2, scans=[_scan_of(box)])
    assert out.replan_reason == "blocked" and out.replanned
    # The new path keeps the planning radius (less a cell) from every point of the box.
    pts = np.linspace(0, 1, 200)
    dense = np.vstack([a + pts[:, None] * (b - a) for a, b in zip(out.path[:-1], out.path[1:])])
    gap = np.linalg.norm(dense[:, None, :] - box[None], axis=2).min()
    assert gap >= 0.5 - 0.1
    assert len(out.obstacles) >= 1  # the box reached the tracker too


def test_mapped_walls_and_people_do_not_block():
    nav, _ = _nav()
    nav.step((1.0, 3.0, 0.0), 0.0)
    wall = np.array([[x, 0.05] for x in np.linspace(2, 8, 30)])  # on the mapped border wall
    person = Pedestrians([0], [[5.0, 3.0]], [[0.0, 0.0]], 0.3)
    ring = (
        5.0 + 0.3 * np.cos(np.linspace(0, np.pi, 10)),
        3.0 + 0.3 * np.sin(np.linspace(0, np.pi, 10)),
    )
    body = np.column_stack(ring)
    out = nav.step((1.2, 3.0, 0.0), 1.5, scans=[_scan_of(np.vstack([wall, body]))], people=person)
    assert out.replan_reason is None
    # Without the track the same returns are an unknown obstacle on the path.
    out = nav.step((1.2, 3.0, 0.0), 1.7, scans=[_scan_of(body)])
    assert out.replan_reason == "blocked"


def test_failed_replan_keeps_the_path():
    nav, _ = _nav()
    first = nav.step((1.0, 3.0, 0.0), 0.0)
    wall = np.array([[6.0, y] for y in np.linspace(0.1, 5.9, 80)])  # closes the room
    out = nav.step((1.0, 3.0, 0.0), 2.0, scans=[_scan_of(wall)])
    assert out.replan_reason == "blocked" and not out.replanned
    assert out.replan_error.startswith("NoValidPathFound")
    assert np.array_equal(out.path, first.path)
    # No retry before min_replan_interval.
    assert nav.step((1.0, 3.0, 0.0), 2.2, scans=[_scan_of(wall)]).replan_reason is None


def test_start_inside_the_inflation_is_moved_out():
    nav, _ = _nav()
    out = nav.step((1.0, 0.45, 0.0), 0.0)  # 0.4 m from the wall, radius 0.5
    assert out.path[0].tolist() == [1.0, 0.45]  # the path still begins at the robot
    assert out.path[1, 1] >= 0.5


def test_people_cost_trigger_and_density():
    layout = CameraLayout(_room(), [Camera.rectangle("all", 0.0, 0.0, 12.0, 6.0)])
    tracker = RecordingTracker()
    cfg = NavigatorConfig(
        replan_people_cost=True,
        proxemic_weight=2.0,
        people_cost_change=0.05,
        crowd_weight=0.00625,  # 1 per unit of probability: 0.1 m cells, a 1.6 m band
    )
    nav = Navigator(
        _room(), tracker, "astar", cfg, cameras=layout, geometry=RobotGeometry(planning_radius=0.5)
    )
    nav.set_goal((10.0, 3.0))
    nav.step((1.0, 3.0, 0.0), 0.0, camera_counts=[0])
    crowd = Pedestrians([0, 1], [[5.0, 3.0], [6.0, 3.2]], [[-1.0, 0.0], [-1.0, 0.0]], 0.3)
    out = nav.step((1.0, 3.0, 0.0), 1.5, people=crowd, camera_counts=[2])
    assert out.replan_reason == "people_cost" and out.replanned
    # The new path goes round the people's personal space.
    assert np.abs(out.path[:, 1] - 3.0).max() > 0.5


def test_scan_segments_split_corners_where_hulls_cover_the_room():
    corner = np.vstack(
        [
            np.column_stack([np.linspace(0, 3, 31), np.zeros(31)]),
            np.column_stack([np.full(30, 3.0), np.linspace(0.1, 3, 30)]),
        ]
    )
    inside = np.array([2.0, 1.0])  # free space in the corner's room
    segs = scan_segments(corner)
    assert len(segs) == 2
    hull = extract_obstacles(corner, shape="hull")[0]
    from shapely.geometry import Point, Polygon

    assert Polygon(hull).contains(Point(inside))  # why segments are the default
    assert all(len(s) == 2 for s in segs)
    gaps = scan_segments(np.array([[0, 0], [0.1, 0], [5, 0], [5.1, 0], [9, 9]]))
    assert [s.tolist() for s in gaps] == [[[0, 0], [0.1, 0]], [[5, 0], [5.1, 0]]]


def test_errors():
    tracker = RecordingTracker()
    nav = Navigator(_room(), tracker)
    with pytest.raises(InvalidArgument, match="no goal"):
        nav.step((1.0, 3.0, 0.0), 0.0)
    nav.set_goal((10.0, 3.0))
    with pytest.raises(InvalidArgument):
        nav.step((1.0, np.nan, 0.0), 0.0)
    with pytest.raises(InvalidArgument, match="no cameras"):
        nav.step((1.0, 3.0, 0.0), 0.0, camera_counts=[1])
    with pytest.raises(InvalidArgument, match="triple"):
        nav.step((1.0, 3.0, 0.0), 0.0, scans=[(np.ones(3), np.zeros(3))])
    strict = Navigator(_room(), tracker, config=NavigatorConfig(start_snap=0.0))
    strict.set_goal((10.0, 3.0))
    with pytest.raises(StartOccupied):
        strict.step((0.05, 3.0, 0.0), 0.0)
    with pytest.raises(InvalidPlanner):
        Navigator(_room(), tracker, "no_such_planner")
    with pytest.raises(InvalidArgument):
        Navigator(_room(), object())
    with pytest.raises(InvalidArgument):
        NavigatorConfig(replan_people_cost=True)
    with pytest.raises(InvalidArgument):
        NavigatorConfig(obstacle_model="hulls")


def test_first_plan_failure_raises():
    data = np.zeros((60, 120), np.int8)
    data[:, 60] = 100
    tracker = RecordingTracker()
    chair = RobotGeometry(body_radius=0.3, planning_radius=0.3)
    nav = Navigator(OccupancyGrid(data, 0.1), tracker, geometry=chair)
    nav.set_goal((10.0, 3.0))
    with pytest.raises(NoValidPathFound):
        nav.step((1.0, 3.0, 0.0), 0.0)


def test_waypoints_keep_every_corner_of_the_plan():
    from crowdplan.navigation import corner_waypoints

    path = np.array([[0.0, 0.0], [2.3, 0.0], [2.3, 0.4], [0.0, 3.0], [0.0, 3.0]])
    wp = corner_waypoints(path, 1.0)
    for v in path:
        assert np.min(np.hypot(*(wp - v).T)) <= 1e-12  # no corner replaced by a chord
    steps = np.hypot(*np.diff(wp, axis=0).T)
    assert np.all(steps <= 1.0 + 1e-12) and np.all(steps > 0)
    np.testing.assert_array_equal(wp[[0, -1]], path[[0, -1]])


def test_plan_results_give_the_navigators_waypoints():
    """One waypoint rule: a plan's waypoints are the ones the navigator hands the tracker."""
    from crowdplan.maps.bundled import load_map
    from crowdplan.planners import Problem, corner_waypoints, make_planner

    problem = Problem(load_map("station"), start=(20.0, 1.5), goal=(27.5, 23.8), robot_radius=0.45)
    result = make_planner("astar", shortcut=True).plan(problem)
    assert len(result.positions) > 3  # the path turns
    np.testing.assert_array_equal(
        result.waypoints(1.0), corner_waypoints(result.positions, 1.0)[1:]
    )
    for v in result.positions[1:]:
        assert np.min(np.hypot(*(result.waypoints(1.0) - v).T)) <= 1e-12


# ------------------------------------------- the two loops and their fields
class _UpdateOnly:
    """A replanner object: ``update`` only (never called here)."""

    def update(self, robot_state, people, t):  # pragma: no cover - not stepped
        raise AssertionError("not stepped")


def test_navigator_picks_the_loop_and_both_are_navigators():
    from crowdplan.navigation import PlannerNavigator, ReplannerNavigator

    tracker = RecordingTracker()
    planner = Navigator(_room(), tracker, "astar")
    replanner = Navigator(_room(), tracker, "rrtx")  # RRTX is made at the first step
    given = Navigator(_room(), tracker, _UpdateOnly())
    assert type(planner) is PlannerNavigator and not planner.is_replanner
    assert type(replanner) is ReplannerNavigator and replanner.is_replanner
    assert type(given) is ReplannerNavigator and given.replanner is not None
    assert all(isinstance(n, Navigator) for n in (planner, replanner, given))
    assert planner.replanner is None and replanner.planner is None
    # Given as a class, the loop is fixed: "rrtx" is then the one-shot RRTX planner.
    assert PlannerNavigator(_room(), tracker, "rrtx").planner is not None
    with pytest.raises(InvalidArgument, match="no replanner named 'astar'"):
        ReplannerNavigator(_room(), tracker, "astar")


@pytest.mark.parametrize(
    "field, value",
    [
        ("proxemic_weight", 1.0),
        ("crowd_weight", 1.0),
        ("replan_period", 0.2),
        ("replan_when_blocked", False),
        ("min_replan_interval", 0.2),
        ("people_as_obstacles", True),
        ("planner_max_iterations", 100),
        ("planner_time_limit", 0.5),
        ("start_snap", 0.0),
        ("unknown", "free"),
        ("obstacle_memory", 1.0),
    ],
)
def test_a_planner_field_set_for_a_replanner_is_refused_by_name(field, value):
    config = NavigatorConfig(**{field: value})
    for planner in ("rrtx", _UpdateOnly()):
        with pytest.raises(
            InvalidArgument, match=rf"NavigatorConfig\.{field} = .* only to a planner"
        ):
            Navigator(_room(), RecordingTracker(), planner, config)
    Navigator(_room(), RecordingTracker(), "astar", config)  # the planner loop reads it


@pytest.mark.parametrize(
    "field, value", [("replan_rate", 2.0), ("invalid_hold", 0.5), ("timed_tracking", False)]
)
def test_a_replanner_field_set_for_a_planner_is_refused_by_name(field, value):
    config = NavigatorConfig(**{field: value})
    with pytest.raises(
        InvalidArgument, match=rf"NavigatorConfig\.{field} = .* only to a replanner"
    ):
        Navigator(_room(), RecordingTracker(), "astar", config)
    Navigator(_room(), RecordingTracker(), "rrtx", config)  # the replanner loop reads it


def test_every_refused_field_is_named_and_defaults_are_accepted():
    config = NavigatorConfig(proxemic_weight=2.0, replan_period=1.0)
    with pytest.raises(InvalidArgument, match=r"replan_period = 1\.0, proxemic_weight = 2\.0"):
        Navigator(_room(), RecordingTracker(), "rrtx", config)
    # Fields given at their defaults, and fields both loops read, are fine either way.
    shared = NavigatorConfig(seed=3, final_approach=0.3, people_margin=0.1)
    defaults = NavigatorConfig(replan_period=None, proxemic_weight=0.0, replan_rate=None)
    for config in (shared, defaults):
        Navigator(_room(), RecordingTracker(), "rrtx", config)
        Navigator(_room(), RecordingTracker(), "astar", config)


def test_every_config_field_belongs_to_one_loop_or_both():
    import dataclasses

    from crowdplan.navigation.config import PLANNER_FIELDS, REPLANNER_FIELDS

    names = {f.name for f in dataclasses.fields(NavigatorConfig)}
    assert PLANNER_FIELDS <= names and REPLANNER_FIELDS <= names
    assert not PLANNER_FIELDS & REPLANNER_FIELDS
    with pytest.raises(InvalidArgument, match="loop must be"):
        NavigatorConfig().inapplicable("both")  # type: ignore[arg-type]


# ------------------------------------------- one geometry for planner and tracker
def test_the_navigator_hands_its_geometry_to_the_tracker():
    from crowdplan.tracking import OmniMPC, WheelchairMPC, WheelchairParams

    chair = RobotGeometry(body_radius=0.35, planning_radius=0.5, p_margin=0.3)
    mpc = WheelchairMPC()
    nav = Navigator(_room(), mpc, "astar", geometry=chair)
    assert (mpc.params.robot_radius, mpc.params.body_radius) == (0.3, 0.35)
    nav.set_goal((10.0, 3.0))
    out = nav.step((1.0, 3.0, 0.0), 0.0)
    assert out.plan.stats.planner == "astar"
    # the plan keeps the planning radius from the walls (y = 0.05 and 5.95 cell centres)
    assert np.all(np.abs(out.path[:, 1] - 3.0) <= 3.0 - 0.05 - 0.5 + 1e-9)
    omni = OmniMPC()
    Navigator(_room(), omni, "astar", geometry=chair)
    assert omni.params.robot_radius == 0.35  # the platform's centre keeps the body's radius
    # Body planes turned off stay off; a radius set to something else is refused.
    off = WheelchairMPC(WheelchairParams(body_radius=None))
    Navigator(_room(), off, "astar", geometry=chair)
    assert (off.params.robot_radius, off.params.body_radius) == (0.3, None)
    with pytest.raises(InvalidArgument, match=r"robot_radius is 0\.25 but .* p_margin 0\.3"):
        Navigator(_room(), WheelchairMPC(WheelchairParams(robot_radius=0.25)), geometry=chair)
    with pytest.raises(InvalidArgument, match="geometry must be a RobotGeometry"):
        Navigator(_room(), RecordingTracker(), geometry=0.4)


def test_a_replanners_seed_comes_from_the_config_not_its_options():
    with pytest.raises(InvalidArgument, match=r"may not set 'seed': NavigatorConfig\.seed"):
        Navigator(_room(), RecordingTracker(), "rrtx", planner_options={"seed": 0})
