"""The 3D replay (jaxpivot.viewer, `jaxpivot view`, `jaxpivot plan` writing replay.html).

Kinematics and timing against the plan and the robot's own FK; the page's content (nothing
fetched); the command line's files and one-line errors; the mesh cache and its fallback; the
MuJoCo replay drawn beside the prediction; and the page in a real headless Chromium (Debian's
``chromium`` package driven by Playwright, network off): the canvas is not blank, the arm's
pixels move between two slider positions, no console error. Without a Chromium the browser
test skips with one line saying how to get it (CI installs it: .ci/run).

One exp1 plan made here (module fixture, ~6-15 s) serves every test.
"""

from __future__ import annotations

import html
import io
import json
import math
import os
import re
import shutil

import numpy as np
import pytest

from jaxpivot.arm.robot import shared_robot
from jaxpivot.errors import InvalidInputError, OutputPathError
from jaxpivot.viewer import _mesh_cache
from jaxpivot.viewer import meshes as M
from jaxpivot.viewer.source import read_source
from jaxpivot.viewer.timeline import SWING_DT, Phase, sample_timeline
from jaxpivot.viewer.view import REPLAY_HTML, show

BROWSER_HINT = ("headless Chromium not found: `apt-get install chromium` (Debian) and "
                "`pip install playwright` run the browser test")  # fmt: skip


@pytest.fixture(scope="module")
def robot():
    return shared_robot("baxter", "right")


@pytest.fixture(scope="module")
def plan():
    from jaxpivot.task.algorithm1 import plan_task
    from jaxpivot.task.options import ActionOptions, PlanOptions
    from jaxpivot.task.scene import load_scene

    # exp1 pivoting at the end of its one segment (no flick: tests/test_flick.py draws one)
    return plan_task(load_scene("exp1"), options=PlanOptions(action=ActionOptions(
        flick_angles=())))


@pytest.fixture(scope="module")
def patched_planner(plan):
    """`jaxpivot plan` answers with the module's plan (the planner runs once)."""
    import jaxpivot.task.algorithm1 as algorithm1

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(algorithm1, "plan_task", lambda *a, **k: plan)
        yield


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory, patched_planner):
    from jaxpivot.cli.app import main

    out = tmp_path_factory.mktemp("view") / "exp1"
    assert main(["plan", "exp1", "--out", str(out), "--no-figures"]) == 0
    return out


def _copy(plan_dir, tmp_path):
    dst = tmp_path / "plan"
    shutil.copytree(plan_dir, dst)
    return dst


def _setup_json(page: str) -> dict:
    m = re.search(r'<script id="jp-setup" type="application/json">(.*?)</script>', page, re.S)
    return json.loads(m.group(1).replace("<\\/", "</"))


# -- the files ---------------------------------------------------------------------------------


def test_plan_writes_a_self_contained_page(plan_dir):
    page = (plan_dir / REPLAY_HTML).read_text()
    assert 1e6 < len(page) < 12e6  # the viewer script and the meshes are in the file
    assert "MeshCat.Viewer" in page
    # nothing is loaded from elsewhere: no external script, style, image, import or fetch
    for pattern in (r"<script[^>]*\bsrc\s*=", r"<link\b", r"<img\b", r"<iframe\b",
                    r"\bimport\s*\(", r"\bfetch\s*\(\s*['\"`]https?:", r"url\(\s*['\"]?https?:",
                    r"(src|href)\s*=\s*['\"]?https?:", r"new\s+WebSocket\s*\(\s*['\"]"):
        assert not re.search(pattern, page), pattern
    # the only http(s):// text outside the bundled licence notices is three.js' XHTML namespace
    notices = re.search(r"/\* MeshCat viewer.*?\*/", page, re.S)
    rest = page[: notices.start()] + page[notices.end():]
    assert set(re.findall(r"https?://[^\s\"'<>)]*", rest)) == {"http://www.w3.org/1999/xhtml"}


def test_no_html_skips_the_page(tmp_path, patched_planner):
    from jaxpivot.cli.app import main

    out = tmp_path / "p"
    assert main(["plan", "exp1", "--out", str(out), "--no-figures", "--no-html"]) == 0
    assert (out / "plan.json").is_file() and not (out / REPLAY_HTML).exists()


def test_view_rebuilds_the_page_with_the_frames_of_the_plan(plan_dir, plan, tmp_path, capsys):
    from jaxpivot.cli.app import main

    folder = _copy(plan_dir, tmp_path)
    (folder / REPLAY_HTML).unlink()
    assert main(["view", str(folder)]) == 0
    assert "wrote" in capsys.readouterr().out
    from_folder = _setup_json((folder / REPLAY_HTML).read_text())["readout"]
    from_plan = _setup_json(show(plan).html)["readout"]
    assert from_folder["t"] == from_plan["t"]
    np.testing.assert_allclose(from_folder["theta"], from_plan["theta"], atol=1e-3)  # deg
    other = tmp_path / "elsewhere.html"
    assert main(["view", str(folder), "--out", str(other)]) == 0 and other.is_file()


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_view_bad_input_is_one_line_and_exit_2(plan_dir, tmp_path, capsys):
    from jaxpivot.cli.app import main

    assert main(["view", str(tmp_path / "nowhere")]) == 2
    assert "not a plan folder (no such folder)" in _one_line(capsys)
    (tmp_path / "a.txt").write_text("x")
    assert main(["view", str(tmp_path / "a.txt")]) == 2
    assert "not a plan folder (a file)" in _one_line(capsys)
    (tmp_path / "empty").mkdir()
    assert main(["view", str(tmp_path / "empty")]) == 2
    assert "plan.json" in _one_line(capsys)
    folder = _copy(plan_dir, tmp_path)
    (folder / "trajectory_0.json").unlink()
    assert main(["view", str(folder)]) == 2
    assert "trajectory_0.json" in _one_line(capsys)
    (folder / "plan.json").write_text("{not json")
    assert main(["view", str(folder)]) == 2
    assert "not readable JSON" in _one_line(capsys)


def test_a_missing_scene_file_falls_back_to_the_name_and_says_so(plan_dir, tmp_path):
    folder = _copy(plan_dir, tmp_path)
    doc = json.loads((folder / "plan.json").read_text())
    del doc["scene_record"]  # a plan written before plan.json carried its scene
    doc["scene_file"] = str(tmp_path / "moved" / "exp1.toml")
    (folder / "plan.json").write_text(json.dumps(doc))
    src = read_source(folder)
    assert "not found" in src.notes[0] and [o.name for o in src.obstacles] == ["table"]
    doc["scene"] = "no_such_scene"
    (folder / "plan.json").write_text(json.dumps(doc))
    src = read_source(folder)  # drawn without obstacles and object, and the page says why
    assert src.obstacles == () and src.shape is None and "could not be loaded" in src.notes[0]
    assert "could not be loaded" in show(folder).html


def test_python_view_writes_and_renders_inline(plan, tmp_path):
    view = show(plan)
    frame = view._repr_html_()
    src = re.fullmatch(r'<iframe srcdoc="([^"]*)".*</iframe>', frame, re.S).group(1)
    assert html.unescape(src) == view.html  # the whole page, escaped into the attribute
    assert view.write(tmp_path / "a.html").read_text() == view.html
    with pytest.raises(OutputPathError, match="is a folder"):
        view.write(tmp_path)
    with pytest.raises(OutputPathError, match="'.*nowhere' is not a folder"):
        view.write(tmp_path / "nowhere" / "a.html")
    with pytest.raises(InvalidInputError, match="fps"):
        show(plan, fps=0.0)
    with pytest.raises(InvalidInputError, match="expected a plan folder or a Plan"):
        show(42)


# -- what is drawn where -------------------------------------------------------------------------


def test_timeline_follows_the_plan(plan, robot):
    tl = sample_timeline(read_source(plan), robot, fps=50.0)
    seg, piv = plan.segments[0], plan.pivot
    T = seg.duration
    t_rel = piv.t_stop - piv.stop.braking[1] + piv.stop.t_release
    pred_t, pred_theta = piv.stop.predicted_t + seg.t_start, piv.stop.predicted_theta
    # the arm: the trajectory, at rest at its end afterwards
    q_ref = seg.trajectory.sample(np.minimum(tl.t, T))[0]
    np.testing.assert_allclose(tl.q, q_ref, atol=1e-12)
    # the object: fixed at theta0 until the release, then the predicted swing, then at rest
    before, during = tl.t < t_rel, (tl.t >= t_rel) & (tl.t <= pred_t[-1])
    assert np.all(tl.theta[before] == seg.object_angle)
    np.testing.assert_allclose(tl.theta[~before], np.interp(tl.t[~before], pred_t, pred_theta))
    assert tl.theta[-1] == pred_theta[-1] and abs(tl.theta[-1] - piv.theta_f) < math.radians(0.5)
    assert set(tl.phase[before]) == {Phase.CARRIED} and set(tl.phase[during]) == {Phase.SWINGING}
    assert set(tl.phase[tl.t > pred_t[-1]]) == {Phase.AT_REST}
    # key times: the release is one, dense in the swing, every 20 ms elsewhere
    assert np.any(np.isclose(tl.t, t_rel, atol=1e-6)) and tl.t[0] == 0.0
    gaps = np.diff(tl.t)
    assert gaps.max() <= 0.02 + 1e-9 and gaps[(tl.t[1:] > t_rel) & (tl.t[1:] < pred_t[-1])].max() \
        <= SWING_DT + 1e-9
    # the pivot point's path ends where the planner says the arm stops
    stop = np.argmin(np.abs(tl.t - piv.t_stop))
    np.testing.assert_allclose(tl.pivot_path[stop], piv.position, atol=1e-9)


def test_object_rides_in_the_grip_then_swings_about_the_pivot(plan, robot):
    from jaxpivot.viewer.timeline import object_poses

    src = read_source(plan)
    tl = sample_timeline(src, robot)
    poses = object_poses(tl.plane, tl.theta, src.shape)
    in_grip = np.array([np.linalg.inv(robot.gripper_pose(q)) @ P
                        for q, P in zip(tl.q, poses, strict=True)])  # fmt: skip
    carried = tl.phase == Phase.CARRIED
    np.testing.assert_allclose(in_grip[carried], np.broadcast_to(in_grip[carried][0],
                                                                 in_grip[carried].shape),
                               atol=1e-9)  # fmt: skip
    # swinging: the box centre stays (length/2 - back) from the pivot point, in the plane
    offset = np.linalg.norm(poses[:, :3, 3] - tl.pivot_path, axis=1)
    np.testing.assert_allclose(offset, src.shape.length / 2 - src.shape.back, atol=1e-12)
    moved = in_grip[tl.phase == Phase.AT_REST][0]
    assert not np.allclose(moved, in_grip[carried][0], atol=1e-4)  # it did turn in the grip


def test_arm_nodes_follow_the_robots_kinematics(robot):
    meshes = M.robot_meshes(robot)
    names = {p.name: p for p in meshes.parts}
    assert names["right_gripper_base_link_0"].joint == meshes.joints[-1]
    assert names["pedestal_0"].joint == 0 and names["pedestal_0"].kind == "mesh"
    assert meshes.floor_z < -0.5  # the pedestal stands on the floor, below the base frame
    rng = np.random.default_rng(3)
    qs = rng.uniform(robot.lower, robot.upper, size=(5, robot.nq))
    frame = robot.pin_model.frames[robot.gripper_frame_id].placement.homogeneous
    poses = meshes.joint_poses(qs)
    for q, P in zip(qs, poses, strict=True):
        np.testing.assert_allclose(P[-1] @ frame, robot.gripper_pose(q), atol=1e-12)


def _meshcat_reference(kind, *args):
    """The set_object command MeshCat's own classes lower for what ``_commands`` builds."""
    import meshcat.commands as mc_cmd
    import meshcat.geometry as g
    import meshcat.path as mc_path

    from jaxpivot.viewer._commands import _UINT32, _attribute

    def phong(color, opacity=1.0):
        return g.MeshPhongMaterial(color=color, opacity=opacity, reflectivity=0.3)

    class Buffer(g.Geometry):
        def __init__(self, data):
            super().__init__()
            self.data = data

        def lower(self, object_data):
            return {"uuid": self.uuid, "type": "BufferGeometry", "data": self.data}

    class ZCylinder(g.Cylinder):
        def intrinsic_transform(self):
            return np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]]).T

    if kind == "box":
        obj = g.Mesh(g.Box(args[0]), phong(*args[1:]))
    elif kind == "sphere":
        obj = g.Mesh(g.Sphere(args[0]), phong(*args[1:]))
    elif kind == "cylinder":
        obj = g.Mesh(ZCylinder(args[1], args[0]), phong(*args[2:]))
    elif kind == "cone":
        obj = g.Mesh(g.Cylinder(args[1], radiusTop=0.0, radiusBottom=args[0]), phong(*args[2:]))
    elif kind == "line":
        data = {"attributes": {"position": _attribute(args[0], 3)}}
        obj = g.Line(Buffer(data), g.LineBasicMaterial(color=args[1]))
    else:  # a mesh: vertices, faces, colour, opacity
        data = {"attributes": {"position": _attribute(args[0], 3)},
                "index": _attribute(args[1], 1, _UINT32, "<u4")}
        obj = g.Mesh(Buffer(data), phong(*args[2:]))
    return mc_cmd.SetObject(obj, path=mc_path.Path(("a", kind))).lower()


def _canonical(x, ids=None):
    """``x`` with every uuid replaced by its order of first appearance, numbers tagged int or
    float (as msgpack writes them) and msgpack extensions as (code, bytes): two commands
    compare equal when they draw the same."""
    ids = {} if ids is None else ids
    if isinstance(x, dict):
        return {k: (ids.setdefault(v, len(ids)) if k in ("uuid", "geometry", "material")
                    and isinstance(v, str) else _canonical(v, ids)) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_canonical(v, ids) for v in x]
    if hasattr(x, "type") and hasattr(x, "data"):  # umsgpack.Ext
        return ("ext", x.type, bytes(x.data))
    if isinstance(x, bool | str) or x is None:
        return x
    if isinstance(x, int | np.integer):  # msgpack writes ints and floats differently
        return ("int", int(x))
    return ("float", float(x))


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # meshcat's server imports zmq's old loop
def test_the_commands_are_the_ones_meshcats_own_classes_lower():
    """The page's set_object commands, written without importing meshcat (its server side),
    equal what MeshCat's geometry and material classes lower, uuids aside: boxes, spheres,
    z cylinders, cones, lines and meshes, opaque and transparent."""
    from jaxpivot.viewer import _commands as cm

    pts = np.array([[0.0, 0.1, 0.2], [0.3, 0.4, 0.5], [0.6, 0.7, 0.8]])
    faces = np.array([[0, 1, 2]])
    cases = [
        (cm.set_shape("/a/box", "box", [0.1, 0.2, 0.3], cm.material(0x336699, opacity=0.85)),
         ("box", [0.1, 0.2, 0.3], 0x336699, 0.85)),
        (cm.set_shape("/a/sphere", "sphere", [0.05], cm.material(0x112233)),
         ("sphere", 0.05, 0x112233)),
        (cm.set_shape("/a/cylinder", "cylinder", [0.05, 0.3], cm.material(0x445566)),
         ("cylinder", 0.05, 0.3, 0x445566)),
        (cm.set_shape("/a/cone", "cone", [0.02, 0.1], cm.material(0x778899, opacity=0.5)),
         ("cone", 0.02, 0.1, 0x778899, 0.5)),
        (cm.set_line("/a/line", pts, 0xFF0000), ("line", pts, 0xFF0000)),
        (cm.set_mesh("/a/mesh", pts, faces, cm.material(0x00FF00)),
         ("mesh", pts, faces, 0x00FF00)),
    ]
    for ours, (kind, *args) in cases:
        assert ours["path"] == f"/a/{kind}"
        ref = _meshcat_reference(kind, *args)
        assert _canonical({**ours, "path": ""}) == _canonical({**ref, "path": ""}), kind
    with pytest.raises(ValueError, match="unknown shape kind"):
        cm.set_shape("/a/b", "torus", [1.0], cm.material(0))


def test_the_page_is_written_without_importing_meshcat(plan, tmp_path):
    """Writing replay.html imports no part of the meshcat package (its __init__ starts on its
    server side: IPython, tornado, zmq, ~0.2 s); the viewer script is read from its folder."""
    import subprocess
    import sys

    from jaxpivot.task.output import write_plan

    write_plan(plan, shared_robot(plan.scene_data.robot, plan.scene_data.arm), tmp_path / "p",
               figures=False)  # fmt: skip
    page = tmp_path / "r.html"
    code = ("import sys; from jaxpivot.viewer.view import write_replay_html; "
            f"write_replay_html({str(tmp_path / 'p')!r}, {str(page)!r}); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'meshcat'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout
    assert page.stat().st_size > 500_000  # MeshCat's viewer script is inlined


def test_cluster_vertices_merges_duplicates_and_drops_collapsed_triangles():
    # a cube with every corner repeated per face (24 vertices, 12 triangles), jittered 1 um
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * 0.1
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    v, f = [], []
    rng = np.random.default_rng(0)
    for quad in quads:
        base = len(v)
        v += [corners[i] + rng.uniform(0, 1e-6, 3) for i in quad]
        f += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    nv, nf = M.cluster_vertices(np.array(v) + 1e-5, np.array(f), 1e-4)
    assert nv.shape == (8, 3) and nf.shape == (12, 3)
    np.testing.assert_allclose(np.sort(nv, axis=0), np.sort(corners + 1e-5, axis=0), atol=1e-6)
    # a coarse cell collapses the cube to a point: no triangle survives
    assert M.cluster_vertices(np.array(v) + 0.01, np.array(f), 1.0)[1].shape == (0, 3)
    same = M.cluster_vertices(np.array(v), np.array(f), 0.0)
    assert same[0].shape == (24, 3) and same[1].shape == (12, 3)


def test_mesh_cache_hits_and_rebuilds_an_unreadable_entry(robot, tmp_path, monkeypatch):
    calls = []
    part = M.MeshPart("tri", 0, np.eye(4), "mesh", (), np.eye(3, dtype=np.float32),
                      np.array([[0, 1, 2]], np.uint32), (0.5, 0.1, 0.1, 1.0))  # fmt: skip
    monkeypatch.setattr(M, "read_parts", lambda r, c: calls.append(c) or [part])
    monkeypatch.setattr(_mesh_cache, "_DIR", None)
    monkeypatch.setattr(M, "_CACHE", {})
    cell = 0.0123
    assert _mesh_cache.enable_mesh_cache(tmp_path) == tmp_path
    first = M.robot_meshes(robot, cell=cell)
    files = list(tmp_path.glob("baxter-*.npz"))
    assert calls == [cell] and len(files) == 1
    M._CACHE.clear()
    again = M.robot_meshes(robot, cell=cell)
    assert calls == [cell]  # read from the disk
    (a,), (b,) = first.parts, again.parts
    assert (a.name, a.joint, a.kind, a.rgba) == (b.name, b.joint, b.kind, b.rgba)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    files[0].write_bytes(b"not an npz")  # the fallback: an unreadable entry is rebuilt
    M._CACHE.clear()
    M.robot_meshes(robot, cell=cell)
    assert calls == [cell, cell] and np.load(files[0])["meta"].size == 1
    assert _mesh_cache.enable_mesh_cache("off") is None


def test_instant_stop_swing_is_recomputed_from_a_folder(plan_dir, tmp_path, robot):
    # a plan of an instantaneous stop model carries no predicted theta(t): it is recomputed
    from jaxpivot.pivot.dynamics import rest_angle
    from jaxpivot.pivot.params import ObjectParams

    folder = _copy(plan_dir, tmp_path)
    doc = json.loads((folder / "plan.json").read_text())
    p = doc["pivots"][0]
    for k in ("predicted", "t_release", "braking", "d_hold", "v_release"):
        p.pop(k)
    p["stop_model"], p["omega0"] = "paper", 2.0
    (folder / "plan.json").write_text(json.dumps(doc))
    src = read_source(folder)
    piv, seg = src.pivots[0], src.segments[0]
    assert piv.t_release == seg.t_end and piv.swing_t[0] == seg.t_end
    assert piv.swing_theta[0] == p["theta0"]
    want = rest_angle(ObjectParams(**doc["object_params"]), p["theta0"], 2.0, p["d"], p["g_p"],
                      p["alpha"])  # fmt: skip
    assert abs(piv.swing_theta[-1] - float(want)) < 1e-6  # rad; the integrator's tolerance
    np.testing.assert_allclose(piv.v_release, p["v_star"])
    tl = sample_timeline(src, robot)
    assert np.all(tl.theta[tl.t < seg.t_end] == seg.object_angle)


def test_mujoco_replay_is_drawn_beside_the_prediction(plan_dir, tmp_path, robot):
    pytest.importorskip("mujoco")
    from jaxpivot.sim.mujoco_replay import TRACE_EVERY, replay

    folder = _copy(plan_dir, tmp_path)
    report = replay(folder)
    report.write(folder)
    rp = report.pivots[0]
    trace = json.loads((folder / "replay.json").read_text())["pivots"][0]["trace"]
    assert trace["t"][: 3] == rp.t[: 3 * TRACE_EVERY: TRACE_EVERY].tolist()
    assert trace["t"][-1] == rp.t[-1] and trace["theta"][-1] == rp.theta[-1]
    src = read_source(folder)
    (tr,) = src.replay
    tl = sample_timeline(src, robot)
    assert np.all(np.isfinite(tl.replay_theta))  # one segment: drawn all along
    np.testing.assert_allclose(tl.replay_theta, np.interp(tl.t, trace["t"], trace["theta"]))
    assert abs(tl.replay_theta[-1] - rp.theta_f) < 1e-9
    assert "MuJoCo replay of segment 0" in show(folder).html
    assert "MuJoCo replay of segment" not in show(folder, replay=False).html
    # an older replay.json without theta(t): not drawn, and the page says why
    doc = json.loads((folder / "replay.json").read_text())
    doc["pivots"][0].pop("trace")
    (folder / "replay.json").write_text(json.dumps(doc))
    src = read_source(folder)
    assert src.replay == () and "no theta(t)" in src.notes[0]


# -- in a browser --------------------------------------------------------------------------------


def _browser():
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        sync_playwright = None
    if exe is None or sync_playwright is None:
        if os.environ.get("JAXPIVOT_REQUIRE_BROWSER") == "1":
            pytest.fail(BROWSER_HINT)
        pytest.skip(BROWSER_HINT)
    return exe, sync_playwright


def _pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def _seek(page, t: float) -> None:
    """Move the time slider to t (s) and wait until the viewer has drawn that frame (MeshCat
    draws in its animation-frame callback, registered before ours)."""
    page.evaluate(f"window.jaxpivotReplay.seek({t})")
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


HIDE_ALL_BUT_THE_ROBOT = """() => {
  for (const p of ["/meshcat/object", "/meshcat/obstacles", "/meshcat/pivot_path",
                   "/meshcat/release", "/meshcat/waypoints", "/Grid", "/Axes"]) {
    viewer.handle_command({type: "set_property", path: p, property: "visible", value: false});
  }
}"""


def test_the_page_renders_offline_and_the_arm_moves(plan_dir, plan, tmp_path):
    exe, sync_playwright = _browser()
    folder = os.environ.get("JAXPIVOT_VIEW_PLAN", str(plan_dir))  # README: another plan
    page_path = os.path.join(folder, REPLAY_HTML)
    errors, requests = [], []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=[
            "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader"])
        try:
            # software rendering costs per pixel: the README's screenshot is larger
            size = (1280, 800) if os.environ.get("JAXPIVOT_VIEW_SCREENSHOT") else (800, 500)
            ctx = browser.new_context(viewport=dict(zip(("width", "height"), size, strict=True)),
                                      offline=True)  # fmt: skip
            ctx.route(re.compile(r"^(?!file:|data:|blob:).*"), lambda route: route.abort())
            page = ctx.new_page()
            page.on("console", lambda m: m.type == "error" and errors.append(m.text))
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("request", lambda r: requests.append(r.url))
            page.goto("file://" + os.path.abspath(page_path))
            page.wait_for_function("window.jaxpivotReplay && window.jaxpivotReplay.ready",
                                   timeout=45_000)  # fmt: skip
            duration = page.evaluate("window.jaxpivotReplay.duration")
            page.evaluate("window.jaxpivotReplay.pause()")
            t_show = float(os.environ.get("JAXPIVOT_VIEW_T", 0.55 * duration))
            _seek(page, t_show)
            full = page.screenshot()
            if os.environ.get("JAXPIVOT_VIEW_SCREENSHOT"):
                with open(os.environ["JAXPIVOT_VIEW_SCREENSHOT"], "wb") as fh:
                    fh.write(full)
            readout = page.inner_text("#jp-readout")
            page.evaluate(HIDE_ALL_BUT_THE_ROBOT)
            shots = []
            for t in (0.0, plan.pivot.t_stop):
                _seek(page, t)
                # the slider's step is 1 ms
                assert abs(page.evaluate("window.jaxpivotReplay.time()") - t) <= 5e-4 + 1e-9
                shots.append(_pixels(page.locator("canvas").screenshot()))
        finally:
            browser.close()
    assert errors == []
    assert all(u.startswith(("file:", "data:", "blob:")) for u in requests), requests
    img = _pixels(full)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 1000 and img.std() > 20  # a scene
    assert re.search(r"t = \d+\.\d{3} s\s+theta = -?\d+\.\d\d deg", readout)
    a, b = shots
    moved = np.abs(a - b).max(axis=2) > 40
    assert moved.mean() > 0.005, moved.mean()  # the arm's pixels moved between the positions
    (tmp_path / "replay.png").write_bytes(full)
