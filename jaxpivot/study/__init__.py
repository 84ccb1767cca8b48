"""Studies: the integrated planner over many perturbed scenes (goal positions, theta0, theta_d,
obstacles, object parameters), run in parallel with Dask, collected into one table with the
failures and their reasons.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "Status": "jaxpivot.study.batch",
    "StudyResult": "jaxpivot.study.batch",
    "StudyRow": "jaxpivot.study.batch",
    "plan_one": "jaxpivot.study.batch",
    "run_study": "jaxpivot.study.batch",
    "Perturbation": "jaxpivot.study.perturb",
    "PerturbationFileError": "jaxpivot.study.perturb",
    "apply_perturbation": "jaxpivot.study.perturb",
    "load_perturbations": "jaxpivot.study.perturb",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.study.batch import Status, StudyResult, StudyRow, plan_one, run_study
    from jaxpivot.study.perturb import (
        Perturbation,
        PerturbationFileError,
        apply_perturbation,
        load_perturbations,
    )
