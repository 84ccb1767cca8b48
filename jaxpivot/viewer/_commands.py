"""MeshCat drawing commands, built without a MeshCat server.

The page embeds MeshCat's viewer (``meshcat/viewer/dist/main.min.js``: three.js, its loaders and
the dat.GUI controls) and feeds it the commands its websocket would carry: msgpack maps
``set_object`` / ``set_transform`` / ``set_property`` / ``set_animation``. This module writes
them in the form MeshCat's messages have (three.js's JSON object format, version 4.5:
geometries, materials and the object by uuid) with ``umsgpack``, without importing the
``meshcat`` package (its server side costs ~0.2 s to import; tests/test_viewer.py checks the
commands against MeshCat's own classes); typed arrays travel as msgpack extensions
(MeshCat's codes), so meshes and animation keys are binary. Poses are (4, 4) homogeneous
matrices, m; colours 0xRRGGBB.
"""

from __future__ import annotations

import importlib.util
import uuid
from pathlib import Path

import numpy as np

_FLOAT32, _UINT32 = 0x17, 0x16  # MeshCat's msgpack extension codes for typed arrays


def viewer_assets() -> Path:
    """MeshCat's viewer folder (``viewer/dist/main.min.js``), found without importing the
    ``meshcat`` package (its ``__init__`` starts on its server side: IPython, tornado, zmq)."""
    spec = importlib.util.find_spec("meshcat")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("the replay page needs the 'meshcat' package (a dependency "
                                  "of jaxpivot): pip install meshcat")  # fmt: skip
    return Path(spec.submodule_search_locations[0]) / "viewer"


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


def _uuid() -> str:
    """A random uuid (version 4: unlike MeshCat's version 1, it holds no MAC address of the
    machine that wrote the page)."""
    return str(uuid.uuid4())


def material(color: int, *, opacity: float = 1.0, kind: str = "phong") -> dict:
    """A three.js material in its JSON form: ``"phong"`` (lit surfaces, both sides drawn) or
    ``"line"``; transparent where ``opacity`` < 1."""
    line = kind == "line"
    return {"uuid": _uuid(), "type": "LineBasicMaterial" if line else "MeshPhongMaterial",
            "color": int(color), "reflectivity": 0.5 if line else 0.3, "side": 2,
            "transparent": float(opacity) != 1.0, "opacity": float(opacity),
            "linewidth": 1.0, "vertexColors": 0, "wireframe": False,
            "wireframeLinewidth": 1.0}  # fmt: skip


def _set_object(path: str, kind: str, geometry: dict, mat: dict, matrix=None) -> dict:
    """A ``set_object`` command: one three.js object (``"Mesh"`` or ``"Line"``) of
    ``geometry`` and ``mat`` at ``path``, its own transform ``matrix`` ((4, 4), default the
    identity) flattened row by row (three.js reads the 16 numbers column by column)."""
    geometry = {"uuid": _uuid(), **geometry}
    flat = np.eye(4) if matrix is None else np.asarray(matrix, float)
    obj = {"uuid": _uuid(), "type": kind, "geometry": geometry["uuid"], "material": mat["uuid"],
           "matrix": [float(x) for x in flat.ravel()]}
    return {"type": "set_object", "path": path,
            "object": {"metadata": {"version": 4.5, "type": "Object"},
                       "geometries": [geometry], "materials": [mat], "object": obj}}  # fmt: skip


def set_mesh(path: str, vertices, faces, mat: dict) -> dict:
    """A triangle mesh (vertices (V, 3) m, faces (F, 3) indices) at ``path``; three.js adds
    the normals in the page."""
    data = {"attributes": {"position": _attribute(vertices, 3)},
            "index": _attribute(faces, 1, _UINT32, "<u4")}
    return _set_object(path, "Mesh", {"type": "BufferGeometry", "data": data}, mat)


# three.js cylinders run along y; a "cylinder" runs along z (URDF and scene convention): the
# object's matrix R_x(+90 deg), flattened row by row and read column by column
_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]]).T


def set_shape(path: str, kind: str, size, mat: dict) -> dict:
    """A primitive at ``path``: ``"box"`` (edge lengths (3,)), ``"sphere"`` (radius,),
    ``"cylinder"`` (radius, length) along the local z axis, ``"cone"`` (radius, length) along
    local y with its tip at +y."""
    size = [float(s) for s in size]
    matrix = None
    if kind == "box":
        geom = {"type": "BoxGeometry", "width": size[0], "height": size[1], "depth": size[2]}
    elif kind == "sphere":
        geom = {"type": "SphereGeometry", "radius": size[0], "widthSegments": 20,
                "heightSegments": 20}  # fmt: skip
    elif kind in ("cylinder", "cone"):
        top = size[0] if kind == "cylinder" else 0.0
        geom = {"type": "CylinderGeometry", "radiusTop": top, "radiusBottom": size[0],
                "height": size[1], "radialSegments": 50}  # fmt: skip
        matrix = _Y_TO_Z if kind == "cylinder" else None
    else:
        raise ValueError(f"unknown shape kind {kind!r}")
    return _set_object(path, "Mesh", geom, mat, matrix)


def set_line(path: str, points, color: int) -> dict:
    """A polyline through ``points`` (N, 3) m at ``path``."""
    geom = {"type": "BufferGeometry", "data": {"attributes": {"position": _attribute(points, 3)}}}
    return _set_object(path, "Line", geom, material(color, kind="line"))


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
