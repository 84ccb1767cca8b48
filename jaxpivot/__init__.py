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
    "swing_core": "jaxpivot.dynamics",
    "static_equilibrium": "jaxpivot.dynamics",
    "rest_band": "jaxpivot.dynamics",
    # pivoting actions
    "Action": "jaxpivot.actions",
    "Actions": "jaxpivot.actions",
    "solve_action": "jaxpivot.actions",
    "solve_actions": "jaxpivot.actions",
    "ActionNoise": "jaxpivot.robust",
    "success_probability": "jaxpivot.robust",
    "sweep": "jaxpivot.sweeps",
    "SweepResult": "jaxpivot.sweeps",
    # friction fitting
    "Trials": "jaxpivot.trials",
    "load_trials": "jaxpivot.trials",
    "simulate_trials": "jaxpivot.trials",
    "FitResult": "jaxpivot.fitresult",
    "BatchFitResult": "jaxpivot.fitresult",
    "fit_friction": "jaxpivot.estimation",
    "fit_friction_batch": "jaxpivot.estimation",
    "bootstrap": "jaxpivot.estimation",
    "BootstrapResult": "jaxpivot.estimation",
    "prediction_jacobian": "jaxpivot.estimation",
    "OnlineEstimator": "jaxpivot.online",
    "Proposal": "jaxpivot.online",
    "FitWarning": "jaxpivot.errors",
    # arm side
    "Robot": "jaxpivot.robot",
    "load_robot": "jaxpivot.robot",
    "shared_robot": "jaxpivot.robot",
    "Box": "jaxpivot.collision",
    "Cylinder": "jaxpivot.collision",
    "ObjectShape": "jaxpivot.collision",
    "CollisionChecker": "jaxpivot.collision",
    "gravity_in_plane": "jaxpivot.transmission",
    "r_perp_world": "jaxpivot.transmission",
    "planar_projection": "jaxpivot.transmission",
    "cos_phi": "jaxpivot.transmission",
    "omega_from_velocity": "jaxpivot.transmission",
    "planar_speed_for_omega": "jaxpivot.transmission",
    "end_velocity": "jaxpivot.transmission",
    "direction_acceptable": "jaxpivot.transmission",
    "Scene": "jaxpivot.scene",
    "load_scene": "jaxpivot.scene",
    "PathResult": "jaxpivot.planning",
    "WaypointResult": "jaxpivot.planning",
    "plan_path": "jaxpivot.planning",
    "check_waypoint": "jaxpivot.planning",
    "plan_cartesian_line": "jaxpivot.cartesian",
    "verify_path": "jaxpivot.pathcheck",
    "JointSpline": "jaxpivot.spline",
    "Trajectory": "jaxpivot.timing",
    "time_path": "jaxpivot.timing",
    "path_end_direction": "jaxpivot.timing",
    "TimingInputError": "jaxpivot.errors",
    # integration
    "Plan": "jaxpivot.plan",
    "PivotEvent": "jaxpivot.plan",
    "Segment": "jaxpivot.plan",
    "WaypointAttempt": "jaxpivot.plan",
    "plan_task": "jaxpivot.task",
    "write_plan": "jaxpivot.output",
    # simulated execution
    "NoiseModel": "jaxpivot.noise",
    "SimulationResult": "jaxpivot.simulation",
    "simulate": "jaxpivot.simulation",
    "success_table": "jaxpivot.simulation",
    "plot_errors": "jaxpivot.simulation",
    "plan_corrections": "jaxpivot.correction",
    "CorrectionPlan": "jaxpivot.correction",
    "executed_omega": "jaxpivot.noise",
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
