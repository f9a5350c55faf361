"""Replanners: planners the navigator calls at a fixed rate, and their registry.

A replanner repairs its own plan as the world changes and returns, at every
``update(robot_state, people, t)``, a timed path from the robot to its goal
(:class:`TimedPathLike`). :class:`~crowdplan.navigation.Navigator` drives one
when it is given a registered name (:func:`register_replanner`; made afresh for
each goal) or a :class:`Replanner` object (for its own fixed goal); see
:mod:`crowdplan.navigation.replanner_loop`.

The ``"rrtx"`` entry, :class:`crowdplan.planners.rrtx.RRTXReplanner` with the
closed-loop rules it needs among people, lives next to RRTX
(:mod:`crowdplan.planners.rrtx.closed_loop`) and is imported on first use.

Examples
--------
>>> "rrtx" in replanner_names()
True
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.plugins import REPLANNERS
from crowdplan.humans.state import Pedestrians

__all__ = [
    "Replanner",
    "ReplannerFactory",
    "TimedPathLike",
    "register_replanner",
    "replanner_names",
]


@runtime_checkable
class TimedPathLike(Protocol):
    """What a replanner's ``update`` returns (e.g. :class:`crowdplan.planners.rrtx.TimedPath`)."""

    positions: NDArray[np.float64]
    times: NDArray[np.float64]
    valid: bool


@runtime_checkable
class Replanner(Protocol):
    """A planner that is called at a fixed rate and repairs its own plan.

    ``update(robot_state, people, t)`` takes the pose ``(x, y, theta[, v, w])``,
    the tracked people (or None) and the time, and returns a timed path from
    the robot to the goal (:class:`TimedPathLike`).
    """

    def update(self, robot_state: ArrayLike, people: Pedestrians | None, t: float) -> Any: ...


#: Makes a replanner for a goal: ``factory(grid, goal_xy, robot_radius, seed=..., **options)``.
ReplannerFactory = Callable[..., Replanner]


def register_replanner(name: str, factory: ReplannerFactory) -> None:
    """Register ``factory`` under ``name``: ``Navigator(grid, tracker, name)`` then replans with it.

    The factory is called at the first step after each
    :meth:`~crowdplan.navigation.Navigator.set_goal` as
    ``factory(grid, goal_xy, robot_radius, seed=config.seed, **planner_options)``
    with the geometry's ``planning_radius``.
    Registering a name again replaces it. The registry is
    :data:`crowdplan.core.plugins.REPLANNERS`; a package can also add one
    through the ``crowdplan.replanners`` entry-point group.

    Examples
    --------
    >>> "rrtx" in replanner_names()
    True
    """
    if not isinstance(name, str) or not name:
        raise InvalidArgument(f"replanner name must be a non-empty string, got {name!r}")
    if not callable(factory):
        raise InvalidArgument(f"replanner factory for {name!r} is not callable: {factory!r}")
    REPLANNERS.register(name, factory, replace=True)


def replanner_names() -> list[str]:
    """Names registered with :func:`register_replanner`."""
    return REPLANNERS.names()


def replanner_factory(name: str) -> ReplannerFactory | None:
    """The factory registered under ``name``, or None."""
    return REPLANNERS.get(name).obj if isinstance(name, str) and name in REPLANNERS else None
