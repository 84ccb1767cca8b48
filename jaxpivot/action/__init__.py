"""Choosing the pivoting action (d*, omega0*): the methods Refine, Grid, Robust (Monte Carlo
under the noise model) and QLearning, the noise model of an executed pivot, the stop model's
release and the holding limit of a finger distance.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "band_limit": "jaxpivot.action.holding",
    "finger_range": "jaxpivot.action.holding",
    "holding_limit": "jaxpivot.action.holding",
    "Grid": "jaxpivot.action.methods",
    "QLearning": "jaxpivot.action.methods",
    "Refine": "jaxpivot.action.methods",
    "Robust": "jaxpivot.action.methods",
    "NoiseModel": "jaxpivot.action.noise",
    "NoiseSample": "jaxpivot.action.noise",
    "executed_omega": "jaxpivot.action.noise",
    "ReleaseAction": "jaxpivot.action.release",
    "solve_release": "jaxpivot.action.release",
    "success_probability": "jaxpivot.action.robust",
    "Action": "jaxpivot.action.types",
    "Actions": "jaxpivot.action.types",
    "ActionStatus": "jaxpivot.action.types",
    "solve_action": "jaxpivot.action.solve",
    "solve_actions": "jaxpivot.action.solve",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.action.holding import band_limit, finger_range, holding_limit
    from jaxpivot.action.methods import Grid, QLearning, Refine, Robust
    from jaxpivot.action.noise import NoiseModel, NoiseSample, executed_omega
    from jaxpivot.action.release import ReleaseAction, solve_release
    from jaxpivot.action.robust import success_probability
    from jaxpivot.action.solve import solve_action, solve_actions
    from jaxpivot.action.types import Action, Actions, ActionStatus
