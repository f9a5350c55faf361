"""Predicted occupancy in (x, y, t): the chance that the robot meets someone there, then.

People observed at time ``t0`` are predicted with the source's linear model
(:mod:`crowdplan.humans.prediction`); the probability that the robot's disc
at ``(x, y)`` overlaps person ``i``'s disc at time ``t`` is the Gaussian mass
of the disc of radius ``r_robot + r_i`` around ``(x, y)``
(:func:`crowdplan.humans.occupancy.disc_overlap_probability`), and people
combine as independent events, ``1 - prod_i (1 - p_i)``.

Queries may be at any times: the default model uses the continuous
(CWNA) form of the lateral noise, which is defined at every time and matches
the source's discrete recursion in its growth (see the model's docstring).
Times before ``t0`` are an error; times beyond ``horizon`` are clamped to it
(predictions that far are flat and near zero, so the planner must not lean on
them; the clamp keeps that explicit).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.humans.occupancy import combine_people, disc_overlap_probability
from crowdplan.humans.prediction import LinearHumanModel
from crowdplan.humans.state import Pedestrians
from crowdplan.maps.grid import OccupancyGrid

__all__ = ["PredictedOccupancy"]


def _default_model() -> LinearHumanModel:
    return LinearHumanModel(speed="observed", noise="continuous")


@dataclass(frozen=True, eq=False)
class PredictedOccupancy:
    """Occupancy probability of the robot's disc in (x, y, t).

    Parameters
    ----------
    people : Pedestrians
        The crowd as observed at ``t0``.
    robot_radius : float
        Radius of the robot's disc, m.
    model : LinearHumanModel
        The prediction model (observed speed, continuous noise by default).
    t0 : float
        Observation time, s, on the planner's clock.
    horizon : float
        Longest look-ahead, s; later queries use the prediction at ``t0 + horizon``.

    Examples
    --------
    >>> from crowdplan.humans import Pedestrians
    >>> crowd = Pedestrians([7], [[0.0, 0.0]], [[1.0, 0.0]])
    >>> occ = PredictedOccupancy(crowd, robot_radius=0.4, t0=10.0)
    >>> p = occ.at([[2.0, 0.0], [2.0, 0.0], [2.0, 5.0]], [12.0, 10.0, 12.0])
    >>> bool(p[0] > 0.5), bool(p[1] < 1e-6), bool(p[2] < 1e-6)
    (True, True, True)
    """

    people: Pedestrians
    robot_radius: float
    model: LinearHumanModel = field(default_factory=_default_model)
    t0: float = 0.0
    horizon: float = 5.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.robot_radius) and self.robot_radius >= 0):
            raise InvalidArgument(f"robot_radius must be >= 0, got {self.robot_radius!r}")
        if not (np.isfinite(self.horizon) and self.horizon > 0):
            raise InvalidArgument(f"horizon must be > 0 s, got {self.horizon!r}")
        if not np.isfinite(self.t0):
            raise InvalidArgument(f"t0 must be finite, got {self.t0!r}")

    def _relative(self, times: ArrayLike) -> NDArray[np.float64]:
        t = np.asarray(times, dtype=np.float64).reshape(-1) - self.t0
        if not np.all(np.isfinite(t)):
            raise InvalidArgument("query times must be finite")
        if np.any(t < -1e-9):
            raise InvalidArgument(
                f"query time {float(t.min() + self.t0):g} s is before the observation {self.t0:g} s"
            )
        return np.clip(t, 0.0, self.horizon)

    def at(self, points: ArrayLike, times: ArrayLike) -> NDArray[np.float64]:
        """Probability at each ``(points[m], times[m])``: points (M, 2), times (M,)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        t = self._relative(times)
        if t.shape[0] != pts.shape[0]:
            raise InvalidArgument(f"{len(pts)} points but {len(t)} times")
        if len(self.people) == 0 or len(pts) == 0:
            return np.zeros(len(pts))
        unique, index = np.unique(t, return_inverse=True)
        pred = self.model.predict(self.people, times=unique)
        radius = self.robot_radius + pred.radii  # (N,)
        p = disc_overlap_probability(
            pred.means[index], pred.covariances[index], pts[:, None, :], radius
        )  # (M, N)
        return combine_people(p, axis=-1)

    def layer(self, grid: OccupancyGrid, time: float) -> NDArray[np.float64]:
        """The probability at every cell centre of ``grid`` at one time (H, W)."""
        iy, ix = np.mgrid[0 : grid.height, 0 : grid.width]
        centres = grid.cell_to_world(np.column_stack([ix.ravel(), iy.ravel()]))
        values = self.at(centres, np.full(len(centres), float(time)))
        return values.reshape(grid.shape)
