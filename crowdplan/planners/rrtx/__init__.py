"""RRTX (Otte & Frazzoli, IJRR 2016): a goal-rooted tree repaired on the fly."""

from __future__ import annotations

from crowdplan.planners.rrtx.tree import (
    ROOT,
    RRTX,
    PathParts,
    RRTXConfig,
    RRTXPlanner,
    RRTXReplanner,
    TimedPath,
)

__all__ = ["ROOT", "RRTX", "PathParts", "RRTXConfig", "RRTXPlanner", "RRTXReplanner", "TimedPath"]
