"""Independent checks that share no code with crowdplan's own collision checking.

Obstacle clearance comes from ``scipy.ndimage.distance_transform_edt`` (not
OpenCV) and the cells a path touches from shapely's exact segment/box
intersection (not crowdplan's traversal kernels).
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy import ndimage

from crowdplan.maps.grid import OccupancyGrid


def blocked_cells_for_radius(grid: OccupancyGrid, radius: float, unknown: str = "occupied"):
    """Cells whose centre is within ``radius`` of an obstacle cell centre (or off the map)."""
    obstacle = grid.data >= grid.lethal_threshold
    if unknown == "occupied":
        obstacle |= grid.data < 0
    padded = np.pad(~obstacle, 1, constant_values=False)  # the ring outside is obstacle
    dist = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * grid.resolution
    return dist <= radius + 1e-9


def path_is_collision_free(
    grid: OccupancyGrid, positions: np.ndarray, radius: float, unknown: str = "occupied"
) -> bool:
    """Every cell whose closed square a path segment touches must be free for the disc."""
    blocked = blocked_cells_for_radius(grid, radius, unknown)
    uv = grid.world_to_grid(np.asarray(positions, float))
    if not np.all((uv >= 0) & (uv <= [grid.width, grid.height])):
        return False
    iy, ix = np.nonzero(blocked)
    if len(ix) == 0:
        return True
    boxes = shapely.box(ix, iy, ix + 1, iy + 1)
    tree = shapely.STRtree(boxes)
    if len(uv) == 1:
        geoms = [shapely.Point(uv[0])]
    else:
        geoms = shapely.linestrings(np.stack([uv[:-1], uv[1:]], axis=1))
    hits = tree.query(geoms, predicate="intersects")
    return hits.size == 0
