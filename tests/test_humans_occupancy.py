"""Disc-overlap probability: the exact isotropic formula, the anisotropic quadrature.

Monte Carlo tolerance: with ``n`` samples the estimate of a probability ``p``
has standard error ``sqrt(p (1 - p) / n)``; each comparison allows 4 standard
errors (computed with ``p`` at least ``1/n`` so that a true 0 is not required
to be hit exactly), i.e. about 2e-3 at p = 0.5 with n = 1e6. The generator is
seeded, so the test is deterministic.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate
from scipy.special import ndtr
from scipy.stats import multivariate_normal

from crowdplan.core import InvalidArgument
from crowdplan.humans import (
    LinearHumanModel,
    Pedestrians,
    combine_people,
    disc_overlap_probability,
    occupancy_probability,
)

N_MC = 1_000_000


def monte_carlo(mean, cov, point, radius, rng) -> tuple[float, float]:
    """Fraction of samples of N(mean, cov) within ``radius`` of ``point``, and 4 SE."""
    z = rng.multivariate_normal(mean, cov, size=N_MC)
    p = float(np.mean(np.sum((z - point) ** 2, axis=1) <= radius**2))
    q = max(p, 1.0 / N_MC)
    return p, 4.0 * np.sqrt(q * (1.0 - q) / N_MC)


def rotated(s1: float, s2: float, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    return rot @ np.diag([s1**2, s2**2]) @ rot.T


ISOTROPIC_CASES = [  # (sigma, distance from mean, radius)
    (0.05, 0.0, 0.6),
    (0.3, 0.4, 0.6),
    (0.5, 0.0, 0.5),
    (1.0, 1.5, 0.6),
    (2.0, 3.0, 0.3),
]

ANISOTROPIC_CASES = [  # (sigma major, sigma minor, angle, offset of the point, radius)
    (0.5, 0.05, 0.3, (0.2, 0.1), 0.6),
    (1.5, 0.1, -1.0, (0.8, -0.4), 0.6),
    (3.0, 0.05, 2.0, (1.0, 1.0), 0.9),
    (0.3, 0.2, 0.7, (0.5, 0.0), 0.5),
    (0.8, 0.05, 0.0, (0.0, 0.7), 0.6),  # disc edge grazes the narrow direction
]


@pytest.mark.parametrize(("sigma", "distance", "radius"), ISOTROPIC_CASES)
def test_isotropic_exact_formula_matches_monte_carlo(sigma, distance, radius):
    rng = np.random.default_rng(11)
    cov = sigma**2 * np.eye(2)
    point = np.array([distance, 0.0])
    exact = float(disc_overlap_probability([0.0, 0.0], cov, point, radius))
    mc, tol = monte_carlo(np.zeros(2), cov, point, radius, rng)
    assert abs(exact - mc) <= tol


@pytest.mark.parametrize(("s1", "s2", "angle", "offset", "radius"), ANISOTROPIC_CASES)
def test_anisotropic_quadrature_matches_monte_carlo(s1, s2, angle, offset, radius):
    rng = np.random.default_rng(12)
    cov = rotated(s1, s2, angle)
    approx = float(disc_overlap_probability([0.0, 0.0], cov, offset, radius))
    mc, tol = monte_carlo(np.zeros(2), cov, np.asarray(offset), radius, rng)
    assert abs(approx - mc) <= tol


@pytest.mark.parametrize(("s1", "s2", "angle", "offset", "radius"), ANISOTROPIC_CASES)
def test_anisotropic_quadrature_matches_adaptive_integration(s1, s2, angle, offset, radius):
    # An independent deterministic reference: scipy's adaptive 2-D quadrature of the
    # Gaussian density over the disc in polar coordinates around the point.
    cov = rotated(s1, s2, angle)
    density = multivariate_normal(np.zeros(2), cov).pdf
    point = np.asarray(offset)

    def integrand(r: float, phi: float) -> float:
        return r * density(point + r * np.array([np.cos(phi), np.sin(phi)]))

    ref, _ = integrate.dblquad(integrand, 0, 2 * np.pi, 0, radius, epsabs=1e-11, epsrel=1e-10)
    approx = float(disc_overlap_probability([0.0, 0.0], cov, point, radius))
    assert approx == pytest.approx(ref, abs=1e-7)


def test_quadrature_reproduces_the_exact_isotropic_formula():
    rng = np.random.default_rng(5)
    n = 20_000
    sigma = np.exp(rng.uniform(np.log(0.05), np.log(3.0), n))
    radius = rng.uniform(0.3, 1.0, n)
    dist = rng.uniform(0, 1, n) * (radius + 6 * sigma)
    angle = rng.uniform(-np.pi, np.pi, n)
    mean = np.stack([dist * np.cos(angle), dist * np.sin(angle)], axis=-1)
    cov = sigma[:, None, None] ** 2 * np.eye(2)
    exact = disc_overlap_probability(mean, cov, [0.0, 0.0], radius, method="isotropic")
    quad = disc_overlap_probability(mean, cov, [0.0, 0.0], radius, method="quadrature")
    np.testing.assert_allclose(quad, exact, rtol=0, atol=1e-9)


def test_closed_form_at_the_mean():
    # At the mean, P = 1 - exp(-R^2 / (2 s^2)) exactly.
    p = disc_overlap_probability([1.0, 2.0], 0.09 * np.eye(2), [1.0, 2.0], [0.3, 0.6])
    np.testing.assert_allclose(p, -np.expm1(-np.array([0.5, 2.0])), rtol=1e-12)


def test_small_disc_limit_is_area_times_density():
    cov = rotated(1.0, 0.5, 0.4)
    point = np.array([0.3, -0.2])
    radius = 1e-3
    p = float(disc_overlap_probability([0.0, 0.0], cov, point, radius))
    area_density = np.pi * radius**2 * multivariate_normal(np.zeros(2), cov).pdf(point)
    assert p == pytest.approx(area_density, rel=1e-5)


def test_far_points_have_zero_probability_without_warnings():
    p = disc_overlap_probability(
        [0.0, 0.0], rotated(0.5, 0.05, 0.2), [[50.0, 0.0], [0.0, -80.0]], 0.6
    )
    assert np.all(p >= 0) and np.all(p < 1e-300)


# ---------------------------------------------------------------------------- combination


def test_combination_over_people_is_one_minus_product():
    p = np.array([[0.1, 0.5, 0.0], [1.0, 0.2, 0.3]])
    np.testing.assert_allclose(combine_people(p), 1 - np.prod(1 - p, axis=-1), rtol=1e-14)
    # The log form keeps tiny probabilities that 1 - prod(1 - p) rounds to 0.
    assert combine_people([1e-20, 2e-20]) == pytest.approx(3e-20, rel=1e-12)
    with pytest.raises(InvalidArgument, match=r"\[0, 1\]"):
        combine_people([0.5, 1.5])


def test_occupancy_of_a_predicted_crowd():
    people = Pedestrians([1, 2], [[0.0, 0.0], [5.0, 0.0]], [[1.2, 0.0], [-1.2, 0.0]], 0.3)
    pred = LinearHumanModel().predict(people, steps=6)
    points = np.array([[2.4, 0.0], [2.4, 3.0], [0.0, 0.0]])
    per = occupancy_probability(pred, points, robot_radius=0.35, per_person=True)
    assert per.shape == (6, 3, 2)
    combined = occupancy_probability(pred, points, robot_radius=0.35)
    np.testing.assert_allclose(combined, 1 - np.prod(1 - per, axis=-1), rtol=1e-12, atol=1e-15)
    # Person 1 is centred on (2.4, 0) at step 5 (t = 2 s) with lateral std 0.44 m and
    # longitudinal 0.05 m: about the 1-D mass 2 Phi(0.65 / 0.44) - 1 of the chord.
    lateral_std = np.sqrt(pred.covariances[4, 0, 1, 1])
    assert lateral_std == pytest.approx(np.sqrt(0.25 * 0.4**4 * 30 + 0.05**2))
    assert per[4, 0, 0] == pytest.approx(2 * ndtr(0.65 / lateral_std) - 1, abs=0.01)
    assert combined[4, 0] > per[4, 0, 0]  # person 2 adds to it
    # 3 m to the side the risk only appears as the lateral spread grows (std 0.6 m at 2.4 s).
    assert np.all(np.diff(combined[:, 1]) >= 0)
    assert combined[:3, 1].max() < 1e-12 and 1e-6 < combined[5, 1] < 1e-4
    # Each element is the single-person formula with R = robot + person radius.
    k, m, i = 3, 0, 1
    single = disc_overlap_probability(
        pred.means[k, i], pred.covariances[k, i], points[m], 0.35 + 0.3
    )
    assert per[k, m, i] == pytest.approx(float(single), rel=1e-12)


def test_points_per_time_follow_a_timed_path():
    people = Pedestrians([1], [[0.0, 0.0]], [[1.2, 0.0]])
    pred = LinearHumanModel().predict(people, steps=3)
    path = pred.means[:, :1, :] + np.array([0.0, 0.2])  # (K, 1, 2): 0.2 m beside the mean
    p = occupancy_probability(pred, path, robot_radius=0.3)
    assert p.shape == (3, 1)
    for k in range(3):
        single = disc_overlap_probability(pred.means[k, 0], pred.covariances[k, 0], path[k, 0], 0.6)
        assert p[k, 0] == pytest.approx(float(single), rel=1e-12)


def test_empty_crowd_has_zero_occupancy():
    pred = LinearHumanModel().predict(Pedestrians.empty(), steps=4)
    p = occupancy_probability(pred, [[0.0, 0.0], [1.0, 1.0]], robot_radius=0.35)
    assert p.shape == (4, 2)
    assert np.all(p == 0.0)


def test_invalid_occupancy_inputs():
    cov = np.eye(2)
    with pytest.raises(InvalidArgument, match="radius"):
        disc_overlap_probability([0, 0], cov, [0, 0], 0.0)
    with pytest.raises(InvalidArgument, match="positive definite"):
        disc_overlap_probability([0, 0], np.diag([1.0, 0.0]), [0, 0], 0.5)
    with pytest.raises(InvalidArgument, match="finite"):
        disc_overlap_probability([np.nan, 0], cov, [0, 0], 0.5)
    with pytest.raises(InvalidArgument, match="last axis"):
        disc_overlap_probability([0, 0, 0], cov, [0, 0], 0.5)
    with pytest.raises(InvalidArgument, match="method"):
        disc_overlap_probability([0, 0], cov, [0, 0], 0.5, method="box")
    pred = LinearHumanModel().predict(Pedestrians([1], [[0, 0]], [[1, 0]]), steps=2)
    with pytest.raises(InvalidArgument, match="points"):
        occupancy_probability(pred, np.zeros((3, 1, 2)), 0.3)
    with pytest.raises(InvalidArgument, match="robot_radius"):
        occupancy_probability(pred, [[0.0, 0.0]], -0.1)
