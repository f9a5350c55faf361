"""A generic linear MPC solved with OSQP, set up once and then only updated.

Model ``x(k+1) = A x(k) + B_k u(k)`` over a horizon of ``N`` steps (``B_k = B``
unless ``time_varying_B``: then every solve gives one ``B_k`` per stage), cost

.. math::

    J = \\sum_{k=0}^{N-1} \\|x_k - r_k\\|_Q^2 + \\|u_k\\|_R^2 + \\|x_N - r_N\\|_P^2

subject to, for every stage: an input box ``u_min <= u_k <= u_max``;
``n_input_planes`` input half-planes ``G_k u_k <= g_k`` (new values at every
solve); a per-axis rate limit ``|u_k - u_{k-1} - d_k| <= du_max`` (``u_{-1}`` the
input applied last, ``d_k`` a drift given as ``rate_drift``, else zero);
``n_state_planes`` state half-planes ``H_k x_k <= h_k`` on ``x_1 .. x_N``; and
``n_soft_state_planes`` soft ones ``S_k x_k <= s_k + e_k``, one slack ``e_k >= 0``
per stage costing ``soft_quadratic e_k^2 + soft_linear e_k``.

The QP follows OSQP's MPC example (``osqp/osqp:docs/examples/mpc.rst``): the
sparsity pattern is allocated once, so each solve is ``update(q, l, u, Ax)``
plus a solve warm-started from the previous solution shifted one stage.

Accuracy.  Every inequality is pulled in by ``backoff`` (3e-4) before solving,
the returned point's violation is measured against the true bounds, and above
``max_violation`` (1e-4) the QP is re-solved at ``eps_retry`` (1e-5) or reported
``"failed"``: a ``"solved"`` solution meets every constraint to
``max_violation``.  The solver stops on ``max_iter`` only, unless ``time_limit``
is set (for a real robot: it makes results depend on the machine's load).

Slot sizes.  With ``slot_step`` the QP solved has as many plane slots as the
call gives, rounded up to a multiple of ``slot_step``; each size has its own
OSQP instance, set up on first use or all at once by :meth:`LinearMPC.prepare`.

Why each rule, and what was measured: ``docs/design/wheelchair-mpc.md``, "The QP".
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from crowdplan.core import InvalidArgument
from crowdplan.core.fields import integer, nonnegative, positive, validate
from crowdplan.tracking._mpc_qp import (
    _cost_kernel,
    _Layout,
    _linear_cost_kernel,
    _moved_duals,
    _scatter_planes,
    _shift_kernel,
    _stage_planes,
    _tighten_kernel,
    _violation,
)

__all__ = ["LinearMPC", "LinearMPCConfig", "MPCProblem", "MPCSolution"]

_INF = np.inf


def _frozen_array(a: ArrayLike | None, name: str, shape: tuple[int, ...] | None = None):
    if a is None:
        return None
    arr = np.array(a, dtype=float)
    if shape is not None and arr.shape != shape:
        raise InvalidArgument(f"LinearMPCConfig.{name} must have shape {shape}, got {arr.shape}")
    if np.any(np.isnan(arr)):
        raise InvalidArgument(f"LinearMPCConfig.{name} contains NaN")
    arr.setflags(write=False)
    return arr


def _check_psd(m: NDArray[np.float64], name: str) -> None:
    if not np.all(np.isfinite(m)) or not np.allclose(m, m.T):
        raise InvalidArgument(f"LinearMPCConfig.{name} must be finite and symmetric")
    if np.linalg.eigvalsh(m).min() < -1e-12:
        raise InvalidArgument(f"LinearMPCConfig.{name} must be positive semidefinite")


@dataclass(frozen=True, eq=False)
class LinearMPCConfig:
    """Problem structure and solver settings of a :class:`LinearMPC`.

    Attributes
    ----------
    A : ndarray (nx, nx)
    B : ndarray (nx, nu)
        Input matrix; with ``time_varying_B`` the default of every stage and
        the sparsity pattern is the full ``nx x nu`` block.
    time_varying_B : bool
        Accept per-stage input matrices in :meth:`LinearMPC.solve`.
    N : int
        Horizon (number of inputs).
    Q, R : ndarray (nx, nx), (nu, nu)
        Stage weights (positive semidefinite).
    P : ndarray (nx, nx)
        Terminal weight.
    u_min, u_max : ndarray (nu,), optional
        Input box; ``+-inf`` entries are allowed.
    n_input_planes : int
        Input half-plane slots per stage (values passed to :meth:`LinearMPC.solve`).
    du_max : ndarray (nu,), optional
        Per-axis input-rate limit per step.
    n_state_planes : int
        State half-plane slots per stage ``k = 1 .. N``.
    n_soft_state_planes : int
        Soft state half-plane slots per stage ``k = 1 .. N`` (module docstring).
    soft_quadratic, soft_linear : float
        Weights of the stage slack of the soft planes, ``>= 0``, not both 0.
    eps_abs, eps_rel : float
        OSQP tolerances of the first attempt.
    eps_retry : float
        Tolerance of the one accurate retry.
    max_violation : float
        Largest constraint violation a ``"solved"`` solution may have.
    max_iter : int
        OSQP iteration limit per attempt.
    time_limit : float
        OSQP wall-clock limit per attempt, seconds; 0 (default) = none, the
        iteration cap alone stops the solver, so results do not depend on the
        machine's speed or load.  For a real robot a limit (e.g. 0.02) bounds
        the worst step; never in simulation or tests (module docstring).
    refine_unpolished : bool
        Re-solve at ``eps_retry`` when polishing fails (design notes, "Accuracy").
    backoff : float
        Tightening of every inequality for the solver (see "Accuracy").
    shift_warm_start : bool
        Warm-start from the shifted previous solution (else OSQP's own).
    slot_step : int or None
        Granularity of the state-plane slot sizes actually solved (module
        notes, "Slot sizes"); ``None``: always ``n_state_planes`` and
        ``n_soft_state_planes``.
    osqp_options : mapping
        Extra OSQP settings for ``setup`` (override the ones above).
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    N: int = integer(ge=1)
    Q: NDArray[np.float64]
    R: NDArray[np.float64]
    P: NDArray[np.float64]
    u_min: NDArray[np.float64] | None = None
    u_max: NDArray[np.float64] | None = None
    n_input_planes: int = integer(0, ge=0)
    du_max: NDArray[np.float64] | None = None
    n_state_planes: int = integer(0, ge=0)
    n_soft_state_planes: int = integer(0, ge=0)
    soft_quadratic: float = nonnegative(1e3, finite=False)
    soft_linear: float = nonnegative(10.0, finite=False)
    time_varying_B: bool = False
    eps_abs: float = positive(1e-4, finite=False)
    eps_rel: float = positive(1e-4, finite=False)
    eps_retry: float = positive(1e-5, finite=False)
    max_violation: float = positive(1e-4, finite=False)
    backoff: float = 3e-4
    max_iter: int = 1000
    time_limit: float = nonnegative(0.0)
    refine_unpolished: bool = True
    shift_warm_start: bool = True
    slot_step: int | None = integer(4, ge=1, none=True)
    osqp_options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        a = _frozen_array(self.A, "A")
        if a is None or a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise InvalidArgument("LinearMPCConfig.A must be square")
        nx = a.shape[0]
        b = _frozen_array(self.B, "B")
        if b is None or b.ndim != 2 or b.shape[0] != nx:
            raise InvalidArgument(f"LinearMPCConfig.B must have shape ({nx}, nu)")
        nu = b.shape[1]
        fields = {
            "A": a,
            "B": b,
            "Q": _frozen_array(self.Q, "Q", (nx, nx)),
            "R": _frozen_array(self.R, "R", (nu, nu)),
            "P": _frozen_array(self.P, "P", (nx, nx)),
            "u_min": _frozen_array(self.u_min, "u_min", (nu,)),
            "u_max": _frozen_array(self.u_max, "u_max", (nu,)),
            "du_max": _frozen_array(self.du_max, "du_max", (nu,)),
        }
        for name, value in fields.items():
            object.__setattr__(self, name, value)
        for name in ("Q", "R", "P"):
            _check_psd(getattr(self, name), name)
        validate(self)
        if self.soft_quadratic == 0 and self.soft_linear == 0:
            raise InvalidArgument("LinearMPCConfig.soft_quadratic, soft_linear must not both be 0")
        if (self.u_min is None) != (self.u_max is None):
            raise InvalidArgument("give both u_min and u_max, or neither")
        if self.u_min is not None and np.any(self.u_min > self.u_max):
            raise InvalidArgument("u_min must be <= u_max")
        if self.du_max is not None and np.any(self.du_max < 0):
            raise InvalidArgument("du_max must be >= 0")

    @property
    def nx(self) -> int:
        """State dimension."""
        return int(self.A.shape[0])

    @property
    def nu(self) -> int:
        """Input dimension."""
        return int(self.B.shape[1])


@dataclass(frozen=True, eq=False)
class MPCSolution:
    """Result of one :meth:`LinearMPC.solve`.

    Attributes
    ----------
    status : str
        ``"solved"`` (every constraint within ``max_violation``),
        ``"infeasible"`` (OSQP proved primal infeasibility) or ``"failed"``
        (iteration/time limit, inaccurate or numerical trouble).
    x : ndarray (N + 1, nx) or None
        Predicted states (``x[0]`` is the measured state); ``None`` unless solved.
    u : ndarray (N, nu) or None
        Optimal inputs; ``u[0]`` is to be applied.  ``None`` unless solved.
    osqp_status : str
        OSQP's own status string of the last attempt.
    iterations : int
        ADMM iterations over all attempts.
    attempts : int
        1, or 2 when the accurate retry ran.
    max_violation : float
        Measured constraint violation of the returned point (``inf`` if none).
    solve_time_s : float
        Wall time of the whole call (updates, solves, checks).
    cost : float
        ``J`` at the returned point, the slack penalty included.
    slack : ndarray (N,) or None
        Stage slacks ``e_1 .. e_N`` of the soft planes (``None`` without them).
    """

    status: str
    x: NDArray[np.float64] | None
    u: NDArray[np.float64] | None
    osqp_status: str
    iterations: int
    attempts: int
    max_violation: float
    solve_time_s: float
    cost: float = field(default=math.nan)
    slack: NDArray[np.float64] | None = None

    @property
    def ok(self) -> bool:
        """Whether the solution can be applied."""
        return self.status == "solved"


@dataclass(frozen=True, eq=False)
class MPCProblem:
    """The data of the last :meth:`LinearMPC.solve`, as given (before back-off).

    For logging, and for solving the same problem with another solver.
    Unused plane slots appear with zero coefficients and ``inf`` offsets.

    Attributes
    ----------
    x0 : ndarray (nx,)
    x_ref : ndarray (N + 1, nx)
    u_prev : ndarray (nu,) or None
    input_planes : (G (N, n_input_planes, nu), g (N, n_input_planes))
    state_planes : (H (N, n_state_planes, nx), h (N, n_state_planes)), for x_1 .. x_N
    B : ndarray (N, nx, nu)
        The input matrix of each stage.
    soft_state_planes : (S (N, n_soft, nx), s (N, n_soft))
        The soft state planes, for x_1 .. x_N.
    rate_drift : ndarray (N - 1, nu) or None
        ``d_1 .. d_{N-1}`` of the rate limit (zeros when not given).
    """

    x0: NDArray[np.float64]
    x_ref: NDArray[np.float64]
    u_prev: NDArray[np.float64] | None
    input_planes: tuple[NDArray[np.float64], NDArray[np.float64]]
    state_planes: tuple[NDArray[np.float64], NDArray[np.float64]]
    B: NDArray[np.float64] | None = None
    soft_state_planes: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
    rate_drift: NDArray[np.float64] | None = None


class LinearMPC:
    """Linear MPC on OSQP: one ``setup``, then updates and warm starts.

    Parameters
    ----------
    config : LinearMPCConfig

    Examples
    --------
    A double integrator in one axis brought to rest at 1, input in [-1, 1]:

    >>> cfg = LinearMPCConfig(
    ...     A=[[1, 0.1], [0, 1]], B=[[0.005], [0.1]], N=20,
    ...     Q=np.diag([1.0, 0.1]), R=[[0.01]], P=np.diag([10.0, 1.0]),
    ...     u_min=[-1.0], u_max=[1.0])
    >>> mpc = LinearMPC(cfg)
    >>> sol = mpc.solve([0.0, 0.0], x_ref=[1.0, 0.0])
    >>> sol.status, bool(abs(sol.u[0, 0]) <= 1 + 1e-4), sol.x.shape
    ('solved', True, (21, 2))
    """

    def __init__(self, config: LinearMPCConfig) -> None:
        self.config = config
        self._sizes: dict[tuple[int, int], SimpleNamespace] = {}
        self._size: tuple[int, int] | None = None
        self._last_good: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self._use_size((config.n_state_planes, config.n_soft_state_planes))
        self._b_stages = np.broadcast_to(config.B, (config.N, config.nx, config.nu)).copy()
        self._a_is_identity = bool(np.array_equal(config.A, np.eye(config.nx)))
        self._problem_parts: tuple | None = None
        self._problem: MPCProblem | None = None

    @property
    def setups(self) -> int:
        """How many QPs (one per slot size) have been set up so far.

        Each is set up on the first solve that needs its size (module notes,
        "Slot sizes"), a few ms: the slowest steps of a control loop's start.
        """
        return len(self._sizes)

    @property
    def last_problem(self) -> MPCProblem | None:
        """The data of the last :meth:`solve` (:class:`MPCProblem`), None before any.

        Built on first access: the control loop does not pay for it.
        """
        if self._problem is None and self._problem_parts is not None:
            x0, ref, u_prev, inp, sta, b_stages, soft, drift = self._problem_parts
            cfg = self.config
            n, nx = cfg.N, cfg.nx
            self._problem = MPCProblem(
                x0, ref, u_prev, _stage_planes(inp, n, cfg.n_input_planes, cfg.nu),
                _stage_planes(sta, n, cfg.n_state_planes, nx), b_stages,
                _stage_planes(soft, n, cfg.n_soft_state_planes, nx),
                np.zeros((n - 1, cfg.nu)) if drift is None else drift,
            )  # fmt: skip
        return self._problem

    def slot_sizes(self) -> list[tuple[int, int]]:
        """Every (state, soft-state) slot size a solve may use, smallest first.

        The slot counts ``slot_step`` allows (module notes, "Slot sizes"), each
        axis from 0 to the configured count; only the full size with
        ``slot_step=None``.
        """
        cfg = self.config
        states = sorted({self._slots(m, cfg.n_state_planes) for m in range(cfg.n_state_planes + 1)})
        softs = sorted(
            {self._slots(m, cfg.n_soft_state_planes) for m in range(cfg.n_soft_state_planes + 1)}
        )
        return [(a, b) for a in states for b in softs]

    def prepare(self, sizes: Iterable[tuple[int, int]] | None = None) -> int:
        """Set up now the QPs of slot sizes not used yet; return how many were set up.

        A size's first solve otherwise sets it up inside the control loop (a
        few ms each: the slowest steps of a loop's start).  Call this once
        before the loop; solutions do not change (each size's QP is the same
        whenever it is set up).

        Parameters
        ----------
        sizes : iterable of (int, int), optional
            (state, soft-state) slot counts, each as :meth:`slot_sizes` lists
            them; omitted, all of :meth:`slot_sizes`.

        Raises
        ------
        InvalidArgument
            A size this configuration cannot produce.

        Examples
        --------
        >>> cfg = LinearMPCConfig(A=np.eye(2), B=np.eye(2), N=5, Q=np.eye(2), R=np.eye(2),
        ...                       P=np.eye(2), n_state_planes=8)
        >>> mpc = LinearMPC(cfg)
        >>> mpc.slot_sizes(), mpc.setups
        ([(0, 0), (4, 0), (8, 0)], 1)
        >>> mpc.prepare(), mpc.setups
        (2, 3)
        """
        allowed = self.slot_sizes()
        wanted = allowed if sizes is None else [tuple(int(v) for v in z) for z in sizes]
        for size in wanted:
            if size not in allowed:
                raise InvalidArgument(
                    f"slot size {size} is not one this MPC solves; sizes: {allowed}"
                )
        before = len(self._sizes)
        for size in wanted:
            if size not in self._sizes:
                self._sizes[size] = self._build(*size)
        return len(self._sizes) - before

    # -- set-up -------------------------------------------------------------
    def _use_size(self, size: tuple[int, int]) -> None:
        """Make the QP with ``size`` (state, soft-state) plane slots the current one.

        Set up on first use; the warm start moves over (module notes, "Slot sizes").
        """
        if size == self._size:
            return
        if size not in self._sizes:
            self._sizes[size] = self._build(*size)
        old = self._layout if self._size is not None else None
        qp = self._sizes[size]
        self._size = size
        self._layout, self._A, self._var_pos = qp.layout, qp.A, qp.var_pos
        self._l, self._u, self._solver = qp.l, qp.u, qp.solver
        if old is None:
            return
        if self._last_good is None:
            self._solver.warm_start(x=np.zeros(qp.layout.nz), y=np.zeros(qp.layout.m))
            return
        x, y = self._last_good
        self._last_good = (x, _moved_duals(y, old, qp.layout))
        self._solver.warm_start(x=x, y=self._last_good[1])

    def slot_size(self, n_state: int, n_soft: int = 0) -> tuple[int, int]:
        """The (state, soft-state) slot size a solve with this many planes per stage uses.

        Each count rounded up to a multiple of ``slot_step``, capped at the
        configured count (module notes, "Slot sizes").

        Examples
        --------
        >>> cfg = LinearMPCConfig(A=np.eye(2), B=np.eye(2), N=5, Q=np.eye(2), R=np.eye(2),
        ...                       P=np.eye(2), n_state_planes=10)
        >>> LinearMPC(cfg).slot_size(5)
        (8, 0)
        """
        cfg = self.config
        return (
            self._slots(n_state, cfg.n_state_planes),
            self._slots(n_soft, cfg.n_soft_state_planes),
        )

    def _slots(self, m: int, full: int) -> int:
        step = self.config.slot_step
        if step is None or full == 0:
            return full
        return min(full, -(-int(m) // step) * step)

    def _slot_size(self, planes, full: int) -> int:
        """Slots for the planes given (None: none)."""
        if planes is None:
            return self._slots(0, full)
        h = np.asarray(planes[1])
        m = int(h.shape[-1]) if h.ndim else 1  # a bad shape is reported by _planes_array
        return self._slots(m, full)

    def _build(self, n_state: int, n_soft: int) -> SimpleNamespace:
        """Layout, matrix, bounds and a set-up OSQP instance for these slot counts."""
        config = self.config
        lay = _Layout(config, n_state, n_soft)
        A, var_pos = lay.matrix()
        lo, hi = self._initial_bounds(lay)
        solver = osqp.OSQP()
        settings: dict[str, Any] = {
            "eps_abs": config.eps_abs,
            "eps_rel": config.eps_rel,
            "eps_prim_inf": 1e-4,
            "eps_dual_inf": 1e-4,
            "max_iter": config.max_iter,
            "time_limit": config.time_limit if config.time_limit > 0 else 1e10,  # 1e10: none
            "polishing": True,
            "polish_refine_iter": 5,
            # Warm-started MPC converges in ~50-60 iterations: checking every 10th
            # (OSQP's default is 25) stops nearer the convergence (measured 6 % faster).
            "check_termination": 10,
            "warm_starting": True,
            "verbose": False,
        }
        settings.update(config.osqp_options)
        solver.setup(self._cost_matrix(lay), np.zeros(lay.nz), A, lo, hi, **settings)
        return SimpleNamespace(layout=lay, A=A, var_pos=var_pos, l=lo, u=hi, solver=solver)

    def _initial_bounds(self, lay: _Layout) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        cfg = self.config
        lo, hi = np.full(lay.m, -_INF), np.full(lay.m, _INF)
        lo[lay.dyn], hi[lay.dyn] = 0.0, 0.0
        if lay.box is not None:
            lo[lay.box] = np.tile(cfg.u_min, cfg.N)
            hi[lay.box] = np.tile(cfg.u_max, cfg.N)
        if lay.rate is not None:
            lo[lay.rate] = np.tile(-cfg.du_max, cfg.N)
            hi[lay.rate] = np.tile(cfg.du_max, cfg.N)
            lo[lay.rate.start : lay.rate.start + cfg.nu] = -_INF  # no u_prev yet
            hi[lay.rate.start : lay.rate.start + cfg.nu] = _INF
        lo[lay.slack] = 0.0  # e_k >= 0
        return lo, hi

    def _cost_matrix(self, lay: _Layout) -> sp.csc_matrix:
        cfg = self.config
        blocks = [cfg.Q] * cfg.N + [cfg.P] + [cfg.R] * cfg.N
        if lay.n_slack:
            # OSQP minimises J / 2 (as for Q and R): soft_quadratic here, soft_linear / 2 in q.
            blocks.append(cfg.soft_quadratic * np.eye(lay.n_slack))
        return sp.triu(sp.block_diag(blocks, format="csc"), format="csc")

    # -- per step -----------------------------------------------------------
    def solve(
        self,
        x0: ArrayLike,
        x_ref: ArrayLike,
        *,
        u_prev: ArrayLike | None = None,
        input_planes: tuple[ArrayLike, ArrayLike] | None = None,
        state_planes: tuple[ArrayLike, ArrayLike] | None = None,
        soft_state_planes: tuple[ArrayLike, ArrayLike] | None = None,
        B: ArrayLike | None = None,
        rate_drift: ArrayLike | None = None,
        du_max: ArrayLike | None = None,
    ) -> MPCSolution:
        """Solve for the current state; never raises on solver trouble.

        Parameters
        ----------
        x0 : array_like (nx,)
            Measured state.
        x_ref : array_like (nx,) or (N + 1, nx)
            Reference: one regulation target, or one per stage ``0 .. N``.
        u_prev : array_like (nu,), optional
            Input applied last, for the rate limit of the first stage.
        input_planes : (G, g), optional
            ``G`` of shape ``(M, nu)`` (every stage) or ``(N, M, nu)``, ``g``
            ``(M,)`` or ``(N, M)``, ``M <= n_input_planes``; ``G u_k <= g``.
        state_planes : (H, h), optional
            Same for the states ``x_1 .. x_N``: ``H (M, nx)`` or ``(N, M, nx)``.
        soft_state_planes : (S, s), optional
            The same for the soft planes (``n_soft_state_planes`` slots).
        B : array_like (N, nx, nu), optional
            Input matrix of each stage (config ``time_varying_B`` only);
            omitted, every stage uses the config's ``B``.
        rate_drift : array_like (N - 1, nu), optional
            ``d_1 .. d_{N-1}`` of the rate limit (module docstring); omitted, zero.
        du_max : array_like (nu,), optional
            This solve's rate limit instead of the config's (e.g. an emergency
            deceleration beyond the comfort limit); needs a config with ``du_max``.

        Raises
        ------
        InvalidArgument
            Wrong shapes or non-finite data (caller errors, not solver trouble).
        """
        t0 = time.perf_counter()
        cfg = self.config
        x0a = self._vector(x0, cfg.nx, "x0")
        self._use_size((
            self._slot_size(state_planes, cfg.n_state_planes),
            self._slot_size(soft_state_planes, cfg.n_soft_state_planes),
        ))  # fmt: skip
        lo, hi = self._l.copy(), self._u.copy()
        lo[: cfg.nx] = hi[: cfg.nx] = -x0a
        rate_limit = cfg.du_max
        if du_max is not None:
            if self._layout.rate is None:
                raise InvalidArgument("du_max given but the config has no rate limit")
            rate_limit = self._vector(du_max, cfg.nu, "du_max")
            if np.any(rate_limit < 0):
                raise InvalidArgument(f"du_max must be >= 0, got {rate_limit.tolist()}")
            lo[self._layout.rate] = np.tile(-rate_limit, cfg.N)
            hi[self._layout.rate] = np.tile(rate_limit, cfg.N)
        if u_prev is not None and self._layout.rate is not None:
            up = self._vector(u_prev, cfg.nu, "u_prev")
            r0 = self._layout.rate.start
            lo[r0 : r0 + cfg.nu] = up - rate_limit
            hi[r0 : r0 + cfg.nu] = up + rate_limit
        drift = self._rate_drift(rate_drift, lo, hi)
        data = self._A.data.copy()
        b_stages = self._fill_b(data, B)
        inp = self._fill_planes(
            data, hi, input_planes, "input", self._layout.inp, cfg.n_input_planes
        )
        lay = self._layout
        sta = self._fill_planes(data, hi, state_planes, "state", lay.state, lay.n_state)
        soft = self._fill_planes(data, hi, soft_state_planes, "soft state", lay.soft, lay.n_soft)
        q = self._linear_cost(x_ref)
        u_given = None if u_prev is None else np.array(u_prev, dtype=float)
        self._problem_parts = (x0a, self._ref, u_given, inp, sta, b_stages, soft, drift)
        self._problem = None
        self._A.data[:] = data
        lo_t, hi_t = self._tightened(lo, hi)
        self._solver.update(q=q, l=lo_t, u=hi_t, Ax=data)
        if self._last_good is not None and self.config.shift_warm_start:
            self._solver.warm_start(*self._shifted(x0a))
        return self._solve(lo, hi, q, t0)

    def _tightened(self, lo, hi) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Inequality bounds pulled in by ``backoff`` (equalities untouched).

        ADMM stops with a small residual; solving against slightly tighter
        bounds makes the returned point satisfy the true ones, so the costly
        accurate retry is rarely needed.
        """
        b = self.config.backoff
        if b == 0.0:
            return lo.copy(), hi.copy()
        # Not the slacks' own bound e >= 0 (``_Layout.inequality``): pulled in, it would
        # make every stage pay e = backoff of the soft penalty (about 10 % of a typical
        # tracking cost); a slack a hair below 0 only tightens its soft planes.  A bound
        # gap narrower than 2 b is set to its middle.
        return _tighten_kernel(lo, hi, b * self._layout.inequality)

    def _shifted(self, x0: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The last solution moved one step ahead: the receding-horizon guess.

        Inputs and per-stage duals move up one stage (the last stage repeats);
        the states are re-simulated from the new ``x0`` with the shifted inputs,
        so the guess satisfies the dynamics exactly.
        """
        assert self._last_good is not None
        cfg, lay = self.config, self._layout
        z, y = self._last_good
        shifted = _shift_kernel(z, x0, cfg.A, self._b_stages, lay.e0, self._a_is_identity)
        return shifted, y[lay.y_shift]

    def reset(self) -> None:
        """Drop the warm start (e.g. after a jump in the state or a new task)."""
        self._last_good = None
        self._solver.warm_start(x=np.zeros(self._layout.nz), y=np.zeros(self._layout.m))

    def _vector(self, a: ArrayLike, n: int, name: str) -> NDArray[np.float64]:
        v = np.asarray(a, dtype=float).reshape(-1)
        if v.shape != (n,) or not np.isfinite(v).all():
            raise InvalidArgument(
                f"{name} must be {n} finite numbers, got {np.asarray(a).tolist()}"
            )
        return v

    def _linear_cost(self, x_ref: ArrayLike) -> NDArray[np.float64]:
        cfg = self.config
        r = np.asarray(x_ref, dtype=float)
        if r.shape == (cfg.nx,):
            r = np.broadcast_to(r, (cfg.N + 1, cfg.nx))
        if r.shape != (cfg.N + 1, cfg.nx) or not np.isfinite(r).all():
            raise InvalidArgument(
                f"x_ref must be finite with shape ({cfg.nx},) or ({cfg.N + 1}, {cfg.nx})"
            )
        self._ref = r
        qe = np.full(self._layout.n_slack, 0.5 * cfg.soft_linear)
        return _linear_cost_kernel(r, cfg.Q, cfg.P, cfg.N * cfg.nu, qe)

    def _rate_drift(self, rate_drift: ArrayLike | None, lo, hi) -> NDArray[np.float64] | None:
        """Shift the rate rows of stages 1 .. N-1 by ``rate_drift``; returns it (a copy)."""
        if rate_drift is None:
            return None
        cfg, rate = self.config, self._layout.rate
        if rate is None:
            raise InvalidArgument("rate_drift given but the config has no du_max")
        d = np.array(rate_drift, dtype=float)
        if d.shape != (cfg.N - 1, cfg.nu) or not np.isfinite(d).all():
            raise InvalidArgument(
                f"rate_drift must be finite with shape ({cfg.N - 1}, {cfg.nu}), got {d.shape}"
            )
        later = slice(rate.start + cfg.nu, rate.stop)
        lo[later] += d.reshape(-1)
        hi[later] += d.reshape(-1)
        return d

    def _fill_b(self, data, B: ArrayLike | None) -> NDArray[np.float64]:
        """Write the stages' input matrices into the matrix data; returns them (N, nx, nu)."""
        cfg = self.config
        if B is None:
            stages = np.broadcast_to(cfg.B, (cfg.N, cfg.nx, cfg.nu))
        else:
            if not cfg.time_varying_B:
                raise InvalidArgument("B given but the config is not time_varying_B")
            stages = np.asarray(B, dtype=float)
            if stages.shape != (cfg.N, cfg.nx, cfg.nu) or not np.isfinite(stages).all():
                raise InvalidArgument(
                    f"B must be finite with shape ({cfg.N}, {cfg.nx}, {cfg.nu}), got {stages.shape}"
                )
        if cfg.time_varying_B:
            data[self._var_pos[self._layout.var_b]] = stages.reshape(-1)
        self._b_stages = stages.copy()
        return self._b_stages

    def _fill_planes(self, data, hi, planes, name: str, rows: slice, slots: int):
        """Write plane coefficients into the matrix data and offsets into ``hi``.

        Returns a copy of the planes as given (validated), or None.
        """
        cfg = self.config
        dim = cfg.nu if name == "input" else cfg.nx
        if slots == 0:
            if planes is not None and np.asarray(planes[0]).size:
                raise InvalidArgument(f"{name} planes given but the config has no slots for them")
            return None
        given = None
        coef, off = np.zeros((1, 0, dim)), np.zeros((1, 0))
        if planes is not None:
            given = tuple(a.copy() for a in self._planes_array(planes, name, dim, slots))
            coef, off = given
            if coef.ndim == 2:  # (M, dim) planes: the same at every stage
                coef, off = coef[None], off[None]
        pos = self._var_pos[self._slot_range(rows)]
        _scatter_planes(data, hi, pos, rows.start, coef, off, cfg.N, slots)
        return given

    def _slot_range(self, rows: slice) -> slice:
        lay = self._layout
        if rows == lay.inp:
            return lay.var_inp
        return lay.var_state if rows == lay.state else lay.var_soft

    def _planes_array(self, planes, name: str, dim: int, slots: int):
        cfg = self.config
        g_mat = np.asarray(planes[0], dtype=float)
        g_vec = np.asarray(planes[1], dtype=float)
        # (M, dim) planes stay 2-D (the caller broadcasts them over the stages).
        stages = () if g_mat.ndim == 2 else (cfg.N,)
        if (
            g_mat.ndim not in (2, 3)
            or g_mat.shape[:-2] != stages
            or g_mat.shape[-1] != dim
            or g_vec.shape != g_mat.shape[:-1]
        ):
            raise InvalidArgument(
                f"{name} planes must be ((M, {dim}), (M,)) or ((N, M, {dim}), (N, M))"
            )
        if g_mat.shape[-2] > slots:
            raise InvalidArgument(f"{g_mat.shape[-2]} {name} planes given, only {slots} slots")
        if not (np.isfinite(g_mat).all() and not np.isnan(g_vec).any()):
            raise InvalidArgument(f"{name} planes contain non-finite values")
        return g_mat, g_vec

    def _run_osqp(self) -> Any:
        """One OSQP solve; Ctrl-C during it (OSQP catches SIGINT and returns its
        ``OSQP_SIGINT`` status) is raised as :class:`KeyboardInterrupt`, not taken
        for solver trouble that the tracker would brake through."""
        res = self._solver.solve(raise_error=False)
        if res.info.status_val == osqp.SolverStatus.OSQP_SIGINT:
            raise KeyboardInterrupt("OSQP was interrupted (SIGINT)")
        return res

    def _solve(self, lo, hi, q, t0: float) -> MPCSolution:
        cfg = self.config
        res = self._run_osqp()
        iters, attempts = int(res.info.iter), 1
        status, viol = self._classify(res, lo, hi)
        refine = status == "solved" and cfg.refine_unpolished and self._unpolished(res)
        if status == "retry" or refine:
            # Copies: OSQP may reuse its result buffers on the next solve.
            kept = SimpleNamespace(x=res.x.copy(), y=res.y.copy(), info=res.info)
            first = (kept, status, viol)
            # Accurate retry, warm from the first attempt; tolerances restored after.
            self._solver.update_settings(eps_abs=cfg.eps_retry, eps_rel=cfg.eps_retry)
            res = self._run_osqp()
            self._solver.update_settings(eps_abs=cfg.eps_abs, eps_rel=cfg.eps_rel)
            iters, attempts = iters + int(res.info.iter), 2
            status, viol = self._classify(res, lo, hi)
            if status != "solved" and refine:
                res, status, viol = first  # the refinement failed: keep the feasible point
            elif status == "retry":
                status = "failed"
        if status != "solved":
            self._recover_warm_start()
            return MPCSolution(
                status,
                None,
                None,
                res.info.status,
                iters,
                attempts,
                viol,
                time.perf_counter() - t0,
            )
        self._last_good = (res.x.copy(), res.y.copy())
        x, u = self._unpack(res.x)
        slack = res.x[self._layout.e0 :].copy() if self._layout.n_slack else None
        cost = self._cost(x, u, slack)
        return MPCSolution(
            "solved",
            x,
            u,
            res.info.status,
            iters,
            attempts,
            viol,
            time.perf_counter() - t0,
            cost,
            slack,
        )

    def _cost(self, x: NDArray[np.float64], u: NDArray[np.float64], slack) -> float:
        """``J`` of the docstring (with the slack penalty), recomputed from the
        solution (OSQP's objective lacks the constant ``r' Q r`` terms)."""
        cfg = self.config
        stage = _cost_kernel(x, self._ref, u, cfg.Q, cfg.P, cfg.R)
        soft = 0.0
        if slack is not None:
            soft = float(cfg.soft_quadratic * slack @ slack + cfg.soft_linear * slack.sum())
        return float(stage) + soft

    def _unpolished(self, res) -> bool:
        """Whether polishing was requested and failed on this result."""
        polishing = bool(self.config.osqp_options.get("polishing", True))
        return polishing and int(getattr(res.info, "status_polish", 1)) < 0

    def _classify(self, res, lo, hi) -> tuple[str, float]:
        st = res.info.status_val
        if st in (
            osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE,
            osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE_INACCURATE,
        ):
            return "infeasible", math.inf
        if res.x is None or not np.isfinite(res.x).all():
            return "failed", math.inf
        A = self._A
        viol = float(_violation(A.indptr, A.indices, A.data, res.x, lo, hi))
        if st == osqp.SolverStatus.OSQP_NON_CVX:
            return "failed", viol
        if viol <= self.config.max_violation and st != osqp.SolverStatus.OSQP_DUAL_INFEASIBLE:
            # Solved, inaccurate, or stopped by a limit: a point that meets every
            # constraint is safe to apply even if not quite optimal.
            return "solved", viol
        if st == osqp.SolverStatus.OSQP_TIME_LIMIT_REACHED:
            return "failed", viol  # no time left for a retry
        return "retry", viol

    def _recover_warm_start(self) -> None:
        # An infeasibility certificate is a terrible warm start: go back to the last solution.
        if self._last_good is not None:
            self._solver.warm_start(x=self._last_good[0], y=self._last_good[1])
        else:
            self._solver.warm_start(x=np.zeros(self._layout.nz), y=np.zeros(self._layout.m))

    def _unpack(self, z: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        cfg = self.config
        nxs, e0 = (cfg.N + 1) * cfg.nx, self._layout.e0
        return z[:nxs].reshape(cfg.N + 1, cfg.nx).copy(), z[nxs:e0].reshape(cfg.N, cfg.nu).copy()
