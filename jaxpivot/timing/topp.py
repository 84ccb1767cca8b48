"""Time-optimal path parameterisation on a grid: the discretised LP and two ways to solve it.

Notation. The path q(s), s ∈ [0, 1], is sampled on a grid 0 = s_0 < … < s_{N-1} = 1 with steps
Δ_i = s_{i+1} − s_i (see :func:`make_grid`). The unknowns are b_i = ṡ(s_i)² (≥ 0) and
a_i = s̈ on [s_i, s_{i+1}] (constant there), linked by b_{i+1} = b_i + 2 a_i Δ_i (exact for
constant s̈). The problem is general: each stage i carries R linear rows in (a_i, b_i)

    lo_ir ≤ c_ir a_i + d_ir b_i ≤ hi_ir        (lo ≤ 0 ≤ hi: rest is admissible)

plus a bound 0 ≤ b_i ≤ vcap_i at every grid point (the last one included), b_0 = 0 and
b_{N-1} = b_end. :mod:`jaxpivot.timing.constraints` writes the joint acceleration, motor torque
and velocity limits in this form (a constraint evaluated at s_{i+1}, or at the midpoint, is a
row of stage i because b_{i+1} = b_i + 2Δ_i a_i).

The feasible set is a convex polytope; "maximise Σ b" is an LP, a standard convex surrogate of
the traversal time Σ 2Δ_i/(√b_i + √b_{i+1}) (the time is what we report and compare).

Solvers:

* :func:`solve_passes` (default): reachability passes, the algorithm of TOPP-RA (Pham & Pham
  2018) in closed form. A backward pass computes the controllable intervals K_i = [lo_i, hi_i] of
  b_i from which b_end can be reached; a greedy forward pass from b_0 = 0 takes the largest
  admissible b_{i+1} ∈ K_{i+1}. Each stage is a 2-variable problem whose rows, written as
  bounds β_r b_i − ω⁻_r ≤ b_{i+1} ≤ β_r b_i + ω⁺_r, are affine in b_i, so every step is a
  min/max over R affine functions (pruned to the two that can bind where that is exact): no
  iterative solver. Feasibility (is b_end reachable from rest?) and the largest reachable b_end
  are exact. Where a row's coefficient β = 1 − 2Δκ is negative (sharp curvature relative to Δ)
  a higher b_i can lower the best b_{i+1}, so the greedy profile is not always the LP optimum
  (up to ~1e-4 shorter at N = 500 on Baxter paths; the gap shrinks like O(Δ²)).
* :func:`solve_lp`: the LP formulated symbolically with CasADi and solved by HiGHS through
  ``casadi.qpsol`` (a linear objective is a QP with zero Hessian; HiGHS is CasADi's bundled LP
  solver, an exact active-set/simplex code, silent with ``output_flag False``). The problem is
  **built once per (N, R)** (:func:`lp_build_count` counts builds) with the row coefficients
  c, d and the steps Δ as parameters; lo, hi, vcap and the boundary values go in as bounds.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

_BIG = 1e30          # stands for "unbounded" in the passes (keeps the arithmetic finite)
_ZERO_C = 1e-12      # |c| below this makes a row a pure bound on b


@dataclass(frozen=True, eq=False)
class GridProblem:
    """Rows and bounds on the grid, plus the per-stage coefficients the passes use.

    Attributes:
        s: the grid s_i, (N,).
        delta: grid steps Δ_i, (N-1,).
        c, d, lo, hi: the stage rows lo ≤ c a_i + d b_i ≤ hi, each (N-1, R).
        vcap: bound on b at each grid point, (N,) (1/s²; ``_BIG`` for none).
        cap: every bound on b_i that does not involve the next stage, (N-1,).
        beta, omega_up, omega_lo: stage i maps b_i to b_{i+1} ∈
            [max_r(β_ir b_i − ω⁻_ir), min_r(β_ir b_i + ω⁺_ir)], each (N-1, R).
    """

    s: np.ndarray
    delta: np.ndarray
    c: np.ndarray
    d: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    vcap: np.ndarray
    cap: np.ndarray
    beta: np.ndarray
    omega_up: np.ndarray
    omega_lo: np.ndarray

    @property
    def n_grid(self) -> int:
        return self.s.shape[0]


def _pair_cap(kappa: np.ndarray, wl: np.ndarray, wu: np.ndarray, b_hi: np.ndarray):
    """Largest b ≤ ``b_hi`` (N-1,) at which the a-intervals [wl_r − κ_r b, wu_r − κ_r b] of all
    rows overlap: the root of F(b) = max_r(wl_r − κ_r b) − min_r(wu_r − κ_r b).

    F is convex and piecewise linear with F(0) ≤ 0 (rest is admissible), so Newton's method
    from the right, stepping to the intersection of the two active lines, reaches the root
    exactly in a few steps; this equals the smallest of the pairwise caps
    (wu_r' − wl_r) / (κ_r' − κ_r) over κ_r' > κ_r, in O(R) per step instead of O(R²).
    """
    b = np.minimum(np.asarray(b_hi, dtype=float), _BIG).copy()
    todo = np.arange(b.shape[0])
    for _ in range(100):
        k, lo_w, up_w, x = kappa[todo], wl[todo], wu[todo], b[todo][:, None]
        low = lo_w - k * x
        upp = up_w - k * x
        rl, ru = np.argmax(low, axis=1), np.argmin(upp, axis=1)
        i = np.arange(todo.shape[0])
        over = low[i, rl] - upp[i, ru] > 1e-12 * (np.abs(low[i, rl]) + np.abs(upp[i, ru]))
        if not over.any():
            break
        todo, rl, ru = todo[over], rl[over], ru[over]
        dk = kappa[todo, ru] - kappa[todo, rl]          # F' > 0 right of the root
        b[todo] = np.maximum((wu[todo, ru] - wl[todo, rl]) / dk, 0.0)
    return b


def build_problem(s, c, d, lo, hi, vcap) -> GridProblem:
    """Stage coefficients for the rows lo ≤ c a + d b ≤ hi ((N-1, R) each) on the grid ``s``
    (N,), with the bound b_i ≤ ``vcap`` (N,). Requires lo ≤ 0 ≤ hi (checked)."""
    s = np.asarray(s, dtype=float)
    c, d, lo, hi = (np.asarray(x, dtype=float) for x in (c, d, lo, hi))
    if np.any(lo > 0.0) or np.any(hi < 0.0):
        raise ValueError("every row must admit rest: lo <= 0 <= hi")
    vcap = np.minimum(np.asarray(vcap, dtype=float), _BIG)
    delta = np.diff(s)
    dcol = delta[:, None]
    small = np.abs(c) <= _ZERO_C
    csafe = np.where(small, 1.0, c)
    kappa = np.where(small, 0.0, d / csafe)             # a ∈ [wl − κ b, wu − κ b]
    wl = np.where(small, -np.inf, np.where(c > 0.0, lo, hi) / csafe)
    wu = np.where(small, np.inf, np.where(c > 0.0, hi, lo) / csafe)
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(d > 0.0, hi / np.where(d > 0.0, d, 1.0),
                         np.where(d < 0.0, lo / np.where(d < 0.0, d, -1.0), np.inf))
        zero_c_cap = np.min(np.where(small, bound, np.inf), axis=1)
    cap = np.minimum(zero_c_cap, _pair_cap(kappa, wl, wu, vcap[:-1]))
    return GridProblem(s=s, delta=delta, c=c, d=d, lo=lo, hi=hi, vcap=vcap,
                       cap=np.minimum(cap, _BIG), beta=1.0 - 2.0 * dcol * kappa,
                       omega_up=np.minimum(2.0 * dcol * wu, _BIG),
                       omega_lo=np.minimum(-2.0 * dcol * wl, _BIG))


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

    ib_pos: np.ndarray   # (N-1, R): all rows, used where lo > 0 or the pruning is not exact
    ob_pos_lo: np.ndarray
    ob_pos_up: np.ndarray
    ib_neg: np.ndarray
    ob_neg: np.ndarray
    cap: list
    cap0: list
    back: tuple          # two-line pruning of the backward step (lo = 0)
    beta: np.ndarray
    omega: np.ndarray
    fwd: tuple           # two-line pruning of the forward step


def _pass_data(p: GridProblem) -> _Passes:
    beta = p.beta
    pos = beta > 0.0
    neg = beta < 0.0
    bp = np.where(pos, beta, 1.0)
    bn = np.where(neg, -beta, 1.0)
    ib_pos = np.where(pos, 1.0 / bp, 0.0)
    ob_pos_lo = np.where(pos, p.omega_lo / bp, np.inf)   # β b − ω⁻ ≤ hi_{i+1}
    ob_pos_up = np.where(pos, p.omega_up / bp, np.inf)   # β b + ω⁺ ≥ lo_{i+1}
    ib_neg = np.where(neg, 1.0 / bn, 0.0)
    ob_neg = np.where(neg, p.omega_up / bn, np.inf)
    cap0 = np.minimum(p.cap, ob_neg.min(axis=1))       # stage cap when lo_{i+1} = 0
    h_next = np.concatenate([cap0[1:], p.vcap[-1:]])    # bound on hi_{i+1}
    return _Passes(ib_pos, ob_pos_lo, ob_pos_up, ib_neg, ob_neg, p.cap.tolist(), cap0.tolist(),
                   _envelope2(ib_pos, ob_pos_lo, h_next), beta, p.omega_up,
                   _envelope2(beta, p.omega_up, cap0))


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
            ibp, obl = d.ib_pos[i].tolist(), d.ob_pos_lo[i].tolist()
            obu = d.ob_pos_up[i].tolist()
            ibn, obn = d.ib_neg[i].tolist(), d.ob_neg[i].tolist()
            hn = d.cap[i]
            ln = 0.0
            for r in range(len(ibp)):
                x = h * ibp[r] + obl[r]
                if x < hn:
                    hn = x
                x = l * ibp[r] - obu[r]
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
                             d.ob_pos_lo[i].tolist()):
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


def solve_passes(p: GridProblem, b_end: float, brake: GridProblem | None = None
                 ) -> np.ndarray | None:  # fmt: skip
    """Optimal b (N,) with b_0 = 0, b_{N-1} = ``b_end``; None where b_end is not reachable.

    Reuses the free-end passes of :func:`max_end_b`: the backward pass stops where its
    intervals meet the free ones, and the forward pass restarts from there.

    With ``brake`` (a problem on the same grid whose rows are tighter than ``p``'s, e.g. a
    share of them): the controllable intervals come from ``brake`` and the greedy forward
    pass uses ``p``'s rows inside them, so the profile speeds up at ``p``'s limits and slows
    down along ``brake``'s fastest braking curve (every step is admissible under ``p``; the
    braking curve also under ``brake``, whose feasible set lies inside ``p``'s).
    """
    if brake is not None:
        res = _backward(_pass_data(brake), b_end, b_end)
        if res is None or res[0][0] > 1e-12 * max(1.0, b_end):
            return None
        b = _forward(_free(p)[0], res[0], res[1])
        b[-1] = b_end
        return np.array(b)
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
    """How many CasADi LPs have been built in this process (one per distinct (N, R))."""
    return _LP_BUILDS


@functools.lru_cache(maxsize=8)
def _build_lp(N: int, R: int):
    """The LP for N grid points and R rows per stage, coefficients as parameters. Cached."""
    import casadi as ca

    global _LP_BUILDS
    _LP_BUILDS += 1
    b = ca.SX.sym("b", N)
    a = ca.SX.sym("a", N - 1)
    c = ca.SX.sym("c", N - 1, R)
    d = ca.SX.sym("d", N - 1, R)
    delta = ca.SX.sym("delta", N - 1)
    rows = c * ca.repmat(a, 1, R) + d * ca.repmat(b[:-1], 1, R)
    g = ca.vertcat(b[1:] - b[:-1] - 2.0 * delta * a, ca.vec(rows))
    problem = {"x": ca.vertcat(b, a), "p": ca.vertcat(ca.vec(c), ca.vec(d), delta),
               "f": -ca.sum1(b), "g": g}
    opts = {"print_time": False, "error_on_fail": False,
            "highs": {"output_flag": False, "log_to_console": False, "presolve": "off"}}
    return ca.qpsol(f"topp_lp_{N}_{R}", "highs", problem, opts)


def solve_lp(p: GridProblem, b_end: float) -> tuple[np.ndarray | None, str]:
    """Optimal b (N,) from the CasADi LP (HiGHS); (None, status) if HiGHS reports failure."""
    N, R = p.n_grid, p.c.shape[1]
    solver = _build_lp(N, R)
    vcap = np.where(p.vcap >= _BIG, np.inf, p.vcap)
    lbx = np.concatenate([np.zeros(N), np.full(N - 1, -np.inf)])
    ubx = np.concatenate([vcap, np.full(N - 1, np.inf)])
    lbx[0] = ubx[0] = 0.0
    lbx[N - 1] = ubx[N - 1] = b_end
    lbg = np.concatenate([np.zeros(N - 1), p.lo.ravel(order="F")])
    ubg = np.concatenate([np.zeros(N - 1), p.hi.ravel(order="F")])
    par = np.concatenate([p.c.ravel(order="F"), p.d.ravel(order="F"), p.delta])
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
