"""The robot's geometry, one definition for the simulator, the planners and the tracker.

Three radii describe the wheelchair around its axle centre, and each part of
crowdplan reads the one it needs from the same :class:`RobotGeometry`:

* ``body_radius``: the disc that bounds the chair. The simulator counts a
  contact when it touches a wall or a person; the MPC keeps the body disc off
  the obstacles with its body planes.
* ``planning_radius``: the disc the planners inflate the map by, at least the
  body's; its excess over the body (``planning_margin``) leaves a path room for
  tracking errors. It is stored as a radius, not as the margin, so that the
  planners get exactly the number given (``0.4 + 0.2`` is not ``0.6``).
* ``p_margin``: how far the MPC keeps point P (``epsilon`` ahead of the axle)
  from every obstacle's half-plane.

A footprint polygon, when given, replaces the body disc in the simulator's
collision test (the disc must contain it).

A one-shot plan with no closed loop behind it (``crowdplan plan``, open-loop
campaigns) inflates by :data:`ONE_SHOT_PLANNING_RADIUS` instead: the body plus
5 cm, as no tracker's error has to fit in the margin.

Examples
--------
>>> geometry = RobotGeometry()
>>> geometry.body_radius, geometry.planning_radius, geometry.p_margin
(0.4, 0.6, 0.4)
>>> round(RobotGeometry(body_radius=0.3, planning_radius=0.45).planning_margin, 12)
0.15
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import nonnegative, positive, validate

__all__ = ["ONE_SHOT_PLANNING_RADIUS", "RobotGeometry"]

#: The planning radius of a one-shot plan (the CLI's ``plan``, open-loop campaigns), m.
ONE_SHOT_PLANNING_RADIUS = 0.45


@dataclass(frozen=True)
class RobotGeometry:
    """Body, planning and point-P radii of the robot, metres (see the module notes).

    Parameters
    ----------
    body_radius : float
        Radius of the disc that bounds the robot, > 0.
    planning_radius : float
        Radius the planners inflate the map by, >= ``body_radius``.
    p_margin : float
        Margin of point P from obstacle half-planes in the MPC, >= 0.
    footprint : array_like or None
        Polygon (M, 2) in the robot frame for the simulator's collision test.
    """

    body_radius: float = positive(0.4, unit="m")
    planning_radius: float = positive(0.6, unit="m")
    p_margin: float = nonnegative(0.4, unit="m")
    footprint: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        validate(self)
        if self.footprint is not None:
            fp = np.array(self.footprint, dtype=np.float64)
            if fp.ndim != 2 or fp.shape[1] != 2 or len(fp) < 3:
                raise InvalidArgument(f"footprint must be (M >= 3, 2) vertices, got {fp.shape}")
            fp.setflags(write=False)
            object.__setattr__(self, "footprint", fp)
        if self.planning_radius < self.body_radius:
            raise InvalidArgument(
                f"RobotGeometry.planning_radius ({self.planning_radius!r} m) must be at least "
                f"the body_radius ({self.body_radius!r} m)"
            )

    @property
    def planning_margin(self) -> float:
        """What planning adds to the body: ``planning_radius - body_radius``, m."""
        return self.planning_radius - self.body_radius
