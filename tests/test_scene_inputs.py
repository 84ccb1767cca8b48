"""A scene file's inputs read before JAX, and ``_deg`` values that look like radians (issue 29).

* a nonzero ``_deg`` angle below 1 deg (``theta0_deg = 0.1047``, 6 deg typed in radians) is a
  :class:`~jaxpivot.errors.SceneWarning` naming the file, the key and the degrees meant; the
  shipped scenes and plausible small degree values draw none;
* the object's values are checked without JAX (``jaxpivot.pivot._param_values``) by the same
  rules ``ObjectParams`` applies.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import pytest
from test_scene import MINIMAL, write

from jaxpivot.errors import InvalidInputError, SceneFileError, SceneWarning
from jaxpivot.pivot import _param_values as values
from jaxpivot.pivot.params import PARAM_FIELDS, PARAM_UNITS, ObjectParams
from jaxpivot.task.scene import load_scene


@pytest.mark.parametrize("old, new, key, meant", [
    ("theta0_deg = 10.0", "theta0_deg = 0.1047", "theta0_deg", "6.0"),
    ("theta_d_deg = 0.0", "theta_d_deg = -0.5", "theta_d_deg", "-28.65"),
    ("[planner]\n", "[integration]\ndelta_deg = 0.05\n[planner]\n", "delta_deg", "2.86"),
    ("rpy_deg = [0.0, 90.0, 0.0]", "rpy_deg = [0.0, 0.1, -0.2]", "rpy_deg", "[0.0, 5.73, -11.46]"),
])  # fmt: skip
def test_a_small_deg_value_warns(tmp_path, old, new, key, meant):
    path = write(tmp_path, MINIMAL.replace(old, new, 1))
    with pytest.warns(SceneWarning) as caught:
        load_scene(path)
    (w,) = caught
    text = str(w.message)
    assert str(path) in text and f"'{key}'" in text and f"write {meant}" in text, text
    assert w.filename == __file__  # points at the caller of load_scene


def test_shipped_scenes_and_plausible_degrees_do_not_warn(tmp_path):
    text = MINIMAL.replace("theta0_deg = 10.0", "theta0_deg = 1.0") + "[integration]\n" \
        "delta_deg = 2.86\n"
    with warnings.catch_warnings():
        warnings.simplefilter("error", SceneWarning)
        for name in ("exp1", "exp2", "exp3"):
            load_scene(name)
        assert load_scene(write(tmp_path, text)).theta0 == pytest.approx(math.radians(1.0))
        # zeros are not suspicious, nor a small entry beside large ones
        load_scene(write(tmp_path, MINIMAL.replace("rpy_deg = [0.0, 90.0, 0.0]",
                                                   "rpy_deg = [0.0, 90.0, 0.3]", 1)))


def test_a_typical_radian_value_is_still_an_error(tmp_path):
    with pytest.raises(SceneFileError, match="looks like radians"):
        load_scene(write(tmp_path, MINIMAL.replace("theta0_deg = 10.0", "theta0_deg = 0.5236")))


def test_cli_prints_the_warning_on_one_line(tmp_path, capsys, monkeypatch):
    from jaxpivot.cli import main
    from jaxpivot.errors import PlanningError
    from jaxpivot.task import algorithm1

    def plan_task(scene, **options):
        raise PlanningError("stopped after the scene was read")

    monkeypatch.setattr(algorithm1, "plan_task", plan_task)
    path = write(tmp_path, MINIMAL.replace("theta0_deg = 10.0", "theta0_deg = 0.1047", 1))
    assert main(["plan", str(path), "--out", str(tmp_path / "D")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith(f"jaxpivot plan: warning: {path}: [top level] 'theta0_deg' = 0.1047")
    assert err[1] == "jaxpivot plan: error: stopped after the scene was read" and len(err) == 2


def test_the_values_module_matches_object_params():
    assert values.FIELDS == PARAM_FIELDS and list(values.UNITS) == list(PARAM_FIELDS)
    assert values.UNITS == PARAM_UNITS
    paper = ObjectParams.paper()
    assert {k: getattr(paper, k) for k in values.PAPER_VALUES} == values.PAPER_VALUES
    required = [f.name for f in dataclasses.fields(ObjectParams)
                if f.default is dataclasses.MISSING]  # fmt: skip
    assert list(values.FIELDS[:6]) == required


@pytest.mark.parametrize("name, bad", [("mass", 0.0), ("mu", -1e-3), ("d0", float("nan")),
                                       ("sigma_k_static", -1.0), ("transmission", 0.0)])
def test_values_are_checked_as_object_params_checks_them(name, bad):
    given = dict(values.PAPER_VALUES, **{name: bad})
    with pytest.raises(InvalidInputError) as lib:
        ObjectParams(**given)
    with pytest.raises(InvalidInputError) as pre:
        values.check_values(given)
    assert str(lib.value) == str(pre.value)
    values.check_values(dict(values.PAPER_VALUES, mu=0.0))  # mu may be 0
    with pytest.raises(InvalidInputError, match="unknown object parameter"):
        values.check_values(dict(values.PAPER_VALUES, friction=1.0))
    with pytest.raises(InvalidInputError, match="missing object parameter"):
        values.check_values({"mass": 1.0})
