"""Nothing is lost, nothing is overwritten unasked, one line instead of a traceback (issue 29).

* ``sweep``/``study``/``view --out`` refuse an existing file without ``--force``;
* a second ``plan`` on an ``--out`` another process is writing fails at once (exit 2);
* Ctrl-C gives "interrupted", exit 130 and no output folder, whenever it lands (also one that a
  library swallows, and one at the interpreter's exit);
* the output folder honours the umask;
* bad environment (``JAXPIVOT_XLA_CACHE``, ``JAXPIVOT_ROBOTS``), an unreplaceable ``--force``
  folder and a missing optional extra are one line, exit 2, before any planning;
* a scene file's input error is reported before JAX is imported.

The ``plan`` cases run ``jaxpivot.cli.main`` in-process with the planner replaced by a
hand-made plan and a stand-in robot (``fake_planner``): they test the command's handling of
its outputs, not the planning. The subprocess cases run the real command.
"""

from __future__ import annotations

import gc
import os
import re
import signal
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from test_output import StubRobot, hand_plan

from jaxpivot.cli import main

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ["sweep", "--theta0-deg", "6", "--alpha-deg", "-90", "--g-p", "9.8", "--d", "0.0179",
         "--axis", "omega0=-21:0:4"]  # fmt: skip


def error_line(capsys, command: str) -> str:
    """The one error line of a failed call; no traceback."""
    err = capsys.readouterr().err.strip().splitlines()
    assert err and "Traceback" not in "\n".join(err), err
    assert err[-1].startswith(f"jaxpivot {command}: error: "), err
    return err[-1]


def leftovers(parent: Path) -> list[str]:
    """Staging folders and lock files a run left in ``parent``."""
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


@pytest.fixture
def fake_planner(monkeypatch):
    """``plan_task`` and ``shared_robot`` replaced (a hand-made plan, a stand-in robot); the
    list of scenes planned. ``fake_planner.during = f`` runs ``f()`` inside the planning."""
    from jaxpivot.arm import robot
    from jaxpivot.task import algorithm1

    class Calls(list):
        during = None

    calls = Calls()

    def plan_task(scene, **options):
        calls.append(scene.name)
        if calls.during is not None:
            calls.during()
        return hand_plan(1)

    monkeypatch.setattr(algorithm1, "plan_task", plan_task)
    monkeypatch.setattr(robot, "shared_robot", lambda *args: StubRobot())
    return calls


def run_plan(out: Path, *extra: str, scene: str = "exp1") -> int:
    return main(["plan", scene, "--out", str(out), "--no-html", *extra])


# ---------------------------------------------------------------------------------------------
# nothing overwritten unasked


def test_sweep_out_refuses_an_existing_file_without_force(capsys, tmp_path):
    keep = tmp_path / "keep.npz"
    keep.write_bytes(b"the user's own data")
    assert main([*SWEEP, "--out", str(tmp_path / "keep"), "--no-png"]) == 2
    line = error_line(capsys, "sweep")
    assert "keep.npz" in line and "--force" in line
    assert keep.read_bytes() == b"the user's own data"
    # an existing heat map is refused too (unless --no-png says it is not written)
    (tmp_path / "map.png").write_bytes(b"png")
    assert main([*SWEEP, "--out", str(tmp_path / "map")]) == 2
    assert "map.png" in error_line(capsys, "sweep")
    assert not (tmp_path / "map.npz").exists()
    assert main([*SWEEP, "--out", str(tmp_path / "keep"), "--no-png", "--force"]) == 0
    assert keep.read_bytes() != b"the user's own data"


def test_study_out_refuses_an_existing_file_before_the_study(capsys, tmp_path, monkeypatch):
    from jaxpivot.study import batch

    def run_study(*args, **kwargs):
        raise AssertionError("the study ran")

    monkeypatch.setattr(batch, "run_study", run_study)
    table = tmp_path / "study.csv"
    table.write_text("the user's table")
    perturb = tmp_path / "perturb.toml"
    perturb.write_text("[[case]]\nname = 'one'\n")
    assert main(["study", "exp1", "--perturb", str(perturb), "--out", str(table)]) == 2
    assert "exists; use --force" in error_line(capsys, "study")
    assert table.read_text() == "the user's table"
    with pytest.raises(AssertionError, match="the study ran"):  # --force gets past the check
        main(["study", "exp1", "--perturb", str(perturb), "--out", str(table), "--force"])


def test_view_out_refuses_an_existing_file_without_force(capsys, tmp_path):
    page = tmp_path / "keep.html"
    page.write_text("the user's page")
    assert main(["view", str(tmp_path / "plan"), "--out", str(page)]) == 2
    assert "exists; use --force" in error_line(capsys, "view")
    assert page.read_text() == "the user's page"
    # with --force the check passes: the error is now the missing plan folder
    assert main(["view", str(tmp_path / "plan"), "--out", str(page), "--force"]) == 2
    assert "exists; use --force" not in error_line(capsys, "view")


def test_a_second_plan_on_an_out_being_written_fails_at_once(capsys, tmp_path, fake_planner):
    out = tmp_path / "W"
    holder = subprocess.Popen(  # another process writing W (as a running plan does)
        [sys.executable, "-c", textwrap.dedent(f"""
            import sys, time
            from jaxpivot.task.output import output_lock
            with output_lock({str(out)!r}):
                print("held", flush=True)
                sys.stdin.readline()
        """)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT)  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        assert run_plan(out, "--no-figures") == 2
        line = error_line(capsys, "plan")
        assert "being written by another jaxpivot process" in line
        assert fake_planner == [] and not out.exists()
    finally:
        holder.communicate("done\n", timeout=60)
    assert run_plan(out, "--no-figures") == 0  # released: the next run plans
    assert fake_planner == ["exp1"] and (out / "plan.json").exists()
    assert leftovers(tmp_path) == []  # the lock file is gone


def test_the_lock_is_held_during_the_planning(tmp_path, fake_planner):
    from jaxpivot.errors import OutputPathError
    from jaxpivot.task.output import output_lock

    out = tmp_path / "W"
    seen = []

    def second_writer():
        with pytest.raises(OutputPathError, match="another jaxpivot process"):
            with output_lock(out):
                pass
        seen.append(True)

    fake_planner.during = second_writer
    assert run_plan(out, "--no-figures") == 0
    assert seen == [True]


# ---------------------------------------------------------------------------------------------
# Ctrl-C: "interrupted", 130, no output folder


def test_ctrl_c_during_planning(capsys, tmp_path, fake_planner):
    def interrupt():
        raise KeyboardInterrupt

    fake_planner.during = interrupt
    assert run_plan(tmp_path / "D") == 130
    assert capsys.readouterr().err.strip() == "interrupted"
    assert not (tmp_path / "D").exists() and leftovers(tmp_path) == []


def test_a_swallowed_ctrl_c_still_interrupts(capsys, tmp_path, fake_planner):
    """An interrupt raised in a garbage-collector callback or ``__del__`` (JAX's
    ``_xla_gc_callback``) is only printed by Python ("Exception ignored in"); the command must
    not go on and write its folder."""

    class Finalised:
        def __del__(self):
            raise KeyboardInterrupt

    def swallowed():
        Finalised()  # dropped at once: its __del__ raises, Python reports and goes on
        gc.collect()

    fake_planner.during = swallowed
    assert run_plan(tmp_path / "D") == 130
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1] == "interrupted" and "Exception ignored" not in err
    assert not (tmp_path / "D").exists() and leftovers(tmp_path) == []


def test_a_ctrl_c_caught_by_a_library_still_interrupts(capsys, tmp_path, fake_planner):
    """A library that catches ``KeyboardInterrupt`` and goes on: the interrupt was recorded,
    so the command stops before its outputs are put in place."""

    def caught():
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # the handler runs at the next line of Python
                time.sleep(0.001)
        except KeyboardInterrupt:
            pass

    fake_planner.during = caught
    assert run_plan(tmp_path / "D") == 130
    assert capsys.readouterr().err.strip() == "interrupted"
    assert not (tmp_path / "D").exists() and leftovers(tmp_path) == []


def test_ctrl_c_while_writing_the_last_file_leaves_no_folder(capsys, tmp_path, fake_planner,
                                                             monkeypatch):  # fmt: skip
    """replay.html (and the bag) are written before the swap: a Ctrl-C while the page is
    written leaves neither a folder with the other files nor an old folder changed."""
    from jaxpivot.viewer import view

    def write_replay_html(plan, path, **options):
        Path(path).write_text("<html>half")
        raise KeyboardInterrupt

    monkeypatch.setattr(view, "write_replay_html", write_replay_html)
    monkeypatch.setattr("jaxpivot.viewer._mesh_cache.enable_mesh_cache", lambda: None)
    out = tmp_path / "D"
    assert main(["plan", "exp1", "--out", str(out)]) == 130
    assert capsys.readouterr().err.strip() == "interrupted"
    assert not out.exists() and leftovers(tmp_path) == []
    # an existing folder replaced with --force stays as it was
    out.mkdir()
    (out / "plan.json").write_text("the old plan")
    assert main(["plan", "exp1", "--out", str(out), "--force"]) == 130
    assert [p.name for p in out.iterdir()] == ["plan.json"]
    assert (out / "plan.json").read_text() == "the old plan" and leftovers(tmp_path) == []


def test_ctrl_c_while_writing_the_bag_leaves_neither_folder(capsys, tmp_path, fake_planner,
                                                            monkeypatch):  # fmt: skip
    from jaxpivot.task import rosbag

    real, interrupt = rosbag.write_rosbag, [True]

    def write_rosbag(plan, path, **options):
        if not interrupt[0]:
            return real(plan, path, **options)
        Path(path).mkdir()
        (Path(path) / "metadata.yaml").write_text("half")
        raise KeyboardInterrupt

    monkeypatch.setattr(rosbag, "write_rosbag", write_rosbag)
    out, bag = tmp_path / "D", tmp_path / "B"
    assert run_plan(out, "--no-figures", "--rosbag", str(bag)) == 130
    assert capsys.readouterr().err.strip() == "interrupted"
    assert not out.exists() and not bag.exists() and leftovers(tmp_path) == []
    interrupt[0] = False  # the real writer: the folder and the bag put in place together
    assert run_plan(out, "--no-figures", "--rosbag", str(bag)) == 0
    assert (out / "plan.json").exists() and (bag / "metadata.yaml").exists()
    assert leftovers(tmp_path) == []


def test_a_failing_last_output_leaves_no_folder(capsys, tmp_path, fake_planner, monkeypatch):
    from jaxpivot.errors import InvalidInputError
    from jaxpivot.viewer import view

    def write_replay_html(plan, path, **options):
        raise InvalidInputError("the page cannot be drawn")

    monkeypatch.setattr(view, "write_replay_html", write_replay_html)
    monkeypatch.setattr("jaxpivot.viewer._mesh_cache.enable_mesh_cache", lambda: None)
    assert main(["plan", "exp1", "--out", str(tmp_path / "D")]) == 2
    assert "the page cannot be drawn" in error_line(capsys, "plan")
    assert not (tmp_path / "D").exists() and leftovers(tmp_path) == []


def _sigint_after_import(tmp_path: Path, module: str) -> tuple[int, str, Path]:
    """Run ``python -m jaxpivot plan exp1`` and send it SIGINT as soon as it has imported
    ``module`` (``-X importtime`` reports each import on stderr as it completes): a moment
    that does not depend on the machine's speed. Returns (exit code, stderr, --out)."""
    out = tmp_path / f"D-{module}"
    proc = subprocess.Popen([sys.executable, "-X", "importtime", "-m", "jaxpivot", "plan", "exp1",
                             "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path)  # fmt: skip
    lines = []
    for line in proc.stderr:
        lines.append(line)
        if line.startswith("import time:") and line.rsplit("|", 1)[-1].strip() == module:
            proc.send_signal(signal.SIGINT)
            break
    else:
        raise AssertionError(f"the plan never imported {module}")
    try:  # the rest of stderr and the exit, bounded: a hang fails here, it does not stall
        rest = proc.communicate(timeout=300)[1]  # the suite (one did once, see the note)
    except subprocess.TimeoutExpired:
        proc.kill()
        tail = "".join(lines[-20:]) + proc.communicate()[1][-4000:]
        raise AssertionError(f"the plan hung after SIGINT at {module}; stderr:\n{tail}") from None
    lines.append(rest)
    # a background thread's import may be reported in the middle of a line of ours (the C
    # writes of -X importtime are not ordered with Python's): cut out each report, not lines
    return proc.returncode, re.sub(r"import time:[^\n]*\n?", "", "".join(lines)), out


# the first moments (the CLI's own imports), JAX's import, JAX's first compilations (scene
# loaded, the object built), the planning, the figures
MOMENTS = ["argparse", "jax._src.lib", "jaxpivot.pivot.params", "jaxpivot.task.algorithm1",
           "matplotlib.figure"]  # fmt: skip


@pytest.mark.parametrize("module", MOMENTS)
def test_ctrl_c_at_any_moment_of_a_real_plan(tmp_path, module):
    """SIGINT at each moment: "interrupted", 130, no folder; never a traceback, never a plan
    that goes on. (One after the point of no return would leave the whole folder, exit 0.)"""
    rc, stderr, out = _sigint_after_import(tmp_path, module)
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr
    assert rc == 130 and stderr.strip().splitlines()[-1] == "interrupted", (rc, stderr)
    assert not out.exists() and leftovers(tmp_path) == []


def _program_interrupted_in(setup: str, command: str) -> str:
    """The source of a ``jaxpivot`` program (``console()``) whose command, after ``setup``
    (module-level lines), runs ``command`` (its body's lines) and then sends itself SIGINT."""
    body = textwrap.indent(textwrap.dedent(command), "    ")
    return (f"import os, signal, sys, threading, time\n{textwrap.dedent(setup)}"
            f"import jaxpivot.cli.app as app\n"
            f"def command(argv):\n{body}    os.kill(os.getpid(), signal.SIGINT)\n"
            f"    time.sleep(30)\n"
            f"app.run_argv = command\n"
            f"sys.argv = ['jaxpivot', 'plan', 'exp1']\n"
            f"from jaxpivot.cli import console\nconsole()\n")  # fmt: skip


def test_an_interrupted_command_does_not_wait_for_a_kernel_compiling_ahead(tmp_path):
    """A kernel still compiling on its (non-daemon) thread, here one that never ends: the
    interrupted command exits at once with "interrupted" and 130; a normal exit would wait
    for the thread (a plan that hung after SIGINT was once caught in such a wait)."""
    code = _program_interrupted_in("""
        from jaxpivot.kernels import pending
        pending.submit("never", threading.Event().wait)
    """, "pass\n")
    try:
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              cwd=tmp_path, timeout=60)  # fmt: skip
    except subprocess.TimeoutExpired as exc:
        raise AssertionError(f"the interrupted command waited for the thread: {exc}") from None
    assert proc.returncode == 130 and proc.stderr.strip() == "interrupted", proc


def test_ctrl_c_after_output_to_a_closed_pipe_is_still_interrupted(tmp_path):
    """``jaxpivot ... | head``, head gone, then Ctrl-C: the exit's flush of the buffered
    output fails (a broken pipe); still "interrupted", 130, no traceback."""
    code = _program_interrupted_in("", """
        print("a line the reader will never read")  # buffered: stdout is a pipe
        sys.stdin.readline()  # until the test has closed the pipe's reading end
    """)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # a pipe: buffered
    proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=tmp_path, env=env)  # fmt: skip
    proc.stdout.close()  # the reader is gone
    proc.stdin.write("go\n")
    proc.stdin.close()
    try:
        rc = proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError("the interrupted command did not exit") from None
    stderr = proc.stderr.read()
    assert rc == 130 and stderr.strip() == "interrupted", (rc, stderr)


def test_ctrl_c_at_the_interpreters_exit_is_not_a_traceback(tmp_path):
    code = textwrap.dedent("""
        import atexit, os, signal, sys, time
        def late_ctrl_c():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.2)
        atexit.register(late_ctrl_c)
        sys.argv = ["jaxpivot", "--version"]
        from jaxpivot.cli import console
        console()
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)  # fmt: skip
    assert proc.returncode == 0 and proc.stdout.startswith("jaxpivot "), proc
    assert "Traceback" not in proc.stderr and "KeyboardInterrupt" not in proc.stderr, proc.stderr


# ---------------------------------------------------------------------------------------------
# the umask


@pytest.mark.parametrize("umask, mode", [(0o022, 0o755), (0o077, 0o700), (0o002, 0o775)])
def test_output_folders_honour_the_umask(tmp_path, umask, mode, fake_planner):
    old = os.umask(umask)
    try:
        assert run_plan(tmp_path / "D", "--no-figures") == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "D").stat().st_mode) == mode


# ---------------------------------------------------------------------------------------------
# one line, exit 2, before any planning


def test_plan_force_onto_a_folder_that_cannot_be_replaced(capsys, tmp_path, fake_planner,
                                                          monkeypatch):  # fmt: skip
    out = tmp_path / "D"
    out.mkdir()
    (out / "plan.json").write_text("old")
    real_access = os.access
    # a folder without write permission (os.access: the tests may run as root, who may write)
    monkeypatch.setattr(os, "access", lambda p, m: Path(p) != out and real_access(p, m))
    assert run_plan(out, "--force") == 2
    assert "cannot be replaced" in error_line(capsys, "plan")
    assert fake_planner == [] and (out / "plan.json").read_text() == "old"


def test_plan_force_onto_someone_elses_folder_in_a_sticky_parent(capsys, tmp_path, fake_planner,
                                                                 monkeypatch):  # fmt: skip
    """Like /tmp: a folder in a sticky parent that belongs to another user cannot be renamed."""
    parent = tmp_path / "shared"
    parent.mkdir()
    parent.chmod(0o1777)
    out = parent / "D"
    out.mkdir()
    (out / "plan.json").write_text("old")
    monkeypatch.setattr(os, "geteuid", lambda: out.stat().st_uid + 1)  # we are someone else
    assert run_plan(out, "--force") == 2
    assert "sticky" in error_line(capsys, "plan") and fake_planner == []


def test_a_cache_variable_naming_a_file_or_a_read_only_folder(capsys, tmp_path, fake_planner,
                                                              monkeypatch):  # fmt: skip
    a_file = tmp_path / "cache"
    a_file.write_text("not a folder")
    monkeypatch.setenv("JAXPIVOT_XLA_CACHE", str(a_file))
    assert run_plan(tmp_path / "D") == 2
    line = error_line(capsys, "plan")
    assert "JAXPIVOT_XLA_CACHE" in line and str(a_file) in line and "off" in line
    read_only = tmp_path / "ro"
    read_only.mkdir()
    monkeypatch.setenv("JAXPIVOT_XLA_CACHE", str(read_only))
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, m: read_only not in (Path(p), *Path(p).parents)
                        and real_access(p, m))  # fmt: skip
    assert run_plan(tmp_path / "D") == 2
    assert "not writable" in error_line(capsys, "plan")
    assert fake_planner == [] and not (tmp_path / "D").exists()


def test_an_unusable_default_cache_folder_is_a_warning(tmp_path, monkeypatch):
    from jaxpivot import cache
    from jaxpivot.errors import CacheWarning

    (tmp_path / "home").write_text("a file where the home should be")
    monkeypatch.delenv("JAXPIVOT_XLA_CACHE", raising=False)
    monkeypatch.setattr(cache, "DEFAULT_CACHE_DIR", tmp_path / "home" / ".cache" / "xla")
    with pytest.warns(CacheWarning, match="running without the compilation cache"):
        assert cache.enable_compilation_cache(defer=True) is None
    assert cache.kernel_folder() is None


def test_the_cache_set_before_jax_is_imported_takes_effect(tmp_path):
    """``defer``: the settings go through the environment JAX reads when it is imported."""
    code = textwrap.dedent(f"""
        import sys
        from jaxpivot.cache import enable_compilation_cache
        where = enable_compilation_cache({str(tmp_path)!r}, defer=True)
        assert "jax" not in sys.modules
        import jax
        print(jax.config.jax_compilation_cache_dir == str(where),
              jax.config.jax_persistent_cache_min_compile_time_secs,
              jax.config.jax_persistent_cache_min_entry_size_bytes)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["True", "0.0", "0"]


def test_a_robots_variable_naming_a_missing_folder(capsys, tmp_path, fake_planner, monkeypatch):
    monkeypatch.setenv("JAXPIVOT_ROBOTS", str(tmp_path / "nowhere"))
    assert run_plan(tmp_path / "D") == 2
    line = error_line(capsys, "plan")
    assert "JAXPIVOT_ROBOTS" in line and "does not exist" in line and "known: )" not in line
    assert fake_planner == []


def test_an_os_error_is_one_line(capsys, tmp_path, fake_planner, monkeypatch):
    from jaxpivot.task import output

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(tmp_path / "x" / "plan.json"))

    monkeypatch.setattr(output, "write_plan_files", refuse)
    assert run_plan(tmp_path / "D") == 2
    line = error_line(capsys, "plan")
    assert "Permission denied" in line and "plan.json" in line
    assert not (tmp_path / "D").exists() and leftovers(tmp_path) == []


def test_plan_rosbag_without_the_ros_extra(capsys, tmp_path, fake_planner, monkeypatch):
    """Checked before any work: nothing planned, the --force folder untouched, no bag."""
    for name in [m for m in sys.modules if m == "rosbags" or m.startswith("rosbags.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "rosbags", None)  # as if it were not installed
    out = tmp_path / "D"
    out.mkdir()
    (out / "plan.json").write_text("old")
    bag = tmp_path / "B"
    assert run_plan(out, "--force", "--rosbag", str(bag), scene="exp2") == 2
    line = error_line(capsys, "plan")
    assert "--rosbag" in line and "jaxpivot[ros]" in line
    assert fake_planner == [] and not bag.exists()
    assert [p.name for p in out.iterdir()] == ["plan.json"]


def test_a_bad_scene_file_is_reported_before_jax_is_imported(tmp_path):
    bad = tmp_path / "bad.toml"
    text = (ROOT / "robots" / "baxter" / "scenes" / "exp1.toml").read_text()
    bad.write_text(text.replace("theta0_deg = 6.0", "theta0_deg = 'six'", 1))
    code = textwrap.dedent(f"""
        import sys
        from jaxpivot.cli.app import main
        rc = main(["plan", {str(bad)!r}, "--out", {str(tmp_path / "D")!r}])
        print(rc, "jax" in sys.modules)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)  # fmt: skip
    assert proc.stdout.split() == ["2", "False"], (proc.stdout, proc.stderr)
    assert "theta0_deg" in proc.stderr and "Traceback" not in proc.stderr


FIXED = ("--theta0-deg", "6", "--alpha-deg", "-90", "--g-p", "9.8")  # a sweep's fixed inputs


@pytest.mark.parametrize(("argv", "message"), [
    (["fit", "{tmp}/missing.csv"], "cannot read trial log"),
    (["fit", "{tmp}/bad.csv"], "missing column 'd'"),
    (["view", "{tmp}/no_plan"], "is not a plan folder"),
    (["view", "{tmp}/abc"], "plan pivot 0: theta0 must be a finite number (rad), got 'abc'"),
    (["replay", "{tmp}/no_plan"], "is not a plan folder (no such folder)"),
    (["replay", "{tmp}/truncated"], "plan.json' is not readable JSON"),
    (["replay", "{tmp}/abc"], "plan pivot 0: theta0 must be a finite number (rad), got 'abc'"),
    (["study", "exp1", "--perturb", "{tmp}/missing.toml", "--out", "{tmp}/s.csv"],
     "missing.toml: no such file"),
    (["sweep", "--axis", "omega0=1,2", "--axis", "d=0.02", *FIXED, "--out", "{tmp}/sw"],
     "finger distance 0.02 m is out of range"),
    (["sweep", "--axis", "omega0=1,2", "--param", "mass=-1", "--out", "{tmp}/sw"],
     "ObjectParams.mass must be > 0"),
    (["sweep", "--axis", "mu=-1,0", "--axis", "omega0=1,2", "--out", "{tmp}/sw"],
     "mu: ObjectParams.mu must be >= 0"),
    (["sweep", "--axis", "omega0=1,2", "--d", "0.017", *FIXED, "--out", "{tmp}/old"],
     "old.npz' exists; use --force"),
    (["action", "--scenario", "exp1", "--d-set", "0.02"], "finger distance 0.02 m is out of range"),
    (["action", "--scenario", "exp1", "--param", "mu=-1"], "ObjectParams.mu must be >= 0"),
    (["fit", "trials", "--fit", "mu,foo"], "expected distinct comma-separated names"),
    (["fit", "{tmp}/mm.csv"], "finger distance d = 17.0 m is not below d0 = 0.0189 m"),
    (["fit", "trials", "--object", "{tmp}/bad.csv"], "argument --object: '"),
    (["replay", "{tmp}/no_pivots", "--controller", "lag", "--kp", "3"],
     "not a lag's (use --lag-ms)"),
    (["view", "{tmp}/abc", "--out", "{tmp}/nowhere/page.html"], "nowhere' is not a folder"),
    (["study", "exp1", "--perturb", "{tmp}", "--out", "{tmp}/s.csv"], "is a folder; give a "
     "perturbation file"),
    (["sweep", "--axis", "omega0=1,2", "--d", "0.017", "--out", "{tmp}/sw"],
     "no value for theta0, g_p, alpha: sweep it (--axis NAME=...) or fix it (--theta0-deg, "
     "--g-p, --alpha-deg)"),
    (["plan", "exp1", "--out", ""], "argument --out: an empty path"),
])  # fmt: skip
def test_a_bad_input_file_or_option_is_reported_before_jax_is_imported(tmp_path, argv, message):
    """fit, view, replay, study, sweep and action check their inputs first: a missing or malformed
    trial log, plan folder or perturbation file, a sweep's out-of-range value or existing
    output, is one line and exit 2 without importing JAX (~1.5 s on 2 cores)."""
    (tmp_path / "bad.csv").write_text("theta0,omega0\n0.1,2.0\n")
    for name, text in (("truncated", '{"pivots": ['), ("abc", '{"pivots": [{"theta0": "abc"}]}'),
                       ("no_pivots", '{"pivots": []}')):
        (tmp_path / name).mkdir()
        (tmp_path / name / "plan.json").write_text(text)
    (tmp_path / "old.npz").write_bytes(b"a user's own file")
    (tmp_path / "mm.csv").write_text("theta0,omega0,d,g_p,alpha,theta_f\n0.1,-2,17,9.8,-1.57,0\n")
    argv = [a.format(tmp=tmp_path) for a in argv]
    code = textwrap.dedent(f"""
        import sys
        from jaxpivot.cli.app import main
        rc = main({argv!r})
        print(rc, "jax" in sys.modules)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)  # fmt: skip
    assert proc.stdout.split() == ["2", "False"], (proc.stdout, proc.stderr)
    assert message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
