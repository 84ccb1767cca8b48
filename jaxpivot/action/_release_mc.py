"""The rollouts and the Monte Carlo of the release solver (:mod:`jaxpivot.action.release`, which
re-exports the public names): rest angles of releases (d, t_release), their success rates under
a :class:`~jaxpivot.action.noise.NoiseModel` on shared Latin-hypercube draws (common random
numbers), and the screen that keeps the likeliest candidates.

The error model is the release solver's (see its module docstring): the fingers open to
``d + e_d`` at ``t_release + e_t``, the true initial angle is ``theta0 - e_theta0``, the arm runs
``1 + e_v`` times faster from the release point on and its acceleration turns by ``e_dir``.
Units: SI, angles in rad, times on the forcing table's clock (s).
"""

from __future__ import annotations

import numpy as np

from jaxpivot.action.noise import NoiseModel

__all__ = ["release_rest_angles", "scaled_time", "screen", "score", "success_rates"]


def release_rest_angles(params, theta0, d, forcing, t_release, *, speed_scale=1.0,
                        turn=0.0) -> np.ndarray:  # fmt: skip
    """Rest angles (rad, numpy, broadcast shape) of releases at ``t_release`` (s) to ``d`` (m).

    ``speed_scale`` (the arm runs k times faster from the release point on) and ``turn`` (rad)
    as in :func:`~jaxpivot.pivot.stop.stop_swing`, whose table scales time about its start
    t0: the planned path point of time t is reached at :func:`scaled_time` (t, k).
    """
    from jaxpivot.pivot.stop import stop_swing

    k = np.asarray(speed_scale, dtype=float)
    res = stop_swing(params, theta0, d, forcing, scaled_time(forcing, t_release, k),
                     speed_scale=k, turn=turn)  # fmt: skip
    return np.asarray(res.theta_f, dtype=float)


def scaled_time(forcing, t, k):
    """When an arm running ``k`` times faster reaches the point it was planned to pass at ``t``
    (s; the table's time axis scaled about its start t0): t0 + (t - t0) / k."""
    t0 = float(forcing.t0)
    return t0 + (np.asarray(t, float) - t0) / np.asarray(k, float)


def _draws(noise: NoiseModel, n: int, seed: int) -> dict[str, np.ndarray]:
    """Latin-hypercube noise draws (n,) per error: finger distance uniform, the rest normal."""
    from scipy.special import ndtri  # the normal quantile (scipy.stats costs 0.3 s to import)

    rng = np.random.default_rng(seed)
    u = (np.stack([rng.permutation(n) for _ in range(5)]) + rng.uniform(size=(5, n))) / n
    z = ndtri(np.clip(u[1:], 1e-12, 1 - 1e-12))
    out = {"d": noise.finger_distance * (2 * u[0] - 1), "theta0": noise.reading_std * z[0],
           "speed": noise.speed * z[1], "direction": noise.direction * z[2],
           "release_time": noise.release_time * z[3]}  # fmt: skip
    if getattr(noise, "tables", None) is not None:  # the controller's tracking errors, drawn last
        from jaxpivot.action.tracking_mc import draws

        out.update(draws(noise, n, rng))
    return out


def success_rates(params, theta0, theta_d, forcing, d, t_release, delta, noise: NoiseModel,
                  n: int, seed: int, *, short: bool = False):  # fmt: skip
    """Monte Carlo success rate of each candidate (d, t_release) (C,), on shared draws; with
    ``short`` also the rate of the misses that stop short of theta_d (on theta0's side of it,
    the object never moved included): (hit (C,), short (C,)).

    A draw whose finger distance reaches d0 drops the object (no normal force): a failure."""
    w = _draws(noise, n, seed)
    col = lambda x: np.asarray(x, float)[:, None]  # noqa: E731
    tables = getattr(noise, "tables", None)  # a TrackedNoise's (jaxpivot.action.tracking_mc)
    t = col(t_release) + w["release_time"]
    if tables is not None:  # the arm runs late by its latency's draw: earlier on its path
        from jaxpivot.action.tracking_mc import shift

        t = t - shift(tables, w["latency"])
    t = np.maximum(t, float(forcing.t0))  # not before the table
    d_draw = col(d) + w["d"]
    dropped = d_draw >= np.asarray(params.d0, float)
    d_draw = np.where(dropped, col(d), d_draw)  # any held value: the lane counts as a miss
    theta_f = _rest(params, theta0 - w["theta0"], d_draw, forcing, t, 1.0 + w["speed"],
                    w["direction"], tables, w.get("gain"))  # fmt: skip
    hit = (np.abs(theta_f - theta_d) <= delta) & ~dropped
    if not short:
        return hit.mean(axis=1)
    stop_short = ~hit & ~dropped & (np.sign(theta_f - theta_d) == np.sign(theta0 - theta_d))
    return hit.mean(axis=1), stop_short.mean(axis=1)


def _rest(params, theta0, d, forcing, t, k, turn, tables, gain):
    """The Monte Carlo's rest angles: on ``forcing``, or with tracking ``tables`` whose gains
    are drawn on the executed motion at each sample's ``gain`` factor
    (:func:`jaxpivot.action.tracking_mc.tracked_rest_angles`)."""
    if tables is None or len(tables.forcings) == 1:
        return release_rest_angles(params, theta0, d, forcing, t, speed_scale=k, turn=turn)
    from jaxpivot.action.tracking_mc import tracked_rest_angles

    def one(th0, dd, table, tt, kk, tu):
        return release_rest_angles(params, th0, dd, table, tt, speed_scale=kk, turn=tu)

    return tracked_rest_angles(one, tables, gain, theta0, d, t, k, turn)


def score(params, theta0, theta_d, forcing, d, t, delta, noise, n, seed, short_weight):
    """(score, hit rate) per candidate: the hit rate plus ``short_weight`` times the rate of
    misses that stop short of theta_d (which a corrective re-pivot in the same direction
    undoes far more often than an overshoot)."""
    hit, short = success_rates(params, theta0, theta_d, forcing, d, t, delta, noise, n, seed,
                               short=True)  # fmt: skip
    return hit + float(short_weight) * short, hit


def screen(params, theta0, theta_d, forcing, t, delta, noise, cands, keep, seed, ok, sw):
    """The ``keep`` candidates with the highest score (:func:`score`, weight ``sw``) on a few
    draws (64), those that meet the chance constraint (``ok(d)``, bool per distance) first."""
    d = np.array([c["d"] for c in cands])
    tt = np.array([c["t"] for c in cands])
    rate, _ = score(params, theta0, theta_d, forcing, d, tt, delta, noise, 64, seed, sw)
    width = np.array([c["hi"] - c["lo"] for c in cands])
    order = np.lexsort((-width, -rate, ~ok(d)))
    return [cands[i] for i in order[:keep]], rate.size * 64


