"""The generic LinearMPC: optimality against scipy, constraint accuracy, failure modes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from crowdplan.core import InvalidArgument
from crowdplan.tracking.mpc import LinearMPC, LinearMPCConfig


def _integrator_config(**kw) -> LinearMPCConfig:
    tau = 0.2
    base = dict(
        A=np.eye(2), B=tau * np.eye(2), N=8, Q=np.eye(2), R=0.1 * np.eye(2), P=10 * np.eye(2),
        u_min=np.array([-0.5, -0.5]), u_max=np.array([0.5, 0.5]),
        n_input_planes=1, du_max=np.array([0.1, 0.1]), n_state_planes=2,
    )  # fmt: skip
    base.update(kw)
    return LinearMPCConfig(**base)


def _scipy_reference(cfg, x0, ref, u_prev, G, g, H, h):
    """The same QP condensed to the inputs and solved by SLSQP (an independent path).

    States are eliminated, ``X = X0 + S U``, so cost and constraints are
    explicit in ``U`` with exact gradients.
    """
    n, nu, nx = cfg.N, cfg.nu, cfg.nx
    S = np.zeros(((n + 1) * nx, n * nu))
    X0 = np.zeros((n + 1) * nx)
    for k in range(n + 1):
        X0[k * nx : (k + 1) * nx] = np.linalg.matrix_power(cfg.A, k) @ x0
        for j in range(k):
            blk = np.linalg.matrix_power(cfg.A, k - 1 - j) @ cfg.B
            S[k * nx : (k + 1) * nx, j * nu : (j + 1) * nu] = blk
    W = np.zeros(((n + 1) * nx, (n + 1) * nx))
    for k in range(n + 1):
        W[k * nx : (k + 1) * nx, k * nx : (k + 1) * nx] = cfg.P if k == n else cfg.Q
    Rb = np.kron(np.eye(n), cfg.R)
    r = np.tile(ref, n + 1) if np.ndim(ref) == 1 else np.ravel(ref)
    Hq = S.T @ W @ S + Rb
    f = S.T @ W @ (X0 - r)
    c0 = (X0 - r) @ W @ (X0 - r)
    # Inequalities C U <= d.
    D = np.eye(n * nu) - np.eye(n * nu, k=-nu)  # U_k - U_{k-1}
    e0 = np.concatenate((u_prev, np.zeros((n - 1) * nu)))
    dmax = np.tile(cfg.du_max, n)
    sel = S[nx:]  # states 1..N
    C = np.vstack((D, -D, np.kron(np.eye(n), G), np.kron(np.eye(n), H) @ sel))
    d = np.concatenate((dmax + e0, dmax - e0, np.tile(g, n),
                        np.tile(h, n) - np.kron(np.eye(n), H) @ X0[nx:]))  # fmt: skip
    bounds = [(cfg.u_min[i % nu], cfg.u_max[i % nu]) for i in range(n * nu)]
    # A feasible start: brake from u_prev at the rate limit.
    start = np.array([np.sign(u_prev) * np.maximum(np.abs(u_prev) - (k + 1) * cfg.du_max, 0)
                      for k in range(n)]).ravel()  # fmt: skip
    res = minimize(
        lambda z: z @ Hq @ z + 2 * f @ z + c0, start,
        jac=lambda z: 2 * Hq @ z + 2 * f, method="SLSQP", bounds=bounds,
        constraints=[{"type": "ineq", "fun": lambda z: d - C @ z, "jac": lambda z: -C}],
        options={"ftol": 1e-10, "maxiter": 500},
    )  # fmt: skip
    assert res.success, res.message
    return res.x.reshape(n, nu), res.fun, float(np.linalg.eigvalsh(Hq).min())


@given(
    gx=st.floats(-2, 2), gy=st.floats(-2, 2),
    ux=st.floats(-0.4, 0.4), uy=st.floats(-0.4, 0.4),
    wall=st.floats(0.3, 1.5),
)  # fmt: skip
@settings(max_examples=25, deadline=None, derandomize=True, database=None)
def test_solution_matches_an_independent_solver(gx, gy, ux, uy, wall):
    # No back-off: the QP solved is then exactly the one given to scipy.
    cfg = _integrator_config(backoff=0.0)
    mpc = LinearMPC(cfg)
    x0, ref, u_prev = np.zeros(2), np.array([gx, gy]), np.array([ux, uy])
    G, g = np.array([[1.0, 1.0]]), np.array([0.6])  # a polygon face on the inputs
    H, h = np.array([[1.0, 0.0], [0.0, -1.0]]), np.array([wall, 1.0])
    sol = mpc.solve(x0, ref, u_prev=u_prev, input_planes=(G, g), state_planes=(H, h))
    assert sol.status == "solved"
    u_ref, j_ref, lam = _scipy_reference(cfg, x0, ref, u_prev, G, g, H, h)
    assert sol.cost == pytest.approx(j_ref, rel=1e-3, abs=1e-4)
    # Strong convexity, J(u) - J* >= lam |u - u*|^2, bounds the distance to the optimum
    # by the cost gap (plus a little for the 1e-4 constraint tolerance).
    gap = abs(sol.cost - j_ref) + 1e-5
    assert np.sum((sol.u - u_ref) ** 2) <= gap / lam
    assert sol.max_violation <= cfg.max_violation


def test_backoff_trades_a_little_optimality_for_feasibility():
    x0, ref, u_prev = np.zeros(2), np.zeros(2), np.array([0.0, 0.375])
    free = LinearMPC(_integrator_config(backoff=0.0)).solve(x0, ref, u_prev=u_prev)
    tight = LinearMPC(_integrator_config()).solve(x0, ref, u_prev=u_prev)
    assert free.ok and tight.ok
    assert free.cost <= tight.cost + 1e-9
    assert tight.cost == pytest.approx(free.cost, rel=0.02)  # 3e-4 of a 0.1 limit


def test_constraints_hold_to_1e4_over_a_closed_loop():
    cfg = _integrator_config(N=15, n_state_planes=3)
    mpc = LinearMPC(cfg)
    rng = np.random.default_rng(0)
    x, u_prev = np.zeros(2), np.zeros(2)
    for _ in range(60):
        ref = rng.uniform(-3, 3, 2)
        H = rng.normal(size=(3, 2))
        h = H @ x + rng.uniform(0.2, 1.0, 3)  # x strictly admissible
        sol = mpc.solve(x, ref, u_prev=u_prev, input_planes=([[1.0, -1.0]], [0.7]),
                        state_planes=(H, h))  # fmt: skip
        if not sol.ok:
            assert sol.status in ("infeasible", "failed")
            continue
        u = sol.u
        assert np.all(np.abs(np.diff(np.vstack((u_prev, u)), axis=0)) <= 0.1 + 1e-4)
        assert np.all(np.abs(u) <= 0.5 + 1e-4)
        assert np.all(u @ [1.0, -1.0] <= 0.7 + 1e-4)
        assert np.all(sol.x[1:] @ H.T <= h + 1e-4)
        np.testing.assert_allclose(sol.x[1:], sol.x[:-1] + 0.2 * u, atol=1e-6)  # dynamics
        x, u_prev = sol.x[1], u[0]


def test_setup_happens_once_and_the_pattern_never_changes():
    mpc = LinearMPC(_integrator_config(slot_step=None))  # one size: the full one
    solver, nnz = mpc._solver, mpc._A.nnz
    for k in range(5):
        mpc.solve([0.1 * k, 0.0], [1.0, 1.0], state_planes=([[k + 1.0, -1.0]], [3.0]))
    assert mpc._solver is solver and mpc._A.nnz == nnz


def _wall_planes(m: int):
    """``m`` state planes: walls at x <= 2 + 0.1 i (only the first one binds)."""
    return np.tile([1.0, 0.0], (m, 1)), 2.0 + 0.1 * np.arange(m)


def test_each_slot_size_is_set_up_once_and_keeps_its_pattern():
    mpc = LinearMPC(_integrator_config(n_state_planes=12, slot_step=4))
    seen = {}
    for k, m in enumerate([1, 1, 6, 0, 6, 1, 12]):
        mpc.solve([0.1 * k, 0.0], [3.0, 1.0], state_planes=_wall_planes(m))
        size = mpc._size
        assert size[0] == min(12, -(-m // 4) * 4)  # the count rounded up to the step
        # The solved problem is logged at the configured size (unused slots inactive).
        assert mpc.last_problem.state_planes[0].shape == (8, 12, 2)
        if size in seen:
            assert mpc._solver is seen[size][0] and mpc._A.nnz == seen[size][1]
        seen[size] = (mpc._solver, mpc._A.nnz)
    assert sorted(s[0] for s in seen) == [0, 4, 8, 12]
    assert mpc.setups == len(seen)  # one per size used (the configured 12 is set up at init)


def test_slot_sizes_are_those_the_solves_use():
    mpc = LinearMPC(_integrator_config(n_state_planes=10, n_soft_state_planes=3, slot_step=4))
    assert mpc.slot_sizes() == [(a, b) for a in (0, 4, 8, 10) for b in (0, 3)]
    assert mpc.slot_size(9, 1) == (10, 3) and mpc.slot_size(0) == (0, 0)
    full = LinearMPC(_integrator_config(n_state_planes=10, slot_step=None))
    assert full.slot_sizes() == [(10, 0)] and full.slot_size(1) == (10, 0)


def test_prepared_sizes_solve_exactly_as_sizes_set_up_on_first_use():
    lazy = LinearMPC(_integrator_config(n_state_planes=12, slot_step=4))
    ready = LinearMPC(_integrator_config(n_state_planes=12, slot_step=4))
    assert ready.prepare() == 3 and ready.setups == 4 and ready.prepare() == 0
    x, u_prev = np.zeros(2), np.zeros(2)
    for m in [3, 3, 9, 1, 12, 5, 0, 7]:
        kw = dict(u_prev=u_prev, state_planes=_wall_planes(m))
        a, b = lazy.solve(x, [4.0, 1.0], **kw), ready.solve(x, [4.0, 1.0], **kw)
        assert a.status == b.status == "solved"
        assert np.array_equal(a.u, b.u) and np.array_equal(a.x, b.x)
        x, u_prev = a.x[1], a.u[0]
    assert ready.setups == 4 and lazy.setups == 4


def test_prepare_rejects_a_size_the_config_cannot_produce():
    mpc = LinearMPC(_integrator_config(n_state_planes=12, slot_step=4))
    with pytest.raises(InvalidArgument, match=r"slot size \(6, 0\)"):
        mpc.prepare([(6, 0)])
    assert mpc.prepare([(4, 0)]) == 1 and mpc.setups == 2


@pytest.mark.parametrize(
    "A, soft", [(np.eye(2), 0), (np.array([[1.0, 0.1], [-0.05, 0.95]]), 2)]
)  # fmt: skip
def test_warm_start_is_the_solution_shifted_one_stage(A, soft):
    mpc = LinearMPC(_integrator_config(A=A, n_soft_state_planes=soft))
    mpc.solve(
        [0.0, 0.0], [1.0, 0.5], state_planes=([[1.0, 0.0]], [0.4]),
        soft_state_planes=([[0.0, 1.0]], [0.1]) if soft else None,
    )  # fmt: skip
    z, y = mpc._last_good
    x0 = np.array([0.05, -0.02])
    zs, ys = mpc._shifted(x0)
    cfg, lay = mpc.config, mpc._layout
    nxs = (cfg.N + 1) * cfg.nx
    u, us = z[nxs : lay.e0].reshape(cfg.N, 2), zs[nxs : lay.e0].reshape(cfg.N, 2)
    np.testing.assert_array_equal(us, np.vstack((u[1:], u[-1:])))
    xs = zs[:nxs].reshape(cfg.N + 1, 2)
    assert np.array_equal(xs[0], x0)
    np.testing.assert_allclose(xs[1:], xs[:-1] @ A.T + us @ cfg.B.T, atol=1e-15)  # dynamics
    e, es = z[lay.e0 :], zs[lay.e0 :]
    np.testing.assert_array_equal(es, np.concatenate((e[1:], e[-1:])))
    for block, stages in lay.stage_blocks():  # every per-stage dual block moves up a stage
        yb, ysb = y[block].reshape(stages, -1), ys[block].reshape(stages, -1)
        np.testing.assert_array_equal(ysb, np.vstack((yb[1:], yb[-1:])))


def test_slot_sizes_solve_the_same_problem_as_the_full_size():
    # The same sequence of problems, the plane count changing every step (which moves
    # the warm start between sizes), with and without slot sizes.
    sized = LinearMPC(_integrator_config(n_state_planes=12, slot_step=4))
    full = LinearMPC(_integrator_config(n_state_planes=12, slot_step=None))
    x, u_prev = np.zeros(2), np.zeros(2)
    for m in [3, 3, 9, 1, 12, 5, 0, 7]:
        kw = dict(u_prev=u_prev, state_planes=_wall_planes(m))
        a, b = sized.solve(x, [4.0, 1.0], **kw), full.solve(x, [4.0, 1.0], **kw)
        assert a.ok and b.ok and a.max_violation <= 1e-4
        np.testing.assert_allclose(a.u, b.u, atol=2e-3)
        assert a.cost == pytest.approx(b.cost, rel=1e-3, abs=1e-5)
        x, u_prev = a.x[1], a.u[0]
    assert x[0] <= 2.0 + 1e-4  # the wall held throughout


def test_infeasible_problem_is_reported_not_raised():
    mpc = LinearMPC(_integrator_config())
    # Moving at +0.5 m/s towards a plane 0.01 m ahead with a 0.1 m/s-per-step limit.
    sol = mpc.solve([0.0, 0.0], [5.0, 0.0], u_prev=[0.5, 0.0],
                    state_planes=([[1.0, 0.0]], [0.01]))  # fmt: skip
    assert sol.status == "infeasible" and not sol.ok
    assert sol.u is None and sol.x is None
    # The next, feasible problem is solved again (warm start recovered).
    sol = mpc.solve([0.0, 0.0], [1.0, 0.0], u_prev=[0.0, 0.0])
    assert sol.ok


def test_solver_failure_is_reported_not_raised():
    cfg = _integrator_config(max_iter=1, eps_retry=1e-12, osqp_options={"polishing": False})
    sol = LinearMPC(cfg).solve([0.0, 0.0], [3.0, -2.0], u_prev=[0.3, 0.3])
    assert sol.status == "failed" and sol.u is None


def test_unused_plane_slots_are_inactive():
    mpc = LinearMPC(_integrator_config())
    free = mpc.solve([0.0, 0.0], [1.0, 0.0])
    none = mpc.solve([0.0, 0.0], [1.0, 0.0], state_planes=(np.zeros((0, 2)), np.zeros(0)))
    np.testing.assert_allclose(free.u, none.u, atol=1e-4)


def test_per_stage_reference_and_planes():
    cfg = _integrator_config(N=4, u_min=None, u_max=None, du_max=None)
    ref = np.column_stack((np.arange(5) * 0.1, np.zeros(5)))
    H = np.zeros((4, 1, 2))
    H[:, 0, 0] = 1.0
    h = np.array([[0.05], [0.15], [0.25], [0.35]])  # per-stage walls
    sol = LinearMPC(cfg).solve([0.0, 0.0], ref, state_planes=(H, h))
    assert sol.ok
    assert np.all(sol.x[1:, 0] <= h[:, 0] + 1e-4)
    assert sol.x[4, 0] > h[0, 0] + 0.1  # each stage has its own wall, not the first one's


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(x0=[np.nan, 0.0]), "x0"),
        (dict(x0=[0.0]), "x0"),
        (dict(x_ref=[[0.0, 0.0]]), "x_ref"),
        (dict(state_planes=(np.ones((3, 2)), np.ones(3))), "only 2 slots"),
        (dict(state_planes=(np.ones((1, 3)), np.ones(1))), "state planes must be"),
        (dict(input_planes=([[np.nan, 0.0]], [1.0])), "non-finite"),
        (dict(u_prev=[0.0, np.inf]), "u_prev"),
        (dict(rate_drift=np.zeros((8, 2))), "rate_drift"),
        (dict(rate_drift=np.full((7, 2), np.nan)), "rate_drift"),
    ],
)
def test_bad_arguments_raise(kwargs, match):
    args = dict(x0=[0.0, 0.0], x_ref=[1.0, 0.0]) | kwargs
    x0, x_ref = args.pop("x0"), args.pop("x_ref")
    with pytest.raises(InvalidArgument, match=match):
        LinearMPC(_integrator_config()).solve(x0, x_ref, **args)


@pytest.mark.parametrize(
    "change",
    [
        dict(Q=-np.eye(2)),
        dict(R=np.array([[1.0, 2.0], [0.0, 1.0]])),
        dict(B=np.ones((3, 2))),
        dict(N=0),
        dict(u_min=np.array([1.0, 1.0])),
        dict(u_max=None),
        dict(slot_step=0),
        dict(slot_step=2.5),
    ],
)
def test_bad_config_raises(change):
    with pytest.raises(InvalidArgument):
        dataclasses.replace(_integrator_config(), **change)


def test_soft_planes_give_way_at_their_price_and_hard_ones_do_not():
    # Goal at x = 1 behind a cheap soft wall at x = 0.5 and a hard one at x = 0.7.
    cfg = _integrator_config(N=10, n_state_planes=1, n_soft_state_planes=1,
                             soft_quadratic=10.0, soft_linear=0.1)  # fmt: skip
    sol = LinearMPC(cfg).solve([0.0, 0.0], [1.0, 0.0], u_prev=[0.0, 0.0],
                               state_planes=([[1.0, 0.0]], [0.7]),
                               soft_state_planes=([[1.0, 0.0]], [0.5]))  # fmt: skip
    assert sol.ok and sol.slack is not None and sol.slack.shape == (10,)
    assert np.all(sol.x[1:, 0] <= 0.7 + 1e-4)  # hard
    assert sol.x[-1, 0] > 0.5 + 1e-2  # the soft wall gave way ...
    # ... and each stage's slack is (to the tolerance) its intrusion, never less.
    intrusion = np.maximum(sol.x[1:, 0] - 0.5, 0.0)
    assert np.all(sol.slack >= intrusion - 1e-4)
    np.testing.assert_allclose(sol.slack, intrusion, atol=1e-3)
    e = sol.x - [1.0, 0.0]
    j = np.einsum("ki,ki->", e[:-1], e[:-1]) + 0.1 * np.sum(sol.u**2) + 10 * e[-1] @ e[-1]
    j += cfg.soft_quadratic * sol.slack @ sol.slack + cfg.soft_linear * sol.slack.sum()
    assert sol.cost == pytest.approx(j, rel=1e-9)


def test_a_very_expensive_soft_plane_acts_as_a_hard_one():
    kw = dict(N=10, n_state_planes=1)
    hard = LinearMPC(_integrator_config(**kw)).solve(
        [0.0, 0.0], [1.0, 0.0], u_prev=[0.0, 0.0], state_planes=([[1.0, 0.0]], [0.5])
    )
    cfg = _integrator_config(**kw, n_soft_state_planes=1, soft_quadratic=0.0, soft_linear=1e3)
    soft = LinearMPC(cfg).solve([0.0, 0.0], [1.0, 0.0], u_prev=[0.0, 0.0],
                                soft_state_planes=([[1.0, 0.0]], [0.5]))  # fmt: skip
    assert hard.ok and soft.ok
    np.testing.assert_allclose(soft.x, hard.x, atol=2e-3)  # exact penalty: same optimum
    assert soft.slack.max() <= 1e-3


def test_slack_of_a_soft_plane_far_away_is_zero_not_the_backoff():
    # The solver's back-off must not pull the slacks' bound e >= 0 in: every stage
    # would pay e = 3e-4 of penalty for nothing.
    cfg = _integrator_config(N=10, n_soft_state_planes=1)
    sol = LinearMPC(cfg).solve([0.0, 0.0], [1.0, 0.0], u_prev=[0.0, 0.0],
                               soft_state_planes=([[1.0, 0.0]], [5.0]))  # fmt: skip
    assert sol.ok and sol.slack is not None
    assert np.abs(sol.slack).max() <= 1e-6 < cfg.backoff


def test_violation_check_matches_scipys_product():
    import scipy.sparse as sp

    from crowdplan.tracking._mpc_qp import _violation

    rng = np.random.default_rng(3)
    A = sp.random(40, 25, density=0.2, random_state=4, format="csc")
    z = rng.normal(size=25)
    az = A @ z
    lo, hi = az - rng.uniform(-0.1, 1.0, 40), az + rng.uniform(-0.1, 1.0, 40)
    lo[::7], hi[::5] = -np.inf, np.inf
    expected = max(np.max(lo - az), np.max(az - hi), 0.0)
    assert _violation(A.indptr, A.indices, A.data, z, lo, hi) == expected
    assert expected > 0  # the draw has violated rows
    assert _violation(A.indptr, A.indices, A.data, z, lo - 2.0, hi + 2.0) == 0.0


def test_cost_is_J_at_the_returned_point():
    """``sol.cost`` against J written out with numpy, slack penalty included."""
    cfg = _integrator_config(
        A=np.eye(4), B=0.2 * np.vstack((np.eye(2), np.eye(2))),
        Q=np.diag([1.0, 2.0, 0.5, 0.5]), P=np.diag([10.0, 5.0, 1.0, 1.0]),
        R=np.array([[0.1, 0.02], [0.02, 0.3]]), n_state_planes=1, n_soft_state_planes=1,
        soft_quadratic=40.0, soft_linear=3.0,
    )  # fmt: skip
    ref = np.column_stack((np.linspace(0, 1, 9), np.full(9, 0.3), np.zeros(9), np.zeros(9)))
    soft = (np.array([[0.0, 0.0, 1.0, 0.0]]), np.array([0.05]))  # the second body wants x > 0.05
    sol = LinearMPC(cfg).solve(np.zeros(4), ref, soft_state_planes=soft)
    assert sol.ok and sol.slack is not None and sol.slack.max() > 1e-3
    e, u = sol.x - ref, sol.u
    J = sum(e[k] @ cfg.Q @ e[k] + u[k] @ cfg.R @ u[k] for k in range(cfg.N))
    J += e[-1] @ cfg.P @ e[-1] + 40.0 * sol.slack @ sol.slack + 3.0 * sol.slack.sum()
    assert sol.cost == pytest.approx(J, rel=1e-12)


def test_last_problem_is_the_data_given_padded_and_copied():
    cfg = _integrator_config(n_state_planes=3)
    H, h = np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([0.4, 0.3])
    G, g = np.array([[1.0, 1.0]]), np.array([0.6])
    mpc = LinearMPC(cfg)
    assert mpc.solve([0.0, 0.0], [1.0, 1.0], input_planes=(G, g), state_planes=(H, h)).ok
    H[0, 0] = 7.0  # the caller's arrays change after the call: the record must not
    prob = mpc.last_problem
    Hs, hs = prob.state_planes
    assert Hs.shape == (cfg.N, 3, 2) and hs.shape == (cfg.N, 3)
    np.testing.assert_array_equal(Hs[:, :2], np.broadcast_to([[1.0, 0.0], [0.0, 1.0]], (8, 2, 2)))
    np.testing.assert_array_equal(hs[:, :2], np.broadcast_to(h, (8, 2)))
    assert np.all(Hs[:, 2] == 0.0) and np.all(np.isinf(hs[:, 2]))
    np.testing.assert_array_equal(prob.input_planes[0], np.broadcast_to(G, (8, 1, 2)))


def test_backoff_pulls_inequalities_in_and_a_narrow_gap_to_its_middle():
    from crowdplan.tracking._mpc_qp import _tighten_kernel

    lo = np.array([-1.0, 0.0, -np.inf, 0.2, 1.0])
    hi = np.array([1.0, 0.0, 2.0, 0.2 + 1e-4, 1.0])
    pull = np.array([3e-4, 0.0, 3e-4, 3e-4, 3e-4])
    lo_t, hi_t = _tighten_kernel(lo, hi, pull)
    np.testing.assert_array_equal(lo_t, [-1.0 + 3e-4, 0.0, -np.inf, 0.2 + 5e-5, 1.0])
    np.testing.assert_array_equal(hi_t, [1.0 - 3e-4, 0.0, 2.0 - 3e-4, 0.2 + 5e-5, 1.0])


def test_rate_drift_shifts_the_later_stages_rate_limit():
    """``|u_k - u_{k-1} - d_k| <= du_max`` for k >= 1; stage 0 keeps ``|u_0 - u_prev|``."""
    cfg = _integrator_config(u_min=None, u_max=None, n_input_planes=0, R=1e-3 * np.eye(2))
    drift = np.tile([0.02, -0.01], (cfg.N - 1, 1))
    u_prev = np.array([0.0, 0.05])
    mpc = LinearMPC(cfg)
    sol = mpc.solve([0.0, 0.0], [10.0, 0.0], u_prev=u_prev, rate_drift=drift)
    assert sol.ok
    step = np.diff(sol.u, axis=0) - drift
    assert np.abs(step).max() <= 0.1 + 1e-4 and np.abs(sol.u[0] - u_prev).max() <= 0.1 + 1e-4
    # far from its reference, x's input grows at the shifted limit: 0.12 a step
    np.testing.assert_allclose(np.diff(sol.u[:4, 0]), 0.12, atol=1e-3)
    assert sol.u[0, 0] == pytest.approx(0.1, abs=1e-3)
    np.testing.assert_array_equal(mpc.last_problem.rate_drift, drift)


def test_ctrl_c_inside_osqp_is_an_interrupt_not_solver_trouble(monkeypatch):
    """OSQP catches SIGINT and returns OSQP_SIGINT; the tracker must not brake through it
    and carry on (the run went on and printed a result after Ctrl-C)."""
    import osqp

    mpc = LinearMPC(_integrator_config())
    assert mpc.solve(np.zeros(2), np.ones(2)).ok
    real = mpc._solver.solve

    def interrupted(**kw):
        res = real(**kw)
        res.info.status_val = osqp.SolverStatus.OSQP_SIGINT
        return res

    monkeypatch.setattr(mpc._solver, "solve", interrupted)
    with pytest.raises(KeyboardInterrupt):
        mpc.solve(np.zeros(2), np.ones(2))


def test_a_per_solve_rate_limit_replaces_the_configs():
    cfg = _integrator_config()
    mpc = LinearMPC(cfg)
    far = np.full(2, 10.0)
    slow = mpc.solve(np.zeros(2), far, u_prev=np.zeros(2))
    fast = LinearMPC(cfg).solve(np.zeros(2), far, u_prev=np.zeros(2), du_max=3 * cfg.du_max)
    assert slow.ok and fast.ok
    tol = 1e-3
    assert np.abs(slow.u[0]).max() <= cfg.du_max.max() + tol
    assert np.abs(fast.u[0]).max() > cfg.du_max.max() + tol  # the wider limit is used
    assert np.abs(np.diff(fast.u, axis=0)).max() <= 3 * cfg.du_max.max() + tol
    with pytest.raises(InvalidArgument, match="du_max must be >= 0"):
        mpc.solve(np.zeros(2), far, du_max=-cfg.du_max)
