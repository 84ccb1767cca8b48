"""The planner's algorithmic choices: ours (the defaults) or the paper's, as written.

The option records (:mod:`jaxpivot.task.options`) hold each as one of these enums (their string
values accepted); plan.json records the values (``Plan.settings``).

* :class:`StrategyOrder`: the order of Algorithm 1's strategies.
* :class:`WaypointRetry`: what Algorithm 1's second waypoint is planned with.
* :class:`SplitRule`: where Algorithm 2 pivots when it splits a path (eq. 12).
* :class:`FingerDistances`: the finger distances the release may use (the scene's).
"""

from __future__ import annotations

import enum
import math

from jaxpivot.errors import InvalidInputError

MAX_REPLANS = 10  # the largest re-plan count (sec. V-C) plan_task accepts


class StrategyOrder(enum.StrEnum):
    """The order in which Algorithm 1 tries its strategies.

    * ``OURS`` (default): the direct path (if the direction check passes), then the waypoints
      of eq. 11, then the split of eq. 12 as a last resort (on the direct path first, then on
      the waypoint paths).
    * ``PAPER``: Algorithms 1 and 2 as written: the direction check picks the direct path or
      the first waypoint; ``compute_trajectory`` times that path and, when the trajectory
      fails, splits that same path (eq. 12); only if that fails too is the second waypoint
      tried (again with the split inside).
    """

    OURS = "ours"
    PAPER = "paper"


class WaypointRetry(enum.StrEnum):
    """Algorithm 1's retry when the first waypoint P_w fails.

    * ``ALONE`` (default): the second waypoint P'_w is planned through on its own.
    * ``UNION``: the paper's w' = w ∪ P'_w: the path passes P_w, then P'_w, then P_f.
    """

    ALONE = "alone"
    UNION = "union"


class SplitRule(enum.StrEnum):
    """Where Algorithm 2 pivots when it splits a path.

    * ``SUCCESS`` (default): up to six well-transmitting points P_i along the path (eq. 12's
      score, spread out), each tried as planned and with a re-planned joint-space approach
      that moves the pivot point along r_perp; the likeliest success (the action's estimate)
      is kept.
    * ``EQ12``: the paper's rule: the one point where the planned path transmits best,
      argmax |v_i,p . r_perp| (eq. 12), reached along the planned path.
    """

    SUCCESS = "success"
    EQ12 = "eq12"


class FingerDistances(enum.StrEnum):
    """The finger distances the release (the braking stop model's action) may choose from.

    * ``CONTINUOUS`` (default where the robot file gives ``gripper.d_range``): any distance
      from the gripper's tightest grip up to the object's holding limit at theta_d
      (:mod:`jaxpivot.action.holding`), searched by
      :func:`jaxpivot.action.release.solve_release` with ``d_range``; the corrective
      re-pivot likewise (:func:`jaxpivot.sim.correction.plan_corrections`).
    * ``PAPER``: the scene's ``d_set`` (the paper's five Q-learning distances); the default
      for a robot without a finger range.

    The instantaneous stop models (``stop_model="impulse"``/``"paper"``) always use ``d_set``.
    """

    CONTINUOUS = "continuous"
    PAPER = "paper"


def parse_choice(kind: type[enum.StrEnum], value, name: str):
    """``value`` (a member of ``kind`` or its string) as a member of ``kind``; raises
    InvalidInputError naming ``name`` and the allowed values otherwise."""
    try:
        return kind(value)
    except ValueError:
        raise InvalidInputError(f"{name} must be one of {[m.value for m in kind]}, "
                                f"got {value!r}") from None  # fmt: skip


def check_roll(roll) -> float:
    """A roll tolerance (rad) as a float in [0, pi/2]; InvalidInputError otherwise."""
    return _quarter_turn(roll, "roll_tolerance")


def _quarter_turn(value, name: str) -> float:
    """``value`` (rad) as a float in [0, pi/2]; InvalidInputError naming ``name`` otherwise
    (a bool, NaN or a non-number included)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if isinstance(value, bool) or not (0.0 <= v <= math.pi / 2):
        raise InvalidInputError(f"{name} must lie in [0, pi/2] rad, got {value!r}")
    return v
