"""Smooth joint paths through waypoints: a C² cubic spline in a chord-length parameter.

A planner returns a polyline of joint vectors; the timing law needs a path q(s) with continuous
first and second derivatives. :class:`JointSpline` interpolates the waypoints q_0 … q_{K-1} with a
cubic spline in s ∈ [0, 1], where s_k is the cumulative joint-space distance (Euclidean norm of
the joint differences, rad) up to waypoint k divided by the total: the chord-length
parameterisation, which keeps |q'(s)| roughly constant (≈ the path length in rad).

End conditions are **not-a-knot** (the third derivative is continuous at the second and the
second-to-last knots), not "clamped": clamped ends force q'(1) = 0, so the gripper could never
move at the end of the path, and a non-zero end velocity would be impossible. With two waypoints
the path is the straight segment, with three the parabola through them.

Repeated waypoints (consecutive joint vectors closer than ``dup_tol`` rad) would give zero-length
spline segments; they are dropped (the first and last waypoints are always kept). A path whose
waypoints all coincide has no direction and is rejected.

The spline is the one of :class:`scipy.interpolate.CubicSpline` with ``bc_type="not-a-knot"``
(tests/test_timing.py compares them), computed here without scipy: the knot slopes from one
tridiagonal solve (C² at the K - 2 inner knots and the not-a-knot condition at each end; the
parabola for K = 3), kept in power form (``coeffs``) and evaluated by Horner's rule. Importing
``scipy.interpolate`` (with the ``scipy.special`` it pulls in) costs 0.45-0.6 CPU s, a fifth of
the import floor of a cold ``jaxpivot plan`` (benchmarks/RESULTS.md, "Cold start, fourth
round"): issue 12's move to scipy is undone for that reason. ``benchmarks/timing.py`` still
compares scipy's coefficients with the hand-written solve used before issue 12.

Example::

    spl = JointSpline.from_waypoints(np.array([[0.0, 0.0], [0.5, 0.2], [1.0, 0.0]]))
    q, dq, ddq = spl.derivatives(np.linspace(0.0, 1.0, 5))   # each (5, 2)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jaxpivot.errors import TimingInputError

DUP_TOL = 1e-9  # rad: consecutive waypoints closer than this are treated as one


@dataclass(frozen=True, eq=False)
class JointSpline:
    """Cubic joint path q(s), s ∈ [0, 1], through the (de-duplicated) waypoints.

    Attributes:
        knots: parameter values s_k of the waypoints, (K,), from 0 to 1.
        waypoints: the waypoints kept, rad, (K, n).
        coeffs: power-form coefficients per piece, (K-1, 4, n): on [s_k, s_{k+1}] with
            u = s - s_k, q = c0 + c1 u + c2 u² + c3 u³.
        length: total joint-space chord length of the waypoints, rad.
    """

    knots: np.ndarray
    waypoints: np.ndarray
    coeffs: np.ndarray
    length: float

    @classmethod
    def from_waypoints(cls, path, *, dup_tol: float = DUP_TOL) -> JointSpline:
        """Spline through ``path`` (N × n joint vectors, rad), duplicates removed."""
        q = np.asarray(path, dtype=float)
        if q.ndim != 2 or q.shape[0] < 2 or q.shape[1] < 1:
            raise TimingInputError(
                f"path must be an (N, n) array of joint vectors with N >= 2; got shape {q.shape}")
        if not np.all(np.isfinite(q)):
            bad = np.argwhere(~np.isfinite(q))[0]
            raise TimingInputError(f"path contains a non-finite value at waypoint {bad[0]}, "
                                   f"joint {bad[1]}: {q[tuple(bad)]!r}")
        keep = [0]
        for k in range(1, q.shape[0]):
            if np.linalg.norm(q[k] - q[keep[-1]]) > dup_tol:
                keep.append(k)
        if len(keep) == 1:
            raise TimingInputError(
                f"path has zero length: all {q.shape[0]} waypoints coincide within {dup_tol} rad")
        if keep[-1] != q.shape[0] - 1:   # last waypoint repeated: keep the true end point
            keep[-1] = q.shape[0] - 1
        q = q[keep]
        seg = np.linalg.norm(np.diff(q, axis=0), axis=1)
        total = float(seg.sum())
        x = np.concatenate([[0.0], np.cumsum(seg) / total])
        x[-1] = 1.0
        coeffs = _power_form(x, q, _notaknot_slopes(x, q))
        for arr in (x, q, coeffs):
            arr.setflags(write=False)
        return cls(knots=x, waypoints=q, coeffs=coeffs, length=total)

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return self.waypoints.shape[1]

    def derivatives(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q(s) (rad), q'(s) (rad per unit s), q''(s); each (M, n) for s of shape (M,).

        ``s`` is clipped to [0, 1]; a knot belongs to the piece on its right (the last knot to
        the last piece).
        """
        s = np.clip(np.asarray(s, dtype=float).reshape(-1), 0.0, 1.0)
        k = np.clip(np.searchsorted(self.knots, s, side="right") - 1, 0, self.knots.size - 2)
        u = (s - self.knots[k])[:, None]
        c0, c1, c2, c3 = (self.coeffs[k, i] for i in range(4))
        return (c0 + u * (c1 + u * (c2 + u * c3)), c1 + u * (2.0 * c2 + u * (3.0 * c3)),
                2.0 * c2 + u * (6.0 * c3))  # fmt: skip

    def __call__(self, s) -> np.ndarray:
        """q(s), rad, (M, n)."""
        return self.derivatives(s)[0]


def _notaknot_slopes(x: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Knot slopes m (K, n) of the not-a-knot cubic spline through (x_k, q_k), x increasing.

    On piece k (h_k = x_{k+1} - x_k, secant d_k) the cubic Hermite with slopes m_k, m_{k+1} has
    q'' = (6 d_k - 4 m_k - 2 m_{k+1}) / h_k at its start, (2 m_k + 4 m_{k+1} - 6 d_k) / h_k at
    its end, and the third derivative 6 (m_k + m_{k+1} - 2 d_k) / h_k². Equations: q''
    continuous at each inner knot (halved: h_k m_{k-1} + 2 (h_{k-1} + h_k) m_k + h_{k-1} m_{k+1}
    = 3 (h_k d_{k-1} + h_{k-1} d_k), diagonally dominant), and the third derivative equal on the
    first two pieces and on the last two (not-a-knot), each combined with its neighbouring
    continuity row so that the system is tridiagonal; for K = 3 the parabola, for K = 2 the
    straight segment. Solved by forward elimination and back substitution (O(K)).
    """
    K = x.size
    h = np.diff(x)
    d = np.diff(q, axis=0) / h[:, None]
    if K == 2:
        return np.repeat(d, 2, axis=0)
    if K == 3:  # the parabola: q'' constant, slopes from the secants
        s = (h[1] * d[0] + h[0] * d[1]) / (h[0] + h[1])
        return np.stack([2.0 * d[0] - s, s, 2.0 * d[1] - s])
    lo, di, up = np.zeros(K), np.zeros(K), np.zeros(K)  # sub-, main and super-diagonal
    b = np.zeros((K, q.shape[1]))
    lo[1:-1], di[1:-1], up[1:-1] = h[1:], 2.0 * (h[:-1] + h[1:]), h[:-1]
    b[1:-1] = 3.0 * (h[1:, None] * d[:-1] + h[:-1, None] * d[1:])
    # not-a-knot at knot 1, with m_2 eliminated through the continuity row of knot 1:
    # h_1 m_0 + (h_0 + h_1) m_1 = ((h_0 + 2 (h_0 + h_1)) h_1 d_0 + h_0² d_1) / (h_0 + h_1)
    di[0], up[0] = h[1], h[0] + h[1]
    b[0] = ((h[0] + 2.0 * up[0]) * h[1] * d[0] + h[0] ** 2 * d[1]) / up[0]
    # the same at knot K-2, mirrored
    di[-1], lo[-1] = h[-2], h[-1] + h[-2]
    b[-1] = ((h[-1] + 2.0 * lo[-1]) * h[-2] * d[-1] + h[-1] ** 2 * d[-2]) / lo[-1]
    for k in range(1, K):  # forward elimination
        w = lo[k] / di[k - 1]
        di[k] -= w * up[k - 1]
        b[k] -= w * b[k - 1]
    m = np.empty_like(b)
    m[-1] = b[-1] / di[-1]
    for k in range(K - 2, -1, -1):
        m[k] = (b[k] - up[k] * m[k + 1]) / di[k]
    return m


def _power_form(x: np.ndarray, q: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Coefficients (K-1, 4, n) of each piece's cubic in u = s - x_k from the knot slopes."""
    h = np.diff(x)[:, None]
    d = np.diff(q, axis=0) / h
    c2 = (3.0 * d - 2.0 * m[:-1] - m[1:]) / h
    c3 = (m[:-1] + m[1:] - 2.0 * d) / h**2
    return np.ascontiguousarray(np.stack([q[:-1], m[:-1], c2, c3], axis=1))
