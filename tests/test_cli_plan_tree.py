"""`crowdplan plan --plot FILE --plot-tree`: the planner's tree under the path.

The tree comes from OMPL's ``PlannerData`` (RRT* family, BIT*, PRM*, FMT*) or
RRT*-MP's own arrays (primitive curves); these tests check it end to end
through the CLI and, on the library side, that it is the planner's real
graph in the map frame (valid vertices, curves joining their end vertices).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from crowdplan.cli import main
from crowdplan.core import InvalidArgument
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.maps.ros import save_ros_map
from crowdplan.planners.base import PlanTree, Problem, make_planner

# An off-zero origin: a tree left in OMPL's local frame would land outside the free space.
ORIGIN = (1.0, -2.0, 0.0)


def run(capsys, *argv: str) -> tuple[int, dict]:
    code = main(list(argv))
    out, _ = capsys.readouterr()
    return code, json.loads(out)


def room_grid() -> OccupancyGrid:
    """4 m x 3 m at 0.05 m, walls around, a wall with a door at x = 3 m (world)."""
    data = np.zeros((60, 80), np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    data[:, 40] = 100
    data[25:35, 40] = 0
    return OccupancyGrid(data, 0.05, origin=ORIGIN)


@pytest.fixture()
def room(tmp_path):
    path = tmp_path / "room.yaml"
    save_ros_map(room_grid(), path)
    return path


# left half: lattice points ((6 i + 0.5) * 0.05 from the corner)
MP_QUERY = ("--start", "1.325", "-1.075", "0", "--goal", "2.525", "0.125")
OMPL_QUERY = ("--start", "1.5", "-1.5", "--goal", "4.5", "0.5")


def test_rrtstar_mp_plot_tree_writes_png_with_the_tree(capsys, room, tmp_path):
    with_tree, without = tmp_path / "tree.png", tmp_path / "plain.png"
    common = ("plan", "--map", str(room), *MP_QUERY, "--planner", "rrtstar-mp",
              "--robot-radius", "0.1", "--set", "max_iterations=400")  # fmt: skip
    code, summary = run(capsys, *common, "--plot", str(with_tree), "--plot-tree")
    assert code == 0
    assert summary["tree"]["vertices"] == summary["stats"]["tree_size"] > 10
    assert summary["tree"]["edges"] == summary["tree"]["vertices"] - 1  # a tree
    assert "tree" not in summary["stats"]["extra"]  # kept out of the JSON
    code, _ = run(capsys, *common, "--plot", str(without))
    assert code == 0
    a = np.asarray(Image.open(with_tree).convert("L"), dtype=float)
    b = np.asarray(Image.open(without).convert("L"), dtype=float)
    # Same seed and iteration budget, so the same path: only the tree differs, and it
    # darkens free space (white in the plain picture) in many pixels. The tree's legend
    # entry adds a row below the axes, so compare the part above the legends.
    assert a.shape[1] == b.shape[1] and a.shape[0] > b.shape[0]
    top = b.shape[0] - 120
    darker = (b[:top] > 250) & (a[:top] < 230)
    assert darker.sum() > 500


@pytest.mark.parametrize("planner", ["rrtstar", "prmstar"])
def test_ompl_plot_tree_through_the_cli(capsys, room, tmp_path, planner):
    plot, out = tmp_path / "p.png", tmp_path / "p.json"
    code, summary = run(capsys, "plan", "--map", str(room), *OMPL_QUERY, "--planner", planner,
                        "--robot-radius", "0.1", "--time-limit", "0.3", "--plot", str(plot),
                        "--plot-tree", "--out", str(out))  # fmt: skip
    assert code == 0
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert summary["tree"]["vertices"] == summary["stats"]["tree_size"] > 10
    if planner == "rrtstar":
        assert summary["tree"]["edges"] == summary["tree"]["vertices"] - 1
    else:  # a roadmap: each undirected edge once
        assert summary["tree"]["edges"] > 0
    assert "tree" not in json.loads(out.read_text())["stats"]["extra"]


def test_plot_tree_needs_plot_and_a_planner_with_a_tree(capsys, room):
    code, err = run(capsys, "plan", "--map", str(room), *OMPL_QUERY, "--planner", "rrtstar",
                    "--plot-tree")  # fmt: skip
    assert code == InvalidArgument.exit_code and "--plot FILE" in err["message"]
    code, err = run(capsys, "plan", "--map", str(room), *OMPL_QUERY, "--planner", "astar",
                    "--plot", "/tmp/never-written.png", "--plot-tree")  # fmt: skip
    assert code == InvalidArgument.exit_code
    assert "records no tree" in err["message"] and "rrtstar-mp" in err["message"]


def _inside_free(grid: OccupancyGrid, radius: float, points: np.ndarray) -> bool:
    cells = grid.world_to_cell(points)
    return (
        bool(grid.cells_in_bounds(cells).all())
        and not grid.inflated_mask(radius)[cells[:, 1], cells[:, 0]].any()
    )


@pytest.mark.parametrize("planner", ["rrtstar", "bitstar", "fmt"])
def test_ompl_tree_vertices_are_valid_states_in_the_map_frame(planner):
    grid = room_grid()
    problem = Problem(grid, (1.5, -1.5), (4.5, 0.5), 0.1, max_iterations=300, seed=3)
    result = make_planner(planner, record_tree=True).plan(problem)
    tree = result.stats.extra["tree"]
    assert isinstance(tree, PlanTree) and tree.n_vertices == result.stats.tree_size
    assert tree.n_edges > 0
    # OMPL only adds valid states; a wrong frame would put them in walls or off the map
    assert _inside_free(grid, 0.1, tree.vertices)
    start_vertex = np.linalg.norm(tree.vertices - problem.start, axis=1).min()
    assert start_vertex < 1e-9


@pytest.mark.parametrize("planner", ["rrtstar-mp", "lattice-astar"])
def test_primitive_tree_curves_join_their_vertices_and_hold_the_path(planner):
    grid = room_grid()
    problem = Problem(grid, (1.325, -1.075, 0.0), (2.525, 0.125), 0.1, seed=2, max_iterations=400)
    result = make_planner(planner, record_tree=True).plan(problem)
    tree = result.stats.extra["tree"]
    assert tree.n_edges == tree.n_vertices - 1 > 10  # one root: the start with its heading
    if planner == "rrtstar-mp":
        assert tree.n_vertices == result.stats.tree_size
    seg = tree.segments()
    np.testing.assert_allclose(seg[:, 0], tree.vertices[tree.edges[:, 0]], atol=1e-9)
    np.testing.assert_allclose(seg[:, -1], tree.vertices[tree.edges[:, 1]], atol=1e-9)
    assert _inside_free(grid, 0.1, seg.reshape(-1, 2))
    # every lattice state of the returned trajectory is a vertex of the tree
    states = result.stats.extra["states"][:, :2]
    dist = np.linalg.norm(states[:, None, :] - tree.vertices[None], axis=2).min(axis=1)
    assert dist.max() < 1e-9


def test_no_tree_unless_asked():
    problem = Problem(room_grid(), (1.5, -1.5), (2.5, 0.5), 0.1, max_iterations=100, seed=1)
    assert "tree" not in make_planner("rrtstar").plan(problem).stats.extra
