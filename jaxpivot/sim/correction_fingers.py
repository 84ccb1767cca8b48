"""The finger distances a corrective re-pivot chooses from.

The paper's five (the scene's ``d_set``), or with continuous finger distances ``N_CONTINUOUS``
of them from the gripper's tightest grip up to the loosest where the object can still rest
within delta of theta_d at the stop pose (the holding limit,
:func:`jaxpivot.action.holding.band_limit`), closer together near that limit. Used by
:func:`jaxpivot.sim.correction.plan_corrections` and the demo's station table.

Lengths in m, angles in rad, accelerations in m/s^2.
"""

from __future__ import annotations

import numpy as np

from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.params import ObjectParams

N_CONTINUOUS = 12  # finger distances a continuous correction chooses from


def continuous_distances(params: ObjectParams, d_range, theta_d: float, delta: float,
                         g_p: float, alpha: float, n: int = N_CONTINUOUS) -> tuple[float, ...]:
    """``n`` finger distances (m) from the gripper's tightest grip ``d_range[0]`` up to the
    loosest that can rest within ``delta`` of ``theta_d`` at (g_p, alpha)
    (:func:`jaxpivot.action.holding.band_limit`), spaced as 1 - u^2 so that they crowd near
    that limit, where the landing depends most on d."""
    from jaxpivot.action.holding import band_limit, finger_range

    lo, hi = finger_range(params, d_range, band_limit(params, theta_d, delta, g_p, alpha))
    hi = min(hi, float(np.asarray(params.d0)) - 1e-6)  # strictly held
    u = np.linspace(0.0, 1.0, int(n))
    return tuple(float(x) for x in hi - (hi - lo) * u**2)


def finger_set(plan, robot, params, d_set, delta: float, theta_d: float, g_p: float,
               alpha: float, *, choice=None, d_range=None) -> tuple[float, ...]:
    """The finger distances (m) a re-pivot of ``plan`` chooses from: ``choice`` (default the
    plan's ``settings["finger_distances"]``), i.e. ``d_set``, or the continuous ones up to the
    holding limit at (``theta_d`` rad, ``g_p`` m/s^2, ``alpha`` rad) over ``d_range`` (default
    the robot's; where the plan's choice is continuous but no range is known, ``d_set``).

    Raises InvalidInputError for an explicit continuous ``choice`` without a range."""
    from jaxpivot.task.choices import FingerDistances, parse_choice

    explicit = choice is not None
    if not explicit:
        choice = (getattr(plan, "settings", None) or {}).get("finger_distances", "paper")
    if parse_choice(FingerDistances, choice, "finger_distances") == FingerDistances.PAPER:
        return tuple(float(x) for x in d_set)
    if d_range is None:
        d_range = None if robot is None else getattr(robot, "d_range", None)
    if d_range is None and not explicit:
        return tuple(float(x) for x in d_set)  # the plan's choice, but no range known here
    if d_range is None:
        raise InvalidInputError("a continuous correction needs the gripper's finger range: "
                                "pass d_range=(lo, hi) m or a robot with gripper.d_range")
    return continuous_distances(params, d_range, float(theta_d), float(delta), float(g_p),
                                float(alpha))  # fmt: skip
