"""The replay's Monte Carlo: ``n`` MuJoCo replays of a plan with sampled execution errors.

See :mod:`jaxpivot.sim.mujoco_replay` for the error model and why a sample starts shortly before
the release (from the nominal replay's carry state).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from jaxpivot.action.noise import NoiseModel
from jaxpivot.sim import _replay_engine as engine
from jaxpivot.sim._replay_input import ReplayPlan

_deg = math.degrees


@dataclasses.dataclass(frozen=True, eq=False)
class MonteCarloReplay:
    """``n`` replays with sampled execution errors (see the module docstring).

    Attributes:
        n, seed: samples and seed. noise: the NoiseModel. release_sigma: s. lead: s.
        theta_f: (n,) the last pivot's rest angle per sample, rad. errors: ``theta_f -
            theta_d``, rad. success_rate: share within delta. within_5deg: share within 5 deg.
        torque_ok_rate: share whose torques stayed within the limits (every pivot).
        settled_rate: share that came to rest. wall_per_replay: median s per sample.
        record: per-sample (n,) arrays of the errors drawn (``d_error`` m, ``speed_error``,
            ``direction_error`` rad, ``release_error`` s, ``theta0_error`` rad).
    """

    n: int
    seed: int
    noise: NoiseModel
    release_sigma: float
    lead: float
    theta_f: np.ndarray
    errors: np.ndarray
    success_rate: float
    within_5deg: float
    torque_ok_rate: float
    settled_rate: float
    wall_per_replay: float
    record: dict

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures (rates in [0, 1], errors in degrees) and, under ``samples``,
        the per-sample rest angles (rad) and drawn errors (SI units, rad)."""
        e = np.rad2deg(self.errors)
        return {
            "n": self.n, "seed": self.seed, "noise": self.noise.to_dict(),
            "release_sigma": self.release_sigma, "lead": self.lead,
            "success_rate": self.success_rate, "within_5deg": self.within_5deg,
            "torque_ok_rate": self.torque_ok_rate, "settled_rate": self.settled_rate,
            "median_error_deg": float(np.median(e)), "std_error_deg": float(np.std(e)),
            "max_abs_error_deg": float(np.max(np.abs(e))),
            "wall_per_replay": self.wall_per_replay,
            "samples": {"theta_f": self.theta_f.tolist(),
                        **{k: np.asarray(v, float).tolist() for k, v in self.record.items()}},
        }  # fmt: skip

    def line(self, delta: float) -> str:
        """One line: success within ``delta`` (rad) and within 5 deg, median error."""
        return (f"MuJoCo Monte Carlo, n = {self.n}: success {100 * self.success_rate:.1f} % "
                f"within +-{_deg(delta):.2f} deg, {100 * self.within_5deg:.1f} % within 5 deg, "
                f"median error {float(np.median(np.rad2deg(self.errors))):+.2f} deg, torque "
                f"within limits in {100 * self.torque_ok_rate:.0f} % "
                f"({self.wall_per_replay:.2f} s per replay)")  # fmt: skip


def _carry_state(run: engine.Run, t: float, offset: float) -> tuple[float, float]:
    """(theta + offset, theta') of the nominal run at time t (s), interpolated."""
    return (float(np.interp(t, run.t, run.theta)) + offset, float(np.interp(t, run.t, run.omega)))


def _sample_pivot(pin, arm, robot, run_nom, theta_start, e, i, rel_err, opts):
    """One sample of one pivot: (theta_f, torque ok, settled, wall s)."""
    t0 = time.perf_counter()
    k = 1.0 + float(e.speed[i])
    q_r = pin.trajectory.sample(min(pin.t_release, pin.trajectory.duration))[0][0]
    A = engine.direction_map(robot, q_r, float(e.direction[i]))
    t_rel = max(pin.t_release + float(rel_err), 0.0)
    start = max(min(pin.t_release, t_rel) - opts["lead"], 0.0)
    ref = engine.pivot_reference(pin, float(arm.model.opt.timestep), t0=start, speed=k, A=A)
    tau0 = pin.t_release + k * (start - pin.t_release)  # nominal time of the window start
    theta, omega = _carry_state(run_nom, tau0, theta_start - pin.theta0)
    base = arm.params
    true = base.replace(mu=base.mu * float(e.mu_factor[i]),
                        sigma_k=base.sigma_k * float(e.sigma_k_factor[i]))  # fmt: skip
    arm.set_object(true)
    try:
        r = engine.run(arm, robot, ref, engine.pivot_grip(pin, pin.d + float(e.d[i]), t_rel), theta,
                       omega * k, omega_n=opts["omega_n"], t_swing_max=opts["t_swing_max"])
    finally:
        arm.set_object(base)
    return r.theta_f, bool(np.all(r.torque_ratio <= 1.0)), r.settled, time.perf_counter() - t0


def monte_carlo(rp: ReplayPlan, arm, robot, runs, noise, n, seed, sigma, lead,
                opts) -> MonteCarloReplay:  # fmt: skip
    """``n`` samples of every pivot of ``rp`` in order (a later pivot starts from the sample's
    outcome of the one before); ``runs``: the nominal :class:`jaxpivot.sim._replay_engine.Run`
    per pivot; ``sigma``: release timing error, s (None: the noise samples' own
    ``release_time``); ``lead``: s before the release a sample
    starts; ``opts``: ``omega_n``, ``t_swing_max`` for the engine."""
    rng = np.random.default_rng(seed)
    opts = {**opts, "lead": lead}
    theta = None
    ok, settled, walls = np.ones(n, bool), np.ones(n, bool), []
    rec: dict[str, np.ndarray] = {}
    for pin, run_nom in zip(rp.pivots, runs, strict=True):
        e = noise.sample(n, rng)
        rel = e.release_time if sigma is None else rng.normal(0.0, 1.0, n) * sigma
        if theta is None:
            theta = pin.theta0 - e.theta0
            rec.update(d_error=e.d, speed_error=e.speed, direction_error=e.direction,
                       release_error=rel, theta0_error=e.theta0)  # fmt: skip
        out = np.empty(n)
        for i in range(n):
            out[i], t_ok, s_ok, w = _sample_pivot(pin, arm, robot, run_nom, float(theta[i]), e,
                                                  i, rel[i], opts)  # fmt: skip
            ok[i] &= t_ok
            settled[i] &= s_ok
            walls.append(w)
        theta = out
    err = theta - rp.pivots[-1].theta_d
    return MonteCarloReplay(
        n=n, seed=seed, noise=noise, release_sigma=sigma, lead=lead, theta_f=theta, errors=err,
        success_rate=float(np.mean(np.abs(err) <= rp.delta)),
        within_5deg=float(np.mean(np.abs(err) <= math.radians(5.0))),
        torque_ok_rate=float(ok.mean()), settled_rate=float(settled.mean()),
        wall_per_replay=float(np.median(walls)), record=rec,
    )  # fmt: skip
