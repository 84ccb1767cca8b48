"""The corrective re-pivot as a real motion, under the braking stop model (issue 28, part 4).

After a pivot the arm rests at the stop pose ``q_stop`` with the fingers at the pivot's d; the
camera reads the object at ``theta`` (rad, in the gripper). A re-pivot from there is planned
with the first shot's machinery (:func:`jaxpivot.task.braking.pivot_with_braking`):

1. **Grip.** The fingers close to the carrying grip d_hold (a ``"grip"`` event, ``finger_delay``
   s before the back-off starts).
2. **Back-off.** A straight line of ``length`` m from the stop pose at constant orientation
   (:func:`jaxpivot.path.cartesian.plan_cartesian_line`, collision-checked with the object at
   ``theta``), timed rest to rest by the timing law within the velocity, acceleration and torque
   limits; the grip must hold the object all along it (:func:`jaxpivot.pivot.stop.hold_margin`).
3. **Return.** The same line back to ``q_stop``, timed rest to rest; the fingers open during its
   braking: the release (d, t_release) that the stop model lands on theta_d, chosen robustly
   under the noise model (forcing table, release window, hold check, swing collision check:
   all of ``pivot_with_braking``). Its motion runs along +-r_perp(theta) (the sign that turns the
   object toward theta_d), or rotated in the rotation plane by up to 55 deg when blocked.

Every (length, rotation) candidate that plans is scored by the release's estimated success
probability; the likeliest wins. The re-pivot ends at ``q_stop`` again, so a further one starts
from the same pose whatever angle the object reached (past gravity's balance point included).

A re-pivot is planned with the options its plan was made with (``plan.settings["options"]``:
timing law, release family, finger distances, noise model, budgets), the defaults for a plan
that recorded none; it aims at theta_d and runs up by its own back-off
(:func:`repivot_options`).

Angles in rad, lengths in m, times in s; world = robot base frame.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxpivot.errors import InvalidInputError, JaxPivotError, TaskInfeasibleError
from jaxpivot.task._context import CandidateFailed, PlanningContext, StopModel
from jaxpivot.task.options import PlanOptions
from jaxpivot.task.records import Plan
from jaxpivot.task.repivot_record import Repivot
from jaxpivot.task.repivot_turn import MAX_TURNS, back_and_return, stop_pose_turns, timed_gripped

__all__ = ["LENGTHS", "ROTATIONS_DEG", "Repivot", "extend_plan", "plan_repivot",
           "repivot_context", "repivot_options"]

LENGTHS = (0.08, 0.15)  # back-off lengths tried, m (0.04 lands worse, 0.3 no better: exp2)
# tried where none of LENGTHS lands: a longer run-up for a larger miss (exp1 at the turned pose
# from -24 deg: 0.08 and 0.15 m land nothing, 0.25 m 41 %, 0.35 m 39 %)
LONGER = (0.25,)
ROTATIONS_DEG = (0.0, 25.0, -25.0, 55.0, -55.0)  # in-plane turns of the line when blocked
REPIVOT_SHARES = (1.0,)  # a re-pivot's timing family: the time optimum (repivot_options)


def repivot_options(plan: Plan, *, noise=None) -> PlanOptions:
    """The options re-pivots of ``plan`` are planned with: the plan's own
    (``plan.settings["options"]``, read by :meth:`PlanOptions.from_settings`): its timing law
    (grid, torque reserve or limits, gripper speed limit, ``time_path`` extras), its release
    (finger-distance choice, ``d_set``, ``d_range``, speed and brake shares, noise model,
    solver budgets, ``max_loose``, the solver's extras), its accepted directions.

    A plan without recorded options (a plan.json written before they were) gets the defaults
    (``PlanOptions()``) with the choices its settings do name (the finger distances, the
    strategy's choices).

    Where a re-pivot differs on purpose:

    * it aims at theta_d itself: ``short_weight`` 0 and no ``undershoot`` (exp2, 6 deg -> 0:
      P(hit) 0.67 against 0.52 with a first shot's short_weight 0.9);
    * no run-up (``run_up`` empty): its back-off (``LENGTHS``) is its run-up already;
    * the time optimum alone (``speed_shares`` (1.0,)): the cruises capped below the peak
      speed cost a re-pivot twice the planning and gave 0.2 points on exp2's full strategy
      (97.8 % against 98.0 %; exp1 and exp3 the same, benchmarks/RESULTS.md);
    * the braking stop model, whatever the plan's (a re-pivot is a braking motion);
    * ``noise``, where given (a NoiseModel), replaces the plan's noise model (None: the
      plan's; the paper's where the plan names none).
    """
    opts = PlanOptions.from_settings(plan.settings or {})
    action = opts.action.replace(short_weight=0.0, undershoot=0.0, run_up=(),
                                 speed_shares=REPIVOT_SHARES,
                                 noise=opts.action.noise if noise is None else noise)  # fmt: skip
    return dataclasses.replace(opts, action=action, stop_model=StopModel.BRAKING)


def repivot_context(plan: Plan, scene=None, *, noise=None, seed: int | None = None,
                    params=None, robot=None) -> PlanningContext:  # fmt: skip
    """The planning context of re-pivots of ``plan``, under :func:`repivot_options` (the
    plan's own options, or the defaults for a plan that recorded none; see there for where a
    re-pivot differs): its scene (``scene``, else ``plan.scene_data``, else the scene named
    ``plan.scene``; the plan's ``d_set`` and ``omega_max`` in it), its object (``params``,
    else ``plan.params``), releases chosen robustly under ``noise`` (default the plan's noise
    model, else the paper's). ``seed``: the Monte-Carlo seed (None: the scene's); ``robot``:
    a loaded robot (None: the scene's robot file, loaded once and cached)."""
    from jaxpivot.task.algorithm1 import context_from_options

    if scene is None:
        scene = plan.scene_data if plan.scene_data is not None else plan.scene
    params = plan.params if params is None else params
    return context_from_options(scene, repivot_options(plan, noise=noise), robot=robot,
                                params=params, seed=seed)  # fmt: skip


def _line_direction(ctx: PlanningContext, q_stop, theta: float, rotation: float) -> np.ndarray:
    """Unit return-motion direction (world (3,)): +-r_perp(theta) turned by ``rotation`` rad in
    the rotation plane, the sign that turns the object toward theta_d."""
    R = ctx.robot.plane_frame(q_stop)[:3, :3]
    a = theta + math.pi / 2 + (0.0 if ctx.scene.theta_d >= theta else math.pi) + rotation
    return R @ np.array([math.cos(a), math.sin(a), 0.0])


def _back_off(ctx: PlanningContext, q_stop, theta: float, u, length: float):
    """The back-off path (N, n) from q_stop and its rest-to-rest trajectory; raises
    CandidateFailed (path, timing or the grip slipping at d_hold)."""
    from jaxpivot.path.cartesian import plan_cartesian_line

    rb = ctx.robot
    p_stop = rb.gripper_pose(q_stop)[:3, 3]
    try:
        res = plan_cartesian_line(rb, ctx.checker, q_stop, p_stop - length * u,
                                  object_angle=theta)  # fmt: skip
    except JaxPivotError as e:
        raise CandidateFailed(f"back-off line: {type(e).__name__}: {e}") from None
    path = np.asarray(res.q, float)
    return path, timed_gripped(ctx, path, theta, "back-off")


def _candidate(ctx: PlanningContext, q_stop, theta: float, length: float,
               rotation: float) -> Repivot:  # fmt: skip
    u = _line_direction(ctx, q_stop, theta, rotation)
    path, traj = _back_off(ctx, q_stop, theta, u, length)
    return back_and_return(ctx, q_stop, theta, path, traj, length=length, rotation=rotation)


def plan_repivot(ctx: PlanningContext, q_stop, theta: float, *, lengths=LENGTHS,
                 rotations_deg=ROTATIONS_DEG, turns=(), longer=LONGER,
                 flick_angles=None) -> Repivot:  # fmt: skip
    """The likeliest re-pivot from the object at ``theta`` (rad) with the arm at rest at
    ``q_stop`` ((n,), rad) to ``ctx.scene.theta_d``; see the module docstring.

    Each length is tried with its first rotation that plans (the unrotated line first; a
    turned line only where the previous one was blocked, not where its release cannot land);
    the ``longer`` lengths (m) where none of them plans. Then the pivot poses ``turns``
    (:class:`~jaxpivot.task.pivot_pose.PivotTurn`, in order, at most
    ``repivot_turn.MAX_TURNS`` of them; :func:`jaxpivot.task.repivot_turn.stop_pose_turns`):
    the same re-pivot at the turned pose, between a turn and a turn back
    (:mod:`jaxpivot.task.repivot_turn`). And the flicks at the stop pose
    (:mod:`jaxpivot.task.flick`: one joint swung back by each of ``flick_angles`` rad and
    forth; None: ``ctx.flick_angles``, the plan's ``ActionOptions.flick_angles``; empty:
    none). The likeliest of all wins. Raises TaskInfeasibleError (every candidate's reason
    listed) when none plans.
    """
    if not math.isfinite(float(theta)):
        raise InvalidInputError(f"a re-pivot needs a finite object angle (rad), got {theta!r}")
    if ctx.robot.d_hold is None:
        raise InvalidInputError(f"robot {ctx.robot.name!r} has no carrying grip "
                                "(gripper.d_hold): a braking re-pivot needs one")  # fmt: skip
    q_stop = np.asarray(q_stop, float)
    found, tried = [], []
    _lines(ctx, q_stop, float(theta), lengths, rotations_deg, found, tried)
    if not found:  # a larger miss: a longer run-up, where none of ``lengths`` landed
        _lines(ctx, q_stop, float(theta), longer, rotations_deg, found, tried)
    if turns:
        for turn in list(turns)[:MAX_TURNS]:
            try:
                found.append(_turned(ctx, q_stop, float(theta), turn, lengths, rotations_deg,
                                     longer))  # fmt: skip
            except (CandidateFailed, TaskInfeasibleError) as e:
                tried.append(f"turned {math.degrees(turn.angle):.1f} deg ({turn.label}): {e}")
    _flicks(ctx, q_stop, float(theta), flick_angles, found, tried)
    if not found:
        raise TaskInfeasibleError(f"no re-pivot from {math.degrees(theta):.2f} deg: "
                                  + "; ".join(tried))  # fmt: skip
    best = max(found, key=_likelihood)
    return dataclasses.replace(best, tried=tuple(tried))


def _lines(ctx, q_stop, theta: float, lengths, rotations_deg, found: list, tried: list):
    """Each length's line re-pivot with its first rotation that plans, into ``found``; the
    failures' reasons into ``tried``."""
    for length in lengths:
        for rot_deg in rotations_deg:
            try:
                found.append(_candidate(ctx, q_stop, theta, float(length),
                                        math.radians(rot_deg)))  # fmt: skip
                break
            except CandidateFailed as e:
                tried.append(f"{length:.3g} m at {rot_deg:+.0f} deg: {e}")
                if str(e).startswith("no release"):
                    break  # the line was free but cannot land it: a turned one transmits less


def _flicks(ctx, q_stop, theta: float, angles, found: list, tried: list) -> None:
    """The likeliest single-joint flick at the stop pose into ``found`` (none where ``angles``
    is empty); its candidates' failures into ``tried``. (Two joints' flicks as well doubled the
    full strategy's planning: exp1 97.4 %, exp2 97.2 %, exp3 98.2 %, against 97.8, 97.2 and
    97.0 % with single joints, n = 1000, seed 321.)"""
    from jaxpivot.task.flick import plan_flick

    angles = ctx.flick_angles if angles is None else tuple(angles)
    if not angles:
        return
    try:
        best = plan_flick(ctx, q_stop, theta, angles=angles, pairs=False, solve=1)
    except TaskInfeasibleError as e:
        tried.append(str(e))
        return
    found.append(dataclasses.replace(best, tried=()))
    tried.extend(best.tried)


def _likelihood(rp: Repivot) -> float:
    return float(np.nan_to_num(rp.success_probability, nan=-1.0))


def _turned(ctx: PlanningContext, q_stop, theta: float, turn, lengths, rotations_deg,
            longer) -> Repivot:  # fmt: skip
    """The re-pivot at the pose ``turn`` asks for (:mod:`jaxpivot.task.repivot_turn`);
    raises CandidateFailed or TaskInfeasibleError."""
    from jaxpivot.task import repivot_turn as rt

    motion = rt.turn_motion(ctx, q_stop, theta, turn)
    inner = plan_repivot(ctx, motion.q_turned, theta, lengths=lengths,
                         rotations_deg=rotations_deg, longer=longer, flick_angles=())  # fmt: skip
    segs, piv = rt.turned_segments(ctx, motion, inner.segments, inner.pivot, theta)
    return dataclasses.replace(inner, segments=segs, pivot=piv,
                               turn=(motion.label, motion.angle))  # fmt: skip


def extend_plan(plan: Plan, theta: float, *, ctx: PlanningContext | None = None,
                repivot: Repivot | None = None) -> Plan:
    """``plan`` with a re-pivot from the object at ``theta`` (rad, the camera's reading after
    the plan's last pivot) appended: its back-off and return segments (with their grip and
    release events) and its pivot event, on the plan's clock after the last swing settles.

    ``ctx``: the re-pivots' context (default :func:`repivot_context` of ``plan``);
    ``repivot``: one already planned from ``theta`` (default: planned here, turned poses
    included, :func:`plan_repivot`).
    """
    if not plan.pivots or plan.pivots[-1].stop is None:
        raise InvalidInputError(f"plan for {plan.scene!r} has no braking pivot to re-pivot "
                                "after (plan it with stop_model='braking')")  # fmt: skip
    last = plan.pivots[-1]
    if repivot is None:
        # after a re-pivot the arm is back at its start, the first pivot's stop pose (a turned
        # re-pivot's own stop lies at the turned pose)
        ctx = ctx or repivot_context(plan)
        q = _arm_rest(plan)
        repivot = plan_repivot(ctx, q, theta, turns=stop_pose_turns(ctx, q))
    t0 = max(plan.duration, float(last.t_stop))
    segs, piv = repivot.shifted(t0, len(plan.segments))
    settings = {**(plan.settings or {}), "repivots": int((plan.settings or {})
                                                         .get("repivots", 0)) + 1}  # fmt: skip
    return dataclasses.replace(plan, segments=(*plan.segments, *segs),
                               pivots=(*plan.pivots, piv), settings=settings)  # fmt: skip


def _arm_rest(plan: Plan) -> np.ndarray:
    """The stop pose a re-pivot of ``plan`` starts from: the last pivot's, or after re-pivots
    (``settings["repivots"]``) the end of the last one's last segment (its start pose)."""
    if int((plan.settings or {}).get("repivots", 0)) > 0:
        return np.asarray(plan.segments[-1].path[-1], float)
    return np.asarray(plan.pivots[-1].q_stop, float)
