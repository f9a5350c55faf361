"""A third-party package's plug-ins: a planner, a tracker, a crowd model, a scenario, a map.

Nothing here imports crowdplan's registries: the objects are registered by name, either
by the entry points of the package's ``pyproject.toml`` (crowdplan then finds them in
every program, the CLI included) or in a script with ``Registry.register``
(``docs/examples/use_plugins.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crowdplan.core import InvalidArgument, NoValidPathFound
from crowdplan.humans import Scenario
from crowdplan.humans.social_force import SocialForceConfig, SocialForceSimulator
from crowdplan.maps.bundled import BundledMap
from crowdplan.planners import CostBreakdown, PlanResult, PlanStats, Problem
from crowdplan.tracking import Command
from crowdplan.tracking.base import as_path, as_state


# ----------------------------------------------------------------------- a planner
@dataclass(frozen=True)
class StraightLineConfig:
    """Options of :class:`StraightLine` (``crowdplan plan --set step=0.05``)."""

    step: float = 0.05  # m between the points checked along the segment

    def __post_init__(self) -> None:
        if not self.step > 0:
            raise InvalidArgument(f"step must be > 0 m, got {self.step!r}")


class StraightLine:
    """The straight segment from start to goal, if the inflated map leaves it free."""

    name = "straight-line"
    config_type = StraightLineConfig  # what an entry point registers the factory with

    def __init__(self, config: StraightLineConfig | None = None) -> None:
        self.config = config or StraightLineConfig()

    def plan(self, problem: Problem) -> PlanResult:
        t0 = time.perf_counter()
        problem.check_endpoints()  # raises StartOccupied, GoalOutsideMapBounds, ...
        a, b = problem.start[:2], problem.goal[:2]
        n = max(2, math.ceil(np.linalg.norm(b - a) / self.config.step) + 1)
        points = np.linspace(a, b, n)
        if not problem.grid.is_free(points, problem.robot_radius, problem.unknown).all():
            raise NoValidPathFound("the straight segment from start to goal is blocked")
        length = float(np.linalg.norm(b - a))
        stats = PlanStats(self.name, time.perf_counter() - t0, iterations=n)
        return PlanResult(np.array([a, b]), CostBreakdown(length), stats)


# ----------------------------------------------------------------------- a tracker
class HeadingTracker:
    """Turn towards the next waypoint, drive when facing it (a ``Tracker``)."""

    def __init__(self, v_max: float = 0.4, w_max: float = 0.8, tolerance: float = 0.15):
        self.v_max, self.w_max, self.tolerance = v_max, w_max, tolerance
        self.reset()

    def set_path(self, positions, yaw=None, times=None) -> None:
        self._path = as_path(positions, yaw, times).positions
        self._next = 0

    def step(self, state, t: float, obstacles=()) -> Command:
        if self._path is None:
            return Command.zero("idle")
        x, y, th = as_state(state)[:3]
        while self._next < len(self._path) - 1 and (
            math.dist((x, y), self._path[self._next]) < self.tolerance
        ):
            self._next += 1
        gx, gy = self._path[self._next]
        if self._next == len(self._path) - 1 and math.dist((x, y), (gx, gy)) < self.tolerance:
            self._done = True
        if self._done:
            return Command.zero("done")
        error = math.remainder(math.atan2(gy - y, gx - x) - th, math.tau)
        w = max(-self.w_max, min(self.w_max, 2.0 * error))
        v = self.v_max * max(0.0, math.cos(error)) ** 4  # slow down while turning
        return Command(v, w, status="tracking")

    @property
    def done(self) -> bool:
        return self._done

    def reset(self) -> None:
        self._path, self._next, self._done = None, 0, False


# ------------------------------------------------------------------- a crowd model
def calm_social_force(config=None, **kwargs) -> SocialForceSimulator:
    """The social-force crowd with a slower relaxation: people turn more gently."""
    return SocialForceSimulator(config or SocialForceConfig(tau=1.0), **kwargs)


# ---------------------------------------------------------------------- a scenario
def standing_group(n: int, seed: int = 0, centre=(8.0, 6.0), radius: float = 0.8) -> Scenario:
    """``n`` people standing in a ring (on the hall's free floor by default)."""
    rng = np.random.default_rng(seed)
    angles = rng.uniform(0.0, 2 * math.pi) + np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    ring = np.asarray(centre) + radius * np.column_stack([np.cos(angles), np.sin(angles)])
    return Scenario("standing_group", positions=ring, goals=ring, robot_visible=True)


# --------------------------------------------------------------------------- a map
HALL = BundledMap(
    name="hall",
    file=str(Path(__file__).with_name("hall.yaml")),  # a ROS map_server YAML
    description="a 12 m x 8 m hall with a pillar",
    kind="drawn",
    source="docs/examples/hall.yaml",
    licence="BSD-3-Clause",
    size_cells=(120, 80),
    resolution=0.1,
    origin=(0.0, 0.0, 0.0),
    demo_start=(2.0, 4.0),
    demo_goal=(10.0, 4.0),
)
