"""A plan's output folder: what the plan carries, atomic replacement, usable paths, figures.

Most tests use a hand-made two-joint plan and a stand-in robot (no planning, fast); the scene
tests plan a copy of exp1 placed outside robots/.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxpivot.errors import InvalidInputError, JaxPivotError, OutputPathError
from jaxpivot.pivot.dynamics import rest_angle
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.task import output
from jaxpivot.task.output import check_output, write_plan
from jaxpivot.task.records import PivotEvent, Plan, Segment
from jaxpivot.timing.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[1]
P = ObjectParams.paper()


class StubRobot:
    """Two joints; the pivot point moves with the first joint's velocity (Jacobian row e_x)."""

    lower = np.array([-1.0, -2.0])
    upper = np.array([1.0, 2.0])
    velocity_limits = np.array([1.5, 4.0])
    pivot_point = np.zeros(3)

    def jacobian(self, q, point=None):
        J = np.zeros((6, 2))
        J[0, 0] = 1.0
        return J

    def point_velocities(self, q, dq, point=None):
        return np.asarray(dq, float)[:, :1] * np.array([[1.0, 0.0, 0.0]])

    def inverse_dynamics(self, q, qd, qdd):
        """Two decoupled joints, inertias 2 and 0.5 kg m², a constant 1 N m load on the second:
        the trajectory files' efforts (N m)."""
        return np.array([2.0 * qdd[0], 0.5 * qdd[1] + 1.0])


def _trajectory(t0: float, n: int = 30, end_speed: float = 0.3) -> Trajectory:
    t = np.linspace(0.0, 1.0, n)
    q = np.stack([0.5 * np.sin(t + t0), -0.5 * t], axis=1)
    qd = np.stack([0.5 * np.cos(t + t0), -0.5 * np.ones(n)], axis=1)
    qdd = np.stack([-0.5 * np.sin(t + t0), np.zeros(n)], axis=1)
    return Trajectory(("j0", "j1"), t, q, qd, qdd, 1.0, qd[-1], end_speed, True, "ok", 1.0)


def hand_plan(n_segments: int = 1, *, params=P) -> Plan:
    """A plan with ``n_segments`` one-second segments and a pivot at the end of the first."""
    segs = tuple(Segment(_trajectory(k), 0.1, np.zeros((2, 2)), k == 0, float(k))
                 for k in range(n_segments))  # fmt: skip
    piv = PivotEvent(
        theta0=math.radians(6.0), theta_d=0.0, d=0.0171, omega0=-4.0, g_p=9.8,
        alpha=math.radians(-90.0), theta_f=float(rest_angle(P, math.radians(6), -4.0, 0.0171,
                                                              9.8, math.radians(-90))),
        v_star=np.array([0.3, 0.0, 0.0]), cos_phi=-0.99, phi=3.0, q_stop=np.zeros(2),
        position=np.zeros(3), t_stop=1.0, segment=0, r_perp=np.zeros(3), gripper_end_speed=0.3,
    )  # fmt: skip
    return Plan("hand", "direct", segs, (piv,), (), (), {}, ("j0", "j1"), params=params)


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _no_staging_left(parent: Path) -> bool:
    return not [p for p in parent.iterdir() if p.name.startswith(".jaxpivot-")]


# ---------------------------------------------------------------------------------------------
# the output folder


def test_second_write_replaces_the_jaxpivot_files_as_a_whole(tmp_path):
    out = tmp_path / "out"
    first = write_plan(hand_plan(3), StubRobot(), out, figures=False)
    assert {p.name for p in first} == {"plan.json"} | {
        f"trajectory_{k}.{ext}" for k in range(3) for ext in ("json", "csv")}
    (out / "notes.txt").write_text("mine")  # not a jaxpivot file: kept
    with pytest.raises(OutputPathError, match="not empty"):
        write_plan(hand_plan(1), StubRobot(), out, figures=False)
    written = write_plan(hand_plan(1), StubRobot(), out, figures=False, force=True)
    names = {p.name for p in out.iterdir()}
    assert names == {"plan.json", "trajectory_0.json", "trajectory_0.csv", "notes.txt"}
    assert {p.name for p in written} == names - {"notes.txt"}
    assert (out / "notes.txt").read_text() == "mine"
    assert len(json.loads((out / "plan.json").read_text())["segments"]) == 1
    assert _no_staging_left(tmp_path)


def test_a_failing_figure_leaves_the_old_folder_untouched(tmp_path, monkeypatch):
    out = tmp_path / "out"
    write_plan(hand_plan(2), StubRobot(), out)
    before = _snapshot(out)
    assert {"joints.png", "speed.png", "swing.png", "trajectory_1.csv"} <= set(before)

    def broken(plan, params):
        raise RuntimeError("figure failed")

    monkeypatch.setattr(output, "plot_swing", broken)
    with pytest.raises(RuntimeError, match="figure failed"):
        write_plan(hand_plan(1), StubRobot(), out, force=True)
    assert _snapshot(out) == before  # nothing half-written, nothing removed
    new = tmp_path / "new"
    with pytest.raises(RuntimeError, match="figure failed"):
        write_plan(hand_plan(1), StubRobot(), new)
    assert not new.exists()
    assert _no_staging_left(tmp_path)


def test_a_failing_swap_puts_the_old_folder_back(tmp_path, monkeypatch):
    out = tmp_path / "out"
    write_plan(hand_plan(2), StubRobot(), out, figures=False)
    before = _snapshot(out)
    real = os.rename

    def rename(src, dst):
        staged = Path(src).name.startswith(".jaxpivot-") and not Path(src).name.endswith("-old")
        if staged and Path(dst) == out:  # the new folder cannot be moved into place
            raise OSError("disk trouble")
        return real(src, dst)

    monkeypatch.setattr(os, "rename", rename)
    with pytest.raises(OSError, match="disk trouble"):
        write_plan(hand_plan(1), StubRobot(), out, figures=False, force=True)
    monkeypatch.undo()
    assert _snapshot(out) == before
    assert _no_staging_left(tmp_path)


def test_check_output_refuses_unusable_paths(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    with pytest.raises(OutputPathError, match="existing file") as err:
        check_output(f)
    assert isinstance(err.value, ValueError) and isinstance(err.value, JaxPivotError)
    with pytest.raises(OutputPathError, match="is a file"):
        check_output(f / "sub")  # the parent is a file
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("x")
    with pytest.raises(OutputPathError, match="not empty"):
        check_output(full)
    assert check_output(full, force=True) == full
    assert check_output(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checking creates nothing
    empty = tmp_path / "empty"
    empty.mkdir()
    assert check_output(empty) == empty


def test_check_output_refuses_a_read_only_parent(tmp_path, monkeypatch):
    # (as root every folder is writable: stand in for a read-only one)
    with monkeypatch.context() as m:
        m.setattr(os, "access", lambda path, mode: Path(path) != tmp_path)
        with pytest.raises(OutputPathError, match="cannot write"):
            check_output(tmp_path / "out")
        with pytest.raises(OutputPathError, match="cannot write"):
            check_output(tmp_path / "new" / "out")  # the nearest existing ancestor counts
    assert check_output(tmp_path / "out") == tmp_path / "out"


def test_figures_need_the_object_parameters(tmp_path):
    plan = hand_plan(1, params=None)
    with pytest.raises(InvalidInputError, match="object parameters"):
        write_plan(plan, StubRobot(), tmp_path / "a")
    assert not (tmp_path / "a").exists()
    files = write_plan(plan, StubRobot(), tmp_path / "b", params=P)
    assert "swing.png" in {p.name for p in files}
    write_plan(plan, StubRobot(), tmp_path / "c", figures=False)  # no figures: not needed


def test_write_plan_refuses_what_is_not_a_plan_or_a_robot(tmp_path):
    with pytest.raises(InvalidInputError, match="plan must be a Plan .*, got NoneType"):
        write_plan(None, StubRobot(), tmp_path / "a")
    with pytest.raises(InvalidInputError, match=r"robot must be the Robot .* got NoneType \(no "
                                                r"lower, upper"):
        write_plan(hand_plan(1), None, tmp_path / "b")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


# ---------------------------------------------------------------------------------------------
# figures


def test_joint_figure_draws_each_joint_between_its_limits_in_its_colour():
    plan, rb = hand_plan(2), StubRobot()
    fig = output.plot_joints(plan, rb)
    assert len(fig.axes) == 2  # one panel each for positions and velocities
    t, q, qd, _ = plan.trajectory()
    limits = ((rb.lower, rb.upper), (-rb.velocity_limits, rb.velocity_limits))
    for ax, y, (lo, hi) in zip(fig.axes, (q, qd), limits, strict=True):
        labels = [tl.get_text() for tl in ax.get_yticklabels()]
        for j in range(2):
            mine = [ln for ln in ax.get_lines() if ln.get_color() == f"C{j}"]
            curve = [ln for ln in mine if ln.get_linestyle() == "-"]
            edges = sorted(float(ln.get_ydata()[0]) for ln in mine
                           if ln.get_linestyle() == ":")  # fmt: skip
            row = 1 - j  # joint 0 on top
            assert len(curve) == 1 and edges == pytest.approx([row, row + output.BAND])
            # undo the band's scaling: the drawn curve is the joint's samples, the band's
            # edges its limits
            drawn = lo[j] + (curve[0].get_ydata() - row) / output.BAND * (hi[j] - lo[j])
            np.testing.assert_allclose(drawn, y[:, j], rtol=0, atol=1e-12)
            np.testing.assert_allclose(curve[0].get_xdata(), t)
            assert {f"{lo[j]:+.2f}", f"{hi[j]:+.2f}", "0"} <= set(labels)
    names = [a.get_text() for a in fig.axes[0].texts]
    assert names == ["j0", "j1"]
    assert len(fig.legends) == 1 and not any(ax.get_legend() for ax in fig.axes)  # outside


def test_joint_band_without_finite_limits_spans_the_samples_and_zero():
    y = np.array([0.5, 2.0, 1.0])
    offset, scale = output.joint_band(y, -np.inf, np.inf, 3)
    assert offset + scale * 0.0 == pytest.approx(3.0)  # 0 at the bottom edge
    assert offset + scale * 2.0 == pytest.approx(3.0 + output.BAND)
    offset, scale = output.joint_band(np.zeros(4), 1.0, 1.0, 0)  # no range at all: +-0.5
    assert (offset - 0.5 * scale, offset + 0.5 * scale) == pytest.approx((0.0, output.BAND))
    fig = output.plot_joints(hand_plan(1), _Unlimited())
    assert not [ln for ln in fig.axes[0].get_lines() if ln.get_linestyle() == ":"]


class _Unlimited(StubRobot):
    lower = np.array([-np.inf, -np.inf])
    upper = np.array([np.inf, np.inf])


def test_swing_figure_uses_the_given_parameters():
    plan = hand_plan(1)
    heavy = P.replace(mu=2 * P.mu)
    ends = []
    for params in (P, heavy):
        line = output.plot_swing(plan, params).axes[0].get_lines()[0]
        ends.append(float(line.get_ydata()[-1]))
    p = plan.pivot
    for params, end in zip((P, heavy), ends, strict=True):
        ref = math.degrees(float(rest_angle(params, p.theta0, p.omega0, p.d, p.g_p, p.alpha)))
        assert end == pytest.approx(ref, abs=1e-3)
    assert abs(ends[0] - ends[1]) > 0.1


def test_swing_figure_of_a_braking_stop_draws_its_prediction_and_the_target():
    import dataclasses

    from jaxpivot.task.records import ReleaseStop

    plan = hand_plan(1)
    t = np.linspace(0.7, 1.2, 40)
    stop = ReleaseStop(0.7, 0.012, (0.6, 1.0), t, np.deg2rad(6.0) * np.cos(3 * t), 0.03,
                       np.zeros(3), 0.0, 1.2)  # fmt: skip
    piv = dataclasses.replace(plan.pivot, stop=stop, theta_d=np.deg2rad(1.5))
    plan = dataclasses.replace(plan, pivots=(piv,))
    ax = output.plot_swing(plan, P).axes[0]
    curve, *flat = ax.get_lines()
    t0 = piv.t_stop - stop.braking[1]  # the segment's start on the plan's clock
    np.testing.assert_allclose(curve.get_xdata(), t0 + t)
    np.testing.assert_allclose(curve.get_ydata(), np.rad2deg(stop.predicted_theta))
    green = sorted(float(ln.get_ydata()[0]) for ln in flat if ln.get_color() == "g")
    want = [1.5] if plan.delta is None else [1.5 - np.rad2deg(plan.delta), 1.5,
                                             1.5 + np.rad2deg(plan.delta)]  # fmt: skip
    assert green == pytest.approx(want)


def test_figures_leave_the_callers_backend_alone(tmp_path):
    code = f"""
import sys
sys.path.insert(0, {str(ROOT / "tests")!r})
import matplotlib
matplotlib.use("svg")
from test_output import StubRobot, hand_plan
from jaxpivot.task.output import write_plan
from jaxpivot.sim.execution import SimulationResult
from jaxpivot.sim.report import plot_errors
from jaxpivot.action.noise import NoiseModel
import numpy as np
write_plan(hand_plan(1), StubRobot(), {str(tmp_path / "out")!r})
res = SimulationResult("s", "x", 0.0, 0.05, np.zeros(3), np.array([0.01, -0.02, 0.0]), 1.0, 1.0,
                       1.0, 0.0, {{}}, NoiseModel.none(), 3, 0)
plot_errors([res], {str(tmp_path / "box.png")!r})
print(matplotlib.get_backend())
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=300, env=dict(os.environ, JAX_PLATFORMS="cpu"))
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip().lower() == "svg"
    assert (tmp_path / "out" / "joints.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "box.png").stat().st_size > 1000


_PRELOAD = """
import sys, threading
sys.path.insert(0, {tests!r})
import matplotlib
from jaxpivot.task import output
if sys.argv[2] == "preload":
    assert "matplotlib.figure" not in sys.modules
    thread = output.preload_figures()
    assert isinstance(thread, threading.Thread) and thread.daemon
    thread.join()
    wanted = {{"matplotlib.figure", "matplotlib.backends.backend_agg", "PIL.PngImagePlugin"}}
    assert wanted <= set(sys.modules), wanted - set(sys.modules)
from test_output import StubRobot, hand_plan
output.write_plan(hand_plan(1), StubRobot(), sys.argv[1])
"""


def test_the_figure_imports_load_on_a_thread_and_the_figures_are_the_same(tmp_path):
    """``preload_figures`` imports matplotlib's Figure, Agg canvas and PNG writer on a
    background thread of a fresh process (the CLI starts it beside the planning), and the
    figures drawn after it have the pixels of those drawn without it."""
    code = _PRELOAD.format(tests=str(ROOT / "tests"))
    for how in ("preload", "plain"):
        run = subprocess.run([sys.executable, "-c", code, str(tmp_path / how), how],
                             capture_output=True, text=True, cwd=ROOT, timeout=300,
                             env=dict(os.environ, JAX_PLATFORMS="cpu"))  # fmt: skip
        assert run.returncode == 0, run.stderr
    from PIL import Image

    for png in ("joints.png", "speed.png", "swing.png"):
        a, b = (np.asarray(Image.open(tmp_path / how / png)) for how in ("preload", "plain"))
        assert a.shape == b.shape and a.size > 1000
        np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------------------------------------
# the plan carries its scene: a scene file outside robots/


def _scene_copy(tmp_path, name: str) -> Path:
    """exp1 outside robots/, named ``name``, with a different viscous friction mu."""
    from jaxpivot.task.scene import load_scene

    text = load_scene("exp1").path.read_text()
    text = text.replace('name = "exp1"', f'name = "{name}"', 1)
    text = text.replace('preset = "paper"', 'preset = "paper"\nmu = 0.0040', 1)
    path = tmp_path / "elsewhere" / f"{name}_copy.toml"
    path.parent.mkdir()
    path.write_text(text)
    return path


def test_a_scene_outside_robots_keeping_a_bundled_name_draws_its_own_object(tmp_path):
    from jaxpivot.task.algorithm1 import plan_task
    from jaxpivot.task.scene import load_scene

    path = _scene_copy(tmp_path, "exp1")  # same name as the bundled scene
    plan = plan_task(path, stop_model="paper")
    assert plan.scene == "exp1" and plan.scene_file == path
    assert plan.params.mu == pytest.approx(0.0040) and P.mu != pytest.approx(0.0040)
    assert plan.delta == load_scene(path).integration.delta
    out = tmp_path / "out"
    from jaxpivot.arm.robot import shared_robot

    write_plan(plan, shared_robot("baxter", "right"), out)
    data = json.loads((out / "plan.json").read_text())
    assert data["scene_file"] == str(path) and data["object_params"]["mu"] == pytest.approx(0.004)
    # the swing figure's curve ends at the rest angle of the file's object, not the bundled one
    p = plan.pivot
    end = float(output.plot_swing(plan, plan.params).axes[0].get_lines()[0].get_ydata()[-1])
    own = math.degrees(float(rest_angle(plan.params, p.theta0, p.omega0, p.d, p.g_p, p.alpha)))
    bundled = math.degrees(float(rest_angle(P, p.theta0, p.omega0, p.d, p.g_p, p.alpha)))
    assert end == pytest.approx(own, abs=1e-3) and end == pytest.approx(math.degrees(p.theta_f),
                                                                        abs=1e-3)  # fmt: skip
    assert abs(own - bundled) > 0.1


def test_cli_plans_a_scene_file_outside_robots(tmp_path, capsys):
    from jaxpivot.cli.app import main

    path = _scene_copy(tmp_path, "my_scene")  # a name no bundled scene has
    out = tmp_path / "out"
    assert main(["plan", str(path), "--out", str(out)]) == 0
    assert {"plan.json", "swing.png", "joints.png"} <= {p.name for p in out.iterdir()}
    assert json.loads((out / "plan.json").read_text())["scene"] == "my_scene"
    assert "scene my_scene" in capsys.readouterr().out
