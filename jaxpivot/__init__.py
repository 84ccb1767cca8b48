"""jaxpivot: integrate path planning and pivoting (Cruciani & Smith).

The names a user needs are here; everything else is importable from its subpackage, whose
folders show the layers (imports only go down):

* pivot side (JAX): ``pivot`` (the physics: the swing, eqs. 1-4, and the stop in the moving
  gripper), ``sweeps`` (the physics at scale or ahead of time: sweeps, their Zarr store,
  compiling ahead), ``action`` (choosing d*, omega0* or the release), ``fit`` (friction
  fitting), all running their kernels through ``kernels`` (the kernel store);
* arm side (numpy): ``arm`` (robot, kinematics, collisions), ``path`` (RRTConnect, lines),
  ``timing`` (the timing law);
* ``task`` (scenes, Algorithms 1 and 2, the planned stop, plans and their files) on both;
  ``sim`` (executing a plan with noise, the on-line estimation loop, replaying it in MuJoCo),
  ``viewer`` (the 3D replay page) and ``study`` (batch planning), and ``cli`` (the ``jaxpivot``
  command) on top.

Names load lazily, so ``import jaxpivot`` is light: JAX is imported on first use of a pivot-side
name, Pinocchio/OMPL/CasADi only when the arm side is used. No global JAX configuration is
changed (see ``jaxpivot._x64``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach
from jaxpivot._version import __version__

# public name -> module that defines it
_EXPORTS: dict[str, str] = {
    "JaxPivotError": "jaxpivot.errors",
    "enable_compilation_cache": "jaxpivot.cache",
    "ObjectParams": "jaxpivot.pivot.params",
    "Regime": "jaxpivot.pivot.dynamics",
    "SwingResult": "jaxpivot.pivot.dynamics",
    "swing": "jaxpivot.pivot.dynamics",
    "rest_angle": "jaxpivot.pivot.dynamics",
    "rest_band": "jaxpivot.pivot.statics",
    "static_equilibrium": "jaxpivot.pivot.statics",
    "sweep": "jaxpivot.sweeps.grid",
    "Forcing": "jaxpivot.pivot.forcing",
    "stop_swing": "jaxpivot.pivot.stop",
    "Action": "jaxpivot.action.types",
    "Refine": "jaxpivot.action.methods",
    "Grid": "jaxpivot.action.methods",
    "Robust": "jaxpivot.action.methods",
    "QLearning": "jaxpivot.action.methods",
    "solve_action": "jaxpivot.action.solve",
    "solve_actions": "jaxpivot.action.solve",
    "load_trials": "jaxpivot.fit.trials",
    "fit_friction": "jaxpivot.fit.estimation",
    "fit_friction_batch": "jaxpivot.fit.estimation",
    "OnlineEstimator": "jaxpivot.fit.online",
    "Robot": "jaxpivot.arm.robot",
    "load_robot": "jaxpivot.arm.robot",
    "Scene": "jaxpivot.task.scene_records",
    "load_scene": "jaxpivot.task.scene",
    "Plan": "jaxpivot.task.records",
    "plan_task": "jaxpivot.task.algorithm1",
    "PlanOptions": "jaxpivot.task.options",
    "write_plan": "jaxpivot.task.output",
    "NoiseModel": "jaxpivot.action.noise",
    "simulate": "jaxpivot.sim.execution",
    "replay": "jaxpivot.sim.mujoco_replay",
    "show": "jaxpivot.viewer.view",
}

__getattr__, __dir__, _names = attach(__name__, _EXPORTS)
__all__ = [*_names, "__version__"]

if TYPE_CHECKING:
    from jaxpivot.action.methods import Grid, QLearning, Refine, Robust
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.action.solve import solve_action, solve_actions
    from jaxpivot.action.types import Action
    from jaxpivot.arm.robot import Robot, load_robot
    from jaxpivot.cache import enable_compilation_cache
    from jaxpivot.errors import JaxPivotError
    from jaxpivot.fit.estimation import fit_friction, fit_friction_batch
    from jaxpivot.fit.online import OnlineEstimator
    from jaxpivot.fit.trials import load_trials
    from jaxpivot.pivot.dynamics import (
        Regime,
        SwingResult,
        rest_angle,
        swing,
    )
    from jaxpivot.pivot.forcing import Forcing
    from jaxpivot.pivot.params import ObjectParams
    from jaxpivot.pivot.statics import rest_band, static_equilibrium
    from jaxpivot.pivot.stop import stop_swing
    from jaxpivot.sim.execution import simulate
    from jaxpivot.sim.mujoco_replay import replay
    from jaxpivot.sweeps.grid import sweep
    from jaxpivot.task.algorithm1 import plan_task
    from jaxpivot.task.options import PlanOptions
    from jaxpivot.task.output import write_plan
    from jaxpivot.task.records import Plan
    from jaxpivot.task.scene import load_scene
    from jaxpivot.task.scene_records import Scene
    from jaxpivot.viewer.view import show
