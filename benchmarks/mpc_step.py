"""Per-step time of the wheelchair MPC tracker beside cvxpy and SLSQP on the same QP.

A 300-step closed loop (0.2 s steps, 60 s): the wheelchair (a unicycle,
integrated exactly inside this script) follows a 35 m S-shaped corridor path
with waypoints every 1 m, between synthetic obstacle polygons -- boxes along
both walls and four walking pedestrians (squares moving at 1.2 m/s).  At each
step the 10 to 20 obstacles nearest to the chair are passed to
:class:`crowdplan.tracking.WheelchairMPC`, which turns each into one
half-plane constraint on every predicted state.

Measured, in the same run and on the same problems:

* ``tracker.step`` -- the whole control step: half-planes, speed polygon,
  ``LinearMPC.solve`` (OSQP update + warm-started solve + accuracy check),
  command and joystick.
* ``LinearMPC.solve`` -- the bare QP part of it.
* ``tracker.step, full-size QP`` -- a second tracker stepped on the same
  states and obstacles whose QP always carries every plane slot
  (``slot_step=None``, the layout before slot sizes): the same-run ratio of
  what the slot sizes save.
* ``tracker.step, polished`` -- the same with OSQP's solution polishing on
  (``solver_polish=True``, the default before it was turned off for speed): what
  turning it off saves.  What it costs shows in the objective gap of
  ``LinearMPC.solve`` (with polishing on: 1.8e-4 median, 1.5e-2 max).
* ``cvxpy`` -- the same MPC problem (the data the tracker used, taken from
  ``tracker.mpc.last_problem``) written in cvxpy with DPP Parameters, set up
  once, parameters updated every step; solved with OSQP (eps 1e-4, polish) and
  with Clarabel.
* ``scipy SLSQP`` -- the same QP, condensed to the inputs with exact
  gradients, every 10th step (30 solves; it is ~30x slower).

The tracker runs its closed loop alone (pass 1); the two variants are then
stepped on the recorded states and obstacles, each in its own pass, and the
peers solve the recorded problems in order (pass 3).  Stepped side by side
within each step, every solver evicted the others' data from the caches: the
first tracker's step measured 1.75 ms CPU median against 1.22 ms alone, at
load ~6.

Wall times (``perf_counter``) and, for the tracker steps and peers, this
thread's CPU time (``thread_time``, read outside the wall interval): on a
loaded machine the wall times carry the waits for a core, the CPU times
what the step costs.

Statistics are over steps 1..299 (the cold step 0 is listed apart), with the
chair driven by the tracker's own commands.  Each tracker is prepared before
its loop (``WheelchairMPC.prepare``: the QP of every plane-slot count, and
numba's kernels loaded), as the navigator does when it is made; the per-run
lines give the time it took and how many QPs were still set up in the loop
(a few ms each; ``--lazy`` skips the preparation to show them).  Objective gaps are relative to
Clarabel's optimum of the same problem; the tracker solves the QP with its
constraints pulled in by a 3e-4 back-off (see ``crowdplan/tracking/mpc.py``),
which costs a little objective, so its gap is positive by design.

Usage::

    pip install cvxpy       # for this script only
    python benchmarks/mpc_step.py [--runs 3] [--steps 300] [--no-peers] [--lazy]

Prints a Markdown table on stdout.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time
import warnings
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize
from shapely.geometry import Point, Polygon

from crowdplan.tracking import WheelchairMPC, WheelchairParams
from crowdplan.tracking.mpc import LinearMPC, MPCProblem

TAU = 0.2
FULL = "tracker.step, full-size QP (slot_step=None)"
POLISHED = "tracker.step, polished (solver_polish=True)"
BIG = 1e6  # stands for an infinite offset where a solver needs a finite number


# -- the scene ------------------------------------------------------------------------------
def corridor_path() -> np.ndarray:
    x = np.arange(0.0, 36.0, 1.0)
    return np.column_stack((x, 1.5 * np.sin(x / 5.0)))


def static_boxes(path: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
    boxes = []
    for x in np.arange(1.0, 37.0, 1.6):
        yc = 1.5 * math.sin(x / 5.0)
        for side in (-1.0, 1.0):
            c = np.array([x + rng.uniform(-0.3, 0.3), yc + side * rng.uniform(1.4, 2.0)])
            half = rng.uniform(0.15, 0.35, 2)
            boxes.append(c + np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half)
    return boxes


def pedestrians(t: float) -> list[np.ndarray]:
    """Four people walking against the chair at 1.2 m/s, 1.1 m beside the path."""
    out = []
    for i, (x0, side) in enumerate(((12.0, 1), (18.0, -1), (25.0, 1), (31.0, -1))):
        x = x0 - 1.2 * t + 0.0 * i
        y = 1.5 * math.sin(x / 5.0) + side * 1.1
        out.append(np.array([[x - 0.2, y - 0.2], [x + 0.2, y - 0.2], [x + 0.2, y + 0.2],
                             [x - 0.2, y + 0.2]]))  # fmt: skip
    return out


def nearest(obstacles: list[np.ndarray], xy: np.ndarray, lo: int = 10, hi: int = 20):
    """Everything within 8 m (laser range), but at least ``lo`` and at most ``hi``."""
    d = np.array([np.min(np.hypot(*(o - xy).T)) for o in obstacles])
    order = np.argsort(d)
    k = int(np.clip(np.count_nonzero(d <= 8.0), lo, hi))
    return [obstacles[i] for i in order[:k]]


def unicycle(s: np.ndarray, v: float, w: float, dt: float) -> np.ndarray:
    x, y, th = s
    if abs(w) < 1e-12:
        return np.array([x + v * dt * math.cos(th), y + v * dt * math.sin(th), th])
    th2 = th + w * dt
    return np.array([x + v / w * (math.sin(th2) - math.sin(th)),
                     y - v / w * (math.cos(th2) - math.cos(th)), th2])  # fmt: skip


# -- peers on the same problem ------------------------------------------------------------------
class CvxpyMPC:
    """The tracker's QP in cvxpy with DPP Parameters (built once).

    The same problem as :class:`crowdplan.tracking.mpc.LinearMPC` builds: the
    per-stage input matrices ``B_k`` (the axle moves along the predicted
    heading), speed polygon, rate limit (with the turn drift), hard state
    planes, and the soft body planes with one slack per stage and its penalty
    ``soft_quadratic e^2 + soft_linear e``.
    """

    def __init__(self, cfg, solver: str) -> None:
        import cvxpy as cp

        self.cp, self.solver, self.cfg = cp, solver, cfg
        n, nx, nu = cfg.N, cfg.nx, cfg.nu
        mi, ms, mf = cfg.n_input_planes, cfg.n_state_planes, cfg.n_soft_state_planes
        self.x = cp.Variable((n + 1, nx))
        self.u = cp.Variable((n, nu))
        self.x0 = cp.Parameter(nx)
        self.ref = cp.Parameter((n + 1, nx))
        self.u_prev = cp.Parameter(nu)
        self.drift = cp.Parameter((n - 1, nu))
        self.B = [cp.Parameter((nx, nu)) for _ in range(n)]
        self.G = [cp.Parameter((mi, nu)) for _ in range(n)]
        self.g = cp.Parameter((n, mi))
        self.H = [cp.Parameter((ms, nx)) for _ in range(n)]
        self.h = cp.Parameter((n, ms))
        Qh, Rh, Ph = (np.linalg.cholesky(m) for m in (cfg.Q, cfg.R, cfg.P))
        x, u = self.x, self.u
        cost = sum(cp.sum_squares(Qh.T @ (x[k] - self.ref[k])) + cp.sum_squares(Rh.T @ u[k])
                   for k in range(n)) + cp.sum_squares(Ph.T @ (x[n] - self.ref[n]))  # fmt: skip
        cons = [x[0] == self.x0]
        cons += [x[k + 1] == cfg.A @ x[k] + self.B[k] @ u[k] for k in range(n)]
        cons += [cp.abs(u[0] - self.u_prev) <= cfg.du_max]
        cons += [cp.abs(u[k] - u[k - 1] - self.drift[k - 1]) <= cfg.du_max for k in range(1, n)]
        cons += [self.G[k] @ u[k] <= self.g[k] for k in range(n)]
        cons += [self.H[k] @ x[k + 1] <= self.h[k] for k in range(n)]
        self.S = self.s = self.e = None
        if mf:
            self.e = cp.Variable(n, nonneg=True)
            self.S = [cp.Parameter((mf, nx)) for _ in range(n)]
            self.s = cp.Parameter((n, mf))
            cons += [self.S[k] @ x[k + 1] <= self.s[k] + self.e[k] for k in range(n)]
            cost += cfg.soft_quadratic * cp.sum_squares(self.e) + cfg.soft_linear * cp.sum(self.e)
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        assert self.problem.is_dpp()

    def solve(self, pb: MPCProblem) -> tuple[tuple[float, float], float, np.ndarray]:
        c0 = time.thread_time()
        t0 = time.perf_counter()
        self.x0.value = pb.x0
        self.ref.value = np.asarray(pb.x_ref)
        self.u_prev.value = pb.u_prev
        self.drift.value = _drift(self.cfg, pb)
        G, g = pb.input_planes
        H, h = pb.state_planes
        for k in range(len(self.G)):
            self.B[k].value = pb.B[k]
            self.G[k].value = G[k]
            self.H[k].value = H[k]
        self.g.value = np.minimum(g, BIG)
        self.h.value = np.minimum(h, BIG)
        if self.S is not None:
            S, sv = pb.soft_state_planes
            for k in range(len(self.S)):
                self.S[k].value = S[k]
            self.s.value = np.minimum(sv, BIG)
        if self.solver == "OSQP":
            self.problem.solve(solver="OSQP", warm_start=True, eps_abs=1e-4, eps_rel=1e-4,
                               polish=True, max_iter=4000)  # fmt: skip
        else:
            self.problem.solve(solver=self.solver)
        t1 = time.perf_counter()
        return (t1 - t0, time.thread_time() - c0), float(self.problem.value), self.u.value


def _drift(cfg, pb: MPCProblem) -> np.ndarray:
    """The rate limit's drift ``d_1 .. d_{N-1}`` of the problem (zeros if none)."""
    if pb.rate_drift is None:
        return np.zeros((cfg.N - 1, cfg.nu))
    return np.asarray(pb.rate_drift)


def condensed(cfg, pb: MPCProblem):
    """Cost ``z' Hq z + 2 f' z + c`` and constraints ``C z <= d`` in ``z = (u, e)``.

    ``u`` the inputs (N nu), ``e`` the stage slacks of the soft planes (N, or
    none without soft planes); the states are eliminated through the per-stage
    input matrices ``B_k`` of the problem.
    """
    n, nx, nu = cfg.N, cfg.nx, cfg.nu
    B = np.asarray(pb.B) if pb.B is not None else np.broadcast_to(cfg.B, (n, nx, nu))
    S = np.zeros(((n + 1) * nx, n * nu))
    X0 = np.zeros((n + 1) * nx)
    for k in range(n + 1):
        X0[k * nx : (k + 1) * nx] = np.linalg.matrix_power(cfg.A, k) @ pb.x0
        for j in range(k):
            S[k * nx : (k + 1) * nx, j * nu : (j + 1) * nu] = (
                np.linalg.matrix_power(cfg.A, k - 1 - j) @ B[j]
            )
    W = np.kron(np.eye(n + 1), cfg.Q)
    W[-nx:, -nx:] = cfg.P
    r = np.asarray(pb.x_ref).ravel()
    Hu = S.T @ W @ S + np.kron(np.eye(n), cfg.R)
    fu = S.T @ W @ (X0 - r)
    c0 = float((X0 - r) @ W @ (X0 - r))
    D = np.eye(n * nu) - np.eye(n * nu, k=-nu)
    e0 = np.concatenate((pb.u_prev, _drift(cfg, pb).ravel()))
    dmax = np.tile(cfg.du_max, n)
    G, g = pb.input_planes
    H, h = pb.state_planes
    Gb = np.zeros((g.size, n * nu))
    Hb = np.zeros((h.size, (n + 1) * nx))
    for k in range(n):
        Gb[k * g.shape[1] : (k + 1) * g.shape[1], k * nu : (k + 1) * nu] = G[k]
        Hb[k * h.shape[1] : (k + 1) * h.shape[1], (k + 1) * nx : (k + 2) * nx] = H[k]
    C = np.vstack((D, -D, Gb, Hb @ S))
    d = np.concatenate((dmax + e0, dmax - e0, g.ravel(), h.ravel() - Hb @ X0))
    soft = pb.soft_state_planes
    ne = n if soft is not None and soft[1].shape[1] else 0
    if ne:
        Sm, sv = soft
        mf = sv.shape[1]
        Sb = np.zeros((sv.size, (n + 1) * nx))
        E = np.zeros((sv.size, ne))
        for k in range(n):
            Sb[k * mf : (k + 1) * mf, (k + 1) * nx : (k + 2) * nx] = Sm[k]
            E[k * mf : (k + 1) * mf, k] = -1.0  # S x - e <= s
        C = np.vstack((np.hstack((C, np.zeros((len(C), ne)))),
                       np.hstack((Sb @ S, E)),
                       np.hstack((np.zeros((ne, n * nu)), -np.eye(ne)))))  # fmt: skip
        d = np.concatenate((d, sv.ravel() - Sb @ X0, np.zeros(ne)))
    Hq = np.zeros((n * nu + ne, n * nu + ne))
    Hq[: n * nu, : n * nu] = Hu
    Hq[n * nu :, n * nu :] = cfg.soft_quadratic * np.eye(ne)
    f = np.concatenate((fu, np.full(ne, 0.5 * cfg.soft_linear)))
    keep = np.isfinite(d)
    return Hq, f, c0, C[keep], d[keep]


def slsqp(cfg, pb: MPCProblem) -> tuple[tuple[float, float], float, np.ndarray, float]:
    cpu0 = time.thread_time()
    t0 = time.perf_counter()
    Hq, f, c0, C, d = condensed(cfg, pb)
    res = minimize(lambda z: z @ Hq @ z + 2 * f @ z + c0, np.zeros(len(f)),
                   jac=lambda z: 2 * Hq @ z + 2 * f, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda z: d - C @ z, "jac": lambda z: -C}],
                   options={"ftol": 1e-10, "maxiter": 500})  # fmt: skip
    viol = float(max(np.max(C @ res.x - d), 0.0))
    u = res.x[: cfg.N * cfg.nu].reshape(cfg.N, cfg.nu)
    t1 = time.perf_counter()
    return (t1 - t0, time.thread_time() - cpu0), float(res.fun), u, viol


def violation(cfg, pb: MPCProblem, u: np.ndarray) -> float:
    """Largest violation of the hard constraints by the inputs ``u`` (the soft
    planes always hold with the smallest slack, so they are not counted)."""
    _, _, _, C, d = condensed(cfg, pb)
    nz = cfg.N * cfg.nu
    hard = ~np.any(C[:, nz:] != 0, axis=1)  # rows without a slack
    return float(max(np.max(C[hard, :nz] @ u.ravel() - d[hard]), 0.0))


# -- the run ------------------------------------------------------------------------------------
@dataclass
class Series:
    times: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)  # this thread's CPU time, s
    gaps: list[float] = field(default_factory=list)
    viol: list[float] = field(default_factory=list)
    iters: list[int] = field(default_factory=list)
    statuses: Counter = field(default_factory=Counter)
    step0: float = math.nan


def run_once(
    steps: int, peers: bool, seed: int, prepare: bool = True
) -> tuple[dict[str, Series], dict]:
    rng = np.random.default_rng(seed)
    path = corridor_path()
    boxes = static_boxes(path, rng)
    tracker = WheelchairMPC()
    _, prepare_s = timed(tracker.prepare) if prepare else (None, (math.nan, math.nan))
    tracker.set_path(path)
    cfg = tracker.mpc.config
    names = ["tracker.step", "LinearMPC.solve", FULL, POLISHED]
    if peers:
        names += ["cvxpy+OSQP (DPP)", "cvxpy+Clarabel (DPP)", "scipy SLSQP (every 10th)"]
    out = {n: Series() for n in names}
    # Pass 1: the tracker alone in its closed loop, as a robot's control loop runs it.
    s = np.array([0.0, 0.0, 0.0])
    scene, u_log, clearance = [], [], math.inf  # scene: (state, obstacles, problem, solution)
    steady_ms = []  # wall times of the steps (1..) that did not set up a new slot size
    setups_before = tracker.mpc.setups
    for k in range(steps):
        t = k * TAU
        obs = nearest(boxes + pedestrians(t), s[:2])
        setups = tracker.mpc.setups
        cmd, dt = timed(tracker.step, s, t, obs)
        if k and tracker.mpc.setups == setups:
            steady_ms.append(1e3 * dt[0])
        sol = cmd.info.get("mpc")
        record(out["tracker.step"], k, dt, cmd.status)
        if sol is not None:
            record(out["LinearMPC.solve"], k, (sol.solve_time_s, math.nan), sol.status,
                   sol.iterations)  # fmt: skip
        scene.append((s, obs, tracker.mpc.last_problem if sol is not None else None, sol))
        u_log.append(cmd.info["u_p"])
        p = Point(s[0] + 0.5 * math.cos(s[2]), s[1] + 0.5 * math.sin(s[2]))
        clearance = min(clearance, min(Polygon(o).distance(p) for o in obs))
        s = unicycle(s, cmd.v, cmd.w, TAU)
        if tracker.done:
            break
    # Pass 2: variants of the tracker on the same states and obstacles, each alone: the
    # full-size QP (every plane slot, the layout before slot sizes) and polishing on.
    full = WheelchairMPC()
    full.mpc = LinearMPC(dataclasses.replace(cfg, slot_step=None))
    polished = WheelchairMPC(WheelchairParams(solver_polish=True))
    for name, variant in ((FULL, full), (POLISHED, polished)):
        if prepare:
            variant.prepare()
        variant.set_path(path)
        for i, (state, obs, _, _) in enumerate(scene):
            cmd, dt = timed(variant.step, state, i * TAU, obs)
            record(out[name], i, dt, cmd.status)
    # Pass 3: the peers on the tracker's own problems, in order (their warm starts).
    if peers:
        cvx = {"cvxpy+OSQP (DPP)": CvxpyMPC(cfg, "OSQP"),
               "cvxpy+Clarabel (DPP)": CvxpyMPC(cfg, "CLARABEL")}  # fmt: skip
        for i, (_, _, problem, sol) in enumerate(scene):
            if problem is not None:
                compare(out, cvx, cfg, problem, sol, i)
    n_obs = [len(obs) for _, obs, _, _ in scene]
    u = np.array(u_log)
    loop = {
        "steps": len(scene),
        "obstacles": (min(n_obs), max(n_obs)),
        "prepare (ms)": 1e3 * prepare_s[0],
        "QP set-ups (slot sizes) in the loop": tracker.mpc.setups - setups_before,
        "tracker.step wall p99 without the set-up steps (ms)": pct(steady_ms, 99),
        "max |u|": float(np.hypot(u[:, 0], u[:, 1]).max()),
        "max |du|": float(np.abs(np.diff(np.vstack((np.zeros(2), u)), axis=0)).max()),
        "min distance from P to an obstacle (m)": clearance,
        "progress x": float(s[0]),
    }
    return out, loop


def timed(fn, *args):
    """``fn(*args)`` and its ``(wall s, CPU s)``.

    The CPU clock (this thread's) is read outside the wall-clock interval: on
    this machine reading it is a slow system call under load, which would
    otherwise inflate the wall time it brackets.  The machine's load inflates
    wall times; CPU time is what the step itself costs (single-threaded).
    """
    c0 = time.thread_time()
    t0 = time.perf_counter()
    out = fn(*args)
    t1 = time.perf_counter()
    return out, (t1 - t0, time.thread_time() - c0)


def record(series: Series, k: int, dt, status: str, iters: int | None = None) -> None:
    """Log one step: ``dt = (wall s, CPU s)``."""
    series.statuses[status] += 1
    if k == 0:
        series.step0 = dt[0]
        return
    series.times.append(dt[0])
    series.cpu.append(dt[1])
    if iters is not None:
        series.iters.append(iters)


def compare(out, cvx, cfg, pb, sol, k) -> None:
    ref_obj = None
    results = {}
    for name, solver in cvx.items():
        dt, obj, u = solver.solve(pb)
        results[name] = (dt, obj, u)
        if "Clarabel" in name:
            ref_obj = obj
    for name, (dt, obj, u) in results.items():
        record(out[name], k, dt, solver_status(cvx[name]))
        if ref_obj is not None and k > 0:
            out[name].gaps.append((obj - ref_obj) / max(abs(ref_obj), 1e-9))
            out[name].viol.append(violation(cfg, pb, u))
    if sol.ok and ref_obj is not None and k > 0:
        out["LinearMPC.solve"].gaps.append((sol.cost - ref_obj) / max(abs(ref_obj), 1e-9))
        out["LinearMPC.solve"].viol.append(violation(cfg, pb, sol.u))
    if k % 10 == 0:
        dt, obj, _, viol = slsqp(cfg, pb)
        name = "scipy SLSQP (every 10th)"
        record(out[name], k, dt, "solved")
        if ref_obj is not None and k > 0:
            out[name].gaps.append((obj - ref_obj) / max(abs(ref_obj), 1e-9))
            out[name].viol.append(viol)


def solver_status(solver: CvxpyMPC) -> str:
    return str(solver.problem.status)


def pct(values, q):
    return float(np.percentile(values, q)) if len(values) else math.nan


def main() -> None:
    warnings.filterwarnings("ignore", message="Solution may be inaccurate")  # counted in statuses
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument(
        "--lazy", action="store_true", help="do not prepare the trackers (sizes set up in the loop)"
    )
    args = ap.parse_args()
    runs = [run_once(args.steps, not args.no_peers, seed=r, prepare=not args.lazy)
            for r in range(args.runs)]  # fmt: skip
    print(f"{args.runs} run(s), {args.steps} steps of {TAU} s; statistics over steps 1..N-1\n")
    print("| what | wall ms: median [min, max over runs] | wall p99 | wall max | "
          "CPU ms: median | CPU p99 | CPU max | wall median / LinearMPC.solve wall median "
          "(same run) | CPU median / tracker.step CPU median (same run) | "
          "wall median / 200 ms | step 0 wall ms | OSQP iters med/max | statuses | "
          "max constraint violation | objective gap vs Clarabel (median, max) |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---|")
    base = [statistics.median(r[0]["LinearMPC.solve"].times) for r in runs]
    base_cpu = [statistics.median(r[0]["tracker.step"].cpu) for r in runs]
    for name in runs[0][0]:
        series = [r[0][name] for r in runs]
        med = [statistics.median(x.times) for x in series if x.times]
        # Ratios within each run (the machine's load varies between runs), then their median.
        ratio = statistics.median(m / b for m, b in zip(med, base, strict=True))
        cpu_med = [statistics.median(x.cpu) if x.cpu and x.cpu[0] == x.cpu[0] else math.nan
                   for x in series]  # fmt: skip
        cpu_ratio = statistics.median(m / b for m, b in zip(cpu_med, base_cpu, strict=True))
        all_t = np.concatenate([x.times for x in series]) * 1e3
        all_c = np.concatenate([x.cpu for x in series]) * 1e3
        iters = np.concatenate([x.iters for x in series]) if series[0].iters else None
        gaps = np.concatenate([x.gaps for x in series]) if series[0].gaps else None
        viol = max((max(x.viol) for x in series if x.viol), default=math.nan)
        statuses = sum((x.statuses for x in series), Counter())
        it = f"{np.median(iters):.0f}/{iters.max()}" if iters is not None and len(iters) else "-"
        gap = f"{np.median(gaps):.1e}, {gaps.max():.1e}" if gaps is not None else "-"
        print(f"| {name} | {1e3 * statistics.median(med):.3f} [{1e3 * min(med):.3f}, "
              f"{1e3 * max(med):.3f}] | {pct(all_t, 99):.3f} | {all_t.max():.3f} | "
              f"{np.median(all_c):.3f} | {pct(all_c, 99):.3f} | {all_c.max():.3f} | {ratio:.2f}x | "
              f"{cpu_ratio:.2f}x | "
              f"{100 * np.median(all_t) / 200:.2f}% | {1e3 * series[0].step0:.2f} | {it} | "
              f"{dict(statuses)} | {viol:.1e} | {gap} |")  # fmt: skip
    print()
    for i, (_, loop) in enumerate(runs):
        print(f"- run {i}: " + ", ".join(f"{k} = {_fmt(v)}" for k, v in loop.items()))


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4f}"
    return str(v)


if __name__ == "__main__":
    main()
