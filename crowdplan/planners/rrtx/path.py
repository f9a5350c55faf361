"""The timed path the RRTX replanner returns, and its cost parts.

A :class:`TimedPath` is what the tracker follows: positions and times on the caller's
clock, the first row the robot's pose at the call. Its :class:`PathParts` (length,
duration, the unweighted prediction and proxemic integrals, and the cost the planner
minimises) are integrated at the report's fine step only when first read, since the
tracker, called at the replanning rate, never reads them.

Examples
--------
>>> import numpy as np
>>> parts = PathParts(length=1.0, duration=2.0, prediction=0.01, proxemic=0.2, cost=2.3)
>>> path = TimedPath(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([0.0, 2.0]), parts)
>>> path.duration, path.cost_breakdown(prediction_weight=10.0, proxemic_weight=1.0).total
(2.0, 2.3)
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crowdplan.planners.base import CostBreakdown
from crowdplan.planners.rrtx.spaces import PlaneSpace, SpaceTimeSpace

__all__ = ["PathParts", "TimedPath"]


@dataclass(frozen=True)
class PathParts:
    """A timed path's cost and its parts: ``length`` (m), ``duration`` (s), the
    unweighted ``prediction`` and ``proxemic`` integrals (s), and the ``cost`` the
    planner minimises (its edge costs summed)."""

    length: float
    duration: float
    prediction: float
    proxemic: float
    cost: float


@dataclass(frozen=True, eq=False)
class TimedPath:
    """A timed path for the tracker, with its cost parts.

    ``positions`` (N, 2) m and ``times`` (N,) s on the caller's clock, the first
    row the robot's pose at the call. ``valid`` is False when no path to the
    goal is known: then the path holds the robot where it is. ``parts_of`` is the
    :class:`PathParts` or a function that computes them: the replanner hands a function
    (the report integrates the people terms at a fine step, and the tracker never reads
    them), which :attr:`parts` calls once, on first access.
    """

    positions: NDArray[np.float64]
    times: NDArray[np.float64]
    parts_of: PathParts | Callable[[], PathParts] = field(repr=False)
    valid: bool = True
    stats: dict[str, Any] = field(default_factory=dict)

    @functools.cached_property
    def parts(self) -> PathParts:
        """The cost parts (computed on first access)."""
        parts = self.parts_of
        return parts if isinstance(parts, PathParts) else parts()

    # Typed forwards to the parts (the attributes TimedPath had before they were lazy).
    @property
    def length(self) -> float:
        """Length in the plane, m."""
        return self.parts.length

    @property
    def duration(self) -> float:
        """Last time minus first, s (0 in the plane)."""
        return self.parts.duration

    @property
    def prediction(self) -> float:
        """Integral of the predicted probability of meeting someone, s (unweighted)."""
        return self.parts.prediction

    @property
    def proxemic(self) -> float:
        """Integral of the proxemic cost, s (unweighted)."""
        return self.parts.proxemic

    @property
    def cost(self) -> float:
        """The cost the planner minimises, summed over the path's edges."""
        return self.parts.cost

    def cost_breakdown(self, prediction_weight: float, proxemic_weight: float) -> CostBreakdown:
        """The parts as :class:`CostBreakdown` (weighted people parts; total in seconds)."""
        return CostBreakdown(
            length=self.length,
            prediction=prediction_weight * self.prediction,
            proxemic=proxemic_weight * self.proxemic,
            total=self.cost,
        )


def _path_parts(space: PlaneSpace | SpaceTimeSpace, states: NDArray) -> PathParts:
    """The parts of the path through ``states`` under ``space``'s edge costs."""
    A, B = states[:-1], states[1:]
    if not len(A):
        return PathParts(0.0, 0.0, 0.0, 0.0, 0.0)
    parts = space.edge_parts(A, B)
    zero = np.zeros(1)
    return PathParts(
        length=float(parts["length"].sum()),
        duration=float(states[-1, 2] - states[0, 2]) if space.dim == 3 else 0.0,
        prediction=float(parts.get("prediction", zero).sum()),
        proxemic=float(parts.get("proxemic", zero).sum()),
        cost=float(space.parts_cost(parts)[0].sum()),  # integrated once
    )


def _path_from_states(
    space: PlaneSpace | SpaceTimeSpace, states: NDArray, valid: bool, stats: dict
) -> TimedPath:
    """A :class:`TimedPath` through ``states``. Its parts are computed from ``space`` on
    first access, so ``space`` must not change afterwards (the replanner hands a copy)."""
    times = states[:, 2] if space.dim == 3 else np.full(len(states), np.nan)
    states = states.copy()
    return TimedPath(
        positions=states[:, :2].copy(),
        times=times.copy(),
        parts_of=functools.partial(_path_parts, space, states),
        valid=valid,
        stats=stats,
    )
