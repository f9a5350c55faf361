"""Pictures of maps and plans.

Figures are made with matplotlib's object API (``Figure``, not ``pyplot``), so
nothing here needs a display or touches matplotlib's global state.

>>> import numpy as np
>>> from crowdplan.maps.grid import OccupancyGrid
>>> grid = OccupancyGrid(np.zeros((20, 30), np.int8), 0.1)
>>> fig, ax = plot_map(grid, robot_radius=0.2)
>>> plot_path(ax, [[0.2, 0.2], [2.5, 1.5]], waypoints=[[1.0, 0.7], [2.5, 1.5]])
>>> fig.savefig("/dev/null", format="png")
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.transforms import Affine2D
from numpy.typing import ArrayLike

from crowdplan.fileio import atomic_write_bytes
from crowdplan.maps.grid import OccupancyGrid, UnknownPolicy

__all__ = [
    "covariance_ellipse",
    "plot_layer",
    "plot_map",
    "plot_path",
    "plot_prediction",
    "plot_tree",
    "save_figure",
]

FREE_RGB = (1.0, 1.0, 1.0)
OCCUPIED_RGB = (0.1, 0.1, 0.1)
UNKNOWN_RGB = (0.75, 0.75, 0.78)
INFLATED_RGB = (1.0, 0.78, 0.72)


def map_image(
    grid: OccupancyGrid, robot_radius: float = 0.0, unknown: UnknownPolicy = "occupied"
) -> np.ndarray:
    """RGB image (H, W, 3), row 0 at the bottom: free, occupied, unknown and inflated cells."""
    img = np.empty((*grid.shape, 3))
    img[:] = FREE_RGB
    if robot_radius > 0:
        img[grid.inflated_mask(robot_radius, unknown)] = INFLATED_RGB
    img[grid.data < 0] = UNKNOWN_RGB
    img[grid.data >= grid.lethal_threshold] = OCCUPIED_RGB
    between = (grid.data > 0) & (grid.data < grid.lethal_threshold)
    shade = 1.0 - grid.data[between].astype(float)[:, None] / 100.0 * 0.8
    img[between] = shade
    return img


def plot_map(
    grid: OccupancyGrid,
    robot_radius: float = 0.0,
    unknown: UnknownPolicy = "occupied",
    ax: Axes | None = None,
    title: str | None = None,
) -> tuple[Figure, Axes]:
    """Draw the grid in world coordinates, with the inflation for ``robot_radius`` shaded."""
    if ax is None:
        w, h = grid.size_m
        aspect = h / w if w > 0 else 1.0
        fig = Figure(figsize=(9, max(3.0, min(9.0, 9 * aspect)) + 0.6))
        ax = fig.subplots()
    else:
        fig = ax.figure
    ox, oy, yaw = grid.origin
    w, h = grid.size_m
    image = ax.imshow(
        map_image(grid, robot_radius, unknown),
        origin="lower",
        extent=(ox, ox + w, oy, oy + h),
        interpolation="nearest",
    )
    if yaw != 0.0:
        transform = Affine2D().rotate_around(ox, oy, yaw) + ax.transData
        image.set_transform(transform)
        xmin, ymin, xmax, ymax = grid.bounds()
        ax.set_xlim(xmin, xmax)
        ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title if title is not None else (grid.name or "map"), fontsize=10)
    return fig, ax


def plot_layer(
    ax: Axes, grid: OccupancyGrid, values: ArrayLike, label: str = "", cmap: str = "magma_r"
) -> None:
    """Overlay a cell field (H, W) aligned with ``grid``; zero cells stay transparent."""
    field = np.ma.masked_less_equal(np.asarray(values, dtype=float), 0.0)
    ox, oy, yaw = grid.origin
    w, h = grid.size_m
    image = ax.imshow(
        field,
        origin="lower",
        extent=(ox, ox + w, oy, oy + h),
        interpolation="nearest",
        cmap=cmap,
        alpha=0.6,
    )
    if yaw != 0.0:
        image.set_transform(Affine2D().rotate_around(ox, oy, yaw) + ax.transData)
    ax.figure.colorbar(image, ax=ax, shrink=0.7, label=label)


def plot_path(
    ax: Axes,
    positions: ArrayLike,
    waypoints: ArrayLike | None = None,
    label: str = "path",
    color: str = "tab:blue",
) -> None:
    """Draw a path (N, 2), its start and goal, and optional waypoints (M, 2)."""
    pts = np.asarray(positions, dtype=float).reshape(-1, 2)
    ax.plot(pts[:, 0], pts[:, 1], "-", color=color, lw=1.8, label=label)
    ax.plot(*pts[0], "o", color="tab:green", ms=7, label="start")
    ax.plot(*pts[-1], "*", color="tab:red", ms=11, label="goal")
    if waypoints is not None:
        wp = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        ax.plot(wp[:, 0], wp[:, 1], ".", color="tab:orange", ms=6, label="waypoints")
    # below the axes, so it never hides the path
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=4, fontsize=8, frameon=False)


def plot_tree(
    ax: Axes,
    tree: object,
    color: str = "0.45",
    linewidth: float = 0.4,
    alpha: float = 0.6,
    label: str = "planner tree",
) -> int:
    """Draw a planner's graph (a :class:`~crowdplan.planners.base.PlanTree`) under the path.

    Edges are drawn as one ``LineCollection`` (curves for motion primitives,
    straight segments otherwise) and vertices as small dots, both below the
    default z-order of lines, so a path drawn by :func:`plot_path` stays on
    top. Returns the number of edges drawn.

    Examples
    --------
    >>> from crowdplan.planners.base import PlanTree
    >>> fig, ax = plot_map(OccupancyGrid(np.zeros((10, 10), np.int8), 0.1))
    >>> plot_tree(ax, PlanTree([[0.1, 0.1], [0.5, 0.2], [0.4, 0.8]], [[0, 1], [0, 2]]))
    2
    """
    from matplotlib.collections import LineCollection

    segments = np.asarray(tree.segments(), dtype=float)  # type: ignore[attr-defined]
    vertices = np.asarray(tree.vertices, dtype=float)  # type: ignore[attr-defined]
    if len(segments):
        lines = LineCollection(
            list(segments), colors=color, linewidths=linewidth, alpha=alpha, zorder=1.5,
            label=f"{label} ({len(vertices)} vertices)",
        )  # fmt: skip
        ax.add_collection(lines)
    if len(vertices):
        ax.plot(vertices[:, 0], vertices[:, 1], ".", color=color, ms=1.0, alpha=alpha, zorder=1.6)
    return len(segments)


def covariance_ellipse(
    mean: ArrayLike, covariance: ArrayLike, n_sigma: float = 1.0
) -> tuple[tuple[float, float], float, float, float]:
    """``(centre, width, height, angle_deg)`` of the ``n_sigma`` ellipse of a 2-D Gaussian.

    Examples
    --------
    >>> centre, w, h, angle = covariance_ellipse([1, 2], [[4, 0], [0, 1]], n_sigma=2)
    >>> centre, w, h, angle
    ((1.0, 2.0), 8.0, 4.0, 0.0)
    """
    cov = np.asarray(covariance, dtype=float)
    vals, vecs = np.linalg.eigh(cov)  # ascending
    major, minor = np.sqrt(np.maximum(vals[::-1], 0.0))
    angle = float(np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1])))
    m = np.asarray(mean, dtype=float)
    return (float(m[0]), float(m[1])), float(2 * n_sigma * major), float(2 * n_sigma * minor), angle


def plot_prediction(
    observed: ArrayLike,
    future: ArrayLike,
    means: ArrayLike,
    covariances: ArrayLike,
    title: str = "",
    ellipse_steps: tuple[int, ...] = (3, 7, 11),
) -> tuple[Figure, Axes]:
    """Observed tracks (T_obs, M, 2), true futures and predicted means (T, M, 2), and the
    1- and 2-sigma ellipses of the covariances (T, M, 2, 2) at ``ellipse_steps``."""
    from matplotlib.patches import Ellipse

    obs, fut, mu, cov = (np.asarray(a, dtype=float) for a in (observed, future, means, covariances))
    fig = Figure(figsize=(8, 7))
    ax = fig.subplots()
    colours = [f"C{i % 10}" for i in range(obs.shape[1])]
    for m, colour in enumerate(colours):
        ax.plot(obs[:, m, 0], obs[:, m, 1], "-", color=colour, lw=2)
        ax.plot(fut[:, m, 0], fut[:, m, 1], ":", color=colour, lw=1.5)
        ax.plot(mu[:, m, 0], mu[:, m, 1], "--", color=colour, lw=1.0)
        for k in ellipse_steps:
            if k >= len(mu):
                continue
            for n_sigma, alpha in ((1.0, 0.35), (2.0, 0.15)):
                centre, w, h, angle = covariance_ellipse(mu[k, m], cov[k, m], n_sigma)
                ax.add_patch(Ellipse(centre, w, h, angle=angle, color=colour, alpha=alpha, lw=0))
    ax.plot([], [], "k-", lw=2, label="observed (3.2 s)")
    ax.plot([], [], "k:", label="true future (4.8 s)")
    ax.plot([], [], "k--", label="predicted mean")
    ax.fill([], [], color="k", alpha=0.3, label="1- and 2-sigma at 1.6, 3.2, 4.8 s")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize=8, frameon=False)
    return fig, ax


def save_figure(fig: Figure, path: str | Path, dpi: int = 150) -> Path:
    """Save ``fig`` to ``path`` (format from the suffix) atomically."""
    path = Path(path)
    buf = io.BytesIO()
    fmt = path.suffix.lstrip(".").lower() or "png"
    fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight")
    return atomic_write_bytes(path, buf.getvalue())
