"""Motion-primitive library of the wheelchair for RRT*-MP and lattice A*.

A primitive is an optimal trajectory of the wheelchair between two states of a
lattice, solved offline with CasADi and IPOPT; online planners only translate
primitives and index the map with their precomputed cells.

Model: a second-order unicycle, state ``(x, y, theta, v, omega)``, input
``(a, alpha)``::

    x' = v cos(theta),  y' = v sin(theta),  theta' = omega,  v' = a,  omega' = alpha

with ``0 <= v <= 0.55`` m/s (forward only; turning on the spot is ``v = 0``),
``|omega| <= 1`` rad/s, ``|a| <= 0.2`` m/s^2, ``|alpha| <= 1`` rad/s^2
(:class:`UnicycleModel`).  Controls are piecewise constant on ``N`` intervals of
a free duration ``T``; :func:`integrate_controls` is the exact step (closed form
in ``v``, ``omega``, ``theta``; 6-point Gauss-Legendre for the position).  Cost
``J = integral of (1 + w_a a^2 + w_alpha alpha^2) dt``; each OCP is solved by
IPOPT from two initial guesses and accepted only if its re-integration ends
within 1e-6 of the lattice state with every limit kept.

Lattice (:class:`LatticeSpec`): positions on a grid of ``spacing`` (0.3 m by
default, an integer number of map cells) anchored at the centre of cell (0, 0);
16 headings of rational slope; speeds ``(0, 0.5)`` m/s.  One primitive per orbit
of the square's 8 symmetries is solved and stored; the rest are made when the
library is loaded.  Each primitive carries the cells its centreline touches
(for the collision test against :meth:`Problem.blocked`) and the cells and
lengths it traverses (for the crowd cost).  Files are ``.npz`` with a JSON
``meta`` that loading checks (:class:`LibraryMismatch`).

The model, the OCP, the lattice, the neighbourhood, the symmetry and the file
format in full: ``docs/design/primitives-and-lattice.md``; the model, lattice and settings
themselves are :mod:`crowdplan.planners.primitive_spec` (re-exported here).

Examples
--------
>>> lat = LatticeSpec(spacing=0.3, resolution=0.05)
>>> lat.cells_per_step, lat.n_shapes
(6, 32)
>>> lat.heading_angles[:3].round(4).tolist()
[0.0, 0.4636, 0.7854]
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from crowdplan.core import InvalidArgument
from crowdplan.fileio import atomic_write_bytes
from crowdplan.maps.grid import OccupancyGrid
from crowdplan.maps.traversal import touched_cells, traversed_cells
from crowdplan.planners.primitive_spec import (
    _BOUND_MARGIN,
    _CELL_SUBSAMPLES,
    _D4,
    _SLIVER_M,
    END_TOLERANCE,
    LIMIT_TOLERANCE,
    LatticeSpec,
    LibraryConfig,
    LibraryMismatch,
    UnicycleModel,
    _heading_permutations,
    _limits_ok,
    _orbit_representatives,
    _step,
    _transform_keys,
    _wrap_steps,
    enumerate_targets,
    integrate_controls,
)

# The spec's public names are re-exported: a library user needs one import.
__all__ = [
    "DEFAULT_LIBRARY_PATH",
    "END_TOLERANCE",
    "FORMAT_VERSION",
    "LIMIT_TOLERANCE",
    "LatticeSpec",
    "LibraryConfig",
    "LibraryMismatch",
    "PrimitiveLibrary",
    "UnicycleModel",
    "build_library",
    "cache_path",
    "cached_library",
    "default_library",
    "enumerate_targets",
    "get_library",
    "integrate_controls",
    "load_library",
]

FORMAT_VERSION = 1
DEFAULT_LIBRARY_PATH = Path(__file__).resolve().parent / "data" / "rrtstar_mp_default.npz"


class _OcpSolver:
    """One CasADi/IPOPT multiple-shooting NLP, reused for every primitive of a library."""

    def __init__(self, config: LibraryConfig) -> None:
        import casadi as ca

        m, n = config.model, config.intervals
        self.config = config
        T = ca.SX.sym("T")
        U = ca.SX.sym("U", 2, n)
        X = ca.SX.sym("X", 5, n + 1)
        p = ca.SX.sym("p", 10)  # start state (5), end state (5)
        h = T / n
        g = [X[:, 0] - p[0:5]]
        effort = 0
        for k in range(n):
            nxt = _step(tuple(X[i, k] for i in range(5)), U[0, k], U[1, k], h, ca.cos, ca.sin)
            g.append(X[:, k + 1] - ca.vertcat(*nxt))
            effort += m.w_a * U[0, k] ** 2 + m.w_alpha * U[1, k] ** 2
        g.append(X[:, n] - p[5:10])
        w = ca.vertcat(T, ca.reshape(U, -1, 1), ca.reshape(X, -1, 1))
        nlp = {"x": w, "p": p, "f": T + h * effort, "g": ca.vertcat(*g)}
        opts = {
            "print_time": False,
            "error_on_fail": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-10,
            "ipopt.constr_viol_tol": 1e-10,
            "ipopt.max_iter": 400,
            "ipopt.bound_relax_factor": 0.0,
            "ipopt.mu_strategy": "adaptive",
        }
        self.solver = ca.nlpsol("primitive", "ipopt", nlp, opts)
        self.n = n
        vm = m.v_max * (1 - _BOUND_MARGIN)
        wm = m.omega_max * (1 - _BOUND_MARGIN)
        lx = np.array([-np.inf, -np.inf, -np.inf, m.v_min, -wm])
        ux = np.array([np.inf, np.inf, np.inf, vm, wm])
        lu = np.array([-m.a_max, -m.alpha_max])
        self.lbx = np.concatenate([[1e-3], np.tile(lu, n), np.tile(lx, n + 1)])
        self.ubx = np.concatenate([[config.max_duration], np.tile(-lu, n), np.tile(ux, n + 1)])
        self.ng = 5 * (n + 2)

    def _guesses(self, x0: NDArray, x1: NDArray) -> list[NDArray]:
        m, n = self.config.model, self.n
        dx, dy = x1[0] - x0[0], x1[1] - x0[1]
        dist = math.hypot(dx, dy)
        dth = x1[2] - x0[2]
        t = max(
            2.0 * dist / m.v_max + abs(x1[3] - x0[3]) / m.a_max,
            2.0 * math.sqrt(abs(dth) / m.alpha_max) + abs(dth) / m.omega_max,
            1.0,
        )
        s = np.linspace(0.0, 1.0, n + 1)
        vmid = min(0.7 * m.v_max, 1.5 * dist / t)
        v = np.interp(s, [0, 0.25, 0.75, 1], [x0[3], vmid, vmid, x1[3]]) if dist else 0 * s
        straight = np.column_stack(
            [x0[0] + s * dx, x0[1] + s * dy, x0[2] + s * dth, v, np.full(n + 1, dth / t)]
        )
        guesses = [straight]
        if dist > 0:
            # turn towards the target, drive, turn to the final heading
            head = x0[2] + _angle_diff(math.atan2(dy, dx), x0[2])
            ths = np.interp(s, [0, 0.25, 0.75, 1], [x0[2], head, head, x1[2]])
            ps = np.interp(s, [0, 0.25, 0.75, 1], [0, 0, 1, 1])
            tgt = np.column_stack(
                [x0[0] + ps * dx, x0[1] + ps * dy, ths, v, np.gradient(ths, s) / t]
            )
            guesses.append(tgt)
        out = []
        for states in guesses:
            states[:, 3] = np.clip(states[:, 3], m.v_min, m.v_max * 0.99)
            states[:, 4] = np.clip(states[:, 4], -m.omega_max * 0.99, m.omega_max * 0.99)
            out.append(np.concatenate([[t], np.zeros(2 * n), states.ravel()]))
        return out

    def solve(self, x0: NDArray, x1: NDArray) -> tuple[float, NDArray] | None:
        """Best converged (duration, controls (N, 2)) from ``x0`` to ``x1``, or None."""
        best = None
        p = np.concatenate([x0, x1])
        for w0 in self._guesses(x0, x1):
            sol = self.solver(x0=w0, p=p, lbx=self.lbx, ubx=self.ubx, lbg=0, ubg=0)
            if not self.solver.stats()["success"]:
                continue
            w = np.asarray(sol["x"]).ravel()
            f = float(sol["f"])
            if best is None or f < best[0]:
                best = (f, float(w[0]), w[1 : 1 + 2 * self.n].reshape(self.n, 2))
        return None if best is None else (best[1], best[2])


def _angle_diff(a: float, b: float) -> float:
    """a - b wrapped to [-pi, pi)."""
    return (a - b + math.pi) % (2 * math.pi) - math.pi


# ------------------------------------------------------------ build workers
_WORKER: _OcpSolver | None = None


def _worker_init(config_dict: dict[str, Any]) -> None:
    global _WORKER
    _WORKER = _OcpSolver(LibraryConfig.from_dict(config_dict))


def _solve_key(key: Sequence[int]) -> tuple[tuple[int, ...], float, NDArray] | None:
    """Solve, re-integrate and accept or reject the primitive of one key."""
    assert _WORKER is not None
    cfg = _WORKER.config
    x0, x1 = _key_states(cfg, np.asarray(key))
    found = _WORKER.solve(x0, x1)
    if found is None:
        return None
    duration, controls = found
    knots = integrate_controls(x0, controls, duration)
    if np.max(np.abs(knots[-1] - x1)) >= END_TOLERANCE or not _limits_ok(
        knots, controls, cfg.model
    ):
        return None
    return tuple(int(k) for k in key), duration, controls


def _key_states(cfg: LibraryConfig, key: NDArray[np.int64]) -> tuple[NDArray, NDArray]:
    """Start and end states ``(x, y, theta, v, 0)`` of a key, start at the origin.

    The end heading is the start heading plus the wrapped heading change, so
    theta is continuous along the primitive.
    """
    lat = cfg.lattice
    ang = lat.heading_angles
    ka, va, di, dj, kb, vb = (int(k) for k in key)
    th0 = float(ang[ka])
    th1 = th0 + _angle_diff(float(ang[kb]), th0)
    if di == 0 and dj == 0 and _wrap_steps(kb - ka, lat.n_headings) == lat.n_headings // 2:
        th1 = th0 + math.pi  # a half turn on the spot: counter-clockwise by convention
    x0 = np.array([0.0, 0.0, th0, lat.speeds[va], 0.0])
    x1 = np.array([di * lat.spacing, dj * lat.spacing, th1, lat.speeds[vb], 0.0])
    return x0, x1


# ------------------------------------------------------------------- cells
def _primitive_cells(
    samples: NDArray[np.float64], cfg: LibraryConfig, dt: float
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Touched cells, traversed cells and their lengths (m) of a sampled primitive.

    ``samples`` (K, 5) are relative to the start point, which is the centre of
    cell (0, 0); ``dt`` is the time between samples.
    """
    res = cfg.lattice.resolution
    uv = samples[:, :2] / res + 0.5
    sag = cfg.model.v_max * cfg.model.omega_max * dt * dt / 8.0 / res
    eps = sag + 1e-9
    touch = [touched_cells(uv[k], uv[k + 1], eps) for k in range(len(uv) - 1)]
    touch_all = np.unique(np.vstack(touch), axis=0)
    pieces = [traversed_cells(uv[k], uv[k + 1]) for k in range(len(uv) - 1)]
    cells = np.vstack([c for c, _ in pieces])
    lens = np.concatenate([ln for _, ln in pieces]) * res
    uniq, inv = np.unique(cells, axis=0, return_inverse=True)
    total = np.bincount(inv.ravel(), weights=lens, minlength=len(uniq))
    # A centreline through a cell corner leaves round-off slivers in the cells
    # beside it, which differ between a primitive and its mirror image: drop them.
    keep = total > _SLIVER_M
    if not keep.any():  # a turn on the spot: its one cell, length 0
        keep = np.arange(len(uniq)) == 0
    return touch_all, uniq[keep], total[keep]


# ------------------------------------------------------------------ library
@dataclass(frozen=True, eq=False)
class PrimitiveLibrary:
    """A loaded library: every primitive (orbit representatives and their images).

    Array attributes are indexed by primitive id ``p`` (``P`` in all):
    ``keys (P, 6)`` as in :func:`enumerate_targets`, ``start_shape`` and
    ``end_shape`` (P,), ``duration``, ``cost`` (the OCP cost J), ``length``
    (metres) (P,), ``controls (P, N, 2)``, ``knots (P, N + 1, 5)`` relative to
    the start point (``theta`` absolute and continuous), and the cells in CSR
    form: ``touch_cells[touch_ptr[p]:touch_ptr[p + 1]]`` and likewise
    ``centre_cells``/``centre_len`` with ``centre_ptr`` (offsets ``(dx, dy)``
    in map cells from the start cell). ``rep`` (P,) is the index of the
    stored representative and ``sym`` (P,) the D4 element that maps it.

    Examples
    --------
    >>> lib = default_library()
    >>> lib.config.lattice.spacing, lib.n_primitives > 1000
    (0.3, True)
    >>> p = int(lib.outgoing(0)[0])
    >>> bool(np.allclose(lib.knots[p, -1, :2], lib.keys[p, 2:4] * 0.3, atol=1e-12))
    True
    """

    config: LibraryConfig
    keys: NDArray[np.int64]
    duration: NDArray[np.float64]
    cost: NDArray[np.float64]
    length: NDArray[np.float64]
    controls: NDArray[np.float64]
    knots: NDArray[np.float64]
    touch_ptr: NDArray[np.int64]
    touch_cells: NDArray[np.int64]
    centre_ptr: NDArray[np.int64]
    centre_cells: NDArray[np.int64]
    centre_len: NDArray[np.float64]
    rep: NDArray[np.int64]
    sym: NDArray[np.int64]
    build_seconds: float = float("nan")
    _index: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        ns = self.config.lattice.n_speeds
        start = self.keys[:, 0] * ns + self.keys[:, 1]
        end = self.keys[:, 4] * ns + self.keys[:, 5]
        n_shapes = self.config.lattice.n_shapes
        self._index["start"] = start
        self._index["end"] = end
        self._index["out"] = [np.flatnonzero(start == s) for s in range(n_shapes)]
        self._index["in"] = [np.flatnonzero(end == s) for s in range(n_shapes)]
        for arr in self._arrays():
            arr.setflags(write=False)

    def _arrays(self) -> list[NDArray]:
        values = (getattr(self, f.name) for f in dataclasses.fields(self))
        return [v for v in values if isinstance(v, np.ndarray)]

    # ---- indices
    @property
    def n_primitives(self) -> int:
        """Number of primitives, images included."""
        return len(self.keys)

    @property
    def n_stored(self) -> int:
        """Number of orbit representatives (the problems solved and stored)."""
        return int(np.sum(self.sym == 0))

    @property
    def start_shape(self) -> NDArray[np.int64]:
        """Start shape of each primitive (P,)."""
        return self._index["start"]

    @property
    def end_shape(self) -> NDArray[np.int64]:
        """End shape of each primitive (P,)."""
        return self._index["end"]

    def outgoing(self, shape: int) -> NDArray[np.int64]:
        """Ids of the primitives that start in ``shape`` (the forward template)."""
        return self._index["out"][shape]

    def incoming(self, shape: int) -> NDArray[np.int64]:
        """Ids of the primitives that end in ``shape`` (the backward template)."""
        return self._index["in"][shape]

    def max_cell_offset(self) -> int:
        """Largest ``|dx|`` or ``|dy|`` of any cell of any primitive."""
        return int(np.abs(self.touch_cells).max(initial=0))

    def nbytes(self) -> int:
        """Memory held by the arrays."""
        return sum(a.nbytes for a in self._arrays())

    # ---- trajectories
    def start_state(self, prim: int) -> NDArray[np.float64]:
        """Start state ``(0, 0, theta, v, 0)`` of primitive ``prim``."""
        return self.knots[prim, 0].copy()

    def sample(self, prim: int, substeps: int = 4) -> NDArray[np.float64]:
        """Dense states (N * substeps + 1, 5) of primitive ``prim``, relative to its start."""
        out = integrate_controls(
            self.knots[prim, 0], self.controls[prim], self.duration[prim], substeps
        )
        out[-1] = self.knots[prim, -1]  # the exact lattice state
        return out

    # ---- checks
    def check_grid(self, grid: OccupancyGrid) -> None:
        """Raise :class:`LibraryMismatch` unless the library's cells fit ``grid``'s resolution."""
        res = self.config.lattice.resolution
        if abs(grid.resolution - res) > 1e-9 * res:
            raise LibraryMismatch(
                f"primitive library was built for map resolution {res:g} m, map "
                f"{grid.name or '(unnamed)'} has {grid.resolution:g} m; build a library for it "
                f"with `crowdplan primitives build --resolution {grid.resolution:g}` (the lattice "
                "spacing must be an integer multiple of the resolution)"
            )

    # ---- files
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the stored representatives as ``.npz`` (whole or not at all)."""
        reps = np.flatnonzero(self.sym == 0)
        tp, tc = _csr_subset(self.touch_ptr, self.touch_cells, reps)
        cp, cc = _csr_subset(self.centre_ptr, self.centre_cells, reps)
        _, cl = _csr_subset(self.centre_ptr, self.centre_len, reps)
        meta = {
            "format": "crowdplan-primitive-library",
            "version": FORMAT_VERSION,
            "config": self.config.to_dict(),
            "build_seconds": self.build_seconds,
        }
        buf = io.BytesIO()
        np.savez_compressed(
            buf,
            meta=np.array(json.dumps(meta)),
            keys=self.keys[reps].astype(np.int16),
            duration=self.duration[reps],
            controls=self.controls[reps],
            knots=self.knots[reps],
            touch_ptr=tp.astype(np.int32),
            touch_cells=tc.astype(np.int16),
            centre_ptr=cp.astype(np.int32),
            centre_cells=cc.astype(np.int16),
            centre_len=cl,
        )
        return atomic_write_bytes(path, buf.getvalue())


def _csr_subset(ptr: NDArray, values: NDArray, rows: NDArray) -> tuple[NDArray, NDArray]:
    counts = ptr[rows + 1] - ptr[rows]
    new_ptr = np.concatenate([[0], np.cumsum(counts)])
    idx = np.repeat(ptr[rows] - new_ptr[:-1], counts) + np.arange(new_ptr[-1])
    return new_ptr.astype(np.int64), values[idx]


def _cost_of(cfg: LibraryConfig, duration: NDArray, controls: NDArray) -> NDArray[np.float64]:
    """OCP cost J of primitives (P,) with controls (P, N, 2)."""
    m = cfg.model
    h = duration / controls.shape[1]
    eff = (m.w_a * controls[..., 0] ** 2 + m.w_alpha * controls[..., 1] ** 2).sum(axis=1)
    return duration + h * eff


def _length_of(duration: NDArray, controls: NDArray, knots: NDArray) -> NDArray[np.float64]:
    """Arc length of primitives: the integral of v >= 0, linear on each interval."""
    h = (duration / controls.shape[1])[:, None]
    v = knots[:, :-1, 3]
    return np.abs(v * h + 0.5 * controls[..., 0] * h * h).sum(axis=1)


def _expand(
    cfg: LibraryConfig,
    keys: NDArray[np.int64],
    duration: NDArray[np.float64],
    controls: NDArray[np.float64],
    knots: NDArray[np.float64],
    touch: tuple[NDArray, NDArray],
    centre: tuple[NDArray, NDArray, NDArray],
    build_seconds: float = float("nan"),
) -> PrimitiveLibrary:
    """The full library from orbit representatives: add the images under D4."""
    perm = _heading_permutations(cfg.lattice)
    ang = cfg.lattice.heading_angles
    seen: dict[tuple[int, ...], int] = {}
    reps, syms = [], []
    for g in range(8):
        img = _transform_keys(keys, g, perm)
        for r, row in enumerate(map(tuple, img.tolist())):
            if row not in seen:
                seen[row] = len(reps)
                reps.append(r)
                syms.append(g)
    rep = np.array(reps, dtype=np.int64)
    sym = np.array(syms, dtype=np.int64)
    mats = np.stack(_D4)[sym].astype(np.float64)  # (P, 2, 2)
    det = np.round(np.linalg.det(mats)).astype(np.float64)  # +1 rotations, -1 reflections
    new_keys = np.array(list(seen), dtype=np.int64)
    ctrl = controls[rep].copy()
    ctrl[..., 1] *= det[:, None]
    kn = knots[rep].copy()
    kn[..., :2] = np.einsum("pij,pkj->pki", mats, knots[rep][..., :2])
    rel = knots[rep][..., 2] - knots[rep][..., :1, 2]
    kn[..., 2] = ang[new_keys[:, 0]][:, None] + det[:, None] * rel
    kn[..., 4] *= det[:, None]
    # the end knots are lattice states: set them from the keys, exactly
    kn[:, -1, :2] = new_keys[:, 2:4] * cfg.lattice.spacing
    cells = []
    for ptr, vals in (touch, centre[:2]):
        new_ptr, new_vals = _csr_subset(ptr.astype(np.int64), vals.astype(np.int64), rep)
        owner = np.repeat(np.arange(len(rep)), np.diff(new_ptr))
        new_vals = np.einsum("pij,pj->pi", np.stack(_D4)[sym][owner], new_vals)
        cells.append((new_ptr, new_vals))
    _, clen = _csr_subset(centre[0].astype(np.int64), centre[2], rep)
    dur = duration[rep].copy()
    return PrimitiveLibrary(
        config=cfg,
        keys=new_keys,
        duration=dur,
        cost=_cost_of(cfg, dur, ctrl),
        length=_length_of(dur, ctrl, kn),
        controls=ctrl,
        knots=kn,
        touch_ptr=cells[0][0],
        touch_cells=cells[0][1],
        centre_ptr=cells[1][0],
        centre_cells=cells[1][1],
        centre_len=clen,
        rep=rep,
        sym=sym,
        build_seconds=build_seconds,
    )


def build_library(
    config: LibraryConfig | None = None, progress: bool = True, workers: int = 1
) -> PrimitiveLibrary:
    """Solve the OCP of every orbit representative and assemble the library.

    Parameters
    ----------
    config : LibraryConfig, optional
        Model, lattice and neighbourhood (default: :class:`LibraryConfig`).
    progress : bool
        Show a tqdm progress bar on stderr.
    workers : int
        Processes that solve problems in parallel (each builds its own solver).

    Returns
    -------
    PrimitiveLibrary
        Problems without an accepted solution are left out (with all their
        images); ``build_seconds`` records the wall time.
    """
    import time

    from tqdm import tqdm

    cfg = config if config is not None else LibraryConfig()
    if workers < 1:
        raise InvalidArgument(f"workers must be >= 1, got {workers}")
    t0 = time.perf_counter()
    reps = _orbit_representatives(enumerate_targets(cfg), cfg.lattice)
    bar = tqdm(total=len(reps), desc="primitives", unit="ocp", disable=not progress)
    results = []
    if workers == 1:
        _worker_init(cfg.to_dict())
        for key in reps:
            results.append(_solve_key(key))
            bar.update()
    else:
        with ProcessPoolExecutor(
            workers, initializer=_worker_init, initargs=(cfg.to_dict(),)
        ) as ex:
            for res in ex.map(_solve_key, reps, chunksize=8):
                results.append(res)
                bar.update()
    bar.close()
    return _assemble(cfg, [r for r in results if r is not None], time.perf_counter() - t0)


def _assemble(
    cfg: LibraryConfig, solved: Iterable[tuple[tuple[int, ...], float, NDArray]], seconds: float
) -> PrimitiveLibrary:
    """Knots, cells and images of the solved representatives."""
    solved = list(solved)
    if not solved:
        raise InvalidArgument("no primitive of the library could be solved")
    keys = np.array([k for k, _, _ in solved], dtype=np.int64)
    duration = np.array([d for _, d, _ in solved])
    controls = np.stack([c for _, _, c in solved])
    knots, touch, centre = [], [], []
    n = cfg.intervals
    for key, dur, ctrl in solved:
        x0, x1 = _key_states(cfg, np.asarray(key))
        kn = integrate_controls(x0, ctrl, dur)
        kn[-1] = x1  # within END_TOLERANCE, checked by _solve_key
        knots.append(kn)
        dense = integrate_controls(x0, ctrl, dur, _CELL_SUBSAMPLES)
        dense[-1] = x1
        t, c, ln = _primitive_cells(dense, cfg, dur / (n * _CELL_SUBSAMPLES))
        touch.append(t)
        centre.append((c, ln))
    tptr = np.concatenate([[0], np.cumsum([len(t) for t in touch])])
    cptr = np.concatenate([[0], np.cumsum([len(c) for c, _ in centre])])
    return _expand(
        cfg,
        keys,
        duration,
        controls,
        np.stack(knots),
        (tptr, np.vstack(touch)),
        (cptr, np.vstack([c for c, _ in centre]), np.concatenate([ln for _, ln in centre])),
        seconds,
    )


def load_library(
    path: str | os.PathLike[str], expect: LibraryConfig | None = None
) -> PrimitiveLibrary:
    """Read a library written by :meth:`PrimitiveLibrary.save`.

    Parameters
    ----------
    path : path-like
        The ``.npz`` file.
    expect : LibraryConfig, optional
        If given, the file's model and lattice must equal it.

    Raises
    ------
    LibraryMismatch
        Wrong format or version, or another model or lattice than ``expect``.
    """
    path = Path(path)
    if not path.is_file():
        raise LibraryMismatch(f"primitive library {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        meta = json.loads(str(data["meta"]))
    except (OSError, ValueError, KeyError) as exc:
        raise LibraryMismatch(f"{path} is not a primitive library: {exc}") from None
    if meta.get("format") != "crowdplan-primitive-library":
        raise LibraryMismatch(f"{path} is not a crowdplan primitive library")
    if meta.get("version") != FORMAT_VERSION:
        raise LibraryMismatch(
            f"primitive library {path} has format version {meta.get('version')}, this crowdplan "
            f"reads version {FORMAT_VERSION}; rebuild it with `crowdplan primitives build`"
        )
    cfg = LibraryConfig.from_dict(meta["config"])
    if expect is not None:
        _check_expected(cfg, expect, path)
    return _expand(
        cfg,
        data["keys"].astype(np.int64),
        data["duration"],
        data["controls"],
        data["knots"],
        (data["touch_ptr"].astype(np.int64), data["touch_cells"]),
        (data["centre_ptr"].astype(np.int64), data["centre_cells"], data["centre_len"]),
        float(meta.get("build_seconds", float("nan"))),
    )


def _check_expected(cfg: LibraryConfig, expect: LibraryConfig, path: Path) -> None:
    have, want = cfg.to_dict(), expect.to_dict()
    diffs = [
        f"{part}.{k}: file {have[part][k]!r}, expected {want[part][k]!r}"
        for part in ("model", "lattice")
        for k in want[part]
        if have[part][k] != want[part][k]
    ]
    diffs += [
        f"{k}: file {have[k]!r}, expected {want[k]!r}"
        for k in want
        if k not in ("model", "lattice") and have[k] != want[k]
    ]
    if diffs:
        raise LibraryMismatch(
            f"primitive library {path} was built for another setup: " + "; ".join(diffs)
        )


@lru_cache(maxsize=4)
def _load_cached(path: str) -> PrimitiveLibrary:
    return load_library(path)


def default_library() -> PrimitiveLibrary:
    """The library shipped with crowdplan (0.05 m maps, 0.3 m lattice, 16 headings)."""
    return _load_cached(str(DEFAULT_LIBRARY_PATH))


def get_library(path: str | os.PathLike[str] | None = None) -> PrimitiveLibrary:
    """The library at ``path`` (loaded once per process), or the default one for None.

    Examples
    --------
    >>> get_library() is default_library()
    True
    """
    return default_library() if path is None else _load_cached(str(Path(path).resolve()))


def cache_path(config: LibraryConfig, cache_dir: str | os.PathLike[str] | None = None) -> Path:
    """Where :func:`cached_library` keeps the library of ``config``.

    Examples
    --------
    >>> cache_path(LibraryConfig(), "/tmp/c").name.startswith("library-")
    True
    """
    root = Path(
        cache_dir or os.environ.get("CROWDPLAN_CACHE", Path.home() / ".cache" / "crowdplan")
    )
    return root / "primitives" / f"library-{config.digest()}.npz"


def cached_library(
    config: LibraryConfig, cache_dir: str | os.PathLike[str] | None = None, progress: bool = True
) -> PrimitiveLibrary:
    """Load the library of ``config`` from the cache directory, building it first if absent.

    The default directory is ``$CROWDPLAN_CACHE`` or ``~/.cache/crowdplan``; the
    file is named after :meth:`LibraryConfig.digest`.
    """
    if config == LibraryConfig():
        return default_library()
    path = cache_path(config, cache_dir)
    if path.is_file():
        return load_library(path, expect=config)
    lib = build_library(config, progress=progress, workers=max(1, (os.cpu_count() or 1)))
    path.parent.mkdir(parents=True, exist_ok=True)
    lib.save(path)
    return lib
