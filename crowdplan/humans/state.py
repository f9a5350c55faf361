"""The vectorised state of a crowd: one row per tracked person.

Arrays are numpy throughout and never shared with the caller: the
constructor copies them and makes the copies read-only, so a
:class:`Pedestrians` can be handed to a planner and a predictor at once.

An empty crowd (``N = 0``) is valid: every array then has a leading
dimension of zero, predictions have ``N = 0`` columns and the combined
occupancy probability of an empty crowd is 0 everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument

__all__ = ["DEFAULT_RADIUS", "Pedestrians", "VelocityEstimator", "estimate_velocities"]

#: Radius of a person's disc in metres (shoulder half-width plus a margin; CrowdNav's
#: human radius).
DEFAULT_RADIUS: float = 0.3

VelocityEstimator = Literal["last", "lsq"]


def _readonly(array: NDArray) -> NDArray:
    array.setflags(write=False)
    return array


def _as_float_array(name: str, value: ArrayLike, shape_tail: tuple[int, ...]) -> NDArray:
    array = np.array(value, dtype=float, copy=True)
    if array.ndim != 1 + len(shape_tail) or array.shape[1:] != shape_tail:
        want = "(N" + "".join(f", {d}" for d in shape_tail) + ")"
        raise InvalidArgument(f"{name} must have shape {want}, got {array.shape}")
    bad = ~np.isfinite(array).all(axis=tuple(range(1, array.ndim)))
    if bad.any():
        rows = np.flatnonzero(bad)
        raise InvalidArgument(
            f"{name} has non-finite values (NaN or inf) in rows {rows[:10].tolist()}"
            + (" ..." if rows.size > 10 else "")
        )
    return array


@dataclass(frozen=True, eq=False)
class Pedestrians:
    """Positions, velocities and disc radii of ``N`` people, in the world frame.

    Parameters
    ----------
    ids : array_like of int, shape (N,)
        Track identifiers, unique.
    positions : array_like of float, shape (N, 2)
        Disc centres in metres.
    velocities : array_like of float, shape (N, 2)
        Velocities in m/s (from a tracker, or see :func:`estimate_velocities`).
    radii : array_like of float, shape (N,), or float
        Disc radii in metres, > 0; a scalar is broadcast to every person.

    Raises
    ------
    InvalidArgument
        On a wrong shape, a NaN or infinite value (the message names the rows),
        duplicate ids or a radius <= 0.

    Notes
    -----
    ``N = 0`` is allowed and means "nobody is around"; see the module notes.

    Examples
    --------
    >>> crowd = Pedestrians(ids=[7, 9], positions=[[0, 0], [2, 1]],
    ...                     velocities=[[1.2, 0], [0, -0.5]])
    >>> len(crowd), crowd.speeds.round(2).tolist()
    (2, [1.2, 0.5])
    >>> len(Pedestrians.empty())
    0
    """

    ids: NDArray[np.int64]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    radii: NDArray[np.float64] | float = DEFAULT_RADIUS

    def __post_init__(self) -> None:
        positions = _as_float_array("positions", self.positions, (2,))
        velocities = _as_float_array("velocities", self.velocities, (2,))
        n = positions.shape[0]
        ids = np.array(self.ids, copy=True)
        if ids.shape != (n,) or (n and not np.issubdtype(ids.dtype, np.integer)):
            raise InvalidArgument(f"ids must be {n} integers, got shape {ids.shape} {ids.dtype}")
        if np.unique(ids).size != n:
            raise InvalidArgument("ids must be unique")
        if velocities.shape[0] != n:
            raise InvalidArgument(f"velocities has {velocities.shape[0]} rows, positions has {n}")
        radii = np.array(np.broadcast_to(np.asarray(self.radii, dtype=float), (n,)), copy=True)
        if not (np.isfinite(radii) & (radii > 0)).all():
            raise InvalidArgument(f"radii must be finite and > 0, got {radii[:10].tolist()}")
        object.__setattr__(self, "ids", _readonly(ids.astype(np.int64)))
        object.__setattr__(self, "positions", _readonly(positions))
        object.__setattr__(self, "velocities", _readonly(velocities))
        object.__setattr__(self, "radii", _readonly(radii))

    def __len__(self) -> int:
        return int(self.positions.shape[0])

    @property
    def speeds(self) -> NDArray[np.float64]:
        """Speed of each person, m/s, shape (N,)."""
        return np.hypot(self.velocities[:, 0], self.velocities[:, 1])

    @classmethod
    def empty(cls) -> Pedestrians:
        """A crowd of nobody (``N = 0``)."""
        return cls(np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2)))

    @classmethod
    def from_tracks(
        cls,
        tracks: ArrayLike,
        dt: float,
        *,
        ids: ArrayLike | None = None,
        radii: ArrayLike | float = DEFAULT_RADIUS,
        estimator: VelocityEstimator = "last",
    ) -> Pedestrians:
        """The state at the last observed step of time-major tracks.

        Parameters
        ----------
        tracks : array_like, shape (T, N, 2)
            Observed positions, oldest first, ``T >= 2``, spaced ``dt`` apart.
        dt : float
            Observation period in seconds.
        ids : array_like of int, shape (N,), optional
            Defaults to ``0 .. N-1``.
        radii : array_like or float
            As in the constructor.
        estimator : {"last", "lsq"}
            How the velocity is estimated, see :func:`estimate_velocities`.

        Examples
        --------
        >>> tracks = [[[0.0, 0.0]], [[0.4, 0.0]], [[0.8, 0.1]]]
        >>> Pedestrians.from_tracks(tracks, dt=0.4).velocities.round(2).tolist()
        [[1.0, 0.25]]
        """
        tracks = np.asarray(tracks, dtype=float)
        velocities = estimate_velocities(tracks, dt, estimator)
        n = tracks.shape[1]
        ids = np.arange(n) if ids is None else ids
        return cls(ids, tracks[-1], velocities, radii)


def estimate_velocities(
    tracks: ArrayLike, dt: float, estimator: VelocityEstimator = "last"
) -> NDArray[np.float64]:
    """Velocities at the last step of time-major tracks.

    Parameters
    ----------
    tracks : array_like, shape (T, N, 2)
        Positions, oldest first, ``T >= 2``.
    dt : float
        Period between rows, seconds, > 0.
    estimator : {"last", "lsq"}
        ``"last"``: the last displacement over ``dt``, as the constant-velocity
        model (Schöller et al. 2020) uses; it follows turns with no lag and is
        crowdplan's default. ``"lsq"``: the slope of a least-squares straight
        line in time over all ``T`` rows; smoother, but it lags on turns.

    Returns
    -------
    ndarray, shape (N, 2)

    Examples
    --------
    >>> tracks = np.array([[[0.0, 0.0]], [[1.0, 0.0]], [[1.0, 1.0]]])
    >>> estimate_velocities(tracks, 1.0).tolist(), estimate_velocities(tracks, 1.0, "lsq").tolist()
    ([[0.0, 1.0]], [[0.5, 0.5]])
    """
    tracks = np.asarray(tracks, dtype=float)
    if tracks.ndim != 3 or tracks.shape[2] != 2 or tracks.shape[0] < 2:
        raise InvalidArgument(f"tracks must have shape (T >= 2, N, 2), got {tracks.shape}")
    if not np.isfinite(tracks).all():
        raise InvalidArgument("tracks have non-finite values (NaN or inf)")
    if not (np.isfinite(dt) and dt > 0):
        raise InvalidArgument(f"dt must be > 0, got {dt}")
    if estimator == "last":
        return (tracks[-1] - tracks[-2]) / dt
    if estimator == "lsq":
        t = np.arange(tracks.shape[0]) * dt
        centred = t - t.mean()
        # Slope of the least-squares line: sum(tc * x) / sum(tc^2), per person and axis.
        return np.einsum("t,tnd->nd", centred, tracks) / np.dot(centred, centred)
    raise InvalidArgument(f"estimator must be 'last' or 'lsq', got {estimator!r}")
