"""The built wheel works on its own: build, install into a fresh venv, use it from elsewhere.

Guards the packaging (issue 12): a wheel without robot or scene files, without LICENSE or
without a subpackage installs fine and fails only in a user's hands, so this test builds the
wheel from a clean copy of the source tree, checks its file list, installs it *with its
dependencies* into a new virtual environment under ``tmp_path`` (outside the checkout) and
runs the installed ``jaxpivot`` command and the README's library example from a folder that is
not the checkout, with ``PYTHONPATH`` removed, so nothing can come from the source tree.

Cost (measured on the project's 2-core machine): building the wheel ~3 s, the venv and a real
``pip install`` of the wheel and its dependencies ~33 s (from the local wheel cache / index the
Makefile's own install uses; without byte-compiling them, 61 s with it), ~50 s of planning and
loading, 2-10 s deleting the venv (~2 GB) at the end.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
import venv
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
SCENES = ("exp1", "exp2", "exp3")
# what a source tree may hold that is not part of the package (and could leak stale files)
_NOT_SOURCE = (".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache",
               ".ruff_cache", "demo_out", "out", ".cache", "*.whl")


def _run(cmd, *, cwd, env, timeout, what):
    """Run ``cmd``; on a non-zero exit or a timeout fail with its stdout and stderr."""
    try:
        proc = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"{what}: timed out after {timeout} s: {cmd}\nstdout:\n{exc.stdout}\n"
                    f"stderr:\n{exc.stderr}")
    return proc


def _ok(proc, what):
    assert proc.returncode == 0, (f"{what}: exit code {proc.returncode}: {proc.args}\n"
                                  f"stdout:\n{proc.stdout[-4000:]}\nstderr:\n{proc.stderr[-4000:]}")
    return proc


def _clean_env(venv_dir: Path) -> dict:
    """The environment of a user who activated the new venv: no PYTHONPATH, no other venv,
    bytecode written as modules are first imported (the wheel is installed without it)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "VIRTUAL_ENV",
                        "JAXPIVOT_ROBOTS", "PYTHONSAFEPATH", "PYTHONDONTWRITEBYTECODE")}
    env["PATH"] = os.pathsep.join([str(venv_dir / "bin"), env.get("PATH", "")])
    env["VIRTUAL_ENV"] = str(venv_dir)
    env["MPLBACKEND"] = "Agg"
    return env


def _subpackages() -> list[str]:
    """Every package of the source tree, dotted (``jaxpivot``, ``jaxpivot.pivot``, ...)."""
    return sorted(".".join(p.parent.relative_to(ROOT).parts)
                  for p in (ROOT / "jaxpivot").rglob("__init__.py"))


def _readme_example() -> str:
    """The first python block after README.md's "Library example" heading."""
    text = (ROOT / "README.md").read_text()
    m = re.search(r"^## Library example\n.*?^```python\n(.*?)^```", text, re.S | re.M)
    assert m, "README.md has no ```python block under '## Library example'"
    return m.group(1)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv dir, wheel path, work dir): the wheel built and installed into a fresh venv."""
    base = tmp_path_factory.mktemp("wheel")
    src = base / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(*_NOT_SOURCE))
    dist = base / "dist"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    _ok(_run([sys.executable, "-m", "pip", "wheel", "--no-deps", ".", "-w", dist], cwd=src,
             env=env, timeout=600, what="pip wheel"), "pip wheel")
    wheels = list(dist.glob("jaxpivot-*.whl"))
    assert len(wheels) == 1, f"expected one jaxpivot wheel in {dist}, found {wheels}"
    vdir = base / "venv"
    venv.EnvBuilder(with_pip=True, clear=True).create(vdir)
    env = _clean_env(vdir)
    work = base / "elsewhere"
    work.mkdir()
    # --no-compile: pip byte-compiles every module of every dependency (jax, scipy, matplotlib,
    # ...; 28 of 61 s measured); the first run compiles and writes those it imports
    _ok(_run([vdir / "bin" / "python", "-m", "pip", "install", "--quiet", "--no-compile",
              wheels[0]],
             cwd=work, env=env, timeout=900, what="pip install the wheel"),
        "pip install the wheel")
    yield vdir, wheels[0], work
    shutil.rmtree(vdir, ignore_errors=True)


def test_wheel_holds_data_license_and_every_subpackage(installed):
    _, wheel, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = [f"{p.replace('.', '/')}/__init__.py" for p in _subpackages()]
    missing = [n for n in missing if n not in names]
    modules = [str(p.relative_to(ROOT)) for p in (ROOT / "jaxpivot").rglob("*.py")
               if "__pycache__" not in p.parts]
    missing += [m for m in modules if m not in names]
    data = ["jaxpivot/robots/baxter/robot.toml",
            *(f"jaxpivot/robots/baxter/scenes/{s}.toml" for s in SCENES),
            "jaxpivot/data/trials.csv",  # the shipped trial log (`jaxpivot fit trials`)
            "jaxpivot/robots/baxter/visual_meshes.npz",  # the viewer's meshes
            "jaxpivot/robots/baxter/visual_meshes_LICENSE.txt"]
    missing += [d for d in data if d not in names]
    assert not missing, f"the wheel lacks {missing}"
    assert any(re.fullmatch(r"jaxpivot-[^/]+\.dist-info/licenses/LICENSE", n) for n in names), \
        f"no LICENSE in the wheel's dist-info: {sorted(n for n in names if 'dist-info' in n)}"
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    top = {n.split("/")[0] for n in names}
    assert top == {"jaxpivot", f"jaxpivot-{version}.dist-info"}, f"top-level entries: {top}"
    entry = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt")))
    assert re.search(rb"^jaxpivot\s*=\s*jaxpivot\.cli:console", entry, re.M), entry


def test_installed_package_comes_from_the_venv(installed):
    vdir, _, work = installed
    code = ("import jaxpivot, jaxpivot.resources as r; print(jaxpivot.__file__); "
            "print(r.scene_file('exp1')); print(r.robot_file('baxter'))")
    out = _ok(_run([vdir / "bin" / "python", "-c", code], cwd=work, env=_clean_env(vdir),
                   timeout=120, what="import jaxpivot"), "import jaxpivot").stdout.split("\n")
    for line in out[:3]:
        path = Path(line).resolve()
        assert path.is_relative_to(vdir.resolve()), f"{path} is not inside the new venv {vdir}"
        assert not path.is_relative_to(ROOT), f"{path} comes from the source tree"


def test_fit_of_the_shipped_log_by_name(installed):
    vdir, _, work = installed
    proc = _ok(_run(["jaxpivot", "fit", "trials", "--json"], cwd=work, env=_clean_env(vdir),
                    timeout=300, what="jaxpivot fit trials"), "jaxpivot fit trials")
    assert len(json.loads(proc.stdout)["trials"]) == 40


def test_installed_viewer_draws_from_the_shipped_meshes(installed):
    """The wheel's meshes fit the installed URDF: the robot is drawn without reading a .DAE
    file (reading them fails here), from an empty HOME (no disk cache to help)."""
    vdir, _, work = installed
    home = work / "empty_home"
    home.mkdir()
    code = ("import jaxpivot.viewer.meshes as M\n"
            "def fail(*a, **k): raise SystemExit('the .DAE meshes were read')\n"
            "M.read_parts = fail\n"
            "from jaxpivot.viewer import enable_mesh_cache; enable_mesh_cache()\n"
            "from jaxpivot.arm.robot import shared_robot\n"
            "m = M.robot_meshes(shared_robot('baxter', 'right'))\n"
            "print(len(m.parts), sum(len(p.vertices) for p in m.parts if p.kind == 'mesh'))\n")
    out = _ok(_run([vdir / "bin" / "python", "-c", code], cwd=work,
                   env=dict(_clean_env(vdir), HOME=str(home)), timeout=300,
                   what="robot meshes"), "robot meshes").stdout.split()
    assert int(out[0]) > 30 and int(out[1]) > 50_000, out
    assert not any(home.rglob("*.npz")), "the shipped meshes were cached again under HOME"


def test_version_from_the_command_and_python_m(installed):
    vdir, _, work = installed
    env = _clean_env(vdir)
    want = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    a = _ok(_run(["jaxpivot", "--version"], cwd=work, env=env, timeout=120,
                 what="jaxpivot --version"), "jaxpivot --version")
    b = _ok(_run([vdir / "bin" / "python", "-m", "jaxpivot", "--version"], cwd=work, env=env,
                 timeout=120, what="python -m jaxpivot --version"), "python -m jaxpivot")
    assert a.stdout == b.stdout == f"jaxpivot {want}\n", (a.stdout, b.stdout)
    c = _ok(_run([vdir / "bin" / "python", "-c", "import jaxpivot; print(jaxpivot.__version__)"],
                 cwd=work, env=env, timeout=120, what="jaxpivot.__version__"), "__version__")
    assert c.stdout == f"{want}\n", c.stdout


def test_plan_command_from_another_folder(installed):
    vdir, _, work = installed
    out = work / "plan_exp1"
    proc = _ok(_run(["jaxpivot", "plan", "exp1", "--out", out], cwd=work, env=_clean_env(vdir),
                    timeout=600, what="jaxpivot plan exp1"), "jaxpivot plan exp1")
    doc = json.loads((out / "plan.json").read_text())
    assert doc["scene"] == "exp1" and doc["strategy"] == "direct", (doc, proc.stdout)
    assert (out / "trajectory_0.json").is_file()


def test_readme_library_example(installed):
    vdir, _, work = installed
    script = work / "readme_example.py"
    script.write_text(_readme_example())
    _ok(_run([vdir / "bin" / "python", script], cwd=work, env=_clean_env(vdir), timeout=600,
             what="README library example"), "README library example")
    doc = json.loads((work / "out" / "exp2" / "plan.json").read_text())
    assert doc["scene"] == "exp2" and doc["strategy"] == "waypoint", doc


def test_robots_folder_from_environment(installed):
    """``$JAXPIVOT_ROBOTS`` replaces the shipped robots/: an extra scene there plans by name."""
    vdir, _, work = installed
    shipped = Path(_ok(_run([vdir / "bin" / "python", "-c",
                             "import jaxpivot.resources as r; print(r.robots_dir())"],
                            cwd=work, env=_clean_env(vdir), timeout=120, what="robots_dir"),
                       "robots_dir").stdout.strip())
    mine = work / "my_robots"
    shutil.copytree(shipped / "baxter", mine / "baxter")
    scene = (mine / "baxter" / "scenes" / "exp1.toml").read_text()
    assert 'name = "exp1"' in scene
    (mine / "baxter" / "scenes" / "exp1_copy.toml").write_text(
        scene.replace('name = "exp1"', 'name = "exp1_copy"'))
    env = _clean_env(vdir)
    # without the variable the extra scene is unknown (so the variable is what finds it)
    no = _run(["jaxpivot", "plan", "exp1_copy", "--out", work / "no"], cwd=work, env=env,
              timeout=300, what="plan without JAXPIVOT_ROBOTS")
    assert no.returncode == 2 and "no scene named 'exp1_copy'" in no.stderr, (no.returncode,
                                                                              no.stderr)
    out = work / "plan_copy"
    _ok(_run(["jaxpivot", "plan", "exp1_copy", "--out", out], cwd=work,
             env=dict(env, JAXPIVOT_ROBOTS=str(mine)), timeout=600,
             what="plan with JAXPIVOT_ROBOTS"), "plan with JAXPIVOT_ROBOTS")
    assert json.loads((out / "plan.json").read_text())["scene"] == "exp1_copy"
