"""A disk cache of the robot's thinned meshes (reading Baxter's ``.DAE`` files takes 3-5 s).

Used for a robot without shipped meshes (:mod:`jaxpivot.viewer._shipped_meshes`: Baxter's
ship in the wheel beside its robot file, so a fresh HOME needs no cache for it) or where the
shipped file does not match the installed URDF.

Off unless enabled: the command line turns it on (:func:`enable_mesh_cache`, the folder
``$JAXPIVOT_MESH_CACHE`` or ``~/.cache/jaxpivot/meshes``; ``JAXPIVOT_MESH_CACHE=off`` disables
it), as it does JAX's compilation cache; importing jaxpivot as a library never writes there.

An entry is one ``.npz`` file (no pickles) named by a hash of everything the parts depend on:
the URDF's path, size and modification time, the reduced model's frames (names, parents and
placements: the locked joint values show there), the clustering cell and this format's
version. A file that cannot be read is ignored (and rebuilt).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

_VERSION = 1
_DIR: Path | None = None


def enable_mesh_cache(where=None) -> Path | None:
    """Cache meshes in folder ``where`` (default: ``$JAXPIVOT_MESH_CACHE`` or
    ``~/.cache/jaxpivot/meshes``; ``"off"`` disables); returns the folder or None."""
    global _DIR
    if where is None:
        where = os.environ.get("JAXPIVOT_MESH_CACHE",
                               str(Path.home() / ".cache" / "jaxpivot" / "meshes"))  # fmt: skip
    if str(where).lower() in ("", "0", "off", "no", "none"):
        _DIR = None
        return None
    _DIR = Path(where)
    return _DIR


def disable_mesh_cache() -> None:
    global _DIR
    _DIR = None


def cache_key(robot, cell: float) -> str:
    """The hex digest naming ``robot``'s meshes at ``cell`` m."""
    h = hashlib.sha256()
    urdf = Path(robot.spec.urdf)
    st = urdf.stat()
    h.update(f"{_VERSION}|{urdf.resolve()}|{st.st_size}|{st.st_mtime_ns}|{cell!r}".encode())
    for f in robot.pin_model.frames:
        h.update(f"{f.name}|{f.parentJoint}|".encode())
        h.update(np.ascontiguousarray(f.placement.homogeneous, dtype="<f8").tobytes())
    return h.hexdigest()[:24]


def load(robot, cell: float):
    """The cached parts (a list of MeshPart field dicts) or None."""
    if _DIR is None:
        return None
    path = _DIR / f"{robot.name}-{cache_key(robot, cell)}.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            parts = []
            for i, m in enumerate(meta):
                mesh = m["kind"] == "mesh"
                parts.append({**m, "placement": z[f"pose{i}"], "size": tuple(m["size"]),
                              "rgba": tuple(m["rgba"]),
                              "vertices": z[f"v{i}"] if mesh else None,
                              "faces": z[f"f{i}"] if mesh else None})  # fmt: skip
            return parts
    except (OSError, KeyError, ValueError, TypeError):
        return None


def store(robot, cell: float, parts) -> Path | None:
    """Write ``parts`` (MeshPart s) to the cache (atomically); the file, or None when off or
    the folder cannot be written."""
    if _DIR is None:
        return None
    meta, arrays = [], {}
    for i, p in enumerate(parts):
        meta.append({"name": p.name, "joint": p.joint, "kind": p.kind,
                     "size": list(p.size), "rgba": list(p.rgba)})  # fmt: skip
        arrays[f"pose{i}"] = np.asarray(p.placement, float)
        if p.kind == "mesh":
            arrays[f"v{i}"], arrays[f"f{i}"] = p.vertices, p.faces
    path = _DIR / f"{robot.name}-{cache_key(robot, cell)}.npz"
    try:
        _DIR.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
        np.savez(tmp, meta=np.array(json.dumps(meta)), **arrays)
        os.replace(tmp, path)
    except OSError:
        return None
    return path
