"""The turn of a re-pivot: where the stop pose's gravity cannot swing the object to theta_d.

At a stop pose the object lies at theta (rad, in the gripper). A re-pivot there
(:mod:`jaxpivot.task.repivot`) backs off along a line and brakes on the way back with the
fingers opening; the object swings on the gripper's braking and on gravity in the rotation
plane. Where theta_d lies *above* theta against gravity (exp1: the object held level, an
overshoot hangs below it), no braking the arm can deliver lifts it: the inertial torque
m r a_P is about 0.012 N m at Baxter's 6 m/s^2, gravity's 0.020 N m.

Then the re-pivot may run at a *turned* pose: the gripper turned about the pivot point
(:func:`jaxpivot.task.pivot_pose.pivot_turns`: the turns that bring the object's theta_d axis
straight down, yawed about the vertical or tilted) so that gravity pulls the object toward
theta_d from either side, the line re-pivot there, and the turn back:

1. **Turn.** Grip (d_hold), then the turn about the pivot point, which stays where it is
   (the gripper's pose rotated by a growing share of the turn, tracked by differential IK,
   :func:`jaxpivot.path.cartesian.follow_poses`), checked for limits and collisions with the
   object at theta and timed rest to rest; the grip must hold the object all along it
   (:func:`jaxpivot.pivot.stop.hold_margin`).
2. **Re-pivot** at the turned pose (back-off, return, release during its braking), which lands
   the object on theta_d in the gripper.
3. **Turn back.** Grip again once the swing has settled, and the same path back to the stop
   pose with the object at theta_d, checked and timed the same way.

The object's angle in the gripper is what the task asks for; back at the stop pose it is the
same as at the turned pose. Angles in rad, times in s, lengths in m; world = robot base frame.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from jaxpivot.errors import JaxPivotError
from jaxpivot.task._context import CandidateFailed, PlanningContext, timed_path
from jaxpivot.task.records import GripperEvent, Segment

__all__ = ["MAX_TURNS", "TurnedMotion", "back_and_return", "stop_pose_turns", "timed_gripped",
           "turn_motion",
           "turned_segments"]

MAX_TURNS = 8  # turned poses tried per re-pivot at most (IK failures included)
_CARRY_DT = 5e-3  # s between the samples of the grip check along a gripped motion


@dataclasses.dataclass(frozen=True, eq=False)
class TurnedMotion:
    """The turn's two motions around a re-pivot at a turned pose.

    Attributes:
        q_turned: the turned pose's joints, (n,) rad.
        turn_in, turn_out: rest-to-rest trajectories, stop pose -> turned pose and back.
        path_in, path_out: their joint paths, (N, n) rad.
        label: the turn's name (:class:`~jaxpivot.task.pivot_pose.PivotTurn` ``label``).
        angle: the turn's angle, rad.
    """

    q_turned: np.ndarray
    turn_in: object
    turn_out: object
    path_in: np.ndarray
    path_out: np.ndarray
    label: str
    angle: float


def stop_pose_turns(ctx: PlanningContext, q_stop) -> list:
    """The candidate turns at the stop pose ``q_stop`` ((n,) rad): every
    :func:`~jaxpivot.task.pivot_pose.pivot_turns` turn (any angle up to pi) that brings the
    object at theta_d toward hanging; [] where it hangs there already."""
    from jaxpivot.task.pivot_pose import pivot_turns

    rb = ctx.robot
    return pivot_turns(rb.plane_frame(q_stop)[:3, :3], float(ctx.scene.theta_d),
                       np.asarray(rb.gravity, float), math.pi)  # fmt: skip


class _Share(NamedTuple):
    rotation: np.ndarray  # (3, 3): a share of a turn (what ``turned_pose`` reads)


LEVER = 0.2  # m: a turn's angle times this is its size against ``follow_poses``' step


def _turn_rows(ctx: PlanningContext, q_stop, theta: float, turn) -> np.ndarray:
    """The joint rows (N, n) of the turn about the pivot point from ``q_stop`` with the
    object at ``theta`` (rad); raises CandidateFailed (IK, limits, collisions)."""
    from jaxpivot.path.cartesian import follow_poses
    from jaxpivot.path.check import TimedChecker
    from jaxpivot.task.pivot_pose import axis_rotation, turned_pose

    rb, q_stop = ctx.robot, np.asarray(q_stop, float)
    check = TimedChecker(rb, ctx.checker, float(theta))
    axis, angle = np.asarray(turn.axis, float), float(turn.angle)

    def pose_at(s):
        return turned_pose(rb, q_stop, _Share(axis_rotation(axis, s * angle)))

    try:
        rows = follow_poses(rb, check, q_stop, pose_at, angle * LEVER, what="the turn")
    except JaxPivotError as e:
        raise CandidateFailed(str(e)) from None
    return np.array(rows)


def timed_gripped(ctx: PlanningContext, path, theta: float, what: str, *, slower=(),
                  stage: str | None = None):  # fmt: skip
    """``path`` ((N, n) rad) timed rest to rest, the object gripped at d_hold at ``theta``
    (rad) all along it (a re-pivot's back-off and turns, a flick's back-off and carry; ``what``
    names it in the reasons, ``stage`` on the progress bar, default ``"re-pivot WHAT"``): the
    time optimum, or that run ``slower`` times as fast (each < 1, in turn) where it would slip
    the grip; raises CandidateFailed (timing, slip)."""
    from jaxpivot.pivot.stop import hold_margin
    from jaxpivot.task.braking import forcing_table
    from jaxpivot.timing.servo_reserve import sped_up

    rb = ctx.robot
    traj = timed_path(ctx, path, 0.0, stage or f"re-pivot {what}", require=f"{what}: ")
    margin = math.nan
    for k in (1.0, *slower):
        run = traj if k == 1.0 else sped_up(traj, k)
        carry = forcing_table(rb, run, 0.0, dt=_CARRY_DT)
        margin = float(hold_margin(ctx.params, float(theta), float(rb.d_hold), carry))
        if margin >= 0.0:
            return run
    even = f" even at {slower[-1]:g} of its speed" if slower else ""
    raise CandidateFailed(f"the grip slips on the {what}{even} ({-margin:.3g} N m short)")


def back_and_return(ctx: PlanningContext, q_stop, theta: float, path, traj, *,
                    length: float = 0.0, rotation: float = 0.0, flick=None):  # fmt: skip
    """The re-pivot (:class:`jaxpivot.task.repivot_record.Repivot`) whose back-off runs
    ``path`` ((N, n) rad, from the rest pose ``q_stop``) on ``traj`` after the grip, and whose
    return runs it backwards to exactly ``q_stop``, releasing the object (at ``theta``, rad)
    during its braking (:func:`jaxpivot.task.braking.pivot_with_braking`); ``length``,
    ``rotation`` and ``flick`` go into the record. Raises CandidateFailed.

    A flick's release may come from the return's first instant: its finger command is then
    sent during the back-off's last ``finger_delay`` s (the grip modelled at d_hold until the
    release, as every release is; exp1: 0.906 -> 0.949, released as the return starts). A
    line's release keeps the finger delay after the return's start. The return's forcing
    tables hold the back-off's motion before their t = 0 (``PlanningContext.lead_in``), so a
    release jittered to before the return lets go in the back-off's braking (exp1: static
    friction holds the object through it, and such a draw lands as a release at t = 0)."""
    from jaxpivot.task.braking import LEAD, pivot_with_braking
    from jaxpivot.task.family_release import release_floor
    from jaxpivot.task.repivot_record import Repivot

    delay = float(ctx.robot.finger_delay)
    back = Segment(traj, theta, path, False, delay,
                   gripper_events=(GripperEvent(-delay, float(ctx.robot.d_hold), delay, "grip"),))
    ret_path = np.asarray(path, float)[::-1].copy()
    ret_path[-1] = np.asarray(q_stop, float)  # exactly back at the stop pose
    ctx = dataclasses.replace(ctx, lead_in=traj)  # the return follows it without a stop
    if flick is not None:
        ctx = dataclasses.replace(ctx, release_floor=max(0.0, delay - float(back.duration)))
    segs, pivs = pivot_with_braking(ctx, ret_path, theta, delay + back.duration, segment=1)
    prob = pivs[0].action.success_probability
    stop, T = pivs[0].stop, float(segs[0].duration)
    lo = max(float(stop.braking[0]) - LEAD, release_floor(ctx), 0.0)  # as braking's
    return Repivot(float(theta), float(ctx.scene.theta_d), (back, segs[0]), pivs[0],
                   float(length), float(rotation), math.nan if prob is None else float(prob),
                   (min(lo, float(stop.t_release)), T), flick=flick)  # fmt: skip


def turn_motion(ctx: PlanningContext, q_stop, theta: float, turn) -> TurnedMotion:
    """The turn ``turn`` from ``q_stop`` with the object at ``theta`` and back along the same
    path with it at theta_d (rad); raises CandidateFailed."""
    from jaxpivot.path.check import verify_path

    path_in = _turn_rows(ctx, q_stop, theta, turn)
    path_out = path_in[::-1].copy()
    td = float(ctx.scene.theta_d)
    bad = verify_path(ctx.robot, ctx.checker, path_out, object_angle=td, max_step=1.0,
                      stride=8)  # fmt: skip
    if bad is not None:
        raise CandidateFailed(f"the turn back collides with the object at "
                              f"{math.degrees(td):.1f} deg ({bad / (len(path_out) - 1):.2f} "
                              "of its way)")  # fmt: skip
    return TurnedMotion(path_in[-1].copy(), timed_gripped(ctx, path_in, theta, "turn"),
                        timed_gripped(ctx, path_out, td, "turn back"), path_in, path_out,
                        str(turn.label), float(turn.angle))  # fmt: skip


def turned_segments(ctx: PlanningContext, motion: TurnedMotion, inner_segments, inner_pivot,
                    theta: float):
    """The re-pivot's segments with its turn (module docstring) and its pivot event, on the
    re-pivot's clock: (turn, back-off, return, turn back) and the return's pivot (segment 2).
    ``inner_segments``, ``inner_pivot``: the re-pivot at the turned pose on its own clock
    (its back-off starting after the grip's finger delay)."""
    delay = float(ctx.robot.finger_delay)
    d_hold = float(ctx.robot.d_hold)
    grip = (GripperEvent(-delay, d_hold, delay, "grip"),)
    turn_in = Segment(motion.turn_in, float(theta), motion.path_in, False, delay,
                      gripper_events=grip)  # fmt: skip
    shift = float(motion.turn_in.duration)  # the inner clock's 0 is the turn's end - delay
    back, ret = inner_segments
    back = dataclasses.replace(back, t_start=back.t_start + shift, gripper_events=())  # gripped
    ret = dataclasses.replace(ret, t_start=ret.t_start + shift)
    p = inner_pivot
    piv = dataclasses.replace(p, t_stop=p.t_stop + shift, segment=2,
                              t_rest=None if p.t_rest is None else p.t_rest + shift)  # fmt: skip
    settled = max(float(ret.t_start + ret.duration), piv.t_rest if piv.t_rest is not None
                  else float(piv.t_stop))  # fmt: skip
    turn_out = Segment(motion.turn_out, float(ctx.scene.theta_d), motion.path_out, False,
                       settled + delay, gripper_events=grip)  # fmt: skip
    return (turn_in, back, ret, turn_out), piv
