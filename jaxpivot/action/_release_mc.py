"""The rollouts and the Monte Carlo of the release solver (:mod:`jaxpivot.action.release`, which
re-exports the public names): rest angles of releases (d, t_release), their success rates under
a :class:`~jaxpivot.action.noise.NoiseModel` on shared Latin-hypercube draws (common random
numbers), and the screen that keeps the likeliest candidates (its rates, then the best).

The error model is the release solver's (see its module docstring): the fingers open to
``d + e_d`` at ``t_release + e_t``, the true initial angle is ``theta0 - e_theta0``, the arm runs
``1 + e_v`` times faster from the release point on and its acceleration turns by ``e_dir``.
Units: SI, angles in rad, times on the forcing table's clock (s).
"""

from __future__ import annotations

import functools

import numpy as np

from jaxpivot.action.noise import NoiseModel, normal_quantile

__all__ = ["SCREEN_DRAWS", "keep_best", "release_rest_angles", "scaled_time", "score",
           "screen_rates", "success_rates"]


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
                     speed_scale=k, turn=turn, host=True)  # fmt: skip
    return np.asarray(res.theta_f, dtype=float)


def scaled_time(forcing, t, k):
    """When an arm running ``k`` times faster reaches the point it was planned to pass at ``t``
    (s; the table's time axis scaled about its start t0): t0 + (t - t0) / k."""
    t0 = float(forcing.t0)
    return t0 + (np.asarray(t, float) - t0) / np.asarray(k, float)


@functools.lru_cache(maxsize=16)
def _unit_draws(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The Latin-hypercube draws of ``seed``: u (n,) uniform in (0, 1) and z (4, n) standard
    normal (read-only; shared by every call with the same n and seed).

    The normal quantile is the standard library's (Wichura's AS241, 1e-16 relative; scipy's
    ``ndtri`` gives the same to 1.3e-15): importing ``scipy.special`` costs 0.2-0.3 CPU s of a
    cold plan (benchmarks/RESULTS.md, "Cold start, fourth round"). Cached, since it evaluates
    in Python (16k values in 34 ms) and a plan asks for the same draws many times."""
    rng = np.random.default_rng(seed)
    u = (np.stack([rng.permutation(n) for _ in range(5)]) + rng.uniform(size=(5, n))) / n
    z = normal_quantile(np.clip(u[1:], 1e-12, 1 - 1e-12))
    for arr in (u, z):
        arr.setflags(write=False)
    return u[0], z


def _draws(noise: NoiseModel, n: int, seed: int) -> dict[str, np.ndarray]:
    """Latin-hypercube noise draws (n,) per error: finger distance uniform, the rest normal;
    with a tracked noise model's tables also the controller's gain factor and latency
    (:func:`jaxpivot.action.tracking_mc.draws`, from their own stream of ``seed``)."""
    u0, z = _unit_draws(int(n), int(seed))
    out = {"d": noise.finger_distance * (2 * u0 - 1), "theta0": noise.reading_std * z[0],
           "speed": noise.speed * z[1], "direction": noise.direction * z[2],
           "release_time": noise.release_time * z[3]}  # fmt: skip
    if getattr(noise, "tables", None) is not None:  # the controller's tracking errors
        from jaxpivot.action.tracking_mc import draws

        out.update(draws(noise, n, np.random.default_rng((int(seed), 1))))
    return out


def success_rates(params, theta0, theta_d, forcing, d, t_release, delta, noise: NoiseModel,
                  n: int, seed: int, *, short: bool = False, nominal: bool = False):  # fmt: skip
    """Monte Carlo success rate of each candidate (d, t_release) (C,), on shared draws; with
    ``short`` also the rate of the misses that stop short of theta_d (on theta0's side of it,
    the object never moved included): (hit (C,), short (C,)). With ``nominal`` the same call
    also runs each candidate without errors, and its nominal rest angle (C,), rad, comes last
    in the returned tuple (one batched call instead of two).

    A draw whose finger distance reaches d0 drops the object (no normal force): a failure."""
    w = _draws(noise, n, seed)
    if nominal:  # one error-free lane per candidate, after the draws
        w = {k: np.concatenate([v, [1.0 if k == "gain" else 0.0]]) for k, v in w.items()}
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
    extra: tuple = ()
    if nominal:
        extra = (theta_f[:, -1],)
        theta_f, dropped = theta_f[:, :-1], dropped[:, :-1]
    hit = (np.abs(theta_f - theta_d) <= delta) & ~dropped
    if not short:
        return (hit.mean(axis=1), *extra) if nominal else hit.mean(axis=1)
    stop_short = ~hit & ~dropped & (np.sign(theta_f - theta_d) == np.sign(theta0 - theta_d))
    return (hit.mean(axis=1), stop_short.mean(axis=1), *extra)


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


def score(params, theta0, theta_d, forcing, d, t, delta, noise, n, seed, short_weight, *,
          nominal: bool = False):  # fmt: skip
    """(score, hit rate) per candidate: the hit rate plus ``short_weight`` times the rate of
    misses that stop short of theta_d (which a corrective re-pivot in the same direction
    undoes far more often than an overshoot); with ``nominal`` also each candidate's nominal
    rest angle, rad (:func:`success_rates`)."""
    hit, short, *nom = success_rates(params, theta0, theta_d, forcing, d, t, delta, noise, n,
                                     seed, short=True, nominal=nominal)  # fmt: skip
    val = hit + float(short_weight) * short
    return (val, hit, nom[0]) if nominal else (val, hit)


SCREEN_DRAWS = 64  # draws of the screen's short Monte Carlo


def screen_rates(params, theta0, theta_d, forcing, delta, noise, cands, seed, sw) -> np.ndarray:
    """The screen's score (:func:`score`, weight ``sw``) of each candidate (C,) on
    ``SCREEN_DRAWS`` draws of ``seed``: the same draws for every call, so a candidate's rate
    does not depend on the call it was scored in."""
    d = np.array([c["d"] for c in cands])
    tt = np.array([c["t"] for c in cands])
    return score(params, theta0, theta_d, forcing, d, tt, delta, noise, SCREEN_DRAWS, seed,
                 sw)[0]  # fmt: skip


def keep_best(cands, rate, keep, ok):
    """The ``keep`` candidates with the highest screen ``rate`` (C,), those that meet the chance
    constraint (``ok(d)``, bool per distance) first, ties going to the wider window."""
    d = np.array([c["d"] for c in cands])
    width = np.array([c["hi"] - c["lo"] for c in cands])
    order = np.lexsort((-width, -np.asarray(rate), ~ok(d)))
    return [cands[i] for i in order[:keep]]
