"""Every script in examples/ runs (at its small ``--quick`` size) and says what it should."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from suite_env import suite_cache_env

from jaxpivot.resources import trial_log_file

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# what each example must print (and write), checked after running it in a fresh folder
EXPECT = {
    "success_region.py": (["% of the (d, omega0) grid lands within 3 deg", "wrote"],
                          ["success_region.png"]),
    "fit_and_plan.py": (["mu = ", "sigma_k = ", "exp2 with the fitted object"], []),
    "plan_script.py": (["waypoint plan", "(wanted 10.0)", "files to out/plan_script"],
                       ["out/plan_script/plan.json", "out/plan_script/trajectory_0.json"]),
    "custom_robot.py": (["panda: 7 joints panda_joint1 .. panda_joint7", "plan for the Panda",
                         "-> 0.00 deg (wanted 0.0)"],
                        ["out/panda/plan.json", "out/panda/trajectory_0.json"]),
}


def test_every_example_is_run_here():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(EXPECT)


@pytest.mark.parametrize("name", sorted(EXPECT))
def test_example_runs(name, tmp_path):
    env = dict(os.environ, JAXPIVOT_PROGRESS="0", **suite_cache_env())
    done = subprocess.run([sys.executable, str(EXAMPLES / name), "--quick"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    lines, files = EXPECT[name]
    for text in lines:
        assert text in done.stdout, (text, done.stdout)
    for f in files:
        assert (tmp_path / f).stat().st_size > 100, f


def test_the_fit_recovers_the_logs_object():
    # the shipped log was made with mu x 1.3 and sigma_k x 0.8 of exp2's object
    import jaxpivot as jp

    known = jp.load_scene("exp2").object.params
    fit = jp.fit_friction(jp.load_trials(trial_log_file("trials"), known), known)
    assert fit.params.mu == pytest.approx(1.3 * known.mu, rel=0.05)
    assert fit.params.sigma_k == pytest.approx(0.8 * known.sigma_k, rel=0.05)
