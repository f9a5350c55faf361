"""The QP of :class:`~crowdplan.tracking.mpc.LinearMPC`: its sparse layout and compiled fills.

:class:`_Layout` says where each block of constraint rows and each variable
entry of the condensed-free QP sits (dynamics, input planes, slack, box and
rate limits, state and soft state planes), so a step only rewrites numbers in
place and OSQP keeps its factorisation pattern. The numba kernels fill those
numbers, shift the previous solution as the warm start and check the
returned solution against every bound; the tests compare each with a numpy
statement of the same rule.
"""

from __future__ import annotations

from typing import Any

import numba as nb
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

_INF = np.inf


class _Layout:
    """Row blocks of the constraint matrix and where the variable entries sit.

    ``cfg`` is the controller's :class:`~crowdplan.tracking.mpc.LinearMPCConfig` (read for
    its sizes and limits; not imported here, so the layout sits below the controller).
    """

    def __init__(self, cfg: Any, n_state: int, n_soft: int) -> None:
        nx, nu, n = cfg.nx, cfg.nu, cfg.N
        self.n_state, self.n_soft = n_state, n_soft
        # The slack columns exist whenever the config has soft slots (a size
        # with none keeps them, fixed at 0): z has the same layout at every size.
        self.n_slack = n if cfg.n_soft_state_planes > 0 else 0
        self.nz = (n + 1) * nx + n * nu + self.n_slack
        self.e0 = (n + 1) * nx + n * nu  # first slack column
        self.row = 0
        self.rows: list[NDArray[np.int64]] = []
        self.cols: list[NDArray[np.int64]] = []
        self.vals: list[NDArray[np.float64]] = []
        self.slot: list[NDArray[np.int64]] = []  # -1 fixed, else index into the variable data
        self.n_var = 0
        self.dyn = self._dynamics(cfg)
        self.var_b = slice(0, self.n_var)  # variable entries: B_k, then input, state planes
        self.box = self._box(cfg) if cfg.u_min is not None else None
        v0 = self.n_var
        self.inp = self._planes(cfg.n_input_planes, nu, n, self.ucol, 0)
        self.var_inp = slice(v0, self.n_var)
        self.rate = self._rate(cfg) if cfg.du_max is not None else None
        v0 = self.n_var
        self.state = self._planes(n_state, nx, n, self.xcol, 1)
        self.var_state = slice(v0, self.n_var)
        v0 = self.n_var
        self.soft = self._planes(n_soft, nx, n, self.xcol, 1)
        self.var_soft = slice(v0, self.n_var)
        ms = n_soft
        for k in range(self.n_slack):  # - e_k in every soft row of stage k
            self._add(self.soft.start + k * ms + np.arange(ms), np.full(ms, self.e0 + k), -1.0)
        self.slack = self._block(self.n_slack)  # e_k >= 0
        self._add(
            self.slack.start + np.arange(self.n_slack), self.e0 + np.arange(self.n_slack), 1.0
        )
        self.m = self.row
        self.y_shift = self._shift_index()
        self.inequality = np.ones(self.m, dtype=bool)  # the rows the back-off pulls in
        self.inequality[self.dyn] = False
        self.inequality[self.slack] = False

    def _shift_index(self) -> NDArray[np.int64]:
        """``y[y_shift]``: per-stage rows moved up one stage, the last repeated."""
        idx = np.arange(self.m)
        for block, stages in self.stage_blocks():
            rows = idx[block].reshape(stages, -1)
            rows[:-1] = rows[1:].copy()
        return idx

    def stage_blocks(self) -> list[tuple[slice, int]]:
        """Row blocks that are stacked stage by stage, with their stage counts."""
        out = [(self.dyn, self._n + 1)]
        for block in (self.box, self.inp, self.rate, self.state, self.soft, self.slack):
            if block is not None and block.stop > block.start:
                out.append((block, self._n))
        return out

    def xcol(self, k: int) -> int:
        return k * self._nx

    def ucol(self, k: int) -> int:
        return self._ux0 + k * self._nu

    def _add(self, r, c, v, var: bool = False) -> None:
        r, c = np.asarray(r, dtype=np.int64), np.asarray(c, dtype=np.int64)
        self.rows.append(r)
        self.cols.append(c)
        self.vals.append(np.broadcast_to(np.asarray(v, dtype=float), r.shape).copy())
        if var:
            self.slot.append(np.arange(self.n_var, self.n_var + r.size))
            self.n_var += r.size
        else:
            self.slot.append(np.full(r.size, -1, dtype=np.int64))

    def _block(self, height: int) -> slice:
        s = slice(self.row, self.row + height)
        self.row += height
        return s

    def _dynamics(self, cfg: Any) -> slice:
        nx, nu, n = cfg.nx, cfg.nu, cfg.N
        self._nx, self._nu, self._ux0, self._n = nx, nu, (n + 1) * nx, n
        rows = self._block((n + 1) * nx)
        eye = np.arange(nx)
        self._add(eye, eye, -1.0)  # -x_0 = -x0 (bounds)
        ai, aj = np.nonzero(cfg.A)
        if cfg.time_varying_B:  # the full block, row-major per stage, as variable entries
            bi, bj = np.divmod(np.arange(nx * nu), nu)
        else:
            bi, bj = np.nonzero(cfg.B)
        for k in range(n):
            r0 = (k + 1) * nx
            self._add(r0 + ai, self.xcol(k) + aj, cfg.A[ai, aj])
            self._add(r0 + bi, self.ucol(k) + bj, cfg.B[bi, bj], var=cfg.time_varying_B)
            self._add(r0 + eye, self.xcol(k + 1) + eye, -1.0)
        return rows

    def _box(self, cfg: Any) -> slice:
        rows = self._block(cfg.N * cfg.nu)
        idx = np.arange(cfg.N * cfg.nu)
        self._add(rows.start + idx, self._ux0 + idx, 1.0)
        return rows

    def _planes(self, m: int, dim: int, n: int, col, k0: int) -> slice:
        rows = self._block(m * n)
        if m == 0:
            return rows
        for k in range(n):
            r = rows.start + k * m + np.repeat(np.arange(m), dim)
            c = col(k + k0) + np.tile(np.arange(dim), m)
            self._add(r, c, 0.0, var=True)  # explicit zeros keep the pattern
        return rows

    def _rate(self, cfg: Any) -> slice:
        nu, n = cfg.nu, cfg.N
        rows = self._block(n * nu)
        idx = np.arange(n * nu)
        self._add(rows.start + idx, self._ux0 + idx, 1.0)
        later = idx[nu:]
        self._add(rows.start + later, self._ux0 + later - nu, -1.0)
        return rows

    def matrix(self) -> tuple[sp.csc_matrix, NDArray[np.int64]]:
        """The CSC matrix (explicit zeros kept) and the data index of each variable entry."""
        r, c = np.concatenate(self.rows), np.concatenate(self.cols)
        v, s = np.concatenate(self.vals), np.concatenate(self.slot)
        order = np.lexsort((r, c))
        r, c, v, s = r[order], c[order], v[order], s[order]
        indptr = np.concatenate(([0], np.cumsum(np.bincount(c, minlength=self.nz))))
        mat = sp.csc_matrix((v, r, indptr), shape=(self.m, self.nz))
        var_pos = np.empty(self.n_var, dtype=np.int64)
        var_pos[s[s >= 0]] = np.flatnonzero(s >= 0)
        return mat, var_pos


def _stage_planes(planes, n: int, slots: int, dim: int):
    """Planes as given (``(M, d)`` or ``(N, M, d)``, or None) as ``(coef (N, slots, d),
    off (N, slots))``, unused slots with zero coefficients and ``inf`` offsets."""
    coef, off = np.zeros((n, slots, dim)), np.full((n, slots), _INF)
    if planes is not None:
        g_mat, g_vec = planes
        m = g_mat.shape[-2]
        coef[:, :m], off[:, :m] = g_mat, g_vec
    return coef, off


def _moved_duals(y: NDArray[np.float64], old: _Layout, new: _Layout) -> NDArray[np.float64]:
    """Duals of a solution of the ``old`` layout, placed in the ``new`` one.

    Blocks of the same height are copied; the plane blocks, stage by stage,
    slot by slot (a slot the new size lacks is dropped, a new one starts at 0).
    """
    out = np.zeros(new.m)
    pairs = [(old.dyn, new.dyn), (old.inp, new.inp), (old.slack, new.slack)]
    pairs += [(a, b) for a, b in ((old.box, new.box), (old.rate, new.rate)) if a is not None]
    for a, b in pairs:
        out[b] = y[a]
    n = new._n
    for a, b, ma, mb in ((old.state, new.state, old.n_state, new.n_state),
                         (old.soft, new.soft, old.n_soft, new.n_soft)):  # fmt: skip
        k = min(ma, mb)
        if k:
            dst = out[b].reshape(n, mb)
            dst[:, :k] = y[a].reshape(n, ma)[:, :k]
            out[b] = dst.reshape(-1)
    return out


@nb.njit(cache=True, nogil=True)
def _shift_kernel(z, x0, A, b_stages, e0, a_is_identity):
    """The primal part of :meth:`LinearMPC._shifted`, compiled.

    ``z = (x_0 .. x_N, u_0 .. u_{N-1}, e_1 .. e_N)``: inputs and slacks move up
    one stage (the last repeats), states re-simulated from ``x0``; with
    ``A = I`` as ``x_k = x0 + (B u)_0 + .. + (B u)_{k-1}``.
    """
    n, nx, nu = b_stages.shape
    ux0 = (n + 1) * nx
    out = np.empty_like(z)
    for k in range(n):
        src = ux0 + min(k + 1, n - 1) * nu
        out[ux0 + k * nu : ux0 + (k + 1) * nu] = z[src : src + nu]
    out[:nx] = x0
    total = np.zeros(nx)
    for k in range(n):
        for i in range(nx):
            bu = 0.0
            for j in range(nu):
                bu += b_stages[k, i, j] * out[ux0 + k * nu + j]
            if a_is_identity:
                total[i] += bu
                out[(k + 1) * nx + i] = x0[i] + total[i]
            else:
                ax = 0.0
                for j in range(nx):
                    ax += A[i, j] * out[k * nx + j]
                out[(k + 1) * nx + i] = ax + bu
    m = len(z)
    if m > e0:
        out[e0 : m - 1] = z[e0 + 1 :]
        out[m - 1] = z[m - 1]
    return out


@nb.njit(cache=True, nogil=True)
def _violation(indptr, indices, data, z, lo, hi):
    """``max(lo - A z, A z - hi, 0)`` for ``A`` in CSC form (the accuracy check, compiled).

    ``A z`` is summed column by column, in the order of scipy's CSC product.
    """
    az = np.zeros(len(lo))
    for j in range(len(z)):
        for k in range(indptr[j], indptr[j + 1]):
            az[indices[k]] += data[k] * z[j]
    worst = 0.0
    for i in range(len(lo)):
        worst = max(worst, lo[i] - az[i], az[i] - hi[i])
    return worst


@nb.njit(cache=True, nogil=True)
def _scatter_planes(data, hi, pos, row0, coef, off, n, slots):
    """Plane coefficients into the matrix data (at ``pos``), offsets into ``hi``.

    ``coef (S, m, d)``, ``off (S, m)`` with ``S`` 1 (the same planes at every
    stage) or ``n``; slots ``m .. slots - 1`` become ``0 . x <= inf`` (unused).
    """
    m, d = coef.shape[1], coef.shape[2]
    for k in range(n):
        src = 0 if coef.shape[0] == 1 else k
        for j in range(slots):
            r = k * slots + j
            used = j < m
            hi[row0 + r] = off[src, j] if used else np.inf
            for i in range(d):
                data[pos[r * d + i]] = coef[src, j, i] if used else 0.0


@nb.njit(cache=True, nogil=True)
def _linear_cost_kernel(r, Q, P, n_input, q_slack):
    """OSQP's ``q``: ``-Q r_k`` per stage, ``-P r_N``, zeros for the inputs, the slacks' ``q``."""
    stages, nx = r.shape
    q = np.zeros(stages * nx + n_input + len(q_slack))
    for k in range(stages):
        W = P if k == stages - 1 else Q
        for i in range(nx):
            acc = 0.0
            for j in range(nx):
                acc += r[k, j] * W[j, i]
            q[k * nx + i] = -acc
    q[stages * nx + n_input :] = q_slack
    return q


@nb.njit(cache=True, nogil=True)
def _tighten_kernel(lo, hi, pull):
    """``lo + pull``, ``hi - pull``; where they cross, both at the middle of ``lo, hi``."""
    lo_t, hi_t = lo + pull, hi - pull
    for i in range(len(lo)):
        if lo_t[i] > hi_t[i]:
            lo_t[i] = hi_t[i] = 0.5 * (lo[i] + hi[i])
    return lo_t, hi_t


@nb.njit(cache=True, nogil=True)
def _cost_kernel(x, r, u, Q, P, R):
    """``sum_k |x_k - r_k|_Q^2 + |u_k|_R^2 + |x_N - r_N|_P^2``."""
    total = 0.0
    stages, nx = x.shape
    for k in range(stages):
        W = P if k == stages - 1 else Q
        for i in range(nx):
            for j in range(nx):
                total += (x[k, i] - r[k, i]) * W[i, j] * (x[k, j] - r[k, j])
    for k in range(u.shape[0]):
        for i in range(u.shape[1]):
            for j in range(u.shape[1]):
                total += u[k, i] * R[i, j] * u[k, j]
    return total
