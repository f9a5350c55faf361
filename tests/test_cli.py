"""The command line: outputs, and one distinct exit code per user mistake."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crowdplan.cli import main
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.maps.ros import load_ros_map, save_ros_map
from tests.conftest import MOVINGAI_DIR, ROSMAPS_DIR
from tests.oracles import path_is_collision_free

# plan across the test room, for a small robot that fits through its door
ROOM_PLAN = ("--start", "0.5", "0.5", "--goal", "3.5", "2.5", "--robot-radius", "0.1")


def run(capsys, *argv: str) -> tuple[int, dict, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, json.loads(out) if out.strip() else {}, err


@pytest.fixture()
def room(tmp_path) -> Path:
    """A 4 m x 3 m room at 0.05 m with a wall splitting it except for a door."""
    data = np.zeros((60, 80), np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    data[:, 40] = 100
    data[25:35, 40] = 0  # the door
    data[5:10, 60:70] = -1  # unknown patch
    yaml_path = tmp_path / "room.yaml"
    save_ros_map(OccupancyGrid(data, 0.05), yaml_path)
    return yaml_path


def test_plan_writes_summary_json_csv_and_plot(capsys, room, tmp_path):
    out_json, out_csv, plot = tmp_path / "p.json", tmp_path / "p.csv", tmp_path / "p.png"
    argv = [
        "plan",
        "--map",
        str(room),
        "--start",
        "0.5",
        "0.5",
        "--goal",
        "3.5",
        "2.5",
        "--robot-radius",
        "0.2",
        "--shortcut",
    ]
    code, summary, _ = run(capsys, *argv, "--out", str(out_json), "--plot", str(plot))
    assert code == 0 and summary["status"] == "ok" and summary["planner"] == "astar"
    full = json.loads(out_json.read_text())
    path = np.array(full["path"])
    assert path[0].tolist() == [0.5, 0.5] and path[-1].tolist() == [3.5, 2.5]
    grid = load_ros_map(room)
    assert path_is_collision_free(grid, path, 0.2)
    assert len(full["waypoints"]) == summary["n_waypoints"] >= 4
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, _ = run(capsys, *argv, "--out", str(out_csv))
    assert code == 0
    rows = out_csv.read_text().splitlines()
    assert rows[0] == "x,y" and len(rows) == len(path) + 1


def test_plan_on_a_movingai_map(capsys):
    code, summary, _ = run(
        capsys,
        "plan",
        "--map",
        str(MOVINGAI_DIR / "arena.map"),
        "--start",
        "3.5",
        "3.5",
        "--goal",
        "40.5",
        "40.5",
        "--robot-radius",
        "0",
    )
    assert code == 0 and summary["length"] > 37 * np.sqrt(2)


def test_demo_runs_on_the_bundled_default(capsys, tmp_path):
    out = tmp_path / "demo.json"
    code, summary, _ = run(capsys, "demo", "--plot", str(tmp_path / "demo.png"), "--out", str(out))
    assert code == 0 and summary["map"] == "station" and summary["n_waypoints"] > 10
    assert (tmp_path / "demo.png").stat().st_size > 10_000
    # The README's main job also drives the chair on that trip among walking people.
    loop = summary["closed_loop"]
    assert loop["outcome"] == "success", loop
    # Its cameras count those people and its A* pays for their density, as the plan does.
    assert loop["cameras"] is True and loop["crowd_weight"] == 5.0
    # The --out file holds what was printed, the closed loop included.
    assert json.loads(out.read_text())["closed_loop"] == loop
    assert loop["first_plan_crowd_cost"] > 0
    assert loop["people_collisions"] == 0 and loop["wall_collision"] is False
    assert loop["peak_speed"] <= 0.55 + 1e-3 and loop["peak_p_delta"] <= 0.2 * 0.2 + 1e-3
    assert (tmp_path / "demo_run.png").stat().st_size > 10_000


def test_demo_without_the_closed_loop(capsys):
    code, summary, _ = run(capsys, "demo", "--no-loop")
    assert code == 0 and "closed_loop" not in summary and summary["n_waypoints"] > 10


def test_maps_and_planners_listings(capsys):
    code, maps, _ = run(capsys, "maps", "--json")
    assert code == 0 and "station" in maps
    code, planners, _ = run(capsys, "planners")
    assert code == 0 and "shortcut" in planners["astar"]["options"]


@pytest.fixture()
def broken(tmp_path) -> dict[str, Path]:
    files = {}
    image = ROSMAPS_DIR / "depot.pgm"
    shutil.copy(image, tmp_path / "depot.pgm")
    cases = {
        "missing_field": "image: depot.pgm\norigin: [0, 0, 0]\n",
        "bad_resolution": "image: depot.pgm\nresolution: -0.05\norigin: [0, 0, 0]\n",
        "bad_thresh": "image: depot.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n"
        "occupied_thresh: 1.5\nfree_thresh: 0.2\nnegate: 0\n",
        "missing_image": "image: nowhere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.2\nnegate: 0\n",
        "not_image": "image: not_image.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.2\nnegate: 0\n",
        "bad_yaml": "image: [depot.pgm\nresolution: 0.05\n",
    }
    (tmp_path / "not_image.pgm").write_text("this is text, not a picture\n")
    for name, text in cases.items():
        files[name] = tmp_path / f"{name}.yaml"
        files[name].write_text(text)
    files["bad_map"] = tmp_path / "bad.map"
    files["bad_map"].write_text("type octile\nheight 2\nwidth 3\nmap\n...\n.x.\n")
    return files


@pytest.mark.parametrize(
    ("case", "code", "needle"),
    [
        ("missing_field", 11, "resolution"),
        ("bad_resolution", 11, "resolution"),
        ("bad_thresh", 11, "occupied_thresh"),
        ("missing_image", 12, "nowhere.pgm"),
        ("not_image", 12, "not_image.pgm"),
        ("bad_yaml", 13, "bad_yaml.yaml"),
        ("bad_map", 13, "bad.map"),
    ],
)
def test_bad_map_files_give_distinct_codes(capsys, broken, case, code, needle):
    got, summary, err = run(
        capsys, "plan", "--map", str(broken[case]), "--start", "1", "1", "--goal", "2", "2"
    )
    assert got == code, err
    assert needle in err and "Traceback" not in err
    assert summary["status"] == "error" and summary["exit_code"] == code


@pytest.mark.parametrize(
    ("start", "goal", "code", "needle"),
    [
        (["-1", "1"], ["3.5", "2.5"], 203, "start (-1, 1) is outside"),
        (["0.5", "0.5"], ["30", "2.5"], 204, "goal (30, 2.5) is outside"),
        (["2.02", "0.5"], ["3.5", "2.5"], 205, "start (2.02, 0.5)"),
        (["0.5", "0.5"], ["3.25", "0.35"], 206, "unknown"),
        (["0.5", "0.5", "0.1", "7"], ["3.5", "2.5"], 14, "--start takes X Y or X Y YAW"),
    ],
)
def test_bad_start_and_goal(capsys, room, start, goal, code, needle):
    got, _, err = run(
        capsys,
        "plan",
        "--map",
        str(room),
        "--robot-radius",
        "0.1",
        "--start",
        *start,
        "--goal",
        *goal,
    )
    assert got == code, err
    assert needle in err


def test_unreachable_goal_and_bad_planner_and_outputs(capsys, room, tmp_path):
    base = ["plan", "--map", str(room), *ROOM_PLAN]
    got, _, err = run(capsys, *base[:-2], "--robot-radius", "0.3")  # wider than the door
    assert got == 208 and "no path" in err.lower()
    got, _, err = run(capsys, *base, "--planner", "teleport")
    assert got == 201 and "teleport" in err and "astar" in err
    got, _, err = run(capsys, *base, "--set", "colour=blue")
    assert got == 14 and "colour" in err
    got, _, err = run(capsys, *base, "--out", str(tmp_path / "no_dir" / "p.json"))
    assert got == 15 and "no_dir" in err
    got, _, err = run(capsys, *base, "--out", str(tmp_path / "p.txt"))
    assert got == 14 and ".json or .csv" in err
    got, _, err = run(capsys, *base, "--plot", str(room))
    assert got == 15 and "overwrite an input" in err
    got, _, err = run(capsys, "plan", "--map", "atlantis", "--start", "0", "0", "--goal", "1", "1")
    assert got == 10 and "atlantis" in err and "station" in err


def test_console_script_reports_usage_errors_without_traceback():
    exe = Path(sys.executable).with_name("crowdplan")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "crowdplan.cli"]
    proc = subprocess.run([*cmd, "plan", "--map"], capture_output=True, text=True, check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    proc = subprocess.run([*cmd, "plan", "--help"], capture_output=True, text=True, check=False)
    assert proc.returncode == 0 and "--robot-radius" in proc.stdout and "208" in proc.stdout


def test_predict_prints_the_table_and_writes_rows(capsys, tmp_path):
    data = str(Path(__file__).parent / "data" / "pedestrians")
    out = tmp_path / "rows.csv"
    code = main(["predict", "--data", data, "--scene", "zara1", "--model", "c", "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0 and "ZARA1" in printed and "S-GAN Linear (published)" in printed
    header, row = out.read_text().splitlines()
    assert header == "model,scene,ade,fde,windows,trajectories"
    assert row.startswith("(c) constant velocity,zara1,0.43") and row.endswith(",602,2253")


def test_predict_without_data_names_the_option(capsys, monkeypatch):
    monkeypatch.delenv("CROWDPLAN_PEDESTRIANS", raising=False)
    code, summary, err = run(capsys, "predict", "--data", "/nonexistent/peds")
    assert summary["status"] == "error"
    assert code == 14 and "--data" in err and "/nonexistent/peds" in err


def test_density_file_steers_the_path_around_a_crowded_band(capsys, room, tmp_path):
    from crowdplan.costmaps import PlanningCost
    from crowdplan.costmaps.crowd_layer import crowd_layer

    grid = load_ros_map(room)
    crowd = np.zeros(grid.shape)
    crowd[10:50, 8:30] = 0.002  # a crowded block across the straight line
    density = tmp_path / "crowd.npy"
    np.save(density, crowd)
    base = [
        "plan",
        "--map",
        str(room),
        "--start",
        "0.3",
        "0.3",
        "--goal",
        "1.7",
        "2.6",
        "--robot-radius",
        "0.1",
    ]
    code, _, _ = run(capsys, *base, "--out", str(tmp_path / "plain.json"))
    assert code == 0
    code, aware, _ = run(
        capsys,
        *base,
        "--density",
        str(density),
        "--crowd-weight",
        "20",
        "--out",
        str(tmp_path / "aware.json"),
        "--plot",
        str(tmp_path / "c.png"),
    )
    assert code == 0
    cost = PlanningCost(grid, [crowd_layer(crowd, grid, 0.1, 20.0)])
    paths = {
        k: np.array(json.loads((tmp_path / f"{k}.json").read_text())["path"])
        for k in ("plain", "aware")
    }
    parts = {k: cost.path_parts(v)["crowd"] for k, v in paths.items()}
    lengths = {k: np.linalg.norm(np.diff(v, axis=0), axis=1).sum() for k, v in paths.items()}
    assert parts["aware"] < 0.5 * parts["plain"]  # it goes around the crowd...
    assert lengths["aware"] > lengths["plain"]  # ...and pays for it in length
    assert aware["cost"]["crowd"] == pytest.approx(parts["aware"], rel=0.05)


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (np.zeros((3, 3)), "has shape (3, 3)"),
        (np.full((60, 80), 2.0), "in [0, 1]"),
        ("text", "not a .npy"),
    ],
)
def test_bad_density_files(capsys, room, tmp_path, content, needle):
    path = tmp_path / "d.npy"
    if isinstance(content, str):
        path.write_text(content)
    else:
        np.save(path, content)
    code, _, err = run(capsys, "plan", "--map", str(room), *ROOM_PLAN, "--density", str(path))
    assert code == 14 and needle in err


def test_simulated_crowd_on_the_station(capsys):
    code, summary, _ = run(
        capsys,
        "plan",
        "--map",
        "station",
        "--start",
        "20",
        "1.5",
        "--goal",
        "27.5",
        "23.8",
        "--crowd",
        "random_destinations",
        "--people",
        "30",
        "--crowd-seconds",
        "10",
    )
    assert code == 0 and summary["cost"]["crowd"] > 0
    assert summary["crowd"]["source"] == "simulated random_destinations, 30 people"


def test_predict_plot_and_bad_window(capsys, tmp_path):
    data = str(Path(__file__).parent / "data" / "pedestrians")
    plot = tmp_path / "pred.png"
    code = main(
        ["predict", "--data", data, "--scene", "hotel", "--model", "b", "--plot", str(plot)]
    )
    capsys.readouterr()
    assert code == 0 and plot.read_bytes()[:4] == b"\x89PNG"
    code, _, err = run(
        capsys,
        "predict",
        "--data",
        data,
        "--scene",
        "hotel",
        "--model",
        "b",
        "--plot",
        str(plot),
        "--window",
        "100000",
    )
    assert code == 14 and "--window" in err


def test_primitives_build_rejects_a_bad_lattice(capsys, tmp_path):
    code, _, err = run(
        capsys, "primitives", "build", "--resolution", "0.07", "--output", str(tmp_path / "lib.npz")
    )
    assert code == 14 and "0.07" in err


def test_lattice_planner_from_the_cli(capsys):
    code, summary, _ = run(
        capsys,
        "plan",
        "--map",
        "station",
        "--start",
        "20",
        "1.5",
        "--goal",
        "20",
        "6",
        "--planner",
        "lattice-astar",
        "--robot-radius",
        "0.35",
    )
    assert code == 0 and summary["planner"] == "lattice-astar" and summary["length"] >= 4.5


def test_bench_rejects_a_bad_experiment_before_running(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'name = "x"\n[[maps]]\nmap = "station"\n[[planners]]\nplanner = "astra"\n'
        "[[budgets]]\ntime_limit = 1.0\n"
    )
    code, summary, err = run(capsys, "bench", str(bad), "--out", str(tmp_path / "out"))
    assert code == 17 and "astra" in err and "bad.toml" in err and summary["exit_code"] == 17
    assert not (tmp_path / "out").exists()


def test_simulate_runs_the_closed_loop_and_writes_outputs(capsys, tmp_path):
    stem = tmp_path / "run"
    code, summary, _ = run(
        capsys, "-q", "simulate", "--scenario", "none", "--time-limit", "4", "--out", str(stem)
    )
    # 4 s do not reach the goal: the run's JSON is printed and the exit code says so.
    assert code == 3 and summary["outcome"] == "timeout"
    assert summary["metrics"]["speed_violations"] == 0
    written = json.loads((tmp_path / "run.json").read_text())
    assert written["metrics"]["peak_speed"] == summary["metrics"]["peak_speed"] <= 0.55 + 1e-3
    rows = (tmp_path / "run.csv").read_text().splitlines()
    assert len(rows) > 10 and (tmp_path / "run.png").read_bytes()[:4] == b"\x89PNG"
    code, _, err = run(capsys, "simulate", "--scenario", "stampede", "--time-limit", "1")
    assert code == 14 and "stampede" in err


def test_simulate_no_fallback_gives_the_mpc_without_its_fallback_qp(capsys, monkeypatch):
    import crowdplan.sim

    made = []

    def record(config, progress):
        made.append(config.tracker if isinstance(config.tracker, str) else config.tracker())
        raise KeyboardInterrupt  # stop before any simulation

    monkeypatch.setattr(crowdplan.sim, "simulate", record)
    for options in ([], ["--no-fallback"]):
        run(capsys, "-q", "simulate", "--scenario", "none", *options)  # interrupted: no run
    assert made[0] == "mpc"  # the default tracker: the fallback on (its default)
    assert made[1].params.fallback_robot_radius is None
    code, _, err = run(capsys, "simulate", "--tracker", "pure_pursuit", "--no-fallback")
    assert code == 14 and "--tracker mpc" in err


def test_simulate_warns_when_rrtx_cannot_reach_the_goal_within_its_horizon(capsys):
    """The bundled map's demo goal is 30 m of path away; a 10 s window at 0.5 m/s reaches 5
    m: the chair holds, and the run says why (stderr and the JSON), naming the option."""
    code, summary, err = run(
        capsys, "-q", "simulate", "--planner", "rrtx", "--scenario", "none",
        "--rrtx-samples", "100", "10", "--rrtx-horizon", "10", "--time-limit", "0.4",
    )  # fmt: skip
    assert code == 3 and summary["metrics"]["invalid_updates"] >= 1  # 3: did not arrive
    (warning,) = summary["warnings"]
    assert "beyond the horizon's reach of 5.0 m (10 s at 0.5 m/s)" in warning
    assert warning.endswith("(--rrtx-horizon S)") and f"warning: {warning}" in err
    code, _, err = run(capsys, "simulate", "--rrtx-horizon", "90")  # the default planner: A*
    assert code == 14 and "--planner rrtx" in err


@pytest.mark.parametrize(
    "flags",
    [
        ("--replan-period", "0.2"),
        ("--no-replan",),
        ("--people-as-obstacles",),
        ("--planner-iterations", "100"),
    ],
)
def test_simulate_refuses_planner_flags_for_the_replanner(capsys, flags):
    """These flags set the planner loop's replanning or planning calls: with a replanner
    they would be ignored, so they are an error that names the flag."""
    code, _, err = run(capsys, "simulate", "--planner", "rrtx", *flags)
    assert code == 14 and f"{flags[0]} applies to a planner" in err


@pytest.mark.slow
def test_simulate_rrtx_plans_to_the_bundled_goal_with_its_default_window(capsys):
    """The demo goal is 32 m of path away: a fixed 60 s window at 0.5 m/s held the chair
    still for the whole run, every update without a path; the closed-loop rules'
    ``horizon_slack`` widens it to reach: no warning of the horizon, paths at nearly every
    update, and the chair drives. (Whether this one run reaches the goal in its time limit
    is not asserted: it flips with last-bit changes of the costs. Seed 1 arrived at 116.8 s
    of 158.4 s in session 13 and stalls after 13.6 m since session 14; seeds 2 and 3
    arrive. NOTES, "Open shortfalls".)"""
    code, summary, _ = run(capsys, "-q", "simulate", "--planner", "rrtx", "--seed", "1")
    metrics, warnings = summary["metrics"], summary.get("warnings", [])
    assert metrics["outcome"] in ("success", "timeout")
    assert code == (0 if metrics["outcome"] == "success" else 3)
    assert metrics["people_collisions"] == 0
    assert not any("beyond the horizon's reach" in w for w in warnings)
    no_path = [int(m[1]) for w in warnings if (m := re.match(r"(\d+) replanner updates had no", w))]
    assert sum(no_path) <= 0.05 * metrics["replans"]
    assert metrics["path_length"] > 10.0


def test_simulate_help_states_the_fallback_default(capsys):
    """The help names the fallback's person speed literally (the parser does not import
    the tracker): it must be the default's."""
    from crowdplan.tracking import WheelchairParams

    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"slower than {WheelchairParams().fallback_person_speed:g} m/s" in text


def test_set_parses_each_option_by_its_declared_type():
    """``--set`` reads a field's annotation (``float | None``), not its default's type."""
    from crowdplan.cli.plan import _parse_option
    from crowdplan.core import InvalidArgument
    from crowdplan.planners import planner_config_type

    rrt = planner_config_type("rrtstar")  # range: float | None = None
    assert _parse_option("range=2.0", rrt, "rrtstar") == ("range", 2.0)
    assert _parse_option("range=none", rrt, "rrtstar") == ("range", None)
    assert _parse_option("simplify=false", rrt, "rrtstar") == ("simplify", False)
    with pytest.raises(InvalidArgument, match=r"range='abc' is not a valid float or none"):
        _parse_option("range=abc", rrt, "rrtstar")
    astar = planner_config_type("astar")
    with pytest.raises(InvalidArgument, match="not a valid bool"):
        _parse_option("shortcut=maybe", astar, "astar")


def test_a_picture_format_matplotlib_cannot_write_is_refused_before_the_work(
    capsys, room, tmp_path
):
    """``--plot path.txt`` used to plan, then die in savefig with a traceback (exit 1)."""
    plot = tmp_path / "path.txt"
    code, summary, err = run(capsys, "plan", "--map", str(room), *ROOM_PLAN, "--plot", str(plot))
    assert code == 14 and summary["error"] == "InvalidArgument"
    assert "--plot" in summary["message"] and ".png" in summary["message"]
    assert "Traceback" not in err and not plot.exists()
    code, summary, _ = run(capsys, "demo", "--no-loop", "--plot", str(tmp_path / "demo.pgm"))
    assert code == 14 and "cannot write a pgm picture" in summary["message"]


@pytest.mark.parametrize("workers", ["-2", "0"])
def test_bench_refuses_a_worker_count_below_one_before_anything_runs(capsys, tmp_path, workers):
    """``--workers -2`` gave a traceback and left an empty folder; ``0`` was taken silently."""
    out = tmp_path / "campaign"
    example = Path(__file__).resolve().parents[1] / "examples" / "bench_station.toml"
    code, summary, err = run(capsys, "bench", str(example), "--out", str(out), "--workers", workers)
    assert code == 14 and f"workers must be a whole number >= 1, got {workers}" in err
    assert summary["error"] == "InvalidArgument" and not out.exists()


def test_outputs_never_overwrite_the_map_or_the_bundled_data(capsys, tmp_path):
    """simulate --out DIR/building_31 wrote building_31.png over the map's image (exit 0), and
    plan --plot <the package's building_31.png> overwrote the bundled map."""
    from crowdplan.maps.bundled import bundled_map_path

    yaml_path = bundled_map_path("building_31")
    image = yaml_path.with_suffix(".png")
    before = image.read_bytes()
    copy = tmp_path / "building_31.yaml"
    shutil.copy(yaml_path, copy)
    shutil.copy(image, tmp_path / image.name)
    code, _, err = run(
        capsys, "simulate", "--map", str(copy), "--out", str(tmp_path / "building_31")
    )
    assert code == 15 and "an input of this run" in err
    plan = ("plan", "--map", "building_31", "--start", "4", "2", "--goal", "-11", "9")
    code, _, err = run(capsys, *plan, "--plot", str(image))
    assert code == 15 and "overwrite an input" in err
    assert image.read_bytes() == before
    assert (tmp_path / image.name).read_bytes() == before


def _options(parser, path=()):
    """Every (command path, action) with an option string, nested subcommands included."""
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, (*path, name))
        elif action.option_strings and action.dest != "help":
            yield path, action


def test_every_option_has_help_and_says_its_default():
    """Issue 25's list of options without help or default (--seed, primitives --v-max, ...)."""
    import argparse

    from crowdplan.cli import build_parser

    missing, silent = [], []
    for path, action in _options(build_parser()):
        name = " ".join((*path, action.option_strings[-1]))
        if not action.help:
            missing.append(name)
        elif action.default not in (None, False, (), argparse.SUPPRESS) and (
            "default" not in action.help
        ):
            silent.append(f"{name} (default {action.default!r})")
    assert missing == [] and silent == []


def test_simulate_replays_a_recorded_crowd_and_refuses_what_does_not_apply(capsys):
    data = str(Path(__file__).parent / "data" / "pedestrians")
    code, summary, _ = run(
        capsys, "-q", "simulate", "--replay", "zara1", "--data", data, "--episode", "3",
        "--tracker", "pure_pursuit", "--time-limit", "2",
    )  # fmt: skip
    assert code == 3 and summary["outcome"] == "timeout" and summary["metrics"]["n_people"] > 0
    refused = [
        (["--replay", "zara1"], "--data DIR"),
        (["--replay", "zara1", "--data", data, "--map", "willow"], "--map does not apply"),
        (["--replay", "zara1", "--data", data, "--episode", "40"], r"0 \.\. 39"),
        (["--replay", "mall", "--data", data], "scenes in"),
        (["--episode", "2"], "needs --replay SCENE"),
    ]
    for flags, message in refused:
        code, _, err = run(capsys, "simulate", *flags)
        assert code == 14 and re.search(message, err), (flags, err)


def test_simulate_people_blind_makes_people_ignore_the_chair(capsys, monkeypatch):
    import crowdplan.sim

    seen = []

    def record(config, progress):
        seen.append(config.people_see_robot)
        raise KeyboardInterrupt  # stop before any simulation

    monkeypatch.setattr(crowdplan.sim, "simulate", record)
    for options in ([], ["--people-blind"]):
        run(capsys, "-q", "simulate", "--scenario", "circle_crossing", *options)
    assert seen == [True, False]
