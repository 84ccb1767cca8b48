"""The replay's Monte Carlo: ``n`` MuJoCo replays of a plan with sampled execution errors.

See :mod:`jaxpivot.sim.mujoco_replay` for the error model and why a sample starts shortly before
the release (from the nominal replay's carry state).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from functools import partial
from typing import Any, NamedTuple

import numpy as np

from jaxpivot.action.noise import NoiseModel
from jaxpivot.arm.controller import Servo
from jaxpivot.sim import _replay_engine as engine
from jaxpivot.sim._replay_input import ReplayPlan

_deg = math.degrees


@dataclasses.dataclass(frozen=True, eq=False)
class MonteCarloReplay:
    """``n`` replays with sampled execution errors (see the module docstring).

    Attributes:
        n, seed: samples and seed. noise: the NoiseModel. release_sigma: s. lead: s.
        theta_f: (n,) the last pivot's rest angle per sample, rad (NaN: the fingers opened to
            d0 or wider and the object fell out of the grasp, a miss). errors: ``theta_f -
            theta_d``, rad. success_rate: share within delta. within_5deg: share within 5 deg.
        torque_ok_rate: share whose torques stayed within the limits (every pivot).
        settled_rate: share that came to rest. wall_per_replay: s per sample (the
            Monte Carlo's wall time / n).
        record: per-sample (n,) arrays of the errors drawn (``d_error`` m, ``speed_error``,
            ``direction_error`` rad, ``release_error`` s, ``theta0_error`` rad; with the
            noise model's tracking errors ``gain_factor`` and ``latency_error`` s).
        engine: ``"batch"`` (:mod:`jaxpivot.sim._replay_batch`) or ``"step"`` (a Python loop
            per step, :func:`jaxpivot.sim._replay_engine.run`). stepped: sample-pivots the
            batch engine left to the per-step one (a carrying grip that slips). wall_time: s.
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
    engine: str = "step"
    stepped: int = 0
    wall_time: float = 0.0

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures (rates in [0, 1], errors in degrees) and, under ``samples``,
        the per-sample rest angles (rad) and drawn errors (SI units, rad)."""
        e = np.rad2deg(self.errors)
        return {
            "n": self.n, "seed": self.seed, "noise": self.noise.to_dict(),
            "release_sigma": self.release_sigma, "lead": self.lead,
            "success_rate": self.success_rate, "within_5deg": self.within_5deg,
            "torque_ok_rate": self.torque_ok_rate, "settled_rate": self.settled_rate,
            "median_error_deg": _stat(np.nanmedian, e), "std_error_deg": _stat(np.nanstd, e),
            "max_abs_error_deg": _stat(np.nanmax, np.abs(e)),
            "wall_per_replay": self.wall_per_replay, "engine": self.engine,
            "stepped": self.stepped, "wall_time": self.wall_time,
            "samples": {"theta_f": self.theta_f.tolist(),
                        **{k: np.asarray(v, float).tolist() for k, v in self.record.items()}},
        }  # fmt: skip

    def line(self, delta: float) -> str:
        """One line: success within ``delta`` (rad) and within 5 deg, median error."""
        return (f"MuJoCo Monte Carlo, n = {self.n}: success {100 * self.success_rate:.1f} % "
                f"within +-{_deg(delta):.2f} deg, {100 * self.within_5deg:.1f} % within 5 deg, "
                f"median error {_stat(np.nanmedian, np.rad2deg(self.errors)):+.2f} deg, "
                f"dropped {100 * float(np.mean(np.isnan(self.theta_f))):.1f} %, torque "
                f"within limits in {100 * self.torque_ok_rate:.0f} % "
                f"({self.wall_per_replay:.3g} s per replay, {self.engine} engine)")  # fmt: skip


def _carry_state(run: engine.Run, t: float, offset: float) -> tuple[float, float]:
    """(theta + offset, theta') of the nominal run at time t (s), interpolated."""
    return (float(np.interp(t, run.t, run.theta)) + offset, float(np.interp(t, run.t, run.omega)))


class SampleInput(NamedTuple):
    """One sample of one pivot, as both engines run it: the reference (from its start), the
    finger schedule, the object's start (theta rad, omega rad/s), the true object, and the
    nominal run's object angle and rate at the reference's grid times (feed-forward);
    ``start_error``: the arm's (e, ė) behind the reference at its start, the nominal run's
    there (rad, rad/s, (n,) each)."""

    ref: engine.Reference
    grip: engine.Grip
    theta: float
    omega: float
    params: object
    theta_ff: tuple[np.ndarray, np.ndarray]
    start_error: tuple[np.ndarray, np.ndarray] | None = None


def sample_input(pin, dt, robot, run_nom, theta_start, e, i, rel_err, params, lead,
                 latency: float = 0.0, shift: float = 0.0, nodes=None) -> SampleInput:  # fmt: skip
    """Sample ``i`` of pivot ``pin`` (errors ``e``, release error ``rel_err`` s) on the
    time step ``dt`` (s), the object starting from ``theta_start`` (rad); ``latency``: the
    sample's controller's command latency, s, ``shift`` how much longer it is than the
    nominal run's (s: the arm that much later, its error at the start the nominal run's that
    much earlier); ``nodes``: the servo's predicted executions at gain factors
    (:class:`jaxpivot.sim.tracking_draws.GainNodes`), which move the start error by the
    sample's gain factor ``e.gain_factor[i]`` (None: the nominal run's gains)."""
    k = 1.0 + float(e.speed[i])
    q_r = pin.trajectory.sample(min(pin.t_release, pin.trajectory.duration))[0][0]
    A = engine.direction_map(robot, q_r, float(e.direction[i]))
    t_rel = max(pin.t_release + float(rel_err), 0.0)
    start = max(min(pin.t_release, t_rel) - lead, 0.0)
    ref = engine.pivot_reference(pin, dt, t0=start, speed=k, A=A, latency=latency)
    tau0 = pin.t_release + k * (start - pin.t_release)  # nominal time of the window start
    theta, omega = _carry_state(run_nom, tau0, theta_start - pin.theta0)
    true = params.replace(mu=params.mu * float(e.mu_factor[i]),
                          sigma_k=params.sigma_k * float(e.sigma_k_factor[i]))  # fmt: skip
    tau = pin.t_release + k * (ref.t0 + dt * np.arange(ref.q.shape[0]) - pin.t_release)
    ff = (np.interp(tau, run_nom.t, run_nom.theta) + theta_start - pin.theta0,
          k * np.interp(tau, run_nom.t, run_nom.omega))  # fmt: skip
    grip = engine.pivot_grip(pin, pin.d + float(e.d[i]), t_rel)
    err = None if run_nom.arm is None else run_nom.arm.error_at(tau0 - shift)
    if err is not None and nodes is not None:  # the arm ahead of the nominal one by dq
        dq, dqd = nodes.state_offset(e.gain_factor[i:i + 1], np.array([tau0 - shift]))
        err = (err[0] - dq[0], err[1] - dqd[0])
    return SampleInput(ref, grip, theta, omega * k, true, ff, err)


class _Tracking(NamedTuple):
    """A pivot's tracking-error draws (:mod:`jaxpivot.sim.tracking_draws`): per sample the
    controller (n,), its latency (n,) s and the delay against the nominal run (n,) s; the
    servo's gain nodes (None: the gains not drawn)."""

    controllers: list
    latency: np.ndarray
    shift: np.ndarray
    nodes: Any = None


def _tracking(pin, robot, ctrl, e, noise) -> _Tracking:
    """The samples' controllers: ``ctrl`` perturbed by each draw's gain factor and latency."""
    from jaxpivot.arm.controller import perturbed
    from jaxpivot.sim import tracking_draws as td

    n = len(e.gain_factor)
    if not td.active(noise):
        return _Tracking([ctrl] * n, np.full(n, ctrl.latency), np.zeros(n))
    ctrls = [perturbed(ctrl, float(g), float(x)) for g, x in zip(e.gain_factor, e.latency,
                                                                  strict=True)]  # fmt: skip
    nodes = None
    if isinstance(ctrl, Servo) and noise.tracking_gain:
        traj = pin.trajectory
        factors = td.gain_nodes(e.gain_factor, noise.tracking_gain)
        nodes = td.predict_nodes(robot, traj, ctrl, factors, float(traj.duration))
    lat = np.array([c.latency for c in ctrls])
    return _Tracking(ctrls, lat, lat - ctrl.latency, nodes)


def _input_of(pin, dt, robot, run_nom, theta, e, rel, params, lead, track: _Tracking,
              i: int) -> SampleInput:  # fmt: skip
    return sample_input(pin, dt, robot, run_nom, float(theta[i]), e, i, rel[i], params, lead,
                        float(track.latency[i]), float(track.shift[i]), track.nodes)  # fmt: skip


def _step_sample(arm, robot, s: SampleInput, opts) -> tuple[float, bool, bool]:
    """One sample on the per-step engine: (theta_f, torque ok, settled)."""
    base = arm.params
    arm.set_object(s.params)
    try:
        r = engine.run(arm, robot, s.ref, s.grip, s.theta, s.omega,
                       controller=opts["controller"], start_error=s.start_error,
                       t_swing_max=opts["t_swing_max"])  # fmt: skip
    finally:
        arm.set_object(base)
    return r.theta_f, bool(np.all(r.torque_ratio <= 1.0)), r.settled


class _Lazy(Sequence):
    """Sample inputs built when read (``make(i)``), so that only a block is held at once."""

    def __init__(self, make, n: int):
        self.make, self.n = make, n

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i):
        if not 0 <= i < self.n:
            raise IndexError(i)
        return self.make(int(i))


def _batch_pivot(pin, arm, robot, servo_arm, inputs, opts, tick,
                 tail: str = "ode") -> tuple[np.ndarray, ...]:  # fmt: skip
    """All samples of one pivot on the batch engine (the slipping carries per step):
    (theta_f, torque ok, settled, stepped) each (n,)."""
    from jaxpivot.sim import _replay_batch as batch

    ctrl = opts["controller"]
    if isinstance(ctrl, Servo):  # the arm's own servo, its gains in the actuators
        servo_arm.law = ctrl
        servo_arm.set_servo(batch.Servo(np.broadcast_to(ctrl.kp, servo_arm.limit.shape),
                                        np.broadcast_to(ctrl.kd, servo_arm.limit.shape)))
    else:
        servo_arm.law = None
        servo_arm.set_servo(batch.servo_for(servo_arm, pin, ctrl))
    cases = _Lazy(lambda i: batch.Case(*inputs[i]), len(inputs))
    res = batch.run_batch(servo_arm, cases, t_swing_max=opts["t_swing_max"], on_done=tick,
                          tail=tail)  # fmt: skip
    theta, settled = res.theta_f.copy(), res.settled.copy()
    ok = np.all(res.torque_ratio <= 1.0, axis=1)
    for j in np.flatnonzero(~res.held):
        theta[j], ok[j], settled[j] = _step_sample(arm, robot, inputs[j], opts)
    return theta, ok, settled, ~res.held


def _stat(f, values) -> float:
    """``f`` over the samples still held (NaN: dropped); NaN where every one was dropped."""
    held = values[np.isfinite(values)]
    return float(f(held)) if held.size else math.nan


def monte_carlo(rp: ReplayPlan, arm, robot, runs, noise, n, seed, sigma, lead,
                opts, *, servo_arm=None, tick=None,
                tail: str = "ode") -> MonteCarloReplay:  # fmt: skip
    """``n`` samples of every pivot of ``rp`` in order (a later pivot starts from the sample's
    outcome of the one before); ``runs``: the nominal :class:`jaxpivot.sim._replay_engine.Run`
    per pivot; ``sigma``: release timing error, s (None: the noise samples' own
    ``release_time``); ``lead``: s before the release a sample
    starts; ``opts``: ``controller`` (a resolved controller record), ``t_swing_max`` for
    the engine. ``servo_arm``: a
    :class:`jaxpivot.sim._replay_servo.ServoArm` to run the samples batched on (None: per
    step); ``tick(k)``: called as k more sample-pivots are done (a progress bar); ``tail``:
    how the batch engine runs the swing on the hinge alone
    (:data:`jaxpivot.sim._replay_tail.TAILS`)."""
    t_start = time.perf_counter()
    rng = np.random.default_rng(seed)
    dt = float(arm.model.opt.timestep)
    theta = None
    ok, settled, stepped = np.ones(n, bool), np.ones(n, bool), 0
    rec: dict[str, np.ndarray] = {}
    # fingers opened to d0 or wider touch the object no more: it falls out of the grasp (the
    # hinge would keep it), a miss, as simulate and the release's Monte Carlo count it
    d0 = float(np.min(np.asarray(arm.params.d0, float)))
    dropped = np.zeros(n, bool)
    for pin, run_nom in zip(rp.pivots, runs, strict=True):
        e = noise.sample(n, rng)
        rel = e.release_time if sigma is None else rng.normal(0.0, 1.0, n) * sigma
        if theta is None:
            theta = pin.theta0 - e.theta0
            rec.update(d_error=e.d, speed_error=e.speed, direction_error=e.direction,
                       release_error=rel, theta0_error=e.theta0)  # fmt: skip
            if noise.tracking_gain or noise.latency_jitter:
                rec.update(gain_factor=e.gain_factor, latency_error=e.latency)
        track = _tracking(pin, robot, opts["controller"], e, noise)
        theta = np.where(dropped, pin.theta0, theta)  # a dropped sample runs, then stays NaN
        inputs = _Lazy(partial(_input_of, pin, dt, robot, run_nom, theta, e, rel, arm.params,
                               lead, track), n)  # fmt: skip
        if servo_arm is not None:
            out, t_ok, s_ok, slid = _batch_pivot(pin, arm, robot, servo_arm, inputs, opts, tick,
                                                 tail)  # fmt: skip
            stepped += int(slid.sum())
        else:
            out, t_ok, s_ok = np.empty(n), np.empty(n, bool), np.empty(n, bool)
            for i, s in enumerate(inputs):
                own = {**opts, "controller": track.controllers[i]}
                out[i], t_ok[i], s_ok[i] = _step_sample(arm, robot, s, own)
                if tick is not None:
                    tick(1)
        ok &= t_ok
        settled &= s_ok
        dropped |= pin.d + e.d >= d0
        theta = np.where(dropped, np.nan, out)
    err = theta - rp.pivots[-1].theta_d
    wall = time.perf_counter() - t_start
    return MonteCarloReplay(
        n=n, seed=seed, noise=noise, release_sigma=sigma, lead=lead, theta_f=theta, errors=err,
        success_rate=float(np.mean(np.abs(err) <= rp.delta)),
        within_5deg=float(np.mean(np.abs(err) <= math.radians(5.0))),
        torque_ok_rate=float(ok.mean()), settled_rate=float(settled.mean()),
        wall_per_replay=wall / n, record=rec,
        engine="step" if servo_arm is None else "batch", stepped=stepped, wall_time=wall,
    )  # fmt: skip
