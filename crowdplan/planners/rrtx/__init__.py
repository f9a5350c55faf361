"""RRTX (Otte & Frazzoli, IJRR 2016): a goal-rooted tree repaired on the fly."""

from __future__ import annotations

from crowdplan.planners.rrtx.config import RRTXConfig
from crowdplan.planners.rrtx.graph import ROOT, EdgeTable
from crowdplan.planners.rrtx.index import GridIndex
from crowdplan.planners.rrtx.path import PathParts, TimedPath
from crowdplan.planners.rrtx.people import PeopleCost
from crowdplan.planners.rrtx.planner import RRTXPlanner
from crowdplan.planners.rrtx.replanner import RRTXReplanner
from crowdplan.planners.rrtx.spaces import PlaneSpace, SpaceTimeSpace
from crowdplan.planners.rrtx.tree import RRTX

__all__ = [
    "ROOT",
    "RRTX",
    "EdgeTable",
    "GridIndex",
    "PathParts",
    "PeopleCost",
    "PlaneSpace",
    "RRTXConfig",
    "RRTXPlanner",
    "RRTXReplanner",
    "SpaceTimeSpace",
    "TimedPath",
]
