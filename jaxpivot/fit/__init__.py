"""Friction fitting from logged trials: trial logs, Levenberg-Marquardt fits, bootstrap and the
on-line estimator.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "BootstrapResult": "jaxpivot.fit.estimation",
    "bootstrap": "jaxpivot.fit.estimation",
    "fit_friction": "jaxpivot.fit.estimation",
    "fit_friction_batch": "jaxpivot.fit.estimation",
    "prediction_jacobian": "jaxpivot.fit.estimation",
    "BatchFitResult": "jaxpivot.fit.fitresult",
    "FitResult": "jaxpivot.fit.fitresult",
    "OnlineEstimator": "jaxpivot.fit.online",
    "Proposal": "jaxpivot.fit.online",
    "Trials": "jaxpivot.fit.trials",
    "load_trials": "jaxpivot.fit.trials",
    "simulate_trials": "jaxpivot.fit.synthetic",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.fit.estimation import (
        BootstrapResult,
        bootstrap,
        fit_friction,
        fit_friction_batch,
        prediction_jacobian,
    )
    from jaxpivot.fit.fitresult import BatchFitResult, FitResult
    from jaxpivot.fit.online import OnlineEstimator, Proposal
    from jaxpivot.fit.synthetic import simulate_trials
    from jaxpivot.fit.trials import Trials, load_trials
