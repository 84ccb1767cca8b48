"""The braking pivot's checks: the carrying grip holds, the swinging object hits nothing.

The carrying grip at the robot's ``d_hold`` must hold the object against gravity and the
gripper's pseudo-forces (sampled every ``CARRY_DT`` s) from the segment start to the release
(:func:`_hold`) or all along a run-up's back-off (:func:`_carry_hold`); the margin, N m, is
reported. While the object swings after the release it must not collide with anything, at the
arm's pose at each instant of the swing (:func:`_check_swing`). Each check raises
:class:`~jaxpivot.task._context.CandidateFailed` with the reason.

Angles in rad, times in s from the segment start.
"""

from __future__ import annotations

import math

import numpy as np

from jaxpivot.task._context import CandidateFailed, PlanningContext
from jaxpivot.task.forcing_tables import forcing_table

CARRY_DT = 5e-3  # s between the samples of the grip check
_SWING_CHECKS = 24  # instants of the swing checked for collisions


def _hold(ctx: PlanningContext, traj, theta0: float, t_release: float) -> float:
    """The grip check from the segment start to the release: the margin, N m (raises
    CandidateFailed when the object would slip at d_hold)."""
    from jaxpivot.pivot.stop import hold_margin

    d_hold = ctx.robot.d_hold
    carry = forcing_table(ctx.robot, traj, 0.0, dt=CARRY_DT)
    margin = float(hold_margin(ctx.params, theta0, d_hold, carry, t_stop=t_release))
    if not margin >= 0.0:
        raise CandidateFailed(f"the carrying grip slips: at d_hold = {d_hold * 1e3:.2f} mm static "
                              f"friction falls {-margin:.3g} N m short of the torque on the "
                              f"object before the release")  # fmt: skip
    return margin


def _carry_hold(ctx: PlanningContext, traj, theta0: float) -> float:
    """The carrying grip's margin (N m) all along ``traj`` (a run-up's back-off); raises
    CandidateFailed where the object would slip at d_hold."""
    from jaxpivot.pivot.stop import hold_margin

    carry = forcing_table(ctx.robot, traj, 0.0, dt=CARRY_DT)
    margin = float(hold_margin(ctx.params, theta0, float(ctx.robot.d_hold), carry))
    if not margin >= 0.0:
        raise CandidateFailed(f"run-up: the grip slips on the back-off ({-margin:.3g} N m short)")
    return margin


def _check_swing(ctx: PlanningContext, traj, t, theta) -> None:
    """The object must not hit anything while it swings, with the arm where it is then."""
    T = float(traj.duration)
    idx = np.unique(np.linspace(0, len(t) - 1, _SWING_CHECKS).round().astype(int))
    q = traj.sample(np.minimum(np.asarray(t)[idx], T))[0]
    for qi, th in zip(q, np.asarray(theta)[idx], strict=True):
        if not ctx.checker.is_free(qi, object_angle=float(th)):
            raise CandidateFailed(f"the object would collide while swinging through "
                                  f"{math.degrees(th):.1f} deg during the stop")
