"""The command line, hardened: bad options give one argparse-style line and exit code 2, unit
slips are refused, the help's example gives a meaningful map, tables print no -0 or nan.

Everything runs ``jaxpivot.cli.main`` in-process; the parse-time cases never reach JAX.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shlex

import numpy as np
import pytest

from jaxpivot.cli import main
from jaxpivot.cli._common import NONE, fmt, fmt_interval, integer, real, span
from jaxpivot.errors import InvalidInputError, NotHeldError
from jaxpivot.fit.synthetic import simulate_trials
from jaxpivot.pivot.dynamics import rest_angle, swing
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.sweeps.grid import sweep

P = ObjectParams.paper()
EXP2 = ["action", "--scenario", "exp2"]
SWEEP = ["sweep", "--theta0-deg", "6", "--alpha-deg", "-90", "--g-p", "9.8", "--d", "0.0179",
         "--axis", "omega0=-21:0:4"]  # fmt: skip


def error_line(capsys, command: str) -> str:
    """The one error line of a failed call (argparse may print a usage line before it)."""
    err = capsys.readouterr().err.strip().splitlines()
    assert err and "Traceback" not in "\n".join(err)
    assert err[-1].startswith(f"jaxpivot {command}: error: "), err
    return err[-1]


# -- the shared converters and formatting --------------------------------------------------------
def test_real_converter_names_value_range_and_unit():
    conv = real(0.0, 180.0, lo_open=True, unit="deg")
    assert conv("2.5") == 2.5 and conv("180") == 180.0
    for bad, words in (("0", ["0", "(0, 180]", "deg"]), ("-1", ["-1"]), ("nan", ["nan"]),
                       ("inf", ["inf"]), ("abc", ["'abc'", "not a number"])):  # fmt: skip
        with pytest.raises(argparse.ArgumentTypeError) as info:
            conv(bad)
        assert all(w in str(info.value) for w in words), str(info.value)


def test_integer_and_span_converters():
    assert integer(1, 10)("10") == 10
    for bad in ("0", "11", "2.5", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            integer(1, 10)(bad)
    conv = span(0.0, unit="m")
    assert conv("0.017:0.018:5") == (0.017, 0.018, 5) and conv("0.017:0.018") == (0.017, 0.018, 9)
    for bad in ("0.018:0.017", "0.017", "-1:0.01", "0.01:0.02:0", "0.01:nan"):
        with pytest.raises(argparse.ArgumentTypeError):
            conv(bad)


def test_fmt_prints_zero_unsigned_and_absent_values_as_none():
    assert fmt(-0.0, "+.4f") == "0.0000"
    assert fmt(-0.00001, "+.4f", "rad/s") == "0.0000 rad/s"
    assert fmt(0.00004, "+.4f") == "0.0000"
    assert fmt(-1.5, "+.2f") == "-1.50" and fmt(1.5, "+.2f") == "+1.50"
    assert fmt(-2e-9, ".3g") == "-2e-09"  # not zero at this precision: keeps its sign
    assert fmt(float("nan")) == NONE and fmt(None) == NONE and fmt(float("-inf")) == NONE
    assert fmt_interval(float("nan"), float("nan"), unit="rad/s") == NONE
    assert fmt_interval(-1.0, -0.0, unit="rad/s") == "[-1.0000, 0.0000] rad/s"


# -- every bad option: one line, exit code 2 -----------------------------------------------------
ACTION_BAD = [
    (["--method", "robust", "--samples", "0"], "--samples", "0"),  # was IndexError, exit 1
    (["--method", "robust", "--samples", "-5"], "--samples", "-5"),  # was MLIRError, exit 1
    (["--method", "robust", "--samples", "1e9"], "--samples", "1e9"),
    (["--method", "robust", "--samples", "20000"], "--samples", "20000"),
    (["--samples", "8"], "--samples", "refine"),  # does not apply to the default method
    (["--grid-step", "0"], "--grid-step", "0"),  # was silently the default
    (["--grid-step", "-0.1"], "--grid-step", "-0.1"),
    (["--grid-step", "nan"], "--grid-step", "nan"),
    (["--method", "qlearning", "--grid-step", "0.1"], "--grid-step", "qlearning"),
    (["--seed", "-1"], "--seed", "-1"),
    (["--method", "robust", "--seed", "1.5"], "--seed", "1.5"),
    (["--g-p", "-9.8"], "--g-p", "-9.8"),
    (["--g-p", "inf"], "--g-p", "inf"),
    (["--theta0-deg", "nan"], "--theta0-deg", "nan"),
    (["--theta-d-deg", "x"], "--theta-d-deg", "'x'"),
    (["--alpha-deg", "inf"], "--alpha-deg", "inf"),
    (["--omega-max", "0"], "--omega-max", "0"),
    (["--omega-max", "-1"], "--omega-max", "-1"),
    (["--delta-deg", "0"], "--delta-deg", "0"),
    (["--delta-deg", "500"], "--delta-deg", "500"),
    (["--d-set", "17,18"], "--d-set", "17"),  # millimetres as metres
    (["--d-set", "-0.01"], "--d-set", "-0.01"),
    (["--d-set", "0.017,nan"], "--d-set", "nan"),
    (["--d-set", ","], "--d-set", "','"),
    (["--d-range", "0.018:0.017"], "--d-range", "0.018"),
    (["--d-range", "0.01:0.02:0"], "--d-range", "0"),
    (["--d-range", "0.01:0.03"], "--d-range", "0.03"),  # above d0
    (["--d-set", "0.017", "--d-range", "0.01:0.015"], "--d-range", "not both"),
    (["--param", "mu=-1"], "--param", "-1"),
    (["--param", "colour=1"], "--param", "colour"),
    (["--param", "mu=nan"], "--param", "nan"),
    (["--param", "d0=0.01"], "--param", "0.0171"),  # the default set is no longer below d0
    (["--method", "simplex"], "--method", "simplex"),
    (["--scenario", "exp9"], "--scenario", "exp9"),
]


@pytest.mark.parametrize(("extra", "option", "value"), ACTION_BAD)
def test_action_bad_option(capsys, extra, option, value):
    assert main([*EXP2, *extra]) == 2
    line = error_line(capsys, "action")
    assert option in line and value in line


def test_action_missing_task_names_the_options(capsys):
    assert main(["action", "--theta0-deg", "6"]) == 2
    line = error_line(capsys, "action")
    assert "missing" in line and "--g-p" in line and "--scenario" in line


SWEEP_BAD = [
    (["--axis", "d=17:18:5"], "--axis", "17", "0 <= d < d0"),  # was an all-NaN map, exit 0
    (["--axis", "d=-0.001,0.017"], "--axis", "-0.001", ">= 0 m"),
    (["--axis", "g_p=-9.8:9.8:3"], "--axis", "-9.8", ">= 0 m/s^2"),
    (["--axis", "omega0=0:21:0"], "--axis", "0", "[1, 100000]"),
    (["--axis", "omega0=0:21"], "--axis", "0:21", "START:STOP:NUM"),
    (["--axis", "omega0=0:nan:4"], "--axis", "nan", "finite"),
    (["--axis", "omega0=0:21:x"], "--axis", "'x'", "integer"),
    (["--axis", "colour=1,2"], "--axis", "colour", "allowed"),
    (["--axis", "omega0"], "--axis", "omega0", "NAME=START:STOP:NUM"),
    (["--axis", "mu=-1,0.005"], "--axis", "-1", ">= 0"),
    (["--axis", "omega0=1,2"], "--axis", "twice", ""),
    (["--axis", "theta0=0:1:3000", "--axis", "alpha=0:1:3000"], "--axis", "36000000", "at most"),
    (["--g-p", "-9.8"], "--g-p", "-9.8", ">= 0 m/s^2"),
    (["--d", "0.02"], "--d", "0.02", "0 <= d < d0"),
    (["--d", "nan"], "--d", "nan", "finite"),
    (["--omega0", "inf"], "--omega0", "inf", "finite"),
    (["--theta0-deg", "x"], "--theta0-deg", "'x'", "number"),
    (["--alpha-deg", "nan"], "--alpha-deg", "nan", "finite"),
    (["--theta-d-deg", "inf"], "--theta-d-deg", "inf", "finite"),
    (["--delta-deg", "-1"], "--delta-deg", "-1", "(0, 180]"),
    (["--param", "r=0"], "--param", "0", "> 0"),
]


@pytest.mark.parametrize(("extra", "option", "value", "allowed"), SWEEP_BAD)
def test_sweep_bad_option(capsys, tmp_path, extra, option, value, allowed):
    assert main([*SWEEP, "--out", str(tmp_path / "s"), *extra]) == 2
    line = error_line(capsys, "sweep")
    assert option in line and value in line and allowed in line
    assert not list(tmp_path.iterdir())  # nothing written


def test_sweep_out_must_be_usable_before_sweeping(capsys, tmp_path):
    (tmp_path / "file").write_text("x")
    assert main([*SWEEP, "--out", str(tmp_path / "file" / "s")]) == 2
    assert "--out" in error_line(capsys, "sweep")


@pytest.fixture(scope="module")
def trial_log(tmp_path_factory):
    return simulate_trials(P, 8, seed=1).to_csv(tmp_path_factory.mktemp("fit") / "t.csv")


FIT_BAD = [
    (["--max-iter", "0"], "--max-iter", "0"),
    (["--max-iter", "-3"], "--max-iter", "-3"),
    (["--max-iter", "2.5"], "--max-iter", "2.5"),
    (["--fit", "mu,colour"], "--fit", "colour"),
    (["--fit", "mu,mu"], "--fit", "mu,mu"),
    (["--fit", ","], "--fit", "','"),
    (["--f-scale-deg", "0"], "--f-scale-deg", "0"),
    (["--f-scale-deg", "nan"], "--f-scale-deg", "nan"),
    (["--noise-deg", "-1"], "--noise-deg", "-1"),
    (["--noise-deg", "inf"], "--noise-deg", "inf"),
    (["--loss", "l3"], "--loss", "l3"),
]


@pytest.mark.parametrize(("extra", "option", "value"), FIT_BAD)
def test_fit_bad_option(capsys, trial_log, extra, option, value):
    assert main(["fit", str(trial_log), *extra]) == 2
    line = error_line(capsys, "fit")
    assert option in line and value in line


@pytest.mark.parametrize(
    ("content", "words"),
    [
        ('{"mu": 0.005}', ["missing field(s)", "inertia"]),
        ("[1, 2]", ["JSON object"]),
        ("mu = 1", ["not JSON"]),
        ({"colour": 1}, ["unknown field(s) ['colour']"]),
        ({"mu": "abc"}, ["mu must be a number", "'abc'"]),
        ({"mu": True}, ["mu must be a number"]),
        ({"mu": -1}, ["mu must be >= 0", "-1"]),
        ({"d0": 0}, ["d0 must be > 0"]),
    ],
)
def test_fit_bad_object_file(capsys, trial_log, tmp_path, content, words):
    if isinstance(content, dict):
        content = json.dumps({**P.to_dict(), **content})
    (tmp_path / "o.json").write_text(content)
    assert main(["fit", str(trial_log), "--object", str(tmp_path / "o.json")]) == 2
    line = error_line(capsys, "fit")
    assert "--object" in line and all(w in line for w in words), line
    assert main(["fit", str(trial_log), "--object", str(tmp_path / "none.json")]) == 2
    assert "No such file" in error_line(capsys, "fit")


def test_fit_plot_folder_checked_before_fitting(capsys, trial_log, tmp_path):
    (tmp_path / "f").write_text("x")
    assert main(["fit", str(trial_log), "--plot", str(tmp_path / "f")]) == 2
    assert "--plot" in error_line(capsys, "fit")


def test_main_returns_exit_codes_instead_of_raising(capsys):
    assert main(["action", "--help"]) == 0
    assert "--samples" in capsys.readouterr().out
    assert main([]) == 2
    assert main(["no-such-command"]) == 2


# -- unit slips in the library too ---------------------------------------------------------------
def test_negative_g_p_is_rejected_by_the_library():
    with pytest.raises(InvalidInputError, match="g_p must be >= 0"):
        rest_angle(P, 0.1, 3.0, 0.0179, -9.8, 0.0)
    with pytest.raises(InvalidInputError, match="g_p must be >= 0"):
        swing(P, np.zeros(3), 3.0, 0.0179, np.array([9.8, -9.8, 9.8]), 0.0)
    r = swing(P, 0.1, 3.0, 0.0179, np.array([9.8, np.nan]), 0.0)  # NaN lanes still per lane
    assert np.isfinite(r.theta_f[0]) and np.isnan(r.theta_f[1])
    fixed = {"theta0": 0.1, "alpha": 0.0, "omega0": 3.0, "d": 0.0179}
    with pytest.raises(InvalidInputError, match="g_p must be >= 0"):
        sweep(P, {"g_p": [9.8, -1.0]}, fixed)


def test_sweep_library_rejects_finger_distances_outside_the_grip():
    fixed = {"theta0": 0.1, "alpha": 0.0, "omega0": 3.0, "g_p": 9.8}
    with pytest.raises(NotHeldError, match="0 <= d < d0"):
        sweep(P, {"d": np.linspace(17, 18, 5)}, fixed)
    with pytest.raises(NotHeldError, match="0 <= d < d0"):
        sweep(P, {"g_p": [9.8]}, {"theta0": 0.1, "alpha": 0.0, "omega0": 1.0, "d": -0.001})
    # with d0 swept, d only has to lie below the largest d0: the map shows where it is held
    res = sweep(P, {"d0": [0.017, 0.0189]}, {**fixed, "d": 0.0179})
    assert np.isnan(res.theta_f[0]) and np.isfinite(res.theta_f[1])


# -- the help's own example, printed tables ------------------------------------------------------
def test_sweep_help_example_gives_a_meaningful_map(capsys, tmp_path):
    assert main(["sweep", "--help"]) == 0
    help_text = capsys.readouterr().out
    example = next(line for line in help_text.splitlines() if line.startswith("example: "))
    argv = shlex.split(example.removeprefix("example: "))
    assert argv[0] == "jaxpivot"
    argv = argv[1:]
    argv[argv.index("--out") + 1] = str(tmp_path / "example")
    assert main([*argv, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["rest_fraction"] == 1.0  # every swing comes to rest: no NaN lanes
    assert 0.0 < summary["success_fraction"] < 1.0  # a map with both outcomes on it
    with np.load(summary["npz"]) as z:
        assert np.isfinite(z["theta_f"]).all() and z["success"].any()


def test_sweep_warns_when_the_success_map_is_empty(capsys, tmp_path):
    args = ["sweep", "--axis", "omega0=0:21:4", "--axis", "d=0.0171,0.0179", "--theta0-deg", "6",
            "--alpha-deg", "-90", "--g-p", "9.8", "--theta-d-deg", "0", "--no-png", "--json",
            "--out", str(tmp_path / "s")]  # fmt: skip
    assert main(args) == 0  # omega0 of the wrong sign for exp1: nothing succeeds
    cap = capsys.readouterr()
    assert json.loads(cap.out)["success_fraction"] == 0.0
    assert "warning: no swept input brings theta_f within delta" in cap.err
    args[2] = "omega0=-4:-3:4"  # inside the success band of d = 17.1 mm
    assert main([*args, "--force"]) == 0  # the same --out: replaced when asked
    assert "warning" not in capsys.readouterr().err


def _no_nan(text):
    raise AssertionError(f"{text} in JSON output")


def test_action_table_has_no_negative_zero_or_nan(capsys):
    assert main(["action", "--scenario", "exp1", "--d-set", "0.0179"]) == 1  # infeasible
    cap = capsys.readouterr()
    assert "-0.0000" not in cap.out and "nan" not in cap.out.lower()
    assert "success interval none" in cap.out
    assert "infeasible" in cap.err
    assert main(["action", "--scenario", "exp1", "--d-set", "0.0179", "--json"]) == 1
    doc = json.loads(capsys.readouterr().out, parse_constant=_no_nan)  # strict JSON
    assert doc["interval"] == [None, None] and not doc["feasible"]
    assert math.copysign(1.0, doc["omega0"]) == 1.0  # no -0.0


# -- fit: every warning of the result reaches stderr ---------------------------------------------
def test_fit_prints_the_results_warnings_on_stderr(capsys, trial_log):
    assert main(["fit", str(trial_log), "--fit", "mu,sigma_k,sigma_k_static"]) == 0
    cap = capsys.readouterr()
    assert "warning: sigma_k_static is not identified" in cap.err
    assert "warning" not in cap.out
    assert main(["fit", str(trial_log), "--fit", "mu,sigma_k,sigma_k_static", "--json"]) == 0
    cap = capsys.readouterr()
    assert "warning: sigma_k_static is not identified" in cap.err
    assert "-0.000" not in cap.out


def test_fit_reads_the_shipped_log_by_name(capsys, tmp_path, monkeypatch):
    """`jaxpivot fit trials` fits the log installed with the package (not a file in the
    current folder); an unknown name says which logs there are; a file of that name wins."""
    monkeypatch.chdir(tmp_path)  # no trials.csv here: the name is what finds the log
    assert main(["fit", "trials", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["trials"]) == 40
    assert main(["fit", "trial"]) == 2
    err = capsys.readouterr().err
    assert "no shipped trial log named 'trial'" in err and "known: trials" in err
    simulate_trials(P, 5, seed=2).to_csv(tmp_path / "trials")
    assert main(["fit", "trials", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["trials"]) == 5


def _in_degrees(src, dst):
    """The same log with its angle columns written in degrees under the radian names."""
    with open(src, newline="") as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        for k in ("theta0", "alpha", "theta_f"):
            row[k] = repr(math.degrees(float(row[k])))
    with open(dst, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return dst


def test_fit_on_a_log_in_degrees_warns(capsys, trial_log, tmp_path):
    from jaxpivot.errors import FitWarning
    from jaxpivot.fit.estimation import fit_friction
    from jaxpivot.fit.trials import load_trials

    log = _in_degrees(trial_log, tmp_path / "deg.csv")
    with pytest.warns(FitWarning):
        res = fit_friction(load_trials(log, P), P)
    assert res.warnings  # the same fit the command runs
    assert main(["fit", str(log), "--force"]) == 0
    err = capsys.readouterr().err
    for w in res.warnings:
        assert f"jaxpivot fit: warning: {w}" in err
    assert any("exceeds 180 deg" in w and "degrees" in w for w in res.warnings)


def test_fit_on_a_log_in_degrees_exits_2_without_force(capsys, trial_log, tmp_path):
    """The warning says the fit is meaningless: without --force that is an error, exit 2, one
    line, nothing on stdout and no figure; a good log still exits 0."""
    log = _in_degrees(trial_log, tmp_path / "deg.csv")
    figures = tmp_path / "figs"
    assert main(["fit", str(log), "--plot", str(figures)]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and not figures.exists()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and "meaningless" in lines[0] and "--force" in lines[0], cap.err
    assert main(["fit", str(trial_log)]) == 0
