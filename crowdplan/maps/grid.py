"""The occupancy-grid value type.

Conventions follow ROS ``map_server`` and ``nav_msgs/OccupancyGrid``:

* ``data[iy, ix]`` holds int8 cells: 0 free, 100 occupied, -1 unknown
  (``scale`` maps may hold intermediate values 1..99).
* Row ``iy = 0`` is the *bottom* of the map (the image is flipped on load).
* ``origin = (x, y, yaw)`` is the world pose of the lower-left corner of cell
  ``(0, 0)``. A non-zero yaw rotates the grid about that corner; crowdplan
  honours it (Nav2's costmaps ignore it, see ``maps.ros``).
* world -> cell uses ``floor``; cell -> world gives the cell centre.
* Cell indices are returned as ``(ix, iy)`` pairs, the same order as ``(x, y)``.

Obstacles are the cells with a value ``>= lethal_threshold`` (100 by default,
Nav2's ``lethal_cost_threshold``), plus unknown cells when the unknown policy
is ``"occupied"`` (the default: a wheelchair should not drive where the map
knows nothing). Clearance is measured between cell centres, as Nav2's
inflation layer does: a disc robot of radius ``r`` centred in a cell collides
when the nearest obstacle cell centre is at distance ``<= r``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument, shown

__all__ = ["FREE", "OCCUPIED", "UNKNOWN", "OccupancyGrid", "UnknownPolicy"]

FREE: int = 0
OCCUPIED: int = 100
UNKNOWN: int = -1

UnknownPolicy = Literal["occupied", "free"]

# Distances from OpenCV are float32; this many cells of slack keeps exact
# distances such as 5 cells at r = 5 * res on the blocked side.
_DISTANCE_SLACK_CELLS = 1e-4


def _occupancy_values(values: ArrayLike, name: str) -> NDArray[np.int8]:
    """``values`` as an int8 copy, if every value is 0..100 or -1 (else an error naming some)."""
    raw = np.asarray(values)
    where = f" of {name}" if name else ""
    if raw.ndim != 2 or raw.size == 0:
        raise InvalidArgument(
            f"grid data{where} must be a non-empty 2-D array, got shape {raw.shape}"
        )
    if raw.dtype == np.int8:  # the common case (map files, grids made from grids): range only
        bad = (raw < UNKNOWN) | (raw > OCCUPIED)
    elif raw.dtype.kind in "iuf":
        with np.errstate(invalid="ignore"):
            bad = ~(((raw >= 0) & (raw <= OCCUPIED) & (raw == np.floor(raw))) | (raw == UNKNOWN))
    else:
        raise InvalidArgument(
            f"grid data{where} must be numbers 0..100 or -1, got an array of {raw.dtype}"
            + (" (use 0 for free and 100 for occupied)" if raw.dtype == bool else "")
        )
    if bad.any():
        rows, cols = np.nonzero(bad)
        first = zip(rows[:3], cols[:3], strict=True)
        shown = ", ".join(f"{raw[r, c].item()!r} at (row {r}, col {c})" for r, c in first)
        raise InvalidArgument(
            f"grid data{where} must hold occupancy values 0..100 or -1 (unknown); "
            f"{len(rows)} cell(s) do not: {shown}" + (" ..." if len(rows) > 3 else "")
        )
    out = raw.astype(np.int8, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """An immutable 2-D occupancy grid in the ROS ``map_server`` convention.

    Parameters
    ----------
    data : array_like, shape (H, W)
        Cell values as ``nav_msgs/OccupancyGrid`` has them: 0 (free) to 100
        (occupied), -1 (unknown); row 0 at the bottom. Any integer or float
        array holding only those values is accepted; anything else (0.99, NaN,
        200, booleans) is refused, since casting it to ``int8`` would change
        what the cell means. Copied and made read-only.
    resolution : float
        Cell edge in metres, > 0.
    origin : tuple of float
        ``(x, y, yaw)`` of the lower-left corner of cell (0, 0) in the map frame.
    frame_id : str
        Name of the frame the origin is expressed in.
    name : str
        Where the grid came from (a file or bundled name), used in messages.
    lethal_threshold : int
        Cells with a value ``>= lethal_threshold`` are obstacles.

    Examples
    --------
    >>> import numpy as np
    >>> grid = OccupancyGrid(np.zeros((4, 6), np.int8), resolution=0.5)
    >>> grid.world_to_cell([[0.7, 1.2]])
    array([[1, 2]])
    >>> grid.cell_to_world([[1, 2]])
    array([[0.75, 1.25]])
    """

    data: NDArray[np.int8]
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame_id: str = "map"
    name: str = ""
    lethal_threshold: int = OCCUPIED
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        data = _occupancy_values(self.data, self.name)
        object.__setattr__(self, "data", data)
        resolution = float(self.resolution)
        if not np.isfinite(resolution) or resolution <= 0:
            raise InvalidArgument(
                f"resolution must be a positive number, got {shown(self.resolution)}"
            )
        object.__setattr__(self, "resolution", resolution)
        origin = tuple(float(v) for v in self.origin)
        if len(origin) != 3 or not all(np.isfinite(origin)):
            raise InvalidArgument(f"origin must be three finite numbers, got {shown(self.origin)}")
        object.__setattr__(self, "origin", origin)

    # ------------------------------------------------------------------ shape
    @property
    def height(self) -> int:
        """Number of rows (cells along y)."""
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        """Number of columns (cells along x)."""
        return int(self.data.shape[1])

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``, as numpy orders them."""
        return (self.height, self.width)

    @property
    def size_m(self) -> tuple[float, float]:
        """Map extent ``(width, height)`` in metres."""
        return (self.width * self.resolution, self.height * self.resolution)

    def bounds(self) -> tuple[float, float, float, float]:
        """Axis-aligned world bounds ``(xmin, ymin, xmax, ymax)`` of the whole grid."""
        w, h = self.size_m
        corners = self._local_to_world(np.array([[0, 0], [w, 0], [0, h], [w, h]], float))
        return (*corners.min(axis=0), *corners.max(axis=0))

    # ------------------------------------------------------- frame transforms
    def _world_to_local(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        ox, oy, yaw = self.origin
        local = xy - np.array([ox, oy])
        if yaw != 0.0:
            c, s = np.cos(yaw), np.sin(yaw)
            local = local @ np.array([[c, -s], [s, c]])
        return local

    def _local_to_world(self, local: NDArray[np.float64]) -> NDArray[np.float64]:
        ox, oy, yaw = self.origin
        if yaw != 0.0:
            c, s = np.cos(yaw), np.sin(yaw)
            local = local @ np.array([[c, s], [-s, c]])
        return local + np.array([ox, oy])

    def world_to_grid(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Continuous grid coordinates (in cells, corner of cell (0, 0) at 0) of points (N, 2)."""
        return self._world_to_local(_as_points(xy)) / self.resolution

    def grid_to_world(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Inverse of :meth:`world_to_grid`."""
        return self._local_to_world(_as_points(uv) * self.resolution)

    def world_to_cell(self, xy: ArrayLike) -> NDArray[np.int64]:
        """Cell indices ``(ix, iy)`` containing world points (N, 2), by floor.

        Points outside the map get indices outside ``[0, W) x [0, H)``; use
        :meth:`contains` to test.
        """
        return np.floor(self.world_to_grid(xy)).astype(np.int64)

    def cell_to_world(self, cells: ArrayLike) -> NDArray[np.float64]:
        """World coordinates of the centres of cells ``(ix, iy)`` (N, 2)."""
        return self.grid_to_world(np.asarray(cells, dtype=np.float64).reshape(-1, 2) + 0.5)

    def contains(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """Whether each world point (N, 2) lies inside the map."""
        return self.cells_in_bounds(self.world_to_cell(xy))

    def cells_in_bounds(self, cells: ArrayLike) -> NDArray[np.bool_]:
        """Whether each cell ``(ix, iy)`` (N, 2) is inside the grid."""
        cells = np.asarray(cells).reshape(-1, 2)
        return (
            (cells[:, 0] >= 0)
            & (cells[:, 0] < self.width)
            & (cells[:, 1] >= 0)
            & (cells[:, 1] < self.height)
        )

    # ------------------------------------------------------------- occupancy
    def obstacle_mask(self, unknown: UnknownPolicy = "occupied") -> NDArray[np.bool_]:
        """Boolean (H, W) mask of obstacle cells under the unknown-cell policy."""
        _check_policy(unknown)
        key = ("obstacles", unknown)
        if key not in self._cache:
            mask = self.data >= self.lethal_threshold
            if unknown == "occupied":
                mask = mask | (self.data < 0)
            mask.setflags(write=False)
            self._cache[key] = mask
        return self._cache[key]

    def clearance_cells(
        self, unknown: UnknownPolicy = "occupied", border_is_obstacle: bool = True
    ) -> NDArray[np.float32]:
        """Distance in cells from each cell centre to the nearest obstacle cell centre.

        Exact Euclidean distance (OpenCV ``DIST_MASK_PRECISE``); 0 on obstacles.
        With ``border_is_obstacle`` the ring of cells just outside the map counts
        as obstacle, so a robot may not hang over the map's edge. Without any
        obstacle the distance is ``inf``.
        """
        key = ("clearance", unknown, border_is_obstacle)
        if key not in self._cache:
            free = (~self.obstacle_mask(unknown)).astype(np.uint8)
            if border_is_obstacle:
                free = np.pad(free, 1, constant_values=0)
            dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
            if border_is_obstacle:
                dist = dist[1:-1, 1:-1]
            dist = np.where(dist > 1e18, np.inf, dist).astype(np.float32)
            dist.setflags(write=False)
            self._cache[key] = dist
        return self._cache[key]

    def clearance(
        self, unknown: UnknownPolicy = "occupied", border_is_obstacle: bool = True
    ) -> NDArray[np.float64]:
        """Clearance field in metres: :meth:`clearance_cells` times the resolution."""
        return (
            self.clearance_cells(unknown, border_is_obstacle).astype(np.float64) * self.resolution
        )

    def inflated_mask(
        self,
        radius: float,
        unknown: UnknownPolicy = "occupied",
        border_is_obstacle: bool = True,
    ) -> NDArray[np.bool_]:
        """Cells a disc robot of ``radius`` metres cannot be centred in (H, W).

        A cell is blocked when an obstacle cell centre lies within ``radius``
        of its centre (Nav2's inscribed rule, ``d * res <= r``). ``radius = 0``
        gives the obstacle mask itself.
        """
        radius = _check_radius(radius)
        if radius == 0.0:
            return self.obstacle_mask(unknown)
        key = ("inflated", radius, unknown, border_is_obstacle)
        if key not in self._cache:
            dist = self.clearance_cells(unknown, border_is_obstacle)
            mask = dist <= radius / self.resolution + _DISTANCE_SLACK_CELLS
            mask.setflags(write=False)
            self._cache[key] = mask
        return self._cache[key]

    def inflate(self, radius: float, unknown: UnknownPolicy = "occupied") -> OccupancyGrid:
        """A new grid whose cells within ``radius`` of an obstacle are occupied.

        Unknown cells stay unknown; other cells keep their values.
        """
        blocked = self.inflated_mask(radius, unknown, border_is_obstacle=False)
        data = self.data.copy()
        data[blocked & (data >= 0)] = OCCUPIED
        return self.replace(data=data, name=f"{self.name} inflated by {radius:g} m")

    def is_free(
        self,
        xy: ArrayLike,
        radius: float = 0.0,
        unknown: UnknownPolicy = "occupied",
    ) -> NDArray[np.bool_]:
        """Whether a disc of ``radius`` centred at each world point (N, 2) is collision-free.

        Points outside the map are never free.
        """
        cells = self.world_to_cell(xy)
        inside = self.cells_in_bounds(cells)
        free = np.zeros(len(cells), dtype=bool)
        blocked = self.inflated_mask(radius, unknown)
        ix, iy = cells[inside, 0], cells[inside, 1]
        free[inside] = ~blocked[iy, ix]
        return free

    # ------------------------------------------------------------- utilities
    def counts(self) -> dict[str, int]:
        """Number of free (0), occupied (>= lethal), unknown (-1) and other cells."""
        d = self.data
        free = int(np.count_nonzero(d == FREE))
        occupied = int(np.count_nonzero(d >= self.lethal_threshold))
        unknown = int(np.count_nonzero(d < 0))
        return {
            "free": free,
            "occupied": occupied,
            "unknown": unknown,
            "intermediate": int(d.size) - free - occupied - unknown,
        }

    def replace(self, **changes: object) -> OccupancyGrid:
        """A copy with some fields changed (caches are not carried over)."""
        fields = {
            "data": self.data,
            "resolution": self.resolution,
            "origin": self.origin,
            "frame_id": self.frame_id,
            "name": self.name,
            "lethal_threshold": self.lethal_threshold,
        }
        fields.update(changes)
        return OccupancyGrid(**fields)  # type: ignore[arg-type]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, OccupancyGrid):
            return NotImplemented
        return (
            self.resolution == other.resolution
            and self.origin == other.origin
            and self.frame_id == other.frame_id
            and self.lethal_threshold == other.lethal_threshold
            and np.array_equal(self.data, other.data)
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        c = self.counts()
        return (
            f"OccupancyGrid({self.name or 'unnamed'}: {self.width}x{self.height} cells at "
            f"{self.resolution:g} m, origin {self.origin}, free {c['free']}, "
            f"occupied {c['occupied']}, unknown {c['unknown']})"
        )


def _as_points(xy: ArrayLike) -> NDArray[np.float64]:
    pts = np.asarray(xy, dtype=np.float64)
    if pts.ndim == 1 and pts.shape[0] == 2:
        pts = pts[None, :]
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise InvalidArgument(f"expected points of shape (N, 2), got {pts.shape}")
    return pts


def _check_policy(unknown: str) -> None:
    if unknown not in ("occupied", "free"):
        raise InvalidArgument(f"unknown-cell policy must be 'occupied' or 'free', got {unknown!r}")


def _check_radius(radius: float) -> float:
    radius = float(radius)
    if not np.isfinite(radius) or radius < 0:
        raise InvalidArgument(f"robot radius must be a finite number >= 0, got {shown(radius)}")
    return radius
