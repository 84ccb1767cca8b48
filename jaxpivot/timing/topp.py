"""Time-optimal path parameterisation on a grid: the discretised LP and two ways to solve it.

Notation. The path q(s), s ∈ [0, 1], is sampled on a grid 0 = s_0 < … < s_{N-1} = 1 with steps
Δ_i = s_{i+1} − s_i (see :func:`make_grid`). The unknowns are b_i = ṡ(s_i)² (≥ 0) and
a_i = s̈ on [s_i, s_{i+1}] (constant there), linked by b_{i+1} = b_i + 2 a_i Δ_i (exact for
constant s̈). With q'_i = q'(s_i), q''_i = q''(s_i):

* velocity, every grid point (the last one included):  q'_ij² b_i ≤ v_j²
* acceleration at both ends of every interval ("interpolation" discretisation, the default of
  TOPP-RA's ``JointAccelerationConstraint``):
  |q'_ij a_i + q''_ij b_i| ≤ A_j   and   |q'_{i+1,j} a_i + q''_{i+1,j} b_{i+1}| ≤ A_j
* b_0 = 0 (start at rest), b_{N-1} = b_end.

The feasible set is a convex polytope; "maximise Σ b" is an LP, a standard convex surrogate of
the traversal time Σ 2Δ_i/(√b_i + √b_{i+1}) (the time is what we report and compare).

Solvers:

* :func:`solve_passes` (default): reachability passes, the algorithm of TOPP-RA (Pham & Pham
  2018) in closed form. A backward pass computes the controllable intervals K_i = [lo_i, hi_i] of
  b_i from which b_end can be reached; a greedy forward pass from b_0 = 0 takes the largest
  admissible b_{i+1} ∈ K_{i+1}. Each stage is a 2-variable problem whose constraints, written as
  bounds on b_{i+1} = b_i + 2Δ_i a_i, are affine in b_i, so every step is a min/max over 2n
  affine functions (pruned to the two that can bind where that is exact): no iterative solver.
  Feasibility (is b_end reachable from rest?) and the largest reachable b_end are exact. The
  greedy profile equals TOPP-RA's (durations agree to ~1e-6); where a constraint's coefficient
  β = 1 − 2Δκ is negative (sharp curvature relative to Δ) a higher b_i can lower the best
  b_{i+1}, so the greedy profile is not always the LP optimum: the LP is up to ~1e-4 shorter at
  N = 500 and ~4e-3 at N = 100 on Baxter paths (the gap shrinks like O(Δ²)).
* :func:`solve_lp`: the LP formulated symbolically with CasADi and solved by HiGHS through
  ``casadi.qpsol`` (a linear objective is a QP with zero Hessian; HiGHS is CasADi's bundled LP
  solver, an exact active-set/simplex code, silent with ``output_flag False``). The problem is
  **built once per (N, n)** (:func:`lp_build_count` counts builds) with the path data q', q'' as
  parameters (with the steps Δ_i); limits and boundary values go in as bounds at call time.

Unlike TOPP-RA, the velocity bound at the last grid point is part of the problem.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

_BIG = 1e30          # stands for "unbounded" in the passes (keeps the arithmetic finite)
_ZERO_C = 1e-12      # |q'_j| below this (rad per unit s) makes a row a pure bound on b


@dataclass(frozen=True, eq=False)
class GridProblem:
    """Path data and limits on the grid, plus the per-stage coefficients the passes use.

    Attributes:
        s: the grid s_i, (N,).
        dq, ddq: q'(s_i), q''(s_i), (N, n).
        vmax, amax: joint limits used in the problem, rad/s and rad/s², (n,).
        delta: grid steps Δ_i, (N-1,).
        vcap: velocity bound on b at each grid point, (N,): min_j v_j² / q'_ij².
        cap: every bound on b_i that does not involve the next stage, (N-1,).
        beta, omega: stage i maps b_i to b_{i+1} ∈ [max_r(β_ir b_i − ω_ir), min_r(β_ir b_i + ω_ir)],
            (N-1, 2n); rows 0..n-1 are the acceleration constraints at s_i, n..2n-1 at s_{i+1}.
    """

    s: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    vmax: np.ndarray
    amax: np.ndarray
    delta: np.ndarray
    vcap: np.ndarray
    cap: np.ndarray
    beta: np.ndarray
    omega: np.ndarray

    @property
    def n_grid(self) -> int:
        return self.dq.shape[0]


def build_grid_problem(s, dq, ddq, vmax, amax) -> GridProblem:
    """Stage coefficients for q' = ``dq`` and q'' = ``ddq`` ((N, n)) on the grid ``s`` (N,)."""
    s = np.asarray(s, dtype=float)
    dq = np.asarray(dq, dtype=float)
    ddq = np.asarray(ddq, dtype=float)
    vmax = np.asarray(vmax, dtype=float)
    amax = np.asarray(amax, dtype=float)
    delta = np.diff(s)
    dcol = delta[:, None]
    with np.errstate(divide="ignore"):
        vcap = np.min(np.where(dq != 0.0, vmax**2 / dq**2, np.inf), axis=1)
    # rows |c a + d b| <= A in terms of (a_i, b_i)
    c = np.concatenate([dq[:-1], dq[1:] + 2.0 * dcol * ddq[1:]], axis=1)      # (N-1, 2n)
    d = np.concatenate([ddq[:-1], ddq[1:]], axis=1)
    A = np.concatenate([amax, amax])
    small = np.abs(c) <= _ZERO_C
    csafe = np.where(small, 1.0, c)
    kappa = np.where(small, 0.0, d / csafe)             # a ∈ [-w - κ b, w - κ b]
    w = np.where(small, np.inf, A / np.abs(csafe))
    with np.errstate(divide="ignore", invalid="ignore"):
        zero_c_cap = np.min(np.where(small & (d != 0.0), A / np.abs(d), np.inf), axis=1)
        # the a-interval is non-empty: |κ_r - κ_r'| b <= w_r + w_r' for every pair of rows
        r1, r2 = np.triu_indices(kappa.shape[1], 1)
        pair = ((w[:, r1] + w[:, r2]) / np.abs(kappa[:, r1] - kappa[:, r2])).min(axis=1)
    cap = np.minimum.reduce([vcap[:-1], zero_c_cap, pair])
    beta = 1.0 - 2.0 * dcol * kappa
    omega = np.minimum(2.0 * dcol * w, _BIG)
    return GridProblem(s=s, dq=dq, ddq=ddq, vmax=vmax, amax=amax, delta=delta,
                       vcap=np.minimum(vcap, _BIG), cap=np.minimum(cap, _BIG),
                       beta=beta, omega=omega)


def _envelope2(P: np.ndarray, Q: np.ndarray, H: np.ndarray):
    """Prune min_r (P_sr x + Q_sr), x ∈ [0, H_s], to two lines per stage s where that is exact.

    Returns (P0, Q0, P1, Q1, full) lists: min(l0, l1) equals the minimum over all rows on
    [0, H_s] unless ``full[s]`` (then a third row dips below their kink and all rows are used).
    Exact because min_r l_r − min(l0, l1) is convex on each side of the kink x* of min(l0, l1):
    l0 is the lowest at 0, l1 at H, so only x* needs checking.
    """
    idx = np.arange(P.shape[0])
    r0 = np.argmin(Q, axis=1)
    with np.errstate(invalid="ignore", over="ignore"):
        r1 = np.argmin(P * H[:, None] + Q, axis=1)
        P0, Q0, P1, Q1 = P[idx, r0], Q[idx, r0], P[idx, r1], Q[idx, r1]
        dP = P0 - P1
        xs = np.where(dP != 0.0, (Q1 - Q0) / np.where(dP != 0.0, dP, 1.0), 0.0)
        kink = P0 * xs + Q0
        below = (P * xs[:, None] + Q) < (kink - 1e-12 * np.abs(kink))[:, None]
        full = (xs > 0.0) & (xs < H) & below.any(axis=1)
    return P0.tolist(), Q0.tolist(), P1.tolist(), Q1.tolist(), full.tolist()


@dataclass(frozen=True, eq=False)
class _Passes:
    """Per-stage data of the passes (lists where every stage is visited, arrays otherwise)."""

    ib_pos: np.ndarray   # (N-1, 2n): all rows, used where lo > 0 or the pruning is not exact
    ob_pos: np.ndarray
    ib_neg: np.ndarray
    ob_neg: np.ndarray
    cap: list
    cap0: list
    back: tuple          # two-line pruning of the backward step (lo = 0)
    beta: np.ndarray
    omega: np.ndarray
    fwd: tuple           # two-line pruning of the forward step


def _pass_data(p: GridProblem) -> _Passes:
    beta, omega = p.beta, p.omega
    pos = beta > 0.0
    neg = beta < 0.0
    with np.errstate(divide="ignore"):
        ib_pos = np.where(pos, 1.0 / np.where(pos, beta, 1.0), 0.0)
        ob_pos = np.where(pos, omega / np.where(pos, beta, 1.0), np.inf)
        ib_neg = np.where(neg, -1.0 / np.where(neg, beta, -1.0), 0.0)
        ob_neg = np.where(neg, -omega / np.where(neg, beta, -1.0), np.inf)
    cap0 = np.minimum(p.cap, ob_neg.min(axis=1))       # stage cap when lo_{i+1} = 0
    h_next = np.concatenate([cap0[1:], p.vcap[-1:]])    # bound on hi_{i+1}
    return _Passes(ib_pos, ob_pos, ib_neg, ob_neg, p.cap.tolist(), cap0.tolist(),
                   _envelope2(ib_pos, ob_pos, h_next), beta, omega, _envelope2(beta, omega, cap0))


def _backward(d: _Passes, lo_end: float, hi_end: float, free_hi=None):
    """Controllable intervals [lo_i, hi_i] (lists), or None if some K_i is empty.

    With ``free_hi`` (the free-end pass), stops where the intervals coincide with it and
    returns the index m from which (downwards) they are equal.
    """
    N = len(d.cap) + 1
    lo = [0.0] * N
    hi = [0.0] * N
    lo[-1], hi[-1] = lo_end, hi_end
    l, h = lo_end, hi_end
    P0, Q0, P1, Q1, full = d.back
    for i in range(N - 2, -1, -1):
        if l > 0.0:
            ibp, obp = d.ib_pos[i].tolist(), d.ob_pos[i].tolist()
            ibn, obn = d.ib_neg[i].tolist(), d.ob_neg[i].tolist()
            hn = d.cap[i]
            ln = 0.0
            for r in range(len(ibp)):
                x = h * ibp[r] + obp[r]
                if x < hn:
                    hn = x
                x = l * ibp[r] - obp[r]
                if x > ln:
                    ln = x
                x = obn[r] - l * ibn[r]
                if x < hn:
                    hn = x
            if ln > hn * (1.0 + 1e-9) + 1e-15:
                return None
            hn = max(hn, ln)
        else:
            ln = 0.0
            hn = d.cap0[i]
            if full[i]:
                for x in map(float.__add__, map(h.__mul__, d.ib_pos[i].tolist()),
                             d.ob_pos[i].tolist()):
                    if x < hn:
                        hn = x
            else:
                x = h * P0[i] + Q0[i]
                if x < hn:
                    hn = x
                x = h * P1[i] + Q1[i]
                if x < hn:
                    hn = x
            if free_hi is not None and hn == free_hi[i]:
                hi[: i + 1] = free_hi[: i + 1]
                return lo, hi, i
        l, h = ln, hn
        lo[i], hi[i] = l, h
    return lo, hi, 0


def _forward(d: _Passes, lo, hi, start: int = 0, b_start: float = 0.0, b=None) -> list:
    """Greedy forward pass inside the controllable intervals from b_start at index start."""
    N = len(hi)
    b = [0.0] * N if b is None else b
    x = b[start] = b_start
    P0, Q0, P1, Q1, full = d.fwd
    for i in range(start, N - 1):
        nxt = hi[i + 1]
        if full[i]:
            for y in map(float.__add__, map(x.__mul__, d.beta[i].tolist()),
                         d.omega[i].tolist()):
                if y < nxt:
                    nxt = y
        else:
            y = x * P0[i] + Q0[i]
            if y < nxt:
                nxt = y
            y = x * P1[i] + Q1[i]
            if y < nxt:
                nxt = y
        x = nxt if nxt > lo[i + 1] else lo[i + 1]
        b[i + 1] = x
    return b


def _free(p: GridProblem):
    """Free-end passes from rest (cached on ``p``): (pass data, hi, b)."""
    cached = p.__dict__.get("_free_cache")
    if cached is None:
        d = _pass_data(p)
        lo, hi, _ = _backward(d, 0.0, float(p.vcap[-1]))
        cached = (d, hi, _forward(d, lo, hi))
        object.__setattr__(p, "_free_cache", cached)
    return cached


def max_end_b(p: GridProblem) -> tuple[float, np.ndarray]:
    """Largest reachable b at s = 1 starting from rest, and the profile b (N,) that reaches it."""
    _, _, b = _free(p)
    return float(b[-1]), np.array(b)


def solve_passes(p: GridProblem, b_end: float) -> np.ndarray | None:
    """Optimal b (N,) with b_0 = 0, b_{N-1} = ``b_end``; None where b_end is not reachable.

    Reuses the free-end passes of :func:`max_end_b`: the backward pass stops where its
    intervals meet the free ones, and the forward pass restarts from there.
    """
    d, free_hi, free_b = _free(p)
    res = _backward(d, b_end, b_end, free_hi)
    if res is None or res[0][0] > 1e-12 * max(1.0, b_end):
        return None
    lo, hi, m = res
    b = _forward(d, lo, hi, m, free_b[m], list(free_b))
    b[-1] = b_end
    return np.array(b)


def make_grid(knots: np.ndarray, n_grid: int) -> np.ndarray:
    """Grid of ``n_grid`` points on [0, 1] that contains every spline knot, (n_grid,).

    Each spline piece [s_k, s_{k+1}] gets a share of the n_grid − 1 intervals proportional to its
    length (at least one), uniform inside the piece, so no interval straddles a knot (where q'''
    jumps and accelerations between grid points would overshoot by O(Δ)). With fewer grid
    intervals than pieces the grid is uniform.
    """
    pieces = knots.shape[0] - 1
    if n_grid - 1 < pieces:
        return np.linspace(0.0, 1.0, n_grid)
    want = (n_grid - 1) * np.diff(knots)
    m = np.maximum(1, np.floor(want)).astype(int)
    while m.sum() < n_grid - 1:          # largest remainders first
        m[np.argmax(want - m)] += 1
    while m.sum() > n_grid - 1:
        m[np.argmax(np.where(m > 1, m - want, -np.inf))] -= 1
    parts = [np.linspace(knots[k], knots[k + 1], m[k] + 1)[:-1] for k in range(pieces)]
    return np.concatenate(parts + [np.ones(1)])


# ----------------------------------------------------------------------------- CasADi / HiGHS
_LP_BUILDS = 0


def lp_build_count() -> int:
    """How many CasADi LPs have been built in this process (one per distinct (N, n))."""
    return _LP_BUILDS


@functools.lru_cache(maxsize=8)
def _build_lp(N: int, n: int):
    """The LP for N grid points and n joints, path data as parameters. Built once, cached."""
    import casadi as ca

    global _LP_BUILDS
    _LP_BUILDS += 1
    b = ca.SX.sym("b", N)
    a = ca.SX.sym("a", N - 1)
    dq = ca.SX.sym("dq", N, n)
    ddq = ca.SX.sym("ddq", N, n)
    delta = ca.SX.sym("delta", N - 1)
    arep = ca.repmat(a, 1, n)
    acc_left = dq[:-1, :] * arep + ddq[:-1, :] * ca.repmat(b[:-1], 1, n)    # at s_i
    acc_right = dq[1:, :] * arep + ddq[1:, :] * ca.repmat(b[1:], 1, n)      # at s_{i+1}
    g = ca.vertcat(b[1:] - b[:-1] - 2.0 * delta * a, ca.vec(acc_left), ca.vec(acc_right))
    problem = {"x": ca.vertcat(b, a), "p": ca.vertcat(ca.vec(dq), ca.vec(ddq), delta),
               "f": -ca.sum1(b), "g": g}
    opts = {"print_time": False, "error_on_fail": False,
            "highs": {"output_flag": False, "log_to_console": False, "presolve": "off"}}
    return ca.qpsol(f"topp_lp_{N}_{n}", "highs", problem, opts)


def solve_lp(p: GridProblem, b_end: float) -> tuple[np.ndarray | None, str]:
    """Optimal b (N,) from the CasADi LP (HiGHS); (None, status) if HiGHS reports failure."""
    N, n = p.dq.shape
    solver = _build_lp(N, n)
    lbx = np.concatenate([np.zeros(N), np.full(N - 1, -np.inf)])
    ubx = np.concatenate([p.vcap, np.full(N - 1, np.inf)])
    lbx[0] = ubx[0] = 0.0
    lbx[N - 1] = ubx[N - 1] = b_end
    acc = np.repeat(p.amax, N - 1)
    lbg = np.concatenate([np.zeros(N - 1), -acc, -acc])
    ubg = np.concatenate([np.zeros(N - 1), acc, acc])
    par = np.concatenate([p.dq.ravel(order="F"), p.ddq.ravel(order="F"), p.delta])
    res = solver(p=par, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    if not stats.get("success", False):
        return None, status
    b = np.clip(np.asarray(res["x"]).reshape(-1)[:N], 0.0, None)
    b[0], b[-1] = 0.0, b_end
    return b, status


def traversal_times(b: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Time at each grid point, s (N,): t_{i+1} = t_i + 2Δ_i / (√b_i + √b_{i+1})."""
    sd = np.sqrt(np.maximum(b, 0.0))
    with np.errstate(divide="ignore"):
        dt = 2.0 * delta / (sd[:-1] + sd[1:])
    return np.concatenate([[0.0], np.cumsum(dt)])
