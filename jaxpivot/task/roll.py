"""The roll strategy: pivot with the gripper rolled about its approach axis at the goal.

The paper rotates the last joint when the direction check fails; more generally the task may
tolerate a roll psi of the goal pose about the gripper's approach axis (the gripper frame's z,
on which the pivot point lies, so P_f does not move). Rolling turns the rotation plane about
that axis: in plane coordinates the field at rest becomes

    e_x = g_z,    e_y = cos(psi) g_x + sin(psi) g_y,

(g_x, g_y, g_z) = gravity in the unrolled gripper frame (plane x = gripper z, plane y =
gripper x), so g_p and alpha at the pivot change (not where the approach is vertical: there
g_x = g_y = 0), and with them the action, the holding limit and the direction check.

:func:`try_rolls` runs Algorithm 1's strategies again for the goals rolled by
``ROLL_FRACTIONS`` of the scene's ``roll_tolerance`` and keeps the plan whose pivot is the
likeliest to succeed (the action's Monte Carlo estimate); the unrolled plan wins ties. Every try
is in ``Plan.attempts`` (strategy ``"roll"``; the attempts inside it carry a ``"roll +x deg: "``
prefix). Angles in rad, world = robot base frame.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxpivot.errors import JaxPivotError
from jaxpivot.task._context import PlanningContext
from jaxpivot.task.records import StrategyAttempt, WaypointAttempt
from jaxpivot.task.strategies import Outcome, TaskEnds, run_strategies, task_ends

__all__ = ["ROLL_FRACTIONS", "rolled_pose", "try_rolls"]

ROLL_FRACTIONS = (1.0, -1.0, 0.5, -0.5)  # of the tolerance; the unrolled goal is tried first


def rolled_pose(robot, q, psi: float) -> np.ndarray:
    """The gripper pose (4, 4) at joints ``q`` (rad) rolled by ``psi`` (rad) about its own
    approach axis z (right-handed): pose @ Rz(psi)."""
    c, s = math.cos(psi), math.sin(psi)
    rz = np.array([[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    return robot.gripper_pose(q) @ rz


def success_estimate(outcome: Outcome | None) -> float:
    """The smallest success estimate of an outcome's pivots (the action's Monte Carlo
    probability, else 0); -1 for no outcome."""
    if outcome is None:
        return -1.0
    ps = [getattr(p.action, "success_probability", None) for p in outcome.pivots]
    return min((float(p) if p is not None and math.isfinite(p) else 0.0) for p in ps)


def _rolled_goal(ctx: PlanningContext, ends: TaskEnds, psi: float) -> np.ndarray:
    """A collision-free joint vector for the goal rolled by ``psi`` (IK seeded at the goal)."""
    from jaxpivot.path.check import TimedChecker, resolve_target

    check = TimedChecker(ctx.robot, ctx.checker, ctx.scene.theta0)
    return resolve_target(ctx.robot, check, rolled_pose(ctx.robot, ends.qf, psi),
                          q_seed=ends.qf, n_seeds=8, seed=ctx.seed, what="rolled goal")


def _relabel(ctx: PlanningContext, n_attempts: int, n_fallbacks: int, tag: str) -> None:
    """Prefix the attempts and fallbacks recorded since the counts with ``tag``."""
    ctx.attempts[n_attempts:] = [dataclasses.replace(a, base=f"{tag}: {a.base}")
                                 for a in ctx.attempts[n_attempts:]]  # fmt: skip
    ctx.fallbacks[n_fallbacks:] = [f"{tag}: {f}" for f in ctx.fallbacks[n_fallbacks:]]


def try_rolls(ctx: PlanningContext, ends: TaskEnds, outcome: Outcome | None,
              tried: list[WaypointAttempt], allow_waypoints: bool = True,
              allow_split: bool = True) -> Outcome | None:  # fmt: skip
    """The likeliest of ``outcome`` (the unrolled goal's) and the rolled goals' outcomes.

    Does nothing when ``ctx.roll_tolerance`` is 0. Each roll psi = f * tolerance (f in
    ``ROLL_FRACTIONS``) is planned with :func:`run_strategies` from the same start; its result
    is recorded as a ``"roll"`` attempt: ``"used"`` when it is kept, ``"failed"`` (no plan,
    or the rolled goal is unreachable) or ``"not_better"`` (its estimate did not beat the best
    so far, given in the reason).
    """
    tol = float(ctx.roll_tolerance)
    if not tol > 0:
        return outcome
    best, best_p, best_k = outcome, success_estimate(outcome), None
    for f in ROLL_FRACTIONS:
        psi = f * tol
        tag = f"roll {math.degrees(psi):+.1f} deg"
        ctx.stages.enter(tag)
        n_a, n_f = len(ctx.attempts), len(ctx.fallbacks)
        try:
            qf = _rolled_goal(ctx, ends, psi)
        except JaxPivotError as e:
            ctx.attempts.append(StrategyAttempt("roll", tag, ctx.seed, "failed", str(e)))
            continue
        got = run_strategies(ctx, task_ends(ctx, ends.q0, qf), tried, allow_waypoints,
                             allow_split)  # fmt: skip
        _relabel(ctx, n_a, n_f, tag)
        p = success_estimate(got)
        status = "failed" if got is None else "not_better"
        why = "no strategy worked" if got is None else f"success estimate {p:.3f} vs {best_p:.3f}"
        ctx.attempts.append(StrategyAttempt("roll", tag, ctx.seed, status, why))
        if p > best_p:
            best, best_p, best_k = got, p, len(ctx.attempts) - 1
    if best_k is not None:
        ctx.attempts[best_k] = dataclasses.replace(
            ctx.attempts[best_k], status="used", reason=f"success estimate {best_p:.3f}, the "
            f"best of the rolls and the unrolled goal ({success_estimate(outcome):.3f})")
    return best
