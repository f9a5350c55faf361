"""Replanners in the navigator (RRTX), the social-navigation baselines and their bad input.

* The replanner protocol with a scripted test double: rate, timed path handed
  over with its times, the ``valid == False`` rule (keep, then hold), the final
  approach, a registered factory per goal.
* RRTX in closed loop on a small room with a few people: reaches the goal with
  no collision; every valid path RRTX returned is collision-free by the
  independent oracle (``tests/oracles.py``).
* The baselines: A* with people as inflated obstacles at 5 Hz, static RRT*.
* Bad input in closed loop: goal unreachable within the horizon, the robot off
  the tree (teleported; inside a wall), NaN people, people outside the map.
* ``crowdplan simulate --planner rrtx --animate`` end to end.
"""

from __future__ import annotations

import importlib.util
import io
import itertools
import json
import pickle
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from crowdplan.bench import social_nav
from crowdplan.cli import main
from crowdplan.core import InvalidArgument
from crowdplan.humans.scenarios import corridor_head_on, perpendicular_crossing
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.navigation import (
    RRTX_CLOSED_LOOP,
    Navigator,
    NavigatorConfig,
    register_replanner,
    replanner_names,
)
from crowdplan.planners.rrtx import PathParts, RRTXReplanner, TimedPath
from crowdplan.robots import RobotGeometry
from crowdplan.sim import SimConfig, simulate
from crowdplan.tracking.base import Command
from tests.oracles import path_is_collision_free

CHAIR = RobotGeometry(planning_radius=0.4)  # planning with the body's own radius
SMALL_RRTX = {"initial_samples": 400, "samples_per_update": 10, "max_nodes": 1200}


def _room(width: float = 10.0, height: float = 4.0, res: float = 0.05) -> OccupancyGrid:
    nx, ny = round(width / res), round(height / res)
    data = np.zeros((ny, nx), np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    return OccupancyGrid(data, res, (-width / 2, -height / 2, 0.0), name="room")


class RecordingTracker:
    """Test double: remembers every path (and times) it was given; never done."""

    def __init__(self) -> None:
        self.paths: list[tuple[np.ndarray, np.ndarray | None]] = []

    def set_path(self, positions, yaw=None, times=None) -> None:
        self.paths.append((np.asarray(positions), None if times is None else np.asarray(times)))

    def step(self, state, t, obstacles=()):
        return Command(0.0, 0.0, (0.0, 0.0), "tracking")

    @property
    def done(self) -> bool:
        return False

    def reset(self) -> None:
        pass


class ScriptedReplanner:
    """Test double: returns a straight timed path to its goal, or invalid when told."""

    def __init__(self, goal, valid=()) -> None:
        self.goal = np.asarray(goal, float)[:2]
        self.valid = list(valid)
        self.calls: list[float] = []

    def update(self, robot_state, people, t):
        self.calls.append(t)
        ok = self.valid.pop(0) if self.valid else True
        xy = np.asarray(robot_state, float)[:2]
        if not ok:
            hold = PathParts(0, 10, 0, 0, 10)
            return TimedPath(np.array([xy, xy]), np.array([t, t + 10]), hold, False)
        d = float(np.hypot(*(self.goal - xy)))
        parts = PathParts(d, d, 0, 0, d)
        return TimedPath(np.array([xy, self.goal]), np.array([t, t + d / 0.5]), parts)


# ---------------------------------------------------------- the protocol
def test_replanner_is_updated_at_its_rate_and_its_times_reach_the_tracker():
    tracker = RecordingTracker()
    rep = ScriptedReplanner((4.0, 0.0))
    nav = Navigator(_room(), tracker, rep, NavigatorConfig(replan_rate=2.5))
    nav.set_goal((4.0, 0.0))
    assert nav.is_replanner and nav.rate == 2.5
    reasons = [nav.step((-4.0, 0.0, 0.0), round(0.2 * k, 9)).replan_reason for k in range(5)]
    assert reasons == ["start", None, "rate", None, "rate"]
    assert rep.calls == [0.0, 0.4, 0.8]
    pos, times = tracker.paths[-1]
    assert times is not None and times[0] == 0.8 and pos[-1].tolist() == [4.0, 0.0]


def test_default_rate_is_the_replanners_five_hertz():
    grid = _room()
    rep = RRTXReplanner(grid, (4.0, 0.0), 0.5)
    nav = Navigator(grid, RecordingTracker(), rep)
    assert nav.rate == 5.0  # RRTXConfig.replan_rate: every control period of 0.2 s


def test_invalid_path_keeps_the_previous_one_then_holds():
    tracker = RecordingTracker()
    rep = ScriptedReplanner((4.0, 0.0), valid=[True, False, False, False, False])
    nav = Navigator(_room(), tracker, rep, NavigatorConfig(invalid_hold=0.5))
    nav.set_goal((4.0, 0.0))

    def step(k: int):
        return nav.step((-4.0 + 0.1 * k, 0.0, 0.0), round(0.2 * k, 9))

    first = step(0)
    assert first.replanned and first.replan_error is None and len(tracker.paths) == 1
    # t = 0.2, 0.4, 0.6: less than invalid_hold after the first invalid update: kept.
    for k in (1, 2, 3):
        out = step(k)
        assert not out.replanned and "kept the previous path" in out.replan_error
        assert len(tracker.paths) == 1 and np.array_equal(out.path, first.path)
    # t = 0.8: 0.6 s after it: brake to a one-point path at the chair's position.
    out = step(4)
    assert "braking to a hold point" in out.replan_error
    hold_pos, hold_times = tracker.paths[-1]
    assert hold_times is None and hold_pos.tolist() == [[-3.6, 0.0]]
    # Valid again: a timed path from the robot.
    out = step(5)
    assert out.replanned and out.replan_error is None
    pos, times = tracker.paths[-1]
    assert len(tracker.paths) == 3 and times is not None and pos[0].tolist() == [-3.5, 0.0]


def test_final_approach_hands_the_straight_leg_and_stops_updating():
    tracker = RecordingTracker()
    rep = ScriptedReplanner((4.0, 0.0))
    nav = Navigator(_room(), tracker, rep, NavigatorConfig(final_approach=0.4))
    nav.set_goal((4.0, 0.0))
    nav.step((3.0, 0.0, 0.0), 0.0)
    out = nav.step((3.7, 0.0, 0.0), 0.2)
    assert out.replan_reason is None and rep.calls == [0.0]
    pos, times = tracker.paths[-1]
    assert times is None and pos.tolist() == [[3.7, 0.0], [4.0, 0.0]]
    nav.step((3.8, 0.0, 0.0), 0.4)
    assert rep.calls == [0.0] and len(tracker.paths) == 2


def test_registered_factory_is_made_for_each_goal():
    made = []

    def factory(grid, goal, robot_radius, *, seed=0, **options):
        made.append((goal.tolist(), robot_radius, seed, options))
        return ScriptedReplanner(goal)

    register_replanner("scripted-test", factory)
    assert "scripted-test" in replanner_names()
    nav = Navigator(
        _room(), RecordingTracker(), "scripted-test", NavigatorConfig(seed=3),
        planner_options={"knob": 1}, geometry=RobotGeometry(planning_radius=0.5),
    )  # fmt: skip
    nav.set_goal((4.0, 0.0))
    nav.step((-4.0, 0.0, 0.0), 0.0)
    nav.set_goal((2.0, 1.0))
    nav.step((-4.0, 0.0, 0.0), 0.2)
    assert made == [([4.0, 0.0], 0.5, 3, {"knob": 1}), ([2.0, 1.0], 0.5, 3, {"knob": 1})]
    with pytest.raises(InvalidArgument, match="not callable"):
        register_replanner("broken", 42)  # type: ignore[arg-type]


def test_rrtx_factory_sets_the_closed_loop_rules_unless_given():
    """The ``"rrtx"`` factory's config is ``RRTX_CLOSED_LOOP`` (no fade, capped spread,
    commitment, joined path; RRTX module notes, "Closed loop among people") under the
    navigator's seed and the options given, which override it."""
    people = Pedestrians([1], [[0.0, 1.0]], [[0.0, -0.5]])
    made = []
    for options in ({}, {"commit_margin": None, "prediction_fade": 1.0}):
        nav = Navigator(_room(), RecordingTracker(), "rrtx", NavigatorConfig(seed=4),
                        planner_options={**SMALL_RRTX, **options})  # fmt: skip
        nav.set_goal((4.0, 0.0))
        assert nav.step((-4.0, 0.0, 0.0), 0.0, people=people).timed_path.valid
        made.append(nav.replanner.cfg)
    rules, overridden = made
    assert {k: getattr(rules, k) for k in RRTX_CLOSED_LOOP} == RRTX_CLOSED_LOOP
    assert rules.seed == 4 and rules.initial_samples == SMALL_RRTX["initial_samples"]
    assert overridden.commit_margin is None and overridden.prediction_fade == 1.0
    assert overridden.people_max_std == RRTX_CLOSED_LOOP["people_max_std"]


def test_a_given_replanner_keeps_its_own_goal():
    nav = Navigator(_room(), RecordingTracker(), ScriptedReplanner((4.0, 0.0)))
    with pytest.raises(InvalidArgument, match="own goal"):
        nav.set_goal((2.0, 0.0))


# ---------------------------------------------------------- closed loop
def _rrtx_run(n_people: int, seed: int, half: float, samples: dict, time_limit: float):
    cfg = SimConfig(
        map=_room(10.0, 9.0, 0.1),  # the crossing's people walk between y = -4 and 4
        scenario="perpendicular_crossing",
        n_people=n_people,
        seed=seed,
        start=(-half, 0.0, 0.0),
        goal=(half, 0.0),
        planner="rrtx",
        planner_options={**samples, "time_horizon": 30.0},
        time_limit=time_limit,
        record_scans=True,
    )
    return simulate(cfg, progress=False)


def _check_rrtx_run(r) -> None:
    m = r.metrics
    assert r.outcome == "success", m["status_counts"]
    assert m["people_collisions"] == 0 and not m["wall_collision"]
    assert m["n_people"] >= 1 and m["min_distance_to_people"] > 0
    assert m["replans"] > 10 and m["invalid_updates"] == 0
    timed = [f["timed_path"] for f in r.frames if "timed_path" in f]
    assert timed and all(np.all(np.diff(times) > 0) for _, times, _ in timed)
    # Every 10th path RRTX returned is clear of the walls by the independent oracle
    # (the first point is the chair's own pose, which may be inside the planning radius).
    for pos, _, valid in timed[:: max(1, len(timed) // 10)]:
        assert valid and path_is_collision_free(r.planner_map, pos[1:], 0.6 - 0.05)


def test_rrtx_drives_to_the_goal_among_people_without_collision():
    # One person pacing across the chair's path (5 m). Two pacing people (seed 1) make
    # this small tree time out.
    _check_rrtx_run(_rrtx_run(1, 1, 2.5, SMALL_RRTX, 30.0))


@pytest.mark.slow
def test_rrtx_crosses_three_people_in_closed_loop():
    samples = {"initial_samples": 800, "samples_per_update": 20, "max_nodes": 2000}
    _check_rrtx_run(_rrtx_run(3, 1, 3.5, samples, 45.0))


def test_campaign_run_config_defaults_overrides_and_bad_names():
    cfg = social_nav.run_config("circle", 10, 3, "rrtx")
    assert (cfg.planner, cfg.n_people, cfg.seed, cfg.scenario) == ("rrtx", 10, 3, "circle_crossing")
    assert cfg.planner_options == social_nav.RRTX_OPTIONS and cfg.goal == (5.5, 0.0)
    assert cfg.map.size_m == pytest.approx((14.0, 10.0)) and cfg.map.resolution == 0.05
    small = social_nav.run_config("crossing", 3, 0, "rrtx", 20.0, room_size=(10.0, 9.0, 0.1),
                                  robot_x=2.5, rrtx_options={"max_nodes": 800},
                                  rrtx_planner="mine", record_scans=True)  # fmt: skip
    assert (small.planner, small.planner_options, small.start) == ("mine", {"max_nodes": 800},
                                                                   (-2.5, 0.0, 0.0))  # fmt: skip
    assert small.map.resolution == 0.1 and small.record_scans and small.time_limit == 20.0
    assert social_nav.run_config("head_on", 5, 0, "rrtstar_static").map is None
    assert cfg.tracker == "mpc"  # the defaults; tracker parameters make a picklable factory
    relaxing = social_nav.run_config("head_on", 5, 0, "astar_people",
                                     tracker_params={"fallback_robot_radius": 0.1})  # fmt: skip
    made = pickle.loads(pickle.dumps(relaxing.tracker))()
    assert made.params.fallback_robot_radius == 0.1
    with pytest.raises(InvalidArgument, match="unknown scenario 'hall'"):
        social_nav.run_config("hall", 5, 0, "rrtx")
    with pytest.raises(InvalidArgument, match="unknown method 'dwa'"):
        social_nav.run_config("crossing", 5, 0, "dwa")


def test_crowdnav_and_replay_cells_and_the_people_planes_variant(monkeypatch):
    cfg = social_nav.run_config("crowdnav_circle", 5, 2, "astar_people")
    assert (cfg.scenario, cfg.people_see_robot, cfg.start[:2], cfg.goal) == (
        "circle_crossing", False, (0.0, -4.0), (0.0, 4.0)
    )  # fmt: skip
    assert social_nav.run_config("crowdnav_square", 10, 0, "rrtx").scenario == "square_crossing"
    assert social_nav.run_config("crossing", 5, 0, "rrtx").people_see_robot is True
    # A replay cell: the seed is the scene's episode, its people ignore the chair.
    replay = social_nav.run_config("replay_zara1", 0, 3, "rrtx")
    empty = social_nav.run_config("empty_zara1", 0, 3, "rrtx")
    assert replay.replay is not None and replay.people_see_robot is False
    assert empty.replay is None and empty.scenario is None
    assert replay.start == empty.start and replay.goal == empty.goal
    with pytest.raises(InvalidArgument, match=r"not an episode of zara1 \(0 \.\. 39\)"):
        social_nav.run_config("replay_zara1", 0, 40, "rrtx")
    # "METHOD (people planes)" runs the same method with the people-aware tracker.
    seen = []

    def record(config, progress):
        t = config.tracker
        seen.append(t if isinstance(t, str) else t().params.people_planes)
        raise RuntimeError("stop before the run")

    monkeypatch.setattr(social_nav, "simulate", record)
    rows = [social_nav.run_one(("crowdnav_circle", 5, 0, m), 10.0, 100)
            for m in ("astar_people", "astar_people" + social_nav.PEOPLE_PLANES)]  # fmt: skip
    assert seen == ["mpc", True] and all(r["outcome"] == "error" for r in rows)


def test_campaign_script_refuses_to_resume_with_other_tracker_parameters(tmp_path: Path):
    path = Path(__file__).parents[1] / "benchmarks" / "social_nav.py"
    spec = importlib.util.spec_from_file_location("social_nav_script", path)
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    out = tmp_path / "campaign.json"
    row = {"scenario": "crossing", "people": 5, "seed": 0, "method": "rrtx", "outcome": "success"}
    out.write_text(json.dumps({"meta": {"tracker_params": None}, "runs": [row]}))
    with pytest.raises(SystemExit, match="resume it with the same --fallback-"):
        script.main(["--fallback-radius", "0.1", "--json", str(out), "--seeds", "1"])
    assert json.loads(out.read_text())["runs"] == [row]  # untouched
    with pytest.raises(SystemExit, match="resume it with the same --fallback-"):
        script.main(["--json", str(out), "--seeds", "1"])  # the default: with the fallback
    bad = (
        (["--no-fallback", "--fallback-radius", "0.1"], "contradicts"),
        (["--fallback-person-speed", "fast"], "not a number or 'none'"),
        (["--fallback-radius", "0.1", "--fallback-person-speed", "-1"], "fallback_person_speed"),
    )
    for options, message in bad:
        with pytest.raises(SystemExit, match=message):
            script.main([*options, "--json", str(out), "--seeds", "1"])
    assert json.loads(out.read_text())["runs"] == [row]
    # A file from before the fallback QP (no tracker_params) resumes with --no-fallback (its one
    # run is done: nothing runs, the file stays as it was).
    only = ["--seeds", "1", "--scenarios", "crossing", "--people", "5", "--methods", "rrtx"]
    assert script.main(["--no-fallback", "--json", str(out), *only]) == 0
    assert json.loads(out.read_text())["runs"] == [row]
    # What a new file records: every value, whatever later defaults.
    assert script._tracker_params(None, None, False) == {
        "fallback_robot_radius": 0.1, "fallback_person_speed": 0.5
    }  # fmt: skip
    assert script._tracker_params(0.2, "none", False) == {
        "fallback_robot_radius": 0.2, "fallback_person_speed": None
    }  # fmt: skip
    v7 = {"tracker_params": {"fallback_robot_radius": 0.1}}  # the fallback for everyone
    assert script._saved_tracker_params(v7) == script._tracker_params(0.1, "none", False)


def test_paired_changes_count_run_by_run_on_shared_runs_only():
    def row(seed, method, success, t=None, people=5):
        return {"scenario": "head_on", "people": people, "seed": seed, "method": method,
                "success": success, "time_to_goal": t}  # fmt: skip

    ours = [row(0, "rrtx", True, 30.0), row(1, "rrtx", True, 31.0), row(2, "rrtx", False),
            row(3, "rrtx", True, 40.0), row(0, "astar_people", False),
            row(9, "rrtx", True, 1.0)]  # fmt: skip
    theirs = [row(0, "rrtx", True, 33.0), row(1, "rrtx", False), row(2, "rrtx", True, 35.0),
              row(3, "rrtx", False), row(0, "astar_people", False),
              row(0, "rrtx", True, people=10)]  # fmt: skip
    changes = social_nav.paired_changes(ours, theirs)
    # Seed 9 and the 10-person run are not in both: left out.
    assert [(c["method"], c["runs"], c["gained"], c["lost"]) for c in changes] == [
        ("rrtx", 4, 2, 1), ("astar_people", 1, 0, 0)
    ]  # fmt: skip
    rrtx, astar = changes
    assert rrtx["time_to_goal_change_median"] == -3.0  # seed 0 only: both finished
    assert rrtx["p_value"] == 1.0 and astar["p_value"] == 1.0  # 2 against 1; nothing changed
    assert astar["time_to_goal_change_median"] is None
    many = [row(s, "rrtx", True, 20.0) for s in range(12)]
    none = [row(s, "rrtx", False) for s in range(12)]
    assert social_nav.paired_changes(many, none)[0]["p_value"] == pytest.approx(2 * 0.5**12)
    out = io.StringIO()
    social_nav.print_paired(changes, out)
    assert "| head_on | 5 | rrtx | 4 | 2 | 1 | 1 | -3.0 |" in out.getvalue()


def test_campaign_summary_counts_and_medians_per_cell():
    def row(seed, method, outcome, **kw):
        base = dict(scenario="crossing", people=5, seed=seed, method=method, outcome=outcome,
                    success=outcome == "success", people_collisions=0, wall_collision=False,
                    min_distance_to_people=0.1 * (seed + 1), personal_space_time=float(seed),
                    time_to_goal=20.0 + seed if outcome == "success" else None,
                    final_distance=0.0 if outcome == "success" else 3.0,
                    planning_time_median=0.05, planning_time_p95=0.2, wall_s=1.0)  # fmt: skip
        return base | kw

    rows = [row(0, "rrtx", "success"), row(1, "rrtx", "timeout"),
            row(2, "rrtx", "success", people_collisions=2), row(0, "astar_people", "success"),
            dict(row(1, "astar_people", "error"), min_distance_to_people=None)]  # fmt: skip
    summary = {s["method"]: s for s in social_nav.summarise(rows)}
    rx, astar = summary["rrtx"], summary["astar_people"]
    assert (rx["runs"], rx["success"], rx["timeouts"], rx["collision_runs"]) == (3, 2, 1, 1)
    assert rx["people_collision_runs"] == 1 and rx["errors"] == 0
    assert rx["time_to_goal_median"] == 21.0  # over the successes only: 20 and 22
    assert rx["min_distance_median"] == pytest.approx(0.2) and rx["min_distance_min"] == 0.1
    assert rx["final_distance_median"] == 0.0  # over every run: 0, 3, 0
    assert (astar["runs"], astar["success"], astar["errors"]) == (2, 1, 1)
    assert astar["min_distance_median"] == pytest.approx(0.1)  # the error row has none
    other = [row(1, "rrtx", "success"), row(9, "rrtx", "success")]
    ours, theirs = social_nav.common_rows(rows, other)
    assert [r["seed"] for r in ours] == [1] and [r["seed"] for r in theirs] == [1]
    # A rerun of RRTX beside the other campaign's A*: its RRTX rows are ignored.
    rerun = [row(5, "rrtx", "success")]
    merged = social_nav.other_methods(rerun, rows)
    assert [(r["method"], r["seed"]) for r in merged] == [
        ("rrtx", 5), ("astar_people", 0), ("astar_people", 1)
    ]  # fmt: skip


@pytest.mark.slow
def test_rrtx_passes_twenty_people_at_the_plan_speed():
    """Campaign run ``head_on`` 20 people seed 6 (``benchmarks/social_nav.py`` settings):
    at the former plan speed of 0.4 m/s it timed out with the chair 10.3 m short of the
    goal, boxed in at the corridor's west end by the crowd that stops there (the partial
    campaign at that plan speed, and again with two later trackers); at
    ``RRTX_PLAN_SPEED`` = 0.5 m/s it arrives within the 60 s (41.6 and 45.8 s with those
    trackers). The closed loop is sensitive to the tracker's numerics: a failure here
    after a tracker change is a finding."""
    row = social_nav.run_one(("head_on", 20, 6, "rrtx"), 60.0, 3000)
    assert row["outcome"] == "success", row
    assert row["people_collisions"] == 0 and not row["wall_collision"]


def test_astar_baseline_keeps_inflated_people_out_and_replans_at_5_hz():
    grid = _room()
    tracker = RecordingTracker()
    cfg = NavigatorConfig(people_as_obstacles=True, replan_period=0.2, min_replan_interval=0.2)
    nav = Navigator(grid, tracker, "astar", cfg, planner_options={"shortcut": True}, geometry=CHAIR)
    nav.set_goal((4.0, 0.0))
    person = Pedestrians([1], [[0.0, 0.0]], [[0.0, 0.0]], 0.3)
    outs = [nav.step((-4.0, 0.0, 0.0), round(0.2 * k, 9), people=person) for k in range(4)]
    assert [o.replan_reason for o in outs] == ["start", "period", "period", "period"]
    path = outs[-1].path
    dense = np.vstack([np.linspace(a, b, 50) for a, b in itertools.pairwise(path)])
    clearance = np.hypot(*(dense - [0.0, 0.0]).T).min()
    # person radius 0.3 + inflation 0.2 + planning radius 0.4, less a cell of discretisation
    assert clearance >= 0.3 + 0.2 + 0.4 - grid.resolution
    # Without people as obstacles, A* goes straight through the person.
    plain = Navigator(grid, RecordingTracker(), "astar", geometry=CHAIR)
    plain.set_goal((4.0, 0.0))
    assert np.abs(plain.step((-4.0, 0.0, 0.0), 0.0, people=person).path[:, 1]).max() < 0.05


def test_astar_baseline_first_plan_ignores_a_person_on_the_goal():
    cfg = NavigatorConfig(people_as_obstacles=True, replan_period=0.2, min_replan_interval=0.2)
    nav = Navigator(_room(), RecordingTracker(), "astar", cfg, geometry=CHAIR)
    nav.set_goal((4.0, 0.0))
    on_goal = Pedestrians([1], [[4.0, 0.0]], [[0.0, 0.0]])
    first = nav.step((-4.0, 0.0, 0.0), 0.0, people=on_goal)
    assert first.replanned and first.path[-1].tolist() == [4.0, 0.0]
    again = nav.step((-4.0, 0.0, 0.0), 0.2, people=on_goal)
    assert not again.replanned and again.replan_error  # the replan fails: the path is kept


@pytest.mark.parametrize("goal", [(4.0, 0.0), (4.0, 0.0, np.pi / 2)])
def test_astar_baseline_at_5_hz_finishes_on_the_goal(goal):
    """Regression (the first 50-seed social-navigation campaign: 44 A* timeouts 0.0006-0.043 m
    from the goal).

    Replanning every 0.2 s on the goal gave the tracker a path of a few millimetres
    whose direction was arbitrary (behind a chair that had overrun the goal by 2 cm):
    the chair turned in place ("aligning", "tracking") instead of stopping, and a
    goal yaw's final heading was restarted by every replan. Within ``final_approach``
    the navigator now leaves the last metres to the tracker: a 4 m drive in an empty
    room arrives at 10.0 s (14.8 s with the quarter turn at the end), not 28.8 s
    (and a timeout with the yaw).
    """
    nav = NavigatorConfig(people_as_obstacles=True, replan_period=0.2, min_replan_interval=0.2)
    cfg = SimConfig(map=_room(), scenario=None, start=(0.0, 0.0, 0.0), goal=goal,
                    navigator=nav, time_limit=20.0, record_scans=False)  # fmt: skip
    result = simulate(cfg, progress=False)
    assert result.outcome == "success" and result.metrics["time_to_goal"] <= 16.0
    assert "aligning" not in set(result.control["status"])
    assert np.hypot(*(result.states[-1, :2] - goal[:2])) <= 0.1


def test_people_outside_the_map_are_ignored_by_the_astar_baseline():
    nav = Navigator(_room(), RecordingTracker(), "astar", NavigatorConfig(
        people_as_obstacles=True), geometry=CHAIR)  # fmt: skip
    nav.set_goal((4.0, 0.0))
    far = Pedestrians([1, 2], [[50.0, 0.0], [-6.0, 0.0]], [[0.0, 0.0], [1.0, 0.0]])
    out = nav.step((-4.0, 0.0, 0.0), 0.0, people=far)
    assert out.replanned and np.abs(out.path[:, 1]).max() < 0.05


def test_static_rrtstar_plans_once():
    cfg = SimConfig(
        map=_room(),
        scenario="perpendicular_crossing",
        n_people=2,
        seed=0,
        start=(-3.5, 0.0, 0.0),
        goal=(3.5, 0.0),
        planner="rrtstar",
        planner_options={},
        navigator=NavigatorConfig(replan_when_blocked=False, planner_max_iterations=500),
        time_limit=6.0,
        record_scans=False,
    )
    r = simulate(cfg, progress=False)
    assert r.metrics["replans"] == 1 and len(r.paths) == 1
    assert r.outcome in ("timeout", "success") and r.metrics["people_collisions"] == 0
    assert path_is_collision_free(r.planner_map, r.paths[0][1], 0.6 - 0.05)


# ---------------------------------------------------------- bad input
def test_goal_unreachable_within_the_horizon_brakes_and_holds():
    # 8 m at 0.5 m/s takes 16 s: a fixed 5 s horizon has no path to the goal (the
    # closed-loop rules' horizon_slack would widen it to 24 s).
    cfg = SimConfig(
        map=_room(),
        scenario=None,
        start=(-4.0, 0.0, 0.0),
        goal=(4.0, 0.0),
        planner="rrtx",
        planner_options={**SMALL_RRTX, "time_horizon": 5.0, "horizon_slack": None},
        time_limit=3.0,
        record_scans=True,
    )
    r = simulate(cfg, progress=False)
    assert r.outcome == "timeout"
    assert r.metrics["invalid_updates"] == 15  # every update, t = 0, 0.2, ..., 2.8 s
    assert all(not f["timed_path"][2] for f in r.frames)
    assert np.hypot(*(r.states[-1, :2] - [-4.0, 0.0])) < 0.05  # it never moved off


def test_robot_off_the_tree_reconnects_or_holds():
    grid = _room()
    tracker = RecordingTracker()
    nav = Navigator(grid, tracker, "rrtx", geometry=CHAIR,
                    planner_options=SMALL_RRTX)  # fmt: skip
    nav.set_goal((4.0, 0.0))
    assert nav.step((-4.0, 0.0, 0.0), 0.0).replan_error is None
    # Teleported 3 m away (a localisation jump): the path starts at the new pose.
    out = nav.step((-1.0, 1.0, 0.0), 0.2)
    assert out.replan_error is None and out.path[0].tolist() == [-1.0, 1.0]
    assert path_is_collision_free(grid, out.path, 0.4 - 0.05)
    # Inside the wall: nothing can connect; the previous path is kept, then the chair holds.
    errors = [nav.step((-4.98, 0.0, 0.0), 0.4 + 0.2 * k).replan_error for k in range(7)]
    assert all(errors), errors
    assert "kept" in errors[0] and "braking" in errors[-1]
    assert tracker.paths[-1][1] is None and tracker.paths[-1][0].tolist() == [[-4.98, 0.0]]


def test_people_with_nan_or_of_the_wrong_type_are_refused():
    with pytest.raises(InvalidArgument, match=r"NaN|finite"):
        Pedestrians([1], [[np.nan, 0.0]], [[0.0, 0.0]])
    nav = Navigator(_room(), RecordingTracker(), "rrtx", planner_options=SMALL_RRTX)
    nav.set_goal((4.0, 0.0))
    with pytest.raises(InvalidArgument, match="people must be Pedestrians"):
        nav.step((-4.0, 0.0, 0.0), 0.0, people=np.array([[np.nan, 0.0]]))  # type: ignore[arg-type]


def test_rrtx_with_people_outside_the_map_still_plans():
    grid = _room()
    nav = Navigator(grid, RecordingTracker(), "rrtx", geometry=CHAIR,
                    planner_options=SMALL_RRTX)  # fmt: skip
    nav.set_goal((4.0, 0.0))
    outside = Pedestrians([1, 2], [[30.0, 30.0], [0.0, -5.0]], [[1.0, 0.0], [0.0, 1.0]])
    out = nav.step((-4.0, 0.0, 0.0), 0.0, people=outside)
    assert out.replan_error is None and out.timed_path.valid
    assert path_is_collision_free(grid, out.path, 0.4 - 0.05)


# ---------------------------------------------------------- scenarios
def test_head_on_and_perpendicular_scenarios_play_against_the_robot():
    head_on = corridor_head_on(10, seed=4)
    assert head_on.n == 10 and np.all(head_on.goals[:, 0] < -3.0)
    crossing = perpendicular_crossing(8, seed=2)
    # Everybody's goal is across the x axis from its start: they cross a path along x.
    assert np.all(np.sign(crossing.positions[:, 1]) == -np.sign(crossing.goals[:, 1]))
    assert crossing.destination_policy == "swap"


def test_scenario_with_its_own_map_refuses_a_map():
    with pytest.raises(InvalidArgument, match="own map"):
        simulate(SimConfig(map=_room(), scenario="corridor_head_on", start=(-3, 0, 0),
                           goal=(3, 0)), progress=False)  # fmt: skip


# ---------------------------------------------------------- CLI
def test_cli_simulate_rrtx_writes_an_animation(capsys, tmp_path: Path):
    gif = tmp_path / "rrtx.gif"
    code = main(
        ["-q", "simulate", "--map", "none", "--scenario", "corridor_head_on", "--people", "2",
         "--planner", "rrtx", "--rrtx-samples", "300", "10", "--time-limit", "2",
         "--animate", str(gif)]
    )  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert code == 3 and out["outcome"] == "timeout"  # 2 s: not there yet
    assert out["outputs"]["animation"] == str(gif)
    assert out["metrics"]["replans"] >= 5  # an update every 0.2 s
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 10


def test_cli_simulate_astar_baseline_options(capsys):
    code = main(
        ["-q", "simulate", "--map", "none", "--scenario", "corridor_head_on", "--people", "1",
         "--people-as-obstacles", "--replan-period", "0.2", "--time-limit", "2"]
    )  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert code == 3 and out["metrics"]["replans"] == 10  # 5 Hz for 2 s, not arrived


def test_replay_time_ratios_pair_each_episode_with_its_empty_trip():
    def row(scenario, seed, ok, t, method="rrtx"):
        return dict(scenario=scenario, seed=seed, method=method, success=ok, time_to_goal=t)

    rows = [
        row("replay_zara1", 0, True, 30.0), row("empty_zara1", 0, True, 20.0),   # 1.5x
        row("replay_zara1", 1, True, 22.0), row("empty_zara1", 1, True, 20.0),   # 1.1x
        row("replay_zara1", 2, False, None), row("empty_zara1", 2, True, 20.0),  # not there
        row("replay_zara1", 3, True, 21.0),  # no empty run: not counted
        row("replay_zara1", 0, True, 24.0, "astar_people"),  # no empty run for this method
    ]  # fmt: skip
    (cell,) = social_nav.replay_time_ratios(rows)
    assert (cell["scene"], cell["method"], cell["episodes"], cell["arrived"]) == (
        "zara1", "rrtx", 3, 2
    )  # fmt: skip
    assert cell["within_1_25"] == 1 and cell["median_ratio"] == pytest.approx(1.3)
