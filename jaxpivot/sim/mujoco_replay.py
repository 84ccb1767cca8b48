"""Replay a plan in MuJoCo: an independent physics engine as the judge of every plan.

``replay(plan_or_dir)`` executes each pivot segment of a plan (a folder written by
``jaxpivot plan --out`` or a :class:`jaxpivot.task.records.Plan`) on the full arm in MuJoCo
(:mod:`jaxpivot.sim.mujoco_model`: the robot file's URDF, the object on a hinge at the plane
frame with damping mu and Coulomb friction sigma_k (d0 - d)), the arm tracking the segment's
trajectory under its controller (the robot file's ``[controller]``, or ``controller``:
computed torque, a PD servo with or without the exported feed-forward efforts, a first-order
lag, each with a command latency; :mod:`jaxpivot.sim._replay_control`) with its motor torques
clipped at the URDF effort limits (:mod:`jaxpivot.sim._replay_engine`), and reports per pivot
(:class:`PivotReplay`): the rest angle, its error against theta_d and against jaxpivot's
prediction, the largest motor torque over the effort limit per joint (the controller's
demand, and what exact tracking of the reference needs), the tracking error, the slip before
the release, and theta(t).

Plans without the stop model end at speed v*: the arm then stops by a linear velocity ramp of
``brake_ms`` (default 20 ms) and the object is carried locked (see
:mod:`jaxpivot.sim._replay_input`); the report's ``notes`` say so.

Nominal replay: the whole segment, from rest at its start (the carry's slip is measured).
Monte Carlo (``n`` > 0, :class:`MonteCarloReplay`): each sample starts ``lead`` s (default
0.05) before the release from the reference state (arm on the reference, object where the
nominal replay had it, offset by the sampled theta0 error): the carry before it is what the
nominal replay measured, so only the part that the errors change is simulated. Errors per
sample, from :class:`jaxpivot.action.noise.NoiseModel` (drawn as ``simulate`` draws them):

* finger distance ``d + e_d`` at the release;
* speed: the reference runs ``1 + e_speed`` times faster about the release time;
* direction: the reference's joint velocities are mapped so that the pivot velocity at the
  release is turned by ``e_dir`` about the plane normal, the gripper's angular velocity kept
  (:func:`jaxpivot.sim._replay_engine.direction_map`);
* release timing: the fingers reach d ``e_release`` s late: the NoiseModel's own draws
  (``release_time``) where it has that field and ``release_sigma`` is not given; else normal
  with ``release_sigma`` (default 5 ms). Applied to old plans as well (their release is at
  the trajectory's end), where ``simulate`` has no release error;
* theta0 perception: the object starts at ``theta0 - e_theta0``;
* friction model error: mu and sigma_k scaled by the NoiseModel's factors.
* tracking errors (``tracking_gain``, ``latency_jitter``): each sample runs its own
  ``perturbed(controller, ...)`` (:mod:`jaxpivot.sim.tracking_draws`; per step if gains).

A later pivot of a plan starts from the sample's outcome of the one before; success is the last
pivot's ``|theta_f - theta_d| <= delta`` (the scene's delta).

The samples run batched by default (``engine="batch"``, :mod:`jaxpivot.sim._replay_batch`): all
at once in ``mujoco.rollout`` (C, one thread per core), the arm driven by its own actuators
(the reference's feed-forward torques plus a PD servo, the grip's release as a control), no
Python per step; a sample whose carrying grip would slip before the release runs per step.
Once the arm is at rest, the swing goes on on the hinge alone (as on the per-step engine), by
default as that hinge's equation in numpy for all samples at once (``tail="ode"``,
:mod:`jaxpivot.sim._replay_tail`). ``engine="step"`` runs every sample per step (computed
torque from Python): the reference the batched engine is tested against.

The report's records (:class:`PivotReplay`, :class:`ReplayReport`: their lines and files) are
in :mod:`jaxpivot.sim._replay_report`.
"""

from __future__ import annotations

import dataclasses
import time

import jaxpivot._checks as _checks
from jaxpivot.action.noise import NoiseModel
from jaxpivot.errors import InvalidInputError
from jaxpivot.progress import progress
from jaxpivot.sim import _replay_engine as step_engine
from jaxpivot.sim._replay_control import describe, engine_for, resolve
from jaxpivot.sim._replay_input import PivotInput, read_plan
from jaxpivot.sim._replay_mc import MonteCarloReplay, monte_carlo
from jaxpivot.sim._replay_plot import speed_traces
from jaxpivot.sim._replay_report import TRACE_EVERY, PivotReplay, ReplayReport
from jaxpivot.sim._replay_tail import TAILS
from jaxpivot.sim.mujoco_model import build_arm_model

__all__ = ["TRACE_EVERY", "MonteCarloReplay", "PivotReplay", "ReplayReport", "replay"]

ENGINES = ("batch", "step")
"""The Monte Carlo's engines (see :func:`replay`)."""

DEFAULT_RELEASE_SIGMA = 0.005
"""Standard deviation of the release timing error when the NoiseModel has none, s (a
twentieth of the paper's 10 Hz gripper cycle: our choice, no measured figure exists)."""


def replay(plan_or_dir, *, brake_ms: float | None = None, noise: NoiseModel | None = None,
           n: int = 0, seed: int = 0, dt: float = 1e-4, params=None, robot=None,
           release_sigma: float | None = None, lead: float = 0.05, controller=None,
           t_swing_max: float = 10.0, engine: str | None = None,
           tail: str = "ode") -> ReplayReport:  # fmt: skip
    """Replay a plan's pivots in MuJoCo (see the module docstring).

    Args:
        plan_or_dir: a plan folder (``plan.json`` + ``trajectory_<k>.json``) or a ``Plan``.
        brake_ms: the stop as a linear velocity ramp of this many ms (default: the plan's own
            stop; 20 ms for a plan whose trajectory ends at speed).
        noise: NoiseModel of the Monte Carlo (default ``NoiseModel.paper()`` when ``n`` > 0).
        n: Monte Carlo samples (0: the nominal replay only). seed: its numpy seed.
        dt: MuJoCo's time step, s (RK4). params: the true object (default: the plan's).
        robot: a loaded :class:`jaxpivot.arm.robot.Robot` (default: the scene's).
        release_sigma: release timing error's standard deviation, s (default: the
            NoiseModel's ``release_time``, else 5 ms; see the module docstring).
        lead: how long before the release a Monte Carlo sample starts, s.
        controller: the arm's controller, a :mod:`jaxpivot.arm.controller` record
            (default: the robot file's ``[controller]``; computed torque at 100 rad/s without
            one): computed torque, a PD servo (gravity compensation, the exported efforts as
            feed-forward), a first-order lag, each with a command latency
            (:mod:`jaxpivot.sim._replay_control`).
        t_swing_max: longest simulated time after the reference is at rest, s.
        engine: how the Monte Carlo samples run: ``"batch"`` (the default under computed
            torque; all at once in ``mujoco.rollout``, the arm on its own feed-forward + servo
            actuators (a servo's own gains, MuJoCo's gravity compensation),
            :mod:`jaxpivot.sim._replay_batch`) or ``"step"`` (one after the other, a Python loop
            per step driving the arm by its controller; the default under a servo, where the
            batched servo lands up to 0.17 deg from it, and the only engine under a lag). The
            nominal replay always runs per step.
        tail: how the batched engine runs the swing on the hinge alone once the arm is at
            rest: ``"ode"`` (that hinge's equation, RK4 at 1 ms with its stops located) or
            ``"mujoco"`` (MuJoCo's hinge model at ``dt``, as the per-step engine runs it);
            :mod:`jaxpivot.sim._replay_tail`.

    Returns:
        :class:`ReplayReport`.

    Raises:
        InvalidInputError: not a plan, no pivot, bad option values.
        MujocoMissingError: ``mujoco`` is not installed.
    """
    t_start = time.perf_counter()
    n, lead, t_swing_max = _run_settings(n, seed, lead, t_swing_max, release_sigma)
    rp = read_plan(plan_or_dir, brake_ms=brake_ms, params=params)
    noise = _noise(noise, n)
    if robot is None:
        from jaxpivot.arm.robot import shared_robot

        robot = shared_robot(rp.robot, rp.arm)
    ctrl = resolve(robot, controller)
    engine = engine_for(engine, ctrl, ENGINES,
                        gains_drawn=bool(n) and bool(getattr(noise, "tracking_gain", 0.0)))
    if tail not in TAILS:
        raise InvalidInputError(f"tail must be one of {', '.join(TAILS)}, got {tail!r}")
    asked, dt = dt, _servo_dt(robot, ctrl, rp, dt, noise if n else None)
    arm = build_arm_model(robot, rp.params, dt=dt)
    opts = {"controller": ctrl, "t_swing_max": float(t_swing_max)}
    pivots, runs = [], []
    for pin in rp.pivots:
        t0 = time.perf_counter()
        ref = step_engine.pivot_reference(pin, float(arm.model.opt.timestep), t0=0.0,
                                          latency=ctrl.latency)  # fmt: skip
        run = step_engine.run(arm, robot, ref, step_engine.pivot_grip(pin), pin.theta0, **opts)
        runs.append(run)
        pivots.append(_pivot_replay(pin, run, robot, time.perf_counter() - t0))
    mc = None
    if n:
        own = release_sigma is None and hasattr(noise, "release_time")
        sigma = float(noise.release_time) if own else (
            DEFAULT_RELEASE_SIGMA if release_sigma is None else release_sigma)  # fmt: skip
        servo_arm = None
        if engine == "batch":
            from jaxpivot.sim._replay_servo import build_servo_arm

            servo_arm = build_servo_arm(robot, rp.params, dt=dt, gravity_compensation=bool(
                getattr(ctrl, "gravity_compensation", False)))  # fmt: skip
        with progress(n * len(rp.pivots), "MuJoCo Monte Carlo") as bar:
            mc = monte_carlo(rp, arm, robot, runs, noise, n, int(seed), None if own else sigma,
                             lead, opts, servo_arm=servo_arm, tick=bar.update,
                             tail=tail)  # fmt: skip
        mc = dataclasses.replace(mc, release_sigma=sigma)
    notes = rp.notes + _fixed_notes(rp.params)
    if dt < asked:
        notes += (f"MuJoCo stepped at {dt:.3g} s, not {asked:g} s: the servo's stiffest mode "
                  "needs it (jaxpivot.sim._replay_control.servo_step)",)
    return ReplayReport(rp.scene, rp.source, rp.delta, float(dt), tuple(pivots), mc, notes,
                        time.perf_counter() - t_start, describe(ctrl))  # fmt: skip


# ---------------------------------------------------------------------------------------------
# pieces


def _servo_dt(robot, ctrl, rp, dt, noise) -> float:
    """The time step to run (s): ``dt`` checked, divided under a servo whose fastest mode (its
    gains up to 1 + 3 sigma of a drawn gain error) it would step unstably
    (:func:`jaxpivot.sim._replay_control.servo_step`)."""
    from jaxpivot.sim._replay_control import servo_step
    from jaxpivot.sim.mujoco_model import _check_dt

    gain = 1.0 + 3.0 * float(getattr(noise, "tracking_gain", 0.0) or 0.0)
    return servo_step(robot, ctrl, [p.trajectory for p in rp.pivots], _check_dt(dt), gain)


MAX_SWING_S = 600.0  # s of simulated swing after the reference is at rest, at most


def _run_settings(n, seed, lead, t_swing_max, release_sigma) -> tuple[int, float, float]:
    """(n, lead, t_swing_max) checked before any replay runs: n an integer in [0, MAX_DRAWS]
    (0: the nominal replay only), seed an integer >= 0, lead (s) finite >= 0, t_swing_max (s)
    in (0, MAX_SWING_S], release_sigma (s) finite >= 0 or None; InvalidInputError if not."""
    n = _checks.integer("n (number of samples)", n, 0, _checks.MAX_DRAWS)
    _checks.seed("seed", seed)
    if release_sigma is not None:
        _positive(release_sigma, "release_sigma")
    t = _checks.positive("t_swing_max", t_swing_max, f"in (0, {MAX_SWING_S:g}] s")
    if t > MAX_SWING_S:
        raise InvalidInputError(f"t_swing_max must be in (0, {MAX_SWING_S:g}] s, got "
                                f"{t_swing_max!r}")  # fmt: skip
    return n, _positive(lead, "lead"), t


def _noise(noise, n):
    if noise is None:
        return NoiseModel.paper()
    if not isinstance(noise, NoiseModel):
        raise InvalidInputError(f"noise must be a NoiseModel, got {type(noise).__name__}")
    if n == 0 and not noise.is_zero:
        raise InvalidInputError("noise given but n = 0: give the number of Monte Carlo "
                                "samples n >= 1")  # fmt: skip
    return noise


def _positive(value, name: str) -> float:
    return _checks.positive(name, value, "finite and >= 0", zero=True)


def _pivot_replay(pin: PivotInput, run: step_engine.Run, robot, wall: float) -> PivotReplay:
    return PivotReplay(
        index=pin.index, segment=pin.segment, stop_model=pin.stop_model, theta0=pin.theta0,
        theta_d=pin.theta_d, theta_f_predicted=pin.theta_f, theta_f=run.theta_f,
        error=run.theta_f - pin.theta_d, prediction_error=run.theta_f - pin.theta_f,
        settled=run.settled, t_rest=run.t_rest, torque_ratio=run.torque_ratio,
        reference_torque_ratio=run.reference_ratio, saturated=run.saturated,
        tracking_error=run.tracking, slip=run.slip, d=pin.d, d_hold=pin.d_hold,
        t_release=pin.t_release, brake=pin.brake, braking=pin.braking, t=run.t, theta=run.theta,
        predicted_t=pin.predicted_t, predicted_theta=pin.predicted_theta,
        joint_names=tuple(robot.joint_names), wall_time=wall, steps=run.steps,
        **speed_traces(pin, run, robot),
    )  # fmt: skip


def _fixed_notes(params) -> tuple[str, ...]:
    notes = ["the fingers' motion is not modelled: the grip switches to d at the release",
             "contacts are off in MuJoCo (the planner checks collisions)"]
    if float(params.transmission) != 1.0:
        notes.append(f"the object's transmission factor {float(params.transmission):g} is not "
                     f"used: MuJoCo's own dynamics decide the object's velocity")  # fmt: skip
    return tuple(notes)
