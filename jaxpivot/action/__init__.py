"""Choosing the pivoting action (d*, omega0*): grid, refine, robust Monte Carlo, Q-learning,
and the noise model of an executed pivot.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "NoiseModel": "jaxpivot.action.noise",
    "NoiseSample": "jaxpivot.action.noise",
    "executed_omega": "jaxpivot.action.noise",
    "ActionNoise": "jaxpivot.action.robust",
    "success_probability": "jaxpivot.action.robust",
    "Action": "jaxpivot.action.types",
    "Actions": "jaxpivot.action.types",
    "solve_action": "jaxpivot.action.solve",
    "solve_actions": "jaxpivot.action.solve",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.action.noise import NoiseModel, NoiseSample, executed_omega
    from jaxpivot.action.robust import ActionNoise, success_probability
    from jaxpivot.action.solve import solve_action, solve_actions
    from jaxpivot.action.types import Action, Actions
