"""Probability that a person's disc overlaps the robot's disc.

A robot disc of radius ``r_r`` at ``x`` overlaps a person's disc of radius
``r_h`` iff the person's centre ``z`` lies within ``R = r_r + r_h`` of ``x``.
With ``z ~ N(mu, Sigma)`` the probability is the Gaussian mass of the disc
``B(x, R)``:

* **isotropic** ``Sigma = s^2 I`` (exact): ``P = F(R^2/s^2; 2, |x - mu|^2/s^2)``,
  the CDF of the non-central chi-square with 2 degrees of freedom
  (``scipy.special.chndtr``).
* **anisotropic** (a documented approximation): in the eigenframe of
  ``Sigma`` (standard deviations ``s1 >= s2``, offset ``c = mu - x``),
  ``P = int_{-R}^{R} N(u; c1, s1^2) [Phi((h(u) - c2)/s2) - Phi((-h(u) - c2)/s2)] du``
  with ``h(u) = sqrt(R^2 - u^2)``: exact in the minor axis, numerical along the
  major one. The substitution ``u = R sin(theta)`` removes the square-root
  endpoint singularity, and the ``theta`` range is clipped to where the major
  axis density is above ``8 s1`` from its mean (mass outside < 1e-15); the
  integral is then taken by ``QUADRATURE_NODES``-point Gauss-Legendre, and a
  disc more than 8 major standard deviations from the mean counts as 0. For
  standard deviations of 0.05 to 3 m (0.05 m is the covariance floor of
  :mod:`crowdplan.humans.prediction`) and ``R`` of 0.3 to 1 m its absolute
  error is below 1e-9 against the exact isotropic formula and below 1e-7
  against scipy's adaptive 2-D quadrature for axis ratios up to 60, and it
  agrees with Monte Carlo within 4 standard errors (``tests/test_humans_occupancy.py``).

Several people are combined as independent events:
``P(x) = 1 - prod_i (1 - P_i(x))``, computed as ``-expm1(sum log1p(-P_i))``. For
an empty crowd the combined probability is 0.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import chndtr, ndtr

from crowdplan.core import InvalidArgument
from crowdplan.humans.prediction import Prediction

__all__ = [
    "QUADRATURE_NODES",
    "combine_people",
    "disc_overlap_probability",
    "occupancy_probability",
]

#: Gauss-Legendre nodes of the anisotropic integral.
QUADRATURE_NODES: int = 48
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(QUADRATURE_NODES)

# Covariances whose eigenvalues differ by less than this (relative) use the
# exact isotropic formula.
ISOTROPIC_RTOL = 1e-9
# Half-width, in standard deviations, of the major-axis window integrated.
WINDOW_SIGMAS = 8.0

Method = Literal["auto", "isotropic", "quadrature"]


def _eig2(cov: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Eigenvalues (major, minor) and the major unit eigenvector of 2x2 SPD matrices."""
    a, b, d = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]
    half_trace = 0.5 * (a + d)
    radius = np.hypot(0.5 * (a - d), b)
    major, minor = half_trace + radius, half_trace - radius
    # The major eigenvector's angle is half that of (a - d, 2b); 0 when isotropic.
    angle = 0.5 * np.arctan2(2.0 * b, a - d)
    return major, minor, np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def _isotropic(d2: NDArray, var: NDArray, radius2: NDArray) -> NDArray:
    return chndtr(radius2 / var, 2.0, d2 / var)


def _quadrature(
    offset: NDArray, major: NDArray, minor: NDArray, axis: NDArray, radius: NDArray
) -> NDArray:
    """The anisotropic integral of the module notes, vectorised over the leading axes."""
    c1 = np.sum(offset * axis, axis=-1)
    c2 = offset[..., 1] * axis[..., 0] - offset[..., 0] * axis[..., 1]
    s1, s2 = np.sqrt(major), np.sqrt(minor)
    lo = np.clip((c1 - WINDOW_SIGMAS * s1) / radius, -1.0, 1.0)
    hi = np.clip((c1 + WINDOW_SIGMAS * s1) / radius, -1.0, 1.0)
    th_lo, th_hi = np.arcsin(lo)[..., None], np.arcsin(hi)[..., None]
    half = 0.5 * (th_hi - th_lo)
    theta = th_lo + half * (_NODES + 1.0)
    r = radius[..., None]
    u, h = r * np.sin(theta), r * np.cos(theta)
    z1 = (u - c1[..., None]) / s1[..., None]
    density = np.exp(-0.5 * z1 * z1) / (np.sqrt(2.0 * np.pi) * s1[..., None])
    band = ndtr((h - c2[..., None]) / s2[..., None]) - ndtr((-h - c2[..., None]) / s2[..., None])
    return np.sum(_WEIGHTS * density * band * h, axis=-1) * half[..., 0]


def disc_overlap_probability(
    means: ArrayLike,
    covariances: ArrayLike,
    points: ArrayLike,
    radius: ArrayLike,
    *,
    method: Method = "auto",
) -> NDArray[np.float64]:
    """Gaussian mass of the disc ``B(point, radius)`` for each broadcast element.

    Parameters
    ----------
    means : array_like, shape (..., 2)
        Means of the person's centre.
    covariances : array_like, shape (..., 2, 2)
        Covariances, symmetric positive definite.
    points : array_like, shape (..., 2)
        Robot positions.
    radius : array_like, shape (...)
        Sum of the robot's and the person's radii, > 0.
    method : {"auto", "isotropic", "quadrature"}
        ``"auto"`` uses the exact formula where the covariance is isotropic
        and the quadrature elsewhere; ``"isotropic"`` forces the exact formula
        with ``s^2 = trace / 2`` (exact only for isotropic input);
        ``"quadrature"`` forces the integral.

    Returns
    -------
    ndarray
        Probabilities in [0, 1], broadcast shape of the inputs' leading axes.

    Examples
    --------
    >>> p = disc_overlap_probability([0, 0], 0.25 * np.eye(2), [0, 0], 0.5)
    >>> round(float(p), 4)  # 1 - exp(-0.5 (0.5 / 0.5)^2)
    0.3935
    """
    mu = np.asarray(means, dtype=float)
    cov = np.asarray(covariances, dtype=float)
    x = np.asarray(points, dtype=float)
    if mu.shape[-1:] != (2,) or x.shape[-1:] != (2,) or cov.shape[-2:] != (2, 2):
        raise InvalidArgument("means and points need a last axis of 2, covariances of (2, 2)")
    offset = mu - x
    shape = np.broadcast_shapes(offset.shape[:-1], cov.shape[:-2], np.shape(radius))
    offset = np.broadcast_to(offset, (*shape, 2))
    cov = np.broadcast_to(cov, (*shape, 2, 2))
    r = np.broadcast_to(np.asarray(radius, dtype=float), shape)
    if not (np.isfinite(offset).all() and np.isfinite(cov).all()):
        raise InvalidArgument("means, covariances and points must be finite")
    if not (np.isfinite(r) & (r > 0)).all():
        raise InvalidArgument("radius must be finite and > 0")
    major, minor, axis = _eig2(cov)
    if not (minor > 0).all():
        raise InvalidArgument("covariances must be positive definite")
    d2 = np.sum(offset * offset, axis=-1)
    if method == "isotropic":
        return _isotropic(d2, 0.5 * (major + minor), r * r)
    if method not in ("auto", "quadrature"):
        raise InvalidArgument(f"unknown method {method!r}")
    iso = (major - minor <= ISOTROPIC_RTOL * major) & (method == "auto")
    result = np.zeros(shape)
    result[iso] = _isotropic(d2[iso], major[iso], r[iso] ** 2)
    # A disc farther than 8 major standard deviations holds < 1e-15: leave it at 0, which
    # skips the quadrature for most (point, person) pairs of a real crowd.
    near = np.sqrt(d2) - r < WINDOW_SIGMAS * np.sqrt(major)
    rest = ~iso & near
    result[rest] = _quadrature(offset[rest], major[rest], minor[rest], axis[rest], r[rest])
    return np.clip(result, 0.0, 1.0)


def combine_people(probabilities: ArrayLike, axis: int = -1) -> NDArray[np.float64]:
    """``1 - prod_i (1 - p_i)`` along ``axis`` (independent people).

    Examples
    --------
    >>> combine_people([0.5, 0.5]).item(), combine_people(np.zeros((3, 0))).tolist()
    (0.75, [0.0, 0.0, 0.0])
    """
    p = np.asarray(probabilities, dtype=float)
    if not (np.isfinite(p).all() and (p >= 0).all() and (p <= 1).all()):
        raise InvalidArgument("probabilities must lie in [0, 1]")
    with np.errstate(divide="ignore"):  # p = 1 gives log 0 = -inf, and then exactly 1
        log_free = np.sum(np.log1p(-p), axis=axis)
    # 0.0 - x rather than -x so that nobody around gives +0.0, not -0.0.
    return 0.0 - np.expm1(log_free)


def occupancy_probability(
    prediction: Prediction,
    points: ArrayLike,
    robot_radius: float,
    *,
    per_person: bool = False,
    method: Method = "auto",
) -> NDArray[np.float64]:
    """Probability that the robot at ``points`` overlaps someone, at every predicted time.

    Parameters
    ----------
    prediction : Prediction
        ``K`` times, ``N`` people.
    points : array_like, shape (M, 2) or (K, M, 2)
        Robot positions: the same ``M`` points at every time, or ``M`` points
        per time (for a timed path use shape (K, 1, 2) with the prediction made
        at the path's times).
    robot_radius : float
        Robot disc radius, m, >= 0. A person's radius comes from the prediction.
    per_person : bool
        Return the (K, M, N) per-person probabilities instead of combining.
    method : {"auto", "isotropic", "quadrature"}
        See :func:`disc_overlap_probability`.

    Returns
    -------
    ndarray, shape (K, M), or (K, M, N) with ``per_person``

    Examples
    --------
    >>> from crowdplan.humans import LinearHumanModel, Pedestrians
    >>> crowd = Pedestrians([1], [[0.0, 0.0]], [[1.2, 0.0]])
    >>> pred = LinearHumanModel().predict(crowd, steps=5)
    >>> occupancy_probability(pred, [[1.44, 0.0], [1.44, 2.0]], 0.35)[2].round(3).tolist()
    [1.0, 0.0]
    """
    x = np.asarray(points, dtype=float)
    k = prediction.times.size
    if x.ndim == 2 and x.shape[1] == 2:
        x = np.broadcast_to(x, (k, *x.shape))
    if x.ndim != 3 or x.shape[0] != k or x.shape[2] != 2:
        raise InvalidArgument(f"points must have shape (M, 2) or ({k}, M, 2), got {x.shape}")
    if not (np.isfinite(robot_radius) and robot_radius >= 0):
        raise InvalidArgument(f"robot_radius must be >= 0, got {robot_radius}")
    radius = robot_radius + prediction.radii  # (N,)
    p = disc_overlap_probability(
        prediction.means[:, None],  # (K, 1, N, 2)
        prediction.covariances[:, None],  # (K, 1, N, 2, 2)
        x[:, :, None],  # (K, M, 1, 2)
        radius,
        method=method,
    )
    p = np.broadcast_to(p, (k, x.shape[1], radius.size))
    return p if per_person else combine_people(p, axis=-1)
