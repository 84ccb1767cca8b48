"""Scene files: the three experiment scenes load; malformed files raise SceneFileError naming
the key."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxpivot.errors import SceneFileError
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.resources import scenes_dir
from jaxpivot.task.poses import pose_from_xyz_rpy, rpy_to_matrix
from jaxpivot.task.scene import load_scene

MINIMAL = """
theta0_deg = 10.0
theta_d_deg = 0.0
[robot]
name = "baxter"
arm = "right"
[[obstacles]]
name = "table"
type = "box"
size = [0.8, 1.2, 0.05]
position = [0.8, -0.3, -0.25]
[[obstacles]]
name = "cup"
type = "cylinder"
radius = 0.04
length = 0.1
position = [0.7, -0.5, -0.17]
rpy_deg = [0.0, 90.0, 0.0]
[object]
preset = "paper"
mass = 0.03
[object.shape]
length = 0.2
width = 0.02
thickness = 0.01
back = 0.02
[start]
q_deg = [0, -30, 0, 60, 0, 60, 0]
[goal]
position = [0.75, -0.45, 0.05]
rpy_deg = [-90.0, 0.0, 180.0]
[planner]
time_limit = 0.5
seed = 3
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("name", ["exp1", "exp2", "exp3"])
def test_experiment_scenes_load(name):
    s = load_scene(name)
    assert s.path == scenes_dir() / f"{name}.toml"
    assert s.robot == "baxter" and s.arm == "right"
    assert s.integration.h == pytest.approx(0.3)
    assert s.integration.cos_phi_range == (0.5, 1.0)
    assert s.goal.q is not None or s.goal.pose.shape == (4, 4)
    expected = {"exp1": (6, 0), "exp2": (24, 0), "exp3": (70, 90)}[name]
    assert (s.theta0, s.theta_d) == pytest.approx(tuple(math.radians(v) for v in expected))


def test_experiment_scene_paths():
    assert load_scene("exp1").planner.path == "cartesian_line"
    assert load_scene("exp2").planner.path == "rrt"


def test_minimal_scene_in_si_units(tmp_path):
    s = load_scene(write(tmp_path, MINIMAL))
    assert s.name == "s"
    assert s.theta0 == pytest.approx(math.radians(10))
    assert s.start.q == pytest.approx(np.radians([0, -30, 0, 60, 0, 60, 0]))
    assert s.start.pose is None
    np.testing.assert_allclose(s.goal.pose[:3, 3], [0.75, -0.45, 0.05])
    np.testing.assert_allclose(s.goal.pose[:3, :3], rpy_to_matrix(np.radians([-90, 0, 180])))
    box, cyl = s.obstacles
    assert box.kind == "box" and box.size.tolist() == [0.8, 1.2, 0.05]
    assert cyl.kind == "cylinder" and cyl.radius == 0.04 and cyl.length == 0.1
    # rpy (0, 90, 0) = R_y(90 deg): the cylinder's local z axis points along base +x
    np.testing.assert_allclose(cyl.pose[:3, 2], [1, 0, 0], atol=1e-12)
    assert s.object.params == ObjectParams.paper().replace(mass=0.03)
    assert s.object.back == 0.02
    assert s.planner.seed == 3 and s.planner.time_limit == 0.5 and s.planner.path == "rrt"
    assert s.integration.delta == pytest.approx(0.05, abs=1e-4)
    with pytest.raises(ValueError):
        s.start.q[0] = 1.0  # read-only arrays


def test_rpy_convention():
    # yaw 90 deg maps x to y; fixed-axis order R = Rz Ry Rx
    R = rpy_to_matrix([0, 0, math.pi / 2])
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    r, p, y = 0.3, -0.4, 1.1
    Rx = rpy_to_matrix([r, 0, 0])
    Ry = rpy_to_matrix([0, p, 0])
    Rz = rpy_to_matrix([0, 0, y])
    np.testing.assert_allclose(rpy_to_matrix([r, p, y]), Rz @ Ry @ Rx, atol=1e-12)
    T = pose_from_xyz_rpy([1, 2, 3], [r, p, y])
    assert T[:3, 3].tolist() == [1, 2, 3] and T[3].tolist() == [0, 0, 0, 1]


@pytest.mark.parametrize(
    "old, new, words",
    [
        ("theta0_deg = 10.0", "theta0 = 0.17", ["theta0", "theta0_deg", "degrees"]),
        ("theta_d_deg = 0.0", "theta_d_rad = 0.0", ["theta_d_rad", "theta_d_deg"]),
        ("[planner]\n", "[planner]\ntime_limt = 2.0\n",
         ["time_limt", "did you mean", "time_limit"]),
        ('radius = 0.04', 'radius = 0.04\nradis = 0.1', ["radis", "obstacles[1]", "'cup'"]),
        ("q_deg = [0, -30, 0, 60, 0, 60, 0]", "q = [0, -0.5, 0, 1, 0, 1, 0]", ["'q'", "q_deg"]),
        ("[object]\n", "[object]\ncolour = 1\n", ["colour", "object"]),
    ],
)
def test_unknown_key_names_it(tmp_path, old, new, words):
    p = write(tmp_path, MINIMAL.replace(old, new, 1))
    with pytest.raises(SceneFileError) as e:
        load_scene(p)
    msg = str(e.value)
    assert str(p) in msg
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize(
    "old, key",
    [
        ("theta_d_deg = 0.0\n", "theta_d_deg"),
        ('[robot]\nname = "baxter"\narm = "right"\n', "robot"),
        ("thickness = 0.01\n", "thickness"),
        ('size = [0.8, 1.2, 0.05]\n', "size"),
        ("position = [0.75, -0.45, 0.05]\n", "position"),
    ],
)
def test_missing_field_names_it(tmp_path, old, key):
    assert old in MINIMAL
    with pytest.raises(SceneFileError, match=f"missing required key '{key}'"):
        load_scene(write(tmp_path, MINIMAL.replace(old, "", 1)))


@pytest.mark.parametrize(
    "old, new, key",
    [
        ("theta0_deg = 10.0", "theta0_deg = 1.5708", "theta0_deg"),  # pi/2 in rad
        ("rpy_deg = [-90.0, 0.0, 180.0]", "rpy_deg = [-1.5708, 0.0, 3.1416]", "rpy_deg"),
        ("q_deg = [0, -30, 0, 60, 0, 60, 0]", "q_deg = [0, -0.52, 0, 1.05, 0, 1.05, 0]",
         "q_deg"),
        ("theta0_deg = 10.0", "theta0_deg = 400.0", "theta0_deg"),
    ],
)
def test_wrong_unit_names_key(tmp_path, old, new, key):
    with pytest.raises(SceneFileError, match=key):
        load_scene(write(tmp_path, MINIMAL.replace(old, new, 1)))


def test_small_degree_values_are_not_flagged(tmp_path):
    # 6 deg and 2.86 deg are plausible degree values (the paper's theta0 and tolerance)
    text = MINIMAL.replace("theta0_deg = 10.0", "theta0_deg = 6.0") + "[integration]\n" \
        "delta_deg = 2.86\n"
    s = load_scene(write(tmp_path, text))
    assert s.theta0 == pytest.approx(math.radians(6))


@pytest.mark.parametrize(
    "old, new, words",
    [
        ('type = "box"', 'type = "sphere"', ["type", "sphere"]),
        ('preset = "paper"', 'preset = "papr"', ["preset", "papr"]),
        ("seed = 3", "seed = 0", ["seed"]),
        ("[planner]\n", '[planner]\npath = "prm"\n', ["path", "prm"]),
        ("time_limit = 0.5", "time_limit = -1", ["time_limit"]),
        ("[goal]\n", "[goal]\nq_deg = [0, 0, 0, 0, 0, 0, 0]\n", ["either"]),
        ("mass = 0.03", "mass = \"heavy\"", ["mass"]),
        ("[[obstacles]]\nname = \"cup\"", "[[obstacles]]\nname = \"table\"", ["duplicate"]),
    ],
)
def test_bad_values(tmp_path, old, new, words):
    assert old in MINIMAL
    with pytest.raises(SceneFileError) as e:
        load_scene(write(tmp_path, MINIMAL.replace(old, new, 1)))
    for w in words:
        assert w in str(e.value)


def test_unknown_scene_name_suggests():
    with pytest.raises(SceneFileError, match="exp1"):
        load_scene("exp")


@pytest.mark.parametrize("bad", [5, None, ["exp1"]])
def test_a_scene_that_is_not_a_path_or_a_name_is_refused(bad):
    """load_scene(5) raised Path's TypeError."""
    with pytest.raises(SceneFileError, match="a scene is a file path or a built-in scene's name"):
        load_scene(bad)


def test_invalid_toml(tmp_path):
    with pytest.raises(SceneFileError, match="not valid TOML"):
        load_scene(write(tmp_path, "theta0_deg = = 3"))


@pytest.mark.parametrize(
    "old, new, words",
    [
        ("position = [0.75, -0.45, 0.05]", "position = [nan, -0.45, 0.05]",
         ["[goal]", "'position'", "finite", "nan"]),
        ("theta0_deg = 10.0", "theta0_deg = nan", ["theta0_deg", "finite"]),
        ("q_deg = [0, -30, 0, 60, 0, 60, 0]", "q_deg = [0, -30, 0, inf, 0, 60, 0]",
         ["[start]", "q_deg", "finite"]),
        ("mass = 0.03", "mass = nan", ["[object]", "mass", "finite"]),
    ],
)
def test_non_finite_values_name_the_key(tmp_path, old, new, words):
    assert old in MINIMAL
    with pytest.raises(SceneFileError) as e:
        load_scene(write(tmp_path, MINIMAL.replace(old, new, 1)))
    for w in words:
        assert w in str(e.value), str(e.value)


def test_finger_distance_beyond_d0_is_rejected(tmp_path):
    d0 = ObjectParams.paper().d0  # 0.0189 m
    # a d_set entry at or beyond d0 would not hold the object
    text = MINIMAL + f"[integration]\nd_set = [0.0171, {d0}, 0.0195]\n"
    with pytest.raises(SceneFileError) as e:
        load_scene(write(tmp_path, text))
    msg = str(e.value)
    assert "[integration]" in msg and "d_set" in msg and f"d0 = {d0:g}" in msg
    assert "0.0195" in msg and "0.0171" not in msg
    # the same through a smaller d0 for the object: the paper's d_set no longer fits
    text = MINIMAL.replace("mass = 0.03", "mass = 0.03\nd0 = 0.0175", 1)
    with pytest.raises(SceneFileError, match="d0 = 0.0175"):
        load_scene(write(tmp_path, text))
    # just below d0 loads
    s = load_scene(write(tmp_path, MINIMAL + "[integration]\nd_set = [0.0188]\n"))
    assert s.integration.d_set == (0.0188,)


def test_kinds_are_string_enums(tmp_path):
    from jaxpivot.task.scene_records import ObstacleKind, PathKind, WaypointKind

    s = load_scene(write(tmp_path, MINIMAL))
    box, cyl = s.obstacles
    assert box.kind is ObstacleKind.BOX and cyl.kind is ObstacleKind.CYLINDER
    assert box.kind == "box" and str(cyl.kind) == "cylinder"
    assert s.planner.path is PathKind.RRT and s.planner.path == "rrt"
    assert s.integration.waypoints == (WaypointKind.EQ11, WaypointKind.UP)
    assert load_scene("exp1").planner.path is PathKind.CARTESIAN_LINE
    text = MINIMAL + '[integration]\nwaypoints = ["up"]\n'
    assert load_scene(write(tmp_path, text)).integration.waypoints == (WaypointKind.UP,)
    with pytest.raises(SceneFileError, match="waypoints"):
        load_scene(write(tmp_path, MINIMAL + '[integration]\nwaypoints = ["down"]\n'))


def test_scene_names_importable_from_their_modules():
    import jaxpivot.task as task
    from jaxpivot.task import poses, scene, scene_records

    # each name has one home module, and the package offers it from there (the loader module
    # exports only the loader: no second import path for the records)
    for name in ("Scene", "ObstacleSpec", "ObjectSpec", "Target", "PlannerSettings",
                 "IntegrationSettings"):
        assert getattr(scene_records, name) is getattr(task, name)
    for name in ("rpy_to_matrix", "pose_from_xyz_rpy"):
        assert getattr(poses, name) is getattr(task, name)
    assert scene.__all__ == ["load_scene"] and scene.load_scene is task.load_scene
    assert task.Scene is scene_records.Scene and task.rpy_to_matrix is poses.rpy_to_matrix
