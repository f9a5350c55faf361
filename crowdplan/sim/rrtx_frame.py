"""One animation frame of the RRTX replanner: the path in (x, y) coloured by time, and the
people's predicted ellipses.

Matplotlib's object API only (``Figure``), so nothing needs a display.

Examples
--------
>>> import numpy as np
>>> from crowdplan.humans import Pedestrians
>>> from crowdplan.maps.grid import OccupancyGrid
>>> from crowdplan.planners.rrtx import RRTXConfig, RRTXReplanner
>>> grid = OccupancyGrid(np.zeros((30, 50), np.int8), 0.1)
>>> planner = RRTXReplanner(grid, (4.5, 1.5), 0.3, RRTXConfig(initial_samples=200))
>>> people = Pedestrians([1], [[2.5, 0.3]], [[0.0, 0.8]])
>>> path = planner.update((0.5, 1.5, 0.0), people, 0.0)
>>> fig = plot_rrtx_frame(grid, path, people, t=0.0, robot_radius=0.3)
>>> fig.savefig("/dev/null", format="png")
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Ellipse

from crowdplan.humans.prediction import LinearHumanModel
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.plotting import covariance_ellipse, plot_map

if TYPE_CHECKING:
    from crowdplan.planners.rrtx import RRTX, TimedPath

__all__ = ["draw_people", "plot_rrtx_frame"]


def plot_rrtx_frame(
    grid: OccupancyGrid,
    path: TimedPath,
    people: Pedestrians | None,
    t: float,
    robot_radius: float = 0.0,
    ellipse_times: tuple[float, ...] = (1.0, 2.0, 3.0),
    show_tree: RRTX | None = None,
    ax: Axes | None = None,
    cmap: str = "viridis",
) -> Figure:
    """Draw the map, the timed path coloured by its time, and each person's 2-sigma
    prediction ellipses ``ellipse_times`` seconds ahead (with the same colour scale).

    ``show_tree`` draws the tree's edges faintly (their projection on (x, y)).
    """
    fig, ax = plot_map(grid, robot_radius, ax=ax, title=f"RRTX at t = {t:.1f} s")
    pts, times = np.asarray(path.positions), np.asarray(path.times)
    t_hi = float(np.nanmax(times)) if len(times) and np.isfinite(times).any() else t + 1.0
    norm_lo, norm_hi = t, max(t_hi, t + max(ellipse_times, default=1.0))
    if show_tree is not None:
        _draw_tree(ax, show_tree)
    if len(pts) >= 2:
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        mid_t = 0.5 * (times[:-1] + times[1:])
        lines = LineCollection(segs, cmap=cmap, linewidths=2.5)
        lines.set_array(mid_t)
        lines.set_clim(norm_lo, norm_hi)
        ax.add_collection(lines)
        fig.colorbar(lines, ax=ax, shrink=0.7, label="time [s]")
    ax.plot(*pts[0], "o", color="tab:green", ms=7)
    ax.plot(*pts[-1], "*", color="tab:red", ms=11)
    if robot_radius > 0:
        ax.add_patch(Circle(pts[0], robot_radius, fill=False, color="tab:green", lw=1))
    if people is not None and len(people):
        draw_people(ax, people, ellipse_times, (norm_lo, norm_hi), t, cmap)
    if not path.valid:
        ax.text(0.02, 0.95, "no path: holding", transform=ax.transAxes, color="tab:red")
    return fig


def _draw_tree(ax: Axes, tree: RRTX) -> None:
    kids = np.flatnonzero(tree.alive[: tree.n] & (tree.parent[: tree.n] >= 0))
    par = tree.parent[kids]
    real = ~np.isnan(tree.X[par, 0])  # the virtual root has no position
    segs = np.stack([tree.X[kids[real], :2], tree.X[par[real], :2]], axis=1)
    ax.add_collection(LineCollection(segs, colors="0.6", linewidths=0.4, alpha=0.5))


def draw_people(
    ax: Axes,
    people: Pedestrians,
    ahead: tuple[float, ...],
    clim: tuple[float, float],
    t: float,
    cmap: str,
) -> None:
    """Draw each person's disc and 2-sigma predicted ellipses ``ahead`` seconds after ``t``
    on ``ax``, coloured by their absolute time on the scale ``clim`` of colour map ``cmap``
    (the linear model the replanner uses)."""
    pred = LinearHumanModel(speed="observed", noise="continuous").predict(
        people, times=np.asarray(ahead, dtype=float)
    )
    scale = colormaps[cmap]
    for i in range(len(people)):
        ax.add_patch(Circle(people.positions[i], people.radii[i], color="tab:red", alpha=0.6))
        for k, tk in enumerate(ahead):
            centre, w, h, angle = covariance_ellipse(pred.means[k, i], pred.covariances[k, i], 2.0)
            frac = (t + tk - clim[0]) / max(clim[1] - clim[0], 1e-9)
            ax.add_patch(
                Ellipse(
                    centre,
                    w,
                    h,
                    angle=angle,
                    fill=False,
                    lw=1.0,
                    color=scale(float(np.clip(frac, 0, 1))),
                )
            )
