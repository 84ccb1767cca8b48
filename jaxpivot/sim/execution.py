"""Simulated execution of a plan with the paper's error sources: outcomes and success rates.

``simulate(plan)`` executes the plan's pivot event(s) ``n`` times with errors drawn from a
:class:`jaxpivot.action.noise.NoiseModel` (default ``NoiseModel.paper()``), one batched
:func:`jaxpivot.pivot.dynamics.swing` call per stage, no Python loop over samples:

1. Each pivot under the braking stop model (``pivot.stop`` set): the release (d, t_release)
   was planned for the perceived angle; the true angle is ``theta0 - e_theta0`` (the reading's
   whole error: the run's camera calibration bias plus the image's noise), the fingers
   reach ``d + e_d`` ``e_release`` s late, the arm runs ``1 + e_speed`` times faster from the
   release point on and its acceleration turns by ``e_dir`` in the plane; the swing is the
   stop model's (:func:`jaxpivot.pivot.stop.stop_swing` on the pivot's forcing table).
   Under the instantaneous stop models: the action (d, omega0) and the velocity direction
   were planned for the
   *perceived* angle ``pivot.theta0``; the true angle is ``theta0 - e_theta0``. The finger
   distance is ``d + e_d``, the object gets ``omega0 (1 + e_speed) cos(phi + e_dir - dtheta) /
   cos(phi)`` (see :func:`jaxpivot.action.noise.executed_omega`). A split plan's mid-path pivot is
   treated the same way; a later pivot of the same plan starts from the true outcome of the
   one before, with its planned (open-loop) action.
2. The camera reports ``theta_f + e_theta_f`` (the same run's bias, a new image's noise):
   success is judged on the **true** angle, the rate a camera would perceive is reported beside
   it (``perceived_success_rate``; a bias cancels in it, not in the true rate).
   With ``corrective=True``: where the reading misses
   theta_d by more than ``repivot_threshold`` (default 0, ``REPIVOT_SHARE``: any reading off
   theta_d may be a true miss), a correction is planned from
   the perceived angle at the stop pose (:mod:`jaxpivot.sim.correction`) and, where its estimated
   success probability beats the probability that the object is already within ``delta``
   (given the camera's error), executed with fresh errors; at most ``max_repivots`` times.
   That comparison is the rule; the threshold is an extra gate a caller may set.

Tracking errors (``NoiseModel.tracking_gain``, ``latency_jitter``; zero by default, and then
none of this runs): a braking pivot's arm runs its controller with the sample's gain factor and
extra latency (:mod:`jaxpivot.sim.tracking_draws`): the latency shifts the executed motion
against the finger command; under a servo robot file the swing runs on the servo's predicted
execution at a few gain factors, interpolated at the sample's (the plan assumed made for the
robot file's controller). The instantaneous stop models and the corrections do not draw them.

The direction coupling ``dtheta`` (r_perp turns with the true object angle) uses the signed
angle ``pivot.phi`` that the planner records.

Not modelled: slip of the grasp (r changes), a velocity loss at the stop beyond
``params.transmission`` (instantaneous models), collisions during the swing, and the extra
time a correction takes (it is planned, see ``CorrectionPlan.lines``). A braking plan's
corrections are re-pivot motions under the braking stop model, executed with the first shot's
error sources (:mod:`jaxpivot.sim.braking_correction`); other plans' use the instantaneous
paper model at the final pose.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np

import jaxpivot._checks as _checks
from jaxpivot.action.noise import NoiseModel, _count, executed_omega
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.params import PAPER_TOLERANCE, ObjectParams
from jaxpivot.progress import progress
from jaxpivot.sim.correction import _perturbed, _scene_robot, plan_corrections, swing_flat

__all__ = ["SimulationResult", "simulate"]

FIVE_DEG = math.radians(5.0)
# the default re-pivot trigger as a share of delta: 0, so that the re-pivot's estimated success
# against the chance that the reading's object is within delta already decides alone (with the
# camera's 1.1 deg error a reading inside the band is often a true miss). Measured at the
# defaults (n = 1000, seed 321, NoiseModel.paper()): full strategy 67.0 / 95.6 / 96.1 % on
# exp1-3 against 66.6 / 95.5 / 94.9 % with delta / 2 (benchmarks/RESULTS.md)
REPIVOT_SHARE = 0.0
MAX_REPIVOTS = 2  # corrections per execution by default: at most three pivots in all


@dataclasses.dataclass(frozen=True, eq=False)
class SimulationResult:
    """Outcome of ``n`` simulated executions of a plan.

    Attributes:
        scene: scene name. label: free text (e.g. the policy).
        theta_d: desired angle, rad. delta: success tolerance, rad.
        theta_f: final true angle per sample, rad, (n,) (NaN where the object was not held).
        errors: ``theta_f - theta_d``, rad, (n,).
        success_rate: share with |error| <= delta (NaN counts as a failure).
        within_5deg: share with |error| <= 5 deg.
        first_success_rate: the same as ``success_rate`` after the planned pivot(s) only.
        repivot_rate: share of samples where a corrective re-pivot was executed.
        record: per-sample arrays (n,) (see :func:`simulate`).
        noise: the NoiseModel used. n, seed: sample count and seed.
        perceived_success_rate: share whose last camera reading lies within delta of theta_d
            (what the camera would report as a success; the true angle decides
            ``success_rate``).
    """

    scene: str
    label: str
    theta_d: float
    delta: float
    theta_f: np.ndarray
    errors: np.ndarray
    success_rate: float
    within_5deg: float
    first_success_rate: float
    repivot_rate: float
    record: dict
    noise: NoiseModel
    n: int
    seed: int
    perceived_success_rate: float = math.nan

    @property
    def errors_deg(self) -> np.ndarray:
        """Reorientation errors in degrees, (n,)."""
        return np.rad2deg(self.errors)

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures (rates in [0, 1], errors in degrees)."""
        e = self.errors_deg
        ok = np.isfinite(e)
        return {
            "scene": self.scene, "label": self.label, "n": self.n, "seed": self.seed,
            "success_rate": self.success_rate,
            "perceived_success_rate": self.perceived_success_rate,
            "within_5deg": self.within_5deg,
            "first_success_rate": self.first_success_rate, "repivot_rate": self.repivot_rate,
            "not_held_rate": float(np.mean(~ok)),
            "median_error_deg": float(np.median(e[ok])) if ok.any() else math.nan,
            "std_error_deg": float(np.std(e[ok])) if ok.any() else math.nan,
            "max_abs_error_deg": float(np.max(np.abs(e[ok]))) if ok.any() else math.nan,
            "noise": self.noise.to_dict(),
        }  # fmt: skip


def _rates(theta_f, theta_d, delta):
    err = np.asarray(theta_f) - theta_d
    with np.errstate(invalid="ignore"):
        return err, np.abs(err) <= delta, np.abs(err) <= FIVE_DEG


def simulate(plan, noise: NoiseModel | None = None, n: int = 1000, seed: int = 0, *,
             params: ObjectParams | None = None, corrective: bool = False,
             max_repivots: int = MAX_REPIVOTS, delta: float | None = None, scene=None,
             robot=None, corrections=None, repivot_threshold: float | None = None,
             swing_options: dict | None = None, label: str = "") -> SimulationResult:  # fmt: skip
    """Execute ``plan``'s pivot(s) ``n`` times with sampled errors (see the module docstring).

    Args:
        plan: a :class:`jaxpivot.task.records.Plan` with at least one pivot event.
        noise: error spreads (default ``NoiseModel.paper()``; ``NoiseModel.none()`` reproduces
            the plan).
        n: number of executions. seed: numpy seed (same seed, same samples).
        params: object parameters of the true object (default: the scene's, else that of the
            scene the plan was made for, ``Plan.scene_data``, else the paper's).
        corrective: re-pivot where the perceived final angle misses theta_d by more than
            ``repivot_threshold``.
        max_repivots: most corrections per execution (default 2: at most three pivots, each
            re-pivot a braking motion; a second costs ~1 s per plan and adds 2-9 points).
            delta: success tolerance, rad (default: that of ``scene``, else of the scene the
            plan was made for, ``Plan.scene_data``, else the paper's 0.05).
        scene: a Scene or scene name: gives the robot (signed phi, return lines), obstacles
            and the object. robot: a loaded robot (instead of the scene's).
        corrections: a :class:`jaxpivot.sim.correction.CorrectionPlan` to use (default: planned
            with :func:`jaxpivot.sim.correction.plan_corrections`, cached per plan).
        repivot_threshold: consider a re-pivot only where the perceived error exceeds this,
            rad (default ``REPIVOT_SHARE * delta`` = 0: wherever the re-pivot is likelier to
            land than the object is to be within delta already, which also corrects samples
            that only look successful; the demo's full strategy uses the default; ``delta``
            re-pivots only perceived misses).
        swing_options: integrator options for ``swing`` (rtol, atol, max_steps). The
            integrator's tolerance also bounds how far a batched swing may differ from a
            one-case call (~1e-7 rad at the default rtol 1e-6).
        label: a name for the result (e.g. the policy).

    Returns:
        :class:`SimulationResult`. ``record`` holds (n,) arrays: ``theta0_error`` (rad, the
        initial reading's whole error), ``camera_bias`` (rad, the run's calibration bias),
        ``theta0_true`` (rad), ``d_error`` (m), ``d`` (m), ``speed_error``, ``direction_error``
        (rad), ``omega0`` (executed, rad/s; NaN under the braking stop model), ``regime`` (a
        ``Regime`` code), ``theta_f_first``
        (rad), ``theta_f_perceived_first`` and ``theta_f_perceived`` (after the pivot(s) and
        after the last correction, rad), ``repivots`` (count), ``repivot`` (bool), and per
        correction k = 1.. ``repivot{k}_d``, ``_omega0`` (executed), ``_regime`` (-1 where not
        applied); with the noise model's tracking errors also ``gain_factor`` (the controller
        gains' multiplier) and ``latency_error`` (s) of the first pivot.

    Example:
        >>> res = simulate(plan, n=1000, corrective=True, scene="exp2")  # doctest: +SKIP
        >>> res.success_rate, res.within_5deg  # doctest: +SKIP
    """
    from jaxpivot.task.records import Plan

    if not isinstance(plan, Plan):
        raise InvalidInputError(f"plan must be a Plan (what plan_task returns), got "
                                f"{type(plan).__name__}")  # fmt: skip
    _checks.seed("seed", seed)
    noise = NoiseModel.paper() if noise is None else noise
    if not isinstance(noise, NoiseModel):
        raise InvalidInputError(f"noise must be a NoiseModel, got {type(noise).__name__}")
    sc, rb = _scene_robot(scene)
    rb = robot if robot is not None else rb
    own = sc if sc is not None else plan.scene_data  # the scene judged against
    if delta is None:
        delta = float(own.integration.delta) if own is not None else PAPER_TOLERANCE
    n, trigger = _checked(plan, n, max_repivots, delta, repivot_threshold)
    if params is None:
        params = own.object.params if own is not None else ObjectParams.paper()
    theta_d = float(plan.pivots[-1].theta_d)
    run = _Run(noise, n, np.random.default_rng(seed), params, dict(swing_options or {}), {},
               theta_d, float(delta), trigger, int(seed), rb)  # fmt: skip
    stages = len(plan.pivots) + (max_repivots if corrective else 0)
    with progress(stages, f"simulate {plan.scene}") as bar:
        theta_true = _planned_pivots(run, plan, bar)
        run.rec["theta_f_first"] = theta_true
        _, first_ok, _ = _rates(theta_true, theta_d, delta)
        perceived = theta_true + _draw(run).theta_f
        run.rec["theta_f_perceived_first"] = perceived
        count = np.zeros(n, np.int32)
        if corrective and max_repivots > 0:
            cp = corrections or plan_corrections(plan, sc if sc is not None else rb,
                                                 params=params, delta=delta,
                                                 swing_options=run.opts,
                                                 noise=noise)  # fmt: skip
            for j in range(1, max_repivots + 1):
                theta_true, perceived, need = _correct(run, cp, j, theta_true, perceived)
                count += need
                bar.update(1, f"re-pivot {j}")
    run.rec["theta_f_perceived"] = perceived
    run.rec["repivots"], run.rec["repivot"] = count, count > 0
    err, ok, ok5 = _rates(theta_true, theta_d, delta)
    _, seen_ok, _ = _rates(perceived, theta_d, delta)
    return SimulationResult(
        scene=plan.scene, label=label, theta_d=theta_d, delta=float(delta), theta_f=theta_true,
        errors=err, success_rate=float(ok.mean()), within_5deg=float(ok5.mean()),
        first_success_rate=float(first_ok.mean()), repivot_rate=float((count > 0).mean()),
        record=run.rec, noise=noise, n=n, seed=int(seed),
        perceived_success_rate=float(seen_ok.mean()),
    )  # fmt: skip


class _Run(NamedTuple):
    """What every stage of one ``simulate`` call shares."""

    noise: Any  # the NoiseModel
    n: int  # samples
    rng: np.random.Generator  # draws in a fixed order: same seed, same samples
    params: ObjectParams  # the true object
    opts: dict  # swing options
    rec: dict  # the per-sample record being filled
    theta_d: float  # the last pivot's desired angle, rad
    delta: float  # success tolerance, rad
    trigger: float  # re-pivot where the perceived error exceeds this, rad
    seed: int  # the caller's seed (the corrections' Monte Carlo derives from it)
    robot: Any = None  # the arm (its controller: the tracking errors), None if not given


def _checked(plan, n, max_repivots, delta, repivot_threshold) -> tuple[int, float]:
    """The checked sample count and the re-pivot trigger (rad); InvalidInputError if bad."""
    n = _count(n)
    if not plan.pivots:
        raise InvalidInputError(f"plan for {plan.scene!r} has no pivot event to execute")
    if not (isinstance(max_repivots, int) and max_repivots >= 0):
        raise InvalidInputError(f"max_repivots must be an integer >= 0, got {max_repivots!r}")
    if not (math.isfinite(delta) and delta > 0):
        raise InvalidInputError(f"delta must be > 0 rad, got {delta!r}")
    trigger = REPIVOT_SHARE * delta if repivot_threshold is None else float(repivot_threshold)
    if not (math.isfinite(trigger) and trigger >= 0):
        raise InvalidInputError(f"repivot_threshold must be >= 0 rad, got {repivot_threshold!r}")
    return n, trigger


def _draw(run: _Run):
    """The next stage's errors of the same runs: fresh draws, the runs' camera bias kept."""
    return run.noise.sample(run.n, run.rng, bias=run.rec.get("camera_bias"))


def _planned_pivots(run: _Run, plan, bar) -> np.ndarray:
    """Execute the plan's pivot(s) in order with fresh errors each; the true angles (n,), rad."""
    rec, theta_true = run.rec, None
    for k, piv in enumerate(plan.pivots):
        e = _draw(run)
        if k == 0:
            planned = float(piv.theta0)
            theta_true = planned - e.theta0
            rec["theta0_error"], rec["theta0_true"] = e.theta0, theta_true
            rec["camera_bias"] = e.bias
        params = _perturbed(run.params, e.mu_factor, e.sigma_k_factor, run.noise.friction)
        d = float(piv.d) + e.d
        if piv.stop is not None:
            tracking = _tracking(run, plan, piv, e)
            theta_true, regime = _braking_pivot(params, piv, theta_true, d, e, tracking)
            omega = np.full(run.n, np.nan)  # no single omega0: the swing starts in the braking
        else:
            dtheta = theta_true - float(piv.theta0)
            omega = executed_omega(float(piv.omega0), float(piv.phi), e.speed, e.direction,
                                   dtheta)  # fmt: skip
            theta_true, regime = swing_flat(params, theta_true, omega, d, float(piv.g_p),
                                            float(piv.alpha), **run.opts)  # fmt: skip
        if k == 0:
            rec.update(d_error=e.d, d=d, speed_error=e.speed, direction_error=e.direction,
                       omega0=omega, regime=regime)  # fmt: skip
            if run.noise.tracking_gain or run.noise.latency_jitter:
                rec.update(gain_factor=e.gain_factor, latency_error=e.latency)
        bar.update(1, f"pivot {k + 1}")
    return theta_true


def _braking_pivot(params, piv, theta_true, d, e, tracking=None):
    """The stop model's execution of a release (see :mod:`jaxpivot.action.release`): the
    fingers reach ``d`` (m, (n,)) ``e.release_time`` s late, the arm runs ``1 + e.speed`` times
    faster from the release point on and its acceleration turns by ``e.direction`` in the
    plane; ``tracking`` (:func:`_tracking`): the arm ``shift`` s late (its latency's draw) and,
    under a servo, the swing on each gain node's table, interpolated at the sample's gain
    factor. Returns the rest angles and Regime codes, (n,) each (NaN and NOT_HELD where the
    fingers open past d0)."""
    from jaxpivot.action.release import scaled_time
    from jaxpivot.pivot.dynamics import Regime
    from jaxpivot.pivot.stop import stop_swing

    k = 1.0 + e.speed
    held = d < float(np.min(np.asarray(params.d0, float)))  # past d0 the object drops
    d_held = np.where(held, d, float(piv.d))
    shift, nodes, tables = (0.0, None, None) if tracking is None else tracking
    outs = []
    for forcing in [piv.stop.forcing] if tables is None else tables:
        t = scaled_time(forcing, piv.stop.t_release, k) + e.release_time - shift
        res = stop_swing(params, theta_true, d_held, forcing, np.maximum(t, forcing.t0),
                         speed_scale=k, turn=e.direction, host=True)  # fmt: skip
        outs.append((np.asarray(res.theta_f, float), np.asarray(res.regime)))
    if tables is None:
        theta, regime = outs[0]
    else:
        theta, regime = _at_gains(outs, nodes, e.gain_factor)
    return np.where(held, theta, np.nan), np.where(held, regime, int(Regime.NOT_HELD))


def _at_gains(outs, nodes, gain_factor):
    """Each sample's rest angle and regime interpolated at its gain factor from the gain
    nodes' swings ``outs`` [(theta (n,), regime (n,)) per node]."""
    from jaxpivot.sim.tracking_draws import interpolate, node_weights

    w = node_weights(nodes, gain_factor)
    regimes = np.stack([r for _, r in outs])
    cols = np.arange(len(w[0]))
    regime = np.where(w[2] < 0.5, regimes[w[0], cols], regimes[w[1], cols])
    return interpolate(np.stack([th for th, _ in outs]), w), regime


def _tracking(run: _Run, plan, piv, e):
    """The tracking errors of a braking pivot's draw ``e`` (:mod:`jaxpivot.sim.tracking_draws`):
    (the arm's delay (n,) s, gain nodes (G,), their forcing tables) with the gain nodes None
    unless the robot file's controller is a servo and the gains are drawn; None where the
    noise model has no tracking error."""
    from jaxpivot.sim import tracking_draws as td

    if not td.active(run.noise):
        return None
    robot = run.robot
    if robot is None and plan.scene_data is not None:
        from jaxpivot.arm.robot import shared_robot

        robot = shared_robot(plan.scene_data.robot, plan.scene_data.arm)
    if robot is None:
        raise InvalidInputError("the noise model's tracking errors (tracking_gain, "
                                "latency_jitter) need the arm's controller: give scene or robot")
    shift = td.delays(td.robot_controller(robot).latency, e.latency)
    nodes = None
    if run.noise.tracking_gain:
        nodes = td.forcing_nodes(robot, plan.segments[piv.segment].trajectory, piv.stop.forcing,
                                 e.gain_factor, run.noise.tracking_gain)  # fmt: skip
    return (shift, None, None) if nodes is None else (shift, *nodes)


def _correct(run: _Run, cp, j: int, theta_true, perceived):
    """Correction ``j`` (``cp.step``: the instantaneous re-pivot of
    :class:`~jaxpivot.sim.correction.CorrectionPlan`, or a braking plan's re-pivot motions of
    :class:`~jaxpivot.sim.braking_correction.BrakingCorrections`). Returns (true angles,
    perceived angles, executed mask), (n,) each; the record gets the step's entries."""
    theta_true, perceived, need, rec = cp.step(
        j, theta_true, perceived, params=run.params, noise=run.noise, draw=lambda: _draw(run),
        theta_d=run.theta_d, delta=run.delta, trigger=run.trigger, seed=run.seed,
        swing_options=run.opts)  # fmt: skip
    run.rec.update(rec)
    return theta_true, perceived, need
