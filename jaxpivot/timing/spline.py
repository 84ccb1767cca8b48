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

The spline itself is :class:`scipy.interpolate.CubicSpline` with ``bc_type="not-a-knot"``
(which handles the two- and three-point cases as above), evaluated as scipy's ``PPoly``; the
coefficients are also kept in power form (``coeffs``). ``benchmarks/timing.py`` compares it with
the hand-written tridiagonal solve and Horner evaluation it replaced.

Example::

    spl = JointSpline.from_waypoints(np.array([[0.0, 0.0], [0.5, 0.2], [1.0, 0.0]]))
    q, dq, ddq = spl.derivatives(np.linspace(0.0, 1.0, 5))   # each (5, 2)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.interpolate import CubicSpline, PPoly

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
        # scipy's piecewise polynomial: c (4, K-1, n), highest power first, u = s - s_k
        pp = CubicSpline(x, q, axis=0, bc_type="not-a-knot")
        coeffs = np.ascontiguousarray(np.moveaxis(pp.c[::-1], 0, 1))
        for arr in (x, q, coeffs):
            arr.setflags(write=False)
        return cls(knots=x, waypoints=q, coeffs=coeffs, length=total)

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return self.waypoints.shape[1]

    @cached_property
    def _poly(self) -> PPoly:
        """The same polynomial pieces as scipy's ``PPoly`` (highest power first), for evaluation."""
        return PPoly(np.moveaxis(self.coeffs, 1, 0)[::-1], self.knots)

    def derivatives(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q(s) (rad), q'(s) (rad per unit s), q''(s); each (M, n) for s of shape (M,).

        ``s`` is clipped to [0, 1].
        """
        s = np.clip(np.asarray(s, dtype=float).reshape(-1), 0.0, 1.0)
        pp = self._poly
        return pp(s), pp(s, 1), pp(s, 2)

    def __call__(self, s) -> np.ndarray:
        """q(s), rad, (M, n)."""
        return self.derivatives(s)[0]
