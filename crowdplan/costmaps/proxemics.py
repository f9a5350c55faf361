"""Proxemic (personal-space) cost: an asymmetric Gaussian around each person.

Kirby's formulation (R. Kirby, *Social Robot Navigation*, CMU 2010; Kirby,
Simmons and Forlizzi, RO-MAN 2009): in the frame of a person walking along
the unit vector ``e`` (left normal ``n``), a point at offset ``d`` has
longitudinal and lateral coordinates ``m = d . e`` and ``l = d . n``, and ::

    f(d) = exp(-(m^2 / (2 s_m^2) + l^2 / (2 s_side^2)))
    s_m = s_front if m > 0 else s_rear

with the front spread growing with the walking speed ``v``::

    s_front = max(2 v, 0.5) m,   s_side = 2/3 s_front,   s_rear = 1/2 s_front

The value is 1 at the person's centre and falls off faster behind and beside
than ahead. Below ``min_speed`` the heading is noise, so the cost becomes
isotropic with spread ``s_side``. Several people combine by the **maximum**
(as ROS's proxemic layer does), so two people side by side are not twice as
uncomfortable as one.

Hall's zone limits (E. T. Hall, *The Hidden Dimension*, 1966) are given as
named constants for thresholds and metrics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.maps.grid import OccupancyGrid

__all__ = [
    "HALL_INTIMATE",
    "HALL_PERSONAL",
    "HALL_PUBLIC",
    "HALL_SOCIAL",
    "PersonalSpace",
    "proxemic_cost",
    "proxemic_layer",
]

HALL_INTIMATE = 0.45  # m, outer limit of intimate space
HALL_PERSONAL = 1.2  # m, outer limit of personal space
HALL_SOCIAL = 3.7  # m, outer limit of social space
HALL_PUBLIC = 7.6  # m, start of the far phase of public space


@dataclass(frozen=True)
class PersonalSpace:
    """Parameters of the asymmetric Gaussian (Kirby's values by default).

    ``front_gain`` seconds times the speed gives the front spread, floored at
    ``min_front`` metres; the side and rear spreads are fixed fractions of it.
    """

    front_gain: float = 2.0
    min_front: float = 0.5
    side_ratio: float = 2.0 / 3.0
    rear_ratio: float = 0.5
    min_speed: float = 0.1

    def __post_init__(self) -> None:
        for name in ("front_gain", "min_front", "side_ratio", "rear_ratio"):
            if not getattr(self, name) > 0:
                raise InvalidArgument(f"PersonalSpace.{name} must be > 0")
        if self.min_speed < 0:
            raise InvalidArgument("PersonalSpace.min_speed must be >= 0")

    def spreads(self, speeds: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """``(front, side, rear)`` standard deviations, metres, for walking speeds (N,)."""
        front = np.maximum(self.front_gain * np.asarray(speeds, dtype=float), self.min_front)
        return front, self.side_ratio * front, self.rear_ratio * front


def _people(positions: ArrayLike, velocities: ArrayLike) -> tuple[NDArray, NDArray]:
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    vel = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
    if pos.shape != vel.shape:
        raise InvalidArgument(f"{len(pos)} positions but {len(vel)} velocities")
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
        raise InvalidArgument("people positions and velocities must be finite")
    return pos, vel


def _gaussian(d: NDArray, vel: NDArray, space: PersonalSpace) -> NDArray:
    """f for offsets ``d`` (..., N, 2) from N people with velocities (N, 2)."""
    speed = np.hypot(vel[:, 0], vel[:, 1])
    front, side, rear = space.spreads(speed)
    moving = speed >= space.min_speed
    e = np.where(moving[:, None], vel / np.where(moving, speed, 1.0)[:, None], [1.0, 0.0])
    m = d[..., 0] * e[:, 0] + d[..., 1] * e[:, 1]
    lat = -d[..., 0] * e[:, 1] + d[..., 1] * e[:, 0]
    s_long = np.where(moving, np.where(m > 0, front, rear), side)
    return np.exp(-0.5 * ((m / s_long) ** 2 + (lat / side) ** 2))


def proxemic_cost(
    points: ArrayLike,
    positions: ArrayLike,
    velocities: ArrayLike,
    space: PersonalSpace | None = None,
) -> NDArray[np.float64]:
    """Personal-space cost in [0, 1] at points (M, 2): the maximum over people.

    Examples
    --------
    >>> ahead, behind = proxemic_cost([[0, 1], [0, -1]], [[0, 0]], [[0, 1.2]])
    >>> round(float(ahead), 3), round(float(behind), 3)  # walking towards +y at 1.2 m/s
    (0.917, 0.707)
    """
    space = space or PersonalSpace()
    pos, vel = _people(positions, velocities)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pos) == 0:
        return np.zeros(len(pts))
    d = pts[:, None, :] - pos[None, :, :]
    return _gaussian(d, vel, space).max(axis=1)


def proxemic_layer(
    grid: OccupancyGrid,
    positions: ArrayLike,
    velocities: ArrayLike,
    space: PersonalSpace | None = None,
    cutoff: float = 1e-3,
) -> NDArray[np.float64]:
    """The proxemic cost at every cell centre of ``grid`` (H, W).

    Each person is evaluated only within the window where their Gaussian can
    exceed ``cutoff``; below it the layer is 0.
    """
    space = space or PersonalSpace()
    pos, vel = _people(positions, velocities)
    if not 0 < cutoff < 1:
        raise InvalidArgument(f"cutoff must be in (0, 1), got {cutoff!r}")
    layer = np.zeros(grid.shape)
    if len(pos) == 0:
        return layer
    front, _, _ = space.spreads(np.hypot(vel[:, 0], vel[:, 1]))
    reach = front * np.sqrt(-2.0 * np.log(cutoff))  # front is the widest spread
    uv = grid.world_to_grid(pos)
    r_cells = np.ceil(reach / grid.resolution).astype(int) + 1
    for k in range(len(pos)):
        lo = np.maximum(np.floor(uv[k]).astype(int) - r_cells[k], 0)
        hi = np.minimum(np.floor(uv[k]).astype(int) + r_cells[k] + 1, [grid.width, grid.height])
        if np.any(hi <= lo):
            continue
        iy, ix = np.mgrid[lo[1] : hi[1], lo[0] : hi[0]]
        centres = grid.cell_to_world(np.column_stack([ix.ravel(), iy.ravel()]))
        f = _gaussian((centres - pos[k])[:, None, :], vel[k : k + 1], space)[:, 0]
        f = np.where(f >= cutoff, f, 0.0).reshape(ix.shape)
        window = layer[lo[1] : hi[1], lo[0] : hi[0]]
        np.maximum(window, f, out=window)
    return layer
