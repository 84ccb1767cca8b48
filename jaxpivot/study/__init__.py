"""Studies: the integrated planner over many perturbed scenes (goal positions, theta0, theta_d,
obstacles, object parameters), run in parallel with Dask, collected into one table with the
failures and their reasons; and one plan's robustness (:mod:`jaxpivot.study.robustness`:
success against the finger error, the release alternatives' success map).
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
    "FingerErrorCurve": "jaxpivot.study.robustness",
    "ReleaseMap": "jaxpivot.study.robustness",
    "ReleasePoint": "jaxpivot.study.robustness",
    "finger_error_curve": "jaxpivot.study.robustness",
    "release_map": "jaxpivot.study.robustness",
    "plot_finger_error_curves": "jaxpivot.study.robustness_plots",
    "plot_release_map": "jaxpivot.study.robustness_plots",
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
    from jaxpivot.study.robustness import (
        FingerErrorCurve,
        ReleaseMap,
        ReleasePoint,
        finger_error_curve,
        release_map,
    )
    from jaxpivot.study.robustness_plots import plot_finger_error_curves, plot_release_map
