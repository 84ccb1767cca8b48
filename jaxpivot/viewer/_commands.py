"""MeshCat drawing commands, built without a MeshCat server.

The page embeds MeshCat's viewer (``meshcat/viewer/dist/main.min.js``: three.js, its loaders and
the dat.GUI controls) and feeds it the commands its websocket would carry: msgpack maps
``set_object`` / ``set_transform`` / ``set_property`` / ``set_animation``. This module writes
them with MeshCat's own geometry and material classes (``meshcat.geometry``) and
``umsgpack``; typed arrays travel as msgpack extensions (MeshCat's codes), so meshes and
animation keys are binary. Poses are (4, 4) homogeneous matrices, m; colours 0xRRGGBB.
"""

from __future__ import annotations

import numpy as np

_FLOAT32, _UINT32 = 0x17, 0x16  # MeshCat's msgpack extension codes for typed arrays


def meshcat_module():
    """The ``meshcat`` package, imported without the DeprecationWarning its server module
    raises on import (pyzmq's old event loop; the viewer never starts that server)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.commands
        import meshcat.geometry
        import meshcat.path
    return meshcat


def _ext(a: np.ndarray, code: int, dtype: str):
    import umsgpack

    return umsgpack.Ext(code, np.ascontiguousarray(a, dtype=dtype).tobytes())


def _attribute(a: np.ndarray, item: int, code: int = _FLOAT32, dtype: str = "<f4") -> dict:
    return {"itemSize": item, "type": "Float32Array" if code == _FLOAT32 else "Uint32Array",
            "array": _ext(np.asarray(a).ravel(), code, dtype), "normalized": False}  # fmt: skip


def pack(command: dict) -> bytes:
    """One command as msgpack bytes (what ``viewer.handle_command_bytearray`` takes)."""
    import umsgpack

    return umsgpack.packb(command)


def material(color: int, *, opacity: float = 1.0, kind: str = "phong"):
    """A MeshCat material: ``"phong"`` (lit surfaces) or ``"line"``."""
    g = meshcat_module().geometry

    if kind == "line":
        return g.LineBasicMaterial(color=int(color))
    return g.MeshPhongMaterial(color=int(color), opacity=float(opacity), reflectivity=0.3)


def _object_command(path: str, obj) -> dict:
    mc = meshcat_module()
    return mc.commands.SetObject(obj, path=mc.path.Path(tuple(p for p in path.split("/") if p))
                                 ).lower()  # fmt: skip


def set_mesh(path: str, vertices, faces, mat) -> dict:
    """A triangle mesh (vertices (V, 3) m, faces (F, 3) indices) at ``path``; three.js adds
    the normals in the page."""
    g = meshcat_module().geometry

    class _Indexed(g.Geometry):
        def lower(self, object_data):
            return {"uuid": self.uuid, "type": "BufferGeometry",
                    "data": {"attributes": {"position": _attribute(vertices, 3)},
                             "index": _attribute(faces, 1, _UINT32, "<u4")}}  # fmt: skip

    return _object_command(path, g.Mesh(_Indexed(), mat))


def set_shape(path: str, kind: str, size, mat) -> dict:
    """A primitive at ``path``: ``"box"`` (edge lengths (3,)), ``"sphere"`` (radius,),
    ``"cylinder"`` (radius, length) along the local z axis, ``"cone"`` (radius, length) along
    local y with its tip at +y."""
    g = meshcat_module().geometry

    if kind == "box":
        geom = g.Box([float(s) for s in size])
    elif kind == "sphere":
        geom = g.Sphere(float(size[0]))
    elif kind == "cylinder":
        geom = _ZCylinder(float(size[1]), float(size[0]))
    elif kind == "cone":
        geom = g.Cylinder(float(size[1]), radiusTop=0.0, radiusBottom=float(size[0]))
    else:
        raise ValueError(f"unknown shape kind {kind!r}")
    return _object_command(path, g.Mesh(geom, mat))


def _ZCylinder(length: float, radius: float):
    """three.js cylinders run along y; this one runs along z (URDF and scene convention)."""
    g = meshcat_module().geometry

    class ZCylinder(g.Cylinder):
        def intrinsic_transform(self):  # flattened row-major, read column-major: R_x(+90 deg)
            return np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]]).T

    return ZCylinder(length, radius)


def set_line(path: str, points, color: int) -> dict:
    """A polyline through ``points`` (N, 3) m at ``path``."""
    g = meshcat_module().geometry

    class _Points(g.Geometry):
        def lower(self, object_data):
            return {"uuid": self.uuid, "type": "BufferGeometry",
                    "data": {"attributes": {"position": _attribute(points, 3)}}}  # fmt: skip

    return _object_command(path, g.Line(_Points(), material(color, kind="line")))


def set_transform(path: str, pose) -> dict:
    """Place the node at ``path`` at ``pose`` (4, 4) in its parent's frame."""
    return {"type": "set_transform", "path": path,
            "matrix": _ext(np.asarray(pose, float).T.ravel(), _FLOAT32, "<f4")}  # fmt: skip


def set_property(path: str, key: str, value) -> dict:
    return {"type": "set_property", "path": path, "property": key, "value": value}


def quaternions(R) -> np.ndarray:
    """Rotation matrices (M, 3, 3) as three.js quaternions (x, y, z, w), (M, 4), with signs
    kept continuous from one key to the next."""
    import pinocchio as pin

    out = np.array([pin.Quaternion(np.asarray(r, float)).coeffs() for r in R])
    for i in range(1, len(out)):
        if out[i] @ out[i - 1] < 0.0:
            out[i] = -out[i]
    return out


def clip(path: str, t, poses, scale=None) -> dict:
    """One node's animation: ``poses`` (M, 4, 4) at times ``t`` (M,) s, and optionally a
    uniform ``scale`` (M,) (0 hides the node)."""
    t = np.asarray(t, float)
    poses = np.asarray(poses, float)
    tracks = [{"name": ".position", "type": "vector3", "times": _ext(t, _FLOAT32, "<f4"),
               "values": _ext(poses[:, :3, 3], _FLOAT32, "<f4")},
              {"name": ".quaternion", "type": "quaternion", "times": _ext(t, _FLOAT32, "<f4"),
               "values": _ext(quaternions(poses[:, :3, :3]), _FLOAT32, "<f4")}]  # fmt: skip
    if scale is not None:
        s = np.repeat(np.asarray(scale, float)[:, None], 3, axis=1)
        tracks.append({"name": ".scale", "type": "vector3", "times": _ext(t, _FLOAT32, "<f4"),
                       "values": _ext(s, _FLOAT32, "<f4")})  # fmt: skip
    return {"path": path, "clip": {"fps": 1.0, "name": "default", "tracks": tracks}}


def set_animation(clips: list[dict], *, play: bool = True) -> dict:
    """The animation of all the ``clips`` (one per node), looping."""
    return {"type": "set_animation", "animations": clips,
            "options": {"play": bool(play), "repetitions": float("inf")}, "path": ""}  # fmt: skip
