"""RRTX in the closed loop: the ``"rrtx"`` replanner a navigator builds for each goal.

:data:`RRTX_CLOSED_LOOP` holds the :class:`~crowdplan.planners.rrtx.RRTXConfig`
fields the factory sets unless a caller gives them: space-time planning at
:data:`RRTX_PLAN_SPEED` (below the tracker's 0.55 m/s top speed, so the chair can
keep the schedule), no fading of the prediction, a cap on people's predicted
spread, commitment to the path's first metre, joining the previous path, two
retiming speeds, cone sampling and pruning, the recompute fraction and a window
fitted to the goal. Why these values: ``docs/design/navigation.md`` ("The rrtx
factory") and ``docs/design/rrtx.md`` ("Closed loop").

The factory is registered as ``"rrtx"`` in
:data:`crowdplan.core.plugins.REPLANNERS`.

Examples
--------
>>> from crowdplan.maps.grid import OccupancyGrid
>>> import numpy as np
>>> replanner = make_rrtx_replanner(OccupancyGrid(np.zeros((40, 60), np.int8), 0.1),
...                                 np.array([5.0, 2.0]), 0.3, seed=1)
>>> replanner.cfg.space, replanner.cfg.v_max
('xyt', 0.5)
"""

from __future__ import annotations

import math
from typing import Any

from numpy.typing import NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.plugins import REPLANNERS
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.planners.rrtx.config import RRTXConfig
from crowdplan.planners.rrtx.replanner import RRTXReplanner

__all__ = ["RRTX_CLOSED_LOOP", "RRTX_PLAN_SPEED", "make_rrtx_replanner"]

#: Top speed the ``"rrtx"`` replanner plans its schedule with unless ``v_max`` is given, m/s.
RRTX_PLAN_SPEED = 0.5
#: :class:`~crowdplan.planners.rrtx.RRTXConfig` fields the ``"rrtx"`` factory sets unless
#: given: its closed-loop rules among people.
RRTX_CLOSED_LOOP: dict[str, Any] = {
    "space": "xyt",
    "v_max": RRTX_PLAN_SPEED,
    "prediction_fade": math.inf,
    "people_max_std": 0.5,
    "commit_margin": 1.0,
    "join_path": True,
    "join_turn_rate": 0.5,
    "retime_speeds": (1.0, 0.8),
    "cone_bias": 0.5,
    "cone_prune": 1.0,
    "recompute_fraction": 0.1,
    "horizon_slack": 1.5,
}


def make_rrtx_replanner(
    grid: OccupancyGrid, goal: NDArray, robot_radius: float, *, seed: int = 0, **options: Any
) -> RRTXReplanner:
    """The ``"rrtx"`` factory: :data:`RRTX_CLOSED_LOOP` updated by ``seed`` and ``options``.

    Raises
    ------
    InvalidArgument
        An option that is not an :class:`~crowdplan.planners.rrtx.RRTXConfig` field.
    """
    try:
        config = RRTXConfig(**{**RRTX_CLOSED_LOOP, "seed": seed, **options})
    except TypeError as exc:
        raise InvalidArgument(f"planner 'rrtx': {exc}") from None
    return RRTXReplanner(grid, goal, robot_radius, config)


REPLANNERS.register("rrtx", make_rrtx_replanner, replace=True)
