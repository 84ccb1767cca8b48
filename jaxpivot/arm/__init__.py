"""The arm: robot files, Pinocchio kinematics and Jacobians, collision checking, and the
geometry of the pivot (g_p, alpha, r_perp, eqs. 6-10), the gripper's motion along a
trajectory (what the object feels during the stop), and the arm's controller as the robot
file describes it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "Box": "jaxpivot.arm.collision",
    "CollisionChecker": "jaxpivot.arm.collision",
    "Cylinder": "jaxpivot.arm.collision",
    "ObjectShape": "jaxpivot.arm.collision",
    "ComputedTorque": "jaxpivot.arm.controller",
    "ControllerKind": "jaxpivot.arm.controller",
    "FirstOrderLag": "jaxpivot.arm.controller",
    "Servo": "jaxpivot.arm.controller",
    "default_controller": "jaxpivot.arm.controller",
    "perturbed": "jaxpivot.arm.controller",
    "GripperMotion": "jaxpivot.arm.motion",
    "PlaneChannels": "jaxpivot.arm.motion",
    "gripper_motion": "jaxpivot.arm.motion",
    "plane_channels": "jaxpivot.arm.motion",
    "Robot": "jaxpivot.arm.robot",
    "load_robot": "jaxpivot.arm.robot",
    "shared_robot": "jaxpivot.arm.robot",
    "cos_phi": "jaxpivot.arm.transmission",
    "direction_acceptable": "jaxpivot.arm.transmission",
    "end_velocity": "jaxpivot.arm.transmission",
    "gravity_in_plane": "jaxpivot.arm.transmission",
    "omega_from_velocity": "jaxpivot.arm.transmission",
    "planar_projection": "jaxpivot.arm.transmission",
    "planar_speed_for_omega": "jaxpivot.arm.transmission",
    "r_perp_world": "jaxpivot.arm.transmission",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.arm.collision import Box, CollisionChecker, Cylinder, ObjectShape
    from jaxpivot.arm.controller import (
        ComputedTorque,
        ControllerKind,
        FirstOrderLag,
        Servo,
        default_controller,
        perturbed,
    )
    from jaxpivot.arm.motion import GripperMotion, PlaneChannels, gripper_motion, plane_channels
    from jaxpivot.arm.robot import Robot, load_robot, shared_robot
    from jaxpivot.arm.transmission import (
        cos_phi,
        direction_acceptable,
        end_velocity,
        gravity_in_plane,
        omega_from_velocity,
        planar_projection,
        planar_speed_for_omega,
        r_perp_world,
    )
