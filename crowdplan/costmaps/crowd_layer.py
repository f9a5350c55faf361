"""A crowd-density layer for planning, from simulated people seen by ceiling cameras.

This is how ``crowdplan plan --crowd SCENARIO`` builds its crowd cost: a crowd
walks between random destinations on the map (``crowdplan.humans``), ceiling
cameras tiling the map count the people in their square every frame, and the
window average of the source's per-cell probability ``min(n A_c, A) / A``
(:mod:`crowdplan.costmaps.density`) becomes the layer. For the planner it is
converted to the expected number of people met per metre
(:func:`~crowdplan.costmaps.compose.people_per_metre`), so the weight reads
as "metres of detour worth avoiding one person" at any map resolution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdplan.core import InvalidArgument
from crowdplan.costmaps.compose import CostLayer, people_per_metre
from crowdplan.costmaps.density import Camera, CameraLayout, CrowdDensityMap
from crowdplan.maps.grid import OccupancyGrid

__all__ = [
    "CrowdLayerConfig",
    "camera_tiling",
    "contact_band",
    "crowd_layer",
    "simulated_density",
]

PERSON_RADIUS = 0.3  # m, the crowd simulator's default body radius


@dataclass(frozen=True)
class CrowdLayerConfig:
    """How the simulated crowd is observed.

    ``seconds`` of simulation at ``dt``, one camera frame every
    ``frame_period`` seconds, all frames in the window, square cameras of
    ``camera_size`` metres tiling the map.
    """

    people: int = 60
    seconds: float = 40.0
    dt: float = 0.1
    frame_period: float = 1.0
    camera_size: float = 5.0
    backend: str = "orca"
    seed: int = 0

    def __post_init__(self) -> None:
        if self.people < 1:
            raise InvalidArgument(f"a crowd needs at least one person, got {self.people}")
        for name in ("seconds", "dt", "frame_period", "camera_size"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InvalidArgument(f"CrowdLayerConfig.{name} must be > 0, got {value!r}")
        if self.frame_period < self.dt:
            raise InvalidArgument("frame_period must be at least one simulation step")


def camera_tiling(grid: OccupancyGrid, size: float) -> CameraLayout:
    """Square ceiling cameras of ``size`` metres tiling the map (edge tiles clipped).

    Only for maps with zero origin yaw (the tiles are axis-aligned).
    """
    if grid.origin[2] != 0.0:
        raise InvalidArgument("camera tiling needs a map with zero origin yaw")
    xmin, ymin, xmax, ymax = grid.bounds()
    xs = np.append(np.arange(xmin, xmax, size), xmax)
    ys = np.append(np.arange(ymin, ymax, size), ymax)
    cameras = [
        Camera.rectangle(f"cam_{i}_{j}", xs[i], ys[j], xs[i + 1], ys[j + 1])
        for i in range(len(xs) - 1)
        for j in range(len(ys) - 1)
        if xs[i + 1] - xs[i] > 1e-9 and ys[j + 1] - ys[j] > 1e-9
    ]
    return CameraLayout(grid, cameras)


def simulated_density(
    grid: OccupancyGrid, config: CrowdLayerConfig, points_of_interest: object = None
) -> CrowdDensityMap:
    """Simulate people walking between destinations on ``grid`` and count them."""
    from crowdplan.humans.scenarios import random_destinations
    from crowdplan.humans.simulation import make_simulator

    scenario = random_destinations(grid, config.people, config.seed, points_of_interest)
    simulator = make_simulator(config.backend)
    simulator.reset(scenario, seed=config.seed)
    layout = camera_tiling(grid, config.camera_size)
    frames = max(1, round(config.seconds / config.frame_period))
    density = CrowdDensityMap(layout, window=frames)
    steps_per_frame = max(1, round(config.frame_period / config.dt))
    for _ in range(frames):
        for _ in range(steps_per_frame):
            people = simulator.step(config.dt)
        density.add_positions(people.positions)
    return density


def contact_band(robot_radius: float, person_radius: float = PERSON_RADIUS) -> float:
    """Width of the band swept per metre in which a person's centre means contact, m."""
    return 2.0 * (robot_radius + person_radius)


def crowd_layer(
    probabilities: NDArray[np.float64],
    grid: OccupancyGrid,
    robot_radius: float,
    weight: float,
    person_radius: float = PERSON_RADIUS,
) -> CostLayer:
    """The planning layer: expected people met per metre, times ``weight``."""
    values = people_per_metre(
        probabilities, grid.resolution**2, contact_band(robot_radius, person_radius)
    )
    return CostLayer("crowd density", values, weight=weight, part="crowd", unit="per_metre")
