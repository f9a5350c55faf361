"""Files of a run: metrics JSON, trajectory CSV, a picture and an animation.

Every file is written whole or not at all (:mod:`crowdplan.fileio`): the
animation is rendered to a temporary file and its bytes are then written
atomically. Figures use matplotlib's object API (no pyplot state). The
animation is a GIF written with Pillow (``PillowWriter``), which needs no
external encoder.

Examples
--------
>>> import tempfile, pathlib
>>> from crowdplan.sim.runner import SimConfig, simulate
>>> result = simulate(SimConfig(map="station", start=(20.0, 1.5, 1.5708), goal=(20.0, 3.0),
...                             tracker="pure_pursuit", scenario=None), progress=False)
>>> with tempfile.TemporaryDirectory() as d:
...     files = write_outputs(result, pathlib.Path(d) / "run", animate=False)
...     sorted(p.name for p in files.values())
['run.csv', 'run.json', 'run.png']
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from crowdplan.core import InvalidArgument, OutputError
from crowdplan.fileio import atomic_write_bytes, write_csv, write_json
from crowdplan.plotting import plot_map, save_figure
from crowdplan.sim.runner import SimResult

__all__ = [
    "TRAJECTORY_COLUMNS",
    "animate_run",
    "plot_run",
    "write_metrics",
    "write_outputs",
    "write_trajectory",
]

#: Columns of the trajectory CSV, one row per control step.
TRAJECTORY_COLUMNS = [
    "t",
    "x",
    "y",
    "theta",
    "v",
    "w",
    "v_cmd",
    "w_cmd",
    "joystick_x",
    "joystick_y",
    "v_executed",
    "w_executed",
    "status",
    "solve_time_s",
    "replanned",
    "n_obstacles",
]
_HALF_PLANE_HALF_LENGTH = 1.5  # m drawn on each side of a half-plane's foot point
_BOX_RGB = (0.55, 0.25, 0.1)
_TIME_AHEAD = 10.0  # s, top of the time colour scale of a replanner's timed path
_TIME_CMAP = "viridis"
_ELLIPSE_TIMES = (1.0, 2.0, 3.0)  # s ahead of the predicted ellipses


def _summary(result: SimResult) -> dict[str, Any]:
    cfg = result.config
    return {
        "map": cfg.map if isinstance(cfg.map, str) or cfg.map is None else cfg.map.name,
        "scenario": cfg.scenario,
        "replay": None
        if cfg.replay is None
        else {"recording": cfg.replay.recording.name, "t0": cfg.replay.t0},
        "n_people": int(result.metrics.get("n_people", 0)),
        "seed": cfg.seed,
        "planner": cfg.planner,
        "tracker": cfg.tracker
        if isinstance(cfg.tracker, str)
        else getattr(cfg.tracker, "__name__", "custom"),
        "start": result.start.tolist(),
        "goal": result.goal.tolist(),
        "boxes": [list(b) for b in cfg.boxes],
        "robot_radius": cfg.geometry.body_radius,
        "planning_radius": cfg.geometry.planning_radius,
        "control_dt": cfg.control_dt,
        "integration_dt": cfg.robot.dt,
    }


def write_metrics(path: str | Path, result: SimResult) -> Path:
    """Write ``{"run": <configuration summary>, "metrics": {...}}`` as JSON."""
    return write_json(path, {"run": _summary(result), "metrics": result.metrics})


def write_trajectory(path: str | Path, result: SimResult) -> Path:
    """Write the control-rate trajectory as CSV (:data:`TRAJECTORY_COLUMNS`)."""
    c = result.control
    rows = []
    for k in range(len(c["t"])):
        st = c["state"][k]
        joy = c["joystick"][k]
        solve = c["solve_time"][k]
        rows.append(
            [
                f"{c['t'][k]:.3f}",
                *(f"{v:.6f}" for v in st),
                f"{c['v_cmd'][k]:.6f}",
                f"{c['w_cmd'][k]:.6f}",
                *("" if np.isnan(j) else f"{j:.4f}" for j in joy),
                *(f"{v:.6f}" for v in c["executed"][k]),
                c["status"][k],
                "" if np.isnan(solve) else f"{solve:.6f}",
                int(bool(c["replanned"][k])),
                int(c["n_obstacles"][k]),
            ]
        )
    return write_csv(path, TRAJECTORY_COLUMNS, rows)


def _draw_world(result: SimResult, ax: Axes | None = None) -> tuple[Figure, Axes]:
    """The planner's map, with the world's extra obstacle cells in brown."""
    fig, ax = plot_map(result.planner_map, ax=ax, title="")
    extra = result.world.obstacle_mask() & ~result.planner_map.obstacle_mask()
    if extra.any():
        rgba = np.zeros((*extra.shape, 4))
        rgba[extra] = (*_BOX_RGB, 1.0)
        ox, oy, _ = result.world.origin
        w, h = result.world.size_m
        ax.imshow(rgba, origin="lower", extent=(ox, ox + w, oy, oy + h), interpolation="nearest")
    return fig, ax


def _zoom(ax: Axes, result: SimResult, margin: float = 3.0) -> None:
    pts = [result.states[:, :2], result.goal[None, :2]] + [p for _, p in result.paths]
    xy = np.vstack(pts)
    lo, hi = xy.min(axis=0) - margin, xy.max(axis=0) + margin
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])


def plot_run(result: SimResult) -> Figure:
    """The run on its map: plans, the driven trajectory (coloured by speed), people's tracks."""
    fig, ax = _draw_world(result)
    for i, (_, path) in enumerate(result.paths):
        ax.plot(
            *path.T,
            "--",
            color="tab:blue",
            lw=1.0,
            alpha=0.4 + 0.6 * (i == 0),
            label="plan" if i == 0 else None,
        )
    for i in range(result.people.shape[1]):
        ax.plot(
            *result.people[:, i].T,
            "-",
            color="tab:purple",
            lw=0.6,
            alpha=0.35,
            label="people" if i == 0 else None,
        )
    xy = result.states[:, :2]
    segs = np.stack([xy[:-1], xy[1:]], axis=1)
    lines = LineCollection(segs, cmap="viridis", linewidths=2.2)
    lines.set_array(np.abs(result.states[1:, 3]))
    ax.add_collection(lines)
    fig.colorbar(lines, ax=ax, label="speed [m/s]", shrink=0.7)
    ax.add_patch(Circle(tuple(xy[-1]), result.config.geometry.body_radius, fill=False, color="k"))
    ax.plot(*result.start[:2], "o", color="tab:green", ms=7, label="start")
    ax.plot(*result.goal[:2], "*", color="tab:red", ms=12, label="goal")
    m = result.metrics
    ax.set_title(
        f"{m['outcome']}: {m['duration']:.1f} s, path {m['path_length']:.1f} m, "
        f"{m['people_collisions']} people collisions, wall collision {m['wall_collision']}",
        fontsize=9,
    )
    _zoom(ax, result)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=5, fontsize=8, frameon=False)
    return fig


def _half_plane_segments(planes: Any, p: np.ndarray) -> np.ndarray:
    """Line pieces (M, 2, 2) of the boundaries ``n . x = l`` near the point P."""
    if planes is None:
        return np.zeros((0, 2, 2))
    normals, offsets = (np.asarray(a, dtype=np.float64) for a in planes)
    if len(offsets) == 0:
        return np.zeros((0, 2, 2))
    n2 = (normals**2).sum(axis=1)
    foot = p[None, :] - ((normals @ p - offsets) / n2)[:, None] * normals
    along = np.column_stack([-normals[:, 1], normals[:, 0]]) / np.sqrt(n2)[:, None]
    half = _HALF_PLANE_HALF_LENGTH * along
    return np.stack([foot - half, foot + half], axis=1)


def animate_run(
    result: SimResult, path: str | Path, fps: int = 10, max_frames: int = 300, dpi: int = 80
) -> Path:
    """Write a GIF of the run: map, people, scans, obstacles, half-planes, MPC prediction.

    One frame per control step, every ``stride``-th step so that at most
    ``max_frames`` frames are drawn; ``fps`` frames per second of GIF. A run
    driven by a replanner (RRTX) also shows its current timed path in (x, y),
    coloured by the time ahead (0-10 s, the colour bar), and each person's
    2-sigma predicted ellipses 1, 2 and 3 s ahead on the same colour scale
    (:mod:`crowdplan.sim.rrtx_frame`'s drawing, the linear model the
    planner uses).

    Raises
    ------
    InvalidArgument
        The path does not end in ``.gif``, or the run kept no frames
        (``record_scans=False``).
    """
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise InvalidArgument(f"animation {path} must be a .gif (Pillow writes GIF; no ffmpeg)")
    if not result.frames:
        raise InvalidArgument("the run recorded no frames: simulate with record_scans=True")
    k_all = len(result.frames)
    stride = max(1, -(-k_all // max_frames))
    steps = list(range(0, k_all, stride))
    fig, ax = _draw_world(result)
    _zoom(ax, result)
    artists = _Artists(ax, result)
    anim = FuncAnimation(fig, artists.update, frames=steps, blit=False)
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp) / "run.gif"
        try:
            anim.save(tmp_path, writer=PillowWriter(fps=fps), dpi=dpi)
        except OSError as exc:
            raise OutputError(f"cannot render animation {path}: {exc}") from None
        return atomic_write_bytes(path, tmp_path.read_bytes())


class _Artists:
    """The moving parts of the animation, updated in place frame by frame."""

    def __init__(self, ax: Axes, result: SimResult) -> None:
        self.ax, self.result = ax, result
        self.fine_index = np.searchsorted(result.t, result.control["t"] - 1e-9)
        r = result.config.geometry.body_radius
        self.robot = Circle((0, 0), r, fill=False, color="tab:blue", lw=1.5)
        ax.add_patch(self.robot)
        (self.heading,) = ax.plot([], [], "-", color="tab:blue", lw=1.5)
        (self.trail,) = ax.plot([], [], "-", color="tab:blue", lw=1.0, alpha=0.6)
        (self.plan,) = ax.plot([], [], "--", color="tab:cyan", lw=1.0)
        (self.scan,) = ax.plot([], [], ".", color="tab:red", ms=1.5)
        (self.prediction,) = ax.plot([], [], "o-", color="tab:orange", ms=2, lw=1.0)
        self.planes = LineCollection([], colors="tab:green", linewidths=1.0)
        ax.add_collection(self.planes)
        self.people = PatchCollection([], facecolor="tab:purple", alpha=0.5)
        ax.add_collection(self.people)
        self.obstacles = PatchCollection([], facecolor="none", edgecolor="tab:red", lw=1.0)
        ax.add_collection(self.obstacles)
        ax.plot(*result.goal[:2], "*", color="tab:red", ms=12)
        self.text = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize=8)
        self.timed = None
        self._ellipses: list[Any] = []
        if any("timed_path" in f for f in result.frames):
            self.timed = LineCollection([], cmap=_TIME_CMAP, linewidths=2.5)
            self.timed.set_clim(0.0, _TIME_AHEAD)
            ax.add_collection(self.timed)
            ax.figure.colorbar(self.timed, ax=ax, shrink=0.7, label="time ahead [s]")

    def update(self, k: int) -> None:
        res, frame = self.result, self.result.frames[k]
        i = int(self.fine_index[k])
        x, y, th = res.states[i, :3]
        self.robot.center = (x, y)
        r = res.config.geometry.body_radius
        self.heading.set_data([x, x + r * np.cos(th)], [y, y + r * np.sin(th)])
        self.trail.set_data(res.states[: i + 1, 0], res.states[: i + 1, 1])
        plans = [p for t, p in res.paths if t <= res.control["t"][k] + 1e-9]
        if plans:
            self.plan.set_data(*plans[-1].T)
        pts = frame["scan_points"]
        self.scan.set_data(pts[:, 0], pts[:, 1])
        pred = frame.get("prediction")
        pred = np.zeros((0, 2)) if pred is None else np.asarray(pred)
        self.prediction.set_data(pred[:, 0], pred[:, 1])
        p = np.array([x + 0.5 * np.cos(th), y + 0.5 * np.sin(th)])
        self.planes.set_segments(_half_plane_segments(frame.get("half_planes"), p))
        here = ~np.isnan(res.people[i, :, 0])  # a replay's absent people are NaN rows
        self.people.set_paths(
            [Circle(tuple(q), rr) for q, rr in zip(res.people[i][here], res.people_radii[here])]
        )
        self.obstacles.set_paths(
            [Polygon(o, closed=True) for o in frame["obstacles"] if len(o) >= 3]
        )
        status = res.control["status"][k]
        self.text.set_text(f"t = {res.control['t'][k]:.1f} s  {status}")
        if self.timed is not None:
            self._draw_timed(frame, float(res.control["t"][k]))

    def _draw_timed(self, frame: dict[str, Any], t: float) -> None:
        """The replanner's timed path coloured by time ahead; the people's predicted ellipses."""
        from crowdplan.sim.rrtx_frame import draw_people

        assert self.timed is not None
        for patch in self._ellipses:
            patch.remove()
        self._ellipses = []
        timed = frame.get("timed_path")
        if timed is None:
            self.timed.set_segments([])
            return
        pos, times, valid = timed
        if len(pos) >= 2 and valid:
            self.timed.set_segments(np.stack([pos[:-1], pos[1:]], axis=1))
            self.timed.set_array(0.5 * (times[:-1] + times[1:]) - t)
        else:
            self.timed.set_segments([])
        people = frame.get("people")
        if people is not None and len(people):
            before = set(self.ax.patches)
            draw_people(self.ax, people, _ELLIPSE_TIMES, (t, t + _TIME_AHEAD), t, _TIME_CMAP)
            # The people's discs are drawn by the animation already; keep the ellipses.
            self._ellipses = [p for p in self.ax.patches if p not in before]


def write_outputs(
    result: SimResult, stem: str | Path, animate: bool = True, fps: int = 10
) -> dict[str, Path]:
    """Write ``stem.json``, ``stem.csv``, ``stem.png`` and (if ``animate``) ``stem.gif``.

    Returns the written paths by kind (``metrics``, ``trajectory``, ``figure``,
    ``animation``).
    """
    stem = Path(stem)

    def named(ext: str) -> Path:
        # Appended, not with_suffix: a stem such as "willow-0.10_run" has a dot of its own.
        return stem.parent / f"{stem.name}{ext}"

    out = {
        "metrics": write_metrics(named(".json"), result),
        "trajectory": write_trajectory(named(".csv"), result),
    }
    fig = plot_run(result)
    out["figure"] = save_figure(fig, named(".png"))
    if animate:
        out["animation"] = animate_run(result, named(".gif"), fps=fps)
    return out
