"""A flick: the pivot driven by one joint's swing at a rest pose, back and forth.

At a rest pose ``q`` (a path's stop pose, or the stop pose after a pivot) with the object
gripped at theta (rad, in the gripper), a flick moves one joint by ``angle`` rad (the
*back-off*, gripped at d_hold) and back to ``q`` (the *return*); the fingers open during the
return's braking, at the release (d, t_release) that the braking stop model lands on
theta_d, chosen robustly under the noise model (:func:`jaxpivot.task.braking.pivot_with_braking`:
forcing table, release window, hold and swing checks, the direction check of Algorithm 1).

Why a joint. A line's braking drives the object by m r a_P: about 0.012 N m at Baxter's
6 m/s^2 on exp1, so only a loose grip lets it slide, and the paper's ±0.5 mm finger error is
then a large share of the Coulomb torque. A wrist joint whose axis lies near the rotation
plane's normal brakes the gripper's own rotation at up to 110-125 rad/s^2: the object is
driven by J Omega'_z as well (J = I + m r^2, :mod:`jaxpivot.pivot.forcing`), about 0.03 N m,
and a tighter grip, less sensitive to the finger error, lands it (exp1 from 6 deg: the line's
release 0.49, a flick of right_w0 by 0.5 rad 0.89, under ``NoiseModel.paper()``).

The joints tried are the robot's ``FLICK_JOINTS`` best by |axis . z_plane| times the joint's
acceleration limit; each with the angles ``FLICK_ANGLES`` in both directions (the direction
check keeps the one that turns the object toward theta_d). The back-off only has to get
there: where its time optimum would slip the grip, it runs slower (``SLOWER``). The likeliest
candidate wins. Angles in rad, times in s; world = robot base frame.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxpivot.errors import TaskInfeasibleError
from jaxpivot.task._context import CandidateFailed, PlanningContext
from jaxpivot.task.records import Segment

__all__ = ["FLICK_ANGLES", "FLICK_JOINTS", "FLICK_RESERVE", "MARGINS", "RATIOS", "REFINE",
           "SLOWER", "first_shot_flick", "flick_joints", "flick_path", "plan_flick",
           "plane_rates"]

FLICK_ANGLES = (0.5,)  # rad of the back-off (exp1 from 6 deg, right_w0: 0.4 0.875, 0.5-1.2 0.895)
FLICK_JOINTS = 3  # joints tried per flick
RATIOS = (0.15, 0.3)  # a second joint's share of the likeliest single flick (its sign: below)
REFINE = 2  # the likeliest screened candidates solved in full, in turn, till one plans
MARGINS = (0.1, 0.05)  # how far short of the estimate to beat the pairs, the family's stop
# the share of the effort limits a flick is timed within (the plan's other motions: 0.95): a
# flick brakes at its wrist's torque limit, and the paper's speed error (5 %) 3 sigma fast asks
# 1.15^2 = 1.32 times its inertial torques (timed at 0.95, 5 % of exp1's MuJoCo replays exceeded
# a limit; the line plans' largest demand is 0.37-0.75)
FLICK_RESERVE = 0.75
SLOWER = (0.5, 0.3, 0.2)  # speed factors of a back-off whose time optimum slips the grip
_ROWS = 41  # rows of a flick's joint path
_MIN_AXIS = 0.3  # |axis . z_plane| below this: the joint hardly turns the rotation plane


def plane_rates(robot, q) -> np.ndarray:
    """Each joint's turn of the rotation plane about its normal at ``q`` ((n,) rad): the plane
    normal's component of the joint's axis (world), (n,), signed."""
    q = robot.check_q(q)
    axes = robot.jacobian(q, point=robot.pivot_point)[3:]  # (3, n): joint axes, world
    return robot.plane_frame(q)[:3, 2] @ axes


def flick_joints(robot, q, count: int = FLICK_JOINTS) -> list[int]:
    """The ``count`` joints (indices) that turn the rotation plane fastest at ``q`` ((n,)
    rad): ranked by |axis . z_plane| x acceleration limit, those with |axis . z_plane| of at
    least 0.3 only."""
    share = np.abs(plane_rates(robot, q))
    score = share * np.asarray(robot.acceleration_limits, float)
    order = [int(j) for j in np.argsort(-score, kind="stable") if share[j] >= _MIN_AXIS]
    return order[:count]


def flick_path(robot, q, joint: int, angle: float, rows: int = _ROWS, *,
               second: int | None = None, ratio: float = 0.0) -> np.ndarray:  # fmt: skip
    """The back-off's joint path ((rows, n) rad), a straight line in joint space: joint
    ``joint`` from q[joint] to q[joint] + angle and, with ``second``, that joint by
    ``ratio * angle`` with it; every other joint at ``q``. Raises CandidateFailed outside the
    limits."""
    q = robot.check_q(q)
    step = np.zeros(q.shape)
    step[joint] = float(angle)
    if second is not None:
        step[second] += float(ratio) * float(angle)
    path = q[None] + np.linspace(0.0, 1.0, rows)[:, None] * step[None]
    if not robot.in_limits(path[-1]):
        raise CandidateFailed("leaves the joint limits")
    return path


def _candidate(ctx: PlanningContext, q_stop, theta: float, joint: int, angle: float,
               second: int | None = None, ratio: float = 0.0):  # fmt: skip
    """The flick of ``joint`` by ``angle`` rad (``second`` by ``ratio`` times as much with it)
    as a :class:`jaxpivot.task.repivot_record.Repivot` (length 0, rotation 0, ``flick``
    set); raises CandidateFailed."""
    from jaxpivot.path.check import verify_path
    from jaxpivot.task.repivot_turn import back_and_return, timed_gripped

    rb = ctx.robot
    path = flick_path(rb, q_stop, joint, angle, second=second, ratio=ratio)
    bad = verify_path(rb, ctx.checker, path, object_angle=theta, max_step=1.0, stride=8)
    if bad is not None:
        raise CandidateFailed(f"collides {bad / (len(path) - 1):.2f} of its way")
    traj = timed_gripped(ctx, path, theta, "back-off", slower=SLOWER, stage="flick back-off")
    return back_and_return(ctx, q_stop, theta, path, traj,
                           flick=(_label(rb, joint, angle, second, ratio), float(angle)))


def _label(robot, joint: int, angle: float, second: int | None, ratio: float) -> str:
    """``right_w0`` or ``right_w0 + -0.2 right_w1`` (the second joint's share of the angle)."""
    name = robot.joint_names[joint]
    return name if second is None or ratio == 0.0 else \
        f"{name} {ratio:+.2g}x {robot.joint_names[second]}"  # fmt: skip


def plan_flick(ctx: PlanningContext, q_stop, theta: float, *, angles=FLICK_ANGLES,
               joints: int = FLICK_JOINTS, to_beat: float = -1.0,
               pairs: bool = True, solve: int = REFINE):  # fmt: skip
    """The likeliest flick from the object at ``theta`` (rad) with the arm at rest at
    ``q_stop`` ((n,) rad) to ``ctx.scene.theta_d`` (see the module docstring), as a
    :class:`jaxpivot.task.repivot.Repivot` whose ``tried`` lists the failed candidates.

    The candidates are screened cheaply: on the time optimum alone, their releases with the
    family screen's budgets (:data:`jaxpivot.task.family_release.SCREEN`). The likeliest is
    then solved in full, on ``ctx``'s whole timing family (``ctx.speed_shares``,
    ``brake_shares``) where its screened estimate comes within ``MARGINS[1]`` of
    ``to_beat``, else on the time optimum; the next ones (up to ``solve`` in all) where one
    failed, or where the likeliest may beat ``to_beat`` and they screened within
    ``MARGINS[1]`` of it (the screen's 64 draws do not rank close candidates); the likeliest
    of those solved wins. ``to_beat``: the success estimate the caller already has (a path's
    own release): where the likeliest single joint falls more than ``MARGINS[0]`` short of it
    the second joints' shares are not tried, and where the likeliest screened one does, that
    one is returned as screened (``screened`` set: it cannot win). ``pairs`` False: single
    joints only (a re-pivot's, with ``solve`` 1: :func:`jaxpivot.task.repivot.plan_repivot`).

    Raises:
        TaskInfeasibleError: no candidate plans (every reason listed).
    """
    from jaxpivot.task.family_release import screen_options

    tried: list[str] = []
    ctx = _reserved(ctx)
    fast = dataclasses.replace(ctx, speed_shares=(1.0,), brake_shares=(1.0,), run_ups=())
    cheap = dataclasses.replace(fast, action_options=screen_options(ctx))
    found = _screen(cheap, q_stop, float(theta), flick_joints(ctx.robot, q_stop, joints),
                    angles, tried, to_beat - MARGINS[0] if pairs else math.inf)  # fmt: skip
    found.sort(key=lambda f: -_estimate(f[1]))
    if found and _estimate(found[0][1]) < to_beat - MARGINS[0]:  # it cannot win: as screened
        return dataclasses.replace(found[0][1], tried=tuple(tried), screened=True)
    solved, top = [], _estimate(found[0][1]) if found else -1.0
    for args, rp in found[:max(1, int(solve))]:
        if solved and not (top >= to_beat - MARGINS[1] and _estimate(rp) >= top - MARGINS[1]):
            break  # the next only where the likeliest may win and the next is as likely
        full = ctx if _estimate(rp) >= to_beat - MARGINS[1] else fast
        try:
            solved.append(_candidate(full, q_stop, float(theta), *args))
        except CandidateFailed as e:
            tried.append(f"flick {rp.flick[0]} {rp.flick[1]:+.2f} rad (solved in full): {e}")
    if not solved:
        raise TaskInfeasibleError(f"no flick from {math.degrees(theta):.2f} deg: "
                                  + "; ".join(tried))  # fmt: skip
    return dataclasses.replace(max(solved, key=_estimate), tried=tuple(tried))


def _reserved(ctx: PlanningContext) -> PlanningContext:
    """``ctx`` with its timing's torque limits at ``FLICK_RESERVE`` of the effort limits
    (unchanged where the timing has none)."""
    limits = ctx.timing_options.get("torque_limits")
    if limits is None:
        return ctx
    reserve = FLICK_RESERVE * np.asarray(ctx.robot.effort_limits, float)
    timing = {**ctx.timing_options, "torque_limits": np.minimum(np.asarray(limits), reserve)}
    return dataclasses.replace(ctx, timing_options=timing)


def _screen(ctx, q_stop, theta: float, ranked, angles, tried: list,
            pairs_from: float = -1.0) -> list:  # fmt: skip
    """[(candidate arguments, Repivot)] of every flick that plans: each ranked joint by each
    angle both ways, then (where the likeliest of those reaches ``pairs_from``) that joint
    with each other one's ``RATIOS``, signed so that the second joint turns the rotation
    plane the same way (:func:`plane_rates`; exp1's other signs screened 0.08-0.1 lower)."""
    found = []

    def attempt(j, angle, second=None, ratio=0.0) -> None:
        try:
            found.append(((j, angle, second, ratio),
                          _candidate(ctx, q_stop, theta, j, angle, second, ratio)))  # fmt: skip
        except CandidateFailed as e:
            tried.append(f"flick {_label(ctx.robot, j, angle, second, ratio)} {angle:+.2f} "
                         f"rad: {e}")  # fmt: skip

    for j in ranked:
        for a in angles:
            for angle in (a, -a):
                attempt(j, angle)
    if found and max(_estimate(f[1]) for f in found) >= pairs_from:
        (j, angle, _, _), _ = max(found, key=lambda f: _estimate(f[1]))
        rates = plane_rates(ctx.robot, q_stop)
        for k in (k for k in ranked if k != j):
            sign = 1.0 if rates[j] * rates[k] > 0 else -1.0  # k's turn adds to j's
            for ratio in RATIOS:
                attempt(j, angle, k, sign * ratio)
    return found


def _estimate(rp) -> float:
    return float(np.nan_to_num(rp.success_probability, nan=-1.0))


def first_shot_flick(ctx: PlanningContext, outcome):
    """``outcome`` (a strategy's :class:`jaxpivot.task.strategies.Outcome`) with its pivot
    made by a flick at its stop pose where that is likelier to land: the pivot segment then
    carries the object to the stop pose (gripped at d_hold, timed rest to rest,
    :func:`jaxpivot.task.repivot_turn.timed_gripped`, slowed by ``SLOWER`` where needed) and
    the flick's back-off and return follow it; the segments after the pivot (a split's
    P_i -> P_f) start when the flick's swing has settled, re-checked at its rest angle. Only
    a braking plan with a single pivot, with ``ctx.flick_angles`` set
    (``ActionOptions.flick_angles``); ``outcome`` as given otherwise, or
    where no flick plans or none beats the path's own release. Each try is recorded in
    ``ctx.attempts`` (strategy ``"flick"``: used, not_better or failed, with the reason)."""
    from jaxpivot.task._context import StopModel
    from jaxpivot.task.records import StrategyAttempt
    from jaxpivot.task.repivot_turn import timed_gripped

    if (outcome is None or not ctx.flick_angles or ctx.stop_model is not StopModel.BRAKING
            or ctx.robot.d_hold is None or len(outcome.pivots) != 1):
        return outcome  # fmt: skip
    piv = outcome.pivots[0]
    k = piv.segment
    seg = outcome.segments[k]
    mid = k < len(outcome.segments) - 1  # a split's P_i: segments follow the pivot
    base = f"{outcome.strategy} stop pose" + (f" (segment {k})" if mid else "")
    p_path = float(np.nan_to_num(piv.action.success_probability, nan=-1.0))
    try:
        carry_traj = timed_gripped(ctx, seg.path, float(seg.object_angle), "carry",
                                   slower=SLOWER, stage="flick carry")  # fmt: skip
        flick = plan_flick(ctx, piv.q_stop, float(seg.object_angle), angles=ctx.flick_angles,
                           to_beat=p_path)  # fmt: skip
        carry = Segment(carry_traj, seg.object_angle, seg.path, False, seg.t_start)
        delay = float(ctx.robot.finger_delay)  # the flick's clock starts at its grip, delay early
        segs, pivot = flick.shifted(seg.t_start + carry.duration - delay, k + 1)
        after = _after(ctx, outcome.segments[k + 1:], piv, pivot)
    except (CandidateFailed, TaskInfeasibleError) as e:
        ctx.attempts.append(StrategyAttempt("flick", base, ctx.seed, "failed", str(e)[:400]))
        return outcome
    p_flick = float(np.nan_to_num(flick.success_probability, nan=-1.0))
    joint, angle = flick.flick
    what = (f"{joint} {angle:+.2f} rad: {p_flick:.3f}{' (screened)' if flick.screened else ''}"
            f" against the path's release {p_path:.3f}")
    if not p_flick > p_path:
        ctx.attempts.append(StrategyAttempt("flick", base, ctx.seed, "not_better", what))
        return outcome
    ctx.attempts.append(StrategyAttempt("flick", base, ctx.seed, "used", what))
    back = dataclasses.replace(segs[0], gripper_events=())  # carried at d_hold already
    return outcome._replace(segments=[*outcome.segments[:k], carry, back, *segs[1:], *after],
                            pivots=[pivot])  # fmt: skip


def _settled(pivot) -> float:
    """When the arm rests and the object has settled after ``pivot``, s on the plan clock."""
    return pivot.t_stop if pivot.t_rest is None else max(pivot.t_rest, pivot.t_stop)


def _after(ctx: PlanningContext, later, old, new) -> list:
    """The segments ``later`` that followed the pivot ``old``, after the pivot ``new``: moved
    on the clock by the change in when the swing settles, carrying the object at
    ``new.theta_f``, each re-checked for collisions at that angle; raises CandidateFailed."""
    from jaxpivot.path.check import verify_path

    shift = _settled(new) - _settled(old)
    out = []
    for s in later:
        angle = float(new.theta_f)
        bad = verify_path(ctx.robot, ctx.checker, s.path, object_angle=angle, max_step=1.0,
                          stride=8)  # fmt: skip
        if bad is not None:
            raise CandidateFailed(f"the motion after the pivot collides at the flick's "
                                  f"{math.degrees(angle):.2f} deg, {bad / (len(s.path) - 1):.2f} "
                                  f"of its way")  # fmt: skip
        out.append(dataclasses.replace(s, t_start=s.t_start + shift, object_angle=angle))
    return out
