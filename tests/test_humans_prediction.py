"""Pedestrian state, the linear prediction model and the prediction metrics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdplan.core import InvalidArgument
from crowdplan.humans import (
    ConstantVelocity,
    LinearHumanModel,
    Pedestrians,
    Prediction,
    calibration,
    estimate_velocities,
)
from crowdplan.humans.metrics import (
    EXPECTED_INSIDE_1SIGMA,
    EXPECTED_INSIDE_2SIGMA,
    ade,
    fde,
    gaussian_nll,
)

TAU = 0.4
SIGMA = 0.5


def one_walker(velocity=(1.2, 0.0), position=(0.0, 0.0)) -> Pedestrians:
    return Pedestrians([0], [position], [velocity])


def simulate_source_recursion(steps: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """Lateral positions p_lat(1..steps) of the source's recursion, literally iterated."""
    p = np.zeros(n)
    v = np.zeros(n)
    out = []
    for _ in range(steps):
        # Position update uses v(k), then v(k+1) = v(k) + tau sigma w(k): the source's order.
        p, v = p + TAU * v, v + TAU * SIGMA * rng.standard_normal(n)
        out.append(p)
    return np.array(out)


# ---------------------------------------------------------------------------- covariance


def test_discrete_variance_is_the_exact_covariance_recursion():
    # P(k+1) = F P F^T + G G^T with F = [[1, tau], [0, 1]], G = [0, tau sigma]:
    # the source's recursion in covariance form, started from an exact state.
    f = np.array([[1.0, TAU], [0.0, 1.0]])
    g = np.array([0.0, TAU * SIGMA])
    cov = np.zeros((2, 2))
    expected = []
    for _ in range(30):
        cov = f @ cov @ f.T + np.outer(g, g)
        expected.append(cov[0, 0])
    times = TAU * np.arange(1, 31)
    got = LinearHumanModel(min_std=0.0).lateral_variance(times)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)


def test_discrete_variance_matches_monte_carlo_of_the_source_recursion():
    n = 200_000
    samples = simulate_source_recursion(12, n, np.random.default_rng(42))
    mc_var = samples.var(axis=1, ddof=1)
    model_var = LinearHumanModel().lateral_variance(TAU * np.arange(1, 13))
    assert model_var[0] == 0.0 and np.all(samples[0] == 0.0)  # noise reaches p one step late
    # Standard error of a Gaussian sample variance: var sqrt(2 / (n - 1)); allow 4 of them.
    se = model_var[1:] * np.sqrt(2.0 / (n - 1))
    assert np.all(np.abs(mc_var[1:] - model_var[1:]) <= 4 * se)


def test_predict_covariance_is_that_variance_plus_the_floor():
    pred = LinearHumanModel().predict(one_walker(), steps=12)
    t = TAU * np.arange(1, 13)
    lateral = SIGMA**2 * TAU**4 * (t / TAU - 1) * (t / TAU) * (2 * t / TAU - 1) / 6
    np.testing.assert_allclose(pred.covariances[:, 0, 1, 1], lateral + 0.05**2, rtol=1e-12)
    np.testing.assert_allclose(pred.covariances[:, 0, 0, 0], 0.05**2, rtol=1e-12)
    np.testing.assert_array_equal(pred.covariances[:, 0, 0, 1], 0.0)


def test_continuous_form_is_cwna_and_agrees_with_discrete_for_long_horizons():
    cont = LinearHumanModel(noise="continuous", min_std=0.0)
    t = np.array([0.0, 0.3, 1.0, 4.8])
    np.testing.assert_allclose(cont.lateral_variance(t), 0.1 * t**3 / 3, rtol=1e-12)
    assert cont.noise_intensity == pytest.approx(SIGMA**2 * TAU)
    k = 1000.0
    ratio = LinearHumanModel().lateral_variance(k * TAU) / cont.lateral_variance(k * TAU)
    # (k-1)(2k-1) / (2k^2) = 1 - 3/(2k) + 1/(2k^2)
    assert ratio == pytest.approx(1 - 1.5 / k + 0.5 / k**2, rel=1e-12)


def test_continuous_accepts_any_time_discrete_only_multiples_of_tau():
    times = [0.0, 0.1, 0.25]
    pred = LinearHumanModel(noise="continuous").predict(one_walker(), times=times)
    np.testing.assert_allclose(pred.times, times)
    with pytest.raises(InvalidArgument, match="multiples of tau"):
        LinearHumanModel().predict(one_walker(), times=times)


def test_sigma_speed_adds_longitudinal_variance():
    pred = LinearHumanModel(sigma_speed=0.2, min_std=0.0).predict(one_walker(), steps=3)
    np.testing.assert_allclose(pred.covariances[:, 0, 0, 0], (0.2 * TAU * np.arange(1, 4)) ** 2)


# ---------------------------------------------------------------------------- means, frames


def test_nominal_and_observed_speed_means():
    people = Pedestrians([1, 2], [[1.0, 2.0], [0.0, 0.0]], [[0.0, 0.6], [-2.0, 0.0]])
    nominal = LinearHumanModel().predict(people, steps=2)
    observed = LinearHumanModel(speed="observed").predict(people, steps=2)
    np.testing.assert_allclose(nominal.means[1], [[1.0, 2.96], [-0.96, 0.0]])
    np.testing.assert_allclose(observed.means[1], [[1.0, 2.48], [-1.6, 0.0]])


@settings(max_examples=50, deadline=None)
@given(
    heading=st.floats(-np.pi, np.pi),
    speed=st.floats(0.25, 3.0),
    turn=st.floats(-np.pi, np.pi),
    sigma_speed=st.sampled_from([0.0, 0.3]),
)
def test_rotating_the_world_rotates_the_prediction(heading, speed, turn, sigma_speed):
    model = LinearHumanModel(speed="observed", sigma_speed=sigma_speed)
    v = speed * np.array([np.cos(heading), np.sin(heading)])
    p = np.array([1.0, -2.0])
    rot = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    base = model.predict(one_walker(v, p), steps=6)
    turned = model.predict(one_walker(rot @ v, rot @ p), steps=6)
    np.testing.assert_allclose(turned.means, base.means @ rot.T, atol=1e-12)
    np.testing.assert_allclose(turned.covariances, rot @ base.covariances @ rot.T, atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(heading=st.floats(-np.pi, np.pi), step=st.integers(2, 12))
def test_lateral_spread_is_perpendicular_to_the_heading(heading, step):
    e = np.array([np.cos(heading), np.sin(heading)])
    n = np.array([-e[1], e[0]])
    cov = LinearHumanModel().predict(one_walker(1.5 * e), steps=12).covariances[step - 1, 0]
    var_lat = LinearHumanModel().lateral_variance(step * TAU) + 0.05**2
    assert n @ cov @ n == pytest.approx(var_lat, rel=1e-9)
    assert e @ cov @ e == pytest.approx(0.05**2, rel=1e-9)
    assert e @ cov @ n == pytest.approx(0.0, abs=1e-12)


def test_standing_people_are_isotropic_and_keep_their_small_velocity():
    people = Pedestrians([1], [[0.0, 0.0]], [[0.1, 0.05]])
    model = LinearHumanModel(sigma_speed=0.3)
    pred = model.predict(people, steps=5)
    np.testing.assert_allclose(pred.means[-1, 0], [0.2, 0.1])
    iso = model.lateral_variance(5 * TAU) + (0.3 * 5 * TAU) ** 2 + 0.05**2
    np.testing.assert_allclose(pred.covariances[-1, 0], iso * np.eye(2), rtol=1e-12)
    zero = model.predict(Pedestrians([1], [[0.0, 0.0]], [[0.0, 0.0]]), steps=1)
    assert np.isfinite(zero.covariances).all()


def test_constant_velocity_is_the_cvm_baseline():
    rng = np.random.default_rng(3)
    obs = rng.normal(size=(8, 5, 2)).cumsum(axis=0)
    people = Pedestrians.from_tracks(obs, TAU)
    pred = ConstantVelocity().predict(people, steps=12)
    k = np.arange(1, 13)[:, None, None]
    np.testing.assert_allclose(pred.means, obs[-1] + k * (obs[-1] - obs[-2]), atol=1e-12)
    np.testing.assert_allclose(
        pred.covariances, np.broadcast_to(0.05**2 * np.eye(2), (12, 5, 2, 2))
    )


def test_lsq_velocity_is_the_fitted_slope():
    t = np.arange(8) * TAU
    tracks = np.stack([3.0 + 0.7 * t, -1.0 - 0.2 * t], axis=-1)[:, None, :]
    np.testing.assert_allclose(estimate_velocities(tracks, TAU, "lsq"), [[0.7, -0.2]])


# ---------------------------------------------------------------------------- vectorisation


def test_many_people_at_once_match_one_at_a_time():
    rng = np.random.default_rng(0)
    n = 50
    people = Pedestrians(
        np.arange(n), rng.uniform(-5, 5, (n, 2)), rng.normal(0, 1, (n, 2)), rng.uniform(0.2, 0.4, n)
    )
    model = LinearHumanModel(speed="observed", sigma_speed=0.1)
    pred = model.predict(people, steps=13)  # 5.2 s
    assert pred.means.shape == (13, n, 2) and pred.covariances.shape == (13, n, 2, 2)
    for i in (0, 17, 49):
        alone = model.predict(
            Pedestrians([i], people.positions[[i]], people.velocities[[i]], people.radii[i]),
            steps=13,
        )
        np.testing.assert_allclose(pred.means[:, i], alone.means[:, 0])
        np.testing.assert_allclose(pred.covariances[:, i], alone.covariances[:, 0])
    np.testing.assert_array_equal(pred.radii, people.radii)


def test_empty_crowd_gives_empty_predictions():
    pred = LinearHumanModel().predict(Pedestrians.empty(), steps=4)
    assert pred.means.shape == (4, 0, 2) and pred.covariances.shape == (4, 0, 2, 2)
    assert ConstantVelocity().predict(Pedestrians.empty(), steps=4).means.shape == (4, 0, 2)


def test_inputs_are_copied_and_outputs_read_only():
    positions = np.array([[0.0, 0.0]])
    people = Pedestrians([1], positions, [[1.0, 0.0]])
    positions[0, 0] = 99.0
    assert people.positions[0, 0] == 0.0
    pred = LinearHumanModel().predict(people, steps=2)
    with pytest.raises(ValueError, match="read-only"):
        pred.means[0, 0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        people.velocities[0, 0] = 1.0


# ---------------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"positions": [[0.0, np.nan], [1.0, 1.0]]}, r"positions has non-finite.*rows \[0\]"),
        ({"velocities": [[0.0, 0.0], [np.inf, 1.0]]}, r"velocities has non-finite.*rows \[1\]"),
        ({"positions": [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]}, "shape"),
        ({"ids": [1, 1]}, "unique"),
        ({"ids": [1.5, 2.0]}, "integers"),
        ({"radii": [0.3, 0.0]}, "radii"),
        ({"radii": [0.3, np.nan]}, "radii"),
        ({"velocities": [[0.0, 0.0]]}, "rows"),
    ],
)
def test_invalid_pedestrians(kwargs, match):
    args = {"ids": [1, 2], "positions": [[0, 0], [1, 1]], "velocities": [[0, 0], [1, 0]]}
    with pytest.raises(InvalidArgument, match=match):
        Pedestrians(**{**args, **kwargs})


def test_invalid_tracks_and_options():
    with pytest.raises(InvalidArgument, match="non-finite"):
        Pedestrians.from_tracks([[[0.0, 0.0]], [[np.nan, 0.0]]], TAU)
    with pytest.raises(InvalidArgument, match="T >= 2"):
        Pedestrians.from_tracks([[[0.0, 0.0]]], TAU)
    with pytest.raises(InvalidArgument, match="estimator"):
        estimate_velocities(np.zeros((3, 1, 2)), TAU, "kalman")
    with pytest.raises(InvalidArgument, match="exactly one"):
        LinearHumanModel().predict(one_walker(), steps=3, times=[0.4])
    with pytest.raises(InvalidArgument, match="exactly one"):
        LinearHumanModel().predict(one_walker())
    with pytest.raises(InvalidArgument, match="times"):
        LinearHumanModel().predict(one_walker(), times=[-0.4])
    with pytest.raises(InvalidArgument, match="speed"):
        LinearHumanModel(speed=-1.0)
    with pytest.raises(InvalidArgument, match="noise"):
        LinearHumanModel(noise="dwpa")
    with pytest.raises(InvalidArgument, match="sigma_lat"):
        LinearHumanModel(sigma_lat=np.nan)
    with pytest.raises(InvalidArgument, match="means"):
        Prediction(np.zeros(2), np.zeros((2, 1, 3)), np.zeros((2, 1, 2, 2)), [0], [0.3])


# ---------------------------------------------------------------------------- metrics


def test_ade_fde_by_hand():
    truth = np.array([[[3.0, 4.0], [0.0, 0.0]], [[0.0, 1.0], [0.0, 2.0]]])  # (K=2, N=2, 2)
    pred = np.zeros_like(truth)
    assert ade(pred, truth) == pytest.approx((5 + 0 + 1 + 2) / 4)
    assert fde(pred, truth) == pytest.approx(1.5)
    with pytest.raises(InvalidArgument, match="N = 0"):
        ade(np.zeros((2, 0, 2)), np.zeros((2, 0, 2)))
    with pytest.raises(InvalidArgument, match="finite"):
        ade(pred, np.full_like(truth, np.nan))


def test_calibration_of_samples_from_the_model_itself():
    # Truth drawn from the predicted Gaussians: coverage must be the 2-D Gaussian values.
    rng = np.random.default_rng(7)
    n = 20_000
    obs = np.cumsum(rng.normal(0.5, 0.1, (8, n, 2)), axis=0)
    pred = LinearHumanModel(speed="observed").predict(Pedestrians.from_tracks(obs, TAU), steps=12)
    noise = np.linalg.cholesky(pred.covariances) @ rng.standard_normal((12, n, 2, 1))
    cal = calibration(pred.means, pred.covariances, pred.means + noise[..., 0])
    for inside, p in (
        (cal.inside_1sigma, EXPECTED_INSIDE_1SIGMA),
        (cal.inside_2sigma, EXPECTED_INSIDE_2SIGMA),
    ):
        se = np.sqrt(p * (1 - p) / n)  # binomial standard error of a coverage fraction
        assert np.all(np.abs(np.array(inside) - p) <= 4 * se)
    # Mean NLL of a Gaussian's own samples: log(2 pi) + 1 + 0.5 log det.
    half_logdet = 0.5 * np.log(np.linalg.det(pred.covariances)).mean(axis=1)
    np.testing.assert_allclose(cal.nll, np.log(2 * np.pi) + 1 + half_logdet, atol=0.03)


def test_nll_by_hand_and_bad_covariance():
    nll = gaussian_nll([[[1.0, 0.0]]], [[[[4.0, 0.0], [0.0, 1.0]]]], [[[3.0, 0.0]]])
    assert nll[0, 0] == pytest.approx(0.5 * (1.0 + np.log(4.0)) + np.log(2 * np.pi))
    with pytest.raises(InvalidArgument, match="positive definite"):
        gaussian_nll([[[0.0, 0.0]]], [[[[1.0, 2.0], [2.0, 1.0]]]], [[[0.0, 0.0]]])
