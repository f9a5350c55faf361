"""The wheelchair's motion-primitive library: model, OCP, symmetry, cells, files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from crowdplan.core import InvalidArgument
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.maps.traversal import segment_integrals
from crowdplan.planners import primitives as P

TINY = P.LibraryConfig(
    lattice=P.LatticeSpec(spacing=0.2, resolution=0.05, n_headings=8, speeds=(0.0, 0.4)),
    rest_radius=1.5,
    move_radius=2.3,
    max_turn=1,
    intervals=12,
)


@pytest.fixture(scope="module")
def tiny() -> P.PrimitiveLibrary:
    return P.build_library(TINY, progress=False)


@pytest.fixture(scope="module")
def default() -> P.PrimitiveLibrary:
    return P.default_library()


def _rhs(_t, s, a, alpha):
    return [s[3] * math.cos(s[2]), s[3] * math.sin(s[2]), s[4], a, alpha]


def _ode_knots(lib: P.PrimitiveLibrary, p: int) -> np.ndarray:
    """Knots of primitive p re-integrated by an adaptive ODE solver (not the model code)."""
    n = lib.controls.shape[1]
    h = lib.duration[p] / n
    out = [lib.knots[p, 0].copy()]
    for a, alpha in lib.controls[p]:
        sol = solve_ivp(
            _rhs, (0, h), out[-1], method="DOP853", rtol=1e-12, atol=1e-12, args=(a, alpha)
        )
        out.append(sol.y[:, -1])
    return np.array(out)


def _lattice_end(lib: P.PrimitiveLibrary, p: int) -> np.ndarray:
    """The end state that the key of primitive p claims, from the lattice alone."""
    lat = lib.config.lattice
    _, _, di, dj, kb, vb = lib.keys[p]
    return np.array(
        [di * lat.spacing, dj * lat.spacing, lat.heading_angles[kb], lat.speeds[vb], 0.0]
    )


def _end_error(lib: P.PrimitiveLibrary, p: int, end: np.ndarray) -> float:
    want = _lattice_end(lib, p)
    d = np.abs(end - want)
    d[2] = abs((end[2] - want[2] + math.pi) % (2 * math.pi) - math.pi)
    return float(d.max())


def _check_limits(lib: P.PrimitiveLibrary, p: int, knots: np.ndarray) -> None:
    m = lib.config.model
    tol = P.LIMIT_TOLERANCE
    assert np.all(knots[:, 3] <= m.v_max + tol) and np.all(knots[:, 3] >= m.v_min - tol)
    assert np.all(np.abs(knots[:, 4]) <= m.omega_max + tol)
    assert np.all(np.abs(lib.controls[p, :, 0]) <= m.a_max)
    assert np.all(np.abs(lib.controls[p, :, 1]) <= m.alpha_max)


# ------------------------------------------------------------------- model
def test_exact_step_matches_adaptive_ode_solver():
    rng = np.random.default_rng(3)
    for _ in range(20):
        start = np.array([0.3, -0.2, rng.uniform(-3, 3), rng.uniform(0, 0.55), rng.uniform(-1, 1)])
        controls = np.column_stack([rng.uniform(-0.2, 0.2, 10), rng.uniform(-1, 1, 10)])
        duration = rng.uniform(1.0, 10.0)
        ours = P.integrate_controls(start, controls, duration)
        s = start.copy()
        for k, (a, alpha) in enumerate(controls):
            s = solve_ivp(
                _rhs,
                (0, duration / 10),
                s,
                method="DOP853",
                rtol=1e-12,
                atol=1e-12,
                args=(a, alpha),
            ).y[:, -1]
            np.testing.assert_allclose(ours[k + 1], s, rtol=0, atol=1e-9)


def test_substeps_lie_on_the_knot_trajectory():
    controls = np.array([[0.1, 0.5], [0.0, -0.5], [-0.1, 0.0]])
    knots = P.integrate_controls([0, 0, 0.3, 0.1, 0.0], controls, 3.0)
    dense = P.integrate_controls([0, 0, 0.3, 0.1, 0.0], controls, 3.0, substeps=4)
    np.testing.assert_allclose(dense[::4], knots, rtol=0, atol=1e-14)


# ---------------------------------------------------------------- lattice
def test_heading_set_is_closed_under_the_square_symmetries():
    for n in (4, 8, 16):
        lat = P.LatticeSpec(n_headings=n)
        perms = P._heading_permutations(lat)
        assert all(sorted(row) == list(range(n)) for row in perms.tolist())
        # angles of the integer vectors are the stored angles
        vec = lat.heading_vectors
        np.testing.assert_allclose(np.arctan2(vec[:, 1], vec[:, 0]) % (2 * np.pi),
                                   lat.heading_angles % (2 * np.pi), atol=1e-15)  # fmt: skip


def test_neighbourhood_is_invariant_under_the_symmetries():
    keys = P.enumerate_targets(P.LibraryConfig())
    perm = P._heading_permutations(P.LatticeSpec())
    want = set(map(tuple, keys.tolist()))
    for g in range(8):
        assert set(map(tuple, P._transform_keys(keys, g, perm).tolist())) == want
    reps = P._orbit_representatives(keys, P.LatticeSpec())
    assert len(keys) / 8 <= len(reps) < len(keys) / 6


def test_spacing_must_be_a_multiple_of_the_resolution():
    with pytest.raises(InvalidArgument, match="integer multiple"):
        P.LatticeSpec(spacing=0.3, resolution=0.0504)
    assert P.LatticeSpec(spacing=0.3, resolution=0.1).cells_per_step == 3
    with pytest.raises(InvalidArgument, match="n_headings"):
        P.LatticeSpec(n_headings=12)
    with pytest.raises(InvalidArgument, match="speeds"):
        P.LatticeSpec(speeds=(0.5,))


# -------------------------------------------------------------------- OCP
@pytest.mark.parametrize("which, steps", [("tiny", 1), ("default", 3)])
def test_straight_rest_to_rest_primitive_is_bracketed_by_known_bounds(which, steps, request):
    # Any rest-to-rest motion over d needs T >= 2 sqrt(d / a_max); the bang-bang
    # profile (+a_max then -a_max over half the intervals each) is feasible
    # (its peak speed sqrt(d a_max) is below v_max here).
    lib = request.getfixturevalue(which)
    m = lib.config.model
    k = np.flatnonzero((lib.keys == [0, 0, steps, 0, 0, 0]).all(axis=1))
    assert len(k) == 1
    d = steps * lib.config.lattice.spacing
    assert math.sqrt(d * m.a_max) < m.v_max
    t_bang = 2 * math.sqrt(d / m.a_max)
    j_bang = t_bang + m.w_a * m.a_max**2 * t_bang
    assert t_bang - 1e-9 <= lib.cost[k[0]] <= j_bang + 1e-9
    assert lib.duration[k[0]] >= t_bang - 1e-9


def test_turn_on_the_spot_stays_in_its_cell(tiny):
    turns = np.flatnonzero((tiny.keys[:, 2] == 0) & (tiny.keys[:, 3] == 0))
    assert len(turns) == 8 * 7  # every heading to every other heading
    for p in turns[:5]:
        np.testing.assert_allclose(tiny.knots[p, :, :2], 0.0, atol=1e-12)
        assert np.all(np.abs(tiny.knots[p, :, 3]) <= 1e-9)
        cells = tiny.touch_cells[tiny.touch_ptr[p] : tiny.touch_ptr[p + 1]]
        assert cells.tolist() == [[0, 0]]


@pytest.mark.parametrize("which", ["tiny", "default"])
def test_every_primitive_reintegrates_onto_its_lattice_states(which, request):
    """Kinodynamic truth: controls -> end state within 1e-6 of the lattice, limits hold."""
    lib = request.getfixturevalue(which)
    worst = 0.0
    for p in range(lib.n_primitives):
        knots = P.integrate_controls(lib.knots[p, 0], lib.controls[p], lib.duration[p])
        worst = max(worst, _end_error(lib, p, knots[-1]))
        _check_limits(lib, p, knots)
        np.testing.assert_allclose(knots[:-1], lib.knots[p, :-1], rtol=0, atol=1e-9)
    assert worst < P.END_TOLERANCE
    # an independent adaptive integrator on a sample of primitives, images included
    rng = np.random.default_rng(0)
    for p in rng.choice(lib.n_primitives, 40, replace=False):
        assert _end_error(lib, p, _ode_knots(lib, p)[-1]) < P.END_TOLERANCE
    # the start state is the lattice state of the key
    lat = lib.config.lattice
    np.testing.assert_array_equal(lib.knots[:, 0, :2], 0.0)
    np.testing.assert_allclose(lib.knots[:, 0, 2], lat.heading_angles[lib.keys[:, 0]], atol=1e-15)
    np.testing.assert_array_equal(lib.knots[:, 0, 3], np.asarray(lat.speeds)[lib.keys[:, 1]])


def test_costs_and_lengths_follow_from_the_controls(default):
    lib = default
    m = lib.config.model
    n = lib.controls.shape[1]
    h = lib.duration / n
    effort = (m.w_a * lib.controls[..., 0] ** 2 + m.w_alpha * lib.controls[..., 1] ** 2).sum(1)
    np.testing.assert_allclose(lib.cost, lib.duration + h * effort, rtol=1e-14)
    dense = P.integrate_controls(lib.knots[7, 0], lib.controls[7], lib.duration[7], 64)
    chord = np.linalg.norm(np.diff(dense[:, :2], axis=0), axis=1).sum()
    assert lib.length[7] == pytest.approx(chord, rel=1e-6)
    # displacement <= length <= v_max * T
    disp = np.hypot(*(lib.keys[:, 2:4] * lib.config.lattice.spacing).T)
    assert np.all(disp <= lib.length + 1e-9)
    assert np.all(lib.length <= m.v_max * lib.duration + 1e-9)


# ------------------------------------------------------------------ cells
def test_images_carry_the_cells_of_their_own_trajectories(default):
    lib = default
    rng = np.random.default_rng(1)
    n = lib.controls.shape[1]
    for p in rng.choice(np.flatnonzero(lib.sym > 0), 60, replace=False):
        dense = P.integrate_controls(lib.knots[p, 0], lib.controls[p], lib.duration[p], 8)
        dense[-1] = lib.knots[p, -1]
        touch, cells, lens = P._primitive_cells(dense, lib.config, lib.duration[p] / (8 * n))
        stored_t = lib.touch_cells[lib.touch_ptr[p] : lib.touch_ptr[p + 1]]
        assert set(map(tuple, stored_t.tolist())) == set(map(tuple, touch.tolist()))
        sl = slice(lib.centre_ptr[p], lib.centre_ptr[p + 1])
        stored = dict(zip(map(tuple, lib.centre_cells[sl].tolist()), lib.centre_len[sl]))
        fresh = dict(zip(map(tuple, cells.tolist()), lens))
        assert stored.keys() == fresh.keys()
        for key, value in fresh.items():
            assert stored[key] == pytest.approx(value, abs=1e-12)


def test_centre_cells_give_the_crowd_integral_along_the_trajectory(default):
    lib = default
    res = lib.config.lattice.resolution
    rng = np.random.default_rng(2)
    field = rng.uniform(0, 1, (120, 120))
    c = 60  # start cell
    n = lib.controls.shape[1]
    for p in rng.choice(lib.n_primitives, 30, replace=False):
        sl = slice(lib.centre_ptr[p], lib.centre_ptr[p + 1])
        cells = lib.centre_cells[sl] + c
        ours = float((field[cells[:, 1], cells[:, 0]] * lib.centre_len[sl]).sum())
        dense = P.integrate_controls(lib.knots[p, 0], lib.controls[p], lib.duration[p], 8)
        uv = dense[:, :2] / res + c + 0.5
        ref = float(segment_integrals(field, uv[:-1], uv[1:]).sum()) * res
        assert ours == pytest.approx(ref, rel=1e-9, abs=1e-12)
        # the supercover contains every traversed cell
        touch = lib.touch_cells[lib.touch_ptr[p] : lib.touch_ptr[p + 1]]
        assert set(map(tuple, lib.centre_cells[sl].tolist())) <= set(map(tuple, touch.tolist()))
        assert n == 20


# ------------------------------------------------------------------- files
def test_save_and_load_round_trip(tiny, tmp_path):
    path = tiny.save(tmp_path / "tiny.npz")
    back = P.load_library(path, expect=TINY)
    assert back.config == TINY
    np.testing.assert_array_equal(back.keys, tiny.keys)
    np.testing.assert_array_equal(back.knots, tiny.knots)
    np.testing.assert_array_equal(back.touch_cells, tiny.touch_cells)
    np.testing.assert_array_equal(back.centre_len, tiny.centre_len)
    with np.load(path, allow_pickle=False) as z:
        assert len(z["keys"]) == tiny.n_stored < tiny.n_primitives
        meta = json.loads(str(z["meta"]))
    assert meta["version"] == P.FORMAT_VERSION
    assert meta["config"]["lattice"]["resolution"] == 0.05


def test_library_for_another_model_or_version_is_refused(tiny, tmp_path):
    path = tiny.save(tmp_path / "tiny.npz")
    other = P.LibraryConfig(
        model=P.UnicycleModel(a_max=0.3), lattice=TINY.lattice, rest_radius=1.5,
        move_radius=2.3, max_turn=1, intervals=12,
    )  # fmt: skip
    with pytest.raises(P.LibraryMismatch, match=r"model\.a_max: file 0\.2, expected 0\.3"):
        P.load_library(path, expect=other)
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(str(data["meta"]))
    meta["version"] = P.FORMAT_VERSION + 1
    data["meta"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "future.npz", **data)
    with pytest.raises(P.LibraryMismatch, match="format version 2"):
        P.load_library(tmp_path / "future.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(P.LibraryMismatch, match="not a primitive library"):
        P.load_library(tmp_path / "junk.npz")
    with pytest.raises(P.LibraryMismatch, match="does not exist"):
        P.load_library(tmp_path / "missing.npz")


def test_library_for_another_resolution_is_refused(default):
    grid = OccupancyGrid(np.zeros((10, 10), np.int8), resolution=0.1, name="coarse")
    with pytest.raises(P.LibraryMismatch, match=r"resolution 0\.05 m, map coarse has 0\.1 m"):
        default.check_grid(grid)
    default.check_grid(OccupancyGrid(np.zeros((10, 10), np.int8), resolution=0.05))


def test_shipped_library_is_small_and_complete(default):
    assert P.DEFAULT_LIBRARY_PATH.stat().st_size < 5_000_000
    assert default.config == P.LibraryConfig()
    # every shape can start and end primitives, and can turn on the spot at rest
    lat = default.config.lattice
    for s in range(lat.n_shapes):
        assert len(default.outgoing(s)) > 50 and len(default.incoming(s)) > 50
    rest_turns = (default.keys[:, 2] == 0) & (default.keys[:, 3] == 0)
    assert rest_turns.sum() == lat.n_headings * (lat.n_headings - 1)
