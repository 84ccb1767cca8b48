"""The robot as the viewer draws it: its visual meshes and primitives, grouped by moving joint.

:func:`robot_meshes` reads the URDF's ``<visual>`` geometry (Pinocchio ``VISUAL``; coal reads
Baxter's ``.DAE`` meshes through assimp) onto the robot's reduced one-arm model, so every part
hangs either on one of the arm's joints or on the base (the locked joints, the other arm and
the fingers at the robot file's values). The meshes are thinned by vertex clustering on a grid
of ``cell`` m (5 mm: Baxter's 234 000 vertices become about 63 000), which keeps the page a
few MB; three.js computes the normals in the browser.

Frames: a part's ``placement`` is in its joint's frame (``joint`` > 0) or in the base frame
(``joint`` == 0, drawn once). :meth:`RobotMeshes.joint_poses` gives the arm's joint frames in
the base frame for joint vectors q. Lengths in m.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

DEFAULT_CELL = 0.005
"""Vertex-clustering grid of the drawn meshes, m."""


@dataclasses.dataclass(frozen=True, eq=False)
class MeshPart:
    """One visual element of the robot.

    Attributes:
        name: the URDF's geometry name (e.g. ``right_upper_elbow_0``).
        joint: index of the reduced model's joint it moves with (0: fixed to the base).
        placement: (4, 4) pose in that joint's frame (base frame for joint 0), m.
        kind: ``"mesh"``, ``"box"``, ``"cylinder"`` (along local z) or ``"sphere"``.
        size: box edge lengths (3,), (radius, length) of a cylinder, (radius,) of a sphere,
            m; empty for a mesh.
        vertices: (V, 3) float32 m in the part's frame; faces: (F, 3) uint32 (meshes only).
        rgba: colour and opacity from the URDF, each in [0, 1], (4,).
    """

    name: str
    joint: int
    placement: np.ndarray
    kind: str
    size: tuple[float, ...]
    vertices: np.ndarray | None
    faces: np.ndarray | None
    rgba: tuple[float, float, float, float]


@dataclasses.dataclass(frozen=True, eq=False)
class RobotMeshes:
    """The robot's visual parts and the model that places them.

    Attributes:
        parts: the :class:`MeshPart` s.
        joints: the arm's joint indices in the reduced model (base to tip), those parts move with.
        floor_z: the lowest point of the fixed parts in the base frame, m (where the floor is).
        model: the reduced Pinocchio model (shared with the robot; not modified).
    """

    parts: tuple[MeshPart, ...]
    joints: tuple[int, ...]
    floor_z: float
    model: Any

    def joint_poses(self, q) -> np.ndarray:
        """The arm joints' frames in the base frame, (M, J, 4, 4) m, for q (M, n) rad."""
        import pinocchio as pin

        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        data = self.model.createData()
        out = np.empty((len(q), len(self.joints), 4, 4))
        for i, qi in enumerate(q):
            pin.forwardKinematics(self.model, data, qi)
            for k, j in enumerate(self.joints):
                out[i, k] = data.oMi[j].homogeneous
        return out


_CACHE: dict = {}


def robot_meshes(robot, *, cell: float = DEFAULT_CELL) -> RobotMeshes:
    """The visual parts of ``robot`` (a :class:`jaxpivot.arm.robot.Robot`), meshes thinned on a
    ``cell`` m grid; built once per (robot, cell) in a process (reading Baxter's meshes takes
    3-5 s): from the parts shipped beside the robot file where they match it
    (:mod:`jaxpivot.viewer._shipped_meshes`), else from the disk cache where the command line
    enabled it (:mod:`jaxpivot.viewer._mesh_cache`), else from the URDF."""
    key = (id(robot), float(cell))
    if key not in _CACHE:
        _CACHE[key] = (robot, _build(robot, float(cell)))  # the robot kept alive with its id
    return _CACHE[key][1]


def _build(robot, cell: float) -> RobotMeshes:
    from jaxpivot.viewer import _mesh_cache, _shipped_meshes

    model = robot.pin_model
    found = _shipped_meshes.load(robot, cell)
    if found is None:
        found = _mesh_cache.load(robot, cell)
    if found is not None:
        parts = [MeshPart(**fields) for fields in found]
    else:
        parts = read_parts(robot, cell)
        _mesh_cache.store(robot, cell, parts)
    joints = tuple(int(model.getJointId(n)) for n in robot.joint_names)
    fixed = [p for p in parts if p.joint == 0]
    floor = min((_lowest(p) for p in fixed), default=0.0)
    return RobotMeshes(tuple(parts), joints, float(floor), model)


def read_parts(robot, cell: float = DEFAULT_CELL) -> list[MeshPart]:
    """The robot's visual parts read from its URDF (no cache), meshes thinned on ``cell`` m."""
    return [p for _, _, p in read_linked_parts(robot, cell)]


def read_linked_parts(robot, cell: float = DEFAULT_CELL) -> list[tuple[str, np.ndarray, MeshPart]]:
    """The robot's visual parts read from its URDF, each as (its URDF link's name, its pose in
    that link's frame (4, 4) m, the part on the robot's reduced model)."""
    import pinocchio as pin

    spec, model = robot.spec, robot.pin_model
    geom = pin.buildGeomFromUrdf(model, str(spec.urdf), pin.VISUAL,
                                 package_dirs=[str(p) for p in spec.package_dirs])  # fmt: skip
    out = []
    for g in geom.geometryObjects:
        part = _part(g, cell)
        if part is not None:
            frame = model.frames[g.parentFrame]
            local = np.linalg.inv(frame.placement.homogeneous) @ g.placement.homogeneous
            out.append((str(frame.name), local, part))
    return out


def _part(g, cell: float) -> MeshPart | None:
    """A GeometryObject as a :class:`MeshPart` (None for a shape the viewer does not draw)."""
    import coal

    shape = g.geometry
    rgba = tuple(float(c) for c in np.clip(np.asarray(g.meshColor, float), 0.0, 1.0))
    base = dict(name=str(g.name), joint=int(g.parentJoint), placement=g.placement.homogeneous,
                rgba=rgba, vertices=None, faces=None)  # fmt: skip
    scale = np.asarray(g.meshScale, float)
    if isinstance(shape, coal.BVHModelBase):
        v = np.asarray(shape.vertices(), float) * scale
        f = np.array([[t[0], t[1], t[2]] for t in (shape.tri_indices(i)
                                                  for i in range(shape.num_tris))],
                     dtype=np.int64).reshape(-1, 3)  # fmt: skip
        v, f = cluster_vertices(v, f, cell)
        if len(f) == 0:
            return None
        return MeshPart(kind="mesh", size=(), **{**base, "vertices": v.astype(np.float32),
                                                 "faces": f.astype(np.uint32)})  # fmt: skip
    if isinstance(shape, coal.Box):
        return MeshPart(kind="box", size=tuple(2.0 * np.asarray(shape.halfSide, float)), **base)
    if isinstance(shape, coal.Cylinder):
        return MeshPart(kind="cylinder", size=(float(shape.radius), 2.0 * float(shape.halfLength)),
                        **base)  # fmt: skip
    if isinstance(shape, coal.Sphere):
        return MeshPart(kind="sphere", size=(float(shape.radius),), **base)
    return None


def _lowest(p: MeshPart) -> float:
    """The lowest z of a fixed part in the base frame, m (its centre for a primitive)."""
    R, t = p.placement[:3, :3], p.placement[:3, 3]
    if p.vertices is None:
        return float(t[2])
    return float((p.vertices.astype(float) @ R.T + t)[:, 2].min())


def cluster_vertices(vertices, faces, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Thin a triangle mesh by vertex clustering on a grid of ``cell`` m.

    The vertices in one grid cell merge into their mean; triangles that lose a corner are
    dropped, and so are repeated ones. Returns (vertices (V', 3), faces (F', 3)), the
    vertices all used. ``cell`` <= 0 returns the mesh unchanged.
    """
    v = np.asarray(vertices, float).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    if cell <= 0.0 or len(v) == 0:
        return v, f
    _, inv = np.unique(np.floor(v / cell).astype(np.int64), axis=0, return_inverse=True)
    inv = inv.ravel()
    count = np.bincount(inv)
    merged = np.stack([np.bincount(inv, weights=v[:, k]) for k in range(3)], axis=1)
    merged /= count[:, None]
    nf = inv[f]
    nf = nf[(nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])]
    _, keep = np.unique(np.sort(nf, axis=1), axis=0, return_index=True)
    nf = nf[np.sort(keep)]
    used = np.unique(nf)
    remap = np.full(len(merged), -1, np.int64)
    remap[used] = np.arange(len(used))
    return merged[used], remap[nf]
