"""``jaxpivot demo`` (issue 29): quick by default with the study behind ``--full``, the optional
``mujoco`` extra checked before any work (skipped with one line, or a one-line error where it
was asked for), every printed table captioned, and the box plot's title inside the figure."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from plans import use_default_plans

from jaxpivot.cli import demo
from jaxpivot.cli.app import build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def _args(*argv):
    return build_parser().parse_args(["demo", *argv])


def test_the_default_demo_is_quick_and_full_is_the_study():
    quick = demo.resolve_counts(_args())
    assert (quick.n, quick.replay_n, quick.online_n) == (1000, 0, 0)
    assert quick.policies == ("robust", "full")  # no second planning for the paper's policy
    full = demo.resolve_counts(_args("--full"))
    assert (full.n, full.replay_n, full.online_n) == (1000, 100, 20)
    assert full.policies == ("paper", "robust", "full")
    mine = demo.resolve_counts(_args("--full", "--replay-n", "5", "--online-n", "0", "--n", "7"))
    assert (mine.n, mine.replay_n, mine.online_n) == (7, 5, 0)


def _without_mujoco(tmp_path) -> dict:
    """An environment whose ``import mujoco`` fails as a missing extra would: a ``mujoco``
    module first on the path that raises ImportError. A fresh HOME, but the suite's own
    compilation cache (what a cold cache costs is tests/test_cold_start.py's subject)."""
    from jaxpivot.cache import DEFAULT_CACHE_DIR, ENV_CACHE

    fake = tmp_path / "no_mujoco"
    fake.mkdir()
    (fake / "mujoco.py").write_text("raise ImportError(\"No module named 'mujoco'\")\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(fake), str(ROOT)]),
               HOME=str(tmp_path / "home"), JAXPIVOT_PROGRESS="0", MPLBACKEND="Agg")
    env[ENV_CACHE] = os.environ.get(ENV_CACHE, str(DEFAULT_CACHE_DIR))
    return env


def _demo(argv, env, cwd):
    return subprocess.run([sys.executable, "-m", "jaxpivot", "demo", *argv], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=900)  # fmt: skip


@pytest.fixture(scope="module")
def demo_without_mujoco(tmp_path_factory):
    """One demo of exp1 without the mujoco extra, every other part on at small counts (40
    executions per policy, 1 on-line run, the 3D page): (the finished process, its --out)."""
    tmp_path = tmp_path_factory.mktemp("demo")
    out = tmp_path / "d"
    proc = _demo(["--scenes", "exp1", "--n", "40", "--online-n", "1", "--out", str(out)],
                 _without_mujoco(tmp_path), tmp_path)  # fmt: skip
    return proc, out


def test_an_asked_replay_without_mujoco_is_one_line_exit_2_before_any_work(tmp_path):
    env = _without_mujoco(tmp_path)
    out = tmp_path / "d"
    proc = _demo(["--scenes", "exp1", "--replay-n", "3", "--out", str(out)], env, tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("jaxpivot demo: error: --replay-n needs the MuJoCo replay")
    assert "jaxpivot[mujoco]" in lines[0]
    assert proc.stdout == "" and not out.exists()


def test_without_mujoco_the_demo_says_so_first_and_does_the_rest(demo_without_mujoco):
    proc, out = demo_without_mujoco
    assert proc.returncode == 0, proc.stderr[-3000:]
    said = [ln for ln in proc.stderr.splitlines() if "'mujoco'" in ln or "MuJoCo" in ln]
    assert said == ["jaxpivot demo: skipping the MuJoCo replay: the 'mujoco' package is not "
                    "installed (pip install 'jaxpivot[mujoco]')"], said
    assert proc.stderr.lstrip().startswith(said[0])  # before the planning printed anything
    summary = json.loads((out / "demo.json").read_text())
    assert "replay" not in summary and len(summary["skipped"]) == 1
    assert [r["policy"] for r in summary["simulation"]] == ["robust", "full"]
    assert {"plan.json", "replay.html"} <= {p.name for p in (out / "exp1").iterdir()}
    assert not (out / "exp1" / "replay.json").exists()
    assert (out / "errors_boxplot.png").is_file()
    # the robustness figures: the curves in the demo's folder, the map in the scene's
    assert (out / "robustness.png").stat().st_size > 0
    assert (out / "exp1" / "release_map.png").stat().st_size > 0
    assert [c["scene"] for c in summary["robustness"]["curves"]] == ["exp1"]
    assert f"{out}/robustness.png" in proc.stderr


def test_the_extras_check_skips_only_what_is_missing(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    assert demo.missing_mujoco() is not None
    args = demo.resolve_counts(_args("--no-replay"))
    assert demo.check_extras(args, explicit_replay=False) == []  # not wanted: nothing to say
    assert capsys.readouterr().err == ""
    args = demo.resolve_counts(_args())
    assert len(demo.check_extras(args, explicit_replay=False)) == 1 and args.no_replay
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    monkeypatch.delitem(sys.modules, "mujoco")
    if demo.missing_mujoco() is None:  # the test venv has the extra: nothing is skipped
        args = demo.resolve_counts(_args())
        assert demo.check_extras(args, explicit_replay=True) == [] and not args.no_replay


def _captioned(text: str) -> list[str]:
    """The first header cell of every table in ``text`` whose line above is a caption."""
    lines = text.splitlines()
    found = []
    for i, line in enumerate(lines):
        if line.startswith("scene ") and i + 1 < len(lines) and set(lines[i + 1]) <= {"-", " "}:
            assert i > 0 and lines[i - 1].strip(), f"table without a caption: {line!r}"
            found.append(line)
    return found


def test_every_table_the_demo_prints_has_a_caption(demo_without_mujoco):
    """One scene with every part but the MuJoCo replay on (small counts): four tables, four
    captions (the replay's table: the next test)."""
    proc, _ = demo_without_mujoco
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = proc.stdout
    tables = _captioned(text)
    assert len(tables) == 4, text
    for caption in ("Plans (braking stop model)", "Simulated success", "Robustness: simulated",
                    "On-line estimation"):  # fmt: skip
        assert caption in text, (caption, text)
    assert "n = 40 executions per row" in text and "n = 1 runs per scene" in text
    assert "n = 40 per width" in " ".join(text.split())  # (the caption is wrapped)
    assert "paper = " not in text and "robust = " in text and "full = " in text


def test_the_mujoco_replay_table_has_a_caption(tmp_path, capsys, monkeypatch):
    """With the mujoco extra (the test venv has it), the plans and the nominal replay only:
    two tables, two captions (the plan: the session's default exp1 plan; the demo's own
    planning runs in the demo above)."""
    assert demo.missing_mujoco() is None
    planned = use_default_plans(monkeypatch)
    argv = ["demo", "--scenes", "exp1", "--no-sim", "--no-html", "--out", str(tmp_path / "d")]
    assert main(argv) == 0 and planned == ["exp1"]
    text = capsys.readouterr().out
    assert len(_captioned(text)) == 2, text
    assert "Plans (braking stop model)" in text and "MuJoCo replay" in text, text
    assert "no noisy replays" in text, text


def test_the_table_caption_is_wrapped_above_the_header():
    text = demo._table(("scene", "x [m]"), [("exp1", 0.5)], ("", ".2f"), caption="word " * 40)
    lines = text.splitlines()
    assert all(len(ln) <= 100 for ln in lines[:-3]) and len(lines) == 5
    assert lines[-3].startswith("scene") and lines[-1].startswith("exp1")


@pytest.mark.parametrize("boxes", [1, 3, 9])
def test_the_box_plot_title_lies_inside_the_figure(tmp_path, boxes, monkeypatch):
    from matplotlib.figure import Figure

    from jaxpivot.sim.report import plot_errors

    drawn = []
    save = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: drawn.append(self)
                        or save(self, *a, **k))  # fmt: skip
    rng = np.random.default_rng(0)
    results = {(f"exp{i}", "robust"): types.SimpleNamespace(
        errors_deg=rng.normal(0, 2, 50), delta=math.radians(2.8648), scene=f"exp{i}",
        label="robust") for i in range(boxes)}  # fmt: skip
    plot_errors(results, tmp_path / "box.png")
    fig = drawn[-1]
    title = fig.axes[0].title.get_window_extent(fig.canvas.get_renderer())
    assert title.x0 >= 0 and title.x1 <= fig.bbox.width, (title, fig.bbox)
    assert title.y1 <= fig.bbox.height
