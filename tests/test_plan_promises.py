"""What the docs promise of a plan, checked on real plans (issue 29, sec. 7).

* plan.json's timings add up: the stages and ``"other"`` make ``"total"``, and the command's
  summary line says where the rest of its wall time went.
* The summary prints each pivot's success probability beside theta_f.
* ``speed.png``'s caption says where the release falls, from the plan's own times.
* Under the instantaneous stop models (``paper``, ``impulse``) the pivot segment carries the
  finger command too: open to d at the stop, commanded ``finger_delay`` s before.

Two exp1 plans made here (module fixtures, ~10-30 s each): the braking model and the paper's.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import math
import re
import time
from pathlib import Path

import numpy as np
import pytest
from plans import default_plan

from jaxpivot.arm.robot import shared_robot
from jaxpivot.cli.plan import format_plan
from jaxpivot.task import output
from jaxpivot.task.records import PivotEvent, Plan, ReleaseStop


@pytest.fixture(scope="module")
def robot():
    return shared_robot("baxter", "right")


@pytest.fixture(scope="module")
def braking_plan():
    return default_plan("exp1")


@pytest.fixture(scope="module")
def paper_plan():
    from jaxpivot.task.algorithm1 import plan_task

    return plan_task("exp1", stop_model="paper")


# ---------------------------------------------------------------------------------------------
# timings


def test_the_stage_times_add_up_to_the_total(braking_plan):
    times = braking_plan.summary()["timings"]
    assert set(times) == {"action", "planning", "timing", "other", "total"}
    stages = times["action"] + times["planning"] + times["timing"] + times["other"]
    assert stages == pytest.approx(times["total"], abs=1e-9)
    assert times["other"] >= 0.0 and times["total"] > 0.0


def test_the_command_says_where_its_time_went(braking_plan, tmp_path, monkeypatch, capsys):
    """`jaxpivot plan` prints plan.json's total as "planned in", its stages, and the rest of
    its wall time (the scene read, the files written) apart, so the figures add up."""
    import jaxpivot.task.algorithm1 as algorithm1
    from jaxpivot.cli.app import main

    def planner(*args, **kwargs):  # the module's plan, timed as a run of 0.2 s would be
        t0 = time.perf_counter()
        time.sleep(0.2)
        total = time.perf_counter() - t0
        return dataclasses.replace(braking_plan, timings={"action": 0.05, "planning": 0.04,
                                                          "timing": 0.03, "total": total})

    monkeypatch.setattr(algorithm1, "plan_task", planner)
    out = tmp_path / "exp1"
    assert main(["plan", "exp1", "--out", str(out), "--no-html", "--no-figures"]) == 0
    text = capsys.readouterr().out
    doc = json.loads((out / "plan.json").read_text())
    m = re.search(r"planned in ([\d.]+) s \(paths ([\d.]+), action ([\d.]+), timing law "
                  r"([\d.]+), other ([\d.]+)\); ([\d.]+) s in all with reading the scene and "
                  r"writing the files \(([\d.]+) s\)", text)  # fmt: skip
    assert m, text
    total, paths, action, timing, other, wall, rest = map(float, m.groups())
    times = doc["timings"]
    assert total == pytest.approx(times["total"], abs=0.006)
    assert paths + action + timing + other == pytest.approx(total, abs=0.03)
    assert other == pytest.approx(times["total"] - 0.12, abs=0.006)
    assert total + rest == pytest.approx(wall, abs=0.011) and rest > 0.0


# ---------------------------------------------------------------------------------------------
# the success probability


def test_the_summary_prints_the_success_probability(braking_plan):
    p = braking_plan.pivot
    prob = p.success_probability
    assert prob is not None and 0.0 <= prob <= 1.0
    assert braking_plan.summary()["pivots"][0]["action_success_probability"] == prob
    line = format_plan(braking_plan).splitlines()[1]
    assert f"deg (wanted {math.degrees(p.theta_d):.2f}; P(success) {prob:.3f})" in line, line


def test_a_pivot_without_an_estimate_says_so():
    z = np.zeros(3)
    piv = PivotEvent(theta0=0.1, theta_d=0.0, d=0.0171, omega0=-4.0, g_p=9.8, alpha=0.0,
                     theta_f=0.01, v_star=z, cos_phi=-0.99, phi=3.0, q_stop=np.zeros(2),
                     position=z, t_stop=1.0, segment=0, r_perp=z,
                     gripper_end_speed=0.3)  # fmt: skip
    hand = Plan("hand", "direct", (), (piv,), (), (), {}, ("j0", "j1"))
    text = format_plan(hand, 1.5)
    assert "P(success) not estimated" in text
    assert text.splitlines()[-1] == "  done in 1.50 s"  # a hand-built plan has no stage times


def test_a_long_fallback_is_shortened_in_the_summary_and_whole_in_the_plan():
    """exp3's rejected split points made one fallback line of ~5,000 characters: the summary
    keeps whole parts up to FALLBACK_CHARS and says how many more plan.json holds."""
    from jaxpivot.cli.plan import FALLBACK_CHARS

    z = np.zeros(3)
    piv = PivotEvent(theta0=0.1, theta_d=0.0, d=0.0171, omega0=-4.0, g_p=9.8, alpha=0.0,
                     theta_f=0.01, v_star=z, cos_phi=-0.99, phi=3.0, q_stop=np.zeros(2),
                     position=z, t_stop=1.0, segment=0, r_perp=z,
                     gripper_end_speed=0.3)  # fmt: skip
    parts = [f"P_{k}: no release lands within 2.86 deg (nearest {k}.00 deg)" for k in range(40)]
    long = "split points rejected: " + "; ".join(parts)
    one = "x" * (FALLBACK_CHARS + 50)  # a single part longer than the limit
    hand = Plan("hand", "split", (), (piv,), (), ("direct path: cos(phi) too low", long, one),
                {}, ("j0", "j1"))  # fmt: skip
    lines = [ln for ln in format_plan(hand).splitlines() if ln.startswith("  fallback: ")]
    assert lines[0] == "  fallback: direct path: cos(phi) too low"
    shown = lines[1][len("  fallback: "):]
    kept = shown.split("; ... (")[0].split("; ")
    assert kept == long.split("; ")[: len(kept)] and 1 < len(kept) < 40
    assert shown.endswith(f"; ... ({40 - len(kept)} more in plan.json's fallbacks)"), shown
    assert len(shown) <= FALLBACK_CHARS + 60
    assert lines[2] == "  fallback: " + "x" * FALLBACK_CHARS + " ..."
    assert hand.summary()["fallbacks"][1] == long  # the plan keeps the whole reason


# ---------------------------------------------------------------------------------------------
# speed.png's caption


def _stop(t_release: float) -> ReleaseStop:
    z = np.zeros(3)
    return ReleaseStop(t_release, 0.01, (0.4, 0.5), z, z, 0.1, z, 0.0, 0.6)


def test_release_phase_is_read_from_the_times():
    assert _stop(0.3).phase == "before the braking"
    assert _stop(0.4).phase == "during the braking"
    assert _stop(0.5).phase == "at rest"


def test_the_speed_caption_says_when_the_fingers_open(braking_plan, paper_plan, robot):
    p = braking_plan.pivot
    t0 = p.t_stop - p.stop.braking[1]
    t_rel, (t_a, t_b) = t0 + p.stop.t_release, (t0 + t for t in p.stop.braking)
    title = output.plot_speed(braking_plan, robot).axes[0].get_title()
    phase = ("before the braking" if t_rel < t_a
             else "during the braking" if t_rel < t_b else "at rest")  # fmt: skip
    assert f"fingers at d {phase} (release {t_rel:.3f} s, braking {t_a:.3f}-{t_b:.3f} s)" in title
    title = output.plot_speed(paper_plan, robot).axes[0].get_title()
    assert f"the arm stops at v* at {paper_plan.pivot.t_stop:.3f} s" in title


# ---------------------------------------------------------------------------------------------
# the finger command under the instantaneous stop models


def test_the_paper_model_commands_the_fingers_open_at_the_stop(paper_plan, robot, tmp_path):
    seg, p = paper_plan.segments[0], paper_plan.pivot
    assert p.stop is None and seg.ends_with_pivot
    (event,) = seg.gripper_events
    delay = float(robot.finger_delay)
    assert event.what == "release" and event.delay == pytest.approx(delay, abs=1e-12)
    assert event.finger_distance == pytest.approx(p.d, abs=1e-12)
    assert event.time + event.delay == pytest.approx(seg.duration, abs=1e-9)  # at the stop
    output.write_plan(paper_plan, robot, tmp_path / "out", figures=False)
    doc = json.loads((tmp_path / "out" / "trajectory_0.json").read_text())
    assert doc["gripper_events"] == [event.to_dict()]


# ---------------------------------------------------------------------------------------------
# studies: the help's pointer and the docs' own perturbation file

ROOT = Path(__file__).resolve().parents[1]


def test_study_help_points_to_a_docs_section_that_exists(capsys):
    from jaxpivot.cli.app import main

    assert main(["study", "--help"]) == 0
    text = capsys.readouterr().out
    refs = re.findall(r"(docs/[\w/.-]+\.md)#([\w-]+)", text)
    assert refs, text
    for page, anchor in refs:
        assert "{#" + anchor + "}" in (ROOT / page).read_text(), (page, anchor)
    assert "README" not in text


def _toml_blocks(text: str) -> list[str]:
    return re.findall(r"```toml\n(.*?)```", text, re.S)


def test_the_docs_perturbation_cases_plan_on_exp1(tmp_path):
    """The explicit cases of the perturbation files the docs show (the Batch planning section
    and jaxpivot.study.perturb's docstring) plan on exp1, the scene of the docs' command."""
    import textwrap

    import jaxpivot.study.perturb as perturb
    from jaxpivot.study.batch import Status, run_study
    from jaxpivot.task.scene import load_scene

    (page,) = [b for b in _toml_blocks((ROOT / "docs/guide/sweeps.md").read_text())
               if "[[case]]" in b]  # fmt: skip
    doc = perturb.__doc__
    module = textwrap.dedent(doc[doc.index("    seed = 7"):doc.index("Every key is optional")])
    scene = load_scene("exp1")
    cases = []
    for k, text in enumerate((page, module)):
        path = tmp_path / f"perturb{k}.toml"
        path.write_text(text)
        found = [p for p in perturb.load_perturbations(path, scene) if p.name == "low goal"]
        assert len(found) == 1
        cases += found
    res = run_study(scene, cases)
    assert [r.status for r in res.rows] == [Status.OK, Status.OK], [r.reason for r in res.rows]


# ---------------------------------------------------------------------------------------------
# the plan carries its scene


WALL = '''
[[obstacles]]
name = "wall"
type = "box"
size = [0.05, 0.3, 0.3]
position = [0.3, 0.45, 0.1]
'''


def test_view_from_another_folder_draws_the_plans_own_scene(tmp_path, monkeypatch, capsys):
    """A user's scene (exp1 with an extra wall) planned by a relative path: `jaxpivot view`
    run from another folder draws the wall (the scene comes from plan.json, not from the
    typed path, which does not resolve there, nor from the bundled exp1)."""
    from jaxpivot.cli.app import main
    from jaxpivot.task.scene import load_scene
    from jaxpivot.viewer.source import read_source

    work, other = tmp_path / "work", tmp_path / "other"
    work.mkdir()
    other.mkdir()
    (work / "my_exp1.toml").write_text(load_scene("exp1").path.read_text() + WALL)
    monkeypatch.chdir(work)
    assert main(["plan", "my_exp1.toml", "--out", "plan", "--no-figures", "--no-html",
                 "--stop-model", "paper"]) == 0  # fmt: skip
    doc = json.loads((work / "plan" / "plan.json").read_text())
    assert doc["scene_file"] == "my_exp1.toml"  # as typed: it means nothing elsewhere
    monkeypatch.chdir(other)
    capsys.readouterr()
    assert main(["view", str(work / "plan")]) == 0
    assert "note:" not in capsys.readouterr().err  # no fallback to a file or a name
    page = (work / "plan" / "replay.html").read_text()
    (lines,) = re.findall(r'<script id="jp-commands"[^>]*>\n(.*?)</script>', page, re.S)
    blob = b"".join(base64.b64decode(line) for line in lines.split())
    assert b"/meshcat/obstacles/wall" in blob and b"/meshcat/obstacles/table" in blob
    src = read_source(work / "plan")
    wall = {o.name: o for o in src.obstacles}["wall"]
    assert wall.pose[:3, 3] == pytest.approx([0.3, 0.45, 0.1], abs=1e-12)
    from jaxpivot.task.scene_json import scene_from_dict, scene_to_dict

    assert scene_to_dict(scene_from_dict(doc["scene_record"])) == doc["scene_record"]


def test_a_bad_scene_record_is_one_line(tmp_path):
    from jaxpivot.errors import InvalidInputError
    from jaxpivot.task.scene import load_scene
    from jaxpivot.task.scene_json import scene_from_dict, scene_to_dict

    record = scene_to_dict(load_scene("exp2"))
    del record["obstacles"]
    with pytest.raises(InvalidInputError, match="scene record is not readable .missing key "
                       "'obstacles'"):  # fmt: skip
        scene_from_dict(record)
    with pytest.raises(InvalidInputError, match="version 7"):
        scene_from_dict({"version": 7})


# ---------------------------------------------------------------------------------------------
# theta0 = theta_d: nothing to turn, the object is carried


def test_no_turn_plans_a_carry_that_every_output_reads(tmp_path, capsys):
    """exp1 with theta_d_deg = theta0_deg: a plan without a pivot (strategy "carry"), which
    says so; its files, figures, ROS bag and 3D page are written, `view` rebuilds the page and
    `replay` (nothing to replay) says why in one line, exit 2."""
    from jaxpivot.cli.app import main
    from jaxpivot.task.scene import load_scene

    text = load_scene("exp1").path.read_text()
    assert "theta_d_deg = 0.0" in text
    path = tmp_path / "still.toml"
    path.write_text(text.replace("theta_d_deg = 0.0", "theta_d_deg = 6.0", 1))
    out, bag = tmp_path / "plan", tmp_path / "bag"
    assert main(["plan", str(path), "--out", str(out), "--rosbag", str(bag)]) == 0
    assert (bag / "metadata.yaml").is_file()
    printed = capsys.readouterr().out
    assert "strategy carry" in printed
    assert "no pivot: theta0 = theta_d = 6.00 deg, nothing turns" in printed
    doc = json.loads((out / "plan.json").read_text())
    assert doc["strategy"] == "carry" and doc["pivots"] == [] and len(doc["segments"]) == 1
    seg = doc["segments"][0]
    assert not seg["ends_with_pivot"] and seg["end_speed"] == pytest.approx(0.0, abs=1e-9)
    assert seg["object_angle_deg"] == pytest.approx(6.0, abs=1e-9)
    assert [a["status"] for a in doc["attempts"]] == ["used"]
    assert {"joints.png", "speed.png", "replay.html", "trajectory_0.json"} <= {
        p.name for p in out.iterdir()}
    assert "swing.png" not in {p.name for p in out.iterdir()}
    assert main(["view", str(out)]) == 0
    capsys.readouterr()
    assert main(["replay", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no pivot event to replay" in err[0], err


def test_a_carry_that_cannot_reach_the_goal_says_why(monkeypatch):
    import dataclasses as dc

    import jaxpivot.task.algorithm1 as algorithm1
    from jaxpivot.errors import TaskInfeasibleError
    from jaxpivot.task._context import CandidateFailed
    from jaxpivot.task.scene import load_scene

    def no_path(*args, **kwargs):
        raise CandidateFailed("no path: blocked")

    monkeypatch.setattr(algorithm1, "plan_segment_path", no_path)
    scene = load_scene("exp1")
    with pytest.raises(TaskInfeasibleError, match=r"theta0 = theta_d = 6.00 deg needs no pivot, "
                       r"but the object cannot be carried to the goal: no path: blocked"):
        algorithm1.plan_task(dc.replace(scene, theta_d=scene.theta0), stop_model="paper")
