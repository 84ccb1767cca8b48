"""The timing law: a C2 spline through a joint path and the minimum-time parameterisation that
ends at a given speed (eqs. 6-10) within joint velocity, acceleration and (optionally) motor
torque and gripper speed limits; motor torques along a trajectory (the feed-forward efforts
the trajectory files export), and the trajectory an arm executes under its controller.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "TimingStatus": "jaxpivot.timing.trajectory",
    "Trajectory": "jaxpivot.timing.trajectory",
    "path_end_direction": "jaxpivot.timing.law",
    "path_end_velocity": "jaxpivot.timing.law",
    "time_path": "jaxpivot.timing.law",
    "JointSpline": "jaxpivot.timing.spline",
    "TorqueProfile": "jaxpivot.timing.torque",
    "motor_torques": "jaxpivot.timing.torque",
    "trajectory_torques": "jaxpivot.timing.torque",
    "feedforward_efforts": "jaxpivot.timing.torque",
    "with_efforts": "jaxpivot.timing.torque",
    "Execution": "jaxpivot.timing.tracking",
    "executed_trajectory": "jaxpivot.timing.tracking",
    "predict_execution": "jaxpivot.timing.tracking",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.timing.law import path_end_direction, path_end_velocity, time_path
    from jaxpivot.timing.spline import JointSpline
    from jaxpivot.timing.torque import (
        TorqueProfile,
        feedforward_efforts,
        motor_torques,
        trajectory_torques,
        with_efforts,
    )
    from jaxpivot.timing.tracking import Execution, executed_trajectory, predict_execution
    from jaxpivot.timing.trajectory import TimingStatus, Trajectory
