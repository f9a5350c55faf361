"""Simulated planar laser scanners: exact ray casting against a grid and people's discs.

What is modelled
----------------
* A scanner at a fixed **mounting** pose on the robot (:class:`LaserMount`)
  sweeps ``n`` beams evenly over its aperture (default the wheelchair's
  scanners: 270 deg, 0.33 deg steps, 8 m range, :class:`LaserConfig`).
* Walls are the obstacle **cell squares** of the world grid (unknown cells
  count as obstacles, as for the planner). A beam returns the exact distance at
  which it enters the first obstacle cell (Amanatides and Woo's traversal, a
  compiled kernel over all beams at once); a beam that starts inside an
  obstacle cell returns 0.
* People are **discs**; the ray-disc intersection is solved in closed form for
  every (beam, person) pair at once with numpy. A beam that starts inside a
  person's disc returns 0.
* The return is the nearest of the two. A beam with nothing within
  ``max_range`` (or that leaves the map) returns ``inf``: nothing came back.
* Optional additive Gaussian range noise (``noise_std``) from the scanner's own
  seeded generator, applied to finite returns and clipped at 0.

What is not modelled
--------------------
The robot's own body (no self-occlusion: beams start at the sensor and see
through the chair), beam divergence and mixed pixels, reflectivity, dropouts,
minimum range, motion during a sweep (a scan is instantaneous), and anything
above or below the scan plane (people are vertical cylinders, walls are
extruded cells).

Examples
--------
>>> import numpy as np
>>> from crowdplan.maps.grid import OccupancyGrid
>>> data = np.zeros((40, 40), np.int8); data[:, 30] = 100  # wall at x in [3.0, 3.1)
>>> grid = OccupancyGrid(data, 0.1)
>>> cast_rays(grid, [1.0, 2.0], np.array([0.0, np.pi]), max_range=8.0).round(6).tolist()
[2.0, inf]
>>> cast_rays(grid, [1.0, 2.0], np.array([0.0]), 8.0,
...           people_xy=[[2.0, 2.0]], people_r=[0.3]).round(6).tolist()
[0.7]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import nonnegative, positive, real, validate
from crowdplan.maps.grid import OccupancyGrid

__all__ = [
    "DEFAULT_MOUNTS",
    "LaserConfig",
    "LaserMount",
    "LaserScanner",
    "Scan",
    "cast_rays",
]


@dataclass(frozen=True)
class LaserMount:
    """Pose of a scanner in the robot frame: ``x`` forward, ``y`` left (m), ``yaw`` (rad)."""

    x: float = real()
    y: float = real()
    yaw: float = real()

    def __post_init__(self) -> None:
        validate(self)


#: Two scanners on opposite corners of the chair, turned outwards, so the two
#: 270 deg fields of view cover the whole circle around it.
DEFAULT_MOUNTS: tuple[LaserMount, LaserMount] = (
    LaserMount(0.35, 0.25, math.pi / 4),
    LaserMount(-0.35, -0.25, -3 * math.pi / 4),
)


@dataclass(frozen=True)
class LaserConfig:
    """Beam geometry and noise of one scanner.

    Parameters
    ----------
    aperture : float
        Field of view, rad (default 270 deg), centred on the scanner's x axis.
    resolution : float
        Angle between beams, rad (default 0.33 deg).
    max_range : float
        Farthest return, m (default 8).
    noise_std : float
        Standard deviation of additive Gaussian range noise, m (default 0).

    Examples
    --------
    >>> LaserConfig().angles.shape
    (819,)
    """

    aperture: float = real(math.radians(270.0), gt=0.0, le=2 * math.pi, unit="rad")
    resolution: float = positive(math.radians(0.33), unit="rad")
    max_range: float = positive(8.0, unit="m")
    noise_std: float = nonnegative(0.0, unit="m")

    def __post_init__(self) -> None:
        validate(self)
        if not self.resolution <= self.aperture:
            raise InvalidArgument(
                f"LaserConfig.resolution must be in (0, aperture], got {self.resolution}"
                f" (aperture {self.aperture})"
            )

    @property
    def angles(self) -> NDArray[np.float64]:
        """Beam angles in the scanner frame, rad, from ``-aperture/2`` upwards."""
        # The small slack keeps the last beam when the aperture is a multiple of the step.
        n = math.floor(self.aperture / self.resolution + 1e-9) + 1
        return -self.aperture / 2 + self.resolution * np.arange(n)


class Scan(NamedTuple):
    """One sweep: ``ranges`` (B,) m (``inf`` = no return), ``angles`` (B,) rad in the
    sensor frame, ``sensor_pose`` ``(x, y, yaw)`` in the world. Unpacks as the
    ``(ranges, angles, sensor_pose)`` triple that :class:`crowdplan.navigation.Navigator` takes."""

    ranges: NDArray[np.float64]
    angles: NDArray[np.float64]
    sensor_pose: NDArray[np.float64]


@dataclass(eq=False)
class LaserScanner:
    """A scanner mounted on the robot, with its own seeded noise generator.

    Examples
    --------
    >>> import numpy as np
    >>> from crowdplan.maps.grid import OccupancyGrid
    >>> grid = OccupancyGrid(np.zeros((50, 50), np.int8), 0.1)
    >>> scan = LaserScanner(LaserMount(0.0, 0.0, 0.0)).scan(grid, (2.5, 2.5, 0.0))
    >>> bool(np.isinf(scan.ranges).all())  # nothing inside the map: no return
    True
    """

    mount: LaserMount
    config: LaserConfig = field(default_factory=LaserConfig)
    seed: int = 0

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._angles = self.config.angles
        self._angles.setflags(write=False)

    def sensor_pose(self, robot_pose: ArrayLike) -> NDArray[np.float64]:
        """World pose ``(x, y, yaw)`` of the scanner for a robot at ``(x, y, yaw)``."""
        x, y, th = np.asarray(robot_pose, dtype=np.float64)[:3]
        c, s = math.cos(th), math.sin(th)
        m = self.mount
        return np.array([x + c * m.x - s * m.y, y + s * m.x + c * m.y, th + m.yaw])

    def scan(
        self,
        grid: OccupancyGrid,
        robot_pose: ArrayLike,
        people_xy: ArrayLike | None = None,
        people_r: ArrayLike | None = None,
    ) -> Scan:
        """Sweep once from the robot at ``robot_pose`` against ``grid`` and people's discs."""
        pose = self.sensor_pose(robot_pose)
        ranges = cast_rays(
            grid, pose[:2], pose[2] + self._angles, self.config.max_range, people_xy, people_r
        )
        if self.config.noise_std > 0:
            hit = np.isfinite(ranges)
            noisy = ranges[hit] + self._rng.normal(0.0, self.config.noise_std, int(hit.sum()))
            ranges[hit] = np.maximum(noisy, 0.0)
        return Scan(ranges, self._angles.copy(), pose)


def cast_rays(
    grid: OccupancyGrid,
    origin: ArrayLike,
    headings: ArrayLike,
    max_range: float,
    people_xy: ArrayLike | None = None,
    people_r: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Distance from ``origin`` (2,) along each world heading (B,) to the first obstacle.

    Obstacles are the grid's obstacle cell squares (unknown counts as
    obstacle) and the discs ``people_xy`` (N, 2) of radii ``people_r`` (N,).
    Returns ``inf`` where nothing lies within ``max_range`` metres.
    """
    o = np.asarray(origin, dtype=np.float64).reshape(2)
    ang = np.asarray(headings, dtype=np.float64).reshape(-1)
    if not (np.all(np.isfinite(o)) and np.all(np.isfinite(ang))):
        raise InvalidArgument("ray origin and headings must be finite")
    dirs = np.column_stack([np.cos(ang), np.sin(ang)])
    ranges = _grid_ranges(grid, o, dirs, float(max_range))
    if people_xy is not None:
        xy = np.asarray(people_xy, dtype=np.float64).reshape(-1, 2)
        r = np.broadcast_to(np.asarray(people_r, dtype=np.float64), (len(xy),))
        if len(xy):
            ranges = np.minimum(ranges, _disc_ranges(o, dirs, xy, r))
    ranges[ranges > max_range] = np.inf
    return ranges


def _grid_ranges(
    grid: OccupancyGrid, origin: NDArray, dirs: NDArray, max_range: float
) -> NDArray[np.float64]:
    """Exact entry distance into the first obstacle cell, via grid coordinates (honours yaw)."""
    uv0 = grid.world_to_grid(origin[None, :])[0]
    yaw = grid.origin[2]
    c, s = math.cos(yaw), math.sin(yaw)
    # Rotate the world directions into the grid's frame; lengths stay unit.
    d_local = np.column_stack([c * dirs[:, 0] + s * dirs[:, 1], -s * dirs[:, 0] + c * dirs[:, 1]])
    mask = np.ascontiguousarray(grid.obstacle_mask())
    out = np.empty(len(dirs))
    _dda_kernel(mask, uv0[0], uv0[1], d_local, max_range / grid.resolution, out)
    return out * grid.resolution


@nb.njit(cache=True, nogil=True)
def _dda_kernel(mask, u0, v0, dirs, t_max, out):  # pragma: no cover - compiled
    """Amanatides-Woo walk for every beam; ``out`` in cells, ``inf`` when nothing is hit."""
    h, w = mask.shape
    for b in range(dirs.shape[0]):
        du, dv = dirs[b, 0], dirs[b, 1]
        ix, iy = math.floor(u0), math.floor(v0)
        step_x = 1 if du > 0 else -1
        step_y = 1 if dv > 0 else -1
        t_dx = abs(1.0 / du) if du != 0.0 else math.inf
        t_dy = abs(1.0 / dv) if dv != 0.0 else math.inf
        # Parameter of the first vertical / horizontal grid line the beam meets.
        if du > 0:
            tx = (ix + 1 - u0) / du
        elif du < 0:
            tx = (ix - u0) / du
        else:
            tx = math.inf
        if dv > 0:
            ty = (iy + 1 - v0) / dv
        elif dv < 0:
            ty = (iy - v0) / dv
        else:
            ty = math.inf
        t = 0.0
        hit = math.inf
        while t <= t_max:
            if ix < 0 or iy < 0 or ix >= w or iy >= h:
                break  # left the map: the world beyond it returns nothing
            if mask[iy, ix]:
                hit = t
                break
            if tx < ty:
                t = tx
                tx += t_dx
                ix += step_x
            else:
                t = ty
                ty += t_dy
                iy += step_y
        out[b] = hit


def _disc_ranges(
    origin: NDArray, dirs: NDArray, centres: NDArray, radii: NDArray
) -> NDArray[np.float64]:
    """Nearest intersection of each unit ray (B,) with any disc (N,); 0 if inside one."""
    m = origin[None, :] - centres  # (N, 2)
    b = dirs @ m.T  # (B, N): projection of the offset on each ray
    c = (m * m).sum(axis=1) - radii**2  # (N,)
    disc = b * b - c[None, :]
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    t = np.where((disc >= 0) & (t >= 0), t, np.inf)
    t = np.where(c[None, :] <= 0, 0.0, t)  # origin inside the disc
    return t.min(axis=1)
