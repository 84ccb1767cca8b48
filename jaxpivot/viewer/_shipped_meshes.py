"""The robot's thinned meshes shipped beside its robot file: ``<robot folder>/visual_meshes.npz``.

Reading Baxter's ``.DAE`` meshes through assimp and thinning them takes 3-5 s, the largest part
of a cold ``jaxpivot plan`` from an empty HOME (issue 29). The thinned parts are the same for
every arm and every locked joint value, so they are kept per URDF link: each part's pose in its
link's frame, which :func:`load` places on the robot's reduced model (the link frame's joint and
placement, as Pinocchio's ``buildGeomFromUrdf`` does).

A file is used only where its signature matches the installed robot (:func:`signature`): the
format version, the clustering cell, the SHA-256 of the URDF's bytes and the size of every mesh
file the URDF's visuals name. Anything else (another URDF or example-robot-data version, a mesh
replaced, another cell, a link the model lacks, an unreadable file) reads as no file, and the
viewer reads the meshes as before (:func:`jaxpivot.viewer.meshes.read_parts`).

Format (``numpy.savez_compressed``, no pickles): ``meta``, a JSON string holding ``version``,
``cell`` (m), ``signature``, ``provenance`` (where the meshes come from and their licence) and
``parts`` (per part: name, link, kind, size, rgba); ``local<i>`` (4, 4) float64, part i's pose in
its link's frame, m; ``v<i>`` (V, 3) float32 vertices, m, and ``f<i>`` (F, 3) faces (uint16 where
the part has fewer than 65536 vertices, else uint32) for mesh parts.

``tools/build_visual_meshes.py`` writes the file (:func:`write`).
"""

from __future__ import annotations

import hashlib
import json
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

VERSION = 1
FILE_NAME = "visual_meshes.npz"
"""The file's name in a robot folder (beside ``robot.toml``)."""


def shipped_file(robot) -> Path:
    """Where ``robot``'s shipped meshes lie: beside its robot file."""
    return Path(robot.spec.source).parent / FILE_NAME


def _mesh_files(spec) -> list[Path | None]:
    """The mesh files the URDF's ``<visual>`` elements name, resolved like Pinocchio's
    ``package://`` URIs against ``spec.package_dirs`` (None for one found nowhere)."""
    root = ET.parse(spec.urdf).getroot()
    names = sorted({m.get("filename", "") for m in root.iterfind(".//visual/geometry/mesh")})
    out = []
    for name in names:
        rel = name.removeprefix("package://")
        candidates = ([Path(d) / rel for d in spec.package_dirs] if name != rel
                      else [Path(spec.urdf).parent / rel])  # fmt: skip
        out.append(next((c for c in candidates if c.is_file()), None))
    return out


def signature(robot, cell: float) -> dict:
    """What the thinned parts of ``robot`` at ``cell`` m depend on (JSON-compatible)."""
    spec = robot.spec
    meshes = [None if p is None else [p.name, p.stat().st_size] for p in _mesh_files(spec)]
    return {"version": VERSION, "cell": float(cell),
            "urdf_sha256": hashlib.sha256(Path(spec.urdf).read_bytes()).hexdigest(),
            "meshes": meshes}  # fmt: skip


def load(robot, cell: float) -> list[dict] | None:
    """The shipped parts of ``robot`` at ``cell`` m placed on its reduced model (a list of
    :class:`jaxpivot.viewer.meshes.MeshPart` field dicts), or None where there is no file,
    it cannot be read or its signature does not match."""
    path = shipped_file(robot)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if meta.get("signature") != signature(robot, cell):
                return None
            return [_placed(robot.pin_model, m, z, i) for i, m in enumerate(meta["parts"])]
    except (OSError, KeyError, ValueError, TypeError, ET.ParseError):
        return None


def _placed(model, m: dict, z, i: int) -> dict:
    """Part ``i`` of the file on ``model``: its link frame's joint and placement."""
    fid = model.getFrameId(m["link"])
    if fid >= len(model.frames):
        raise KeyError(f"no frame {m['link']!r} in the robot's model")
    frame = model.frames[fid]
    mesh = m["kind"] == "mesh"
    return {"name": m["name"], "joint": int(frame.parentJoint), "kind": m["kind"],
            "placement": frame.placement.homogeneous @ z[f"local{i}"],
            "size": tuple(m["size"]), "rgba": tuple(m["rgba"]),
            "vertices": z[f"v{i}"] if mesh else None,
            "faces": z[f"f{i}"].astype(np.uint32) if mesh else None}  # fmt: skip


def write(robot, path, cell: float, linked_parts, provenance: str) -> Path:
    """Write the file ``path`` (atomically) for ``robot``'s parts thinned on ``cell`` m,
    ``linked_parts`` as :func:`jaxpivot.viewer.meshes.read_linked_parts` gives them, with
    ``provenance`` (a text: source, version, licence); returns the path."""
    meta, arrays = [], {}
    for i, (link, local, p) in enumerate(linked_parts):
        meta.append({"name": p.name, "link": link, "kind": p.kind, "size": list(p.size),
                     "rgba": list(p.rgba)})  # fmt: skip
        arrays[f"local{i}"] = np.asarray(local, np.float64)
        if p.kind == "mesh":
            small = len(p.vertices) < 2**16
            arrays[f"v{i}"] = np.asarray(p.vertices, np.float32)
            arrays[f"f{i}"] = np.asarray(p.faces, np.uint16 if small else np.uint32)
    doc = {"version": VERSION, "cell": float(cell), "signature": signature(robot, cell),
           "provenance": provenance, "parts": meta}  # fmt: skip
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    np.savez_compressed(tmp, meta=np.array(json.dumps(doc, indent=1)), **arrays)
    os.replace(tmp, path)
    return path
