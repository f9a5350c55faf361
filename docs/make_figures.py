"""Regenerate the README's figures into ``docs/figures/``.

Run from the repository root: ``python docs/make_figures.py`` (about a minute or two;
deterministic seeds; RRT*'s result also depends on its wall-clock budget).

* ``planners.png`` -- A* and RRT* (OMPL) across MIT Building 31 with the crowd-density
  layer of 60 simulated people counted by ceiling cameras, and A* without it.
* ``closed_loop.png`` -- one closed-loop run of the MPC tracker on the bundled station
  among 10 simulated people (``crowdplan simulate --seed 1``).
* ``prediction.png`` -- the source's linear human-motion model on a real ETH/UCY window
  (zara1), predicted means with 1- and 2-sigma ellipses (``crowdplan predict --plot``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "figures"
DPI = 90  # keeps every PNG well under 300 kB


def planners_figure(path: Path) -> None:
    """A* and RRT* on building_31 with and without the crowd layer."""
    from crowdplan.costmaps import PlanningCost
    from crowdplan.costmaps.crowd_layer import CrowdLayerConfig, crowd_layer, simulated_density
    from crowdplan.maps.bundled import load_map
    from crowdplan.planners import Problem, make_planner
    from crowdplan.plotting import plot_layer, plot_map

    grid = load_map("building_31")
    radius = 0.45
    start, goal = (4.0, 2.0), (-11.0, 9.0)
    density = simulated_density(grid, CrowdLayerConfig(people=60, seconds=30.0, seed=0))
    layer = crowd_layer(density.probabilities(), grid, radius, weight=5.0)
    field = PlanningCost(grid, [layer]).per_metre()  # extra cost per metre of path
    runs = {
        "A*, crowd cost": ("astar", {"shortcut": True}, field, "tab:blue"),
        "RRT* (OMPL, 2 s), crowd cost": ("rrtstar", {}, field, "tab:red"),
        "A*, map only": ("astar", {"shortcut": True}, None, "k"),  # last: drawn on top
    }
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    plot_map(grid, ax=ax, title="building_31: crowd layer from ceiling cameras, 60 people")
    free = ~grid.obstacle_mask("occupied")
    plot_layer(ax, grid, np.where(free, field, 0.0), label="crowd cost per metre")
    for label, (name, options, layer_cost, color) in runs.items():
        problem = Problem(grid, start, goal, robot_radius=radius, cost=layer_cost, seed=0,
                          time_limit=2.0 if name == "rrtstar" else None)  # fmt: skip
        result = make_planner(name, **options).plan(problem)
        crowd = f", crowd cost {result.cost.crowd:.1f}" if layer_cost is not None else ""
        ax.plot(*result.positions.T, "--" if layer_cost is None else "-", color=color,
                lw=1.2 if layer_cost is None else 2.2,
                label=f"{label}: {result.length:.1f} m{crowd}")  # fmt: skip
    ax.plot(*start, "o", color="tab:green", ms=8)
    ax.plot(*goal, "*", color="tab:red", ms=13)
    ax.set_xlim(-14, 8)
    ax.set_ylim(-7, 19)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=1, fontsize=8, frameon=False)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)


def closed_loop_figure(path: Path) -> None:
    """The MPC tracker driving the chair across the station among people."""
    from crowdplan.sim import SimConfig, simulate
    from crowdplan.sim.outputs import plot_run

    # Seed 1: with seed 0 the chair stalls at the barrier gates and times out (measured
    # when this script was written; the figure should show a trip that arrives).
    result = simulate(SimConfig(n_people=10, seed=1, record_scans=False), progress=False)
    fig = plot_run(result)
    fig.set_size_inches(8, 6)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)


def prediction_figure(path: Path) -> None:
    """``crowdplan predict --plot`` on the zara1 test split bundled with the tests."""
    import contextlib
    import io

    from crowdplan.cli import main

    data = ROOT / "tests" / "data" / "pedestrians"
    argv = ["-q", "predict", "--data", str(data), "--scene", "zara1", "--model", "b",
            "--plot", str(path)]  # fmt: skip
    with contextlib.redirect_stdout(io.StringIO()):  # the ADE/FDE table: not wanted here
        code = main(argv)
    if code != 0:
        raise SystemExit(f"crowdplan predict failed with exit code {code}")


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    figures = {
        "planners.png": planners_figure,
        "closed_loop.png": closed_loop_figure,
        "prediction.png": prediction_figure,
    }
    only = set(sys.argv[1:])
    for name, make in figures.items():
        if only and name not in only:
            continue
        make(OUT / name)
        size = (OUT / name).stat().st_size
        print(f"{OUT / name}: {size / 1024:.0f} kB")
        if size > 300 * 1024:
            raise SystemExit(f"{name} is {size / 1024:.0f} kB; keep README figures under 300 kB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
