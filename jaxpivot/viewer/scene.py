"""What the 3D replay shows, as MeshCat commands: :func:`scene_commands`.

Drawn (MeshCat scene paths under ``/meshcat``):

* ``robot/base/*``: the robot's fixed parts (torso, pedestal, head, the other arm, parked);
  ``robot/<joint>/*``: the arm's parts on each joint node, the nodes animated.
* ``obstacles/<name>``: the scene's boxes and cylinders.
* ``object/predicted``: the grasped object (orange) at its predicted θ(t): fixed in the grip
  while carried, swinging from the release to rest.
* ``object/mujoco``: with a replay result, the object at the MuJoCo replay's θ(t) (blue),
  drawn beside the predicted one: shifted by ``REPLAY_SHIFT`` object thicknesses along the
  pivot axis (the plane's z) so that both stay visible.
* ``pivot_path``: the pivot point's path over the whole plan (purple line).
* ``waypoints/<k>``: the waypoints Algorithm 1 tried (green: used, grey: rejected);
  ``split_point``: where a split plan pivots mid-path (pink).
* ``release/<k>``: each release point (dark green) and v* there as an arrow of length
  ``|v*| ARROW_SECONDS`` (the distance the pivot point would cover in that time).

The floor grid is moved down to the robot's lowest fixed point. Poses in the robot base
frame, m.
"""

from __future__ import annotations

import math

import numpy as np

from jaxpivot.viewer import _commands as cm
from jaxpivot.viewer.timeline import object_poses

COLOURS = {
    "object": 0xF39C12, "mujoco": 0x2E86DE, "pivot_path": 0x8E44AD, "waypoint_used": 0x27AE60,
    "waypoint": 0x95A5A6, "split_point": 0xE84393, "release": 0x0B6E4F, "obstacle": 0xB7A58A,
}  # fmt: skip
"""0xRRGGBB of each drawn element (the robot keeps its URDF colours)."""
ARROW_SECONDS = 0.15
"""The v* arrow's length is |v*| times this, s."""
REPLAY_SHIFT = 3.0
"""How far the replayed object is drawn beside the predicted one, in object thicknesses."""
HIDDEN = 1e-4
"""Scale of a node while it is not shown (an animated scale of 0 breaks three.js' matrices)."""


def _rgb(rgba) -> int:
    r, g, b = (int(round(255 * float(c))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def scene_commands(src, tl, meshes, robot) -> list[dict]:
    """Every command of the page, the animation last.

    Args:
        src: the :class:`jaxpivot.viewer.source.PlanSource`.
        tl: its :class:`jaxpivot.viewer.timeline.Timeline`.
        meshes: the robot's :class:`jaxpivot.viewer.meshes.RobotMeshes`.
        robot: the :class:`jaxpivot.arm.robot.Robot` (pivot point, plane frame).
    """
    cmds, clips = _robot(meshes, tl)
    cmds.append(cm.set_transform("/Grid", _translation([0.0, 0.0, meshes.floor_z])))
    cmds += _obstacles(src.obstacles)
    if src.shape is not None:
        c, k = _objects(src, tl)
        cmds += c
        clips += k
    cmds.append(cm.set_line("/meshcat/pivot_path", tl.pivot_path, COLOURS["pivot_path"]))
    cmds += _markers(src, robot)
    cmds.append(cm.set_animation(clips))
    return cmds


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _robot(meshes, tl) -> tuple[list[dict], list[dict]]:
    """The robot's parts, fixed or on their joint nodes, and the joint nodes' clips."""
    names = {j: meshes.model.names[j] for j in meshes.joints}
    cmds = []
    for part in meshes.parts:
        node = "base" if part.joint == 0 else names.get(part.joint)
        if node is None:  # a part on a joint outside the arm: none in a reduced model
            continue
        path = f"/meshcat/robot/{node}/{part.name}"
        mat = cm.material(_rgb(part.rgba), opacity=part.rgba[3])
        if part.kind == "mesh":
            cmds.append(cm.set_mesh(path, part.vertices, part.faces, mat))
        else:
            cmds.append(cm.set_shape(path, part.kind, part.size, mat))
        cmds.append(cm.set_transform(path, part.placement))
    poses = meshes.joint_poses(tl.q)
    clips = [cm.clip(f"/meshcat/robot/{names[j]}", tl.t, poses[:, k])
             for k, j in enumerate(meshes.joints)]  # fmt: skip
    return cmds, clips


def _obstacles(obstacles) -> list[dict]:
    cmds = []
    mat = cm.material(COLOURS["obstacle"], opacity=0.85)
    for o in obstacles:
        path = f"/meshcat/obstacles/{o.name}"
        if str(o.kind) == "box":
            cmds.append(cm.set_shape(path, "box", o.size, mat))
        else:
            cmds.append(cm.set_shape(path, "cylinder", (o.radius, o.length), mat))
        cmds.append(cm.set_transform(path, o.pose))
    return cmds


def _objects(src, tl) -> tuple[list[dict], list[dict]]:
    """The predicted object and, with a replay, the replayed one beside it."""
    sh = src.shape
    size = (sh.length, sh.width, sh.thickness)
    cmds = [cm.set_shape("/meshcat/object/predicted", "box", size, cm.material(COLOURS["object"]))]
    clips = [cm.clip("/meshcat/object/predicted", tl.t, object_poses(tl.plane, tl.theta, sh))]
    shown = np.isfinite(tl.replay_theta)
    if shown.any():
        beside = tl.plane @ _translation([0.0, 0.0, REPLAY_SHIFT * sh.thickness])
        poses = object_poses(beside, tl.replay_theta, sh)
        cmds.append(cm.set_shape("/meshcat/object/mujoco", "box", size,
                                 cm.material(COLOURS["mujoco"])))  # fmt: skip
        clips.append(cm.clip("/meshcat/object/mujoco", tl.t, poses,
                             scale=np.where(shown, 1.0, HIDDEN)))  # fmt: skip
    return cmds, clips


def _markers(src, robot) -> list[dict]:
    """Waypoints tried, the split point, each release point with its v* arrow."""
    cmds = []
    for k, (pos, status, _kind) in enumerate(src.waypoints):
        colour = COLOURS["waypoint_used"] if status == "used" else COLOURS["waypoint"]
        cmds += _sphere(f"/meshcat/waypoints/{k}", pos, 0.02, colour)
    if src.split_point is not None:
        cmds += _sphere("/meshcat/split_point", src.split_point, 0.015, COLOURS["split_point"])
    for k, p in enumerate(src.pivots):
        seg = src.segments[p.segment]
        q = seg.trajectory.sample([min(p.t_release - seg.t_start,
                                       float(seg.trajectory.duration))])[0][0]  # fmt: skip
        at = robot.plane_frame(q)[:3, 3]
        cmds += _sphere(f"/meshcat/release/{k}/point", at, 0.012, COLOURS["release"])
        cmds += arrow(f"/meshcat/release/{k}/v_star", at, p.v_release * ARROW_SECONDS,
                      COLOURS["release"])  # fmt: skip
    return cmds


def _sphere(path: str, at, radius: float, colour: int) -> list[dict]:
    return [cm.set_shape(path, "sphere", (radius,), cm.material(colour)),
            cm.set_transform(path, _translation(at))]  # fmt: skip


def frame_along(axis: int, direction) -> np.ndarray:
    """A rotation (3, 3) whose column ``axis`` is the unit vector of ``direction`` (3,)."""
    u = np.asarray(direction, float)
    u = u / np.linalg.norm(u)
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    a = np.cross(u, helper)
    a /= np.linalg.norm(a)
    b = np.cross(u, a)
    cols = [None, None, None]
    cols[axis], cols[(axis + 1) % 3], cols[(axis + 2) % 3] = u, a, b
    return np.column_stack(cols)


def arrow(path: str, start, vector, colour: int) -> list[dict]:
    """An arrow from ``start`` (3,) along ``vector`` (3,) m: a shaft and a cone head (none for
    a vector shorter than 1 mm)."""
    vector = np.asarray(vector, float)
    length = float(np.linalg.norm(vector))
    if not length > 1e-3:
        return []
    head = min(0.3 * length, 0.05)
    radius = max(0.004, 0.06 * head)
    mat = cm.material(colour)
    u = vector / length
    shaft = np.eye(4)
    shaft[:3, :3] = frame_along(2, u)
    shaft[:3, 3] = np.asarray(start, float) + u * (length - head) / 2.0
    tip = np.eye(4)
    tip[:3, :3] = frame_along(1, u)
    tip[:3, 3] = np.asarray(start, float) + u * (length - head / 2.0)
    return [cm.set_shape(f"{path}/shaft", "cylinder", (radius, length - head), mat),
            cm.set_transform(f"{path}/shaft", shaft),
            cm.set_shape(f"{path}/head", "cone", (2.5 * radius, head), mat),
            cm.set_transform(f"{path}/head", tip)]  # fmt: skip


def camera(src, tl, fov_deg: float = 40.0):
    """(position, target) of the camera, m, base frame: looking from the front right and
    above at the middle of the pivot path and the obstacles, far enough that they fit in a
    ``fov_deg`` view."""
    work = [tl.pivot_path] + [np.asarray(o.pose[:3, 3], float)[None] for o in src.obstacles]
    work = np.concatenate(work)
    target = (work.min(axis=0) + work.max(axis=0)) / 2.0
    radius = max(float(np.linalg.norm(work - target, axis=1).max()), 0.3) + 0.15
    dist = radius / math.sin(math.radians(fov_deg) / 2.0)
    view = np.array([1.3, -1.1, 0.75])
    return target + dist * view / np.linalg.norm(view), target
