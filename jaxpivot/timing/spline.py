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

Example::

    spl = JointSpline.from_waypoints(np.array([[0.0, 0.0], [0.5, 0.2], [1.0, 0.0]]))
    q, dq, ddq = spl.derivatives(np.linspace(0.0, 1.0, 5))   # each (5, 2)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jaxpivot.errors import TimingInputError

DUP_TOL = 1e-9  # rad: consecutive waypoints closer than this are treated as one


def _notaknot_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Knot slopes dy/dx of the not-a-knot cubic spline through (x_k, y_k); x (K,), y (K, n)."""
    K = x.shape[0]
    h = np.diff(x)                                   # (K-1,)
    delta = np.diff(y, axis=0) / h[:, None]          # (K-1, n) secant slopes
    if K == 2:
        return np.repeat(delta, 2, axis=0)
    if K == 3:
        # parabola: third derivative zero on both pieces + C² at the middle knot
        A = np.array([[1.0, 1.0, 0.0],
                      [0.0, 1.0, 1.0],
                      [h[1], 2.0 * (h[0] + h[1]), h[0]]])
        rhs = np.stack([2.0 * delta[0], 2.0 * delta[1],
                        3.0 * (h[1] * delta[0] + h[0] * delta[1])])
        return np.linalg.solve(A, rhs)
    # Tridiagonal system: sub (lo), diagonal (di), super (up), right-hand side (r).
    lo = np.zeros(K)
    di = np.zeros(K)
    up = np.zeros(K)
    r = np.zeros_like(y)
    # interior rows: C² continuity at knot i
    lo[1:-1] = h[1:]
    di[1:-1] = 2.0 * (h[:-1] + h[1:])
    up[1:-1] = h[:-1]
    r[1:-1] = 3.0 * (h[1:, None] * delta[:-1] + h[:-1, None] * delta[1:])

    def end_row(h0, h1, d0, d1):
        # continuity of y''' at the second knot, with k_2 eliminated through the first
        # interior row: h1 k0 + (h0 + h1) k1 = [2 (h1² d0 - h0² d1) + h0 r1] / (h0 + h1)
        r1 = 3.0 * (h1 * d0 + h0 * d1)
        return h1, h0 + h1, (2.0 * (h1**2 * d0 - h0**2 * d1) + h0 * r1) / (h0 + h1)

    di[0], up[0], r[0] = end_row(h[0], h[1], delta[0], delta[1])
    # mirror image at the far end (the row is invariant under s -> -s)
    di[-1], lo[-1], r[-1] = end_row(h[-1], h[-2], delta[-1], delta[-2])
    # Thomas algorithm, vectorised over the joints
    c = np.zeros(K)
    d = np.zeros_like(y)
    c[0] = up[0] / di[0]
    d[0] = r[0] / di[0]
    for i in range(1, K):
        m = di[i] - lo[i] * c[i - 1]
        c[i] = up[i] / m
        d[i] = (r[i] - lo[i] * d[i - 1]) / m
    k = np.empty_like(y)
    k[-1] = d[-1]
    for i in range(K - 2, -1, -1):
        k[i] = d[i] - c[i] * k[i + 1]
    return k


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
        k = _notaknot_slopes(x, q)
        h = np.diff(x)[:, None]
        dlt = np.diff(q, axis=0) / h
        c2 = (3.0 * dlt - 2.0 * k[:-1] - k[1:]) / h
        c3 = (k[:-1] + k[1:] - 2.0 * dlt) / h**2
        coeffs = np.stack([q[:-1], k[:-1], c2, c3], axis=1)
        for arr in (x, q, coeffs):
            arr.setflags(write=False)
        return cls(knots=x, waypoints=q, coeffs=coeffs, length=total)

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return self.waypoints.shape[1]

    def derivatives(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q(s) (rad), q'(s) (rad per unit s), q''(s); each (M, n) for s of shape (M,).

        ``s`` is clipped to [0, 1].
        """
        s = np.clip(np.asarray(s, dtype=float).reshape(-1), 0.0, 1.0)
        idx = np.clip(np.searchsorted(self.knots, s, side="right") - 1,
                      0, self.knots.shape[0] - 2)
        u = (s - self.knots[idx])[:, None]
        c = self.coeffs[idx]
        c0, c1, c2, c3 = c[:, 0], c[:, 1], c[:, 2], c[:, 3]
        q = c0 + u * (c1 + u * (c2 + u * c3))
        dq = c1 + u * (2.0 * c2 + 3.0 * u * c3)
        ddq = 2.0 * c2 + 6.0 * u * c3
        return q, dq, ddq

    def __call__(self, s) -> np.ndarray:
        """q(s), rad, (M, n)."""
        return self.derivatives(s)[0]
