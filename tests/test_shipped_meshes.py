"""Baxter's thinned meshes ship beside its robot file (issue 29, section 4): the viewer draws the
robot without reading a ``.DAE`` file, the shipped parts are the URDF's own on either arm, and a
file that does not match the robot (or cannot be read) is ignored in favour of the URDF."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from jaxpivot.arm.robot import load_robot, shared_robot
from jaxpivot.resources import robot_file
from jaxpivot.viewer import _mesh_cache, _shipped_meshes
from jaxpivot.viewer import meshes as M

CELL = M.DEFAULT_CELL


@pytest.fixture()
def no_urdf_meshes(monkeypatch):
    """Reading the URDF's meshes fails; the disk cache and the in-process cache are off."""
    calls = []

    def read(robot, cell=CELL):
        calls.append(cell)
        raise AssertionError("the .DAE meshes were read")

    monkeypatch.setattr(M, "read_parts", read)
    monkeypatch.setattr(M, "_CACHE", {})
    monkeypatch.setattr(_mesh_cache, "_DIR", None)
    return calls


def test_the_shipped_parts_are_the_urdfs_own():
    """Same parts, order, joints, shapes and colours as read from the URDF; vertices and faces
    identical; placements within 1e-12 m (a product of the same two poses). Fails when
    example-robot-data's Baxter changed: rerun tools/build_visual_meshes.py."""
    robot = shared_robot("baxter", "right")
    shipped = _shipped_meshes.load(robot, CELL)
    assert shipped is not None, ("robots/baxter/visual_meshes.npz does not match the installed "
                                 "URDF: rerun tools/build_visual_meshes.py")  # fmt: skip
    read = M.read_parts(robot, CELL)
    assert [p["name"] for p in shipped] == [p.name for p in read]
    for a, b in zip(shipped, read, strict=True):
        assert (a["joint"], a["kind"], a["rgba"]) == (b.joint, b.kind, b.rgba), b.name
        np.testing.assert_allclose(a["size"], b.size, rtol=1e-12, atol=0)
        np.testing.assert_allclose(a["placement"], b.placement, rtol=0, atol=1e-12)
        if b.kind == "mesh":
            assert np.array_equal(a["vertices"], b.vertices), b.name
            assert np.array_equal(a["faces"], b.faces) and a["faces"].dtype == np.uint32, b.name
    assert sum(len(p.vertices) for p in read if p.kind == "mesh") > 50_000


def test_either_arm_gets_its_parts_on_its_own_joints(no_urdf_meshes):
    for arm in ("right", "left"):
        robot = shared_robot("baxter", arm)
        meshes = M.robot_meshes(robot)
        on = {p.name: p.joint for p in meshes.parts}
        other = "left" if arm == "right" else "right"
        assert on[f"{arm}_upper_shoulder_0"] == meshes.joints[0]
        assert on[f"{arm}_wrist_0"] == meshes.joints[-1]
        assert on[f"{other}_wrist_0"] == 0 and on["pedestal_0"] == 0
        assert meshes.floor_z < -0.5
    assert no_urdf_meshes == []


def _copy_robot(tmp_path):
    """A copy of the shipped Baxter folder (robot file + meshes) and its robot file path."""
    src = robot_file("baxter").parent
    dst = tmp_path / "baxter"
    dst.mkdir()
    for name in ("robot.toml", _shipped_meshes.FILE_NAME):
        shutil.copy(src / name, dst / name)
    return dst / "robot.toml"


def _rewrite(path, change):
    """Rewrite the npz file ``path`` with ``change(meta dict)`` applied to its meta."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("meta")))
    change(meta)
    np.savez(path, meta=np.array(json.dumps(meta)), **arrays)


@pytest.mark.parametrize("spoil", ["cell", "urdf", "mesh size", "link", "garbage", "missing"])
def test_a_file_that_does_not_fit_the_robot_is_ignored(tmp_path, spoil, no_urdf_meshes,
                                                       monkeypatch):  # fmt: skip
    toml = _copy_robot(tmp_path)
    path = toml.parent / _shipped_meshes.FILE_NAME
    robot = load_robot(toml)
    assert _shipped_meshes.load(robot, CELL) is not None  # the copy as shipped fits
    if spoil == "cell":
        _rewrite(path, lambda m: m["signature"].update(cell=0.004))
    elif spoil == "urdf":
        _rewrite(path, lambda m: m["signature"].update(urdf_sha256="0" * 64))
    elif spoil == "mesh size":
        _rewrite(path, lambda m: m["signature"]["meshes"][0].__setitem__(1, 12345))
    elif spoil == "link":
        _rewrite(path, lambda m: m["parts"][0].update(link="no_such_link"))
    elif spoil == "garbage":
        path.write_bytes(b"not an npz")
    else:
        path.unlink()
    assert _shipped_meshes.load(robot, CELL) is None
    part = M.MeshPart("tri", 0, np.eye(4), "mesh", (), np.eye(3, dtype=np.float32),
                      np.array([[0, 1, 2]], np.uint32), (0.5, 0.1, 0.1, 1.0))  # fmt: skip
    monkeypatch.setattr(M, "read_parts", lambda r, c: no_urdf_meshes.append(c) or [part])
    meshes = M.robot_meshes(robot)  # the fallback: the URDF's meshes
    assert no_urdf_meshes == [CELL] and [p.name for p in meshes.parts] == ["tri"]


def test_another_cell_is_not_served_from_the_file(no_urdf_meshes):
    robot = shared_robot("baxter", "right")
    assert _shipped_meshes.load(robot, 0.01) is None
    assert _shipped_meshes.load(robot, CELL) is not None


def test_the_file_says_where_the_meshes_come_from_and_their_licence():
    path = robot_file("baxter").parent / _shipped_meshes.FILE_NAME
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
    text = meta["provenance"]
    for words in ("example-robot-data", "baxter_description", "Rethink Robotics",
                  "Redistribution and use in source and binary forms", "build_visual_meshes"):
        assert words in text, words
    licence = (path.parent / "visual_meshes_LICENSE.txt").read_text()
    assert "Rethink Robotics" in licence and "THIS SOFTWARE IS PROVIDED" in licence
