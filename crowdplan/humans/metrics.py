"""Prediction metrics: ADE, FDE, ellipse calibration and negative log-likelihood.

All arrays are time-major, ``(K, N, ...)``, as in
:class:`~crowdplan.humans.Prediction`. ADE and FDE follow Social-GAN: the
mean over every trajectory and step of the Euclidean error, and the mean over
trajectories of the error at the last step.

Calibration counts the true positions inside the predicted ``n``-sigma
ellipse, ``(z - mu)^T Sigma^-1 (z - mu) <= n^2``. For a 2-D Gaussian that
happens with probability ``1 - exp(-n^2 / 2)``: 0.393 for 1 sigma and 0.865
for 2 sigma (not the 1-D 0.683 / 0.954), the values a calibrated predictor
reaches.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument

__all__ = [
    "EXPECTED_INSIDE_1SIGMA",
    "EXPECTED_INSIDE_2SIGMA",
    "Calibration",
    "ade",
    "calibration",
    "displacement_errors",
    "fde",
    "gaussian_nll",
    "mahalanobis_squared",
]

EXPECTED_INSIDE_1SIGMA: float = float(-np.expm1(-0.5))
EXPECTED_INSIDE_2SIGMA: float = float(-np.expm1(-2.0))


def _pair(predicted: ArrayLike, truth: ArrayLike) -> tuple[NDArray, NDArray]:
    p, t = np.asarray(predicted, dtype=float), np.asarray(truth, dtype=float)
    if p.shape != t.shape or p.ndim != 3 or p.shape[-1] != 2:
        raise InvalidArgument(
            f"predicted and truth must both have shape (K, N, 2), got {p.shape}, {t.shape}"
        )
    if p.shape[1] == 0:
        raise InvalidArgument("no trajectories to score (N = 0)")
    if not (np.isfinite(p).all() and np.isfinite(t).all()):
        raise InvalidArgument("predicted and truth must be finite")
    return p, t


def displacement_errors(predicted: ArrayLike, truth: ArrayLike) -> NDArray[np.float64]:
    """Euclidean error of every step and trajectory, shape (K, N)."""
    p, t = _pair(predicted, truth)
    return np.hypot(p[..., 0] - t[..., 0], p[..., 1] - t[..., 1])


def ade(predicted: ArrayLike, truth: ArrayLike) -> float:
    """Average displacement error, m.

    Examples
    --------
    >>> ade([[[0, 0]], [[0, 0]]], [[[3, 4]], [[0, 1]]])
    3.0
    """
    return float(displacement_errors(predicted, truth).mean())


def fde(predicted: ArrayLike, truth: ArrayLike) -> float:
    """Final displacement error (last step), m.

    Examples
    --------
    >>> fde([[[0, 0]], [[0, 0]]], [[[3, 4]], [[0, 1]]])
    1.0
    """
    return float(displacement_errors(predicted, truth)[-1].mean())


def mahalanobis_squared(
    means: ArrayLike, covariances: ArrayLike, truth: ArrayLike
) -> NDArray[np.float64]:
    """``(z - mu)^T Sigma^-1 (z - mu)``, shape (K, N)."""
    mu, z = _pair(means, truth)
    cov = np.asarray(covariances, dtype=float)
    if cov.shape != (*mu.shape, 2):
        raise InvalidArgument(f"covariances must have shape {(*mu.shape, 2)}, got {cov.shape}")
    a, b, d = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]
    det = a * d - b * b
    if not ((det > 0) & (a > 0)).all():
        raise InvalidArgument("covariances must be positive definite")
    ex, ey = z[..., 0] - mu[..., 0], z[..., 1] - mu[..., 1]
    # Closed-form 2x2 inverse: cheaper and exact enough versus np.linalg.solve.
    return (d * ex * ex - 2.0 * b * ex * ey + a * ey * ey) / det


def gaussian_nll(means: ArrayLike, covariances: ArrayLike, truth: ArrayLike) -> NDArray:
    """Negative log-likelihood of the truth under each Gaussian, nats, shape (K, N).

    Examples
    --------
    >>> float(gaussian_nll([[[0, 0]]], [[np.eye(2)]], [[[0, 0]]])[0, 0].round(4))  # log(2 pi)
    1.8379
    """
    m2 = mahalanobis_squared(means, covariances, truth)
    cov = np.asarray(covariances, dtype=float)
    det = cov[..., 0, 0] * cov[..., 1, 1] - cov[..., 0, 1] * cov[..., 1, 0]
    return 0.5 * (m2 + np.log(det)) + np.log(2.0 * np.pi)


@dataclass(frozen=True)
class Calibration:
    """Per-step calibration of Gaussian predictions.

    Attributes
    ----------
    inside_1sigma, inside_2sigma : tuple of float, length K
        Fraction of true positions inside the 1- and 2-sigma ellipses.
    nll : tuple of float, length K
        Mean negative log-likelihood per step, nats.
    expected_1sigma, expected_2sigma : float
        What a calibrated predictor gets (0.393, 0.865).
    """

    inside_1sigma: tuple[float, ...]
    inside_2sigma: tuple[float, ...]
    nll: tuple[float, ...]
    expected_1sigma: float = EXPECTED_INSIDE_1SIGMA
    expected_2sigma: float = EXPECTED_INSIDE_2SIGMA

    @property
    def mean_nll(self) -> float:
        """NLL averaged over all steps."""
        return float(np.mean(self.nll))


def calibration(means: ArrayLike, covariances: ArrayLike, truth: ArrayLike) -> Calibration:
    """Ellipse coverage and NLL per horizon step.

    Parameters
    ----------
    means : array_like, shape (K, N, 2)
    covariances : array_like, shape (K, N, 2, 2)
    truth : array_like, shape (K, N, 2)

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> truth = rng.standard_normal((1, 20000, 2))
    >>> cal = calibration(np.zeros_like(truth), np.broadcast_to(np.eye(2), (1, 20000, 2, 2)), truth)
    >>> round(cal.inside_1sigma[0], 2), round(cal.inside_2sigma[0], 2)
    (0.39, 0.86)
    """
    m2 = mahalanobis_squared(means, covariances, truth)
    nll = gaussian_nll(means, covariances, truth)
    return Calibration(
        inside_1sigma=tuple(float(v) for v in (m2 <= 1.0).mean(axis=1)),
        inside_2sigma=tuple(float(v) for v in (m2 <= 4.0).mean(axis=1)),
        nll=tuple(float(v) for v in nll.mean(axis=1)),
    )
