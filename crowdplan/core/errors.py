"""The error hierarchy shared by every crowdplan module.

Every error a user can cause is a :class:`CrowdplanError` with an ``exit_code``
that the CLI returns unchanged, so scripts can tell one failure from another.
Planning errors carry the names (and numeric codes) of Nav2's
``ComputePathToPose`` action, so a Nav2 user recognises them.

Exit codes
----------
====  ==========================  ==============================================
code  exception                   meaning
====  ==========================  ==============================================
0                                 success
2                                 command-line usage error (argparse)
10    MapNotFound                 map file or bundled map name does not exist
11    InvalidMapField             YAML field missing, mistyped or out of range
12    InvalidMapImage             map image missing or not a readable image
13    MalformedMap                YAML or ``.map``/``.scen`` syntax is broken
14    InvalidArgument             a value given to a command or function is wrong
15    OutputError                 an output file cannot be written
16    DatasetFormatError          a pedestrian dataset line is malformed
                                  (``crowdplan.humans.datasets``)
17    ExperimentError             an experiment file is invalid
                                  (``crowdplan.bench.experiment``)
200   PlanningError               planning failed for another reason
201   InvalidPlanner              no planner registered under that name
203   StartOutsideMapBounds       start lies outside the map
204   GoalOutsideMapBounds        goal lies outside the map
205   StartOccupied               start is in an (inflated) obstacle or unknown
206   GoalOccupied                goal is in an (inflated) obstacle or unknown
207   PlannerTimedOut             the budget ran out before a path was found
208   NoValidPathFound            start and goal are not connected
====  ==========================  ==============================================
"""

from __future__ import annotations

__all__ = [
    "CrowdplanError",
    "GoalOccupied",
    "GoalOutsideMapBounds",
    "InvalidArgument",
    "InvalidMapField",
    "InvalidMapImage",
    "InvalidPlanner",
    "MalformedMap",
    "MapError",
    "MapNotFound",
    "NoValidPathFound",
    "OutputError",
    "PlannerTimedOut",
    "PlanningError",
    "StartOccupied",
    "StartOutsideMapBounds",
    "shown",
]


class CrowdplanError(Exception):
    """Base of every error caused by input a user can fix."""

    exit_code: int = 1


class InvalidArgument(CrowdplanError, ValueError):
    """A value passed to a function or command is out of its domain."""

    exit_code = 14


class OutputError(CrowdplanError):
    """An output file could not be written (nothing was left half-written)."""

    exit_code = 15


class MapError(CrowdplanError):
    """Base of the errors raised while reading a map."""

    exit_code = 13


class MapNotFound(MapError, FileNotFoundError):
    """The map file, or the bundled map name, does not exist."""

    exit_code = 10


class InvalidMapField(MapError, ValueError):
    """A YAML field is missing, has the wrong type or is out of range."""

    exit_code = 11


class InvalidMapImage(MapError):
    """The image a map refers to is missing or is not a readable image."""

    exit_code = 12


class MalformedMap(MapError, ValueError):
    """The map or scenario file is not syntactically valid."""

    exit_code = 13


class PlanningError(CrowdplanError):
    """Base of the errors raised by planners (Nav2's ``UNKNOWN`` = 200)."""

    exit_code = 200


class InvalidPlanner(PlanningError, KeyError):
    """No planner is registered under the requested name."""

    exit_code = 201

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class StartOutsideMapBounds(PlanningError):
    """The start position is outside the map."""

    exit_code = 203


class GoalOutsideMapBounds(PlanningError):
    """The goal position is outside the map."""

    exit_code = 204


class StartOccupied(PlanningError):
    """The start position is in collision (occupied, inflated or unknown)."""

    exit_code = 205


class GoalOccupied(PlanningError):
    """The goal position is in collision (occupied, inflated or unknown)."""

    exit_code = 206


class PlannerTimedOut(PlanningError):
    """The planner's budget ran out before it found a path."""

    exit_code = 207


class NoValidPathFound(PlanningError):
    """Start and goal are not connected in the free space."""

    exit_code = 208


def shown(value: object) -> str:
    """``repr`` of a value as its user wrote it, for messages: numpy arrays and scalars as
    plain lists and numbers (``[nan, 1.5]``, not ``array([nan, 1.5])`` or
    ``np.float64(nan)``).

    Examples
    --------
    >>> class Scalar:  # anything with numpy's ``tolist``
    ...     def tolist(self):
    ...         return 1.5
    >>> shown((Scalar(), "a")), shown([1, 2])
    ("(1.5, 'a')", '[1, 2]')
    """
    return repr(_plain(value))


def _plain(value: object) -> object:
    tolist = getattr(value, "tolist", None)
    if callable(tolist):
        return tolist()
    if isinstance(value, list | tuple):
        return type(value)(_plain(v) for v in value)
    return value


# Users meet these as ``crowdplan.core.X`` (tracebacks, docs): say so.
for _name in __all__:
    globals()[_name].__module__ = "crowdplan.core"
del _name
