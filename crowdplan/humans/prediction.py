"""Linear pedestrian prediction: Gaussian means and covariances over a horizon.

The wheelchair case study's model (*Control of Mobile Robots: case studies*)
works in each person's own frame: ``long`` along the walking direction, ``lat``
to its left::

    p_long(k+1) = p_long(k) + tau v_long(k),   v_long(k+1) = v_long(k)
    p_lat(k+1)  = p_lat(k)  + tau v_lat(k),    v_lat(k+1)  = v_lat(k) + tau sigma_lat w(k)

with ``v_long = 1.2 m/s`` and ``sigma_lat = 0.5 m/s^2``.  How this noise becomes a
covariance is the whole meaning of the number:

* ``noise="discrete"`` (default) is exactly the recursion, ``w(k)`` i.i.d.
  standard normal, ``tau`` the prediction step (0.4 s, the ETH/UCY step):
  ``var p_lat(k) = sigma_lat^2 tau^4 (k-1) k (2k-1) / 6``, so step 1 has no
  lateral spread and it grows like ``t^3``; times must be multiples of ``tau``;
* ``noise="continuous"`` is white-noise acceleration of intensity
  ``q = sigma_lat^2 tau``: ``var p_lat(t) = q t^3 / 3`` at any ``t``.

``sigma_speed`` optionally adds ``var p_long(t) = sigma_speed^2 t^2``; both
variances have a floor ``min_std^2`` ((0.05 m)^2).  The walking direction is
that of the given velocity; ``speed=1.2`` walks every moving person at the
source's speed, ``speed="observed"`` at ``|v|``; a person slower than
``speed_threshold`` (0.2 m/s) moves with its observed velocity and an isotropic
covariance.  Arrays are time-major (``means[k, i]`` is person ``i`` at
``times[k]``) and ``predict`` is vectorised over people and times.  The
covariances in closed form and each choice: ``docs/design/pedestrian-prediction.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import nonnegative, one_of, positive, validate
from crowdplan.humans.state import Pedestrians

__all__ = ["NOMINAL_SPEED", "ConstantVelocity", "LinearHumanModel", "NoiseForm", "Prediction"]

#: The source's constant longitudinal speed, m/s.
NOMINAL_SPEED: float = 1.2

NoiseForm = Literal["discrete", "continuous"]

# Relative slack when checking that a time is a whole number of steps.
_STEP_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class Prediction:
    """Gaussian predictions of ``N`` people at ``K`` times (world frame).

    Parameters
    ----------
    times : ndarray, shape (K,)
        Seconds after the observation.
    means : ndarray, shape (K, N, 2)
        Predicted disc centres.
    covariances : ndarray, shape (K, N, 2, 2)
        Symmetric positive-definite covariances of the centres, m^2.
    ids : ndarray of int, shape (N,)
    radii : ndarray, shape (N,)
        Disc radii of the people, m.
    """

    times: NDArray[np.float64]
    means: NDArray[np.float64]
    covariances: NDArray[np.float64]
    ids: NDArray[np.int64]
    radii: NDArray[np.float64]

    def __post_init__(self) -> None:
        k, n = np.shape(self.times)[0], np.shape(self.ids)[0]
        expected = {
            "times": (k,),
            "means": (k, n, 2),
            "covariances": (k, n, 2, 2),
            "radii": (n,),
        }
        for name, shape in expected.items():
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise InvalidArgument(f"{name} must have shape {shape}, got {value.shape}")
            if not np.isfinite(value).all():
                raise InvalidArgument(f"{name} has non-finite values")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        ids = np.array(self.ids, dtype=np.int64)
        ids.setflags(write=False)
        object.__setattr__(self, "ids", ids)


def _resolve_times(steps: int | None, times: ArrayLike | None, tau: float) -> NDArray:
    """Times ``tau * (1..steps)`` or the given times, checked."""
    if (steps is None) == (times is None):
        raise InvalidArgument("give exactly one of steps and times")
    if steps is not None:
        if int(steps) != steps or steps < 0:
            raise InvalidArgument(f"steps must be a whole number >= 0, got {steps}")
        return tau * np.arange(1, int(steps) + 1, dtype=float)
    resolved = np.array(times, dtype=float).reshape(-1)
    if not (np.isfinite(resolved).all() and (resolved >= 0).all()):
        raise InvalidArgument(f"times must be finite and >= 0, got {resolved[:10].tolist()}")
    return resolved


def _world_covariances(var_long: NDArray, var_lat: NDArray, heading: NDArray) -> NDArray:
    """``R diag(var_long, var_lat) R^T`` with ``R = [e n]``; variances (K, N), headings (N, 2)."""
    normal = np.stack([-heading[:, 1], heading[:, 0]], axis=-1)
    along = heading[:, :, None] * heading[:, None, :]
    across = normal[:, :, None] * normal[:, None, :]
    return var_long[..., None, None] * along + var_lat[..., None, None] * across


@dataclass(frozen=True)
class LinearHumanModel:
    """The source's linear model: constant speed, random-walk lateral velocity.

    See the module notes for the exact noise convention.

    Parameters
    ----------
    speed : float or "observed"
        Longitudinal speed, m/s: the source's nominal 1.2, or each person's
        observed speed.
    sigma_lat : float
        Lateral acceleration noise, m/s^2 (source: 0.5).
    tau : float
        Step of the recursion, s (0.4 s, the ETH/UCY step). Sets the discrete
        noise and the CWNA intensity ``q = sigma_lat^2 tau``.
    noise : {"discrete", "continuous"}
        Exactly the source's recursion, or its CWNA form.
    sigma_speed : float
        Standard deviation of the longitudinal speed error, m/s (source: 0).
    speed_threshold : float
        Below this observed speed, m/s, a person gets the isotropic model.
    min_std : float
        Floor on both standard deviations, m.

    Examples
    --------
    >>> crowd = Pedestrians([1], [[0.0, 0.0]], [[0.0, 1.0]])
    >>> pred = LinearHumanModel().predict(crowd, steps=3)
    >>> pred.means[:, 0].round(2).tolist()
    [[0.0, 0.48], [0.0, 0.96], [0.0, 1.44]]
    >>> # Walking along +y, so the lateral spread is in x: 0.25 * 0.4**4 * 5 + 0.05**2
    >>> pred.covariances[2, 0].round(4).tolist()
    [[0.0345, 0.0], [0.0, 0.0025]]
    """

    speed: float | Literal["observed"] = NOMINAL_SPEED
    sigma_lat: float = nonnegative(0.5)
    tau: float = positive(0.4)
    noise: NoiseForm = one_of(NoiseForm, default="discrete")
    sigma_speed: float = nonnegative(0.0)
    speed_threshold: float = nonnegative(0.2)
    min_std: float = nonnegative(0.05)

    def __post_init__(self) -> None:
        if self.speed != "observed" and not (np.isfinite(self.speed) and self.speed >= 0):
            raise InvalidArgument(f"speed must be >= 0 or 'observed', got {self.speed!r}")
        validate(self)

    @property
    def noise_intensity(self) -> float:
        """CWNA intensity ``q = sigma_lat^2 tau``, m^2/s^3."""
        return self.sigma_lat**2 * self.tau

    def lateral_variance(self, times: ArrayLike) -> NDArray[np.float64]:
        """Lateral position variance from the noise alone (no floor), m^2.

        Examples
        --------
        >>> LinearHumanModel().lateral_variance([0.4, 0.8, 1.2]).round(4).tolist()
        [0.0, 0.0064, 0.032]
        """
        t = np.asarray(times, dtype=float)
        if self.noise == "continuous":
            return self.noise_intensity * t**3 / 3.0
        k = np.rint(t / self.tau)
        if not np.allclose(k * self.tau, t, rtol=_STEP_TOLERANCE, atol=_STEP_TOLERANCE):
            raise InvalidArgument(
                f"with noise='discrete' times must be multiples of tau={self.tau}; "
                "use noise='continuous' for other times"
            )
        return self.sigma_lat**2 * self.tau**4 * (k - 1) * k * (2 * k - 1) / 6.0

    def predict(
        self, people: Pedestrians, steps: int | None = None, *, times: ArrayLike | None = None
    ) -> Prediction:
        """Means and covariances of everyone at ``times`` (or ``tau * (1..steps)``).

        Parameters
        ----------
        people : Pedestrians
            The state at time 0. Empty crowds give ``N = 0`` predictions.
        steps : int, optional
            Predict at ``tau, 2 tau, ..., steps tau``.
        times : array_like, shape (K,), optional
            Seconds after the observation, >= 0 (multiples of ``tau`` in
            discrete mode).

        Returns
        -------
        Prediction
        """
        t = _resolve_times(steps, times, self.tau)
        speeds = people.speeds
        moving = speeds >= max(self.speed_threshold, np.finfo(float).tiny)
        # Standing people get an arbitrary unit heading: their covariance is isotropic.
        heading = np.tile([1.0, 0.0], (len(people), 1))
        heading[moving] = people.velocities[moving] / speeds[moving, None]
        walk = speeds if self.speed == "observed" else np.full_like(speeds, self.speed)
        velocity = np.where(moving[:, None], walk[:, None] * heading, people.velocities)
        means = people.positions[None] + t[:, None, None] * velocity[None]

        var_lat = np.broadcast_to(self.lateral_variance(t)[:, None], (t.size, len(people)))
        var_long = np.broadcast_to((self.sigma_speed * t)[:, None] ** 2, var_lat.shape)
        iso = var_lat + var_long  # standing people: no preferred axis
        floor = self.min_std**2
        var_long = np.where(moving, var_long, iso) + floor
        var_lat = np.where(moving, var_lat, iso) + floor
        covariances = _world_covariances(var_long, var_lat, heading)
        return Prediction(t, means, covariances, people.ids, people.radii)


@dataclass(frozen=True)
class ConstantVelocity:
    """Plain constant velocity: ``mean(t) = p + t v``, no model of uncertainty.

    The covariance is the floor ``min_std^2 I`` at every time, so this is a
    point predictor; its calibration numbers only show what ignoring
    uncertainty costs. With velocities from the last displacement, the means
    are exactly the CVM baseline ``obs[-1] + k (obs[-1] - obs[-2])``.

    Examples
    --------
    >>> crowd = Pedestrians([1], [[1.0, 0.0]], [[0.5, 0.5]])
    >>> ConstantVelocity().predict(crowd, steps=2).means[:, 0].tolist()
    [[1.2, 0.2], [1.4, 0.4]]
    """

    tau: float = positive(0.4)
    min_std: float = positive(0.05)

    def __post_init__(self) -> None:
        validate(self)

    def predict(
        self, people: Pedestrians, steps: int | None = None, *, times: ArrayLike | None = None
    ) -> Prediction:
        """Means and covariances at ``times`` (or ``tau * (1..steps)``)."""
        t = _resolve_times(steps, times, self.tau)
        means = people.positions[None] + t[:, None, None] * people.velocities[None]
        covariances = np.broadcast_to(self.min_std**2 * np.eye(2), (t.size, len(people), 2, 2))
        return Prediction(t, means, covariances, people.ids, people.radii)
