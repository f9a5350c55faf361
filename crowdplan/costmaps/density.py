"""Crowd density from ceiling cameras, as a per-cell occupancy probability.

The source's model: a camera framing a floor area ``A`` counts ``n_k``
people in frame ``k``; every map cell of area ``A_c`` inside that area is
occupied with probability ::

    P_occ,k = min(n_k * A_c, A) / A

and the crowd map is the average of ``P_occ,k`` over a window of the last
``N`` frames. (The source writes the average as ``1/N * sum_{k=0}^{N}``, which
has N + 1 terms; here the window holds exactly N frames.) Each frame's value
is clamped before averaging, as the source does; averaging the counts first
and clamping once would give a different, larger value whenever a frame
saturates.

Decisions the source leaves open:

* A cell belongs to a camera when its centre lies inside the camera's floor
  polygon (boundary included).
* Cells seen by several cameras take the **mean** of those cameras'
  probabilities (the cameras estimate the same quantity; adding them would
  double count).
* Cells no camera sees take ``prior`` (0 by default) and are reported by
  :attr:`CameraLayout.covered`.
* Before any frame has been added the map is ``prior`` everywhere.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.maps.grid import OccupancyGrid

__all__ = ["Camera", "CameraLayout", "CrowdDensityMap", "occupancy_probability"]


def occupancy_probability(counts: ArrayLike, camera_area: ArrayLike, cell_area: float) -> NDArray:
    """The source's per-frame cell probability ``min(n A_c, A) / A`` (vectorised).

    Examples
    --------
    >>> occupancy_probability([0, 10, 1000], camera_area=100.0, cell_area=0.25)
    array([0.   , 0.025, 1.   ])
    """
    n = np.asarray(counts, dtype=np.float64)
    area = np.asarray(camera_area, dtype=np.float64)
    if np.any(n < 0) or not np.all(np.isfinite(n)):
        raise InvalidArgument(f"people counts must be finite and >= 0, got {counts!r}")
    if np.any(area <= 0) or not cell_area > 0:
        raise InvalidArgument("camera and cell areas must be > 0")
    return np.minimum(n * cell_area, area) / area


@dataclass(frozen=True)
class Camera:
    """A ceiling camera: a name and the floor polygon it frames (world frame, metres)."""

    name: str
    area: shapely.Polygon

    def __post_init__(self) -> None:
        geom = self.area
        if not isinstance(geom, shapely.Polygon | shapely.MultiPolygon):
            geom = shapely.Polygon(np.asarray(geom, dtype=float))
            object.__setattr__(self, "area", geom)
        if geom.is_empty or not geom.is_valid or geom.area <= 0:
            raise InvalidArgument(f"camera {self.name!r}: floor area must be a valid polygon")

    @classmethod
    def rectangle(cls, name: str, xmin: float, ymin: float, xmax: float, ymax: float) -> Camera:
        """A camera framing an axis-aligned rectangle."""
        return cls(name, shapely.box(xmin, ymin, xmax, ymax))


@dataclass(frozen=True, eq=False)
class CameraLayout:
    """Cameras placed on a map: which cells each sees, and how to count people.

    Parameters
    ----------
    grid : OccupancyGrid
        The map the density layer is aligned with.
    cameras : sequence of Camera
        Each camera's floor polygon must lie inside the map.
    prior : float
        Probability given to cells that no camera sees, in [0, 1].
    """

    grid: OccupancyGrid
    cameras: tuple[Camera, ...]
    prior: float = 0.0
    masks: NDArray[np.bool_] = field(init=False, repr=False)
    covered: NDArray[np.bool_] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        cameras = tuple(self.cameras)
        object.__setattr__(self, "cameras", cameras)
        if not cameras:
            raise InvalidArgument("a camera layout needs at least one camera")
        if not 0.0 <= self.prior <= 1.0:
            raise InvalidArgument(f"prior must be in [0, 1], got {self.prior!r}")
        names = [c.name for c in cameras]
        if len(set(names)) != len(names):
            raise InvalidArgument(f"camera names must be unique, got {names}")
        xmin, ymin, xmax, ymax = self.grid.bounds()
        footprint = shapely.Polygon(
            self.grid.grid_to_world(
                [
                    [0, 0],
                    [self.grid.width, 0],
                    [self.grid.width, self.grid.height],
                    [0, self.grid.height],
                ]
            )
        )
        iy, ix = np.mgrid[0 : self.grid.height, 0 : self.grid.width]
        centres = self.grid.cell_to_world(np.column_stack([ix.ravel(), iy.ravel()]))
        masks = []
        for cam in cameras:
            if not footprint.buffer(1e-9).contains(cam.area):
                raise InvalidArgument(
                    f"camera {cam.name!r} frames {cam.area.bounds}, which is not inside map "
                    f"{self.grid.name or ''} [{xmin:g}, {xmax:g}] x [{ymin:g}, {ymax:g}]"
                )
            inside = shapely.intersects_xy(cam.area, centres[:, 0], centres[:, 1])
            masks.append(inside.reshape(self.grid.shape))
        stacked = np.stack(masks)
        stacked.setflags(write=False)
        object.__setattr__(self, "masks", stacked)
        covered = stacked.any(axis=0)
        covered.setflags(write=False)
        object.__setattr__(self, "covered", covered)

    @property
    def areas(self) -> NDArray[np.float64]:
        """Floor area ``A`` of each camera, m^2."""
        return np.array([c.area.area for c in self.cameras])

    def count(self, positions: ArrayLike) -> NDArray[np.int64]:
        """How many of the people at ``positions`` (N, 2) each camera sees (boundary included)."""
        pts = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        if not np.all(np.isfinite(pts)):
            raise InvalidArgument("people positions must be finite (got NaN or inf)")
        return np.array(
            [int(shapely.intersects_xy(c.area, pts[:, 0], pts[:, 1]).sum()) for c in self.cameras],
            dtype=np.int64,
        )

    def probability_map(self, camera_probabilities: ArrayLike) -> NDArray[np.float64]:
        """Spread one probability per camera (K,) over the cells: mean where cameras overlap."""
        p = np.asarray(camera_probabilities, dtype=np.float64).reshape(-1)
        if p.shape[0] != len(self.cameras):
            raise InvalidArgument(f"expected {len(self.cameras)} camera values, got {p.shape[0]}")
        weight = self.masks.sum(axis=0)
        total = np.tensordot(p, self.masks.astype(np.float64), axes=1)
        return np.where(weight > 0, total / np.maximum(weight, 1), self.prior)


class CrowdDensityMap:
    """Sliding-window crowd occupancy probability from per-camera counts.

    Examples
    --------
    >>> import numpy as np
    >>> from crowdplan.maps.grid import OccupancyGrid
    >>> grid = OccupancyGrid(np.zeros((20, 20), np.int8), resolution=0.5)  # 10 m x 10 m
    >>> layout = CameraLayout(grid, [Camera.rectangle("hall", 0, 0, 10, 5)])
    >>> density = CrowdDensityMap(layout, window=2)
    >>> density.add_counts([10]); density.add_counts([30])
    >>> float(density.probabilities()[0, 0])  # mean of 10 * 0.25 / 50 and 30 * 0.25 / 50
    0.1
    >>> float(density.probabilities()[15, 0])  # not seen by any camera: the prior
    0.0
    """

    def __init__(self, layout: CameraLayout, window: int = 10) -> None:
        if int(window) != window or window < 1:
            raise InvalidArgument(f"window must be a whole number of frames >= 1, got {window!r}")
        self.layout = layout
        self.window = int(window)
        self._frames: deque[NDArray[np.float64]] = deque(maxlen=self.window)
        self._cell_area = layout.grid.resolution**2

    @property
    def n_frames(self) -> int:
        """Frames currently in the window."""
        return len(self._frames)

    def add_counts(self, counts: Sequence[float] | NDArray) -> None:
        """Add one frame of people counts, one per camera."""
        n = np.asarray(counts, dtype=np.float64).reshape(-1)
        if n.shape[0] != len(self.layout.cameras):
            raise InvalidArgument(
                f"expected {len(self.layout.cameras)} camera counts, got {n.shape[0]}"
            )
        self._frames.append(occupancy_probability(n, self.layout.areas, self._cell_area))

    def add_positions(self, positions: ArrayLike) -> None:
        """Count the people at ``positions`` (N, 2) with each camera and add that frame."""
        self.add_counts(self.layout.count(positions))

    def camera_probabilities(self) -> NDArray[np.float64]:
        """Window average of each camera's per-frame probability (K,)."""
        if not self._frames:
            return np.full(len(self.layout.cameras), self.layout.prior)
        return np.mean(np.stack(self._frames), axis=0)

    def probabilities(self) -> NDArray[np.float64]:
        """The crowd layer: occupancy probability of each cell (H, W), in [0, 1]."""
        if not self._frames:
            return np.full(self.layout.grid.shape, self.layout.prior)
        return self.layout.probability_map(self.camera_probabilities())
