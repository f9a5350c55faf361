"""RRTX (Otte & Frazzoli, IJRR 2016): a goal-rooted tree repaired on the fly, (x, y) or (x, y, t).

:class:`RRTXReplanner` replans in space-time among predicted people at a fixed rate and
returns a :class:`TimedPath`; :class:`RRTXPlanner` is the one-shot planner registered as
``"rrtx"``; :class:`RRTX` is the tree itself, over a :class:`PlaneSpace` or a
:class:`SpaceTimeSpace`. :class:`RRTXConfig` holds every setting. One module per role: the
settings (``config``), the node index (``index``), the edge table (``graph``), the spaces
(``spaces``), the lazy search (``lazy``), the tree and its repair (``tree``, ``repair``),
the timed path (``path``), the replanner's policy (``replanner``) and the one-shot planner
(``planner``). The people cost the spaces integrate lives with the other costs, in
:mod:`crowdplan.costmaps.people_cost`; a frame of the tree among people is drawn by
:mod:`crowdplan.sim.rrtx_frame`. Design notes and measurements: ``docs/design/rrtx.md``.

Examples
--------
>>> from crowdplan.planners import make_planner
>>> type(make_planner("rrtx", delta=0.6, space="xyt")).__name__
'RRTXPlanner'
"""

from __future__ import annotations

from crowdplan.planners.rrtx.config import RRTXConfig
from crowdplan.planners.rrtx.graph import ROOT, EdgeTable
from crowdplan.planners.rrtx.index import GridIndex
from crowdplan.planners.rrtx.path import PathParts, TimedPath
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
    "PlaneSpace",
    "RRTXConfig",
    "RRTXPlanner",
    "RRTXReplanner",
    "SpaceTimeSpace",
    "TimedPath",
]
