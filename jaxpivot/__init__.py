"""jaxpivot: integrate path planning and pivoting (Cruciani & Smith).

The public API is listed in ``__all__``. Names are imported lazily, so ``import jaxpivot`` is
light: JAX is imported on first use of a pivot-side name, Pinocchio/OMPL/CasADi only when the
arm side is used. No global JAX configuration is changed (see ``jaxpivot._x64``).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS: dict[str, str] = {
    # errors
    "JaxPivotError": "jaxpivot.errors",
    "InvalidInputError": "jaxpivot.errors",
    "NotHeldError": "jaxpivot.errors",
    "InfeasibleActionError": "jaxpivot.errors",
    "RobotFileError": "jaxpivot.errors",
    "SceneFileError": "jaxpivot.errors",
    "TrialLogError": "jaxpivot.errors",
    "UnreachablePoseError": "jaxpivot.errors",
    "PlanningError": "jaxpivot.errors",
    "StartInCollisionError": "jaxpivot.errors",
    "GoalInCollisionError": "jaxpivot.errors",
    "NoPathFoundError": "jaxpivot.errors",
    "TimingError": "jaxpivot.errors",
    "InfeasibleTrajectoryError": "jaxpivot.errors",
    "TaskInfeasibleError": "jaxpivot.errors",
    # pivot physics
    "ObjectParams": "jaxpivot.params",
    "Regime": "jaxpivot.dynamics",
    "SwingResult": "jaxpivot.dynamics",
    "rest_angle": "jaxpivot.dynamics",
    "swing": "jaxpivot.dynamics",
    "static_equilibrium": "jaxpivot.dynamics",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str) -> Any:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'jaxpivot' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
